"""What the limit stages share within one cycle, for one command or a batch of them, and what a stage is.

The stages work on :class:`CycleRows`: B commands at once, one per row (``(B, n)``). ik_node's cycle is the
case B = 1 (:meth:`CycleRows.one` views its :class:`CycleState` as one row and :meth:`CycleRows.write` puts
the result back); the tuner's replay runs every candidate of a population through the same stages as the
rows of one batch. So each limit has one implementation, whatever the batch size.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from gdls_ik.control.status import StatusCode
from gdls_ik.resolvers import Resolver

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]
Codes = NDArray[np.int64]


class NullSpace(Protocol):
    """The secondary task's term (:class:`gdls_ik.control.secondary_task.NullSpaceTerm`), for a stage that re-solves."""

    def masked(self, jac: Array, blocked: NDArray[np.bool_]) -> Array:
        """N q̇₀ on ``jac`` with the ``blocked`` joints' columns zeroed, those joints' q̇₀ and result 0."""
        ...


@dataclass(slots=True)
class CycleState:
    """One cycle's command on its way through the stages.

    Attributes:
        qdot: the command (the solve's, then each stage's).
        code: the cycle's status so far (stages raise it with ``max``).
        previous: the last published command.
        dt: time since the last cycle (s), for the acceleration limit.
        q: the joint positions the command is for (None: no valid state).
        solved: the resolver ran this cycle (the command is not a stop).
        jac, xdot: J(q) and the base-frame twist of the solve (when solved), for a stage that solves again.
        error: ė_x = Ẋ − J q̇ of the command (when solved); a stage that changes q̇ before the speed limit
            recomputes it (the speed limit does not count: slowing down keeps the direction).
        scale: the speed limit's factor s ≤ 1.
        resolver: the resolver of the solve.
        sigma, damping: σ_i and λ_i of the solve (the last solved ones when this cycle did not solve).
        nullspace: the secondary task's term when it is on and the cycle solved (None: off), with
            ``qdot_task`` and ``qdot_null``, the two parts of ``qdot`` before the speed limit.
        resolved_scale: the method's own scale on q̇ (servo's) of a solve a stage ran again (None: the solve's
            stands), for the status.
    """

    qdot: Array
    code: StatusCode
    previous: Array
    dt: float
    q: Array | None = None
    solved: bool = False
    jac: Array | None = None
    xdot: Array | None = None
    error: Array | None = None
    scale: float = 1.0
    resolver: Resolver | None = None
    sigma: Array = field(default_factory=lambda: np.zeros(6))
    damping: Array = field(default_factory=lambda: np.zeros(6))
    nullspace: NullSpace | None = None
    qdot_task: Array | None = None
    qdot_null: Array | None = None
    resolved_scale: float | None = None


@dataclass(slots=True)
class CycleRows:
    """B commands on their way through the stages, one per row; the fields of :class:`CycleState`, stacked.

    Attributes:
        qdot: ``(B, n)`` the commands; ``previous``: ``(B, n)`` the last published ones.
        code: ``(B,)`` each row's status code so far (raised with ``max``).
        dt: time since the last cycle (s), one for all rows or ``(B,)``.
        in_margin: ``(B,)`` some joint of the row's q is within its position margin (only then can a position
            stage act; :meth:`gdls_ik.control.limits.PositionMargin.in_margin`).
        solved: ``(B,)`` the resolver ran for the row.
        q, jac, xdot, error: ``(B, n)``, ``(B, 6, n)``, ``(B, 6)``, ``(B, 6)`` (None: no row has them; only the
            position stages read them, so a batch in no margin needs none).
        scale: ``(B,)`` the speed limit's factor.
        resolver: row index → the resolver of that row's solve, for a stage that solves again.
        nullspace, qdot_task, qdot_null: the secondary task's term and the two parts of q̇ (B = 1 only).
        margin_rows, solved_rows: how many rows are in a margin, and solved (counted from the masks unless
            given): a stage that can act on no row returns at one integer test.
        resolved_scale: ``(B,)`` the method's scale of each row a stage solved again, NaN for the others (None:
            no row was).
    """

    qdot: Array
    code: Codes
    previous: Array
    dt: float | Array
    in_margin: Mask
    solved: Mask
    q: Array | None = None
    jac: Array | None = None
    xdot: Array | None = None
    error: Array | None = None
    scale: Array | None = None
    resolver: Callable[[int], Resolver] | None = None
    nullspace: NullSpace | None = None
    qdot_task: Array | None = None
    qdot_null: Array | None = None
    margin_rows: int = -1
    solved_rows: int = -1
    resolved_scale: Array | None = None

    def __post_init__(self) -> None:
        if self.scale is None:
            self.scale = unit_scales(len(self.qdot))
        if self.margin_rows < 0:
            self.margin_rows = int(np.count_nonzero(self.in_margin))
        if self.solved_rows < 0:
            self.solved_rows = int(np.count_nonzero(self.solved))

    @classmethod
    def one(cls, state: CycleState, in_margin: bool) -> CycleRows:
        """``state`` as one row (views of its arrays, and shared constants for the flags and the code: the
        stages replace arrays, never write into them). A row in no margin leaves out what only the position
        stages read."""
        if not in_margin:
            scale = _ONE if state.scale == 1.0 else np.array([state.scale])
            solved = state.solved
            return cls(
                state.qdot[None], _CODES[state.code], state.previous[None], state.dt, _FLAGS[False], _FLAGS[solved],
                None, None, None, None, scale, None, None, None, None, 0, int(solved),
            )  # fmt: skip
        resolver = state.resolver
        return cls(
            state.qdot[None],
            _CODES[state.code],
            state.previous[None],
            state.dt,
            _FLAGS[True],
            _FLAGS[state.solved],
            None if state.q is None else state.q[None],
            None if state.jac is None else state.jac[None],
            None if state.xdot is None else state.xdot[None],
            None if state.error is None else state.error[None],
            _ONE if state.scale == 1.0 else np.array([state.scale]),
            None if resolver is None else (lambda b: resolver),
            state.nullspace,
            None if state.qdot_task is None else state.qdot_task[None],
            None if state.qdot_null is None else state.qdot_null[None],
            1,
            int(state.solved),
        )

    def write(self, state: CycleState) -> None:
        """Row 0's results back into ``state``."""
        assert self.scale is not None
        state.qdot = self.qdot[0]
        code = self.code.item()
        if code != state.code:
            state.code = StatusCode(code)
        state.scale = self.scale.item()
        if self.error is not None:
            state.error = self.error[0]
        if self.qdot_task is not None and self.qdot_null is not None:
            state.qdot_task, state.qdot_null = self.qdot_task[0], self.qdot_null[0]
        if self.resolved_scale is not None and not np.isnan(self.resolved_scale[0]):
            state.resolved_scale = float(self.resolved_scale[0])

    def raise_code(self, rows: Mask | np.bool_, code: StatusCode, count: int | np.signedinteger[Any] = -1) -> None:
        """Raise the status of ``rows`` to at least ``code``; ``count``: how many rows ``rows`` has, if known."""
        if count == len(self.code):
            self.code = np.maximum(self.code, int(code))
        else:
            self.code = np.maximum(self.code, rows * int(code))  # the other rows' max(c, 0) = c: codes are ≥ 0


@functools.lru_cache(maxsize=8)
def unit_scales(count: int) -> Array:
    """``(count,)`` ones, read-only and shared: the scale of rows no speed limit acts on."""
    ones = np.ones(count)
    ones.flags.writeable = False
    return ones


#: One-row constants for :meth:`CycleRows.one` (read-only: a stage that wrote into them would fail loudly).
_FLAGS = {flag: np.array([flag]) for flag in (False, True)}
_CODES = {code: np.array([int(code)], dtype=np.int64) for code in StatusCode}
_ONE = unit_scales(1)
for _constant in (*_FLAGS.values(), *_CODES.values()):
    _constant.flags.writeable = False


class Stage(Protocol):
    """A stage of ik_node's cycle: changes ``state.qdot`` (and raises ``state.code``) in place."""

    def apply(self, state: CycleState) -> None: ...


class RowStage(Protocol):
    """A limit, on every row of a batch: replaces ``rows.qdot`` (and raises ``rows.code``)."""

    def apply_rows(self, rows: CycleRows) -> None: ...
