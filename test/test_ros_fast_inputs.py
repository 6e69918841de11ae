"""The compiled fast path of ik_node's inputs (gdls_ik.ros.fast_inputs) against the Python path it short-cuts.

For every input, valid or not: the fast path gives None or bitwise the Python path's array; and for every input
the Python path accepts (a little-endian Twist; a JointState whose names it last accepted at the same offset) it
gives the array, so it really serves the stream.
"""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from gdls_ik.compiled import MAX_JOINTS
from gdls_ik.control.command import TwistValidator
from gdls_ik.control.joint_state import MAX_POSITION, JointStateMatcher
from gdls_ik.exceptions import InvalidInputError
from gdls_ik.ros import fast_inputs
from gdls_ik.ros.cdr import MAX_STATE_BYTES, JointStateDecoder, MalformedMessageError, decode_twist
from gdls_ik.ros.conversions import twist_message
from gdls_ik.ros.fast_inputs import StateLayout

pytestmark = pytest.mark.skipif(
    fast_inputs.twist_array is None, reason="the compiled path is off (GDLS_IK_NATIVE=0 or not built)"
)

NAMES = ["joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6"]
EXTRAS = ["gripper", "x", "finger_joint_long_name", "j"]


def same(a: np.ndarray, b: np.ndarray) -> bool:
    """Bitwise equal float64 vectors (-0.0 is not 0.0)."""
    return a.dtype == b.dtype == np.float64 and a.shape == b.shape and a.tobytes() == b.tobytes()


# -- twists -------------------------------------------------------------------------------------------------
def python_twist(data: bytes, validator: TwistValidator) -> np.ndarray | None:
    """What ik_node's Python path gives a base-frame twist: the validated array, or None (refused, or rclpy's)."""
    try:
        values = decode_twist(data)
    except MalformedMessageError:
        return None
    if values is None:  # big-endian: rclpy decodes it, never the fast path
        return None
    try:
        return validator.validate(values, "").twist
    except InvalidInputError:
        return None


def check_twist(data: bytes, validator: TwistValidator) -> bool:
    """The fast path's answer is the Python path's; True when it served the twist."""
    assert fast_inputs.twist_array is not None
    fast = fast_inputs.twist_array(data, validator.max_linear, validator.max_angular)
    reference = python_twist(data, validator)
    if reference is None:
        assert fast is None, (data.hex(), fast)
        return False
    assert fast is not None, f"the Python path accepts {data.hex()} but the fast path does not"
    assert same(fast, reference), (fast, reference)
    return True


def twist_bytes(values) -> bytes:
    return bytes(serialize_message(twist_message(list(values))))


def on_the_boundary(rng: np.random.Generator, norm: float) -> list[np.ndarray]:
    """Three-vectors whose sqrt(x*x + y*y + z*z) is ``norm`` within a few ulps, on either side."""
    out = []
    for _ in range(20):
        direction = rng.normal(size=3) * (rng.random(3) < 0.8)
        if not direction.any():
            direction[0] = 1.0
        v = direction / math.sqrt(float(direction @ direction)) * norm
        for steps in range(-3, 4):
            out.append(v * (1.0 + steps * 2.0**-52))
    return out


@pytest.mark.parametrize(("max_linear", "max_angular"), [(1.5, 3.0), (0.1, 0.2), (1e-300, 1.0), (math.inf, math.inf)])
def test_twist_fast_path_is_the_python_path(rng, max_linear, max_angular):
    validator = TwistValidator(max_linear, max_angular, "base_link", "tool0")
    served = accepted = 0
    specials = [math.nan, -math.nan, math.inf, -math.inf, 1e200, -1e200, 1e154, 5e-324, 0.0, -0.0, 1e6]
    cases: list[np.ndarray] = []
    for _ in range(400):
        values = rng.normal(size=6) * 10.0 ** rng.uniform(-8, 1, size=6)
        if rng.random() < 0.3:
            values[rng.integers(6)] = specials[rng.integers(len(specials))]
        cases.append(values)
    for linear in on_the_boundary(rng, max_linear) if math.isfinite(max_linear) else []:
        cases.append(np.concatenate([linear, rng.normal(size=3) * 1e-3]))
    for angular in on_the_boundary(rng, max_angular) if math.isfinite(max_angular) else []:
        cases.append(np.concatenate([rng.normal(size=3) * 1e-3 * max_linear, angular]))
    for values in cases:
        data = twist_bytes(values)
        accepted += python_twist(data, validator) is not None
        served += check_twist(data, validator)
        # the same twist in any other wrapping: refused or rclpy's, never the fast path's
        assert fast_inputs.twist_array(b"\x00\x00" + data[2:], max_linear, max_angular) is None  # big-endian
        for wrong in (data[:-1], data + b"\x00", bytes([1]) + data[1:], data[:1] + b"\x02" + data[2:], bytearray(data)):
            check_twist(bytes(wrong), validator)
            if isinstance(wrong, bytearray):  # not the bytes a raw subscription hands over: the Python path's
                assert fast_inputs.twist_array(wrong, max_linear, max_angular) is None
        check_twist(data[:2] + rng.bytes(2) + data[4:], validator)  # the encapsulation options: not looked at
    assert served == accepted > 100
    data = twist_bytes(np.zeros(6))
    for cut in range(len(data) + 9):  # every truncation and extension
        check_twist((data + b"\x00" * 8)[:cut], validator)


def test_twist_norms_are_computed_as_python_computes_them():
    """A vector whose norm rounds differently with a fused multiply-add, or summed in another order."""
    rng = np.random.default_rng(7)
    validator = TwistValidator(1.0, 1.0, "base_link", "tool0")
    for _ in range(20000):
        v = rng.uniform(0.3, 0.7, size=3)
        linear = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        validator.max_linear = linear  # exactly its norm: accepted; one ulp less: refused
        check_twist(twist_bytes([*v, 0.0, 0.0, 0.0]), validator)
        validator.max_linear = math.nextafter(linear, 0.0)
        assert not check_twist(twist_bytes([*v, 0.0, 0.0, 0.0]), validator)


# -- joint states -------------------------------------------------------------------------------------------
class PythonPath:
    """ik_node's Python path for a joint state: decode, match; and the fast path as ik_node runs it first."""

    def __init__(self, joint_names=NAMES) -> None:
        self.decoder = JointStateDecoder()
        self.matcher = JointStateMatcher(joint_names)
        self.layout = StateLayout()
        self.served = 0
        self.learned_key: tuple | None = None

    def reference(self, data: bytes) -> np.ndarray | None:
        try:
            decoded = self.decoder.decode(data)
        except MalformedMessageError:
            return None
        if decoded is None:
            return None
        try:
            return self.matcher.positions(*decoded)
        except InvalidInputError:
            return None

    def check(self, data: bytes, key: tuple | None = None) -> np.ndarray | None:
        """One state through both paths. ``key``: what names it carries where (None: unknown); a state the Python
        path accepts with the key it last learned must be served by the fast path."""
        assert fast_inputs.joint_positions is not None
        layout = self.layout.layout
        fast = fast_inputs.joint_positions(data, layout) if layout is not None else None
        reference = self.reference(data)
        if fast is not None:
            assert reference is not None, f"the fast path accepts what the Python path refuses: {data.hex()}"
            assert same(fast, reference), (fast, reference)
            self.served += 1
            return fast
        if reference is not None:
            assert key is None or key != self.learned_key, "an accepted state with the learned names was not served"
            self.layout.learn(self.decoder, self.matcher)  # as ik_node does after the Python path accepted it
            self.learned_key = key
        return reference


def state_bytes(names, positions, velocity=(), effort=(), frame="", stamp=(0, 0)) -> bytes:
    message = JointState(name=list(names), position=list(positions), velocity=list(velocity), effort=list(effort))
    message.header.frame_id = frame
    message.header.stamp.sec, message.header.stamp.nanosec = stamp
    return bytes(serialize_message(message))


def random_state(rng: np.random.Generator, names: list[str], frame: str) -> tuple[bytes, list[float]]:
    positions = rng.uniform(-3.0, 3.0, size=len(names)).tolist()
    kind = rng.integers(10)
    where = int(rng.integers(len(names)))
    if kind == 0:  # non-finite or huge at a random place: a model joint's (refused) or an extra's (ignored)
        positions[where] = [math.nan, math.inf, -math.inf, 1e300, -1e300][rng.integers(5)]
    elif kind == 1:  # at and beyond ±MAX_POSITION
        edge = MAX_POSITION * (1 if rng.random() < 0.5 else -1)
        positions[where] = [edge, math.nextafter(edge, 0.0), math.nextafter(edge, 2 * edge)][rng.integers(3)]
    elif kind == 2:
        positions[where] = -0.0
    velocity = rng.normal(size=len(names)).tolist() if rng.random() < 0.5 else []
    effort = rng.normal(size=int(rng.choice([0, len(names), 3]))).tolist()
    stamp = (int(rng.integers(-(2**31), 2**31)), int(rng.integers(0, 2**32)))
    return state_bytes(names, positions, velocity, effort, frame, stamp), positions


def names_offset(frame: str) -> int:
    offset = 16 + len(frame.encode()) + 1
    return offset + (-(offset - 4) % 4)


def names_key(data: bytes, names, frame: str) -> tuple[int, bytes]:
    """Where a state's names are and their bytes, alignment padding included: rclpy leaves its buffer's old bytes
    there, so the same names may come as other bytes (JointStateDecoder's cache misses those too)."""
    start = end = names_offset(frame)
    end += 4
    for name in names:
        end += 4 + len(name.encode()) + 1
        end += -(end - 4) % 4
    return start, data[start:end]


def test_joint_state_fast_path_is_the_python_path(rng):
    path = PythonPath()
    accepted = 0
    for _ in range(60):  # a driver: one names list, one frame, many states; then another
        names = NAMES + list(rng.choice(EXTRAS, size=int(rng.integers(0, 4)), replace=False))
        names = [names[i] for i in rng.permutation(len(names))]
        frame = "f" * int(rng.integers(0, 9))
        for _ in range(25):
            data, _ = random_state(rng, names, frame)
            if rng.random() < 0.5:  # rclpy's padding bytes vary; a driver's stay the same
                clean = state_bytes(names, np.zeros(len(names)), frame=frame)
                _, layout = names_key(clean, names, frame)
                data = data[: names_offset(frame)] + layout + data[names_offset(frame) + len(layout) :]
            accepted += path.check(data, names_key(data, names, frame)) is not None
    assert path.served > 0.5 * accepted and accepted > 1000


def test_joint_state_fast_path_refuses_what_the_python_path_refuses(rng):
    path = PythonPath()
    names = ["gripper", *NAMES[3:], *NAMES[:3]]
    frame = "base"
    data = state_bytes(names, rng.uniform(-1, 1, 7), [0.0] * 7, [0.0] * 7, frame)
    key = names_key(data, names, frame)
    assert path.check(data, key) is not None  # learned
    assert path.check(data, key) is not None and path.served == 1
    count_at = names_offset(frame) + len(path.decoder.names_layout()[1])  # the positions' count, then the values
    positions_at = count_at + 4 + (-count_at % 8)
    velocity_at = positions_at + 7 * 8
    effort_at = velocity_at + 4 + (-velocity_at % 8) + 7 * 8

    def variants(data: bytes):
        yield from (data[:cut] for cut in range(len(data)))  # truncated at every length
        yield data + rng.bytes(13)  # trailing bytes: accepted
        for kind in (b"\x00\x00", b"\x01\x00", b"\x00\x02", b"\x00\x03", b"\x01\x01"):  # big-endian, other kinds
            yield kind + data[2:]
        for at in (count_at, velocity_at, effort_at):  # the positions', velocities' and efforts' counts
            for count in (0, 6, 8, 2**31, 2**32 - 1, 100):
                wrong = bytearray(data)
                wrong[at : at + 4] = struct.pack("<I", count)
                yield bytes(wrong)
        for k in range(7):  # a non-finite or huge position: a model joint's is refused, the gripper's ignored
            for value in (math.nan, math.inf, -math.inf, MAX_POSITION, math.nextafter(MAX_POSITION, math.inf), -1e300):
                wrong = bytearray(data)
                wrong[positions_at + 8 * k : positions_at + 8 * k + 8] = struct.pack("<d", value)
                yield bytes(wrong)
        for _ in range(300):  # random bytes flipped anywhere
            wrong = bytearray(data)
            wrong[int(rng.integers(len(data)))] ^= 1 << int(rng.integers(8))
            yield bytes(wrong)

    for wrong in variants(data):
        path.check(wrong)
        path.check(data, key)  # and back to the learned names: served again (unless a flip taught others)
    assert path.served > 800
    # a names list of the same length, another content: the Python path decodes it (another order), never the fast one
    swapped = ["gripper", NAMES[4], NAMES[3], *NAMES[5:], *NAMES[:3]]
    other = state_bytes(swapped, np.arange(7.0), frame=frame)
    assert len(other) == len(state_bytes(names, np.arange(7.0), frame=frame))
    served = path.served
    q = path.check(other, names_key(other, swapped, frame))
    assert path.served == served and q is not None and q.tolist() == [4.0, 5.0, 6.0, 2.0, 1.0, 3.0]
    q = path.check(other, names_key(other, swapped, frame))  # now learned
    assert path.served == served + 1 and q is not None and q.tolist() == [4.0, 5.0, 6.0, 2.0, 1.0, 3.0]
    # the same names at another offset (a longer frame id): the Python path's, then learned
    moved = state_bytes(swapped, np.arange(7.0), frame=frame + "_longer")
    assert path.check(moved) is not None and path.served == served + 1
    # a model joint renamed (same length): refused by both
    assert path.check(state_bytes([*swapped[:-1], "joint_9"], np.arange(7.0), frame=frame + "_longer")) is None


def test_joint_state_size_cap_is_the_python_paths(rng):
    path = PythonPath()
    base = state_bytes(NAMES, np.zeros(6), frame="")
    assert path.check(base) is not None
    fill = (MAX_STATE_BYTES - len(base)) // 8 - 1  # the efforts' 8-alignment may take 4 bytes
    big = state_bytes(NAMES, np.zeros(6), effort=np.ones(fill), frame="")
    assert len(big) <= MAX_STATE_BYTES
    exact = big + b"\x00" * (MAX_STATE_BYTES - len(big))  # trailing bytes up to the cap: accepted
    assert path.check(exact) is not None and path.served == 1
    assert path.check(exact + b"\x00") is None  # one byte more: refused by both
    assert path.check(state_bytes(NAMES, np.zeros(6), effort=np.ones(fill + 2), frame="")) is None


def test_joint_state_fast_path_for_many_joints(rng):
    joints = [f"jnt_{k:03d}" for k in range(MAX_JOINTS)]  # 8 bytes with the NUL: no padding for rclpy to leave
    path = PythonPath(joints)
    names = [*reversed(joints), "extra_j"]
    for _ in range(20):
        data, _ = random_state(rng, names, "frame")
        path.check(data, names_key(data, names, "frame"))
    assert path.served >= 10


def test_a_model_wider_than_the_c_code_takes_stays_on_the_python_path(rng):
    joints = [f"j{k}" for k in range(MAX_JOINTS + 1)]
    path = PythonPath(joints)
    for _ in range(5):
        assert path.check(state_bytes(joints, np.arange(len(joints), dtype=float))) is not None
    assert path.layout.layout is None and path.served == 0


def test_a_malformed_layout_is_an_error_not_a_refusal():
    data = state_bytes(NAMES, np.zeros(6))
    path = PythonPath()
    path.check(data)
    layout = path.layout.layout
    assert layout is not None and fast_inputs.joint_positions is not None
    assert fast_inputs.joint_positions(data, layout) is not None
    size, at, names, count, index = layout
    for wrong, error in [
        ((size, at, names, count), TypeError),
        ((size, at, names.decode(), count, index), TypeError),
        ((size, at, names, count, list(index)), TypeError),
        ((size, at, names, count, (*index[:-1], count)), ValueError),  # beyond the names
        ((size, at, names, count, (*index[:-1], -1)), ValueError),
        ((size, at, names, count, ()), ValueError),
        ((size, at, names, count, (0,) * (MAX_JOINTS + 1)), ValueError),
        ((size, -1, names, count, index), ValueError),
        ((size, at, names, 1.0, index), ValueError),
        ((size, at, names, 2**70, index), OverflowError),
    ]:
        with pytest.raises(error):
            fast_inputs.joint_positions(data, wrong)  # type: ignore[arg-type]
