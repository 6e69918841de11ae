"""Speed limit: q̇ is scaled by one factor s ≤ 1 so that every |q̇_i| ≤ v_i and ‖q̇‖ ≤ Δ.

    s = min(1, min_i v_i/|q̇_i|, Δ/‖q̇‖)

One factor for all joints keeps the direction of q̇, so the tool keeps its direction of motion and only slows
down (J·(s q̇) = s·J q̇). v_i = inf and Δ = inf mean no bound.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from gdls_ik.control.limits.state import CycleState
from gdls_ik.control.status import StatusCode

Array = NDArray[np.float64]


class SpeedLimit:
    """Per-joint speed limits ``velocity`` (inf: none) and Δ = ``max_joint_velocity`` on ‖q̇‖."""

    def __init__(self, velocity: Array, max_joint_velocity: float = math.inf) -> None:
        self.velocity = np.asarray(velocity, dtype=float)
        self.max_joint_velocity = float(max_joint_velocity)
        # 0 where unlimited; a list: on six floats, Python arithmetic costs half the numpy calls it replaces
        self._inverse_velocity = (1.0 / self.velocity).tolist()

    @property
    def inverse_velocity(self) -> list[float]:
        """1/v_i per joint, 0 where unlimited (what :meth:`scale` multiplies |q̇_i| by)."""
        return list(self._inverse_velocity)

    def scale(self, qdot: Array) -> float:
        """Largest s ≤ 1 with |s·q̇_i| ≤ v_i for every joint and ‖s·q̇‖ ≤ Δ."""
        values = qdot.tolist()
        per_joint = max([abs(v) * w for v, w in zip(values, self._inverse_velocity, strict=True)])
        worst = max(per_joint, math.hypot(*values) / self.max_joint_velocity)
        return 1.0 / worst if worst > 1.0 else 1.0

    def apply(self, state: CycleState) -> None:
        if not state.solved:
            return
        scale = self.scale(state.qdot)
        state.scale = scale
        if scale < 1.0:
            state.qdot = state.qdot * scale
            state.code = max(state.code, StatusCode.VELOCITY_LIMITED)
