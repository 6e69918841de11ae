"""One factor s ≤ 1 that brings q̇ within |q̇_i| ≤ v_i and ‖q̇‖ ≤ Δ — in floating point, not only on paper.

    w = max(max_i |q̇_i|/v_i, ‖q̇‖/Δ),      s = min(1, 1/w)

(‖·‖ by ``np.hypot.reduce``: no overflow.) In exact arithmetic s·q̇ meets every bound; rounded, fl(q̇·s) comes
out an ulp over the one that set s for ~28 % of random vectors (~1.5 % over a v_i), and a norm summed in floating
point is itself off by up to n − 1 ulps (``math.hypot``, which the status reports, by less than one). So
:func:`settled` takes s down by twice that room, 2(n + 1)·2⁻⁵² relative, and checks the scaled rows: a row still
over a v_i, or with ‖s·q̇‖ above Δ·(1 − (n + 1)·2⁻⁵²), below which every way of taking the norm gives at most Δ,
is taken down again, by 2⁻⁵² and then twice that each round (rarely needed: one check is the usual cost). That
costs s ~2(n + 1) ulps (relative ~3e-15 for six joints), only on rows that were limited. It is the one
implementation of the bound: the node's speed limit (:class:`~gdls_ik.control.limits.speed.SpeedLimit`) and a
method rule's own ‖q̇‖ ≤ Δ (:attr:`~gdls_ik.resolvers.methods.method.RuleOutput.bound`, gdls_adaptive's
guarantee) both end with it. A NaN row compares false and is left as it is (the caller's finiteness check takes
it); an infinite one gets s = 0.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
#: Rounds of :func:`settled` at most: the step doubles each round from 2⁻⁵², so any excess of rounding is met
#: within ~log2 of it (a row at s = 0 is within every bound); one round is the rule after the first lowering.
_ROUNDS = 60


def worst(qdot: Array, delta: Array | float, velocity: Array | None = None) -> Array:
    """w ``(...)`` for q̇ ``(..., n)``: ‖q̇‖/Δ, or the larger of it and max_i |q̇_i|/v_i (v_i ``(n,)``, inf:
    unlimited; None: ‖q̇‖/Δ alone)."""
    norm = np.hypot.reduce(qdot, -1) / delta
    if velocity is None:
        return norm
    return np.maximum(np.maximum.reduce(np.abs(qdot) / velocity, -1), norm)


def settled(qdot: Array, scale: Array, delta: Array | float, velocity: Array | None = None) -> Array:
    """``scale`` ``(...)`` (s of each row of q̇ ``(..., n)``, about 1/w of a limited row) made exact: lowered
    where fl(q̇·s) is still over a v_i or within the norm's rounding of Δ, until it is not."""
    room = (qdot.shape[-1] + 1) * 2.0**-52
    scale = scale * (1.0 - 2.0 * room)  # twice the room at once: the first check passes as a rule (one pass)
    step = 2.0**-52
    for _ in range(_ROUNDS):
        scaled = qdot * scale[..., None]
        over = np.hypot.reduce(scaled, -1) / delta > 1.0 - room
        if velocity is not None:
            over |= np.any(np.abs(scaled) > velocity, axis=-1)
        if not over.any():
            break
        scale = np.where(over, scale * (1.0 - step), scale)
        step *= 2.0
    return scale


def bounded(qdot: Array, delta: Array | float, velocity: Array | None = None) -> Array:
    """s ``(...)`` for q̇ ``(..., n)``: min(1, 1/w), :func:`settled` on the rows it limits (w > 1)."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        over = worst(qdot, delta, velocity)
        scale = 1.0 / np.maximum(over, 1.0)
        limited = over > 1.0
        if not limited.any():
            return scale
        if scale.ndim == 0:
            return settled(qdot, scale, delta, velocity)
        rows_delta = np.broadcast_to(delta, limited.shape)[limited] if np.ndim(delta) else delta  # per row, or one
        scale[limited] = settled(qdot[limited], scale[limited], rows_delta, velocity)
        return scale
