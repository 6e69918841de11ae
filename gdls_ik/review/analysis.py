"""From a recording to the study's quantities, streaming: a :class:`Trace`, its metrics and the run's bookkeeping.

The run (one file, or the files of a split run) is read chunk by chunk (:class:`gdls_ik.recording.reader.Scanner`,
every chunk checked; a damaged one is skipped and noted with its time span) and only the numbers the analysis
needs are decoded into buffers that are analysed a window at a time and then dropped
(:class:`gdls_ik.review.run_scan.RunScan`), so memory does not grow with the file: the metrics, the status
summary and the tracking error are accumulated exactly (:class:`gdls_ik.evaluation.metrics.StreamingMetrics`),
and the trace the figures draw is kept at most :data:`gdls_ik.review.series.TRACE_POINTS` samples long (every
k-th cycle, k doubling as the run grows — a long run's figures are drawn from a decimated series, the numbers
never are).

Time 0 is the first commanded twist (the player's start; before it the arm is idle), found by a first,
short pass over the start of the run (:func:`first_twist`); or the first message if no twist was recorded.
The steps, each a module:

1. what the recording was of: the recorded robot model, ik_node's parameters, the trajectory it names
   (:mod:`.setup`);
2. the series as ik_node saw them: which channel is which (:mod:`.channels`), twists in the base axes as the
   node turns them (:mod:`.frames`), joint states matched to the model by name, the status, the commands
   (:mod:`.run_scan`, buffered by :mod:`.series`);
3. the status summary: time and cycles per code, min σ_min of the cycles that solved, stale episodes
   (:mod:`.status_summary`);
4. the per-cycle series and 5. the tracking error (:mod:`.cycles`);
6. the metadata checked against the messages: the model against ``ee_pose``, ``rate_hz`` against the stamps,
   the topics ik_node records (:mod:`.checks`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

import gdls_ik.review.run_scan as scan_pass
import gdls_ik.review.source as source
from gdls_ik.evaluation.metrics import Metrics
from gdls_ik.evaluation.trace import Trace
from gdls_ik.kinematics.robot import Robot
from gdls_ik.recording.parameter_events import node_changes
from gdls_ik.review.channels import Roles, TopicStats
from gdls_ik.review.run_scan import RunScan
from gdls_ik.review.setup import RunSetup, max_joint_velocity
from gdls_ik.review.status_summary import StatusResult
from gdls_ik.trajectories.trajectory import Trajectory

Array = NDArray[np.float64]
#: Messages decoded together (a few chunks' worth: fewer, larger numpy operations).
BATCH = 20_000

__all__ = ["Analysis", "TopicStats", "analyse", "check_path", "first_twist"]


@dataclass(frozen=True)
class Analysis:
    """Everything the summary prints and the figures draw.

    Attributes:
        recording: what was read (file(s), header, metadata, completeness, damage, problems).
        robot: the recorded model (None if the metadata lacks it).
        parameters: the ik_node parameters in effect when the recording started.
        trajectory: the player's trajectory, if the recording names a known one.
        trace: the run's series for the figures (None when neither status nor commands were recorded);
            decimated to at most :data:`gdls_ik.review.series.TRACE_POINTS` samples for a long run (``decimated``
            says by how much).
        metrics: the study's metrics over every cycle with Δ = the recorded max_joint_velocity; time damped
            counts only the cycles that solved (the status codes of :data:`gdls_ik.control.status.SOLVED_CODES`).
        extra: the study's two further numbers (∫‖p_d − p‖dt, the largest λ step), over every cycle.
        topics: per-topic statistics.
        duration: first to last message (s).
        start_time: receive time taken as t = 0 (s after the recording's origin_ns).
        status_time: status code name → time spent in it (s): each status holds until the next
            (:func:`gdls_ik.evaluation.metrics.hold_times`, the weights of the metrics' integrals).
        status_counts: status code name → number of cycles with it.
        min_sigma: the smallest σ_min of the cycles that solved (OK, DAMPING, VELOCITY_LIMITED, JOINT_LIMIT;
            the others report a held or zero σ), NaN without status.
        stale_events: (start s, length s) of each run of STALE_COMMAND status (the first MAX_EVENTS).
        command_gaps: (start s, length s) of each gap between twists longer than command_timeout (likewise).
        tracking: how the tracking error was computed.
        parameter_changes: ik_node parameters changed during the run, ``t: name → value``.
        joint_positions: the recorded joint states as (times, q ``(K, n)``), for the distance-to-limits figure
            (decimated like the trace).
        notes: caveats met while analysing, and where the metadata disagrees with the messages.
        time_near_singular: time of the cycles with σ_min < :data:`gdls_ik.review.cycles.NEAR_SINGULAR` (s;
            NaN without a per-cycle series).
    """

    recording: source.RecordingInfo
    robot: Robot | None
    parameters: dict[str, Any]
    trajectory: Trajectory | None
    trace: Trace | None
    metrics: Metrics | None
    topics: list[TopicStats]
    duration: float
    start_time: float
    status_time: dict[str, float] = field(default_factory=dict)
    status_counts: dict[str, int] = field(default_factory=dict)
    min_sigma: float = float("nan")
    stale_events: list[tuple[float, float]] = field(default_factory=list)
    command_gaps: list[tuple[float, float]] = field(default_factory=list)
    tracking: str = ""
    parameter_changes: list[str] = field(default_factory=list)
    joint_positions: tuple[Array, Array] | None = None
    notes: list[str] = field(default_factory=list)
    extra: dict[str, float] = field(default_factory=dict)
    stale_count: int = 0
    gap_count: int = 0
    decimated: int = 1
    time_near_singular: float = float("nan")

    @property
    def max_joint_velocity(self) -> float:
        """Δ of the run (:func:`gdls_ik.review.setup.max_joint_velocity`)."""
        return max_joint_velocity(self.parameters, self.trajectory)

    def table_row(self) -> dict[str, float]:
        """The study's table row of the whole run (exact, not from the decimated trace)."""
        assert self.metrics is not None
        return {**self.metrics.as_dict(), **self.extra}


def first_twist(files: list[Path]) -> tuple[int | None, int | None]:
    """(receive time of the first twist, of the first message) in ns, from the start of the run: the first
    pass reads until it is MARGIN past the first twist (the whole run only if there is none)."""
    scanner = source.Scanner(files)
    roles = Roles()
    twist: int | None = None
    first: int | None = None
    try:
        for block in scanner.blocks():
            roles.update(scanner)
            low = int(block.log_time.min())
            first = low if first is None else min(first, low)
            if roles.twist is not None:
                mine = block.log_time[block.channel == roles.twist]
                if len(mine):
                    low = int(mine.min())
                    twist = low if twist is None else min(twist, low)
            if twist is not None and int(block.log_time.max()) > twist + scan_pass.MARGIN * 1e9:
                break
    except source.RecordingError:
        return None, None
    return twist, first


def analyse(path: str | Path) -> Analysis:
    """The summary quantities and the trace of the run ``path`` names (a file of it, or its folder), streaming.

    Raises:
        RecordingError: not a regular file or folder, not MCAP, not a gdls_ik recording, or nothing readable
            (a symlink loop, a name too long, a read error: what the system said).
    """
    path = Path(path)
    check_path(path)
    try:
        return _analyse(path)
    except OSError as error:  # an I/O error while reading: the file's, not a bug
        raise source.RecordingError(f"cannot read {path}: {error.strerror or error}") from None


def check_path(path: Path) -> None:
    """Refuse a path the system cannot follow (a symlink loop, a name too long, a permission) with its reason,
    before run discovery resolves it; a missing one is left to run discovery to name.

    Raises:
        RecordingError: the system's reason.
    """
    try:
        path.stat()
    except FileNotFoundError:
        return
    except OSError as error:
        raise source.RecordingError(f"cannot open {path}: {error.strerror or error}") from None


def _analyse(path: Path) -> Analysis:
    files = source.run_files(path)
    twist, first = first_twist(files)
    start_ns = twist if twist is not None else (first or 0)
    scanner = source.Scanner(files)
    scan: RunScan | None = None
    pending: list[source.Block] = []
    size = 0
    for block in scanner.blocks():
        if scan is None:  # the metadata precedes the first chunk
            scan = RunScan(RunSetup.read(path, files, scanner), scanner, start_ns)
        pending.append(block)
        size += len(block)
        if size >= BATCH:
            scan.add(source.Block.concat(pending))
            pending, size = [], 0
    if scan is None:  # nothing readable: say why (no header, foreign, empty)
        source.check_recording(scanner, path, source.channel_types(scanner), False)
        raise source.RecordingError(f"{path}: no readable messages")
    if pending:
        scan.add(source.Block.concat(pending))
    scan.close()
    try:
        return _result(path, scan)
    finally:
        # Each reader's column callback is a method of the scan: a cycle that would keep the run's buffers
        # alive until the cyclic collector runs, so that a fleet worker held two runs at once.
        scan.readers.clear()


def _recording(path: Path, scan: RunScan) -> source.RecordingInfo:
    """The recording's description, complete now that the whole run has been read."""
    scanner = scan.scanner
    source.check_recording(scanner, path, source.channel_types(scanner), scan.counts.any)
    problems = [*source.damage_notes(scanner.damage, scan.start_ns), *scanner.problems]
    for channel_id, reader in scan.readers.items():
        if reader.undecodable:
            problems.append(f"{scanner.channels[channel_id].topic}: {reader.undecodable} undecodable message(s) skipped")
    return replace(
        scan.setup.info, complete=scanner.complete, origin_ns=scan.counts.origin_ns, problems=problems, damage=scanner.damage
    )


def _result(path: Path, scan: RunScan) -> Analysis:
    info = _recording(path, scan)
    setup, scanner = scan.setup, scan.scanner
    topics, duration = scan.counts.topics(scanner)
    notes = [*setup.notes, *_notes(scan)]
    status: StatusResult = scan.summary.result()
    positions = scan.positions.rows(1 + (scan.dof or 0))
    trace = metrics = None
    extra: dict[str, float] = {}
    tracking = ""
    cycles = scan.cycles
    if cycles.count:
        trace = _trace(path, scan)
        if cycles.decimated.stride > 1 or scan.tracking.decimated.stride > 1:
            notes.append(
                f"figures drawn from every {_nth(cycles.decimated.stride)}cycle and every "
                f"{_nth(scan.tracking.decimated.stride)}pose sample (at most {cycles.decimated.capacity} points); "
                "every number above is over all of them"
            )
        if scan.metrics.errors:
            tracking = scan.tracking.description()
        metrics, extra = scan.metrics.result(), scan.metrics.extra()
    elif not _explained(scan):
        notes.append("no joint-velocity commands: no per-cycle series")
    notes += scan.checks.notes(scan.roles, scanner)
    return Analysis(
        info,
        setup.robot,
        setup.parameters,
        setup.trajectory,
        trace,
        metrics,
        topics,
        duration,
        (scan.start_ns - scan.counts.origin_ns) * 1e-9,
        status_time=status.time,
        status_counts=status.counts,
        min_sigma=status.min_sigma,
        stale_events=status.stale_events,
        command_gaps=scan.command_gaps,
        tracking=tracking,
        parameter_changes=_changes(scan.parameter_messages, scan.setup.info.metadata.get("node", "")),
        joint_positions=(positions[:, 0], positions[:, 1:]) if len(positions) else None,
        notes=notes,
        extra=extra,
        stale_count=status.stale_count,
        gap_count=scan.gap_count,
        decimated=cycles.decimated.stride,
        time_near_singular=cycles.near_singular.time if cycles.count else float("nan"),
    )


def _trace(path: Path, scan: RunScan) -> Trace:
    n = scan.dof or 0
    cycles = scan.cycles.decimated.rows(1 + n + 1 + 6 + 6 + 1)
    errors = scan.tracking.decimated.rows(7)
    setup = scan.setup
    return Trace(
        label=str(setup.parameters.get("method") or path.stem),
        times=cycles[:, 0],
        qdot=cycles[:, 1 : 1 + n],
        cartesian_error_norm=cycles[:, 1 + n],
        sigma=cycles[:, 2 + n : 8 + n],
        damping=cycles[:, 8 + n : 14 + n],
        error_times=errors[:, 0],
        position_error=errors[:, 1:4],
        orientation_error=errors[:, 4:7],
        lambda_max=setup.lambda_max,
        epsilon=setup.epsilon,
        solved=cycles[:, -1] > 0.5 if scan.status.total else None,
    )


def _notes(scan: RunScan) -> list[str]:
    """What the pass skipped or inferred, in the summary's order."""
    notes = []
    roles = scan.roles
    if skipped := scan.skipped(roles.status):
        notes.append(f"{skipped} status message(s) with an unknown layout skipped")
    if skipped := scan.skipped(roles.commands[0]):
        notes.append(f"{skipped} joint-velocity command(s) not of length {scan.dof} skipped")
    notes += _interface_notes(scan)
    if skipped := scan.skipped(roles.states):
        notes.append(f"{skipped} joint state(s) without the model's joints skipped")
    if scan.cycles.recomputed:
        notes.append("no status topic: σ_i, λ_i and ‖ė_x‖ recomputed from joint states and commands")
    refused = {frame: count for frame, count in scan.frames.refused.items() if count}
    if refused and scan.setup.robot is not None:
        listed = ", ".join(f"{frame!r} ({count})" for frame, count in sorted(refused.items())[:5])
        notes.append(f"twists in a frame ik_node does not accept, taken as zero (the node stopped on them): {listed}")
    if scan.late:
        notes.append(f"{scan.late} message(s) more than {scan_pass.MARGIN:g} s out of receive-time order in the file: not used")
    return notes


def _older(scan: RunScan) -> str:
    interface = str(scan.setup.parameters.get("command_interface", "velocity"))
    return f"command_interface {interface} without {source.JOINT_VELOCITY_TOPIC} (recorded by an older ik_node)"


def _explained(scan: RunScan) -> bool:
    """The missing per-cycle series has a note of its own (a position or trajectory run of an older ik_node)."""
    interface = str(scan.setup.parameters.get("command_interface", "velocity"))
    return interface != "velocity" and scan.roles.decided is None and not scan.cycles.count


def _interface_notes(scan: RunScan) -> list[str]:
    """Where q̇ came from for a position or trajectory run (whose commands are positions), or why it is missing."""
    interface = str(scan.setup.parameters.get("command_interface", "velocity"))
    if interface == "velocity":
        return []
    roles, channels = scan.roles, scan.scanner.channels
    if roles.decided is not None:
        command = roles.position_cmd if interface == "position" else roles.trajectory_cmd
        sent = f" on {channels[command].topic}" if command is not None else ""
        return [
            f"command_interface {interface}: q̇ read from {channels[roles.decided].topic}, what each cycle decided "
            f"(the commands{sent} are position targets)"
        ]
    if roles.trajectory_cmd is not None and scan.cycles.count:
        return [
            f"{_older(scan)}: q̇ read from the velocities of the JointTrajectory points on "
            f"{channels[roles.trajectory_cmd].topic} (q̇ as clipped at the position limits; a cycle without a "
            "fresh joint state sent none, and takes the nearest point's)"
        ]
    if not scan.cycles.count:
        return [f"{_older(scan)}: its commands are joint positions, so there is no per-cycle q̇ series"]
    return []


def _nth(stride: int) -> str:
    return f"{stride}th " if stride > 1 else ""


def _changes(messages: list[tuple[float, Any]], node: str) -> list[str]:
    """``t: name → value`` for each parameter the recording ik_node (``node``) changed during the run."""
    return [f"{t:.2f} s: {name} → {'?' if value is None else value}" for t, name, value in node_changes(messages, node)]
