"""Recordings for the review tests, written with the real recorder's file writer (``RecordingFile``).

The content comes from a real offline rollout, serialized with ``rclpy.serialization.serialize_message``
and timed as docs/recording.md specifies (ik_node's two outputs of a cycle share the cycle's instant), so the
review's recomputed numbers can be checked against the rollout's own.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import yaml

from gdls_ik.control.status import STATUS_FIELDS, STATUS_LABEL, StatusCode, pack_status
from gdls_ik.kinematics.robot import Robot
from gdls_ik.recording.file_writer import RecordingFile
from gdls_ik.ros.msg_definitions import message_definition
from gdls_ik.simulation.rollout import Rollout


class ContractWriter:
    """A recording of the contract's topics through :class:`RecordingFile`; ``add`` serializes and writes."""

    TOPICS: ClassVar[dict[str, str]] = {
        "/twist_cmd": "geometry_msgs/msg/Twist",
        "/joint_states": "sensor_msgs/msg/JointState",
        "/joint_velocity_cmd": "std_msgs/msg/Float64MultiArray",
        "/ik_node/status": "std_msgs/msg/Float64MultiArray",
        "/ee_pose": "geometry_msgs/msg/PoseStamped",
        "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
        "/parameter_events": "rcl_interfaces/msg/ParameterEvent",
    }

    def __init__(self, path: Path, chunk_size: int = 64 * 1024, stamped: bool = False) -> None:
        self.recorder = RecordingFile(path, chunk_size=chunk_size)
        topics = dict(self.TOPICS, **({"/twist_cmd": "geometry_msgs/msg/TwistStamped"} if stamped else {}))
        self.channels = {
            topic: self.recorder.add_channel(topic, name, message_definition(name)) for topic, name in topics.items()
        }

    def metadata(self, values: dict[str, str]) -> None:
        self.recorder.add_metadata(values)

    def add(self, topic: str, message: Any, log_time: int) -> None:
        from rclpy.serialization import serialize_message

        self.recorder.write(self.channels[topic], serialize_message(message), log_time)

    def flush(self) -> None:
        self.recorder.flush()

    def close(self) -> None:
        self.recorder.close()
        assert self.recorder.error is None, self.recorder.error


def recording_metadata(robot: Robot, parameters: dict[str, Any], trajectory: str) -> dict[str, str]:
    return {
        "format_version": "1",
        "robot": robot.name,
        "robot_model": robot.to_yaml(),
        "joint_names": ",".join(robot.joint_names),
        "ik_parameters": yaml.safe_dump(parameters),
        "trajectory": trajectory,
        "started_at": "2026-12-12T00:00:00.000Z",
    }


def write_rollout(
    writer: ContractWriter,
    robot: Robot,
    result: Rollout,
    row: int,
    parameters: dict[str, Any],
    trajectory: str,
    *,
    start_ns: int = 1_700_000_000_000_000_000,
    jitter_ns: int = 0,
    stale_for: float = 0.0,
    flush_every: int = 0,
    pace: float = 0.0,
    seed: int = 0,
    tool_frame: str = "",
    record_status: bool = True,
    parameter_change: tuple[float, str, float] | None = None,
    status_every: int = 1,
) -> None:
    """Row ``row`` of ``result`` as a recording: one cycle per step, every topic, with optional receive jitter.

    ``stale_for``: after the last step, that many seconds of cycles without twists, the arm held at rest and
    the status at STALE_COMMAND (what ik_node does once the player has stopped).
    ``flush_every``: flush after that many cycles (the recorder's periodic flush). ``pace``: sleep per cycle.
    ``tool_frame``: publish TwistStamped in that frame (the writer must be ``stamped``), rotated from the base.
    ``record_status``: record ik_node's status topic. ``parameter_change``: (t, name, value) as a /parameter_events message.
    ``status_every``: the status every that many cycles and at each change of code, as ik_node records it with
    ``status_decimation`` (which the caller puts in ``parameters``).
    """
    import time

    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
    from rcl_interfaces.msg import Parameter, ParameterEvent, ParameterType, ParameterValue
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    writer.metadata(recording_metadata(robot, parameters, trajectory))
    rng = np.random.default_rng(seed)
    lambda_max = float(parameters.get("lambda_max", 0.0))
    poses = robot.forward(result.q[:, row])
    steps = len(result.times)
    extra = round(stale_for / result.dt)
    last_code = None
    for k in range(steps + extra):
        k_cycle = k
        t = k * result.dt
        stamp = start_ns + round(t * 1e9)
        jitter = int(rng.integers(0, jitter_ns + 1)) if jitter_ns else 0
        log = stamp + jitter
        stale = k >= steps
        k = min(k, steps)  # held at the final configuration
        state = JointState()
        state.header.stamp.sec, state.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        state.name = list(robot.joint_names)
        state.position = [float(v) for v in result.q[k, row]]
        writer.add("/joint_states", state, log)  # before the twist in file order
        pose = PoseStamped()
        pose.header.stamp = state.header.stamp
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (float(v) for v in poses[k, :3, 3])
        writer.add("/ee_pose", pose, log + 1000)
        if not stale:
            v = result.twist[k, row]
            if tool_frame:  # [v; ω]_tool = Rᵀ [v; ω]_base
                rotation = poses[k, :3, :3]
                v = np.concatenate([rotation.T @ v[:3], rotation.T @ v[3:]])
                message = TwistStamped()
                message.header.stamp = state.header.stamp
                message.header.frame_id = tool_frame
                twist = message.twist
            else:
                message = twist = Twist()
            twist.linear.x, twist.linear.y, twist.linear.z = (float(x) for x in v[:3])
            twist.angular.x, twist.angular.y, twist.angular.z = (float(x) for x in v[3:])
            writer.add("/twist_cmd", message, log)  # t = 0 of the review: the first twist
        if parameter_change is not None and abs(t - parameter_change[0]) < result.dt / 2:
            event = ParameterEvent(node="/ik_node")
            event.changed_parameters = [
                Parameter(
                    name=parameter_change[1],
                    value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=parameter_change[2]),
                )
            ]
            writer.add("/parameter_events", event, log + 6000)
        qdot = np.zeros(robot.dof) if stale else result.qdot[k, row]
        sigma = result.sigma[min(k, steps - 1), row]
        command = Float64MultiArray()
        command.data = [float(x) for x in qdot]
        writer.add("/joint_velocity_cmd", command, log + 3000)  # the cycle's instant, shared
        damping = result.damping[min(k, steps - 1), row]
        if stale:
            code = StatusCode.STALE_COMMAND
        elif damping.max() > 1e-3 * lambda_max and lambda_max > 0:
            code = StatusCode.DAMPING
        else:
            code = StatusCode.OK
        status = Float64MultiArray()
        status.layout.dim = [MultiArrayDimension(label=STATUS_LABEL, size=len(STATUS_FIELDS), stride=len(STATUS_FIELDS))]
        error = 0.0 if stale else float(np.linalg.norm(result.cartesian_error[k, row]))
        status.data = pack_status(code, sigma, damping, error, float(np.linalg.norm(qdot)), 1.0)
        if record_status and (k_cycle % status_every == 0 or code != last_code):
            writer.add("/ik_node/status", status, log + 3000)
            last_code = code
        if k % 50 == 0:
            diagnostics = DiagnosticArray()
            diagnostics.status = [DiagnosticStatus(name="ik_node", message="ok")]
            writer.add("/diagnostics", diagnostics, log + 5000)
        if flush_every and (k + 1) % flush_every == 0:
            writer.flush()
        if pace:
            time.sleep(pace)


def copy_without(
    source: Path, target: Path, *suffixes: str, drop_metadata: str = "", metadata: dict[str, str] | None = None
) -> Path:
    """``source`` rewritten to ``target`` without the channels whose topic ends with one of ``suffixes`` (what a
    recording by an ik_node that did not record them looks like), the metadata key ``drop_metadata`` removed
    from every metadata record and ``metadata`` added; schemas, metadata and messages otherwise as they were,
    byte for byte. ``target`` must be in another folder than ``source``: the review finds a run's files by their
    metadata, and beside the original the copy would be read as one run with it."""
    assert target.parent.resolve() != source.parent.resolve(), "the copy and its source would be one run"
    target.parent.mkdir(parents=True, exist_ok=True)
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer

    with source.open("rb") as stream, target.open("wb") as out:
        reader = make_reader(stream)
        header = reader.get_header()
        writer = Writer(out, compression=CompressionType.ZSTD)
        writer.start(profile=header.profile, library=header.library)
        for record in reader.iter_metadata():
            kept = {k: v for k, v in record.metadata.items() if k != drop_metadata}
            writer.add_metadata(record.name, {**kept, **(metadata or {})})
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if channel.topic.endswith(suffixes):
                continue
            if channel.id not in channels:
                assert schema is not None
                if schema.id not in schemas:
                    schemas[schema.id] = writer.register_schema(schema.name, schema.encoding, schema.data)
                channels[channel.id] = writer.register_channel(channel.topic, channel.message_encoding, schemas[schema.id])
            writer.add_message(channels[channel.id], message.log_time, message.data, message.publish_time, message.sequence)
        writer.finish()
    return target


#: The node parameters a review reads beside a method's: Δ, the stale timeout, the rate.
REVIEW_IK = {"max_joint_velocity": 0.8, "command_timeout": 0.1, "rate_hz": 100.0}


def write_gdls_and_dls_runs(folder: Path, gdls: str, dls: str, torn: tuple[str, str]) -> None:
    """Into ``folder``: ``<gdls>.mcap`` and ``<dls>.mcap``, gdls and dls recordings of one rollout of the
    paper's trajectory 1; ``torn[1]``, the first half of the file named ``torn[0]``; and ``notes.mcap``, a file
    that is no recording."""
    from gdls_ik import Resolver, load_robot
    from gdls_ik.simulation.rollout import rollout
    from gdls_ik.trajectories.trajectory import load_trajectory

    trajectory, robot = load_trajectory("irb2000_1"), load_robot("irb2000")
    result = rollout(robot, trajectory, [Resolver("gdls", lambda_max=0.09, epsilon=0.037), Resolver("dls", lambda_max=0.09)])
    methods = [(gdls, {"method": "gdls", "lambda_max": 0.09, "epsilon": 0.037}), (dls, {"method": "dls", "lambda_max": 0.09})]
    for row, (name, parameters) in enumerate(methods):
        writer = ContractWriter(folder / f"{name}.mcap")
        write_rollout(writer, robot, result, row, {**parameters, **REVIEW_IK}, trajectory.name, stale_for=0.3)
        writer.close()
    whole = (folder / f"{torn[0]}.mcap").read_bytes()
    (folder / f"{torn[1]}.mcap").write_bytes(whole[: len(whole) // 2])
    (folder / "notes.mcap").write_text("not a recording")
