"""Hand-rolled CDR for the messages ik_node handles every cycle at up to 1 kHz.

rclpy's (de)serialization costs ~7 µs for a Twist or a Float64MultiArray and ~12 µs for a JointState through
Python message objects; these layouts are a ``struct`` call (~0.5 µs). Little-endian XCDR1 only; the bytes
are those of ``rclpy.serialization.serialize_message`` except that alignment padding is zeroed (rclpy leaves
whatever its buffer held there; the tests compare every other byte).

A little-endian message that does not decode is refused here (:class:`MalformedMessageError`, with the reason),
before any per-element work: a byte cap, a cap on the name count, and the count checked against the bytes
left, so a 100 000-entry JointState costs a microsecond, not 70 ms. It is never handed to rclpy, whose Fast
CDR type support prints "sequence size exceeds remaining buffer" to stderr for each such message (a plain
fprintf no logger can throttle). Only big-endian senders, which none of the tests' or ROS' own are, go
through rclpy (None here).
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

LITTLE_ENDIAN = b"\x00\x01\x00\x00"  # CDR_LE encapsulation header
_U32 = struct.Struct("<I")
_LITTLE_F8 = np.dtype("<f8")  # numpy's float64 dtype itself on a little-endian host (compared with ``is``)
_TWIST = struct.Struct("<6d")
_TWIST_SIZE = 4 + _TWIST.size
#: The largest JointState ik_node decodes (bytes): 1024 joints with 24-character names and all three arrays fit.
MAX_STATE_BYTES = 64 * 1024
#: The most joint names a JointState may carry (a robot's, with some spare: grippers, other arms).
MAX_NAMES = 1024
#: The largest TwistStamped (bytes): a frame id of up to ~4000 characters.
MAX_TWIST_BYTES = 4096


class MalformedMessageError(ValueError):
    """A little-endian message that is not what its type says (truncated, oversized, a bad string)."""


BIG_ENDIAN = b"\x00\x00"  # CDR_BE: the only other encapsulation rclpy is handed (None from the decoders)


def little_endian(data: bytes) -> bool:
    """True for little-endian CDR, False for big-endian; anything else is no CDR at all (MalformedMessageError)."""
    kind = data[:2]
    if kind == LITTLE_ENDIAN[:2]:
        return True
    if kind == BIG_ENDIAN:
        return False
    raise MalformedMessageError(f"not a CDR message (encapsulation {kind.hex() or 'missing'})")


def decode_twist(data: bytes) -> tuple[float, ...] | None:
    """(vx, vy, vz, ωx, ωy, ωz) of a serialized geometry_msgs/Twist; None for big-endian CDR.

    Raises:
        MalformedMessageError: little-endian bytes of another length than a Twist's.
    """
    if not little_endian(data):
        return None
    if len(data) != _TWIST_SIZE:
        raise MalformedMessageError(f"a Twist is {_TWIST_SIZE} bytes, got {len(data)}")
    return _TWIST.unpack_from(data, 4)


def decode_twist_stamped(data: bytes) -> tuple[tuple[float, ...], str] | None:
    """(the twist, frame_id) of a serialized geometry_msgs/TwistStamped; None for big-endian CDR.

    Raises:
        MalformedMessageError: little-endian bytes that are not a TwistStamped.
    """
    if not little_endian(data):
        return None
    if not 20 <= len(data) <= MAX_TWIST_BYTES:
        raise MalformedMessageError(f"a TwistStamped is 20 to {MAX_TWIST_BYTES} bytes here, got {len(data)}")
    length = _U32.unpack_from(data, 12)[0]  # header: stamp (sec, nanosec), frame_id; offsets from byte 4
    end = 16 + length
    if length == 0 or end > len(data) or data[end - 1] != 0:
        raise MalformedMessageError("a TwistStamped's frame_id is truncated or not terminated")
    offset = end + (-(end - 4) % 8)
    if offset + _TWIST.size > len(data):
        raise MalformedMessageError(f"a TwistStamped is truncated ({len(data)} bytes)")
    try:
        frame = data[16 : end - 1].decode()
    except UnicodeDecodeError:
        raise MalformedMessageError("a TwistStamped's frame_id is not UTF-8") from None
    return _TWIST.unpack_from(data, offset), frame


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
    """Names and positions of a serialized sensor_msgs/JointState; None for big-endian CDR.

    A driver sends the same names every time: their bytes are compared with the last message's and, when
    equal, the decoded list is reused, so a message costs two slices and one ``struct`` call.

    Raises (from :meth:`decode`):
        MalformedMessageError: little-endian bytes that are not a JointState, or above :data:`MAX_STATE_BYTES` or
            :data:`MAX_NAMES` (checked before any per-name work).
    """

    def __init__(self) -> None:
        self._names_at = -1
        self._names_bytes = b""
        self._names: list[str] = []

    def names_layout(self) -> tuple[int, bytes, list[str]]:
        """The cached names: (their offset, their bytes, count included, the names) of the last message whose names
        were decoded (``-1, b"", []`` before any); a message with these bytes at this offset has these names."""
        return self._names_at, self._names_bytes, self._names

    def decode(self, data: bytes) -> tuple[list[str], tuple[float, ...]] | None:
        if not little_endian(data):
            return None
        if len(data) > MAX_STATE_BYTES:
            raise MalformedMessageError(f"{len(data)} bytes: more than the {MAX_STATE_BYTES} a JointState may have here")
        decoded = self._decode(data)
        if decoded is None:
            raise MalformedMessageError(f"not a JointState: truncated or malformed ({len(data)} bytes)")
        return decoded

    def _decode(self, data: bytes) -> tuple[list[str], tuple[float, ...]] | None:
        try:
            # header: stamp (sec, nanosec) then frame_id; offsets below count from the CDR payload at byte 4
            offset = 12 + 4 + _U32.unpack_from(data, 12)[0]
            offset += -(offset - 4) % 4
            start = offset
            cached = self._names_bytes
            if start == self._names_at and data[start : start + len(cached)] == cached:
                names, offset = self._names, start + len(cached)
            else:
                count = _U32.unpack_from(data, offset)[0]
                if count > MAX_NAMES or 8 * count > len(data) - offset:  # a name takes at least 8 bytes
                    return None
                offset += 4
                names = []
                for _ in range(count):
                    length = _U32.unpack_from(data, offset)[0]
                    if length == 0 or offset + 4 + length > len(data) or data[offset + 3 + length] != 0:
                        return None
                    names.append(data[offset + 4 : offset + 3 + length].decode())
                    offset += 4 + length
                    offset += -(offset - 4) % 4
                self._names_at, self._names_bytes, self._names = start, data[start:offset], names
            arrays = []
            for _ in range(3):  # position, velocity, effort: all of them, so a truncated message is refused
                offset += -(offset - 4) % 4
                count = _U32.unpack_from(data, offset)[0]
                offset += 4
                if count:
                    offset += -(offset - 4) % 8
                if count > (len(data) - offset) // 8:
                    return None
                arrays.append((offset, count))
                offset += 8 * count
            if offset > len(data):  # trailing bytes are allowed (rclpy's own output has some), truncation not
                return None
            at, count = arrays[0]
            return names, struct.unpack_from(f"<{count}d", data, at)
        except (struct.error, UnicodeDecodeError, IndexError):
            return None
