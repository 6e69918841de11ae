"""Scalar metrics of a tracked motion, shared by the study (offline rollouts) and the review (recordings).

All inputs are per-step arrays with time on axis 0; extra leading batch axes after it are kept.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Metrics:
    """What the study tables report, per run.

    Attributes:
        peak_qdot_norm: max ‖q̇‖ (rad/s).
        time_above_limit: time with ‖q̇‖ > Δ (s).
        integral_cartesian_error: ∫‖ė_x‖ dt.
        peak_cartesian_error: max ‖ė_x‖.
        max_position_error_mm, final_position_error_mm: ‖p_d − p‖ (mm).
        max_orientation_error, final_orientation_error: ‖log(R_d Rᵀ)‖ (rad).
        peak_joint_acceleration: max_k ‖q̇_{k+1} − q̇_k‖_∞ / dt (rad/s²), the smoothness measure.
        time_damped: time with max_i λ_i > 1e-3·λ_max, or with any λ_i > 1e-6 when λ_max is not given (s).
    """

    peak_qdot_norm: float
    time_above_limit: float
    integral_cartesian_error: float
    peak_cartesian_error: float
    max_position_error_mm: float
    final_position_error_mm: float
    max_orientation_error: float
    final_orientation_error: float
    peak_joint_acceleration: float
    time_damped: float

    def as_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in asdict(self).items()}


def compute_metrics(
    dt: Array | float,
    qdot: Array,
    cartesian_error: Array,
    position_error: Array,
    orientation_error: Array,
    damping: Array,
    max_joint_velocity: float,
    lambda_max: float | None = None,
) -> Metrics:
    """Metrics of one run: ``qdot (K, n)``, ``cartesian_error (K, 6)``, errors ``(K', 3)``, ``damping (K, 6)``.

    ``dt`` is the step length, a scalar or ``(K,)`` (recordings have uneven steps).
    """
    steps = np.broadcast_to(np.asarray(dt, dtype=float), (len(qdot),))
    speed = np.linalg.norm(qdot, axis=-1)
    error_norm = np.linalg.norm(cartesian_error, axis=-1)
    position = np.linalg.norm(position_error, axis=-1) * 1000.0
    rotation = np.linalg.norm(orientation_error, axis=-1)
    if len(qdot) > 1:
        jumps = np.max(np.abs(np.diff(qdot, axis=0)), axis=-1) / np.maximum(steps[1:], 1e-9)
        acceleration = float(jumps.max())
    else:
        acceleration = 0.0
    threshold = 1e-3 * lambda_max if lambda_max else 1e-6
    damped = np.max(damping, axis=-1) > threshold
    return Metrics(
        peak_qdot_norm=float(speed.max(initial=0.0)),
        time_above_limit=float(steps[speed > max_joint_velocity].sum()),
        integral_cartesian_error=float((error_norm * steps).sum()),
        peak_cartesian_error=float(error_norm.max(initial=0.0)),
        max_position_error_mm=float(position.max(initial=0.0)),
        final_position_error_mm=float(position[-1]) if len(position) else 0.0,
        max_orientation_error=float(rotation.max(initial=0.0)),
        final_orientation_error=float(rotation[-1]) if len(rotation) else 0.0,
        peak_joint_acceleration=acceleration,
        time_damped=float(steps[damped].sum()),
    )
