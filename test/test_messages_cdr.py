"""The one CDR decoder (gdls_ik.messages.cdr) against its oracle, rclpy's own (de)serializer: random messages in
both byte orders, truncated at every byte, oversized, and garbage."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from cdr_writer import big_endian_state, big_endian_twist
from geometry_msgs.msg import Twist, TwistStamped
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String

from gdls_ik.control.status import STATUS_LABEL
from gdls_ik.messages.cdr import (
    MAX_NAMES,
    MAX_STATE_BYTES,
    Float64ArrayEncoder,
    JointStateDecoder,
    MalformedMessageError,
    decode_string,
    decode_twist,
    decode_twist_stamped,
    encode_string,
)
from gdls_ik.ros.conversions import twist_message


@pytest.mark.parametrize("label", ["", "x", "ab", "abc", "abcd", STATUS_LABEL])
@pytest.mark.parametrize("size", [0, 1, 6, 7, 17])
def test_float64_array_encoding_matches_rclpy(label, size, rng):
    values = rng.normal(size=size).tolist()
    if size:
        values[0] = float("nan")  # any bit pattern goes through
    message = Float64MultiArray(data=values)
    if label:
        message.layout.dim = [MultiArrayDimension(label=label, size=size, stride=size)]
    reference = bytearray(serialize_message(message))
    encoder = Float64ArrayEncoder(size, label)
    mine = encoder.encode(values)
    assert len(mine) == len(reference)
    for i in encoder.padding:  # rclpy leaves its buffer's old bytes in the padding; everything else must match
        reference[i] = 0
    assert mine == bytes(reference)
    back = deserialize_message(mine, Float64MultiArray)
    np.testing.assert_array_equal(back.data, values)
    assert [d.label for d in back.layout.dim] == ([label] if label else [])


@pytest.mark.parametrize("size", [1, 6, 7])
def test_float64_array_encoding_is_the_same_for_every_kind_of_input(size, rng):
    """Lists, float64 vectors (the bytes copied), strided views, float32 and big-endian arrays: one encoding."""
    values = rng.normal(size=size)
    values[0] = -0.0
    encoder = Float64ArrayEncoder(size, STATUS_LABEL)
    reference = encoder.encode(values.tolist())
    wide = np.repeat(values, 2)
    for given in (values, wide[::2], values.astype(">f8"), np.asfortranarray(values), tuple(values.tolist())):
        assert encoder.encode(given) == reference
    assert encoder.encode(values.astype(np.float32)) == encoder.encode(values.astype(np.float32).tolist())
    for wrong in (np.zeros(size + 1), np.zeros((1, size)), [0.0] * (size + 1)):
        with pytest.raises(struct.error):
            encoder.encode(wrong)


def test_twist_decoding_matches_rclpy(rng):
    for _ in range(500):
        values = rng.normal(size=6) * 10.0 ** rng.integers(-300, 300, size=6)
        data = serialize_message(twist_message(values))
        assert decode_twist(data) == tuple(values)
        native = deserialize_message(data, Twist)
        assert decode_twist(data) == (
            native.linear.x,
            native.linear.y,
            native.linear.z,
            native.angular.x,
            native.angular.y,
            native.angular.z,
        )
    for bad in (data[:-1], data + b"\x00" * 8, data[:4]):  # little-endian and not a Twist: refused here, not by rclpy
        with pytest.raises(MalformedMessageError, match="a Twist is 52 bytes"):
            decode_twist(bad)


def test_twist_stamped_decoding_matches_rclpy(rng):
    for frame in ("", "tool0", "a_much_longer_frame_name/with/slashes", "ü"):
        message = TwistStamped()
        message.header.frame_id = frame
        values = rng.normal(size=6)
        message.twist = twist_message(values)
        data = serialize_message(message)
        assert decode_twist_stamped(data) == (tuple(values), frame)
        for cut in range(len(data)):
            try:
                decode_twist_stamped(data[:cut])
            except MalformedMessageError:
                continue
            deserialize_message(data[:cut], TwistStamped)  # decoded only what rclpy would decode too
    with pytest.raises(MalformedMessageError, match="4096"):
        decode_twist_stamped(b"\x00\x01\x00\x00" + b"\x00" * 5000)


def _decoded_or_refused(decoder, data):
    try:
        return decoder.decode(data)
    except MalformedMessageError:
        return None


def test_joint_state_decoding_matches_rclpy_and_refuses_what_rclpy_refuses(rng):
    decoder = JointStateDecoder()
    for _ in range(400):
        names = ["j" * int(rng.integers(1, 9)) + str(k) for k in range(int(rng.integers(0, 9)))]
        message = JointState(
            name=names,
            position=rng.normal(size=int(rng.integers(0, 9))).tolist(),
            velocity=rng.normal(size=int(rng.integers(0, 3))).tolist(),
            effort=rng.normal(size=int(rng.integers(0, 3))).tolist(),
        )
        message.header.frame_id = "f" * int(rng.integers(0, 7))
        data = serialize_message(message)
        for _ in range(2):  # the second time through the cached names
            decoded = decoder.decode(data)
            assert decoded is not None and decoded[0] == names and list(decoded[1]) == list(message.position)
        for cut in range(len(data)):  # a truncated message is refused unless rclpy itself would decode it
            if _decoded_or_refused(decoder, data[:cut]) is not None:
                deserialize_message(data[:cut], JointState)
    for _ in range(5000):
        garbage = rng.bytes(int(rng.integers(0, 120)))
        decoded = _decoded_or_refused(decoder, garbage)
        if decoded is not None:
            assert all(isinstance(n, str) for n in decoded[0])


def test_oversized_joint_states_are_refused_before_any_per_name_work():
    """A valid 100 000-entry JointState once cost ~70 ms of Python a message; now a length test refuses it."""
    big = JointState(name=[f"joint_{k}" for k in range(100_000)], position=[0.0] * 100_000)
    data = serialize_message(big)
    decoder = JointStateDecoder()
    with pytest.raises(MalformedMessageError, match=f"more than the {MAX_STATE_BYTES}"):
        decoder.decode(data)
    many = JointState(name=["j"] * (MAX_NAMES + 1), position=[0.0] * (MAX_NAMES + 1))  # small, but too many names
    with pytest.raises(MalformedMessageError, match=f"names: {MAX_NAMES + 1}, more than the {MAX_NAMES} names"):
        decoder.decode(serialize_message(many))
    claims = bytearray(serialize_message(JointState(name=["a", "b"], position=[0.0, 1.0])))
    claims[20:24] = (10_000).to_bytes(4, "little")  # says 10 000 names in a 60-byte message
    with pytest.raises(MalformedMessageError):
        decoder.decode(bytes(claims))


def random_state(rng, names: int | None = None) -> JointState:
    count = int(rng.integers(0, 9)) if names is None else names
    message = JointState(
        name=["j" * int(rng.integers(1, 9)) + str(k) for k in range(count)],
        position=rng.normal(size=int(rng.integers(0, 9)) if names is None else names).tolist(),
        velocity=rng.normal(size=int(rng.integers(0, 3))).tolist(),
        effort=rng.normal(size=int(rng.integers(0, 3))).tolist(),
    )
    message.header.frame_id = "f" * int(rng.integers(0, 7))
    return message


def test_big_endian_messages_decode_as_rclpy_decodes_them(rng):
    decoder = JointStateDecoder()
    for _ in range(300):
        message = random_state(rng)
        data = big_endian_state(message)
        for _ in range(2):  # the second time through the cached names
            names, positions = decoder.decode(data)
            assert names == list(message.name) and list(positions) == list(message.position)
        little = serialize_message(message)
        assert decoder.decode(little) == decoder.decode(data)  # the cache tells the byte orders apart
        for cut in range(len(data)):  # refused unless rclpy itself decodes the truncated bytes
            if _decoded_or_refused(decoder, data[:cut]) is not None:
                deserialize_message(data[:cut], JointState)
    for frame in (None, "", "tool0", "ü"):
        values = tuple((rng.normal(size=6) * 10.0 ** rng.integers(-300, 300, size=6)).tolist())
        data = big_endian_twist(values, frame)
        if frame is None:
            assert decode_twist(data) == values
        else:
            assert decode_twist_stamped(data) == (values, frame)


def test_big_endian_joint_states_meet_every_refusal_of_little_endian_ones():
    """A big-endian JointState once skipped the byte cap and went to rclpy and the name matcher (~300 ms for 6 MB)."""
    decoder = JointStateDecoder()
    big = JointState(name=[f"joint_{k}" for k in range(10_000)], position=[0.0] * 10_000)
    for data in (serialize_message(big), big_endian_state(big)):
        with pytest.raises(MalformedMessageError, match=f"more than the {MAX_STATE_BYTES}"):
            decoder.decode(data)
    many = JointState(name=["j"] * (MAX_NAMES + 1), position=[0.0] * (MAX_NAMES + 1))
    for data in (serialize_message(many), big_endian_state(many)):
        with pytest.raises(MalformedMessageError, match=f"names: {MAX_NAMES + 1}, more than the {MAX_NAMES} names"):
            decoder.decode(data)
    claims = bytearray(big_endian_state(JointState(name=["a", "b"], position=[0.0, 1.0])))
    claims[20:24] = (10_000).to_bytes(4, "big")  # says 10 000 names in a 60-byte message
    with pytest.raises(MalformedMessageError, match="truncated or malformed"):  # a count no such message holds
        decoder.decode(bytes(claims))
    for wrong in (b"\x00\x02\x00\x00" + bytes(claims[4:]), b"\x00", b""):  # XCDR2, no header: no plain CDR at all
        with pytest.raises(MalformedMessageError, match="not a CDR message"):
            decoder.decode(wrong)


def test_garbage_in_either_byte_order_is_refused_or_decoded_as_rclpy_decodes_it(rng):
    decoder = JointStateDecoder()
    for _ in range(3000):
        header = (b"\x00\x01\x00\x00", b"\x00\x00\x00\x00")[int(rng.integers(2))]
        garbage = header + rng.bytes(int(rng.integers(0, 120)))
        decoded = _decoded_or_refused(decoder, garbage)
        if decoded is not None:
            native = deserialize_message(garbage, JointState)
            assert list(native.name) == decoded[0] and list(native.position) == pytest.approx(list(decoded[1]), nan_ok=True)


def test_strings_decode_as_rclpy_decodes_them_and_oversized_ones_are_refused_first():
    for text in ("", "<robot/>", "ü" * 100):
        data = serialize_message(String(data=text))
        assert encode_string(text) == data  # the encoder gives rclpy's bytes
        assert decode_string(data, 1 << 20) == text
        for cut in range(len(data)):
            with pytest.raises(MalformedMessageError):
                decode_string(data[:cut], 1 << 20)
    with pytest.raises(MalformedMessageError, match="more than the 100"):
        decode_string(serialize_message(String(data="x" * 200)), 100)


def test_a_message_of_the_last_ones_length_and_names_but_other_arrays_is_read_as_it_is(rng):
    """The decoder reuses the last layout only when the array counts are the last ones: the same bytes' worth
    of arrays split otherwise between position, velocity and effort are read afresh, as rclpy reads them."""
    names = [f"joint_{k}" for k in range(6)]
    decoder = JointStateDecoder()
    splits = [(6, 0, 0), (0, 6, 0), (3, 3, 0), (0, 0, 6), (2, 2, 2), (6, 0, 0)]
    for write in (serialize_message, big_endian_state):  # one byte order after the other: the layout is reused
        for _ in range(3):
            for split in splits:
                message = JointState(name=names, position=rng.normal(size=split[0]).tolist())
                message.velocity, message.effort = rng.normal(size=split[1]).tolist(), rng.normal(size=split[2]).tolist()
                data = write(message)
                native = deserialize_message(data, JointState)
                assert decoder.decode(data) == (names, tuple(native.position))


def test_header_stamps_are_rclpys_in_either_byte_order(rng):
    from gdls_ik.messages.cdr import header_stamp_ns

    for _ in range(200):
        message = random_state(rng)
        message.header.stamp.sec = int(rng.integers(0, 2**31))  # the test's big-endian writer has no negative sec
        message.header.stamp.nanosec = int(rng.integers(0, 10**9))
        for data in (serialize_message(message), big_endian_state(message)):
            native = deserialize_message(data, JointState).header.stamp
            assert header_stamp_ns(data) == native.sec * 1_000_000_000 + native.nanosec
    before_epoch = JointState()
    before_epoch.header.stamp.sec, before_epoch.header.stamp.nanosec = -3, 5
    assert header_stamp_ns(serialize_message(before_epoch)) == -3 * 1_000_000_000 + 5  # sec is signed
    for unreadable in (b"", b"\x00\x01\x00\x00" + bytes(7), b"\x00\x02\x00\x00" + bytes(20)):  # short, or XCDR2
        assert header_stamp_ns(unreadable) == 0


def test_too_many_names_are_refused_for_that_in_either_byte_order():
    """2000 names (39 kB, under the byte cap) were refused as "not a JointState: truncated or malformed": the
    decoder turned the names limit's refusal into that, in both byte orders."""
    many = JointState(name=[f"n{k:04d}" for k in range(2000)], position=[0.0] * 2000)
    for data in (serialize_message(many), big_endian_state(many)):
        assert len(data) < MAX_STATE_BYTES
        with pytest.raises(MalformedMessageError, match=f"names: 2000, more than the {MAX_NAMES} names") as refused:
            JointStateDecoder().decode(data)
        assert "truncated or malformed" not in str(refused.value)
    with pytest.raises(MalformedMessageError, match="truncated or malformed"):  # 100 bytes cannot hold 2000 names
        JointStateDecoder().decode(big_endian_state(many)[:100])
