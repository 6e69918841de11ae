"""Read a gdls_ik recording back (complete or torn by a SIGKILL) and summarise the run in a few numbers.

The trajectory starts at the first ``/twist_cmd`` message (twist_player publishes nothing before its t = 0),
so the reference p_d(t) is evaluated at ``log_time − t0`` and compared with ``/ee_pose`` at its stamp.
"""

from __future__ import annotations

import struct
import tempfile
from collections import defaultdict
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
from numpy.typing import NDArray

from gdls_ik.robot import Robot, load_robot
from gdls_ik.status import StatusCode, unpack_status
from gdls_ik.trajectory import TrajectoryError, load_trajectory

Array = NDArray[np.float64]
METADATA_NAME = "gdls_ik"


@dataclass
class Recording:
    """Decoded messages per topic, in file order, with their times (ns), and the gdls_ik metadata."""

    path: Path
    complete: bool
    metadata: dict[str, str] = field(default_factory=dict)
    messages: dict[str, list[Any]] = field(default_factory=lambda: defaultdict(list))
    log_times: dict[str, list[int]] = field(default_factory=lambda: defaultdict(list))
    publish_times: dict[str, list[int]] = field(default_factory=lambda: defaultdict(list))
    schemas: dict[str, str] = field(default_factory=dict)

    def count(self, topic: str) -> int:
        return len(self.messages.get(topic, ()))

    def robot(self) -> Robot:
        """The robot model stored in the metadata."""
        with tempfile.NamedTemporaryFile("w", suffix=".yaml") as model:
            model.write(self.metadata["robot_model"])
            model.flush()
            return load_robot(model.name)

    def ik_parameters(self) -> dict[str, Any]:
        return yaml.safe_load(self.metadata.get("ik_parameters", "")) or {}


def _iter_complete(path: Path) -> Iterator[tuple[str, str, int, int, Any]]:
    with open(path, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            yield channel.topic, schema.name, message.log_time, message.publish_time, decoded


def read_recording(path: str | Path) -> Recording:
    """Every message of ``path``; a file without footer (killed writer) is read up to its last whole chunk."""
    path = Path(path)
    recording = Recording(path, complete=True)
    try:
        with open(path, "rb") as stream:
            reader = make_reader(stream)
            for record in reader.iter_metadata():
                if record.name == METADATA_NAME:
                    recording.metadata = dict(record.metadata)
        rows: Iterator[tuple[str, str, int, int, Any]] = _iter_complete(path)
        _collect(recording, rows)
    except (McapError, EOFError, ValueError, AssertionError, KeyError, struct.error):
        recording = Recording(path, complete=False)
        _read_torn(recording)
    return recording


def _collect(recording: Recording, rows: Iterator[tuple[str, str, int, int, Any]]) -> None:
    for topic, schema, log_time, publish_time, decoded in rows:
        recording.messages[topic].append(decoded)
        recording.log_times[topic].append(log_time)
        recording.publish_times[topic].append(publish_time)
        recording.schemas[topic] = schema


def _read_torn(recording: Recording) -> None:
    """One sequential pass over the records, keeping everything before the torn end."""
    decoders = DecoderFactory()
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    decode: dict[int, Any] = {}
    with open(recording.path, "rb") as stream:
        try:
            for record in StreamReader(stream, validate_crcs=False).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Metadata) and record.name == METADATA_NAME:
                    recording.metadata = dict(record.metadata)
                elif isinstance(record, Message) and record.channel_id in channels:
                    channel = channels[record.channel_id]
                    schema = schemas[channel.schema_id]
                    if channel.id not in decode:
                        decode[channel.id] = decoders.decoder_for(channel.message_encoding, schema)
                    recording.messages[channel.topic].append(decode[channel.id](record.data))
                    recording.log_times[channel.topic].append(record.log_time)
                    recording.publish_times[channel.topic].append(record.publish_time)
                    recording.schemas[channel.topic] = schema.name
        except (McapError, EOFError, ValueError, AssertionError, struct.error):
            pass  # the torn end


@dataclass(frozen=True)
class RunSummary:
    """The demo's few numbers (s, rad/s, mm)."""

    duration: float
    cycles: int
    peak_qdot_norm: float
    max_position_error_mm: float
    final_position_error_mm: float
    time_damped: float
    time_velocity_limited: float
    min_sigma: float
    status_counts: dict[str, int]
    message_counts: dict[str, int]


def summarize(recording: Recording, twist_topic: str = "/twist_cmd") -> RunSummary:
    """Peak ‖q̇‖, position error against the trajectory's reference, and how long the damping acted."""
    parameters = recording.ik_parameters()
    status_topic = next((t for t in recording.messages if t.endswith("/status")), None)
    commands = np.array([m.data for m in recording.messages.get("/joint_velocity_cmd", [])], dtype=float)
    peak = float(np.linalg.norm(commands, axis=1).max()) if len(commands) else 0.0
    status = (
        np.array([m.data for m in recording.messages.get(status_topic, [])], dtype=float) if status_topic else np.zeros((0, 17))
    )
    status_times = np.array(recording.log_times.get(status_topic, []), dtype=float) * 1e-9 if status_topic else np.zeros(0)
    twist_times = np.array(recording.log_times.get(twist_topic, []), dtype=float) * 1e-9
    start = float(twist_times[0]) if len(twist_times) else None
    end = float(twist_times[-1]) if len(twist_times) else None

    damped = limited = 0.0
    min_sigma = float("nan")
    counts = {code.name: 0 for code in StatusCode}
    if len(status):
        fields = unpack_status(status)
        steps = np.diff(status_times, append=status_times[-1])
        in_run = (status_times >= start) & (status_times <= end) if start is not None else np.ones(len(status), bool)
        lambda_max = parameters.get("lambda_max") if "lambda_max" in parameters else None
        threshold = 1e-3 * lambda_max if lambda_max else 1e-6
        codes = fields["code"].astype(int)
        solved = np.isin(codes, [StatusCode.OK, StatusCode.DAMPING, StatusCode.VELOCITY_LIMITED, StatusCode.JOINT_LIMIT])
        damped = float(steps[in_run & solved & (fields["lambda"].max(axis=1) > threshold)].sum())
        limited = float(steps[in_run & (codes == StatusCode.VELOCITY_LIMITED)].sum())
        if (in_run & solved).any():
            min_sigma = float(fields["sigma_min"][in_run & solved].min())
        for code in StatusCode:
            counts[code.name] = int((codes == code).sum())

    max_error = final_error = float("nan")
    if start is not None and recording.metadata.get("trajectory") and recording.count("/ee_pose"):
        try:
            trajectory = load_trajectory(recording.metadata["trajectory"])
            reference = trajectory.reference(recording.robot())
            stamps = np.array(recording.publish_times["/ee_pose"], dtype=float) * 1e-9 - start
            positions = np.array(
                [[m.pose.position.x, m.pose.position.y, m.pose.position.z] for m in recording.messages["/ee_pose"]]
            )
            keep = (stamps >= 0) & (stamps <= end - start)
            if keep.any():
                desired, _, _ = reference.at(stamps[keep])
                error = np.linalg.norm(desired - positions[keep], axis=1) * 1000.0
                max_error, final_error = float(error.max()), float(error[-1])
        except (TrajectoryError, KeyError):
            pass
    return RunSummary(
        duration=(end - start) if start is not None else 0.0,
        cycles=len(status),
        peak_qdot_norm=peak,
        max_position_error_mm=max_error,
        final_position_error_mm=final_error,
        time_damped=damped,
        time_velocity_limited=limited,
        min_sigma=min_sigma,
        status_counts=counts,
        message_counts={topic: len(messages) for topic, messages in recording.messages.items()},
    )
