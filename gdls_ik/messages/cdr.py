"""The one CDR decoder (and the Float64MultiArray encoder) of the messages ik_node handles every cycle.

Own code, not a library's, because of what it must refuse cheaply: rclpy's deserialization costs ~7 µs for a
Twist and ~12 µs for a JointState through Python message objects, and for a 6 MB JointState ~300 ms of
deserializer and per-name Python before anything can refuse it; these layouts are a ``struct`` call (~0.5 µs).
rclpy's ``deserialize_message`` is this module's test oracle (random, truncated, oversized, garbage bytes).

Plain CDR (XCDR1) in either byte order — encapsulation ``00 01`` (little-endian, what every ROS 2 sender
writes on this hardware) or ``00 00`` (big-endian): one decoder, the byte order a parameter of its ``struct``
formats, so every refusal holds for both. Offsets count from byte 0; alignment is relative to the payload at
byte 4. A message that does not decode is refused (:class:`MalformedMessageError`, with the reason) before
any per-element work: a byte cap, a cap on the name count, and each count checked against the bytes left, so
a 100 000-entry JointState costs a microsecond. Nothing is ever handed to rclpy's Fast CDR type support, which
prints "sequence size exceeds remaining buffer" to stderr for each bad message (a plain fprintf no logger
can throttle).

The same walk also gives a recording's review where each message's numbers are (:func:`message_layout`:
value offsets and the bytes every message of that layout shares, for numpy gathers over a chunk of messages)
and decodes the messages that match no such template (:func:`decode_values`), for every type a recording
holds in bulk: Twist, TwistStamped, JointState, Float64MultiArray and a one-point JointTrajectory.

Encoding (the outputs) is little-endian only: the bytes of ``rclpy.serialization.serialize_message`` except that
alignment padding is zeroed (rclpy leaves whatever its buffer held there; the tests compare every other byte).
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

LITTLE_ENDIAN = b"\x00\x01\x00\x00"  # CDR_LE encapsulation header
BIG_ENDIAN = b"\x00\x00\x00\x00"  # CDR_BE encapsulation header
_ORDERS = {LITTLE_ENDIAN[:2]: "<", BIG_ENDIAN[:2]: ">"}  # the encapsulation's first two bytes → struct's byte order
_U32 = {order: struct.Struct(f"{order}I") for order in _ORDERS.values()}
_TWIST = {order: struct.Struct(f"{order}6d") for order in _ORDERS.values()}
_TWIST_SIZE = 4 + 48
_STAMP = {order: struct.Struct(f"{order}iI") for order in _ORDERS.values()}  # std_msgs/Header's stamp: sec, nanosec
_LITTLE_F8 = np.dtype("<f8")  # numpy's float64 dtype itself on a little-endian host (compared with ``is``)
#: The largest JointState ik_node decodes (bytes): 1024 joints with 24-character names and all three arrays fit.
MAX_STATE_BYTES = 64 * 1024
#: The most joint names a JointState may carry (a robot's, with some spare: grippers, other arms).
MAX_NAMES = 1024
#: The largest TwistStamped (bytes): a frame id of up to ~4000 characters.
MAX_TWIST_BYTES = 4096


TWIST = "geometry_msgs/msg/Twist"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
JOINT_STATE = "sensor_msgs/msg/JointState"
FLOAT64_ARRAY = "std_msgs/msg/Float64MultiArray"
JOINT_TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"
#: The message types :func:`message_layout` reads.
KINDS = (TWIST, TWIST_STAMPED, JOINT_STATE, FLOAT64_ARRAY, JOINT_TRAJECTORY)


class MalformedMessageError(ValueError):
    """Bytes that are not what their type says (no CDR, truncated, oversized, a bad string)."""


class _OverLimitError(MalformedMessageError):
    """A message over a limit of this module (:data:`MAX_NAMES`): refused (a MalformedMessageError to callers)
    with that limit as its reason, never with the generic "truncated or malformed" one."""


def byte_order(data: bytes) -> str:
    """``"<"`` for little-endian CDR, ``">"`` for big-endian; anything else is no plain CDR (MalformedMessageError)."""
    try:
        return _ORDERS[data[:2]]
    except KeyError:
        raise MalformedMessageError(f"not a CDR message (encapsulation {data[:2].hex() or 'missing'})") from None


def header_stamp_ns(data: bytes) -> int:
    """The ``header.stamp`` (ns) at the start of a serialized stamped message; 0 if it cannot be read (no plain
    CDR, or too short). ``stamp.sec`` is signed: the result may be negative."""
    order = _ORDERS.get(data[:2])
    if order is None or len(data) < 12:
        return 0
    sec, nanosec = _STAMP[order].unpack_from(data, 4)
    return int(sec) * 1_000_000_000 + int(nanosec)


def decode_twist(data: bytes) -> tuple[float, ...]:
    """(vx, vy, vz, ωx, ωy, ωz) of a serialized geometry_msgs/Twist.

    Raises:
        MalformedMessageError: bytes of another length than a Twist's, or no CDR.
    """
    order = byte_order(data)
    if len(data) != _TWIST_SIZE:
        raise MalformedMessageError(f"a Twist is {_TWIST_SIZE} bytes, got {len(data)}")
    return _TWIST[order].unpack_from(data, 4)


def _string(data: bytes, offset: int, order: str, what: str) -> tuple[str, int]:
    """The CDR string at ``offset`` (4-aligned already) and the offset after it."""
    if offset + 4 > len(data):
        raise MalformedMessageError(f"{what} is truncated ({len(data)} bytes)")
    length = _U32[order].unpack_from(data, offset)[0]
    end = offset + 4 + length
    if length == 0 or end > len(data) or data[end - 1] != 0:
        raise MalformedMessageError(f"{what} is truncated or not terminated")
    try:
        return data[offset + 4 : end - 1].decode(), end
    except UnicodeDecodeError:
        raise MalformedMessageError(f"{what} is not UTF-8") from None


def decode_twist_stamped(data: bytes) -> tuple[tuple[float, ...], str]:
    """(the twist, frame_id) of a serialized geometry_msgs/TwistStamped.

    Raises:
        MalformedMessageError: bytes that are not a TwistStamped, or above :data:`MAX_TWIST_BYTES`.
    """
    order = byte_order(data)
    if not 20 <= len(data) <= MAX_TWIST_BYTES:
        raise MalformedMessageError(f"a TwistStamped is 20 to {MAX_TWIST_BYTES} bytes here, got {len(data)}")
    frame, _, at = _twist_stamped(data, order)
    return _TWIST[order].unpack_from(data, at), frame


def _twist_stamped(data: bytes, order: str) -> tuple[str, int, int]:
    """(frame_id, the offset after it, the offset of the twist) of a TwistStamped."""
    frame, end = _string(data, 12, order, "a TwistStamped's frame_id")  # after header.stamp (sec, nanosec)
    at = end + (-(end - 4) % 8)
    if at + 48 > len(data):
        raise MalformedMessageError(f"a TwistStamped is truncated ({len(data)} bytes)")
    return frame, end, at


_POSE = {order: struct.Struct(f"{order}7d") for order in _ORDERS.values()}


def decode_pose_stamped(data: bytes) -> tuple[tuple[float, float, float], tuple[float, float, float, float], str]:
    """(position x, y, z; orientation x, y, z, w; frame_id) of a serialized geometry_msgs/PoseStamped.

    Raises:
        MalformedMessageError: bytes that are not a PoseStamped, or above :data:`MAX_TWIST_BYTES` (the same
            bound as a TwistStamped's: a header and seven doubles).
    """
    order = byte_order(data)
    if not 20 <= len(data) <= MAX_TWIST_BYTES:
        raise MalformedMessageError(f"a PoseStamped is 20 to {MAX_TWIST_BYTES} bytes here, got {len(data)}")
    frame, end = _string(data, 12, order, "a PoseStamped's frame_id")  # after header.stamp (sec, nanosec)
    offset = end + (-(end - 4) % 8)
    if offset + 56 > len(data):
        raise MalformedMessageError(f"a PoseStamped is truncated ({len(data)} bytes)")
    x, y, z, qx, qy, qz, qw = _POSE[order].unpack_from(data, offset)
    return (x, y, z), (qx, qy, qz, qw), frame


def encode_string(text: str) -> bytes:
    """``std_msgs/msg/String(data=text)`` serialized as rclpy would (little-endian: header, u32 length with the
    NUL, the UTF-8 bytes, the NUL)."""
    data = text.encode()
    return LITTLE_ENDIAN + struct.pack("<I", len(data) + 1) + data + b"\x00"


def decode_string(data: bytes, max_bytes: int) -> str:
    """The text of a serialized std_msgs/String of at most ``max_bytes`` (checked before anything is decoded).

    Raises:
        MalformedMessageError: bytes that are not a String, or more than ``max_bytes``.
    """
    order = byte_order(data)
    if len(data) > max_bytes:
        raise MalformedMessageError(f"{len(data)} bytes: more than the {max_bytes} a String may have here")
    return _string(data, 4, order, "a String")[0]


class Float64ArrayEncoder:
    """Serializes std_msgs/Float64MultiArray with ``size`` values and an optional one-dimension layout label."""

    def __init__(self, size: int, label: str = "") -> None:
        body = bytearray()
        #: Offsets of the alignment padding bytes in the encoded message (zero here, arbitrary from rclpy).
        self.padding: list[int] = []

        def align(n: int) -> None:
            pad = -len(body) % n
            self.padding.extend(range(4 + len(body), 4 + len(body) + pad))
            body.extend(b"\x00" * pad)

        if label:
            encoded = label.encode() + b"\x00"
            body += struct.pack("<II", 1, len(encoded)) + encoded  # layout.dim: one MultiArrayDimension
            align(4)
            body += struct.pack("<II", size, size)  # size, stride
        else:
            body += struct.pack("<I", 0)
        align(4)
        body += struct.pack("<II", 0, size)  # layout.data_offset, data length
        align(8)  # also for no values: Fast CDR pads the message the same way
        self._prefix = LITTLE_ENDIAN + bytes(body)
        self._values = struct.Struct(f"<{size}d")
        self._shape = (size,)
        self.size = size

    def encode(self, values: Sequence[float] | NDArray[np.float64]) -> bytes:
        # A little-endian float64 vector's own bytes are the CDR values: 0.1 µs instead of pack(*array)'s ~1 µs
        # (iterating an ndarray makes a numpy scalar per value). Any other input is packed (and checked) by struct.
        if type(values) is np.ndarray and values.dtype is _LITTLE_F8 and values.shape == self._shape:
            return self._prefix + values.tobytes()
        return self._prefix + self._values.pack(*values)


class JointStateDecoder:
    """Names and positions of a serialized sensor_msgs/JointState, in either byte order.

    A message equal to the last one decoded gives the same names and positions objects (one comparison of
    bytes). A driver sends the same names every time, and the same array lengths: when a message has the last one's
    length and names' bytes (and byte order), the decoded names are reused and one ``struct`` call reads the
    three array counts and the positions where the last message had them; the counts are checked to be the
    last ones, else the full walk (the one :func:`message_layout` makes) decides.

    Raises (from :meth:`decode`):
        MalformedMessageError: bytes that are not a JointState, or above :data:`MAX_STATE_BYTES` or
            :data:`MAX_NAMES` (checked before any per-name work).
    """

    def __init__(self) -> None:
        self._names_key: tuple[str, int] = ("", -1)  # byte order and offset of the cached names
        self._names_bytes = b""
        self._names: list[str] = []
        self._positions: dict[tuple[str, int], struct.Struct] = {}
        #: The last layout after the names: (byte order, names' end, message length), the struct reading the three
        #: counts and the positions from the names' end, and the counts it must find.
        self._tail: tuple[tuple[str, int, int], struct.Struct, tuple[int, int, int]] | None = None
        #: The last message decoded and what it gave (bytes equal to it give the same, at one comparison).
        self._last: tuple[bytes, tuple[list[str], tuple[float, ...]]] | None = None

    def decode(self, data: bytes) -> tuple[list[str], tuple[float, ...]]:
        last = self._last
        if last is not None and data == last[0]:  # a driver repeating itself (an arm at rest, no stamp)
            return last[1]
        order = byte_order(data)
        if len(data) > MAX_STATE_BYTES:
            raise MalformedMessageError(f"{len(data)} bytes: more than the {MAX_STATE_BYTES} a JointState may have here")
        decoded = self._decode(data, order)
        if decoded is None:
            raise MalformedMessageError(f"not a JointState: truncated or malformed ({len(data)} bytes)")
        self._last = (data, decoded)
        return decoded

    def _decode(self, data: bytes, order: str) -> tuple[list[str], tuple[float, ...]] | None:
        try:
            start = 12 + 4 + _U32[order].unpack_from(data, 12)[0]  # header: stamp (sec, nanosec) then frame_id
        except struct.error:
            return None
        start += -(start - 4) % 4
        cached = self._names_bytes
        tail = self._tail
        names_end = start + len(cached)
        if (
            tail is not None
            and tail[0] == (order, names_end, len(data))
            and (order, start) == self._names_key
            and data[start:names_end] == cached
        ):
            values = tail[1].unpack_from(data, names_end)
            count, rest = tail[2][0], tail[2][1:]
            if values[0] == count and values[1 + count :] == rest:
                return self._names, values[1 : 1 + count]
        try:
            names, arrays, names_end = _joint_state(_Cursor(data, order, 12))
        except _OverLimitError:
            raise  # its own reason (too many names), in either byte order
        except MalformedMessageError:
            return None
        self._names_key, self._names_bytes, self._names = (order, start), data[start:names_end], names
        self._tail = self._tail_layout(order, names_end, len(data), arrays)
        at, count = arrays[0]
        positions = self._positions.get((order, count))
        if positions is None:
            if len(self._positions) > 64:  # a sender cycling through lengths does not grow the cache
                self._positions.clear()
            positions = self._positions[(order, count)] = struct.Struct(f"{order}{count}d")
        return names, positions.unpack_from(data, at)

    @staticmethod
    def _tail_layout(
        order: str, names_end: int, size: int, arrays: list[tuple[int, int]]
    ) -> tuple[tuple[str, int, int], struct.Struct, tuple[int, int, int]]:
        """The struct that reads, from ``names_end``, each array's count and the positions of ``arrays`` (offset
        and count of position, velocity and effort, as the full walk found them): what ``_tail`` holds."""
        fields, at = [order], names_end
        for k, (values_at, count) in enumerate(arrays):
            count_at = at + (-(at - 4) % 4)  # the count, 4-aligned; its values 8-aligned after it (when any)
            fields.append(f"{count_at - at}xI{values_at - count_at - 4}x")
            fields.append(f"{count}d" if k == 0 else f"{8 * count}x")
            at = values_at + 8 * count
        counts = (arrays[0][1], arrays[1][1], arrays[2][1])
        return (order, names_end, size), struct.Struct("".join(fields)), counts


class _Cursor:
    """A walk through one plain-CDR message from byte ``offset`` in byte order ``order``, each count checked
    against the bytes left before anything is read. Notes the byte ranges it read into ``ranges`` when given
    one (alignment padding is not read: writers leave it as it happens to be)."""

    __slots__ = ("_u32", "data", "offset", "order", "ranges")

    def __init__(self, data: bytes, order: str, offset: int, ranges: list[tuple[int, int]] | None = None) -> None:
        self.data, self.order, self.offset, self.ranges = data, order, offset, ranges
        self._u32 = _U32[order]

    def u32(self, what: str) -> int:
        at = self.offset + (-(self.offset - 4) % 4)
        if at + 4 > len(self.data):
            raise MalformedMessageError(f"{what} is truncated ({len(self.data)} bytes)")
        if self.ranges is not None:
            self.ranges.append((at, at + 4))
        self.offset = at + 4
        return int(self._u32.unpack_from(self.data, at)[0])

    def string(self, what: str) -> str:
        at = self.offset + (-(self.offset - 4) % 4)
        text, self.offset = _string(self.data, at, self.order, what)
        if self.ranges is not None:
            self.ranges.append((at, self.offset))
        return text

    def strings(self, what: str) -> list[str]:
        """A sequence of strings, refused when it cannot fit (a string and what follows it take at least 8
        bytes) or above :data:`MAX_NAMES` (:class:`_OverLimitError`, which a JointState's decoder keeps)."""
        count = self.u32(what)
        if 8 * count > len(self.data) - self.offset:  # a count no message this long holds: malformed
            raise MalformedMessageError(f"{what}: {count} strings in a message of {len(self.data)} bytes")
        if count > MAX_NAMES:  # they may well be there: refused for what it is
            raise _OverLimitError(f"{what}: {count}, more than the {MAX_NAMES} names a message may have here")
        return [self.string(what) for _ in range(count)]

    def doubles(self, what: str) -> tuple[int, int]:
        """(offset, count) of a float64 sequence: its count is read (and noted), its values only skipped."""
        count = self.u32(what)
        at = self.offset + (-(self.offset - 4) % 8) if count else self.offset
        if count > (len(self.data) - at) // 8:
            raise MalformedMessageError(f"{what} is truncated ({len(self.data)} bytes)")
        self.offset = at + 8 * count
        return at, count


def _joint_state(cursor: _Cursor) -> tuple[list[str], list[tuple[int, int]], int]:
    """(names, (offset, count) of position, velocity and effort, the offset after the names) of a JointState
    from its header's frame_id (``cursor`` at byte 12). All three arrays are walked, so a truncated message is
    refused; trailing bytes are allowed (rclpy's own output has some)."""
    cursor.string("a JointState's frame_id")
    names = cursor.strings("a JointState's names")
    names_end = cursor.offset
    return names, [cursor.doubles("a JointState's arrays") for _ in range(3)], names_end


@dataclass(frozen=True)
class Layout:
    """Where one message's numbers are: ``count`` float64 in byte order ``order`` from byte ``at``. ``key`` says
    what they are (the joint names of a JointState or JointTrajectory; the first layout label and the length of
    a Float64MultiArray; None for a twist), ``tag`` is a TwistStamped's frame id (else ''), and ``shared`` the
    byte ranges that every message of this layout has the same: all that was read but the header's stamp, the
    values and the padding."""

    order: str
    key: Any
    at: int
    count: int
    tag: str
    shared: list[tuple[int, int]]


def message_layout(kind: str, data: bytes) -> Layout:
    """The :class:`Layout` of a serialized message of type ``kind`` (one of :data:`KINDS`), either byte order.

    Raises:
        MalformedMessageError: bytes that are not such a message (for a JointTrajectory: one point with a
            velocity per joint; for a JointState: a position per name), or a kind this module does not read.
    """
    order = byte_order(data)
    shared = [(0, 4)]
    cursor = _Cursor(data, order, 4, shared)
    key: Any = None
    tag = ""
    if kind == TWIST:
        if len(data) != _TWIST_SIZE:
            raise MalformedMessageError(f"a Twist is {_TWIST_SIZE} bytes, got {len(data)}")
        at, count = 4, 6
    elif kind == TWIST_STAMPED:
        tag, end, at = _twist_stamped(data, order)
        shared.append((12, end))
        count = 6
    elif kind == FLOAT64_ARRAY:
        labels = []
        for _ in range(cursor.u32("a Float64MultiArray's layout")):
            labels.append(cursor.string("a Float64MultiArray's label"))
            cursor.u32("a Float64MultiArray's size"), cursor.u32("a Float64MultiArray's stride")
        cursor.u32("a Float64MultiArray's data_offset")
        at, count = cursor.doubles("a Float64MultiArray's data")
        key = (labels[0] if labels else "", count)
    elif kind == JOINT_STATE:
        cursor.offset = 12  # after header.stamp: sec, nanosec
        names, arrays, _ = _joint_state(cursor)
        at, count = arrays[0]
        if count != len(names):
            raise MalformedMessageError(f"a JointState with {len(names)} names and {count} positions")
        key = tuple(names)
    elif kind == JOINT_TRAJECTORY:  # one point (a streamed command): its velocities, by joint name
        cursor.offset = 12
        cursor.string("a JointTrajectory's frame_id")
        names = cursor.strings("a JointTrajectory's joint_names")
        if cursor.u32("a JointTrajectory's points") != 1:
            raise MalformedMessageError("not a one-point JointTrajectory")
        cursor.doubles("a JointTrajectory's positions")
        at, count = cursor.doubles("a JointTrajectory's velocities")
        if count != len(names):
            raise MalformedMessageError(f"a JointTrajectory with {len(names)} joints and {count} velocities")
        for what in ("accelerations", "effort"):
            cursor.doubles(f"a JointTrajectory's {what}")
        cursor.u32("a JointTrajectory's time_from_start"), cursor.u32("a JointTrajectory's time_from_start")
        key = tuple(names)
    else:
        raise MalformedMessageError(f"no layout for {kind}")
    return Layout(order, key, at, count, tag, shared)


def decode_values(kind: str, data: bytes) -> tuple[Layout, tuple[float, ...]]:
    """The :class:`Layout` of one message and its values.

    Raises:
        MalformedMessageError: as :func:`message_layout`.
    """
    layout = message_layout(kind, data)
    return layout, struct.unpack_from(f"{layout.order}{layout.count}d", data, layout.at)
