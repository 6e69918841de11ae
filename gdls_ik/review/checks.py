"""Checks of a recording's metadata against what its messages show: a review that a wrong header cannot fool.

The review's numbers come from the metadata (the robot model the tracking error and σ are computed with,
``rate_hz``, the topics ik_node records); a model or value that disagrees with the messages would give wrong
numbers silently. Each check here notes the disagreement:

- **robot model against ``ee_pose``**: the arm's pose as its publisher computed it (``sim_arm``, or a driver)
  is compared with FK of the recorded ``robot_model`` at the joint state of the same header stamp (or, when no
  stamps match, the latest joint state received before the pose): position only, ‖p_FK(q) − p_ee_pose‖. Over
  the samples checked (every pose message up to :data:`POSE_SAMPLES`, then every 2nd, 4th, … — bounded work and
  memory for any length) the median residual above :data:`POSE_TOLERANCE` (stamp-matched) or
  :data:`POSE_TOLERANCE_BY_TIME` (matched by receive time: the arm moves between two states) is noted.
- **``rate_hz`` against the stamps**: the median interval between ik_node's per-cycle outputs (its command or
  its q̇ topic, published every cycle whatever ``status_decimation``) by receive time. ``trigger: timer``
  runs one cycle per 1/rate_hz: a median outside [1/:data:`RATE_RATIO`, :data:`RATE_RATIO`] × 1/rate_hz is
  noted; ``trigger: twist`` runs a cycle per twist and the timer's 1.6 periods after the last, so only a median
  above 2/rate_hz is.
- **the topics ik_node records**: a twist, joint-state, status or per-cycle-output topic that is missing is
  named, with what the review cannot compute without it and the recorded channels of that type it does not
  recognise (a renamed topic).
"""

from __future__ import annotations

from collections import OrderedDict, deque
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gdls_ik.review.channels import DECIDED, POSITION_CMD, TRAJECTORY_CMD, VELOCITY_CMD, Roles
from gdls_ik.review.series import Decimated
from gdls_ik.review.setup import RunSetup
from gdls_ik.review.source import (
    FLOAT64_ARRAY,
    JOINT_STATE,
    JOINT_TRAJECTORY,
    TWIST,
    TWIST_STAMPED,
    Block,
    Scanner,
    channel_types,
)

Array = NDArray[np.float64]
#: Pose messages checked one by one before the checks thin out (every 2nd, then every 4th, …).
POSE_SAMPLES = 500
#: Median FK-to-ee_pose residual (m) above which the model is taken to disagree, poses matched by stamp.
POSE_TOLERANCE = 1e-3
#: The same, poses matched to the joint state received just before them (one cycle of motion apart).
POSE_TOLERANCE_BY_TIME = 10e-3
#: Joint states (and poses waiting for theirs) remembered for stamp matching.
RECENT = 512
#: ``trigger: timer``: the median cycle interval may be this factor off 1/rate_hz.
RATE_RATIO = 1.25
#: Fewer cycle intervals than this: the rate is not checked.
MIN_INTERVALS = 20
_CDR_LE = b"\x00\x01\x00\x00"


def header_stamps(block: Block, index: NDArray[np.intp]) -> NDArray[np.int64]:
    """``header.stamp`` (ns) of the stamped messages ``index`` of ``block``: the first field of a JointState or a
    PoseStamped, (int32 sec, uint32 nanosec) right after the 4-byte CDR encapsulation; -1 for a message that is
    not little-endian CDR or too short. Read in bulk from the bytes (the recording package's field reader gives
    the values, not the stamps)."""
    out = np.full(len(index), -1, dtype=np.int64)
    if not len(index):
        return out
    starts = block.start[index]
    ok = (block.end[index] - starts) >= 12
    words = block.at_any_offset("<u4")
    if len(words):
        head = words[np.minimum(starts, len(words) - 1)]
        ok &= head == np.frombuffer(_CDR_LE, "<u4")[0]
    else:
        ok[:] = False
    if ok.any():
        chosen = starts[ok]
        seconds = words[chosen + 4].astype(np.int64)
        seconds = np.where(seconds >= 1 << 31, seconds - (1 << 32), seconds)  # int32
        out[ok] = seconds * 1_000_000_000 + words[chosen + 8].astype(np.int64)
    return out


def pose_positions(block: Block, index: NDArray[np.intp]) -> tuple[NDArray[np.int64], Array, NDArray[np.bool_]]:
    """(header stamps (ns), ``pose.position`` ``(k, 3)``, which were read) of the PoseStamped messages ``index``
    of ``block``, from the bytes in bulk: after the stamp, ``header.frame_id`` (uint32 length, the characters),
    then the position's three float64 at the next multiple of 8 after the encapsulation header. A message that
    is not little-endian CDR or too short for its frame id and position is not read. (mcap_ros2's decoder takes
    ~0.5 ms a message here; the recording package's field reader has no PoseStamped.)"""
    stamps = header_stamps(block, index)
    positions = np.zeros((len(index), 3))
    ok = stamps >= 0
    starts, lengths = block.start[index], block.end[index] - block.start[index]
    ok &= lengths >= 16
    if not ok.any():
        return stamps, positions, ok
    words = block.at_any_offset("<u4")
    name_length = np.zeros(len(index), dtype=np.int64)
    name_length[ok] = words[starts[ok] + 12]
    at = 4 + (16 + name_length - 4 + 7) // 8 * 8  # from the message's start
    ok &= at + 24 <= lengths
    doubles = block.at_any_offset("<f8")
    positions[ok] = doubles[(starts[ok] + at[ok])[:, None] + np.array([0, 8, 16])[None, :]]
    ok &= np.isfinite(positions).all(axis=1)
    return stamps, positions, ok


class PoseCheck:
    """FK of the recorded model against the recorded ``ee_pose`` (see the module docstring)."""

    def __init__(self, setup: RunSetup) -> None:
        self._robot = setup.robot
        self._recent: OrderedDict[int, Array] = OrderedDict()  # joint-state stamp → q
        self._received: deque[tuple[int, Array]] = deque(maxlen=RECENT)  # (receive time ns, q) of recent joint states
        self._block: tuple[NDArray[np.int64], Array] = (np.zeros(0, dtype=np.int64), np.zeros((0, 0)))  # this block's
        self._waiting: OrderedDict[int, Array] = OrderedDict()  # pose stamp → p, no joint state yet
        self._by_stamp: list[tuple[Array, Array]] = []  # (q, p) pairs
        self._by_time: list[tuple[Array, Array]] = []
        self._seen = 0
        self._topic = ""

    def states(self, block: Block, index: NDArray[np.intp], q: Array) -> None:
        """The joint states of a block, before its poses: the block's own are looked up in full, the last
        :data:`RECENT` kept for the poses of later blocks."""
        if self._robot is None or not len(index):
            return
        stamps = header_stamps(block, index)
        self._block = (stamps, q)
        if self._waiting:  # poses that came before their joint state
            waiting = np.fromiter(self._waiting.keys(), dtype=np.int64, count=len(self._waiting))
            for j in np.flatnonzero(np.isin(stamps, waiting)).tolist():
                p = self._waiting.pop(int(stamps[j]), None)  # None: a second state with that stamp
                if p is not None:
                    self._by_stamp.append((q[j], p))
        recent = slice(-RECENT, None)  # only the last ones can be a later pose's
        for stamp, received, row in zip(stamps[recent].tolist(), block.log_time[index][recent].tolist(), q[recent], strict=True):
            self._received.append((received, row))
            if stamp >= 0:
                self._recent[stamp] = row
                if len(self._recent) > RECENT:
                    self._recent.popitem(last=False)

    def poses(self, block: Block, index: NDArray[np.intp], topic: str) -> None:
        """The ``ee_pose`` messages ``index`` of a block: every one up to :data:`POSE_SAMPLES`, then every 2nd,
        4th, … (the n-th pose is checked when n is a multiple of 2^⌈log2((n + 1)/POSE_SAMPLES)⌉)."""
        if self._robot is None or not len(index):
            return
        self._topic = topic
        n = np.arange(self._seen, self._seen + len(index))
        self._seen += len(index)
        stride = 2 ** np.ceil(np.log2(np.maximum((n + 1) / POSE_SAMPLES, 1.0))).astype(np.int64)
        chosen = index[n % stride == 0]
        stamps, positions, ok = pose_positions(block, chosen)
        for i, stamp, p in zip(chosen[ok].tolist(), stamps[ok].tolist(), positions[ok], strict=True):
            self._check(int(block.log_time[i]), stamp, p)

    def _check(self, received: int, stamp: int, p: Array) -> None:
        q = self._recent.get(stamp)
        if q is None:
            same = np.flatnonzero(self._block[0] == stamp)
            q = self._block[1][same[0]] if len(same) else None
        if q is not None:
            self._by_stamp.append((q, p))
        else:
            self._waiting[stamp] = p
            if len(self._waiting) > RECENT:
                self._waiting.popitem(last=False)
        if not self._by_stamp:  # by receive time only while no stamp has matched (a stamp match is exact)
            before = [row for time, row in self._received if time <= received]
            if before:
                self._by_time.append((before[-1], p))

    def notes(self) -> list[str]:
        pairs, tolerance, how = self._by_stamp, POSE_TOLERANCE, "matched by header stamp"
        if not pairs:
            pairs, tolerance, how = self._by_time, POSE_TOLERANCE_BY_TIME, "matched to the joint state received before"
        if self._robot is None or not pairs:
            return []
        q = np.array([pair[0] for pair in pairs])
        p = np.array([pair[1] for pair in pairs])
        residual = np.linalg.norm(self._robot.forward(q)[:, :3, 3] - p, axis=-1)
        median = float(np.median(residual))
        if median <= tolerance:
            return []
        return [
            f"the recorded robot_model disagrees with {self._topic}: FK at the recorded joint states is "
            f"{median * 1000:.2f} mm (median; max {residual.max() * 1000:.2f} mm) from the recorded pose over "
            f"{len(pairs)} sample(s) {how} (more than {tolerance * 1000:g} mm): the model (or its tool) is not the one "
            "the pose's publisher uses, so the tracking error and σ recomputed from it may not be the run's"
        ]


class RateCheck:
    """The recorded ``rate_hz`` against the intervals between ik_node's per-cycle outputs."""

    def __init__(self, setup: RunSetup) -> None:
        rate = setup.parameters.get("rate_hz")
        self._rate = float(rate) if isinstance(rate, (int, float)) and not isinstance(rate, bool) and rate > 0 else None
        self._trigger = str(setup.parameters.get("trigger", "timer"))
        self._intervals = Decimated(20_000)
        self._last: int | None = None
        self._topic = ""

    def add(self, block: Block, channel_id: int, topic: str) -> None:
        times = np.sort(block.log_time[block.channel == channel_id])
        if not len(times) or self._rate is None:
            return
        self._topic = topic
        every = np.concatenate([[self._last], times]) if self._last is not None else times
        self._intervals.add(np.diff(every).astype(float)[:, None] * 1e-9)
        self._last = int(times[-1])

    def notes(self) -> list[str]:
        intervals = self._intervals.rows(1)[:, 0]
        if self._rate is None or len(intervals) < MIN_INTERVALS:
            return []
        median = float(np.median(intervals))
        period = 1.0 / self._rate
        if self._trigger == "twist":
            wrong = median > 2 * period
            rule = f"trigger twist runs a cycle at least every 2/rate_hz = {2 * period * 1000:.3g} ms"
        else:
            wrong = not period / RATE_RATIO <= median <= period * RATE_RATIO
            rule = f"trigger timer runs one every 1/rate_hz = {period * 1000:.3g} ms"
        if not wrong:
            return []
        # A median of 0: most messages share their instant with another (files of a run that overlap in time).
        hz = f"{1 / median:.4g} Hz" if median > 0 else "most at the instant of another"
        return [
            f"the recorded rate_hz {self._rate:g} disagrees with the stamps: {self._topic}, published every cycle, "
            f"came every {median * 1000:.3g} ms (median of {len(intervals)} intervals; {hz}); {rule}"
        ]


#: (role, topic named in a note, message types, what is lost without it) of each topic ik_node records.
_EXPECTED = {
    "twist": ("twist_cmd", (TWIST, TWIST_STAMPED), "no twist gaps; tracking only against a named trajectory"),
    "states": ("joint_states", (JOINT_STATE,), "tracking error not recomputed"),
    "status": ("~/status", (FLOAT64_ARRAY,), "status times, stale episodes and min σ_min not known"),
}
_OUTPUTS = {
    "velocity": (
        ("velocity_cmd", VELOCITY_CMD.lstrip("/"), (FLOAT64_ARRAY,)),
        ("decided", DECIDED.lstrip("/"), (FLOAT64_ARRAY,)),
    ),
    "position": (
        ("position_cmd", POSITION_CMD.lstrip("/"), (FLOAT64_ARRAY,)),
        ("decided", DECIDED.lstrip("/"), (FLOAT64_ARRAY,)),
    ),
    "trajectory": (
        ("trajectory_cmd", TRAJECTORY_CMD.lstrip("/"), (JOINT_TRAJECTORY,)),
        ("decided", DECIDED.lstrip("/"), (FLOAT64_ARRAY,)),
    ),
}


def missing_topics(roles: Roles, scanner: Scanner, parameters: dict[str, Any]) -> list[str]:
    """A note per topic ik_node records that the recording lacks (under any namespace), with the channels of
    its type the review does not recognise."""
    types = channel_types(scanner)
    claimed = {
        c
        for c in (roles.twist, roles.status, roles.velocity_cmd, roles.decided, roles.position_cmd, roles.trajectory_cmd)
        if c is not None
    } | {c for c in (roles.states, roles.parameters, roles.pose) if c is not None}

    def others(kinds: tuple[str, ...]) -> str:
        found = sorted({scanner.channels[c].topic for c, t in types.items() if t in kinds and c not in claimed})
        if not found:
            return ""
        return f" (recorded of that type but not ik_node's: {', '.join(found[:5])} — renamed?)"

    notes = []
    for role, (topic, kinds, lost) in _EXPECTED.items():
        if getattr(roles, role) is None:
            notes.append(f"no {topic} topic ({' or '.join(kinds)}) in the recording: {lost}{others(kinds)}")
    interface = str(parameters.get("command_interface", "velocity"))
    outputs = _OUTPUTS.get(interface, _OUTPUTS["velocity"])
    if all(getattr(roles, role) is None for role, _, _ in outputs):
        named = " or ".join(topic for _, topic, _ in outputs)
        kinds = tuple({k for _, _, ks in outputs for k in ks})
        notes.append(
            f"no {named} topic in the recording (command_interface {interface}): no per-cycle q̇ — peak ‖q̇‖, "
            f"peak q̈, time above Δ and the per-cycle figures not computed{others(kinds)}"
        )
    elif interface == "velocity" and roles.velocity_cmd is None:  # q̇ from ~/joint_velocity: the commands are missing
        notes.append(
            f"no {VELOCITY_CMD.lstrip('/')} topic in the recording (command_interface velocity): the commands sent "
            f"are not in it; q̇ read from ~{DECIDED}{others((FLOAT64_ARRAY,))}"
        )
    return notes


class Checks:
    """Every check above, fed the blocks (and the joint states the pass read) of one run."""

    def __init__(self, setup: RunSetup) -> None:
        self._setup = setup
        self.pose = PoseCheck(setup)
        self.rate = RateCheck(setup)

    def states(self, block: Block, index: NDArray[np.intp], q: Array, roles: Roles) -> None:
        """The joint states of ``block`` the pass read (``index``, positions ``q`` in the model's order)."""
        if roles.pose is not None:  # only a recording with ee_pose is checked
            self.pose.states(block, index, q)

    def add(self, block: Block, roles: Roles, scanner: Scanner) -> None:
        """A block, after the pass has read its joint states (:meth:`states`)."""
        if roles.pose is not None:
            self.pose.poses(block, np.flatnonzero(block.channel == roles.pose), scanner.channels[roles.pose].topic)
        output = roles.cycle_output
        if output is not None:
            self.rate.add(block, output, scanner.channels[output].topic)

    def notes(self, roles: Roles, scanner: Scanner) -> list[str]:
        return [*self.pose.notes(), *self.rate.notes(), *missing_topics(roles, scanner, self._setup.parameters)]
