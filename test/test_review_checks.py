"""The review is not fooled by a recording whose metadata disagrees with its messages, nor by a path it cannot follow.

The recordings are made by the real nodes (``gdls_ik.ros.demo``: ik_node, sim_arm and twist_player over DDS,
ik_node recording) and then rewritten with the ``mcap`` library as a careless or hostile edit would leave them
— one digit of the robot model, ``rate_hz``, a topic renamed or dropped — every message byte for byte as
recorded. The untouched recording gets none of the notes, so each note is the edit's.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml

pytest.importorskip("rclpy")
pytest.importorskip("gdls_ik.ros.demo")

from ros_support import next_domain_id, ros_env

from gdls_ik.review import review_recording
from gdls_ik.review.cli import main as review_main


@pytest.fixture(scope="module")
def demo(tmp_path_factory) -> Path:
    """A real ik_node recording of irb2000_1 (the demo's closed loop)."""
    folder = tmp_path_factory.mktemp("demo")
    domain = next_domain_id()
    command = [sys.executable, "-m", "gdls_ik.ros.demo", "--folder", str(folder), "--domain-id", str(domain)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120, env=ros_env(domain))
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    return (folder / "latest.mcap").resolve()


def rewritten(
    source: Path,
    target: Path,
    metadata: Callable[[dict[str, str]], dict[str, str]] = lambda m: m,
    topics: dict[str, str | None] | None = None,
    message: Callable[[str, bytes], bytes] = lambda topic, data: data,
) -> Path:
    """``source`` written again to ``target`` (another folder: a run's files are found by their metadata) with
    the ``gdls_ik`` metadata passed through ``metadata``, topics renamed (``None``: dropped), and each message's
    bytes through ``message(topic, data)``."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer

    target.parent.mkdir(parents=True, exist_ok=True)
    renames = topics or {}
    with source.open("rb") as stream, target.open("wb") as out:
        reader = make_reader(stream)
        header = reader.get_header()
        writer = Writer(out, compression=CompressionType.ZSTD)
        writer.start(profile=header.profile, library=header.library)
        for record in reader.iter_metadata():
            values = metadata(dict(record.metadata)) if record.name == "gdls_ik" else dict(record.metadata)
            writer.add_metadata(record.name, values)
        schemas: dict[int, int] = {}
        channels: dict[int, int | None] = {}
        summary = reader.get_summary()
        assert summary is not None
        for channel in summary.channels.values():  # every channel, also those without messages
            topic = renames.get(channel.topic, channel.topic)
            if topic is None:
                channels[channel.id] = None
                continue
            schema = summary.schemas[channel.schema_id]
            if schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(schema.name, schema.encoding, schema.data)
            channels[channel.id] = writer.register_channel(topic, channel.message_encoding, schemas[schema.id])
        for _, channel, record in reader.iter_messages(log_time_order=False):
            if channels[channel.id] is not None:
                data = message(channel.topic, record.data)
                writer.add_message(channels[channel.id], record.log_time, data, record.publish_time, record.sequence)
        writer.finish()
    return target


def longer_link(metadata: dict[str, str]) -> dict[str, str]:
    """One digit of the irb2000's 0.71 m link changed: 0.91 m."""
    model = metadata["robot_model"]
    assert model.count("- 0.71\n") == 1
    return {**metadata, "robot_model": model.replace("- 0.71\n", "- 0.91\n")}


def notes(path: Path) -> list[str]:
    return review_recording(path, draw_figures=False).analyses[0].notes


@pytest.mark.ros
def test_the_real_recording_has_none_of_the_notes(demo, tmp_path):
    copy = rewritten(demo, tmp_path / "copy" / "run.mcap")
    found = notes(copy)
    assert not any("disagrees" in note or "in the recording" in note for note in found), found


@pytest.mark.ros
def test_a_robot_model_whose_fk_misses_the_recorded_ee_pose_is_noted(demo, tmp_path):
    """One digit of a link length (0.71 → 0.91 m): once accepted silently, a tracking error from the wrong
    model (tens of mm off the run's) reported as the run's."""

    def longer_link(metadata: dict[str, str]) -> dict[str, str]:
        model = metadata["robot_model"]
        assert model.count("- 0.71\n") == 1
        return {**metadata, "robot_model": model.replace("- 0.71\n", "- 0.91\n")}

    original = review_recording(rewritten(demo, tmp_path / "a" / "run.mcap"), draw_figures=False).analyses[0]
    edited = review_recording(rewritten(demo, tmp_path / "b" / "run.mcap", longer_link), draw_figures=False).analyses[0]
    shift = abs(edited.metrics.max_position_error_mm - original.metrics.max_position_error_mm)
    assert shift > 5.0  # the edit moves the review's numbers: what the note must warn of
    (note,) = [n for n in edited.notes if "robot_model disagrees" in n]
    assert "/ee_pose" in note and "matched by header stamp" in note
    median_mm = float(note.split(" is ")[1].split(" mm")[0])
    assert 100 < median_mm < 400  # 0.2 m of link, seen from the tool at the arm's configurations
    assert not any("disagrees" in n for n in original.notes)


@pytest.mark.ros
def test_without_matching_stamps_the_pose_is_checked_against_the_state_received_before(demo, tmp_path):
    """An ee_pose stamped by another clock (here 1 ms late): matched by receive time, within a cycle's motion."""
    from geometry_msgs.msg import PoseStamped
    from rclpy.serialization import deserialize_message, serialize_message

    def late(topic: str, data: bytes) -> bytes:
        if topic != "/ee_pose":
            return data
        pose = deserialize_message(data, PoseStamped)
        pose.header.stamp.nanosec = (pose.header.stamp.nanosec + 1_000_000) % 1_000_000_000
        return serialize_message(pose)

    assert not any("disagrees" in n for n in notes(rewritten(demo, tmp_path / "a" / "run.mcap", message=late)))
    found = notes(rewritten(demo, tmp_path / "b" / "run.mcap", longer_link, message=late))
    (note,) = [n for n in found if "robot_model disagrees" in n]
    assert "matched to the joint state received before" in note


@pytest.mark.ros
def test_a_rate_hz_that_disagrees_with_the_stamps_is_noted(demo, tmp_path):
    def faster(metadata: dict[str, str]) -> dict[str, str]:
        parameters = yaml.safe_load(metadata["ik_parameters"])
        assert parameters["rate_hz"] == 100.0
        return {**metadata, "ik_parameters": yaml.safe_dump({**parameters, "rate_hz": 900.0})}

    found = notes(rewritten(demo, tmp_path / "rate" / "run.mcap", faster))
    (note,) = [n for n in found if "rate_hz" in n]
    assert "rate_hz 900 disagrees with the stamps" in note and "/joint_velocity_cmd" in note
    hz = float(note.split(" intervals; ")[1].split(" Hz")[0])
    assert 80 < hz < 125  # what the node really ran at, 100 Hz


@pytest.mark.slow
@pytest.mark.parametrize(
    ("trigger", "rate_hz", "noted"),
    [("timer", 100.0, False), ("timer", 30.0, True), ("twist", 30.0, False), ("twist", 900.0, True)],
)
def test_the_rate_rule_follows_the_trigger(tmp_path, trigger, rate_hz, noted):
    """Cycles at 100 Hz: a timer runs one per 1/rate_hz; a twist-triggered node runs one per twist, faster than
    its timer is fine, slower than 2/rate_hz is not."""
    from recording_helpers import ContractWriter, write_rollout

    from gdls_ik import Resolver, load_robot
    from gdls_ik.simulation.rollout import rollout
    from gdls_ik.trajectories.trajectory import load_trajectory

    trajectory, robot = load_trajectory("irb2000_1"), load_robot("irb2000")
    result = rollout(robot, trajectory, [Resolver("dls", lambda_max=0.09)])
    writer = ContractWriter(tmp_path / "run.mcap")
    parameters = {"method": "dls", "lambda_max": 0.09, "max_joint_velocity": 0.8, "rate_hz": rate_hz, "trigger": trigger}
    write_rollout(writer, robot, result, 0, parameters, trajectory.name)
    writer.close()
    found = [n for n in notes(tmp_path / "run.mcap") if "rate_hz" in n]
    assert bool(found) == noted, found


@pytest.mark.parametrize(
    ("topic", "renamed", "named"),
    [
        ("/joint_velocity_cmd", "/joint_velocity_cmx", "joint_velocity_cmd"),
        ("/joint_velocity_cmd", None, "joint_velocity_cmd"),
        ("/joint_states", None, "joint_states"),
        ("/ik_node/status", None, "~/status"),
    ],
)
@pytest.mark.ros
def test_a_missing_or_renamed_topic_is_named_in_a_note(demo, tmp_path, topic, renamed, named):
    """Once the q̇ metrics (or the tracking error) vanished with no note naming what was missing."""
    found = notes(rewritten(demo, tmp_path / "edited" / "run.mcap", topics={topic: renamed}))
    (note,) = [n for n in found if n.startswith(f"no {named} topic")]
    if renamed is not None:
        assert f"{renamed} — renamed?" in note


@pytest.mark.ros
def test_a_topic_renamed_in_the_summary_only_is_not_taken_silently(demo, tmp_path):
    """The summary's channel record of /joint_velocity_cmd says /joint_velocity_cmx (one byte; the data section
    still says /joint_velocity_cmd): once the q̇ metrics vanished without a note. Either the reader keeps the
    data section's name (and the numbers are the run's), or a note names the topic that went missing."""
    data = demo.read_bytes()
    at = data.rindex(b"/joint_velocity_cmd")  # the summary's channel record (the data section's may sit compressed in a chunk)
    assert at > len(data) // 2
    edited = tmp_path / "edited" / "run.mcap"
    edited.parent.mkdir()
    edited.write_bytes(data[:at] + b"/joint_velocity_cmx" + data[at + len(b"/joint_velocity_cmx") :])
    original = review_recording(demo, draw_figures=False).analyses[0]
    analysis = review_recording(edited, draw_figures=False).analyses[0]
    if analysis.metrics is not None and analysis.metrics == original.metrics:
        return  # read right, whatever the summary says
    assert any(n.startswith("no joint_velocity_cmd topic") and "/joint_velocity_cmx — renamed?" in n for n in analysis.notes)


@pytest.mark.parametrize("kind", ["loop", "two-link loop", "name too long"])
def test_a_path_the_system_cannot_follow_is_one_line_and_exit_2(tmp_path, kind, capsys):
    """A symlink loop once raised a RuntimeError traceback (exit 1), a name too long an OSError."""
    if kind == "loop":
        path = tmp_path / "loop.mcap"
        path.symlink_to(path.name)
    elif kind == "two-link loop":
        path = tmp_path / "a.mcap"
        (tmp_path / "b.mcap").symlink_to("a.mcap")
        path.symlink_to("b.mcap")
    else:
        path = tmp_path / ("x" * 300 + ".mcap")
    assert review_main([str(path), "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("gdls-review: cannot open"), err
    reason = os.strerror(40) if "loop" in kind else os.strerror(36)  # ELOOP, ENAMETOOLONG
    assert reason in err


def _block(messages: list[tuple[int, bytes, int]]):
    """A Block of (channel, CDR bytes, receive time ns) as the scanner hands them out."""
    import numpy as np

    from gdls_ik.recording.reader import Block

    starts, ends, data = [], [], b""
    for _, payload, _ in messages:
        starts.append(len(data))
        data += payload
        ends.append(len(data))
        data += b"\xee" * 3  # records between messages: nothing may be read from there
    column = lambda k: np.array([m[k] for m in messages], dtype=np.int64)  # noqa: E731
    return Block(data, column(0), column(2), column(2), np.array(starts, dtype=np.int64), np.array(ends, dtype=np.int64))


@pytest.mark.parametrize("frame_id", ["", "w", "base", "base_lin", "base_link", "a_frame_name_of_23_chars"])
def test_pose_stamps_and_positions_read_from_the_bytes_are_the_messages(frame_id):
    """Every alignment of the position after a frame id of any length, against rclpy's own deserialisation."""
    import numpy as np
    from geometry_msgs.msg import PoseStamped
    from rclpy.serialization import serialize_message

    from gdls_ik.review.checks import header_stamps, pose_positions

    poses = []
    for k in range(3):
        pose = PoseStamped()
        pose.header.frame_id = frame_id
        pose.header.stamp.sec, pose.header.stamp.nanosec = 1_700_000_000 + k, 123_456_789 * k % 1_000_000_000
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = 0.1 * k + 0.5, -1.25, 2.0**-k
        poses.append(pose)
    block = _block([(1, serialize_message(p), 10 + k) for k, p in enumerate(poses)])
    index = np.arange(3)
    stamps, positions, ok = pose_positions(block, index)
    assert ok.all()
    np.testing.assert_array_equal(stamps, header_stamps(block, index))
    for pose, stamp, p in zip(poses, stamps, positions, strict=True):
        assert stamp == pose.header.stamp.sec * 1_000_000_000 + pose.header.stamp.nanosec
        assert list(p) == [pose.pose.position.x, pose.pose.position.y, pose.pose.position.z]


def test_a_pose_recorded_before_its_joint_state_waits_for_it():
    """The pose in one block, the joint state of its stamp in the next: matched by stamp all the same."""
    import numpy as np
    from geometry_msgs.msg import PoseStamped
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from gdls_ik import load_robot
    from gdls_ik.review.checks import PoseCheck
    from gdls_ik.review.setup import RunSetup

    robot = load_robot("irb2000")
    q = np.array([0.1, 0.3, -1.2, 0.2, 0.4, 0.0])
    p = robot.forward(q)[:3, 3] + [0.0, 0.0, 0.05]  # 50 mm off: the model disagrees
    pose, state = PoseStamped(), JointState(name=list(robot.joint_names), position=[float(v) for v in q])
    for message in (pose, state):
        message.header.stamp.sec = 42
    pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (float(v) for v in p)
    setup = RunSetup(None, robot, {}, None, None, None, None, 0.8, None, "", "", ())
    check = PoseCheck(setup)
    check.poses(_block([(1, serialize_message(pose), 100)]), np.arange(1), "/ee_pose")
    assert check.notes() == []  # nothing matched yet (and no joint state before it)
    block = _block([(2, serialize_message(state), 200)])
    check.states(block, np.arange(1), q[None, :])
    (note,) = check.notes()
    assert "50.00 mm" in note and "over 1 sample(s) matched by header stamp" in note


def test_a_rate_check_whose_intervals_are_mostly_zero_says_so_instead_of_failing():
    """Per-cycle outputs at the same instants twice (a run's files overlapping in time): the median interval is
    0. Before, the note divided by it and the review of the run failed (ZeroDivisionError)."""
    from types import SimpleNamespace

    import numpy as np

    from gdls_ik.recording.scan import Block
    from gdls_ik.review.checks import MIN_INTERVALS, RateCheck

    check = RateCheck(SimpleNamespace(parameters={"rate_hz": 100.0, "trigger": "timer"}))  # type: ignore[arg-type]
    times = np.repeat(np.arange(MIN_INTERVALS) * 10_000_000, 2).astype(np.int64)  # each instant twice
    empty = np.zeros(len(times), dtype=np.int64)
    check.add(Block(b"", empty, times, times, empty, empty), 0, "/joint_velocity_cmd")
    (note,) = check.notes()
    assert "rate_hz 100 disagrees" in note and "came every 0 ms" in note and "most at the instant of another" in note
