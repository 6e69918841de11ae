"""Replaying a recorded ik_node run for the tuner (a :class:`~gdls_ik.tuning.recorded_run.ReplayRun`): the
windows of it where the damping can matter, and the node's cycle run on them for every candidate at once.

:func:`replay_windows` picks what is worth replaying. Away from singularities every damped method equals the
pseudo-inverse: a law λ(σ) with λ(σ) ≤ 10⁻³·λ_peak adds at most (10⁻³·λ_peak/σ)² of ‖U_iᵀẊ‖ to ‖ė_x‖
(eq. 8: λ²/(σ²+λ²) ≤ λ²/σ²). :func:`damping_reach` finds σ_w, the largest σ at which any candidate inside
the search bounds still has λ(σ) > 10⁻³ of its own λ(0) (for gdls σ_w = ε_hi·√(ln 10³) ≈ 2.63·ε_hi); cycles
with σ_min(J(q_k)) ≥ σ_w are left out. Each window starts ``lead_in`` before its first cycle below σ_w, from
the recorded q and the recorded previous command, so the acceleration ramp (the one state the cycle carries
besides q) has settled by the time the damping acts: a lead-in of ≥ 2Δ/a_max covers the largest ramp any two
commands with ‖q̇‖ ≤ Δ need (and at least MIN_LEAD_IN); a window ends at its last cycle below σ_w.

:func:`replay` runs one window for every candidate at once: one row per candidate of an array-valued
:class:`~gdls_ik.resolvers.Resolver`, FK and J batched, and every row's command through ik_node's own limit
stages (:class:`gdls_ik.control.limits.LimitStages`: position margin, speed limit, acceleration ramp, position
guard) in one call: the stages work on a batch of commands (the node's cycle is a batch of one). A paused
cycle's output is zero at once. The simulated arm then holds each command until the next cycle instant,
q ← clip(q + Δt·q̇, lower, upper), as a velocity controller holds it. Per row it returns ∫‖ė_x‖dt of the
resolver's solution (eq. 8, the damping-induced error; the speed limit keeps the direction and does not
count) and the peak ‖q̇*‖ before the limits, eq. 10's constraint.

docs/tuning.md ("Tuning from recordings") says what the replay cannot reproduce exactly.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gdls_ik.control.config import IkConfig
from gdls_ik.control.limits import CycleRows, LimitStages
from gdls_ik.exceptions import InvalidParameterError
from gdls_ik.kinematics.robot import Robot
from gdls_ik.resolvers.methods import METHODS
from gdls_ik.resolvers.resolver import TWIST_DIM, Resolver
from gdls_ik.tuning.recorded_run import SCREEN_STEP, ReplayRun

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]
#: λ below this fraction of the law's own λ(0) counts as no damping (the reach of :func:`damping_reach`).
NEGLIGIBLE_DAMPING = 1e-3
#: The shortest lead-in (s) before a window's first cycle below σ_w.
MIN_LEAD_IN = 0.1


# -- windows ---------------------------------------------------------------------------------------------------
def damping_reach(method: str, bounds: Mapping[str, tuple[float, float]], fixed: Mapping[str, Any]) -> float:
    """σ_w: the largest σ at which some candidate inside ``bounds`` has λ(σ) > NEGLIGIBLE_DAMPING·λ(0).

    Checked on every corner of the bounds box (the laws here are monotone in each parameter) over a
    log-spaced σ grid; ``inf`` for a method without a damping law of σ alone (sdls, servo, gdls_adaptive),
    a law that never falls (dls: λ constant) or one still damping at the grid's top.
    """
    law = METHODS[method].damping
    if law is None:
        return math.inf
    names = [p for p in bounds]
    corners = np.array(np.meshgrid(*[bounds[p] for p in names], indexing="ij")).reshape(len(names), -1).T
    grid = np.concatenate([[0.0], np.logspace(-6, 3, 901)])
    sigma = np.repeat(grid[:, None], TWIST_DIM, axis=1)
    reach = 0.0
    for corner in corners:
        values = {**fixed, **dict(zip(names, corner.tolist(), strict=True))}
        lam = np.asarray(law(sigma, values), dtype=float).max(axis=1)
        peak = lam[0]
        if not peak > 0.0:
            continue
        damped = np.flatnonzero(lam > NEGLIGIBLE_DAMPING * peak)
        if damped[-1] == len(grid) - 1:
            return math.inf
        reach = max(reach, float(grid[damped[-1] + 1]))
    return reach


def singular_profile(robot: Robot, run: ReplayRun) -> tuple[Array, Array]:
    """Per cycle of ``run``, at the recorded q (:attr:`ReplayRun.q`): σ_min(J(q)) and |u_minᵀẊ|, the twist's
    component along the direction σ_min belongs to (0 where the node did not solve). An arm with fewer than six
    joints has σ_min = 0. One SVD per distinct recorded q; kept on the run."""
    cached = run.cache.get("singular_profile")
    if cached is not None:
        return cached
    distinct, index = np.unique(run.q, axis=0, return_inverse=True)
    index = np.asarray(index).reshape(-1)
    pose, jac = robot.forward_and_jacobian(distinct)
    u, s, _ = np.linalg.svd(jac)
    twist = run.twist.copy()
    if run.tool.any():  # the tool's axes at the recorded pose
        rotation = pose[index[run.tool], :3, :3]
        tool = twist[run.tool]
        twist[run.tool] = np.concatenate(
            [np.einsum("bij,bj->bi", rotation, tool[:, :3]), np.einsum("bij,bj->bi", rotation, tool[:, 3:])], axis=1
        )
    sigma = s[index, -1] if robot.dof >= TWIST_DIM else np.zeros(run.cycles)
    component = np.abs(np.einsum("bi,bi->b", u[index, :, -1], twist)) * run.active
    run.cache["singular_profile"] = (sigma, component)
    return sigma, component


#: The replay's default upper bound of ε, in units of the recordings' σ_Δ (:func:`epsilon_reach`): the static
#: optimum of gdls has ε ≈ 1.2·σ_Δ (docs/tuning.md); a wider ε damps where Δ needs no damping at all.
EPSILON_REACH = 2.0


def epsilon_reach(robot: Robot, runs: Sequence[ReplayRun], max_joint_velocity: float) -> float:
    """σ_Δ of the recordings: the largest |u_minᵀẊ|/Δ over the solved cycles that need damping — those where the
    undamped pseudo-inverse exceeds Δ along the most singular direction, |u_minᵀẊ|/σ_min > Δ. It is the σ_min
    below which that happened in the recordings; 0 if it never did (no damping needed anywhere)."""
    reach = 0.0
    for run in runs:
        sigma, component = singular_profile(robot, run)
        need = component / max_joint_velocity
        reach = max(reach, float(need[need > sigma].max(initial=0.0)))
    return reach


@dataclass(frozen=True)
class Window:
    """Cycles ``start`` … ``stop − 1`` of a run, replayed from the recorded state at ``start``."""

    start: int
    stop: int

    @property
    def cycles(self) -> int:
        return self.stop - self.start


def lead_in(config: IkConfig, max_joint_velocity: float) -> float:
    """The lead-in (s) before a window: ≥ MIN_LEAD_IN, and the time the ramp needs to cross 2Δ (2Δ/a_max)."""
    ramp = 2.0 * max_joint_velocity / config.max_joint_acceleration if math.isfinite(config.max_joint_acceleration) else 0.0
    return max(MIN_LEAD_IN, ramp)


def replay_windows(run: ReplayRun, sigma: Array, reach: float, lead: float, trail: float = 0.0) -> list[Window]:
    """The windows of ``run`` where the damping can matter: its solved cycles with σ_min < ``reach``, each
    widened by ``lead`` s before and ``trail`` s after, overlapping ones merged, and cut where the node tracked
    a pose target (:attr:`ReplayRun.pose`) and after a gap without cycles (:meth:`ReplayRun.gaps`).

    No trail is needed by default: after a window's last cycle below σ_w every candidate's λ is below 10⁻³ of
    its peak, so what it adds to ‖ė_x‖ is within the bound of the module docstring, and its q̇* is the
    pseudo-inverse's, which the recording showed within Δ there (σ_w > σ_Δ)."""
    # σ_min comes from joint states up to SCREEN_STEP old (ReplayRun.q): widen by that much on both sides
    lead, trail = lead + SCREEN_STEP, trail + SCREEN_STEP
    inside = run.active & (sigma < reach)
    if not inside.any():
        return []
    times = run.times
    starts = np.searchsorted(times, times[inside] - lead, side="left")
    stops = np.searchsorted(times, times[inside] + trail, side="right")
    merged: list[Window] = []
    for start, stop in zip(starts.tolist(), stops.tolist(), strict=True):
        if merged and start <= merged[-1].stop:
            merged[-1] = Window(merged[-1].start, max(merged[-1].stop, stop))
        else:
            merged.append(Window(start, stop))
    gaps = run.gaps()
    if len(gaps):  # cut after each gap's last cycle: the part after it starts from the recorded state
        cut: list[Window] = []
        for window in merged:
            inner = gaps[(gaps >= window.start) & (gaps < window.stop - 1)] + 1
            bounds = [window.start, *inner.tolist(), window.stop]
            cut += [Window(a, b) for a, b in itertools.pairwise(bounds) if inside[a:b].any()]
        merged = cut
    if not run.pose.any():
        return merged
    # cut at the pose-target cycles (not replayable); a part goes on from the recorded state after them
    windows: list[Window] = []
    for window in merged:
        keep = ~run.pose[window.start : window.stop]
        edges = np.flatnonzero(np.diff(np.concatenate([[False], keep, [False]]).astype(np.int8)))
        for start, stop in zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True):
            if inside[window.start + start : window.start + stop].any():
                windows.append(Window(window.start + start, window.start + stop))
    return windows


# -- the replay ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ReplayScore:
    """Per candidate row: ∫‖ė_x‖dt, the largest ‖ė_x‖, and the peak ‖q̇*‖ before the limits."""

    error_integral: Array
    error_max: Array
    peak_joint_velocity: Array


def replay(
    robot: Robot,
    run: ReplayRun,
    window: Window,
    resolver: Resolver,
    row_resolver: Any,
    config: IkConfig,
    trace: list[Array] | None = None,
) -> ReplayScore:
    """Window ``window`` of ``run`` for every row of ``resolver`` (see the module docstring).

    ``row_resolver(b)``: a resolver of row b's parameters alone, for the position margin's re-solve (rare: only
    for a row with a joint inside its margin moving further in). ``config``: the node's limits (Δ, a_max, margin).
    ``trace``: if given, q ``(rows, n)`` of every cycle is appended to it.
    """
    return replay_together(robot, [(run, window, config)], resolver, row_resolver, trace)


def replay_together(
    robot: Robot,
    segments: Sequence[tuple[ReplayRun, Window, IkConfig]],
    resolver: Resolver,
    row_resolver: Any,
    trace: list[Array] | None = None,
) -> ReplayScore:
    """Several windows in lockstep, one block of ``rows / len(segments)`` resolver rows each (window-major), so a
    cycle's FK and solve are one call for all of them; a window that has ended holds still. For a method that
    keeps no state between solves (the solve's Δt is one for all rows). Returns per-row scores."""
    count = len(segments)
    rows = resolver.rows or 1
    if rows % count:
        raise InvalidParameterError(f"{rows} resolver rows do not split into {count} windows")
    per = rows // count
    n = robot.dof
    owner = np.repeat(np.arange(count), per)  # row → its window
    q = np.concatenate([np.repeat(run.state(w.start)[None], per, axis=0) for run, w, _ in segments])
    previous = np.concatenate([np.repeat(run.previous_command(w.start)[None], per, axis=0) for run, w, _ in segments])
    holds = [run.holds() for run, _, _ in segments]
    groups = _limit_groups(robot, segments, per)
    periods = [1.0 / config.rate_hz for _, _, config in segments]
    last: list[float | None] = [float(run.times[w.start - 1]) if w.start > 0 else None for run, w, _ in segments]
    integral, largest, peak = np.zeros(rows), np.zeros(rows), np.zeros(rows)
    codes = np.zeros(rows, dtype=np.int64)
    solved_at = -math.inf
    resolver.reset()
    cache: dict[int, Resolver] = {}

    def resolver_of(b: int) -> Resolver:  # a row's own resolver, for the position margin's re-solve (rare)
        if b not in cache:
            cache[b] = row_resolver(b)
        return cache[b]

    steps = max(w.cycles for _, w, _ in segments)
    for j in range(steps):
        if trace is not None:
            trace.append(q)
        pose, jac = robot.forward_and_jacobian(q)
        xdot = np.zeros((rows, TWIST_DIM))
        solved = np.zeros(count, dtype=bool)
        live = np.zeros(count, dtype=bool)
        paused = np.zeros(count, dtype=bool)
        hold = np.zeros(count)
        dt = np.zeros(count)
        now = -math.inf
        for i, (run, window, _) in enumerate(segments):
            k = window.start + j
            if k >= window.stop:
                continue  # this window has ended: its rows hold still
            live[i] = True
            t = float(run.times[k])
            now = max(now, t)
            dt[i] = periods[i] if last[i] is None else min(max(t - float(last[i] or 0.0), 0.0), 2.0 * periods[i])  # _run
            last[i] = t
            hold[i] = holds[i][k]
            paused[i] = run.paused[k]
            if run.active[k]:
                solved[i] = True
                block = slice(i * per, (i + 1) * per)
                if run.tool[k]:  # [v; ω]_base = [R v; R ω] with the replayed arm's tool orientation
                    rotation = pose[block, :3, :3]
                    xdot[block, :3] = np.einsum("bij,j->bi", rotation, run.twist[k, :3])
                    xdot[block, 3:] = np.einsum("bij,j->bi", rotation, run.twist[k, 3:])
                else:
                    xdot[block] = run.twist[k]
        solved_rows = solved[owner]
        qdot_star = np.zeros((rows, n))
        error = np.zeros((rows, TWIST_DIM))
        if solved.any():
            elapsed, solved_at = now - solved_at, now
            solution = resolver.step(jac, xdot, max(elapsed, 0.0))
            qdot_star = np.where(solved_rows[:, None], np.asarray(solution.qdot).reshape(rows, n), 0.0)
            error = np.where(solved_rows[:, None], np.asarray(solution.cartesian_error).reshape(rows, TWIST_DIM), 0.0)
            norm = np.linalg.norm(error, axis=1)
            integral += norm * hold[owner]
            np.maximum(largest, norm, out=largest)
            np.maximum(peak, np.linalg.norm(qdot_star, axis=1), out=peak)
        # ik_node's limit stages on every row at once (control/limits: the node's cycle is one row of them)
        out = previous.copy()
        for stages, chosen in groups:
            part = CycleRows(
                qdot_star[chosen],
                codes[chosen],
                previous[chosen],
                dt[owner[chosen]],
                stages.margin.in_margin(q[chosen]),
                solved_rows[chosen],
                q[chosen],
                jac[chosen],
                xdot[chosen],
                error[chosen],
                resolver=_rows_of(resolver_of, chosen),
            )
            stages.apply_rows(part)
            out[chosen] = part.qdot
        out = np.where(live[owner][:, None], out, previous)  # a window that has ended holds its last command
        out[paused[owner]] = 0.0  # paused: zeros at once (IkController._run), and the ramp starts from them
        previous = out
        q = np.clip(q + hold[owner][:, None] * out, robot.lower, robot.upper)  # the arm holds the command until the next cycle
    return ReplayScore(integral, largest, peak)


def _rows_of(resolver_of: Callable[[int], Resolver], chosen: NDArray[np.intp]) -> Callable[[int], Resolver]:
    """Row b of a group → the resolver of the batch row ``chosen[b]``."""
    return lambda b: resolver_of(int(chosen[b]))


def _limit_groups(
    robot: Robot, segments: Sequence[tuple[ReplayRun, Window, IkConfig]], per: int
) -> list[tuple[LimitStages, NDArray[np.intp]]]:
    """The node's limit stages for each distinct config of ``segments``, with the rows they apply to."""
    groups: dict[IkConfig, list[int]] = {}
    for i, (_, _, config) in enumerate(segments):
        groups.setdefault(config, []).append(i)
    out = []
    for config, members in groups.items():
        chosen = np.concatenate([np.arange(i * per, (i + 1) * per) for i in members])
        out.append((LimitStages(robot, config), chosen))
    return out


def standing_error(run: ReplayRun, window: Window) -> tuple[float, float]:
    """∫‖Ẋ‖dt and max ‖Ẋ‖ over the window's solved cycles: ė_x of a fully damped (standing) arm."""
    part = slice(window.start, window.stop)
    norms = np.where(run.active[part], np.linalg.norm(run.twist[part], axis=1), 0.0)
    return float(norms @ run.holds()[part]), float(norms.max(initial=0.0))
