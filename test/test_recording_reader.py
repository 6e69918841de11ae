"""The reader is never fooled: an altered metadata record or summary caught by their CRCs, a decompression bomb
bounded by the chunk's declared size, a duplicated file or chunk read once, a symlink loop one clear error."""

from __future__ import annotations

import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from mcap.data_stream import RecordBuilder
from mcap.records import Chunk
from rclpy.serialization import serialize_message

from gdls_ik.recording.file_writer import RecordingFile
from gdls_ik.recording.reader import RecordingError, read_recording, run_files
from gdls_ik.ros.conversions import twist_message
from gdls_ik.ros.msg_definitions import message_definition

TWIST = "geometry_msgs/msg/Twist"
MODEL = "convention: chain\nlinks: [0.71, 0.43]\n"


def _recording(path: Path, count: int = 300, *, compression: str = "zstd", finish: bool = True) -> RecordingFile:
    writer = RecordingFile(path, chunk_size=1024, compression=compression)
    writer.add_metadata({"robot": "irb2000", "robot_model": MODEL, "ik_parameters": "rate_hz: 100\n", "run": path.stem})
    channel = writer.add_channel("/twist_cmd", TWIST, message_definition(TWIST))
    for k in range(count):
        writer.write(channel, bytes(serialize_message(twist_message([1e-3 * k, 0, 0, 0, 0, 0]))), 1_000_000_000 + k)
        if k % 100 == 99:
            writer.flush()
    if finish:
        writer.close()
    return writer


def _replace_once(path: Path, old: bytes, new: bytes, *, last: bool = False) -> None:
    data = path.read_bytes()
    at = data.rfind(old) if last else data.find(old)
    assert at > 0 and len(old) == len(new)
    path.write_bytes(data[:at] + new + data[at + len(old) :])


def test_a_digit_changed_in_the_metadata_is_caught_and_the_metadata_not_used(tmp_path):
    """Before: accepted silently (a link length 0.71 → 0.91: a tracking error of 63.79 mm reported for 8.61 mm)."""
    path = tmp_path / "run.mcap"
    _recording(path)
    assert read_recording(path).metadata["robot_model"] == MODEL and not read_recording(path).problems
    _replace_once(path, b"0.71", b"0.91")
    recording = read_recording(path)
    assert "robot_model" not in recording.metadata
    assert any("data-section CRC fails" in p and "metadata is not used" in p for p in recording.problems)
    assert recording.topics["/twist_cmd"].count == 300  # the chunks pass their own CRCs: the messages stand
    with pytest.raises(RecordingError, match="no robot_model"):
        recording.robot_model()


def test_the_crc_check_agrees_with_mcaps_own(tmp_path):
    """verify() against mcap's StreamReader(validate_crcs=True) (the oracle for the data-section CRC) on an
    intact file, an altered one, and one whose DataEnd stores no CRC."""
    import io

    from mcap.stream_reader import CRCValidationError, StreamReader

    from gdls_ik.recording.integrity import verify

    def mcap_says(data: bytes) -> str:
        try:
            for _ in StreamReader(io.BytesIO(data), validate_crcs=True, emit_chunks=True).records:
                pass
        except CRCValidationError:
            return "mismatch"
        return "ok"

    path = tmp_path / "run.mcap"
    _recording(path)
    intact = path.read_bytes()
    altered = intact.replace(b"0.71", b"0.91", 1)
    footer_at = len(intact) - 8 - 29
    import struct

    summary_start = struct.unpack_from("<Q", intact, footer_at + 9)[0]
    no_crc = intact[: summary_start - 4] + bytes(4) + intact[summary_start:]
    for data, want in ((intact, "ok"), (altered, "mismatch"), (no_crc, "absent")):
        found = verify(io.BytesIO(data), len(data))
        assert found.data_crc == want and found.complete
        assert mcap_says(data) == ("ok" if want == "absent" else want)  # mcap skips a CRC stored as 0
    assert verify(io.BytesIO(intact), len(intact)).summary_crc == "ok"
    assert verify(io.BytesIO(intact[:-100]), len(intact) - 100).data_crc == "unchecked"  # torn: nothing to check


def test_a_channel_renamed_in_the_summary_is_caught_and_the_chunks_name_used(tmp_path):
    """Before: the summary's channels were read first and taken: the topic renamed, its metrics gone silently."""
    path = tmp_path / "run.mcap"
    _recording(path)
    _replace_once(path, b"/twist_cmd", b"/twist_cmX", last=True)  # the summary's copy of the channel
    recording = read_recording(path)
    assert set(recording.topics) == {"/twist_cmd"} and recording.topics["/twist_cmd"].count == 300
    assert any("summary CRC fails" in p for p in recording.problems)


_PEAK = textwrap.dedent(
    """
    import sys
    from gdls_ik.recording.reader import read_recording
    recording = read_recording(sys.argv[1])
    print(recording.topics["/twist_cmd"].count, "|".join(recording.problems))
    # this process's own peak (VmHWM; ru_maxrss would carry the forking test process's over exec)
    status = open("/proc/self/status").read()
    print(int(next(line for line in status.splitlines() if line.startswith("VmHWM:")).split()[1]) // 1024)
    """
)


def _bomb(compression: str, inflated: int) -> bytes:
    """``inflated`` zero bytes compressed a MiB at a time (the test never holds them)."""
    block = bytes(1 << 20)
    if compression == "lz4":
        import lz4.frame

        compressor = lz4.frame.LZ4FrameCompressor()
        parts = [compressor.begin()] + [compressor.compress(block) for _ in range(inflated >> 20)] + [compressor.flush()]
    else:
        import zstandard

        stream = zstandard.ZstdCompressor().compressobj(size=inflated)  # the frame declares its content size
        parts = [stream.compress(block) for _ in range(inflated >> 20)] + [stream.flush()]
    return b"".join(parts)


def _read_with_a_bomb(path: Path, compression: str, declared: int, inflated: int) -> tuple[str, str]:
    """A torn recording of 300 messages, then a chunk declaring ``declared`` bytes that inflates to ``inflated``,
    read in a process of its own: (its counts and notes line, its peak RSS in MB)."""
    writer = _recording(path, compression=compression, finish=False)
    writer.flush()
    builder = RecordBuilder()
    Chunk(
        message_start_time=2_000_000_000,
        message_end_time=2_000_000_000,
        uncompressed_size=declared,
        uncompressed_crc=0,
        compression=compression,
        data=_bomb(compression, inflated),
    ).write(builder)
    with path.open("ab") as stream:
        stream.write(builder.end())
    run = subprocess.run([sys.executable, "-c", _PEAK, str(path)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    counts, peak = run.stdout.strip().splitlines()
    return counts, peak


@pytest.mark.parametrize("compression", ["lz4", "zstd"])
def test_a_chunk_inflating_beyond_its_declared_size_is_skipped_in_bounded_memory(tmp_path, compression):
    """A chunk declaring 1000 bytes that inflates to 512 MiB (before, lz4: 4.36 GB of memory for a 2 GiB one;
    zstd's max_output_size is overridden by the frame's own content size)."""
    counts, peak = _read_with_a_bomb(tmp_path / "bomb.mcap", compression, declared=1000, inflated=512 << 20)
    assert counts.startswith("300 ") and "more than the 1000 bytes it declares" in counts
    assert int(peak) < 200, f"peak RSS {peak} MB"  # ~70 MB: the interpreter, numpy, mcap and the bomb's bytes


def test_a_chunk_declaring_more_than_the_bound_is_refused_without_inflating_it(tmp_path):
    """A chunk declaring 128 MiB and inflating to exactly that (before: inflated and parsed, a 1 GiB one took the
    review to 9 GB of memory): refused as damage with a note naming its size and the bound, the rest read."""
    from gdls_ik.recording.integrity import MAX_CHUNK

    inflated = 128 << 20
    assert inflated > MAX_CHUNK
    counts, peak = _read_with_a_bomb(tmp_path / "big.mcap", "zstd", declared=inflated, inflated=inflated)
    assert counts.startswith("300 "), counts
    assert f"declares {inflated} bytes uncompressed, more than the {MAX_CHUNK}" in counts, counts
    assert int(peak) < 200, f"peak RSS {peak} MB"


def test_a_copy_of_a_recording_beside_it_is_read_once(tmp_path):
    """Before: 'a run of 2 files' (both say split_index 0), every count doubled, rates of 200 Hz."""
    path = tmp_path / "run.mcap"
    _recording(path)
    shutil.copy(path, tmp_path / "run (copy).mcap")
    recording = read_recording(tmp_path)  # the folder: both files say they are file 0 of run "run"
    assert recording.topics["/twist_cmd"].count == 300 and len(recording.files) == 1
    assert any("is a copy of run.mcap" in p for p in recording.problems), recording.problems
    assert read_recording(path).topics["/twist_cmd"].count == 300


def test_a_duplicated_chunk_is_read_once(tmp_path):
    """A chunk repeated in the file (its messages' sequence numbers repeat): before, its messages counted twice."""
    path = tmp_path / "run.mcap"
    _recording(path)
    data = path.read_bytes()
    chunks = _chunks(data)
    start, end = chunks[1]
    path.write_bytes(data[:end] + data[start:end] + data[end:])  # the second chunk twice in a row
    recording = read_recording(path)
    numbers = [round(m.linear.x * 1e3) for m in recording.messages("/twist_cmd")]
    assert numbers == list(range(300))
    assert any("repeating an earlier sequence number" in p for p in recording.problems), recording.problems


def _chunks(data: bytes) -> list[tuple[int, int]]:
    """(start, end) of each Chunk record of the data section."""
    import struct

    out, at = [], 8
    while at < len(data) - 8:
        opcode, length = struct.unpack_from("<BQ", data, at)
        if opcode == 0x06:
            out.append((at, at + 9 + length))
        if opcode == 0x0F:  # DataEnd
            break
        at += 9 + length
    return out


def test_a_symlink_loop_is_one_clear_error(tmp_path):
    """Before: a RuntimeError traceback from the run discovery (exit 1 from gdls-review)."""
    (tmp_path / "a.mcap").symlink_to(tmp_path / "b.mcap")
    (tmp_path / "b.mcap").symlink_to(tmp_path / "a.mcap")
    with pytest.raises(RecordingError, match="symlink loop"):
        run_files(tmp_path / "a.mcap")
    with pytest.raises(RecordingError, match="symlink loop"):
        read_recording(tmp_path / "a.mcap")
    with pytest.raises(RecordingError, match=r"holds no \.mcap recording"):  # a folder of loops only: none
        run_files(tmp_path)


def test_the_largest_chunk_the_node_may_write_is_one_the_review_inflates():
    """recording.chunk_size's bound, plus the message that fills a chunk (≤ 64 KiB: larger ones are recorded as
    summaries), stays within MAX_CHUNK: the node never writes a chunk its own review refuses."""
    from gdls_ik.recording.integrity import MAX_CHUNK
    from gdls_ik.recording.run import MAX_MESSAGE_BYTES
    from gdls_ik.schema import default_schema

    largest = default_schema()["ik_node"]["recording.chunk_size"].domain.high
    assert largest + 2 * MAX_MESSAGE_BYTES <= MAX_CHUNK


def test_records_the_scan_does_not_need_are_skipped_unread_and_huge_definitions_refused(tmp_path, monkeypatch):
    """Every record up to 2 GiB was read whole, used or not: a 300 MB attachment took the review to 455 MB, a
    200 MB metadata value to 748 MB. Attachments and indexes are now skipped over; a metadata (or schema,
    channel) record above MAX_DEFINITION is skipped with a note; the messages are read as before."""
    from mcap.writer import Writer

    from gdls_ik.recording import scan
    from gdls_ik.recording.scan import MAX_DEFINITION, Scanner

    path = tmp_path / "big.mcap"
    with open(path, "wb") as stream:
        writer = Writer(stream)
        writer.start("ros2", "test")
        writer.add_attachment(1, 1, "blob", "application/octet-stream", bytes(MAX_DEFINITION + 1024))
        writer.add_metadata("huge", {"value": "x" * (MAX_DEFINITION + 1024)})
        schema = writer.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
        channel = writer.register_channel("/text", "cdr", schema)
        writer.add_message(channel, 5, b"\x00\x01\x00\x00\x02\x00\x00\x00a\x00", 5)
        writer.finish()
    reads: list[int] = []
    opened = scan.open_regular

    class Counted:
        def __init__(self, stream):
            self._stream = stream

        def read(self, size=-1):
            data = self._stream.read(size)
            reads.append(len(data))
            return data

        def __getattr__(self, name):
            return getattr(self._stream, name)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self._stream.close()

    monkeypatch.setattr(scan, "open_regular", lambda p: Counted(opened(p)))
    scanner = Scanner([path], check_crcs=False)
    blocks = list(scanner.blocks())
    assert reads  # the scan's reads were counted (not vacuous)
    assert sum(len(block.log_time) for block in blocks) == 1
    assert any("above the" in damage.reason for damage in scanner.damage), scanner.damage
    assert max(reads) < MAX_DEFINITION  # neither the attachment nor the metadata value was read
