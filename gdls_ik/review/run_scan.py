"""The review's second pass over a run: every chunk's numbers into buffers, a window at a time into the accumulators.

Only the numbers the analysis needs are decoded (:class:`gdls_ik.recording.fields.FieldReader`): the twists
(with their frame), the status, the per-cycle q̇, the joint states matched to the model by name as the node
matches them (:class:`gdls_ik.control.joint_state.JointStateMatcher`). They are buffered per topic
(:class:`gdls_ik.review.series.Buffer`) and analysed a window at a time, then dropped: a window holds the
messages received before the latest receive time less :data:`MARGIN` s (messages are taken to be in the file
within that margin of their receive time — ik_node writes them as they come), and "nearest" sample lookups see
every buffered sample plus the last one of the window before. Per window: twist gaps longer than
``command_timeout``, the status summary (:mod:`.status_summary`), the cycles and the tracking error (:mod:`.cycles`),
and the consistency checks of the metadata against the messages (:mod:`.checks`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from mcap_ros2.decoder import DecoderFactory
from numpy.typing import NDArray

from gdls_ik.control.joint_state import MAX_POSITION, JointStateMatcher
from gdls_ik.control.status import STATUS_FIELDS, status_every, status_order
from gdls_ik.evaluation.metrics import StreamingMetrics
from gdls_ik.exceptions import InvalidInputError
from gdls_ik.recording.parameter_events import of_node
from gdls_ik.review.channels import Roles, TopicCounts
from gdls_ik.review.checks import Checks
from gdls_ik.review.cycles import Cycles, Tracking
from gdls_ik.review.frames import TwistFrames
from gdls_ik.review.series import Buffer, Decimated, Series, gaps
from gdls_ik.review.setup import RunSetup
from gdls_ik.review.source import FLOAT64_ARRAY, JOINT_STATE, TWIST, TWIST_STAMPED, Block, FieldReader, Scanner
from gdls_ik.review.status_summary import MAX_EVENTS, StatusSummary

Array = NDArray[np.float64]
#: Rows buffered per topic before a window is analysed.
WINDOW = 50_000
#: Messages are taken to be in the file within this many seconds of their receive time.
MARGIN = 5.0
#: At most this many ``/parameter_events`` messages of ik_node are kept.
MAX_PARAMETER_EVENTS = 1000
Columns = Callable[[Any], Sequence[int] | None]


class RunScan:
    """One run's numbers, fed block by block (:meth:`add`), windows analysed as the buffers fill; :meth:`close`
    analyses what is left. Built once the metadata is known (``setup``), with time 0 at ``start_ns``."""

    def __init__(self, setup: RunSetup, scanner: Scanner, start_ns: int) -> None:
        self.setup = setup
        self.scanner = scanner
        self.start_ns = start_ns
        self.roles = Roles()
        self.counts = TopicCounts()
        self.readers: dict[int, FieldReader] = {}
        self._decoders = DecoderFactory()
        self._node = setup.info.metadata.get("node", "")  # the recording ik_node's name: its parameter events
        robot = setup.robot
        self.dof = setup.dof  # without a model: the length of the first command
        self.twists = Buffer(6)
        self.status = Buffer(len(STATUS_FIELDS))
        self.commands = Buffer(self.dof or 0)
        self.states = Buffer(self.dof or 0)
        self.matcher = JointStateMatcher(robot.joint_names) if robot is not None else None
        self.frames = TwistFrames(robot, setup.base_frame, setup.tool_frame)
        self.metrics = StreamingMetrics(setup.max_joint_velocity, setup.lambda_max)
        self.summary = StatusSummary()
        self.cycles = Cycles(setup, self.frames, self.metrics)
        self.tracking = Tracking(setup, self.frames, self.metrics)
        self.positions = Decimated()  # [t, q]: the distance-to-limits figure
        self.checks = Checks(setup)
        self.command_gaps: list[tuple[float, float]] = []
        self.gap_count = 0
        self.parameter_messages: list[tuple[float, Any]] = []
        self._latest = -np.inf
        self._last_twist: float | None = None
        self._last_status: float | None = None
        # status_decimation: the cycles are the commands', a status carried over windows
        self._decimated = status_every(setup.parameters) > 1
        self._carried: tuple[float, Array] | None = None

    def seconds(self, ns: NDArray[np.int64]) -> Array:
        return (ns - self.start_ns).astype(float) * 1e-9

    # -- reading a block --------------------------------------------------------------------------------------
    def _reader(self, channel_id: int, kind: str, columns: Columns, width: int | None) -> FieldReader:
        reader = self.readers.get(channel_id)
        if reader is None:
            channel = self.scanner.channels[channel_id]
            reader = FieldReader(kind, channel.message_encoding, columns, width)
            self.readers[channel_id] = reader
        return reader

    def _columns_status(self, key: Any) -> Sequence[int] | None:
        label, length = key
        return status_order(label, length)

    def _columns_commands(self, key: Any) -> Sequence[int] | None:
        _, length = key
        if self.dof is None:  # no model: the commands' most common length would be a guess; take the first seen
            self.dof = length
            self.commands.width = length
        return list(range(length)) if length == self.dof else None

    def _columns_states(self, key: Any) -> Sequence[int] | None:
        assert self.matcher is not None
        try:
            return list(self.matcher.index_for(list(key)))
        except InvalidInputError:
            return None

    @staticmethod
    def _columns_twist(key: Any) -> Sequence[int] | None:
        return list(range(6))

    def _wanted(self) -> list[tuple[int | None, str, Columns, Buffer]]:
        """(channel, kind, columns, buffer) of each series read from the blocks."""
        roles = self.roles
        wanted: list[tuple[int | None, str, Columns, Buffer]] = [
            (roles.twist, TWIST_STAMPED if roles.stamped else TWIST, self._columns_twist, self.twists),
            (roles.status, FLOAT64_ARRAY, self._columns_status, self.status),
        ]
        commands, kind = roles.commands
        if kind == FLOAT64_ARRAY:
            wanted.append((commands, kind, self._columns_commands, self.commands))
        elif self.matcher is not None:  # a JointTrajectory names its joints: matched like a joint state
            wanted.append((commands, kind, self._columns_states, self.commands))
        if self.matcher is not None:
            wanted.append((roles.states, JOINT_STATE, self._columns_states, self.states))
        return wanted

    def add(self, block: Block) -> None:
        """One block of messages (a chunk or several): counted, its series read, a window analysed if due."""
        self.roles.update(self.scanner)
        self.counts.add(block)
        for channel_id, kind, columns, buffer in self._wanted():
            if channel_id is None or channel_id not in self.scanner.channels:
                continue
            index = np.flatnonzero(block.channel == channel_id)
            if not len(index):
                continue
            width = None if buffer is self.commands and self.dof is None else buffer.width  # None: the first's
            rows, valid, tags = self._reader(channel_id, kind, columns, width).read(block, index)
            if buffer is self.states and valid.any():  # what the matcher refuses: non-finite or absurd positions
                valid &= np.abs(rows).max(axis=1, initial=0.0) <= MAX_POSITION
            tag = self.frames.tags(tags, valid) if buffer is self.twists else None
            times = self.seconds(block.log_time[index][valid])
            buffer.add(times, rows[valid], tag)
            if buffer is self.states:
                self.checks.states(block, index[valid], rows[valid], self.roles)
        if self.roles.parameters is not None:
            index = np.flatnonzero(block.channel == self.roles.parameters)
            if len(index):
                self._parameter_events(block, index)
        self.checks.add(block, self.roles, self.scanner)
        self._latest = max(self._latest, float(self.seconds(block.log_time).max()))
        if max(self.status.size, self.commands.size, self.states.size, self.twists.size) >= WINDOW:
            end = self._latest - MARGIN
            if end > self.status.boundary + MARGIN:  # a window worth analysing (not one per chunk at high rates)
                self._window(end)

    def _parameter_events(self, block: Block, index: NDArray[np.intp]) -> None:
        channel = self.scanner.channels[self.roles.parameters or 0]
        schema = self.scanner.schemas.get(channel.schema_id)
        decoder = self._decoders.decoder_for(channel.message_encoding, schema) if schema else None
        if decoder is None:
            return
        for i in index:
            try:
                message = decoder(block.message(int(i)))
            except Exception:  # noqa: BLE001 - the vendored CDR parser raises anything on bad bytes
                continue
            if of_node(message, self._node) and len(self.parameter_messages) < MAX_PARAMETER_EVENTS:
                self.parameter_messages.append((float(self.seconds(block.log_time[i : i + 1])[0]), message))

    # -- one window -------------------------------------------------------------------------------------------
    def damaged_spans(self) -> list[tuple[float, float]]:
        """The damaged (skipped, not torn) parts met so far, as (start s, end s)."""
        return [
            (float(self.seconds(np.array([d.start_ns]))[0]), float(self.seconds(np.array([d.end_ns]))[0]))
            for d in self.scanner.damage
            if not d.torn and d.end_ns
        ]

    def _window(self, end: float) -> None:
        spans = self.damaged_spans()
        twists, twist_lookup = self.twists.take(end)
        status, _ = self.status.take(end)
        commands, command_lookup = self.commands.take(end)
        states, state_lookup = self.states.take(end)
        self._twist_gaps(twists.times)
        # the status summary
        self.summary.add(status.times, status.rows, gaps(status.times, self._last_status, spans))
        if len(status):
            self._last_status = float(status.times[-1])
        # the cycles: at the status times, or without a status topic at the commands'; with status_decimation > 1
        # (a status every Nth cycle and at each change) at the commands', each with the last status before it
        if not self.status.total:
            base, status_rows = commands.times, None
        elif self._decimated:
            base, status_rows = self._statuses_at(commands.times, status)
        else:
            base, status_rows = status.times, status.rows
        after = base >= -1e-3  # cycles before the first twist are the idle start (1 ms: same-cycle receive order)
        if after.any() and len(command_lookup):
            rows = status_rows[after] if status_rows is not None else None
            self.cycles.add(base[after], rows, command_lookup, state_lookup, twist_lookup, spans)
        # the tracking error
        robot = self.setup.robot
        if robot is not None and len(states):
            self.positions.add(np.column_stack([states.times, states.rows]))
            self.tracking.add(robot, states, twist_lookup, self.twists.total > 0, spans)

    def _statuses_at(self, times: Array, status: Series) -> tuple[Array, Array]:
        """The cycles at ``times`` that have a status at or before them (this window's, or the last of the
        windows before), and that status's row for each."""
        status_times, rows = status.times, status.rows
        if self._carried is not None:  # the last status of the windows before
            status_times = np.concatenate([[self._carried[0]], status_times])
            rows = np.vstack([self._carried[1][None], rows])
        if len(status.times):
            self._carried = (float(status.times[-1]), status.rows[-1])
        last = np.searchsorted(status_times, times, side="right") - 1
        seen = last >= 0
        return times[seen], rows[last[seen]]

    def _twist_gaps(self, times: Array) -> None:
        """Gaps between twists longer than command_timeout (not where damage took the messages: lost data is
        said as such, not as a stalled sender)."""
        timeout = self.setup.command_timeout
        if len(times) and timeout:
            every = np.concatenate([[self._last_twist], times]) if self._last_twist is not None else times
            steps = np.diff(every)
            lost = self.damaged_spans()
            for i in np.flatnonzero(steps > float(timeout)):
                start, end = float(every[i]), float(every[i] + steps[i])
                if any(a < end and b > start for a, b in lost):
                    continue
                self.gap_count += 1
                if len(self.command_gaps) < MAX_EVENTS:
                    self.command_gaps.append((float(every[i]), float(steps[i])))
        if len(times):
            self._last_twist = float(times[-1])

    def close(self) -> None:
        """Analyse what is left in the buffers."""
        self._window(np.inf)

    @property
    def late(self) -> int:
        """Messages more than :data:`MARGIN` s out of receive-time order in the file (not used)."""
        return sum(b.late for b in (self.twists, self.status, self.commands, self.states))

    def skipped(self, channel: int | None) -> int:
        """Messages of ``channel`` decoded but of a layout the review cannot use."""
        return self.readers[channel].skipped if channel is not None and channel in self.readers else 0
