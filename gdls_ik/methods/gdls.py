"""G-DLS: a Gaussian damping factor for each singular value (the paper's method, eq. 9).

    λ_i = λ_max · exp(−(σ_i/ε)²)                                        (9)
    q̇* = Σ_i σ_i / (σ_i² + λ_i²) · V_i U_iᵀ Ẋ                           (7)
    ė_x = Σ_i λ_i² / (σ_i² + λ_i²) · U_i U_iᵀ Ẋ                         (8)

Only the ill-conditioned directions (σ_i ≲ ε) are damped, and λ_i is smooth in σ_i, so q̇* is continuous.
Near a singularity ‖q̇*‖ ≤ ‖Ẋ‖ / (2 λ_max) (the per-direction gain σ/(σ²+λ²) peaks at 1/(2λ)).
"""

from __future__ import annotations

import numpy as np

from gdls_ik.methods.method import Array, Method


def damping(sigma: Array, lambda_max: Array, epsilon: Array, scope: str = "smallest") -> Array:
    """λ_i = λ_max·exp(−(σ_i/ε)²), eq. 9."""
    return lambda_max * np.exp(np.square(sigma) * (-1.0 / (epsilon * epsilon)))


METHOD = Method("gdls", ("lambda_max", "epsilon"), damping, "paper eq. 9 (Gaussian lambda per singular value)")
