"""The lean MCAP writer (gdls_ik.recording.writer) against the mcap library: the same messages, summary and
metadata read back by mcap's seeking and streaming readers (CRCs checked), mcap_ros2's decoder and our reader."""

from __future__ import annotations

import io
import random

import pytest
from mcap.reader import NonSeekingReader, SeekingReader
from mcap.writer import CompressionType, Writer
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message

from gdls_ik.recording.format import MESSAGE_ENCODING, PROFILE, SCHEMA_ENCODING
from gdls_ik.recording.reader import read_recording
from gdls_ik.recording.writer import ChunkedWriter
from gdls_ik.ros.conversions import twist_message
from gdls_ik.ros.msg_definitions import message_definition

TYPES = ("geometry_msgs/msg/Twist", "std_msgs/msg/Float64MultiArray")


def _messages(count: int) -> list[tuple[int, int, bytes, int, int]]:
    """(channel 1 or 2, log_time, data, publish_time, sequence), times out of order now and then."""
    from std_msgs.msg import Float64MultiArray

    rng = random.Random(4)
    out = []
    for k in range(count):
        log_time = 1_700_000_000_000_000_000 + k * 1_000_000 + rng.randint(-3_000_000, 0)
        if k % 3:
            out.append((1, log_time, bytes(serialize_message(twist_message([1e-3 * k, 0, 0, 0, 0, 0.1]))), log_time, k))
        else:
            out.append((2, log_time, bytes(serialize_message(Float64MultiArray(data=[float(k)] * 6))), log_time - 5, k))
    return out


def _write(writer, messages, flush_every: int) -> None:
    writer.start(PROFILE, "test")
    for name in TYPES:
        writer.register_schema(name, SCHEMA_ENCODING, message_definition(name).encode())
    writer.register_channel("/twist_cmd", MESSAGE_ENCODING, 1)
    writer.register_channel("/command", MESSAGE_ENCODING, 2)
    writer.add_metadata("gdls_ik", {"robot": "irb2000", "run": "r"})
    for k, (channel, log_time, data, publish_time, sequence) in enumerate(messages):
        writer.add_message(channel, log_time, data, publish_time, sequence)
        if k % flush_every == flush_every - 1:
            writer.flush()
    writer.finish()


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_the_lean_writer_reads_back_like_the_mcap_librarys(tmp_path, compression):
    messages = _messages(2500)
    ours = io.BytesIO()
    _write(ChunkedWriter(ours, chunk_size=4096, compression=compression), messages, 700)
    kinds = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
    theirs = io.BytesIO()
    _write(Writer(theirs, chunk_size=4096, compression=kinds[compression]), messages, 700)

    def read(data: bytes):
        reader = SeekingReader(io.BytesIO(data), validate_crcs=True, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        in_file_order = reader.iter_messages(log_time_order=False)
        got = [(c.topic, m.log_time, m.publish_time, m.sequence, m.data) for _, c, m in in_file_order]
        decoded = [d.linear.x for _, _, _, d in reader.iter_decoded_messages(topics=["/twist_cmd"])]
        stats = summary.statistics
        counts = {summary.channels[c].topic: n for c, n in stats.channel_message_counts.items()}
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        streamed = [m.sequence for _, _, m in NonSeekingReader(io.BytesIO(data), validate_crcs=True).iter_messages()]
        return got, decoded, (stats.message_count, stats.message_start_time, stats.message_end_time), counts, metadata, streamed

    mine, reference = read(ours.getvalue()), read(theirs.getvalue())
    assert mine[0] == reference[0] and len(mine[0]) == 2500  # every message, its times and sequence, in file order
    for got, want in zip(mine[1:], reference[1:], strict=True):
        assert got == want
    summary = SeekingReader(io.BytesIO(ours.getvalue())).get_summary()
    assert summary is not None and len(summary.chunk_indexes) > 3
    assert {c.compression for c in summary.chunk_indexes} == {"" if compression == "none" else compression}
    path = tmp_path / "ours.mcap"
    path.write_bytes(ours.getvalue())
    recording = read_recording(path)  # the review's own reader: chunk CRCs checked, nothing damaged
    assert recording.complete and not recording.damage
    assert recording.topics["/twist_cmd"].count + recording.topics["/command"].count == 2500
    assert recording.metadata["robot"] == "irb2000"


def test_a_message_larger_than_a_chunk_gets_a_chunk_of_its_own_uncompressed(tmp_path):
    """A rogue 2 MB JointState must not cost the node's thread a zstd pass (~15 ms): stored as it came."""
    messages = _messages(40)
    huge = bytes(serialize_message(twist_message([0.5, 0, 0, 0, 0, 0]))) + bytes(20_000)  # trailing bytes: still a Twist
    at = 20
    _, log_time, _, publish_time, sequence = messages[at]
    messages[at] = (1, log_time, huge, publish_time, sequence)
    ours = io.BytesIO()
    _write(ChunkedWriter(ours, chunk_size=4096, compression="zstd"), messages, 1000)
    reader = SeekingReader(io.BytesIO(ours.getvalue()), validate_crcs=True)
    summary = reader.get_summary()
    assert summary is not None
    sizes = [(c.compression, c.uncompressed_size) for c in summary.chunk_indexes]
    assert [kind for kind, _ in sizes] == ["zstd", "", "zstd"]  # before it, it alone, after it
    assert sizes[1][1] > len(huge) and sizes[0][1] < 4096
    got = [(m.log_time, m.data) for _, _, m in reader.iter_messages(log_time_order=False)]
    assert got == [(m[1], m[2]) for m in messages]  # every message, in the order written
    path = tmp_path / "huge.mcap"
    path.write_bytes(ours.getvalue())
    recording = read_recording(path)
    assert recording.complete and not recording.damage
    assert recording.topics["/twist_cmd"].count == sum(m[0] == 1 for m in messages)


def test_a_stream_that_fails_raises_to_the_caller(tmp_path):
    class Full(io.RawIOBase):
        def writable(self) -> bool:
            return True

        def write(self, data) -> int:  # type: ignore[override]
            raise OSError(28, "No space left on device")

    writer = ChunkedWriter(Full(), chunk_size=64)  # type: ignore[arg-type]
    with pytest.raises(OSError, match="No space left"):
        writer.start(PROFILE, "test")


def _pending_messages(count: int, chunk_size: int) -> list[tuple[str, bytes, int | None]]:
    """What a node's cycles hand the recorder: (key, data, log_time), with every case the C path must treat like
    McapWriter.write (stamps valid, zero, negative, big-endian, too short to hold one) and the ones it must leave
    to it (a message over chunk_size)."""
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    rng = random.Random(7)
    out: list[tuple[str, bytes, int | None]] = []
    for k in range(count):
        log_time: int | None = 1_700_000_000_000_000_000 + k * 500_000 + rng.randint(-2_000_000, 0)
        roll = rng.random()
        if roll < 0.3:
            out.append(("twist_cmd", bytes(serialize_message(twist_message([1e-4 * k, 0, 0, 0, 0, 0]))), log_time))
        elif roll < 0.6:
            sec = rng.choice([0, 0, -1, -(2**31), 2**31 - 1, 1_700_000_000 + k])
            state = JointState(name=["a", "b"], position=[rng.random(), 0.5])
            state.header.stamp = Time(sec=sec, nanosec=rng.choice([0, 1, 999_999_999]))
            out.append(("joint_states", bytes(serialize_message(state)), log_time))
        elif roll < 0.8:
            out.append(("status", bytes(serialize_message(Float64MultiArray(data=[float(k)] * 19))), log_time))
        elif roll < 0.9:  # stamped channel, odd bytes: too short for a stamp, a big-endian header, garbage
            odd = [b"\x00\x01\x00\x00abc", b"\x00\x00\x00\x00" + bytes(rng.randrange(256) for _ in range(12)), b""]
            out.append(("ee_pose", rng.choice(odd), log_time))
        elif roll < 0.95:
            pose = PoseStamped()
            pose.header.stamp = Time(sec=100 + k, nanosec=k)
            out.append(("ee_pose", bytes(serialize_message(pose)), log_time))
        else:  # over chunk_size: a chunk of its own, through the Python path
            out.append(("status", bytes(serialize_message(Float64MultiArray(data=[1.0] * (chunk_size // 8 + 1)))), log_time))
    return out


def _record(path, pending, *, compiled: bool, monkeypatch, chunk_size: int = 2048) -> tuple[bytes, int]:
    """The file McapWriter.write_all makes of ``pending`` (in batches of 1–9, as cycles hand them over), and how
    many messages the C path wrote."""
    import collections

    from gdls_ik.recording import writer as writer_module
    from gdls_ik.ros.recorder import McapWriter

    fast = writer_module.fast
    taken = [0]

    def counting(*args):
        written = fast.write_messages(*args)
        taken[0] += written
        return written

    with monkeypatch.context() as patch:
        if compiled:
            patch.setattr(writer_module, "fast", type("Fast", (), {"write_messages": staticmethod(counting)}))
        else:
            patch.setattr(writer_module, "fast", None)
        writer = McapWriter(path, chunk_size=chunk_size, compression="lz4")
        types = {
            "twist_cmd": "geometry_msgs/msg/Twist",
            "joint_states": "sensor_msgs/msg/JointState",
            "status": "std_msgs/msg/Float64MultiArray",
            "ee_pose": "geometry_msgs/msg/PoseStamped",
        }
        channels = {key: writer.add_channel(f"/{key}", name, count=5 * k) for k, (key, name) in enumerate(types.items())}
        rng = random.Random(3)
        queue: collections.deque[tuple[str, bytes, int | None]] = collections.deque()
        items = list(pending)
        while items:
            for _ in range(rng.randint(1, 9)):
                if items:
                    queue.append(items.pop(0))
            writer.write_all(queue, channels)
            assert not queue
        writer.close()
        assert writer.error is None
    return path.read_bytes(), taken[0]


@pytest.mark.skipif(__import__("gdls_ik.compiled").compiled.fast is None, reason="the C extension is not built")
def test_the_compiled_batch_write_makes_the_same_file_as_the_python_one(tmp_path, monkeypatch):
    pending = _pending_messages(3000, 2048)
    python, _ = _record(tmp_path / "python.mcap", pending, compiled=False, monkeypatch=monkeypatch)
    compiled, taken = _record(tmp_path / "compiled.mcap", pending, compiled=True, monkeypatch=monkeypatch)
    oversized = sum(1 for _, data, _ in pending if len(data) > 2048)
    assert oversized > 10 and taken == len(pending) - oversized  # all but those went through C
    assert compiled == python
    from mcap.reader import make_reader

    read = [(m.log_time, m.data) for _, _, m in make_reader(io.BytesIO(compiled)).iter_messages(log_time_order=False)]
    assert read == [(t, d) for _, d, t in pending]


@pytest.mark.skipif(__import__("gdls_ik.compiled").compiled.fast is None, reason="the C extension is not built")
def test_the_compiled_batch_write_leaves_what_it_does_not_take_to_python(tmp_path, monkeypatch):
    """A log_time None (now) is not the C path's: McapWriter.write writes it, at the time of the call, in its
    place in the order; the C path goes on after it."""
    from gdls_ik.compiled import fast

    assert fast is not None
    pending = [("status", b"\x00\x01\x00\x00" + bytes(8), t) for t in (10, None, 30)]
    before = __import__("time").time_ns()
    data, taken = _record(tmp_path / "a.mcap", pending, compiled=True, monkeypatch=monkeypatch)
    assert taken == 2
    from mcap.reader import make_reader

    times = [m.log_time for _, _, m in make_reader(io.BytesIO(data)).iter_messages(log_time_order=False)]
    assert times[0] == 10 and times[1] >= before and times[2] == 30
    with pytest.raises(TypeError):  # arguments of the wrong kind: an error, nothing written
        fast.write_messages([], {}, {}, {}, b"", {}, [0, 0], 10)


@pytest.mark.parametrize("fail_after", [3000, 6000, 9000])
def test_a_disk_that_fails_during_a_batch_fails_both_paths_alike(tmp_path, monkeypatch, fail_after):
    """The stream fails in the middle of write_all (a chunk closing on a full disk): on the compiled and the
    Python path alike the file is failed with the disk's error, the queue is emptied, nothing is raised."""
    import collections

    from gdls_ik.recording import writer as writer_module
    from gdls_ik.ros.recorder import McapWriter

    class Full(io.BytesIO):
        def write(self, data) -> int:  # type: ignore[override]
            if self.tell() + len(data) > fail_after:
                raise OSError(28, "No space left on device")
            return super().write(data)

    outcomes = []
    for compiled in (True, False):
        with monkeypatch.context() as patch:
            if not compiled:
                patch.setattr(writer_module, "fast", None)
            writer = McapWriter(tmp_path / f"{compiled}.mcap", chunk_size=1024, compression="none", opener=lambda _: Full())
            channel = writer.add_channel("/status", "std_msgs/msg/Float64MultiArray")
            queue: collections.deque[tuple[str, bytes, int | None]] = collections.deque()
            written = 0
            while writer.error is None and written < 200:
                queue.extend(("status", b"\x00\x01\x00\x00" + bytes(60), 10 + written + k) for k in range(7))
                written += 7
                writer.write_all(queue, {"status": channel})
                assert not queue
            outcomes.append((writer.error is not None and "No space left" in writer.error, writer.closed, written))
    assert outcomes[0] == outcomes[1] and outcomes[0][:2] == (True, True)
