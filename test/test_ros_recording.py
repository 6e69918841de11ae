"""MCAP recording: read back with mcap_ros2's decoder and rclpy's deserializer; clean and killed endings."""

from __future__ import annotations

import contextlib
import os
import resource
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped, Twist
from mcap.reader import NonSeekingReader, make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import deserialize_message, serialize_message
from ros_support import Ros, output_of, start_node, stop_node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from gdls_ik import load_robot
from gdls_ik.control.status import STATUS_FIELDS, StatusCode
from gdls_ik.recording.file_writer import RecordingFile
from gdls_ik.recording.format import METADATA_KEYS
from gdls_ik.review import RecordingError, read_recording
from gdls_ik.ros.conversions import pose_message, twist_message
from gdls_ik.ros.ik_node import IkNode
from gdls_ik.ros.msg_definitions import message_definition

NAMES = ["joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6"]
Q = [0.3, 0.4, -1.2, 0.5, 0.9, -0.4]
WARMUP = 1e-3  # v_y of the twists sent before the streams
DEPTH = 1000


def test_schema_text_is_rosbag2s_concatenation():
    from gdls_ik.ros.msg_definitions import _share_dir

    share = _share_dir("geometry_msgs")
    vector3 = (share / "msg" / "Vector3.msg").read_text()
    expected = (share / "msg" / "Twist.msg").read_text() + "\n" + "=" * 80 + "\nMSG: geometry_msgs/Vector3\n" + vector3
    assert message_definition("geometry_msgs/msg/Twist") == expected
    joint_state = message_definition("sensor_msgs/msg/JointState")
    assert joint_state.count("MSG: std_msgs/Header\n") == 1 and joint_state.count("MSG: builtin_interfaces/Time\n") == 1
    assert joint_state.index("MSG: std_msgs/Header") < joint_state.index("MSG: builtin_interfaces/Time")  # depth first
    diagnostics = message_definition("diagnostic_msgs/msg/DiagnosticArray")
    dependencies = ("diagnostic_msgs/DiagnosticStatus", "diagnostic_msgs/KeyValue", "std_msgs/Header", "builtin_interfaces/Time")
    for dependency in dependencies:
        assert diagnostics.count(f"MSG: {dependency}\n") == 1


def _input_publishers(ros: Ros) -> tuple:
    """Publishers of the node's three inputs (twist_cmd, joint_states, ee_pose), once the node subscribes."""
    probe = ros.node("probe")
    inputs = ((Twist, "twist_cmd"), (JointState, "joint_states"), (PoseStamped, "ee_pose"))
    publishers = tuple(probe.create_publisher(kind, topic, 10) for kind, topic in inputs)
    assert ros.spin_until(lambda: all(p.get_subscription_count() > 0 for p in publishers))
    return publishers


def test_recording_reads_back_with_the_counts_published(ros, tmp_path):
    node = ros.add(
        IkNode(
            overrides={
                "robot": "irb2000",
                "rate_hz": 200.0,
                "recording.folder": str(tmp_path),
                "recording.trajectory": "irb2000_1",
                "recording.flush_period": 0.1,
                "recording.chunk_size": 16384,  # several chunks, however fast the run
            },
            **ros.kwargs(),
        )
    )
    twist_pub, state_pub, pose_pub = _input_publishers(ros)
    robot = load_robot("irb2000")
    pose_channel = node.recorder.channels["ee_pose"]
    sent_twists, sent_states, sent_poses = [], [], []
    for k in range(150):
        twist = [0.001 * k, 0.0, -0.001 * k, 0.0, 0.01, 0.0]
        twist_pub.publish(twist_message(twist))
        sent_twists.append(twist)
        stamp_ns = 1_700_000_000_000_000_000 + k * 5_000_000
        state = JointState(name=NAMES, position=Q)
        state.header.stamp.sec, state.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        state_pub.publish(state)
        sent_states.append(stamp_ns)
        if k % 2 == 0:
            pose_pub.publish(pose_message(robot.forward(np.array(Q)), "base_link", stamp_ns))
            sent_poses.append(stamp_ns)
        expected = (k + 1) * 2
        assert ros.spin_until(lambda e=expected: node.messages_received >= e, timeout=5.0)
    assert ros.spin_until(lambda: node.recorder.counts[pose_channel] >= len(sent_poses))
    ros.spin_for(0.05)
    cycles = node.controller.counters.cycles
    path = node.recorder.path
    node.close()
    assert node.controller.counters.cycles == cycles

    with open(path, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        header, summary = reader.get_header(), reader.get_summary()
        assert header.profile == "ros2" and "mcap-rust/" in header.library  # the mcap project's writer
        assert {c.compression for c in summary.chunk_indexes} == {"zstd"} and len(summary.chunk_indexes) > 1
        by_topic = {c.topic: c for c in summary.channels.values()}
        ns = ros.namespace
        for topic, type_name in [
            (f"{ns}/twist_cmd", "geometry_msgs/msg/Twist"),
            (f"{ns}/joint_states", "sensor_msgs/msg/JointState"),
            (f"{ns}/joint_velocity_cmd", "std_msgs/msg/Float64MultiArray"),
            (f"{ns}/ik_node/status", "std_msgs/msg/Float64MultiArray"),
            (f"{ns}/ee_pose", "geometry_msgs/msg/PoseStamped"),
            ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray"),
        ]:
            if topic == "/diagnostics" and topic not in by_topic:
                continue  # a channel comes with its first message: the run may end before a diagnostics period
            channel = by_topic[topic]
            schema = summary.schemas[channel.schema_id]
            assert (schema.name, schema.encoding, channel.message_encoding) == (type_name, "ros2msg", "cdr")
            assert schema.data.decode() == message_definition(type_name)
        counts = summary.statistics.channel_message_counts
        assert counts[by_topic[f"{ns}/twist_cmd"].id] == len(sent_twists)
        assert counts[by_topic[f"{ns}/joint_states"].id] == len(sent_states)
        assert counts[by_topic[f"{ns}/ee_pose"].id] == len(sent_poses)
        assert counts[by_topic[f"{ns}/joint_velocity_cmd"].id] == cycles + 1  # and the stop close() sent
        assert counts[by_topic[f"{ns}/ik_node/status"].id] == cycles
        decoded: dict[str, list] = {}
        for _schema, channel, message, value in reader.iter_decoded_messages():
            decoded.setdefault(channel.topic, []).append((message, value))
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}

    # mcap_ros2's decoder and rclpy's deserializer agree with what was published, in order
    twists = decoded[f"{ns}/twist_cmd"]
    for sent, (message, value) in zip(sent_twists, twists, strict=True):
        native = deserialize_message(message.data, Twist)
        assert [native.linear.x, native.linear.y, native.linear.z, native.angular.x, native.angular.y, native.angular.z] == sent
        assert value.linear.x == sent[0] and value.angular.y == sent[4]
        assert message.publish_time == message.log_time  # receive time
    states = decoded[f"{ns}/joint_states"]
    assert all(m.publish_time == m.log_time for m, _ in states)  # the stamp stays in the message's bytes
    assert [deserialize_message(m.data, JointState).header.stamp.sec for m, _ in states] == [t // 10**9 for t in sent_states]
    assert all(list(deserialize_message(m.data, JointState).position) == Q for m, _ in states)
    commands = decoded[f"{ns}/joint_velocity_cmd"]
    native = [deserialize_message(m.data, Float64MultiArray) for m, _ in commands]
    assert all(len(c.data) == 6 and np.isfinite(c.data).all() for c in native)
    assert [list(c.data) for c in native] == [list(v.data) for _, v in commands]
    velocities = decoded[f"{ns}/ik_node/joint_velocity"]  # a velocity run: each cycle's command, byte for byte
    assert len(velocities) == cycles and [m.data for m, _ in velocities] == [m.data for m, _ in commands][:cycles]
    status = decoded[f"{ns}/ik_node/status"]
    assert status[0][1].layout.dim[0].label == ",".join(STATUS_FIELDS)
    log_times = [m.log_time for m, _ in commands]
    assert log_times == sorted(log_times) and 0 < log_times[-1] - log_times[0] < 60e9

    # the metadata record of docs/recording.md: enough to recompute everything
    record = metadata["gdls_ik"]
    assert set(record) == set(METADATA_KEYS)
    assert record["node"] == f"{ros.namespace}/ik_node" and record["split_index"] == "0" and record["run"] == path.stem
    assert record["format_version"] == "1" and record["robot"] == "irb2000" and record["trajectory"] == "irb2000_1"
    assert record["joint_names"].split(",") == NAMES
    recording = read_recording(path)
    assert recording.complete and recording.ik_parameters()["lambda_max"] == 0.09
    stored = load_robot(recording.robot_model())
    np.testing.assert_allclose(stored.forward(np.array(Q)), robot.forward(np.array(Q)), atol=1e-12)


def _twist_stream(ros: Ros, seconds: float, rate: float = 200.0) -> tuple[list[float], list[int]]:
    """Warm up until ik_node (another process) demonstrably receives both topics, then stream numbered twists.
    Returns the send times and the status codes received from the node (one a cycle: status_decimation 1)."""
    probe = ros.node("probe")
    # Deep queues on both sides: this VM stalls processes for up to ~50 ms, and a reliable keep-last-10
    # history then drops messages in transit, which is not what these tests are about.
    twist_pub = probe.create_publisher(Twist, "twist_cmd", DEPTH)
    state_pub = probe.create_publisher(JointState, "joint_states", DEPTH)
    codes: list[int] = []
    probe.create_subscription(Float64MultiArray, "ik_node/status", lambda m: codes.append(int(m.data[0])), 10)

    def receiving() -> bool:
        twist_pub.publish(twist_message([0, WARMUP, 0, 0, 0, 0]))
        state_pub.publish(JointState(name=NAMES, position=Q))
        ros.spin_for(0.01)
        return bool(codes) and codes[-1] not in (StatusCode.NO_JOINT_STATE, StatusCode.STALE_COMMAND)

    assert ros.spin_until(receiving, 30.0), f"ik_node never answered; status codes {codes[-5:]}"
    times = []
    next_at = time.monotonic()
    for k in range(int(seconds * rate)):
        twist_pub.publish(twist_message([1e-4 * k, 0, 0, 0, 0, 0]))  # the sequence number rides in v_x
        state_pub.publish(JointState(name=NAMES, position=Q))
        times.append(time.monotonic())
        next_at += 1.0 / rate
        ros.spin_for(max(0.0, next_at - time.monotonic()))
    return times, codes


def _streamed(messages: list) -> list[int]:
    return [round(m.linear.x * 1e4) for m in messages if m.linear.y != WARMUP]


def _start_recording_node(ros: Ros, tmp_path, name: str, flush_period: float = 0.5):
    parameters = {
        "robot": "irb2000",
        "recording.folder": str(tmp_path),
        "recording.file": name,
        "rate_hz": 200.0,
        "recording.flush_period": flush_period,
        "qos_depth": DEPTH,
    }
    return start_node("ik_node", parameters, ros.domain_id, ros.namespace)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_sigint_and_sigterm_finish_the_file(ros, tmp_path, sig):
    process = _start_recording_node(ros, tmp_path, "clean.mcap")
    times, _ = _twist_stream(ros, 1.0)
    ros.spin_for(0.1)
    code, output = stop_node(process, sig)
    assert code == 0, output
    assert "recording finished" in output
    with open(tmp_path / "clean.mcap", "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None  # footer and summary written
    recording = read_recording(tmp_path / "clean.mcap")
    assert recording.complete
    assert _streamed(recording.messages(f"{ros.namespace}/twist_cmd")) == list(range(len(times)))


def test_sigkilled_run_is_readable_up_to_its_last_second(ros, tmp_path):
    """A SIGKILL loses what the node did since its last flush. That is one flush period of the node's time, and
    the node may run late on a loaded machine (stalls of 0.2–0.4 s seen): with a 0.25 s period, "at most the
    last second" leaves 0.75 s for that. The node's own output is counted in its cycles (the statuses this
    process received), which a stall of the node does not add to. That nothing is missing before the tear is
    exact: no sequence gap."""
    process = _start_recording_node(ros, tmp_path, "killed.mcap", flush_period=0.25)
    times, received = _twist_stream(ros, 2.5)
    killed_at = time.monotonic()
    process.kill()
    process.wait(timeout=10)
    recording = read_recording(tmp_path / "killed.mcap")
    assert not recording.complete
    topic = f"{ros.namespace}/twist_cmd"
    kept = set(_streamed(recording.messages(topic)))
    must_have = {k for k, t in enumerate(times) if t < killed_at - 1.0}
    assert len(must_have) > 100  # not vacuous (fewer than the 300 of 2.5 s when this process ran late)
    assert must_have <= kept, f"lost {sorted(must_have - kept)[:10]}..."
    assert recording.metadata["robot"] == "irb2000"
    # The node's own output: at most 1 s of its cycles lost (200 at rate_hz 200), of the cycles it ran.
    statuses = recording.topics[f"{ros.namespace}/ik_node/status"].count
    assert len(received) > 100  # not vacuous: it ran (about 500 cycles in 2.5 s on an idle machine)
    assert statuses >= len(received) - 200, (statuses, len(received))
    assert recording.topics[f"{ros.namespace}/joint_velocity_cmd"].count >= statuses - 1  # its commands with them
    # the plain mcap way on a torn file (docs/recording.md): non-seeking reader, file order
    sequences: dict[str, list[int]] = {}
    with open(tmp_path / "killed.mcap", "rb") as stream:
        try:
            for _schema, channel, message in NonSeekingReader(stream, validate_crcs=False).iter_messages(log_time_order=False):
                sequences.setdefault(channel.topic, []).append(message.sequence)
        except Exception:  # noqa: BLE001 - the torn end
            pass
    assert len(sequences[topic]) == recording.topics[topic].count
    for name, numbers in sequences.items():  # each channel's messages numbered 1, 2, …: no hole before the tear
        assert numbers == list(range(1, len(numbers) + 1)), name


#: (sec, nanosec) header stamps: before 1970 (MCAP's times are uint64), the largest a Time holds, zero, tiny.
STAMPS = [(-1, 0), (-(2**31), 999_999_999), (2**31 - 1, 2**32 - 1), (0, 0), (0, 1)]


def test_header_stamps_mcap_cannot_hold_stop_neither_the_node_nor_its_input(ros, tmp_path):
    """A PoseStamped or JointState stamped before 1970 once crashed the recorder (struct.error) and the node."""
    node = ros.add(
        IkNode(
            overrides={"robot": "irb2000", "rate_hz": 200.0, "recording.folder": str(tmp_path), "recording.file": "stamps.mcap"},
            **ros.kwargs(),
        )
    )
    twist_pub, state_pub, pose_pub = _input_publishers(ros)
    robot = load_robot("irb2000")
    pose_channel = node.recorder.channels["ee_pose"]
    for k, (sec, nanosec) in enumerate(STAMPS):
        q = np.array(Q) + 0.01 * k  # each state distinct: the node must be using this very one
        state = JointState(name=NAMES, position=q.tolist())
        pose = pose_message(robot.forward(q), "base_link", 0)
        for message in (state, pose):
            message.header.stamp.sec, message.header.stamp.nanosec = sec, nanosec
        state_pub.publish(state)
        pose_pub.publish(pose)
        twist_pub.publish(twist_message([0.01, 0, 0, 0, 0, 0]))
        assert ros.spin_until(lambda k=k: node.recorder.counts[pose_channel] > k and node.messages_received >= 2 * (k + 1))
        assert ros.spin_until(lambda k=k: node.inputs.taken["joint_states"] > k)  # decoded by the next cycle
        np.testing.assert_array_equal(node.controller._q, q)
    ros.spin_for(0.05)
    counters = node.controller.counters
    assert counters.joint_states == len(STAMPS) and counters.rejected_joint_states == 0
    assert node.recorder is not None and node.recorder.error is None
    node.close()
    recording = read_recording(tmp_path / "stamps.mcap")
    assert recording.complete
    for topic in ("joint_states", "ee_pose"):
        stored = recording.topics[f"{ros.namespace}/{topic}"]
        assert len(stored.log_times) == len(STAMPS) and list(stored.publish_times) == list(stored.log_times), topic
        messages, _ = recording.decode(stored)
        assert [(m.header.stamp.sec, m.header.stamp.nanosec) for m in messages] == STAMPS, topic  # kept as sent
    commands, _ = recording.decode(recording.topics[f"{ros.namespace}/joint_velocity_cmd"])
    assert any(np.any(m.data) for m in commands)  # the loop ran on those states


def _fds_to(path: str) -> int:
    """How many of this process's file descriptors point at ``path``."""
    return _fds_of("self", path)


def _fds_of(pid: int | str, path: str) -> int:
    count = 0
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        with contextlib.suppress(OSError):
            count += os.readlink(fd) == path
    return count


def test_a_failing_recorder_closes_its_file_and_keeps_the_first_error():
    before = _fds_to("/dev/full")
    # every write reaching the device fails: ENOSPC (opened by hand: the writer never opens an existing path)
    recorder = RecordingFile("/dev/full", opener=lambda path: open(path, "wb"))  # noqa: SIM115 - closed by the writer
    channel = recorder.add_channel("/twist_cmd", "geometry_msgs/msg/Twist", message_definition("geometry_msgs/msg/Twist"))
    assert _fds_to("/dev/full") == before + 1
    recorder.write(channel, serialize_message(twist_message([0.1, 0, 0, 0, 0, 0])))
    recorder.flush()
    assert recorder.closed and "No space left" in recorder.error
    assert _fds_to("/dev/full") == before  # the handle is gone, not left open until the process ends
    first = recorder.error
    recorder.write(channel, b"\0" * 52)  # ignored, no exception
    recorder.close()
    assert recorder.error == first


def test_a_recording_that_fails_mid_run_is_closed_and_reported_and_control_goes_on(ros, tmp_path):
    """A file-size limit (what a full disk does, per process) makes the writes fail with EFBIG after a while."""
    process = _start_recording_node(ros, tmp_path, "limited.mcap")
    path = str(tmp_path / "limited.mcap")
    try:
        probe = ros.node("probe")
        twist_pub = probe.create_publisher(Twist, "twist_cmd", DEPTH)
        state_pub = probe.create_publisher(JointState, "joint_states", DEPTH)
        commands: list[float] = []
        probe.create_subscription(Float64MultiArray, "joint_velocity_cmd", lambda m: commands.append(abs(m.data[0])), 100)

        def stream(seconds: float) -> None:
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                twist_pub.publish(twist_message([0.05, 0, 0, 0, 0, 0]))
                state_pub.publish(JointState(name=NAMES, position=Q))
                ros.spin_for(0.005)

        def failed() -> bool:
            stream(0.05)
            return "recording stopped" in output_of(process)

        def twists_on_disk() -> bool:
            stream(0.05)
            with contextlib.suppress(FileNotFoundError, RecordingError):
                twists = read_recording(path).topics.get(f"{ros.namespace}/twist_cmd")  # a channel with its first message
                return twists is not None and twists.count > 0
            return False

        # the limit is set once twists are on disk (a fixed size raced the first chunk on a slow machine), and
        # is reached after a few more chunks; Python ignores SIGXFSZ, so write() fails with EFBIG
        assert ros.spin_until(twists_on_disk, 30.0), output_of(process)
        limit = Path(path).stat().st_size + 16 * 1024
        resource.prlimit(process.pid, resource.RLIMIT_FSIZE, (limit, limit))
        assert ros.spin_until(failed, 30.0), output_of(process)
        assert _fds_of(process.pid, path) == 0, "the failed recording's file is still open"
        commands.clear()
        assert ros.spin_until(lambda: stream(0.05) or len(commands) > 20, 30.0)  # counted, not timed
        assert commands[-1] > 0  # still controlling
    finally:
        code, output = stop_node(process)
    assert code == 0, output
    assert "incomplete" in output and "recording finished" not in output, output
    recording = read_recording(path)
    assert not recording.complete and recording.topics[f"{ros.namespace}/twist_cmd"].count > 0
    assert Path(path).stat().st_size <= limit


# -- runs never clobber a file and never grow without bound ------------------------------------------------
def _ik_node(ros: Ros, **parameters) -> IkNode:
    return ros.add(
        IkNode(overrides={"robot": "irb2000", "rate_hz": 200.0, "recording.flush_period": 0.05, **parameters}, **ros.kwargs())
    )


def test_a_name_in_use_is_never_overwritten(ros, tmp_path):
    """An earlier run's file, and two nodes given the same recording.file (or starting in the same millisecond):
    once the second opened the first's file with "wb" and both said "recording finished" over one torn file."""
    earlier = tmp_path / "run.mcap"
    earlier.write_bytes(b"an earlier run")
    first = _ik_node(ros, **{"recording.folder": str(tmp_path), "recording.file": "run.mcap"})
    second = _ik_node(ros, **{"recording.folder": str(tmp_path), "recording.file": "run.mcap"})
    assert earlier.read_bytes() == b"an earlier run"
    assert (first.recorder.path.name, second.recorder.path.name) == ("run-1.mcap", "run-2.mcap")
    twist_pub, state_pub, _ = _input_publishers(ros)
    for k in range(20):
        twist_pub.publish(twist_message([0.01 * k, 0, 0, 0, 0, 0]))
        state_pub.publish(JointState(name=NAMES, position=Q))
        assert ros.spin_until(lambda k=k: min(first.messages_received, second.messages_received) >= 2 * (k + 1))
    first.close()
    second.close()
    for node in (first, second):
        recording = read_recording(node.recorder_path)
        assert recording.complete and recording.topics[f"{ros.namespace}/twist_cmd"].count == 20
        assert recording.metadata["run"] == node.recorder_path.stem
    assert earlier.read_bytes() == b"an earlier run"


def _recorder(node, folder: Path, name: str = "run.mcap", **limits):
    from gdls_ik.ros.recorder import RunRecorder

    started = RunRecorder.start(
        node,
        folder,
        name,
        {"twist_cmd": ("/twist_cmd", Twist)},
        {"robot": "irb2000"},
        chunk_size=2048,
        compression="zstd",
        **limits,
    )
    assert not isinstance(started, str), started
    return started


def _stream(recorder, count: int, start: int = 0) -> None:
    for k in range(start, start + count):
        data = serialize_message(twist_message([1e-4 * k, 0.5, 0, 0, 0, 0]))
        recorder.record("twist_cmd", data, 1_700_000_000_000_000_000 + k * 1_000_000)
        if k % 50 == 49:
            recorder.flush()


def test_a_run_splits_by_size_and_by_duration_into_complete_files_read_as_one(ros, tmp_path):
    from gdls_ik.recording.reader import run_files
    from gdls_ik.review.analysis import analyse

    node = ros.node("recorder")
    recorder = _recorder(node, tmp_path, max_file_size=20_000)
    _stream(recorder, 3000)
    recorder.flush()
    assert recorder.run.writer is not None
    recorder.run.writer.opened_at -= 3600.0  # an hour old: no split by time asked for, none made
    recorder.flush()
    count = len(recorder.files)
    recorder.run.max_duration = 60.0
    recorder.run.writer.opened_at -= 120.0  # two minutes old: split by time
    recorder.flush()
    assert len(recorder.files) == count + 1
    _stream(recorder, 10, 3000)
    recorder.close()
    files = recorder.files
    assert count >= 3 and [p.name for p in files[:3]] == ["run.mcap", "run_0001.mcap", "run_0002.mcap"]
    assert sorted(files) == files == run_files(tmp_path)
    assert all(p.stat().st_size < 20_000 + 4096 for p in files[:-2])  # split within a chunk (and the summary) of the size
    total = 0
    for index, path in enumerate(files):
        with open(path, "rb") as stream:  # each file complete on its own, with the run's metadata
            reader = make_reader(stream)
            assert reader.get_summary() is not None
            metadata = {m.name: m.metadata for m in reader.iter_metadata()}["gdls_ik"]
            sequences = [m.sequence for _, _, m in reader.iter_messages()]
        assert (metadata["run"], metadata["split_index"], metadata["robot"]) == ("run", str(index), "irb2000")
        assert sequences == list(range(1, len(sequences) + 1))  # each file numbers its messages from 1, no hole
        total += len(sequences)
    assert total == 3010  # nothing lost at a split (the values below: nothing repeated, in order)
    for name in (files[0], files[2], tmp_path):  # any file of the run, or its folder: the whole run
        recording = read_recording(name)
        assert recording.files == files and recording.complete
        assert [round(m.linear.x * 1e4) for m in recording.messages("/twist_cmd")] == list(range(3010))
    assert [t.count for t in analyse(files[1]).topics] == [3010]


def test_the_folder_cap_removes_only_this_runs_own_files(ros, tmp_path):
    """Another node's run, an earlier run of this very node (same name: once removed, as ownership was by node
    name) and a foreign file are kept; the run makes room by removing its own oldest files, within the cap."""
    node, other = ros.node("recorder"), ros.node("other")
    foreign = tmp_path / "notes.mcap"
    foreign.write_bytes(b"x" * 30_000)
    theirs = _recorder(other, tmp_path, "theirs.mcap")
    _stream(theirs, 1000)
    theirs.close()
    earlier = _recorder(node, tmp_path, "earlier.mcap")
    _stream(earlier, 1000)
    earlier.close()
    kept = {p: p.read_bytes() for p in (foreign, theirs.path, earlier.path)}
    cap = 200_000
    recorder = _recorder(node, tmp_path, max_file_size=20_000, max_total_size=cap)
    _stream(recorder, 20_000)
    recorder.close()
    assert recorder.health.ok, recorder.health
    assert recorder.removed and recorder.removed[0] == recorder.files[0]  # its own oldest first
    assert all(p.read_bytes() == data for p, data in kept.items())
    assert recorder.files[-1].exists() and not recorder.files[0].exists()
    assert sum(p.stat().st_size for p in tmp_path.glob("*.mcap")) <= cap
    remaining = [p for p in recorder.files if p.exists()]
    recording = read_recording(remaining[0])  # what is left of the run reads as one, from its oldest file left
    assert recording.files == remaining and recording.complete


def test_the_default_folder_is_under_ros_home(ros, tmp_path, monkeypatch):
    monkeypatch.setenv("ROS_HOME", str(tmp_path / "ros_home"))
    node = _ik_node(ros, **{"recording.file": "default.mcap"})
    assert node.recorder.path == tmp_path / "ros_home" / "gdls_ik" / "recordings" / "default.mcap"


def test_an_oversized_joint_state_is_recorded_as_a_summary(ros, tmp_path):
    """A legal 300 kB JointState (ik_node refuses to decode it) goes into the recording as a ~300-byte summary on
    ~/recording_refused, the normal ones whole (before: every such message recorded whole, 20–35 MB/s to disk)."""
    from std_msgs.msg import String

    node = _ik_node(ros, **{"recording.folder": str(tmp_path), "recording.file": "huge.mcap"})
    _, state_pub, _ = _input_publishers(ros)
    huge = JointState(name=[f"extra_joint_{i:05d}" for i in range(10_000)], position=[0.0] * 10_000)
    for k in range(5):
        state_pub.publish(JointState(name=NAMES, position=Q))
        state_pub.publish(huge)
        assert ros.spin_until(lambda k=k: node.messages_received >= 2 * (k + 1))
    path = node.recorder.path
    node.close()
    assert node.recorder is None and "failed" not in node.recording.note
    recording = read_recording(path)
    assert recording.topics[f"{ros.namespace}/joint_states"].count == 5
    refused = recording.topics[f"{ros.namespace}/ik_node/recording_refused"]
    assert refused.count == 5 and path.stat().st_size < 60_000
    import json

    summary = json.loads(deserialize_message(refused.data[0], String).data)
    assert summary["topic"] == f"{ros.namespace}/joint_states" and summary["bytes"] > 250_000


def test_two_ik_node_processes_named_alike_sharing_a_folder_keep_each_others_files(ros, tmp_path):
    """Two ik_node processes called /ik_node recording into one folder, each with a cap it has to enforce (before:
    the one with a cap deleted the file the other was still writing — ownership was by node name)."""
    parameters = {
        "robot": "irb2000",
        "recording.folder": str(tmp_path),
        "recording.file": "shared.mcap",
        "recording.chunk_size": 2048,
        "recording.flush_period": 0.05,
        "recording.max_file_size": 80_000,
        "recording.max_total_size": 800_000,
        "rate_hz": 200.0,
        "qos_depth": DEPTH,
    }
    processes = [start_node("ik_node", parameters, ros.domain_id, ros.namespace) for _ in range(2)]
    try:
        probe = ros.node("probe")
        twist_pub = probe.create_publisher(Twist, "twist_cmd", DEPTH)
        state_pub = probe.create_publisher(JointState, "joint_states", DEPTH)
        assert ros.spin_until(lambda: twist_pub.get_subscription_count() >= 2, 30.0)
        samples: list[int] = []

        def removed_some() -> bool:
            for _ in range(10):
                twist_pub.publish(twist_message([0.05, 0, 0, 0, 0, 0]))
                state_pub.publish(JointState(name=NAMES, position=Q))
                ros.spin_for(0.002)
            samples.append(sum(p.stat().st_size for p in tmp_path.glob("*.mcap") if p.exists()))
            return all("recording: removed" in output_of(p) for p in processes)

        assert ros.spin_until(removed_some, 120.0), [
            [line for line in output_of(p).splitlines() if "record" in line][-5:] for p in processes
        ]
        for process in processes:  # neither process's open file is gone from under it
            open_files = [os.readlink(f"/proc/{process.pid}/fd/{fd}") for fd in os.listdir(f"/proc/{process.pid}/fd")]
            recordings = [f for f in open_files if f.startswith(str(tmp_path))]
            assert recordings and not any("(deleted)" in f for f in recordings), (recordings, output_of(process)[-2000:])
    finally:
        outputs = [stop_node(p) for p in processes]
    for code, output in outputs:
        assert code == 0, output
    # each removed only files of its own run: the run's name is in every path it removed
    for _, output in outputs:
        started = [line for line in output.splitlines() if "recording finished:" in line]
        assert started, output
        run = Path(started[-1].split("recording finished: ")[1].split(" ")[0]).stem
        removed = [line.split("removed ")[1].split(" ")[0] for line in output.splitlines() if "recording: removed" in line]
        assert removed and all(Path(p).name.startswith(run + "_") or Path(p).name == run + ".mcap" for p in removed)
    assert max(samples) <= 800_000


def test_a_recording_says_the_parameters_in_effect_when_it_started(ros, tmp_path):
    """Parameters changed at run time, then a cleanup and a configure: the new recording's ``ik_parameters`` are
    the changed values the node now runs with (they once were the node's start values in every later run)."""
    from rclpy.lifecycle import TransitionCallbackReturn
    from rclpy.parameter import Parameter

    node = ros.add(IkNode(overrides={"robot": "irb2000", "recording.folder": str(tmp_path)}, **ros.kwargs()))
    first = node.recorder_path
    assert first is not None
    start = {"lambda_max": node.config.lambda_max, "epsilon": node.config.epsilon}
    changed = {"lambda_max": start["lambda_max"] * 2, "epsilon": start["epsilon"] * 3, "nullspace.posture": [0.1] * 6}
    # As the parameter service gives them: the array an array.array (YAML cannot dump one: the configure that
    # dumped it failed, unlogged, and left the node unconfigured)
    parameters = [Parameter.from_parameter_msg(Parameter(k, value=v).to_parameter_msg()) for k, v in changed.items()]
    assert type(parameters[-1].value).__name__ == "array"
    results = node.set_parameters_atomically(parameters)
    assert results.successful, results.reason
    assert node.config.lambda_max == changed["lambda_max"]
    for transition in (node.trigger_deactivate, node.trigger_cleanup, node.trigger_configure, node.trigger_activate):
        assert transition() == TransitionCallbackReturn.SUCCESS
    second = node.recorder_path
    assert second is not None and second != first
    node.close()
    ros.executor.remove_node(node)
    before = read_recording(first).ik_parameters()
    assert {k: before[k] for k in start} == start  # the first run's, as it started
    again = read_recording(second).ik_parameters()
    assert {k: again[k] for k in changed} == changed, again


def test_the_node_flushes_its_recording_every_flush_period_while_it_runs(ros, tmp_path):
    """A few poses (far less than a chunk) are on disk, readable from the unfinished file, within flush periods,
    and again after a cleanup and a new configure (the node's one flush timer is started again for the new run)."""
    from rclpy.lifecycle import TransitionCallbackReturn

    from gdls_ik.ros.ik_node import IkNode as Node

    overrides = {
        "robot": "irb2000",
        "rate_hz": 2.0,  # few cycles: their messages never fill the chunk
        "recording.folder": str(tmp_path),
        "recording.file": "flushed.mcap",
        "recording.flush_period": 0.05,
        "recording.chunk_size": 32 << 20,
    }
    node = ros.add(Node(overrides=overrides, **ros.kwargs()))
    _, _, pose_pub = _input_publishers(ros)
    robot = load_robot("irb2000")

    def poses_on_disk(path: Path) -> int:
        with contextlib.suppress(FileNotFoundError, RecordingError):
            poses = read_recording(path).topics.get(f"{ros.namespace}/ee_pose")
            return poses.count if poses is not None else 0
        return 0

    paths = []
    for run in range(2):
        path = node.recorder_path
        assert path is not None and path not in paths
        paths.append(path)
        for _ in range(3):
            pose_pub.publish(pose_message(robot.forward(np.array(Q)), "base_link", 0))
        assert ros.spin_until(lambda path=path: poses_on_disk(path) >= 3, 30.0), run
        assert not read_recording(path).complete  # still being written: a flush put them there
        if run == 0:
            for transition in (node.trigger_deactivate, node.trigger_cleanup, node.trigger_configure, node.trigger_activate):
                assert transition() == TransitionCallbackReturn.SUCCESS
    node.close()


def test_a_node_configured_again_keeps_one_raw_subscription_a_recorded_only_topic(ros, tmp_path):
    """Each run subscribed raw to ee_pose and /parameter_events and no cleanup destroyed them: a node taken
    through cleanup and configure three times had 6 subscriptions more, each ee_pose handed to every old one."""
    from rclpy.lifecycle import TransitionCallbackReturn

    node = ros.add(IkNode(overrides={"robot": "irb2000", "rate_hz": 50.0, "recording.folder": str(tmp_path)}, **ros.kwargs()))
    _, _, pose_pub = _input_publishers(ros)
    robot = load_robot("irb2000")
    before = len(list(node.subscriptions))
    for _ in range(3):
        for transition in (node.trigger_deactivate, node.trigger_cleanup, node.trigger_configure, node.trigger_activate):
            assert transition() == TransitionCallbackReturn.SUCCESS
    assert len(list(node.subscriptions)) == before
    pose_channel = node.recorder.channels["ee_pose"]
    pose_pub.publish(pose_message(robot.forward(np.array(Q)), "base_link", 0))
    assert ros.spin_until(lambda: node.recorder.counts[pose_channel] == 1)  # the new run's subscription records
    ros.spin_for(0.05)
    assert node.recorder.counts[pose_channel] == 1
    node.close()
