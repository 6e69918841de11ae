"""A recorded run without ROS (gdls_ik.recording.run.RunWriter): the folder cap kept at every moment, files owned
by the process writing them, oversized messages recorded as summaries, a cycle's messages recorded in one call,
a killed writer's file read up to its last flush, the health a node's diagnostics show."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest
from rclpy.serialization import deserialize_message, serialize_message

from gdls_ik.recording.file_writer import is_locked
from gdls_ik.recording.reader import read_recording
from gdls_ik.recording.run import RunWriter, TopicSpec
from gdls_ik.ros.conversions import twist_message
from gdls_ik.ros.msg_definitions import message_definition

TWIST = "geometry_msgs/msg/Twist"
STATE = "sensor_msgs/msg/JointState"
TOPICS = {
    "twist_cmd": TopicSpec("/twist_cmd", TWIST, message_definition(TWIST)),
    "joint_states": TopicSpec("/joint_states", STATE, message_definition(STATE), stamped=True),
}


def _start(folder: Path, name: str = "run.mcap", **limits) -> RunWriter:
    return RunWriter.start(folder, name, TOPICS, {"robot": "irb2000", "node": "/ik_node"}, chunk_size=4096, **limits)


def _twist(k: int) -> bytes:
    return bytes(serialize_message(twist_message([1e-4 * k, 0.5, 0, 0, 0, 0])))


def _folder_bytes(folder: Path) -> int:
    total = 0
    for path in folder.glob("*.mcap"):
        try:
            total += path.stat().st_size
        except FileNotFoundError:  # removed between the listing and the stat
            continue
    return total


def test_the_folder_stays_within_the_cap_at_every_sample(tmp_path):
    """Sampled by a thread while the run writes (before: the cap was kept only when a new file started, the
    growing file not counted — over the cap in 16 % of samples)."""
    (tmp_path / "other.mcap").write_bytes(b"x" * 40_000)  # another run's: counted, never removed
    cap = 150_000
    run = _start(tmp_path, max_file_size=1 << 30, max_total_size=cap)
    samples: list[int] = []
    done = threading.Event()

    def sample() -> None:
        while not done.is_set():
            samples.append(_folder_bytes(tmp_path))
            time.sleep(0.0005)

    sampler = threading.Thread(target=sample)
    sampler.start()
    for k in range(30_000):
        run.record("twist_cmd", _twist(k) + bytes(k % 97), 1_700_000_000_000_000_000 + k * 1_000_000)
        if k % 500 == 499:
            run.flush()
            time.sleep(0.001)  # the sampler's turn
    run.close()
    done.set()
    sampler.join()
    samples.append(_folder_bytes(tmp_path))
    assert run.health.ok, run.health
    assert len(run.removed) >= 3  # made room with its own oldest files, split at a quarter of the cap
    assert (tmp_path / "other.mcap").stat().st_size == 40_000
    assert len(samples) > 50 and max(samples) <= cap, (max(samples), cap)
    left = [p for p in run.files if p.exists()]
    recording = read_recording(left[0])
    assert recording.complete and recording.files == left


def test_a_run_stops_rather_than_push_the_folder_over_the_cap(tmp_path):
    (tmp_path / "other.mcap").write_bytes(b"x" * 90_000)
    run = _start(tmp_path, max_total_size=100_000)
    for k in range(20_000):
        run.record("twist_cmd", _twist(k) + bytes(200), 1_700_000_000_000_000_000 + k)
    run.close()
    assert not run.health.ok and "max_total_size" in run.health.reason and "other runs" in run.health.reason
    assert str(run.health).startswith("failed: ")
    assert _folder_bytes(tmp_path) <= 100_000
    assert (tmp_path / "other.mcap").stat().st_size == 90_000


_SHARER = textwrap.dedent(
    """
    import json, sys
    from pathlib import Path
    from rclpy.serialization import serialize_message
    from gdls_ik.recording.run import RunWriter, TopicSpec
    from gdls_ik.ros.conversions import twist_message
    from gdls_ik.ros.msg_definitions import message_definition
    folder, go = Path(sys.argv[1]), Path(sys.argv[2])
    topics = {"twist_cmd": TopicSpec("/twist_cmd", "geometry_msgs/msg/Twist", message_definition("geometry_msgs/msg/Twist"))}
    run = RunWriter.start(folder, "ik.mcap", topics, {"node": "/ik_node"}, chunk_size=4096,
                          max_file_size=40_000, max_total_size=400_000)
    print(run.path, flush=True)
    while not go.exists():
        pass
    for k in range(40_000):
        run.record("twist_cmd", bytes(serialize_message(twist_message([1e-4 * k, 0, 0, 0, 0, 0]))) + bytes(64))
        if k % 400 == 399:
            run.flush()
    run.close()
    print(json.dumps({"files": [str(p) for p in run.files], "removed": [str(p) for p in run.removed],
                      "health": str(run.health)}), flush=True)
    """
)


def test_two_processes_sharing_a_folder_never_remove_each_others_files(tmp_path):
    """Two nodes named /ik_node in one folder, each with the cap (before: the one with a cap deleted the file
    the other was still writing — ownership was by node name)."""
    go = tmp_path / "go"
    folder = tmp_path / "recordings"
    processes = [
        subprocess.Popen([sys.executable, "-c", _SHARER, str(folder), str(go)], stdout=subprocess.PIPE, text=True)
        for _ in range(2)
    ]
    firsts = [Path(p.stdout.readline().strip()) for p in processes]  # type: ignore[union-attr]
    assert firsts[0] != firsts[1] and all(is_locked(p) for p in firsts)  # both open, both locked
    go.touch()
    samples = []
    while any(p.poll() is None for p in processes):  # the folder while both write: never over the cap
        samples.append(_folder_bytes(folder))
        time.sleep(0.002)
    results = []
    for process in processes:
        out, _ = process.communicate(timeout=300)
        assert process.returncode == 0
        results.append(json.loads(out.strip().splitlines()[-1]))
    for mine, theirs in (results, results[::-1]):
        # ok, or stopped when the other's files left it no room: never by removing what is not its own
        assert mine["health"] == "ok" or "max_total_size" in mine["health"], mine["health"]
        assert set(mine["removed"]) <= set(mine["files"])  # only its own
        kept = [p for p in theirs["files"] if p not in theirs["removed"]]
        assert all(Path(p).exists() for p in kept)  # nothing of the other's removed by this one
    assert any(r["removed"] for r in results), "the cap made room"
    assert len(samples) > 20 and max(samples) <= 400_000, (len(samples), max(samples))


def test_a_locked_file_of_this_run_is_never_removed(tmp_path):
    """A finished file of the run that someone else has locked (opened for writing under the same protocol)
    is left alone."""
    import fcntl

    run = _start(tmp_path, max_file_size=20_000, max_total_size=100_000)
    for k in range(600):
        run.record("twist_cmd", _twist(k) + bytes(100), k)
    run.flush()
    assert len(run.files) >= 2
    first = run.files[0]
    with first.open("rb") as held:
        fcntl.flock(held.fileno(), fcntl.LOCK_EX)
        for k in range(600, 6000):
            run.record("twist_cmd", _twist(k) + bytes(100), k)
        assert first.exists() and first not in run.removed
    run.close()


def test_an_oversized_message_is_recorded_as_a_summary(tmp_path):
    """A 6 MB JointState (legal, oversized) goes in as ~250 bytes saying what it was (before: recorded whole,
    20–35 MB/s to disk under a flood)."""
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    state = JointState(name=[f"joint_{i:06d}" for i in range(200_000)])
    state.header.stamp.sec, state.header.stamp.nanosec = 1_700_000_000, 5
    huge = bytes(serialize_message(state))
    assert len(huge) > 4_000_000
    run = _start(tmp_path)
    run.record("twist_cmd", _twist(1), 10)
    run.record("joint_states", huge, 20)
    run.record("joint_states", bytes(serialize_message(JointState(name=["a"]))), 30)
    run.close()
    assert run.path.stat().st_size < 30_000
    recording = read_recording(run.path)
    assert recording.topics["/joint_states"].count == 1  # the small one
    refused = recording.topics["/recording_refused"]
    assert refused.type == "std_msgs/msg/String" and refused.log_times == [20]
    summary = json.loads(deserialize_message(refused.data[0], String).data)
    assert summary["topic"] == "/joint_states" and summary["bytes"] == len(huge)
    assert summary["stamp"] == 1_700_000_000_000_000_005 and "larger than 65536 bytes" in summary["reason"]


_KILLED = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    from gdls_ik.recording.run import RunWriter, TopicSpec
    from gdls_ik.ros.msg_definitions import message_definition
    topics = {"status": TopicSpec("/status", "std_msgs/msg/Float64MultiArray",
                                  message_definition("std_msgs/msg/Float64MultiArray"))}
    run = RunWriter.start(Path(sys.argv[1]), "killed.mcap", topics, {"node": "/ik_node"})
    k = 0
    while True:  # a 1 kHz node's status, numbered in its data, flushed every 100 messages as a node's timer does
        run.record("status", b"\\x00\\x01\\x00\\x00" + k.to_bytes(8, "little") + bytes(150), 1_000_000 + k)
        k += 1
        if k % 100 == 0:
            run.flush()
            print(k, flush=True)
        time.sleep(0.001)
    """
)


def test_a_writer_killed_with_sigkill_leaves_what_it_flushed(tmp_path):
    process = subprocess.Popen([sys.executable, "-c", _KILLED, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    assert process.stdout is not None
    queued = 0
    while queued < 1500:  # ~1.5 s of messages, counted (not timed): each line after a flush
        queued = int(process.stdout.readline())
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    recording = read_recording(tmp_path / "killed.mcap")
    assert not recording.complete and recording.damage and recording.damage[-1].torn
    numbers = [int.from_bytes(d[4:12], "little") for d in recording.topics["/status"].data]
    assert numbers == list(range(len(numbers)))  # what it holds, in order, nothing made up
    # what was flushed is kept: at most the 100 messages since the last flush are lost
    assert len(numbers) >= queued, (len(numbers), queued)


def test_a_failed_run_says_why(tmp_path):
    failed = _start(tmp_path, name="failed.mcap")
    assert str(failed.health) == "ok"
    failed.fail("disk on fire")
    assert str(failed.health) == "failed: disk on fire" and not failed.health.ok


def test_a_cycles_messages_are_recorded_in_one_call_in_order(tmp_path):
    """record_all takes a cycle's messages in order (a log time of None: the time of the call), a new topic's
    first message and a refused one's summary among them, and empties what it was given."""
    import collections

    from sensor_msgs.msg import JointState

    run = _start(tmp_path)
    pending: collections.deque = collections.deque()
    before = time.time_ns()
    pending.extend([("twist_cmd", _twist(0), 5), ("twist_cmd", _twist(1), None), ("twist_cmd", _twist(2), 7)])
    run.record_all(pending)
    after = time.time_ns()
    assert not pending
    huge = bytes(serialize_message(JointState(name=["j"] * 20_000)))  # above the 64 KiB recorded whole
    pending.extend([("joint_states", huge, 8), ("twist_cmd", _twist(3), 9)])
    run.record_all(pending)
    assert not pending
    run.close()
    recording = read_recording(run.path)
    topic = recording.topics["/twist_cmd"]
    assert [round(deserialize_message(d, type(twist_message([0.0] * 6))).linear.x * 1e4) for d in topic.data] == [0, 1, 2, 3]
    assert topic.log_times[0] == 5 and before <= topic.log_times[1] <= after and topic.log_times[2:] == [7, 9]
    assert recording.topics["/recording_refused"].log_times == [8]


def test_a_topic_added_while_the_run_goes_is_recorded_in_this_file_and_every_later_one(tmp_path):
    """A node that switches its command interface adds the new command topic to the running run. Before, a
    key the run did not start with failed it (a KeyError on the writer's side): nothing more was recorded."""
    from mcap.reader import make_reader
    from std_msgs.msg import Float64MultiArray

    array = "std_msgs/msg/Float64MultiArray"
    run = _start(tmp_path, max_file_size=20_000)
    for k in range(50):
        run.record("twist_cmd", _twist(k))
    run.add_topic("position", TopicSpec("/joint_position_cmd", array, message_definition(array)))
    run.add_topic("position", TopicSpec("/elsewhere", array, message_definition(array)))  # known: a no-op
    for k in range(400):
        run.record("position", bytes(serialize_message(Float64MultiArray(data=[1e-3 * k] * 6))))
        run.record("twist_cmd", _twist(k))
    run.close()
    assert run.health.ok, run.health
    assert len(run.files) >= 3  # split after the topic was added: the later files have its channel too
    recording = read_recording(run.path)
    assert recording.topics["/joint_position_cmd"].count == 400 and recording.topics["/twist_cmd"].count == 450
    assert "/elsewhere" not in recording.topics
    for path in run.files[1:]:  # its channel in every later file (each file numbers its channels itself)
        with path.open("rb") as file:
            summary = make_reader(file).get_summary()
        assert summary is not None
        assert [c.topic for c in summary.channels.values()].count("/joint_position_cmd") == 1


def test_on_a_filesystem_without_flock_the_cap_says_why_it_cannot_make_room(tmp_path, monkeypatch):
    """flock unsupported (some NFS mounts: ENOLCK): no lock can show that a finished file of this run is no
    longer written, so the cap removes none of them. Before, the run stopped saying that no finished file of
    this run was left to remove — while several were there; now a warning at start and a reason that says so."""
    import errno
    import fcntl

    def no_locks(fd: int, operation: int) -> None:
        raise OSError(errno.ENOLCK, os.strerror(errno.ENOLCK))

    monkeypatch.setattr(fcntl, "flock", no_locks)
    logged: list[tuple[str, str]] = []
    run = RunWriter.start(
        tmp_path,
        "nfs.mcap",
        TOPICS,
        {"robot": "irb2000", "node": "/ik_node"},
        chunk_size=4096,
        max_file_size=20_000,
        max_total_size=100_000,
        log=lambda level, text: logged.append((level, text)),
    )
    for k in range(20_000):
        run.record("twist_cmd", _twist(k) + bytes(200), 1_700_000_000_000_000_000 + k)
        if run.writer is None:
            break
    run.close()
    assert any(level == "warning" and "does not support flock" in text for level, text in logged), logged
    assert not run.health.ok and len(run.files) >= 3
    reason = run.health.reason
    assert f"{len(run.files) - 1} finished file(s) of this run kept" in reason and "does not support flock" in reason
    assert "no finished file of this run is left" not in reason
    assert run.removed == [] and all(path.exists() for path in run.files)  # nothing removed that is unprovable
    assert _folder_bytes(tmp_path) <= 100_000


def test_a_run_whose_files_number_their_channels_differently_reads_as_one_channel_a_topic(tmp_path):
    """The writer numbers a file's channels in the order of their first message, and each file's sequence numbers
    from 1: here the first file starts with a twist, the second with a joint state, so the ids are swapped. Before,
    the scan took the ids of the first file for the whole run (the second file's twists read as joint states, and
    its messages were dropped as repeats of the first file's sequence numbers)."""
    from mcap.reader import make_reader
    from sensor_msgs.msg import JointState

    def state(k: int) -> bytes:
        return bytes(serialize_message(JointState(name=["a"], position=[float(k)])))

    run = _start(tmp_path, max_duration=60.0)
    for k in range(5):
        run.record("twist_cmd", _twist(k), 1_000 + k)
        run.record("joint_states", state(k), 1_000 + k)
    assert run.writer is not None
    run.writer.opened_at -= 120.0  # two minutes old: the next flush splits
    run.flush()
    for k in range(5, 12):
        run.record("joint_states", state(k), 1_000 + k)
        run.record("twist_cmd", _twist(k), 1_000 + k)
    run.close()
    assert run.health.ok and len(run.files) == 2
    ids = []
    for path in run.files:
        with path.open("rb") as file:
            summary = make_reader(file).get_summary()
        assert summary is not None
        ids.append({c.topic: i for i, c in summary.channels.items()})
    assert ids[0]["/twist_cmd"] == ids[1]["/joint_states"]  # the case: one id, another topic in each file
    recording = read_recording(run.path)
    assert recording.files == run.files and not recording.problems
    twists = [round(m.linear.x * 1e4) for m in recording.messages("/twist_cmd")]
    states = [round(m.position[0]) for m in recording.messages("/joint_states")]
    assert twists == states == list(range(12))


def _damage_first_chunk_and_tear(path: Path) -> None:
    """A byte of the file's first chunk's records flipped (its CRC fails), and its last third cut off (torn: no
    summary to take the channels from)."""
    import struct

    data = bytearray(path.read_bytes())
    at = 8
    while True:
        opcode, length = struct.unpack_from("<BQ", data, at)
        if opcode == 0x06:
            data[at + 9 + length - 5] ^= 0xFF
            break
        at += 9 + length
    path.write_bytes(bytes(data[: len(data) * 2 // 3]))


def _legacy_file(path: Path, index: int, first: int, count: int) -> None:
    """A file of a split run as the Python writer before mcap-rust wrote it: library ``gdls_ik <version>``, the
    same channel ids in every file (registered in one order, in its first chunk), sequence numbers going on."""
    from mcap.writer import CompressionType, Writer

    with path.open("wb") as stream:
        writer = Writer(stream, chunk_size=1024, compression=CompressionType.NONE, enable_crcs=True)
        writer.start("ros2", "gdls_ik 0.9.0")
        writer.add_metadata("gdls_ik", {"robot": "irb2000", "node": "/ik_node", "run": "old", "split_index": str(index)})
        channels = {}
        for key, spec in TOPICS.items():
            schema = writer.register_schema(spec.message_type, "ros2msg", spec.definition.encode())
            channels[key] = writer.register_channel(spec.topic, "cdr", schema)
        from sensor_msgs.msg import JointState

        for k in range(first, first + count):
            state = bytes(serialize_message(JointState(name=["a"], position=[float(k)])))
            writer.add_message(channels["twist_cmd"], 1_000 + k, _twist(k), 1_000 + k, k + 1)
            writer.add_message(channels["joint_states"], 1_000 + k, state, 1_000 + k, k + 1)
        writer.finish()


def test_an_earlier_writers_run_whose_later_file_lost_its_channel_records_keeps_its_topics(tmp_path):
    """The Python writer before mcap-rust gave a channel one id in every file of a run; a torn later file whose
    first chunk (its channel records) is damaged: its other chunks' messages take the ids' topics in the earlier
    files, as they did before the scan matched channels by topic file by file (then they went to no topic)."""

    _legacy_file(tmp_path / "old.mcap", 0, 0, 50)
    second = tmp_path / "old_0001.mcap"
    _legacy_file(second, 1, 50, 50)
    _damage_first_chunk_and_tear(second)
    recording = read_recording(tmp_path / "old.mcap")
    assert len(recording.files) == 2 and recording.damage
    twists = [round(m.linear.x * 1e4) for m in recording.messages("/twist_cmd")]
    states = [round(m.position[0]) for m in recording.messages("/joint_states")]
    assert twists[:50] == states[:50] == list(range(50)) and len(twists) > 60 and len(states) > 60
    assert twists == sorted(twists) and states == sorted(states) and set(twists) <= set(range(100))
    assert not any("not attributed" in p for p in recording.problems), recording.problems


def test_messages_whose_file_lost_their_channel_record_are_counted_in_a_problem(tmp_path):
    """A later file of a run torn, and the chunk holding its channels' records damaged: its other messages
    belong to no topic. Before, they were dropped without a word in the scan's problems (the review said nothing)."""

    run = _start(tmp_path, max_duration=60.0)
    for k in range(5):
        run.record("twist_cmd", _twist(k), 1_000 + k)
    assert run.writer is not None
    run.writer.opened_at -= 120.0
    run.flush()  # split: the second file's first chunk holds the twist channel's record
    for k in range(5, 400):
        run.record("twist_cmd", _twist(k), 1_000 + k)
    run.close()
    second = run.files[1]
    _damage_first_chunk_and_tear(second)
    recording = read_recording(run.path)
    (note,) = [p for p in recording.problems if "not attributed" in p]
    lost = int(note.split()[0])
    assert lost > 0 and recording.topics["/twist_cmd"].count >= 5
    assert not any("unknown channels" in p for p in recording.problems), recording.problems  # said once


@pytest.mark.parametrize("late", ["started with", "added"])
def test_a_channel_whose_first_message_comes_late_never_takes_the_folder_over_the_cap(tmp_path, late):
    """A MarkerArray channel (a 9 kB schema) whose first message comes after many twists — one the run started
    with, or one added as it went. Before, its records joined the file's bound only with that message, after the
    cap had been checked for the message alone (the folder went 4.5 kB over, health ok), and an added topic took
    1024 bytes of the budget for them."""
    markers = "visualization_msgs/msg/MarkerArray"
    spec = TopicSpec("/markers", markers, message_definition(markers))
    twist = _twist(1)
    for k in range(0, 400, 13):
        folder = tmp_path / f"{late.split()[0]}_{k}"
        folder.mkdir()
        (folder / "other.mcap").write_bytes(b"x" * 80_000)  # another run's: counted, never removed
        topics = {**TOPICS, "markers": spec} if late == "started with" else TOPICS
        run = RunWriter.start(
            folder, "run.mcap", topics, {"robot": "irb2000"}, chunk_size=4096, compression="none", max_total_size=100_000
        )
        for j in range(k):
            run.record("twist_cmd", twist, 10 + j)
        if late == "added":
            run.add_topic("markers", spec)
        run.record("markers", b"\x00\x01\x00\x00" + bytes(36), 10**6)
        run.close()
        assert _folder_bytes(folder) <= 100_000, (k, _folder_bytes(folder), run.health)
