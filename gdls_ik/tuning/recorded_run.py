"""A recorded ik_node run as the tuner replays it: the twist stream the node received, cycle by cycle.

:func:`extract_run` turns a recording (a split run read as one, a torn file up to its tear) into a
:class:`ReplayRun`: at each recorded cycle instant t_k (the node's status, else its joint velocity commands)
the twist the node had then — the latest one received at or before t_k, checked as the node checks it
(:class:`gdls_ik.control.command.TwistValidator`), fresh by the node's own rule
(:func:`gdls_ik.control.twist_freshness.twist_is_fresh`) — the latest recorded joint positions q_k, whether
that joint state was still fresh (``joint_state_timeout``), and the command the node published. A cycle with
no fresh valid twist or no fresh joint state is a stop cycle (q̇ target 0), as in
:meth:`gdls_ik.control.controller.IkController.cycle`. The recorded status says what the twists cannot: a
PAUSED cycle published zeros (twists that reached the paused node were ignored, the pause dropped the twist in
use), and a cycle whose ``command_kind`` is POSE tracked a pose target, whose twist is not recorded: it is not
replayed (the windows are cut there).

docs/tuning.md ("Tuning from recordings") says what the replay cannot reproduce exactly.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gdls_ik.control.command import TwistValidator, tool_to_base, twist_frames
from gdls_ik.control.config import IkConfig
from gdls_ik.control.joint_state import JointStateMatcher
from gdls_ik.control.status import STATUS_FIELDS, CommandKind, StatusCode, status_every, status_order
from gdls_ik.control.twist_freshness import twist_is_fresh
from gdls_ik.exceptions import GdlsIkError, InvalidInputError
from gdls_ik.kinematics.robot import Robot, load_robot
from gdls_ik.recording.fields import FLOAT64_ARRAY, FieldReader
from gdls_ik.recording.parameter_events import PARAMETER_EVENT_TYPE, node_changes
from gdls_ik.recording.reader import Recording, Topic, read_recording
from gdls_ik.recording.scan import Block
from gdls_ik.resolvers.resolver import TWIST_DIM

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]
_TWIST_TYPES = ("geometry_msgs/msg/TwistStamped", "geometry_msgs/msg/Twist")


class ReplayError(GdlsIkError):
    """A recording that cannot be replayed (no twists, no joint states, another robot)."""


#: One joint state decoded per this many seconds to find the windows (the lead-in is longer; each window is
#: widened by it on both sides). At Δ = 0.8 rad/s the arm moves ≤ 0.08 rad in that time.
SCREEN_STEP = 0.1
#: A time between two recorded cycles longer than this (s), or than GAP_PERIODS periods, is a gap — the node
#: inactive, a split file of the run missing, a stall far beyond any cycle's — not a command held one cycle: the
#: replay does not integrate through it (the command counts one period, and the windows are cut there, going on
#: from the recorded state).
GAP = 0.25
GAP_PERIODS = 10


def longest_held(rate_hz: float) -> float:
    """The longest time between two cycles of a node at ``rate_hz`` that is one cycle's hold (s)."""
    return max(GAP, GAP_PERIODS / rate_hz)


class _Source:
    """A recording's joint states and commands, decoded only where asked (decoding every message of a 10-minute
    run with mcap_ros2 takes ~15 s; the replay needs the exact ones only at its windows' starts)."""

    def __init__(self, recording: Recording, states: Topic, commands: Topic | None, robot: Robot) -> None:
        self.recording = recording
        self.matcher = JointStateMatcher(robot.joint_names)
        self.zeros = np.zeros(robot.dof)
        self.dof = robot.dof
        self.states, self.state_times = self._sorted(states)
        self.commands: Topic | None = None
        self.command_times: Array = np.zeros(0)
        if commands is not None:
            self.commands, self.command_times = self._sorted(commands)
        self._q: dict[int, Array | None] = {}

    def _sorted(self, topic: Topic) -> tuple[Topic, Array]:
        times = topic.times(self.recording.origin_ns)
        order = np.argsort(times, kind="stable")
        return self.subset(topic, order), times[order]

    @staticmethod
    def subset(topic: Topic, indices: Sequence[int] | NDArray[np.intp]) -> Topic:
        picked = [int(i) for i in indices]
        return Topic(
            topic.name,
            topic.type,
            topic.schema,
            topic.encoding,
            [topic.log_times[i] for i in picked],
            [topic.publish_times[i] for i in picked],
            [topic.data[i] for i in picked],
        )

    def positions(self, indices: Sequence[int]) -> dict[int, Array | None]:
        """q of the joint states ``indices`` (None where the node rejected it: wrong names, not finite)."""
        wanted = [i for i in dict.fromkeys(indices) if i not in self._q]
        if wanted:
            decoded, _ = self.recording.decode(self.subset(self.states, wanted))
            messages: list[Any] = list(decoded)
            if len(messages) != len(wanted):  # some did not decode: one by one, so each q is its own message's
                messages = [next(iter(self.recording.decode(self.subset(self.states, [i]))[0]), None) for i in wanted]
            for i, message in zip(wanted, messages, strict=True):  # times sorted already: decode keeps the order
                try:
                    self._q[i] = None if message is None else self.matcher.positions(list(message.name), list(message.position))
                except InvalidInputError:
                    self._q[i] = None
        return {i: self._q[i] for i in indices}

    def state_at(self, t: float) -> Array:
        """The latest accepted joint state at or before ``t`` (the first one if none is that early)."""
        index = int(np.searchsorted(self.state_times, t, side="right")) - 1
        for i in range(max(index, 0), -1, -1):  # back over rejected states, as the node kept the previous one
            q = self.positions([i])[i]
            if q is not None:
                return q
        for i in range(max(index, 0) + 1, len(self.state_times)):
            q = self.positions([i])[i]
            if q is not None:
                return q
        raise ReplayError(f"{self.states.name}: no joint state of the model's joints")

    def command_at(self, t: float) -> Array:
        """The latest recorded command at or before ``t`` (zeros if none, or not the model's size)."""
        index = int(np.searchsorted(self.command_times, t, side="right")) - 1
        if self.commands is None or index < 0:
            return self.zeros
        messages, _ = self.recording.decode(self.subset(self.commands, [index]))
        values = np.asarray(messages[0].data, dtype=float) if messages else self.zeros
        return values if values.shape == (self.dof,) and np.isfinite(values).all() else self.zeros


@dataclass(frozen=True)
class ReplayRun:
    """One recorded run, cycle by cycle (``K`` cycles, ``n`` joints).

    Attributes:
        name: the run's first file name; ``files``: every file of it; ``complete``: every file has its footer.
        times: ``(K,)`` cycle instants (s after the recording's origin).
        twist: ``(K, 6)`` the twist in effect at each cycle, in base axes — except where ``tool`` is set: there
            in the tool's axes, turned at the replayed arm's q (a link frame is turned at the recorded q).
        tool: ``(K,)`` the twist is in the tool frame.
        active: ``(K,)`` the node solved this cycle: a fresh valid twist and a fresh joint state.
        paused: ``(K,)`` the node was paused (zeros published, twists ignored, the twist in use dropped).
        pose: ``(K,)`` the node tracked a pose target (not replayed: the windows are cut there).
        q: ``(K, n)`` the recorded joint positions at each cycle, for finding the windows: the latest of the
            joint states decoded one per SCREEN_STEP (at most that old); :meth:`state` gives the exact one.
        source: the recording's messages, decoded on demand (:meth:`state`, :meth:`previous_command`).
        config: the node's parameters at the start of the run (the recorded ones; defaults where absent).
        parameters: the recorded ik parameters as given (in effect when the recording started).
        parameter_changes: ``(t, name, value)`` of each change the node made while it recorded
            (``/parameter_events``), in time order.
        notes: what the extraction could not take as recorded.
        robot: the model the recording holds.
    """

    name: str
    files: tuple[Path, ...]
    complete: bool
    times: Array
    twist: Array
    tool: Mask
    active: Mask
    paused: Mask
    pose: Mask
    q: Array
    source: _Source
    config: IkConfig
    parameters: dict[str, Any] = field(default_factory=dict)
    parameter_changes: tuple[tuple[float, str, Any], ...] = ()
    notes: tuple[str, ...] = ()
    robot: Robot | None = None
    cache: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)

    def state(self, k: int) -> Array:
        """The exact recorded joint positions at cycle ``k`` (the latest joint state received by then)."""
        return self.source.state_at(float(self.times[k]))

    def previous_command(self, k: int) -> Array:
        """The command the node published at the cycle before ``k`` (zeros if none was recorded)."""
        return self.source.command_at(float(self.times[k - 1])) if k > 0 else self.source.zeros

    @property
    def cycles(self) -> int:
        return len(self.times)

    def max_speeds(self) -> tuple[float, float]:
        """The largest ‖v‖ and ‖ω‖ of the twists the node solved (the speed caps a recording implies)."""
        twists = self.twist[self.active]
        if not len(twists):
            return 0.0, 0.0
        return float(np.linalg.norm(twists[:, :3], axis=1).max()), float(np.linalg.norm(twists[:, 3:], axis=1).max())

    def holds(self) -> Array:
        """``(K,)`` how long each cycle's command is held: until the next cycle instant (the last, and one before
        a :data:`GAP`: one period)."""
        period = 1.0 / self.config.rate_hz
        if not self.cycles:
            return np.zeros(0)
        held = np.append(np.diff(self.times), period)
        return np.where(held > self.gap, period, held)

    @property
    def gap(self) -> float:
        """The longest time between two cycles that is one cycle's hold (s): :func:`longest_held`."""
        return longest_held(self.config.rate_hz)

    def gaps(self) -> NDArray[np.intp]:
        """Indices k of the cycles followed by a gap (the next cycle, k + 1, begins a new window)."""
        return np.flatnonzero(np.diff(self.times) > self.gap)


def same_robot(a: Robot, b: Robot, samples: int = 8, tolerance: float = 1e-9) -> bool:
    """The same arm: the same joint names, position and velocity limits within ``tolerance``, and the same tool
    pose at ``samples`` random configurations (within ``tolerance`` m / rad)."""
    if tuple(a.joint_names) != tuple(b.joint_names):
        return False
    # the replay keeps the arm within the position limits and the speed limit within the velocity ones
    for mine, theirs in ((a.lower, b.lower), (a.upper, b.upper), (a.velocity_limit, b.velocity_limit)):
        if not np.allclose(mine, theirs, atol=tolerance, rtol=0.0):  # (inf is close to inf)
            return False
    finite = np.isfinite(a.lower) & np.isfinite(a.upper)
    low = np.where(finite, a.lower, -math.pi)
    high = np.where(finite, a.upper, math.pi)
    q = np.random.default_rng(0).uniform(low, high, (samples, a.dof))
    return bool(np.allclose(a.forward(q), b.forward(q), atol=tolerance, rtol=0.0))


def recording_robot(recording: Recording) -> Robot:
    """The model the recording's metadata holds."""
    try:
        return load_robot(recording.robot_model())
    except GdlsIkError as error:
        raise ReplayError(f"{recording.path}: cannot load its robot model: {error}") from None


def _parameter_changes(recording: Recording) -> list[tuple[float, str, Any]]:
    """The node's parameter changes while it recorded (none if ``/parameter_events`` was not recorded)."""
    events = _find(recording, (PARAMETER_EVENT_TYPE,), ("parameter_events",))
    if events is None:
        return []
    messages, times = recording.decode(events)
    return node_changes(zip(times.tolist(), messages, strict=True), recording.metadata.get("node", ""))


def _find(recording: Recording, types: Sequence[str], suffixes: Sequence[str]) -> Any:
    for suffix in suffixes:
        for kind in types:
            topic = recording.find(kind, suffix)
            if topic is not None:
                return topic
    return None


def _config(parameters: Mapping[str, Any], notes: list[str]) -> IkConfig:
    try:
        return IkConfig.from_parameters(parameters)
    except GdlsIkError as error:
        notes.append(f"recorded ik parameters not usable ({error}); the node's defaults replayed")
        return IkConfig()


def extract_run(path: str | Path, robot: Robot | None = None) -> ReplayRun:
    """The replayable stream of the run ``path`` names (see the module docstring).

    ``robot``: the arm to replay on; a recording of another arm is refused.

    Raises:
        RecordingError: unreadable (see :func:`gdls_ik.recording.reader.read_recording`).
        ReplayError: another robot, or no twists or joint states to replay.
    """
    recording = read_recording(path)
    recorded = recording_robot(recording)
    if robot is not None and not same_robot(robot, recorded):
        what = "with other joint limits than" if tuple(robot.joint_names) == tuple(recorded.joint_names) else "not"
        raise ReplayError(
            f"{Path(path).name} records robot {recorded.name!r} (joints {', '.join(recorded.joint_names)}), "
            f"{what} {robot.name!r}: replay it on its own model (omit --robot) or pick its recordings"
        )
    robot = robot or recorded
    notes = list(recording.problems)
    parameters = recording.ik_parameters()
    config = _config(parameters, notes)
    twists = _find(recording, _TWIST_TYPES, ("twist_cmd", ""))
    states = _find(recording, ("sensor_msgs/msg/JointState",), ("joint_states", ""))
    if twists is None or states is None:
        missing = "twists" if twists is None else "joint states"
        raise ReplayError(f"{Path(path).name}: no {missing} recorded, nothing to replay")
    status = _find(recording, ("std_msgs/msg/Float64MultiArray",), ("ik_node/status", "/status"))
    # ~/joint_velocity: each cycle's q̇ whatever the interface, across runtime switches; older runs: the velocity command
    commands = _find(recording, ("std_msgs/msg/Float64MultiArray",), ("/joint_velocity", "joint_velocity_cmd"))

    source = _Source(recording, states, commands, robot)
    state_times = source.state_times
    status_times = np.sort(status.times(recording.origin_ns)) if status is not None else None
    # The cycle instants: one status a cycle (no need to decode) unless status_decimation left cycles without
    # one; then the commands (the q̇ of every cycle) mark them.
    decimated = status_every(parameters) > 1
    if status_times is not None and (commands is None or not decimated):
        times = status_times
    elif commands is not None:
        times = source.command_times
        if status_times is not None:
            notes.append(
                f"{len(status_times)} status messages for {len(times)} cycles (status_decimation): the cycles are the "
                "commands' instants, each with the last status before it"
            )
    else:
        notes.append("no status or commands recorded: cycles taken at rate_hz")
        times = np.arange(state_times[0], state_times[-1], 1.0 / config.rate_hz)
    if commands is None:
        notes.append("no commands recorded: each window starts from rest")
    between, longest_hold = np.diff(times), longest_held(config.rate_hz)
    if (between > longest_hold).any():
        notes.append(
            f"{int((between > longest_hold).sum())} gap(s) without cycles longer than {longest_hold:g} s (the longest "
            f"{float(between.max()):.2f} s: "
            "the node inactive or stalled, or a file of the run missing): not replayed through, the windows go on "
            "after them from the recorded state"
        )
    # For finding the windows: one joint state per SCREEN_STEP, the exact ones only where a window starts.
    screen = np.unique(np.searchsorted(state_times, np.arange(state_times[0], state_times[-1] + SCREEN_STEP, SCREEN_STEP)))
    screen = screen[screen < len(state_times)]
    decoded = source.positions(screen.tolist())
    kept = [i for i in screen.tolist() if decoded[i] is not None]
    if not kept:
        raise ReplayError(f"{Path(path).name}: no joint state of {robot.name}'s joints recorded")
    q_recorded, q_at = np.array([decoded[i] for i in kept]), state_times[kept]

    base_frame, tool_frame = twist_frames(parameters)
    validator = TwistValidator(config.max_twist_linear, config.max_twist_angular, base_frame, tool_frame, robot.links)
    twist_messages, twist_times = recording.decode(twists)
    if not twist_messages:
        raise ReplayError(f"{Path(path).name}: no decodable twists recorded, nothing to replay")
    values = np.zeros((len(twist_messages), TWIST_DIM))
    valid = np.zeros(len(twist_messages), dtype=bool)
    in_tool = np.zeros(len(twist_messages), dtype=bool)
    rejected = 0
    for i, message in enumerate(twist_messages):
        body = getattr(message, "twist", message)
        frame = str(getattr(getattr(message, "header", None), "frame_id", "") or "")
        raw = [body.linear.x, body.linear.y, body.linear.z, body.angular.x, body.angular.y, body.angular.z]
        try:
            command = validator.validate(raw, frame)
        except InvalidInputError:
            rejected += 1
            continue
        valid[i] = True
        if command.frame is None:
            values[i] = command.twist
        elif command.frame == tool_frame:
            values[i], in_tool[i] = command.twist, True
        else:  # a link frame: turned at the recorded q of that instant (the replay's q may differ)
            at = max(int(np.searchsorted(q_at, twist_times[i], side="right")) - 1, 0)
            values[i] = tool_to_base(command.twist, robot.link_pose(q_recorded[at], command.frame)[:3, :3])
    if rejected:
        notes.append(f"{rejected} twist(s) the node's checks reject: replayed as the stops they caused")

    # What the node did at each cycle that the twists alone do not say: paused, or tracking a pose target.
    paused, pose = _cycle_kinds(recording, status, times, notes)
    # The twist each cycle had, and whether it was still fresh (the node's rule: control/twist_freshness.py).
    # A twist that reached a paused node was ignored; a pause drops the twist in use; a refused twist stops.
    following = np.searchsorted(times, twist_times, side="left")  # the first cycle after each twist
    ignored = np.zeros(len(twist_times), dtype=bool)
    if paused.any():
        ignored = following < len(times)
        ignored[ignored] = paused[following[ignored]]
    considered = np.flatnonzero(~ignored)
    taken_times = twist_times[considered]
    latest = np.searchsorted(taken_times, times, side="right") - 1
    has = latest >= 0
    index = considered[np.clip(latest, 0, None)] if len(considered) else np.zeros(len(times), dtype=np.intp)
    accepted = considered[valid[considered]]  # the node's twist time moves with the twists it takes
    before = np.searchsorted(twist_times[accepted], twist_times, side="left") - 1
    gap = np.where(before >= 0, twist_times - twist_times[accepted][np.clip(before, 0, None)], math.inf)
    age = times - twist_times[index]
    fresh = has & valid[index] & twist_is_fresh(age, gap[index], config.command_timeout, config.twist_hold)
    if paused.any():  # a pause after the twist dropped it
        pause_times = times[paused]
        last_pause = np.searchsorted(pause_times, times, side="right") - 1
        fresh &= (last_pause < 0) | (twist_times[index] > pause_times[np.clip(last_pause, 0, None)])
    fresh &= ~paused & ~pose
    state_index = np.searchsorted(state_times, times, side="right") - 1
    has_state = state_index >= 0
    state_fresh = has_state & (times - state_times[np.clip(state_index, 0, None)] <= config.joint_state_timeout)
    q_cycle = q_recorded[np.clip(np.searchsorted(q_at, times, side="right") - 1, 0, None)]
    twist = np.where(fresh[:, None], values[index], 0.0) if len(values) else np.zeros((len(times), TWIST_DIM))
    return ReplayRun(
        name=recording.files[0].name if recording.files else Path(path).name,
        files=tuple(recording.files),
        complete=recording.complete,
        times=np.asarray(times, dtype=float),
        twist=twist,
        tool=fresh & in_tool[index],
        active=fresh & state_fresh,
        paused=paused,
        pose=pose,
        q=q_cycle,
        source=source,
        config=config,
        parameters=dict(parameters),
        parameter_changes=tuple(_parameter_changes(recording)),
        notes=tuple(notes),
        robot=recorded,
    )


def _cycle_kinds(recording: Recording, status: Topic | None, times: Array, notes: list[str]) -> tuple[Mask, Mask]:
    """Per cycle at ``times``: the node was paused; it tracked a pose target (the code and command kind of the
    last status at or before the cycle, read in bulk by :class:`~gdls_ik.recording.fields.FieldReader`: the
    cycle's own, or with status_decimation the last one published, which a change of code or of command kind
    always is)."""
    cycles = len(times)
    paused, pose = np.zeros(cycles, dtype=bool), np.zeros(cycles, dtype=bool)
    if status is None or status.count == 0:
        notes.append("no status recorded: paused and pose-target cycles cannot be told from stops")
        return paused, pose
    count = status.count
    lengths = np.array([len(d) for d in status.data], dtype=np.int64)
    end = np.cumsum(lengths)
    zeros = np.zeros(count, dtype=np.int64)
    block = Block(b"".join(status.data), zeros, zeros, zeros, end - lengths, end)
    reader = FieldReader(FLOAT64_ARRAY, status.encoding, lambda key: status_order(*key), len(STATUS_FIELDS))
    values, read, _ = reader.read(block, np.arange(count))
    status_times = status.times(recording.origin_ns)
    order = np.argsort(status_times, kind="stable")
    values, read = values[order], read[order]
    last = np.searchsorted(status_times[order], times, side="right") - 1  # -1: before the first status
    seen = last >= 0
    values, read = values[np.maximum(last, 0)], read[np.maximum(last, 0)] & seen
    paused = read & (values[:, STATUS_FIELDS.index("code")] == float(StatusCode.PAUSED))
    pose = read & (values[:, STATUS_FIELDS.index("command_kind")] == float(CommandKind.POSE)) & ~paused
    if paused.any():
        notes.append(f"{int(paused.sum())} paused cycle(s): replayed as the zeros the node published")
    if pose.any():
        notes.append(
            f"{int(pose.sum())} cycle(s) tracking a pose target not replayed (the pose law's twist is not recorded): "
            "the windows are cut there and go on from the recorded state"
        )
    return paused, pose


def check_replayable(run: ReplayRun) -> None:
    """Refuse a run the node never solved a cycle of."""
    if not run.active.any():
        raise ReplayError(f"{run.name}: the node solved no cycle (no fresh twist with a fresh joint state)")
