"""A recording file (gdls_ik.recording.file_writer.RecordingFile, on mcap-rust through the Foxglove SDK) read back
by mcap's seeking and streaming readers with every CRC checked, by rclpy's deserialization and by our reader; its
times, its lock, and a stream that fails."""

from __future__ import annotations

import collections
import io
import random
import zlib

import pytest
from mcap.reader import NonSeekingReader, SeekingReader
from mcap.records import DataEnd, Footer
from mcap.stream_reader import StreamReader
from rclpy.serialization import deserialize_message, serialize_message

from gdls_ik.recording.file_writer import RecordingFile, is_locked
from gdls_ik.recording.reader import read_recording
from gdls_ik.ros.conversions import twist_message
from gdls_ik.ros.msg_definitions import message_definition

TYPES = {
    "twist_cmd": "geometry_msgs/msg/Twist",
    "joint_states": "sensor_msgs/msg/JointState",
    "status": "std_msgs/msg/Float64MultiArray",
    "ee_pose": "geometry_msgs/msg/PoseStamped",
}


def _pending_messages(count: int) -> list[tuple[str, bytes, int]]:
    """What a node's cycles hand the recorder: (key, data, log_time), stamps valid, zero, negative, big-endian,
    too short to hold one."""
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    rng = random.Random(7)
    out: list[tuple[str, bytes, int]] = []
    for k in range(count):
        log_time = 1_700_000_000_000_000_000 + k * 500_000 + rng.randint(-2_000_000, 0)
        roll = rng.random()
        if roll < 0.3:
            out.append(("twist_cmd", bytes(serialize_message(twist_message([1e-4 * k, 0, 0, 0, 0, 0]))), log_time))
        elif roll < 0.6:
            sec = rng.choice([0, 0, -1, -(2**31), 2**31 - 1, 1_700_000_000 + k])
            state = JointState(name=["a", "b"], position=[rng.random(), 0.5])
            state.header.stamp = Time(sec=sec, nanosec=rng.choice([0, 1, 999_999_999]))
            out.append(("joint_states", bytes(serialize_message(state)), log_time))
        elif roll < 0.9:
            out.append(("status", bytes(serialize_message(Float64MultiArray(data=[float(k)] * 19))), log_time))
        else:
            pose = PoseStamped()
            pose.header.stamp = Time(sec=100 + k, nanosec=k)
            out.append(("ee_pose", bytes(serialize_message(pose)), log_time))
    return out


def _write(path, pending, *, compression: str = "zstd", chunk_size: int = 2048) -> RecordingFile:
    writer = RecordingFile(path, chunk_size=chunk_size, compression=compression)
    writer.add_metadata({"robot": "irb2000", "run": "r"})
    channels = {
        key: writer.add_channel(f"/{key}", name, message_definition(name), count=5 * k)
        for k, (key, name) in enumerate(TYPES.items())
    }
    rng = random.Random(3)
    queue: collections.deque[tuple[str, bytes, int | None]] = collections.deque()
    items = list(pending)
    written = 0
    while items:
        for _ in range(rng.randint(1, 9)):  # in batches of 1–9, as cycles hand them over
            if items:
                queue.append(items.pop(0))
        writer.write_all(queue, channels)
        assert not queue
        written += 1
        if written % 100 == 0:
            writer.flush()
    return writer


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_a_recording_file_reads_back_with_mcap_rclpy_and_our_reader(tmp_path, compression):
    from geometry_msgs.msg import PoseStamped, Twist
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    classes = {"twist_cmd": Twist, "joint_states": JointState, "status": Float64MultiArray, "ee_pose": PoseStamped}
    pending = _pending_messages(2500)
    path = tmp_path / "run.mcap"
    writer = _write(path, pending, compression=compression)
    assert is_locked(path)  # owned while open
    writer.close()
    assert writer.error is None and not is_locked(path)
    data = path.read_bytes()

    reader = SeekingReader(io.BytesIO(data), validate_crcs=True)
    summary = reader.get_summary()
    assert summary is not None and summary.statistics is not None and summary.statistics.message_count == 2500
    assert {c.compression for c in summary.chunk_indexes} == {"" if compression == "none" else compression}
    got = [(c.topic, m.log_time, m.publish_time, m.sequence, m.data) for _, c, m in reader.iter_messages(log_time_order=False)]
    sequences: dict[str, int] = dict.fromkeys(TYPES, 0)
    want = []
    for key, message, log_time in pending:
        sequences[key] += 1
        want.append((f"/{key}", log_time, log_time, sequences[key], message))
    assert got == want  # every message, publish time = log time, each channel's sequence from 1, in file order
    assert writer.counts == {k: 5 * k + sequences[key] for k, key in enumerate(TYPES)}  # going on from count
    for (topic, *_, message), (key, *_) in zip(got, pending, strict=True):
        assert isinstance(deserialize_message(message, classes[topic[1:]]), classes[key])
    assert {m.name: m.metadata for m in reader.iter_metadata()} == {"gdls_ik": {"robot": "irb2000", "run": "r"}}
    streamed = [m.sequence for _, _, m in NonSeekingReader(io.BytesIO(data), validate_crcs=True).iter_messages()]
    assert len(streamed) == 2500

    # The data section's and the summary's CRCs are stored (not 0) and right.
    records = list(StreamReader(io.BytesIO(data), emit_chunks=True).records)
    data_end = next(r for r in records if isinstance(r, DataEnd))
    footer = next(r for r in records if isinstance(r, Footer))
    data_end_at = footer.summary_start - 9 - 4
    assert data_end.data_section_crc != 0 and data_end.data_section_crc == zlib.crc32(data[:data_end_at])
    footer_at = len(data) - 8 - 29
    assert footer.summary_crc == zlib.crc32(data[footer.summary_start : footer_at + 9 + 16])

    recording = read_recording(path)
    assert recording.complete and not recording.damage and not recording.problems
    assert sum(t.count for t in recording.topics.values()) == 2500
    assert recording.metadata["robot"] == "irb2000"


def test_a_message_time_of_none_is_the_time_of_the_call(tmp_path):
    import time

    before = time.time_ns()
    writer = _write(tmp_path / "a.mcap", [("status", b"\x00\x01\x00\x00" + bytes(8), t) for t in (10, None, 30)])  # type: ignore[misc]
    writer.close()
    from mcap.reader import make_reader

    with (tmp_path / "a.mcap").open("rb") as stream:
        times = [m.log_time for _, _, m in make_reader(stream).iter_messages(log_time_order=False)]
    assert times[0] == 10 and times[1] >= before and times[2] == 30


def test_a_failing_stream_closes_the_file_keeps_the_first_error_and_never_raises(tmp_path):
    class Full(io.BytesIO):
        def write(self, data) -> int:  # type: ignore[override]
            if self.tell() + len(data) > 3000:
                raise OSError(28, "No space left on device")
            return super().write(data)

    writer = RecordingFile(tmp_path / "full.mcap", chunk_size=1024, compression="none", opener=lambda _: Full())
    channel = writer.add_channel(
        "/status", "std_msgs/msg/Float64MultiArray", message_definition("std_msgs/msg/Float64MultiArray")
    )
    queue: collections.deque[tuple[str, bytes, int | None]] = collections.deque()
    written = 0
    while writer.error is None and written < 500:
        queue.extend(("status", b"\x00\x01\x00\x00" + bytes(60), 10 + written + k) for k in range(7))
        written += 7
        writer.write_all(queue, {"status": channel})
        assert not queue
    assert writer.error is not None and "No space left" in writer.error and writer.closed
    writer.write(channel, b"\x00\x01\x00\x00", 1)  # after a failure: nothing, no raise
    writer.flush()
    writer.close()
    assert "No space left" in writer.error


_FAILING = """
import io, os, sys
from pathlib import Path
from gdls_ik.recording.file_writer import RecordingFile

class Failing(io.FileIO):
    def write(self, data):
        if self.tell() + len(data) > 3000:
            raise OSError(28, "No space left on device")
        return super().write(data)

writer = RecordingFile(Path(sys.argv[1]), chunk_size=1024, opener=lambda path: Failing(path, "xb"))
channel = writer.add_channel("/a", "std_msgs/msg/String", "string data\\n")
n = 0
while writer.error is None:
    writer.write(channel, os.urandom(200), 10 + n)
    n += 1
writer.close()
print(writer.error)
"""


def test_a_failing_stream_prints_nothing_of_the_writer_library_s_own(tmp_path):
    """The SDK logs a failed write on Python's ``foxglove`` logger, which a process without logging set up (a ROS
    node) printed to stderr as an unformatted line beside the node's own report. Run as its own process: pytest
    sets up logging."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", _FAILING, str(tmp_path / "a.mcap")], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and "No space left" in done.stdout, done.stderr
    assert done.stderr == "", done.stderr


def test_a_finished_file_leaves_nothing_of_itself_in_the_writer_library(tmp_path):
    """foxglove.Channel keeps every channel in a module-level registry for the life of the process, and with it
    the file's context: a node splitting its run every few minutes grew by its files' channels. The file makes
    its channels through its context, which the registry never sees."""
    from foxglove import channel as foxglove_channel

    before = len(foxglove_channel._channels_by_id)
    for k in range(5):
        _write(tmp_path / f"run{k}.mcap", _pending_messages(20)).close()
    assert len(foxglove_channel._channels_by_id) == before


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_the_size_bound_counts_a_channels_records_in_the_chunk_of_its_first_message(tmp_path, compression):
    """The writer puts a channel's record, and its schema's, into the chunk of the channel's first message. Before,
    the bound counted every channel's as flushed with the file's first message: the finished file came out up to
    5.6 kB above the bound (lz4), and a run could take its folder over recording.max_total_size."""
    types = [
        "std_msgs/msg/Float64MultiArray",
        "geometry_msgs/msg/Twist",
        "sensor_msgs/msg/JointState",
        "geometry_msgs/msg/PoseStamped",
        "visualization_msgs/msg/MarkerArray",  # a 9 kB definition
        "diagnostic_msgs/msg/DiagnosticArray",
        "rcl_interfaces/msg/ParameterEvent",
    ]
    for k in (0, 10, 100, 600):
        rng = random.Random(k)
        path = tmp_path / f"{compression}_{k}.mcap"
        writer = RecordingFile(path, compression=compression)
        writer.add_metadata({"robot": "irb2000"})
        channels = [writer.add_channel(f"/t{i}", name, message_definition(name)) for i, name in enumerate(types)]
        for i, channel in enumerate(channels):  # the first flushes at once; the others' records come after
            writer.write(channel, rng.randbytes(60), 1 + i)
        for j in range(k):
            writer.write(channels[0], rng.randbytes(60), 100 + j)
        bound = writer.size()
        writer.close()
        assert writer.error is None and path.stat().st_size <= bound, (k, path.stat().st_size, bound)
