"""Position limits: a joint within ``margin`` of a limit (or past it) may only move away from that limit.

A joint k is *blocked* when q_k ≤ lower_k + margin and q̇_k < 0, or q_k ≥ upper_k − margin and q̇_k > 0.

- :class:`PositionMargin` (after the solve): the blocked joints' columns of J are zeroed and the system is
  solved again, so the other joints carry as much of the twist as they can; repeated while new joints block
  (at most n times). The blocked joints get exactly 0; ė_x is recomputed with the full J. With a secondary
  task (``control/secondary_task.py``) the test is on the sum q̇_task + N q̇₀ and both parts are recomputed without
  the blocked joints, so the null-space term never drives a blocked joint.
- :class:`PositionGuard` (after the acceleration ramp): a joint still moving into its margin — decelerating
  towards it — is stopped at once. Position safety beats the ramp: choose margin ≥ v²/(2·a_max).

Both act on the rows of a batch (:class:`~gdls_ik.control.limits.state.CycleRows`) whose q has a joint in a
margin (``in_margin``); for ik_node (one row) that is decided once per joint state (:meth:`PositionMargin.observe`),
so the common case costs one flag test a cycle. The re-solve is per blocked row (its own resolver), which is
rare: a row must be in a margin and moving further in.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from gdls_ik.control.limits.state import CycleRows
from gdls_ik.control.status import StatusCode

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]


class PositionMargin:
    """Position limits ``lower``/``upper`` (±inf: none) and the margin inside them."""

    def __init__(self, lower: Array, upper: Array, margin: float = 0.0) -> None:
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        self.margin = float(margin)
        self._low_edge = self.lower + self.margin
        self._high_edge = self.upper - self.margin
        self._low_rows, self._high_rows = self._low_edge[None], self._high_edge[None]  # (1, n): numpy's fast path
        self.active = False  # some joint of the last observed q is in a margin

    def in_margin(self, q: Array) -> Mask:
        """Whether any joint of ``q`` (``(…, n)``) is within its margin of a limit (only then can
        :meth:`blocked` be non-empty); NaN is not in (the cycle's final check catches it)."""
        return np.logical_or.reduce(self._inside(q), -1)

    def observe(self, q: Array | None) -> None:
        """A new joint state: decide once whether any joint is in a margin."""
        self.active = q is not None and bool(np.count_nonzero(self._inside(q)))  # (cheaper than a reduction)

    def _inside(self, q: Array) -> Mask:
        """``(…, n)`` joint by joint: within its margin of a limit, or past it."""
        low, high = self._edges(q)
        return (q <= low) | (q >= high)

    def blocked(self, q: Array, qdot: Array) -> Mask:
        """Joints inside a position margin whose q̇ points further into it (``(…, n)``)."""
        low, high = self._edges(q)
        return ((q <= low) & (qdot < 0.0)) | ((q >= high) & (qdot > 0.0))

    def _edges(self, q: Array) -> tuple[Array, Array]:
        """The edges shaped as ``q``'s rows (a row of edges against rows of q costs numpy half the time)."""
        return (self._low_edge, self._high_edge) if q.ndim == 1 else (self._low_rows, self._high_rows)

    def apply_rows(self, rows: CycleRows) -> None:
        if not (rows.margin_rows and rows.solved_rows) or rows.q is None or rows.jac is None or rows.xdot is None:
            return
        blocked = self.blocked(rows.q, rows.qdot)  # (a joint that blocks is in its margin: so is its row)
        if rows.solved_rows < len(rows.qdot):
            blocked &= rows.solved[:, None]
        if not np.count_nonzero(blocked):
            return
        hit = np.logical_or.reduce(blocked, -1)
        # the rows' own arrays, written row by row below (the caller's may be shared, e.g. a zero command)
        rows.qdot = rows.qdot.copy()
        rows.error = np.zeros_like(rows.xdot) if rows.error is None else rows.error.copy()
        if rows.nullspace is not None and rows.qdot_task is not None and rows.qdot_null is not None:
            rows.qdot_task, rows.qdot_null = rows.qdot_task.copy(), rows.qdot_null.copy()
        for b in np.flatnonzero(hit).tolist():
            self._solve_without(rows, b, blocked[b])
        rows.raise_code(hit, StatusCode.JOINT_LIMIT, np.count_nonzero(hit))

    def _solve_without(self, rows: CycleRows, b: int, blocked: Mask) -> None:
        """Row ``b`` solved again without its ``blocked`` joints; repeated while new joints block."""
        assert rows.q is not None and rows.jac is not None and rows.xdot is not None and rows.error is not None
        assert rows.resolver is not None
        q, jac, xdot, resolver = rows.q[b], rows.jac[b], rows.xdot[b], rows.resolver(b)
        qdot = rows.qdot[b]
        for _ in range(len(blocked)):  # take the blocked joints out; repeat while new joints block
            masked = np.where(blocked, 0.0, jac)
            solution = resolver.solve(masked, xdot)
            qdot = np.where(blocked, 0.0, solution.qdot)
            if rows.nullspace is not None and rows.qdot_task is not None and rows.qdot_null is not None:
                rows.qdot_task[b] = qdot  # the secondary task moves the remaining joints only
                rows.qdot_null[b] = rows.nullspace.masked(masked, blocked)
                qdot = qdot + rows.qdot_null[b]
            more = self.blocked(q, qdot)
            if not more.any():
                break
            blocked = blocked | more
        rows.qdot[b] = qdot
        rows.error[b] = xdot - jac @ qdot
        # the method's scale of this solve (servo's: a 6-joint arm less one joint has σ_6 = 0, and halts)
        if rows.resolved_scale is None:
            rows.resolved_scale = np.full(len(rows.qdot), np.nan)
        rows.resolved_scale[b] = float(solution.scale)


class PositionGuard:
    """The last stage: what still moves into a margin after the ramp stops now (shares the margin's edges)."""

    def __init__(self, margin: PositionMargin) -> None:
        self.margin = margin

    def apply_rows(self, rows: CycleRows) -> None:
        if not rows.margin_rows or rows.q is None:
            return
        moving_in = self.margin.blocked(rows.q, rows.qdot)  # (only in a row in a margin)
        if np.count_nonzero(moving_in):
            rows.qdot = np.where(moving_in, 0.0, rows.qdot)
            hit = np.logical_or.reduce(moving_in, -1)
            rows.raise_code(hit, StatusCode.JOINT_LIMIT, np.count_nonzero(hit))
