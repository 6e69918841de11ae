"""Chiaverini's variable damping (C-DLS; Chiaverini, Siciliano & Egeland 1994, the paper's [5]).

The damping is a piecewise function of the smallest singular value σ_min:

    λ² = (1 − (σ_min/ε)²) · λ_max²   if σ_min < ε,      λ² = 0   otherwise.

Variant (``cdls_scope``): ``"smallest"`` (default) damps only the direction of σ_min — Chiaverini's
*numerical filtering* — so λ_i = 0 for the others; ``"all"`` applies the same λ to every direction.
λ is continuous in σ_min, but its slope jumps at σ_min = ε (from 0 to −∞: λ ∝ √(ε − σ_min) just below ε),
the piecewise corner the paper contrasts with its Gaussian.
"""

from __future__ import annotations

import numpy as np

from gdls_ik.methods.method import Array, Method


def damping(sigma: Array, lambda_max: Array, epsilon: Array, smallest_only: bool = True) -> Array:
    """λ of the smallest singular value from the piecewise law, on the last direction or on all."""
    smallest = sigma[..., -1:]
    ratio = smallest / epsilon
    lam = lambda_max * np.sqrt(np.clip(1.0 - ratio * ratio, 0.0, None))
    if not smallest_only:
        return np.broadcast_to(lam, sigma.shape).astype(float)
    out = np.zeros(np.broadcast_shapes(sigma.shape, lam.shape))
    out[..., -1:] = lam
    return out


METHOD = Method(
    "cdls",
    ("lambda_max", "epsilon", "cdls_scope"),
    damping,
    "Chiaverini, Siciliano, Egeland 1994 (IEEE TCST 2(2)); piecewise lambda of sigma_min",
)
