"""Speed limit: q̇ is scaled by one factor s ≤ 1 so that every |q̇_i| ≤ v_i and ‖q̇‖ ≤ Δ.

    s = min(1, min_i v_i/|q̇_i|, Δ/‖q̇‖)

One factor for all joints keeps the direction of q̇, so the tool keeps its direction of motion and only slows
down (J·(s q̇) = s·J q̇). v_i = inf and Δ = inf mean no bound. A batch ``(B, n)``, one command a row. s is
:mod:`gdls_ik.resolvers.speed_bound`'s: lowered by an ulp or so where fl(s·q̇) would still come out over.

Most cycles are far from every bound, and on a handful of floats each numpy call costs more than its arithmetic.
So one sum over the whole batch decides first whether any row can be limited: with w = max(max_i |q̇_i|/v_i,
‖q̇‖/Δ) the worst ratio of a row,

    w² ≤ ‖q̇‖²·max(max_i 1/v_i², 1/Δ²) ≤ c·Σ_rows ‖q̇‖²,   c = max(max_i 1/v_i, 1/Δ)²,

and when that is below 1 − 10⁻⁶ (far more than its rounding) every s is exactly 1. Otherwise — and for NaN,
inf or overflow, which fail the comparison — s is computed row by row as written above. (With Δ below every
v_i, as usual, c = 1/Δ² and the test is tight: only a command within 10⁻⁶ of Δ goes the long way.)
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from gdls_ik.control.limits.state import CycleRows, unit_scales
from gdls_ik.control.status import StatusCode
from gdls_ik.resolvers.speed_bound import bounded, settled, worst

Array = NDArray[np.float64]

ONE = np.array(1.0)  # 0-d, read-only: numpy takes it faster than a Python float
ONE.flags.writeable = False

#: Below this the batch's bound proves s = 1 for every row (the bound's rounding is ~n·B·2⁻⁵³).
WITHIN_BOUNDS = 1.0 - 1e-6


class SpeedLimit:
    """Per-joint speed limits ``velocity`` (inf: none) and Δ = ``max_joint_velocity`` on ‖q̇‖."""

    def __init__(self, velocity: Array, max_joint_velocity: float = math.inf) -> None:
        self.velocity = np.asarray(velocity, dtype=float)
        self.max_joint_velocity = float(max_joint_velocity)
        # A robot's v_i are at least robot.MIN_VELOCITY (1e-6, any model) and Δ at least 1e-9; the square is
        # numpy's all the same (inf past the float range, not Python's OverflowError), which only sends every
        # batch the long way, for any v_i a caller passes (1/v_i itself overflows only below ~1e-308).
        with np.errstate(divide="ignore", over="ignore"):
            inverse = 1.0 / self.velocity  # 0 where unlimited
            worst_inverse = np.maximum(inverse.max(initial=0.0), np.reciprocal(np.float64(self.max_joint_velocity)))
            self._bound = float(np.square(worst_inverse))
        self._delta = np.array(self.max_joint_velocity)  # 0-d: numpy takes it faster than a Python float
        # Δ below every v_i (with room for fl(1/v_i)'s rounding): ‖q̇‖/Δ ≥ max_i |q̇_i|/v_i holds in floating
        # point too (hypot ≥ max_i |q̇_i|, rounding is monotone), so w is ‖q̇‖/Δ and the per-joint ratios are not
        # computed — unless q̇ holds a NaN, which they would carry into w where hypot(NaN, inf) = inf does not.
        self._norm_decides = bool(inverse.max(initial=0.0) * self.max_joint_velocity <= 1.0 - 1e-9)

    def scales(self, qdot: Array) -> Array:
        """``(B,)`` the largest s ≤ 1 with |s·q̇_i| ≤ v_i for every joint and ‖s·q̇‖ ≤ Δ, for q̇ ``(B, n)``
        (:func:`~gdls_ik.resolvers.speed_bound.bounded`: exact in floating point)."""
        return bounded(qdot, self._delta, self.velocity)

    def scale(self, qdot: Array) -> float:
        """:meth:`scales` of one command ``(n,)``."""
        return float(self.scales(qdot[None])[0])

    def within_bounds(self, qdot: Array) -> bool:
        """Whether s = 1 on every row of ``qdot`` ``(B, n)`` for certain, from one sum (module docstring);
        False says nothing."""
        return self._bounded(float(np.vdot(qdot, qdot)))  # (a dot product overflows to inf silently)

    def _bounded(self, squares: float) -> bool:
        """:meth:`within_bounds` from Σ_rows ‖q̇‖² (NaN when q̇ holds one)."""
        return squares * self._bound < WITHIN_BOUNDS

    def apply_rows(self, rows: CycleRows) -> None:
        """Scale the solved rows (a stop is not scaled: it is zero, or ramps from a command that was)."""
        count = len(rows.qdot)
        if not rows.solved_rows:
            rows.scale = unit_scales(count)
            return
        squares = float(np.vdot(rows.qdot, rows.qdot))
        if self._bounded(squares):
            rows.scale = unit_scales(count)
            return
        # ‖q̇‖/Δ alone where it decides (Δ below every v_i, q̇ without NaN: inf/inf is NaN, so checked too)
        velocity = None if self._norm_decides and math.isfinite(squares) else self.velocity
        over = worst(rows.qdot, self._delta, velocity)
        limited = over > ONE  # ⇔ s = 1/max(over, 1) < 1 (NaN: neither)
        if rows.solved_rows < count:
            limited &= rows.solved
        scaled = np.count_nonzero(limited)
        if scaled == count:
            rows.scale = scale = settled(rows.qdot, ONE / over, self._delta, velocity)
        else:
            scale = ONE / np.maximum(over, ONE)
            if rows.solved_rows < count:
                scale = np.where(rows.solved, scale, ONE)
            if scaled:  # exact on the limited rows (a stop row is not scaled, even an ulp)
                scale[limited] = settled(rows.qdot[limited], scale[limited], self._delta, velocity)
            rows.scale = scale
            if scaled:  # only the limited rows: a NaN row's s is NaN, and is not applied alone either
                scale = np.where(limited, scale, ONE)
        if scaled:
            rows.qdot = rows.qdot * scale[:, None]
            rows.raise_code(limited, StatusCode.VELOCITY_LIMITED, scaled)
