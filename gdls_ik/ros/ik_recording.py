"""ik_node's recording of its run: what it records (topics, metadata), the backlog a cycle fills, and the
note its diagnostics show.

Callbacks and cycles only append ``(topic key, bytes, receive time)`` to a bounded backlog (:meth:`keep`); the
cycle hands the backlog to the :class:`~gdls_ik.ros.recorder.RunRecorder` in one call after its outputs
(:meth:`record_pending`), written then on the cycle's thread, so recording stays out of the latency; one timer
of the node's flushes it every ``recording.flush_period``. Beyond :data:`RECORD_BACKLOG` messages the
oldest are dropped and counted. A recording that cannot start never stops control: the node keeps commanding
and the note says ``failed: why`` (unless ``recording.required``, checked at configure by
:func:`check_recordable`).
"""

from __future__ import annotations

import collections
import contextlib
import tempfile
from pathlib import Path
from typing import Any

import yaml
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import ParameterEvent
from rclpy.node import Node
from rclpy.subscription import Subscription
from rclpy.timer import Timer

from gdls_ik.exceptions import InvalidParameterError
from gdls_ik.kinematics import Robot
from gdls_ik.recording.format import default_folder, recording_file_name, started_at
from gdls_ik.recording.run import CAP_RESERVE, cap_used
from gdls_ik.ros.diagnostics import RECORDING_FAILED
from gdls_ik.ros.recorder import RunRecorder

#: Messages waiting to be recorded (received since the last cycle, and its outputs), at most; beyond, the oldest
#: are dropped, counted.
RECORD_BACKLOG = 20_000
#: Recorded only: the arm's pose and parameter changes (a review must know when parameters moved).
RECORDED_ONLY: dict[str, tuple[str, type]] = {
    "ee_pose": ("ee_pose", PoseStamped),
    "parameter_events": ("/parameter_events", ParameterEvent),
}


def folder_of(values: dict[str, Any]) -> Path:
    """The recording folder the parameters name (``recording.folder``, else the default)."""
    return Path(values["recording.folder"]).expanduser() if values["recording.folder"] else default_folder()


#: The room under ``recording.max_total_size`` a node that must record needs in its folder to start (bytes): a
#: run's first file takes tens of kB before any message (metadata, the schemas; its bound counts the summary
#: too), and a run stops where other runs' files leave no room (they are never removed), so with less it would
#: configure and then record nothing, or a few seconds.
REQUIRED_ROOM = 1_000_000


def check_recordable(values: dict[str, Any]) -> None:
    """With ``recording.required``: InvalidParameterError (the node does not start) unless recording is on, its
    folder can be created and written, and other runs' files there leave :data:`REQUIRED_ROOM` under
    ``recording.max_total_size`` (the cap's own accounting: :func:`~gdls_ik.recording.run.cap_used`)."""
    if not values["recording.enabled"]:
        raise InvalidParameterError("recording.required: true needs recording.enabled: true")
    folder = folder_of(values)
    cap = int(values["recording.max_total_size"])
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
        used = cap_used(folder) if cap else 0
    except OSError as error:
        raise InvalidParameterError(f"recording.required: true, but {folder} cannot be written: {error}") from None
    if cap and cap < REQUIRED_ROOM + CAP_RESERVE:
        raise InvalidParameterError(
            f"recording.required: true, but recording.max_total_size ({cap} bytes) is below the "
            f"{(REQUIRED_ROOM + CAP_RESERVE) / 1e6:.1f} MB a run needs: raise it (or 0: no cap)"
        )
    if cap and cap - used < REQUIRED_ROOM:
        raise InvalidParameterError(
            f"recording.required: true, but {folder} holds {(used - CAP_RESERVE) / 1e6:.1f} MB of .mcap files, leaving "
            f"{max(cap - used, 0) / 1e6:.1f} MB under recording.max_total_size ({cap / 1e6:.1f} MB; a run needs "
            f"{REQUIRED_ROOM / 1e6:.0f} MB, and other runs' files are never removed): move or remove some, record to "
            "another recording.folder, or raise recording.max_total_size"
        )


class IkRecording:
    """The node's run recording, or why there is none (:attr:`note`)."""

    def __init__(self, node: Node, values: dict[str, Any]) -> None:
        """``values``: the node's parameters, kept in effect by the node (it updates the dict on each accepted
        change); a recording's ``ik_parameters`` metadata is what they are when it starts."""
        self._node = node
        self._values = values
        # Dumped now (~35 ms of YAML that robot: topic would otherwise spend in the cycle that takes the first
        # model), and after a change again at the next configure (prepare), not in that cycle either.
        self._parameters_yaml: str | None = None
        self.prepare()
        self.recorder: RunRecorder | None = None
        self.path: Path | None = None  # the run's first file (it stays known after close)
        self.off_note = "off"  # what diagnostics say when not recording
        self.dropped = 0  # backlog drops (the total goes on over a cleanup and configure)
        self.backlog: collections.deque[tuple[str, bytes, int | None]] = collections.deque(maxlen=RECORD_BACKLOG)
        self._flush_timer: Timer | None = None  # every recording.flush_period while a run records
        self._finished_subscriptions: list[Subscription] = []  # a closed run's, until the cleanup destroys them

    def prepare(self) -> None:
        """The ``ik_parameters`` metadata dumped from ``values`` if a change made it stale (at configure: out of
        the cycles)."""
        if self._parameters_yaml is None:
            self._parameters_yaml = yaml.safe_dump(dict(self._values), sort_keys=False)

    def parameters_changed(self) -> None:
        """A parameter in ``values`` changed: the metadata is dumped again at the next :meth:`prepare`."""
        self._parameters_yaml = None

    @property
    def note(self) -> str:
        """The file being written, ``off``, or ``failed: why``."""
        return self.recorder.note if self.recorder is not None else self.off_note

    @property
    def dropped_total(self) -> int:
        """Messages dropped on the way to the file: the backlog's (more than :data:`RECORD_BACKLOG` between cycles)."""
        return self.dropped

    def start(self, robot: Robot, robot_yaml: str, topics: dict[str, tuple[str, type]], depth: int) -> None:
        """Record ``topics`` (key → (resolved topic, message class): what the node publishes or subscribes) and
        :data:`RECORDED_ONLY` for a run with ``robot`` (its model ``robot_yaml``)."""
        values = self._values
        self.prepare()  # a no-op unless a parameter changed since configure
        name = values["recording.file"] or recording_file_name(robot.name, values["method"])
        metadata = {
            "robot": robot.name,
            "robot_model": robot_yaml,
            "joint_names": ",".join(robot.joint_names),
            "ik_parameters": str(self._parameters_yaml),
            "trajectory": str(values["recording.trajectory"]),
            "started_at": started_at(),
        }
        folder = folder_of(values)
        started = RunRecorder.start(
            self._node,
            folder,
            name,
            topics,
            metadata,
            chunk_size=int(values["recording.chunk_size"]),
            compression=str(values["recording.compression"]),
            max_file_size=int(values["recording.max_file_size"]),
            max_duration=float(values["recording.max_duration"]),
            max_total_size=int(values["recording.max_total_size"]),
            recorded_only=RECORDED_ONLY,
            depth=depth,
        )
        if isinstance(started, str):  # keep controlling: a missing disk must not stop the arm
            self._node.get_logger().error(f"recording disabled: {started}")
            self.off_note = f"{RECORDING_FAILED}{started}"
            return
        self.recorder = started
        self.path = started.path
        period = float(values["recording.flush_period"])
        if self._flush_timer is None:  # one timer for the node's life: a cleanup destroys nothing (see close)
            self._flush_timer = self._node.create_timer(period, self._flush)
        else:
            self._flush_timer.timer_period_ns = round(period * 1e9)
            self._flush_timer.reset()

    def add_topic(self, key: str, topic: str, message_type: type) -> None:
        """Record ``key`` on the resolved ``topic`` from now on, in the running run."""
        if self.recorder is not None:
            self.recorder.add_topic(key, topic, message_type)

    def keep(self, key: str, data: bytes, wall: int) -> None:
        """Queue one message of ``key`` received (or sent) at ``wall`` ns for the next :meth:`record_pending`."""
        if self.recorder is not None:
            if len(self.backlog) == RECORD_BACKLOG:
                self.dropped += 1  # the deque drops the oldest: counted, shown in diagnostics
            self.backlog.append((key, data, wall))

    def record_pending(self) -> None:
        """The inputs received since the last cycle and that cycle's outputs, in one call."""
        if self.recorder is None:
            self.backlog.clear()
            return
        self.recorder.record_all(self.backlog)  # never raises: a failure stops the recording

    def record(self, key: str, data: bytes) -> None:
        """One message now, outside the backlog (diagnostics)."""
        if self.recorder is not None:
            self.recorder.record(key, data)  # never raises: a failure stops the recording

    def _flush(self) -> None:
        if self.recorder is not None:
            self.recorder.flush()  # never raises: a failure stops the recording

    def close(self) -> None:
        """The run finished (summary and footer); its note and drops stay for diagnostics. The flush timer is
        cancelled, not destroyed: rclpy's destroy can block while an executor holds the timer, and a stop must
        finish the file promptly (the node's destroy_node takes it, under the exit watchdog)."""
        recorder, self.recorder = self.recorder, None
        if recorder is not None:
            recorder.close()
            self.off_note = recorder.note
            self._finished_subscriptions += recorder.subscriptions
        if self._flush_timer is not None:
            with contextlib.suppress(Exception):  # the node already destroyed: nothing left to cancel
                self._flush_timer.cancel()

    def reset(self) -> None:
        """Back to no recording (a managed node's cleanup): the next configure starts a new run. The closed run's
        raw subscriptions are destroyed here, not at close: a stop on a signal finishes the file and leaves
        destroying to the node's destroy_node (under the exit watchdog)."""
        self.path, self.off_note = None, "off"
        for subscription in self._finished_subscriptions:
            self._node.destroy_subscription(subscription)
        self._finished_subscriptions = []
