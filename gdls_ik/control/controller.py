"""One cycle of the velocity-IK loop, everything ``ik_node`` decides, without ROS.

Each cycle (:meth:`IkController.cycle`; a resolver's :meth:`~gdls_ik.resolvers.Resolver.step` is one solve of it):

1. Inputs: no valid joint state, or one older than ``joint_state_timeout`` → NO_JOINT_STATE; the last twist
   rejected → INVALID_INPUT; no twist, or one older than ``command_timeout`` → STALE_COMMAND (a twist after a
   longer pause than that — a key press — stays fresh ``twist_hold`` if that is longer, so a keyboard's repeat
   delay does not stutter; twists that stream stop ``command_timeout`` after the last). In each case the
   target is q̇ = 0.
2. Otherwise q̇ = resolver(J(q), Ẋ) with Ẋ in the base frame (FK and J once per joint state, both in the
   kernel, :mod:`gdls_ik.native`); q̇ = M·Ẋ once twists outnumber states for a method linear in Ẋ
   (:class:`gdls_ik.resolvers.operator.OperatorCache`, within 1e-12 of a full solve).
   A twist stamped with the tool frame or another link F of the chain is turned into the base axes,
   [v; ω]_base = [R_F v; R_F ω], still the motion of the tool point (:mod:`gdls_ik.control.command`); R_F comes
   from FK at the measured q once per joint state and frame, not per twist.
   The solve is a :meth:`~gdls_ik.resolvers.Resolver.step` with the time since the previous solve, so a
   stateful method (gdls_adaptive's filtered ε) carries its state; a new parameter set starts it afresh.
   A method's own scale on q̇ (servo's) counts as damping (DAMPING) and multiplies the status' velocity_scale.
3. With ``nullspace.objective`` set, the secondary task's stage first: q̇ += N q̇₀ (null space of J,
   :mod:`gdls_ik.control.secondary_task`). Then the limit stages, in the order :mod:`gdls_ik.control.limits` gives:
   position margins (re-solve without the blocked joints), speed (one factor, direction kept), acceleration
   (a ramp from the previous output), and the position guard after the ramp.
Commands: a twist (``twist_cmd``) or a pose target (``~/target_pose``, :mod:`gdls_ik.control.pose_target`). The
latest command received wins: a twist drops a pose target and a pose target drops the twist, and the status'
``command_kind`` says which one drives the loop. A pose target in a frame F of the chain is taken into the base
frame once, at the first cycle after it arrives, T* = T_F(q)·T_target at the measured q (a target in the tool
frame is relative to where the tool was then, not a point that moves with it; the same target sent again, as a
sender streams it, keeps that anchor); each cycle the law's twist
Ẋ = pose_twist(T_tool(q), T*) is solved like a commanded one, a target within the tolerances gives zeros with
POSE_REACHED, and a target older than ``command_timeout`` is stale as a twist is (a sender streams it).

Pause (:meth:`IkController.pause`): while paused every cycle gives zeros with PAUSED (never a silent node) and
command inputs are ignored, counted (:attr:`Counters.ignored_while_paused`); joint states are still taken, so
the loop resumes from the current joint state. Pausing drops the command in use (resuming never continues an
old one), and the output is zero throughout, so the first command after resuming ramps up from zero under
``max_joint_acceleration``, never a step.

4. Fail-safe: the output and the status are finite, whatever happens inside. σ and λ are kept only from a
   solve that gave finite ones; anything that fails — an exception anywhere in the cycle, a resolver that
   does not converge, a non-finite q̇ or ‖ė_x‖ — makes the cycle publish zeros at once with INTERNAL_ERROR,
   and :attr:`IkController.last_error` names the cause (the node logs it, throttled).

The status code is the most severe condition of the cycle (see :class:`gdls_ik.control.status.StatusCode`); a
joint state rejected while the previous one is still fresh is reported (INVALID_INPUT) but the loop keeps
going on the previous state, whereas a rejected twist stops the motion: a source that sends garbage must not
keep the arm moving on its last good value.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gdls_ik.control.command import TwistCommand, TwistValidator, tool_to_base
from gdls_ik.control.config import IkConfig
from gdls_ik.control.joint_state import JointStateMatcher
from gdls_ik.control.limits import CycleState, limit_stages
from gdls_ik.control.pose_target import PoseGains, PoseStep, pose_twist, target_pose
from gdls_ik.control.secondary_task import secondary_task
from gdls_ik.control.status import CommandKind, StatusCode, damping_threshold, pack_status
from gdls_ik.control.twist_freshness import twist_is_fresh
from gdls_ik.exceptions import InvalidInputError
from gdls_ik.kinematics import Robot
from gdls_ik.resolvers import TWIST_DIM, Resolver
from gdls_ik.resolvers.operator import OperatorCache

Array = NDArray[np.float64]


@dataclass(slots=True)
class Cycle:
    """What one cycle produced: the command and its status array (``gdls_ik.control.status.STATUS_FIELDS``).

    ``solved``: the resolver ran this cycle, so the status' σ and λ are this cycle's (otherwise they are the
    last solved ones). Not a function of ``code``: a rejected joint state reports INVALID_INPUT while the loop
    still solves on the previous, fresh one.
    """

    qdot: Array
    code: StatusCode
    status: list[float]
    solved: bool = False


@dataclass(slots=True)
class Counters:
    """Totals since start, for diagnostics."""

    cycles: int = 0
    twists: int = 0
    joint_states: int = 0
    rejected_twists: int = 0
    rejected_joint_states: int = 0
    internal_errors: int = 0
    pose_targets: int = 0
    rejected_pose_targets: int = 0
    ignored_while_paused: int = 0  #: twists and pose targets received while paused


@dataclass(frozen=True, slots=True)
class PoseTarget:
    """A validated pose target: ``pose`` (4 × 4) in ``frame`` (None: the base frame)."""

    pose: Array
    frame: str | None = None


class IkController:
    """The loop state: latest inputs, previous output, parameters. Times are monotonic seconds."""

    def __init__(self, robot: Robot, config: IkConfig, *, base_frame: str = "base_link", tool_frame: str = "tool0") -> None:
        self.robot = robot
        self.matcher = JointStateMatcher(robot.joint_names)
        self.base_frame = base_frame
        self.tool_frame = tool_frame
        self.counters = Counters()
        #: The cause of the last INTERNAL_ERROR cycle (None before any).
        self.last_error: BaseException | None = None
        self._q: Array | None = None
        self._kinematics_of: Array | None = None
        self._kinematics: tuple[Array, Array] = (np.eye(4), np.zeros((TWIST_DIM, robot.dof)))
        self._rotations: dict[str, Array] = {}  # R_F of the frames twists named, at the current joint state
        self._q_time = -math.inf
        self._q_rejected = False
        self._state_names: list[str] | None = None  # the names and positions the current q was taken from
        self._state_positions: tuple[float, ...] | None = None
        self._twist: TwistCommand | None = None
        self._twist_time = -math.inf
        self._twist_gap = math.inf  # s between the current twist and the one before (twist_freshness)
        self._command_rejected = False  # the latest command (twist or pose target) was refused
        self._kind = CommandKind.TWIST
        self._pose: PoseTarget | None = None
        self._pose_time = -math.inf
        self._target: Array | None = None  # the pose target in the base frame, once a cycle has taken it there
        self._pose_step: PoseStep | None = None  # the law's last verdict (the status' pose errors)
        self.paused = False
        self._zeros = np.zeros(robot.dof)
        self._previous = self._zeros
        self._last_cycle: float | None = None
        self._sigma = np.zeros(TWIST_DIM)
        self._damping = np.zeros(TWIST_DIM)
        self._solved_at = -math.inf  # when the resolver last ran (its step's dt)
        self._method_scale = 1.0  # the last solve's scale on q̇ (servo's; 1 for the others)
        self._damped = False  # the last full solve damped (some λ_i above the method's threshold, or scale < 1)
        self.configure(config)

    def configure(self, config: IkConfig) -> None:
        """Switch to a new parameter set; raises InvalidParameterError and keeps the old one."""
        config.validated()
        resolver = Resolver(config.method, **config.resolver_values())
        secondary = secondary_task(self.robot, config)  # None for nullspace.objective none
        self.config = config
        self.margin, stages = limit_stages(self.robot, config)
        self.secondary = secondary
        self.stages = stages if secondary is None else (secondary, *stages)
        self.margin.observe(self._q)
        self.validator = TwistValidator(
            config.max_twist_linear, config.max_twist_angular, self.base_frame, self.tool_frame, self.robot.links
        )
        self._period = 1.0 / config.rate_hz
        self.pose_gains: PoseGains = config.pose_gains()  # checked against the period by config.validated()
        #: The method's λ_max (the damping a status' λ_i is measured against; None for a method without one).
        self.damping_level = resolver.method.level(config.as_dict())
        self._damped_above = damping_threshold(self.damping_level)
        self.resolver = resolver

    def use_robot(self, robot: Robot) -> None:
        """A newer model of the same joints (a robot_description republished): its kinematics, limits and links
        from the next cycle on, while the loop state — the latest twist and joint state, the previous q̇, the
        counters — carries on, so a moving arm is not sent a step to zero. Raises GdlsIkError and keeps the old
        model if the joints differ or the parameters do not fit the new one."""
        if robot.joint_names != self.robot.joint_names:
            new, old_names = list(robot.joint_names), list(self.robot.joint_names)
            raise InvalidInputError(f"the new model's joints {new} differ from {old_names}")
        old = self.robot
        self.robot = robot
        try:
            self.configure(self.config)  # the limit stages, the secondary task and the frames of the new model
        except Exception:
            self.robot = old
            self.configure(self.config)
            raise
        self._kinematics_of = None  # FK and J of the new model at the next solve
        self._rotations = {}

    @property
    def resolver(self) -> Resolver:
        return self._solver.resolver

    @resolver.setter
    def resolver(self, resolver: Resolver) -> None:
        self._solver = OperatorCache(resolver)
        self._kinematics_of = None  # the next solve starts the cache on the current state
        self._solved_at = -math.inf  # and a stateful method afresh

    # -- inputs -------------------------------------------------------------------------------------------
    def set_twist(self, values: Sequence[float], frame_id: str, now: float) -> None:
        """A new twist command; raises InvalidInputError (and stops the motion) when it is rejected."""
        self.counters.twists += 1
        if self.paused:
            self.counters.ignored_while_paused += 1
            return
        try:
            command = self.validator.validate(values, frame_id)
        except InvalidInputError:
            self.reject_twist()
            raise
        self._take_twist(command, now)

    def _take_twist(self, command: TwistCommand, now: float) -> None:
        self._twist_gap = now - self._twist_time  # a key press after a pause may be held longer (twist_freshness)
        self._twist = command
        self._twist_time = now
        self._command_rejected = False
        self._kind = CommandKind.TWIST
        self._pose = None  # the latest command wins

    def reject_twist(self) -> None:
        """A twist message that could not even be decoded (while paused: counted, ignored like any input)."""
        self.counters.rejected_twists += 1
        if self.paused:
            return
        self._twist = None
        self._pose = None  # the latest command (a bad twist) wins: it stops a pose target too
        self._kind = CommandKind.TWIST
        self._command_rejected = True

    def set_pose_target(self, position: Sequence[float], orientation: Sequence[float], frame_id: str, now: float) -> None:
        """A new pose target (position x, y, z and quaternion x, y, z, w in ``frame_id``); raises InvalidInputError
        (and stops the motion) when it is rejected: non-finite, an unnormalised quaternion, a frame not of the
        chain."""
        self.counters.pose_targets += 1
        if self.paused:
            self.counters.ignored_while_paused += 1
            return
        try:
            x, y, z = position
            qx, qy, qz, qw = orientation
            pose = target_pose((x, y, z), (qx, qy, qz, qw))
            frame = self.validator.frame(frame_id, "pose target")
        except (InvalidInputError, ValueError) as error:
            self.reject_pose_target()
            raise error if isinstance(error, InvalidInputError) else InvalidInputError(str(error)) from None
        self._pose_time = now
        same = self._pose is not None and self._pose.frame == frame and np.array_equal(self._pose.pose, pose)
        if not same:  # a streamed target keeps where it was anchored; a new one is taken at the next cycle's q
            self._pose = PoseTarget(pose, frame)
            self._target = None
            self._pose_step = None
        self._command_rejected = False
        self._kind = CommandKind.POSE
        self._twist = None  # the latest command wins

    def reject_pose_target(self) -> None:
        """A pose target refused (or that could not be decoded): the motion stops (while paused: counted only)."""
        self.counters.rejected_pose_targets += 1
        if self.paused:
            return
        self._twist = None
        self._pose = None
        self._pose_step = None
        self._kind = CommandKind.POSE
        self._command_rejected = True

    def pause(self, paused: bool) -> None:
        """Pause (zeros with PAUSED each cycle, command inputs ignored) or resume (module docstring). Pausing
        drops the command in use; resuming waits for a new one, which ramps up from zero."""
        if paused and not self.paused:  # the command in use goes, a refused one too: resuming waits for a new one
            self._twist = None
            self._pose = None
            self._pose_step = None
            self._command_rejected = False
        self.paused = paused

    def stopped(self) -> None:
        """A stop went out outside :meth:`cycle` (a deactivate's): the next cycle ramps up from zero, as after a
        pause, not from the q̇ of the last cycle before it."""
        self._previous = self._zeros
        self._last_cycle = None

    def set_joint_state(self, names: Sequence[str], positions: Sequence[float], now: float) -> None:
        """A new joint state; raises InvalidInputError when rejected (the previous state stays in use).

        Positions (a tuple, as the decoder gives them) and names equal to the last state's taken keep that
        state's q — and so its FK, J and q̇ = M·Ẋ operator — and only make it fresh again: an arm at rest (or a
        driver repeating itself) costs no kinematics and no full solve."""
        self.counters.joint_states += 1
        if type(positions) is tuple and positions == self._state_positions and names == self._state_names:
            self._q_time = now
            self._q_rejected = False
            return
        try:
            q = self.matcher.positions(names, positions)
        except InvalidInputError:
            self.reject_joint_state()
            raise
        # kept as given only when immutable (a tuple); the names copied: a caller may reuse its list
        self._state_names, self._state_positions = list(names), positions if type(positions) is tuple else None
        self._take_joint_state(q, now)

    def _take_joint_state(self, q: Array, now: float) -> None:
        self._q = q
        self._q_time = now
        self._q_rejected = False
        self.margin.observe(q)  # once per state, not per cycle

    def measured(self, now: float) -> Array | None:
        """The last accepted joint positions if still fresh at ``now`` (within ``joint_state_timeout``), else None."""
        return self._q if now - self._q_time <= self.config.joint_state_timeout else None

    def kinematics(self) -> tuple[Array, Array] | None:
        """(tool pose, J) at the last accepted joint state (None before one): what the markers draw."""
        q = self._q
        if q is None:
            return None
        if q is not self._kinematics_of:
            self._kinematics_at(q)
        return self._kinematics

    def reject_joint_state(self) -> None:
        self.counters.rejected_joint_states += 1
        self._q_rejected = True

    # -- the cycle ----------------------------------------------------------------------------------------
    def cycle(self, now: float) -> Cycle:
        """One control cycle at time ``now``: never raises, always a finite command (zeros if anything failed)."""
        self.counters.cycles += 1
        try:
            cycle, sigma, damping = self._run(now)
            if math.isfinite(sum(cycle.status)):  # the status holds ‖q̇‖ of the command: q̇ is checked too
                self._sigma, self._damping = sigma, damping  # kept only from a cycle that succeeded
                return cycle
            raise FloatingPointError("the cycle's command or status is not finite")
        except Exception as error:  # noqa: BLE001 - whatever failed, this cycle publishes zeros
            self.counters.internal_errors += 1
            self.last_error = error
            self._previous = self._zeros
            self._last_cycle = now
            code = StatusCode.INTERNAL_ERROR
            return Cycle(self._zeros, code, pack_status(code, self._sigma, self._damping, 0.0, 0.0, 1.0), False)

    def _run(self, now: float) -> tuple[Cycle, Array, Array]:
        config = self.config
        dt = self._period if self._last_cycle is None else min(max(now - self._last_cycle, 0.0), 2.0 * self._period)
        self._last_cycle = now
        q = self._q
        if self.paused:  # zeros at once and throughout: resuming ramps up from them
            self._previous = self._zeros
            code = StatusCode.PAUSED
            status = pack_status(code, self._sigma, self._damping, 0.0, 0.0, 1.0, command_kind=self._kind)
            return Cycle(self._zeros, code, status, False), self._sigma, self._damping
        code = StatusCode.OK
        if self._command_rejected:
            code = StatusCode.INVALID_INPUT
        elif self._kind == CommandKind.POSE:
            if self._pose is None or now - self._pose_time > config.command_timeout:
                code = StatusCode.STALE_COMMAND
        elif self._twist is None or not twist_is_fresh(
            now - self._twist_time, self._twist_gap, config.command_timeout, config.twist_hold
        ):
            code = StatusCode.STALE_COMMAND
        if q is None or now - self._q_time > config.joint_state_timeout:
            code = max(code, StatusCode.NO_JOINT_STATE)
        state = CycleState(self._zeros, code, self._previous, dt, q, sigma=self._sigma, damping=self._damping)
        if code == StatusCode.OK and q is not None:
            if self._twist is not None:
                self._solve(state, q, self._twist_in_base(self._twist, q), now)
            elif self._pose is not None:
                self._track(state, q, self._pose, now)
        for stage in self.stages:
            stage.apply(state)
        if self._q_rejected:
            state.code = StatusCode.INVALID_INPUT
        qdot = state.qdot
        error_norm = math.hypot(*state.error.tolist()) if state.error is not None else 0.0
        speed = math.hypot(*qdot.tolist())  # inf or NaN in q̇ makes it non-finite: cycle() checks the status
        self._previous = qdot
        sigma, damping = state.sigma, state.damping
        method_scale = self._method_scale if state.resolved_scale is None else state.resolved_scale
        scale = state.scale * method_scale if state.solved else state.scale
        null = self.secondary.report(state) if self.secondary is not None else (0.0, 0.0)
        pose_errors = (self._pose_step.position_error, self._pose_step.orientation_error) if self._pose_step else (0.0, 0.0)
        status = pack_status(state.code, sigma, damping, error_norm, speed, scale, *null, self._kind, *pose_errors)
        return Cycle(qdot, state.code, status, state.solved), sigma, damping

    def _rotation(self, frame: str, q: Array, pose: Array) -> Array:
        """R_F, the orientation of ``frame`` in the base frame at ``q``: the tool's from the pose FK gave, a link's
        from :meth:`~gdls_ik.kinematics.Robot.link_pose`; kept until the next joint state."""
        rotation = self._rotations.get(frame)
        if rotation is None:
            rotation = pose[:3, :3] if frame == self.tool_frame else self.robot.link_pose(q, frame)[:3, :3]
            self._rotations[frame] = rotation
        return rotation

    def _kinematics_at(self, q: Array) -> None:
        """FK and J at ``q``, kept until the next joint state (twists often come faster than joint states)."""
        self._kinematics = self.robot.forward_and_jacobian(q)
        self._kinematics_of = q
        self._solver.reset(self._kinematics[1])
        if self._rotations:
            self._rotations = {}

    def _twist_in_base(self, twist: TwistCommand, q: Array) -> Array:
        if twist.frame is None:
            return twist.twist
        if q is not self._kinematics_of:
            self._kinematics_at(q)
        return tool_to_base(twist.twist, self._rotation(twist.frame, q, self._kinematics[0]))

    def _track(self, state: CycleState, q: Array, target: PoseTarget, now: float) -> None:
        """The pose law's twist at ``q``, solved; zeros with POSE_REACHED within the tolerances."""
        if q is not self._kinematics_of:
            self._kinematics_at(q)
        pose = self._kinematics[0]
        if self._target is None:  # into the base frame once, at the q of the first cycle after it arrived
            if target.frame is None:
                self._target = target.pose
            else:
                frame = pose if target.frame == self.tool_frame else self.robot.link_pose(q, target.frame)
                self._target = frame @ target.pose
        step = self._pose_step = pose_twist(pose, self._target, self.pose_gains)
        if step.reached:
            state.code = StatusCode.POSE_REACHED
            return
        self._solve(state, q, step.twist, now)

    def _solve(self, state: CycleState, q: Array, xdot: Array, now: float) -> None:
        if q is not self._kinematics_of:
            self._kinematics_at(q)
        jac = self._kinematics[1]
        elapsed, self._solved_at = now - self._solved_at, now  # inf at the first solve: a stateful method starts afresh
        qdot, error, solution = self._solver.solve(xdot, max(elapsed, 0.0))
        if solution is not None:  # else M·Ẋ on the same J: σ, λ (and whether they damp) are the last full solve's
            state.sigma, state.damping = solution.sigma, solution.damping
            self._method_scale = float(solution.scale)
            # NaN fails the comparison: the final finiteness check of step() catches it
            self._damped = max(solution.damping.tolist()) > self._damped_above or self._method_scale < 1.0
        state.qdot, state.error, state.jac, state.xdot, state.resolver = qdot, error, jac, xdot, self.resolver
        state.solved = True
        if self._damped:
            state.code = StatusCode.DAMPING
