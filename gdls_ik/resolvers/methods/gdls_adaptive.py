"""Speed-adaptive G-DLS: ε (and λ_max = a·ε) chosen every cycle from the twist, so that ‖q̇*‖ ≤ Δ by construction.

G-DLS (eq. 9) with a fixed ratio a = λ_max/ε (``adaptive_ratio``). With b = UᵀẊ and x = σ/ε:

    λ_i = a ε exp(−(σ_i/ε)²),   g_i = σ_i/(σ_i² + λ_i²),   ‖q̇*‖² = Σ_i g_i² b_i²              (eq. 7, 12)

**Monotone in ε.** ∂λ_i/∂ε at fixed a and σ_i is a·e^{−x²}(1 + 2x²) > 0, so every λ_i grows with ε, every
gain g_i shrinks and ‖q̇*‖ is non-increasing in ε (every error factor λ_i²/(σ_i² + λ_i²) of eq. 8 grows: rising
ε only adds damping). Hence there is one smallest ε meeting Δ,

    ε*(J, Ẋ) = min{ε ≥ ε_min : Σ_i g_i(ε)² b_i² ≤ Δ²},

the least damped member of the family that meets Δ, a 1-D root. It is bracketed by ε_N = k(a)·‖Ẋ‖/Δ, where
k(a) = max_x x/(x² + a² e^{−2x²}) is the peak of the gain in units of 1/ε (g_i ≤ k(a)/ε for every σ_i, so
‖q̇*‖ ≤ k‖b‖/ε): k(0.53) = 1.209, the shape the static tuner finds (docs/tuning.md: ε ≈ 1.22·σ_Δ, λ_max/ε ≈ 0.53
is exactly "peak gain times the lost component = Δ").

**The law** (``adaptive_tau`` τ, ``adaptive_epsilon_min`` ε_min, Δ = ``max_joint_velocity``): per step, dt after
the previous one,

    ε(t) = max(ε*(t), ε(t − dt)·e^{−dt/τ}, ε_min),      λ_max(t) = a·ε(t)

ε rises at once and falls with time constant τ (τ = 0 or a stateless solve: ε = max(ε*, ε_min)).

**Guarantee.** For any J (6×n, any n and rank, exact singularities and padded zero σ included), any Ẋ, a > 0,
Δ > 0 and ε_min > 0: every step's ε is ≥ ε*, so by monotonicity ‖q̇*‖ ≤ Δ, whatever τ and dt. In floating
point it holds because σ_i is taken as c_i = ‖Jᵀu_i‖, the very factor the solve q̇ = Σ_i Jᵀu_i b_i/(c_i² + λ_i²)
multiplies by (√eig(JJᵀ) is good only to ~1e-8·σ_1 near a singularity, and broke the bound by 2e-4), and the
root aims at (1 − 1e-6)·Δ; the cross terms (Jᵀu_i)·(Jᵀu_j) ≈ 1e-16·σ_1² are far below that margin — except along
a direction an exactly singular J has lost, where Jᵀu_i is itself rounding (~ε_mach·σ_1) and a twist along it
(‖Ẋ‖ = 1e6, Δ = 1e-3) broke the bound by 29 %: the rule returns Δ as its :attr:`RuleOutput.bound`, and the
resolver scales q̇ by min(1, Δ/‖q̇‖) (reported in the scale; :mod:`~gdls_ik.resolvers.speed_bound`, which
also takes that factor down an ulp or so where the rounded product would still exceed Δ), so ‖q̇*‖ ≤ Δ holds by
construction, to the last bit.

``adaptive_epsilon_min``: 1e-3 (default) gives the pure law — the least damping that meets Δ, every cycle;
the tuned ε (with ``adaptive_ratio`` = the tuned λ_max/ε) gives the *hybrid*: the tuned G-DLS wherever it meets
Δ, ε raised instead of clipping where it would not. What the law cannot see (docs/study.md, speed sweep): over a
near-singular crossing the least damping per cycle is not the least error over the crossing (it spends all of
Δ on a wrist flip the fixed Gaussian avoids), and far from any singularity a too-fast twist is better slowed
(the node's clip) than damped.

Cost: one evaluation of Σ g_i² b_i² (λ_i from the kernel's gdls law, :func:`~gdls_ik.resolvers.methods.method.gaussian`)
when the decayed ε already meets Δ — most cycles — else a safeguarded Newton iteration in ln ε (2–5
evaluations, warm: bracketed by the decayed ε), vectorised over the rows that need it (one configuration is a
batch of one: :func:`adapted_epsilon` is the one implementation of the root, for the node and the batches alike).
The iteration is ours because scipy's root finders do not do this one: ``newton`` on arrays keeps no bracket
(it can leave the feasible side, which the guarantee needs), ``brentq`` takes one row at a time.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy.optimize import minimize_scalar

from gdls_ik.resolvers.methods.method import Array, Method, MethodParameters, Number, RuleInput, RuleOutput, gaussian

#: The root aims at TARGET·Δ: room for the rounding of the solve (cross terms ~1e-16·σ_1²).
TARGET = 1.0 - 1e-6
#: Newton stops once ‖q̇*‖ is within this (relative, in ‖q̇*‖²'s log) below the target: ε is then ε* to ~1e-7.
_CLOSE = 2e-7
_ITERATIONS = 60


class Parameters(MethodParameters):
    """The ratio a = λ_max/ε, ε's time constant and floor, and Δ."""

    adaptive_ratio: Number
    adaptive_tau: Number
    adaptive_epsilon_min: Number
    max_joint_velocity: Number


@functools.lru_cache(maxsize=256)
def peak_gain(ratio: float) -> float:
    """k(a) = max_{x>0} x/(x² + a² e^{−2x²}), slightly rounded up (relative 1e-9), so that g ≤ k/ε is safe."""
    a = float(ratio)

    def gain(x: float) -> float:
        return x / (x * x + a * a * math.exp(-2.0 * x * x))

    xs = np.geomspace(1e-4 * min(a, 1.0), 10.0 + math.sqrt(math.log1p(a)), 4001)
    values = xs / (xs * xs + a * a * np.exp(-2.0 * xs * xs))
    i = int(np.argmax(values))
    lo, hi = float(xs[max(i - 1, 0)]), float(xs[min(i + 1, len(xs) - 1)])
    peak = minimize_scalar(lambda x: -gain(x), bounds=(lo, hi), method="bounded", options={"xatol": 1e-12 * hi})
    return max(-float(peak.fun), float(values[i])) * (1.0 + 1e-9)


def speed_squared(epsilon: Array | float, sigma: Array, weights: Array, ratio: Array | float) -> tuple[Array, Array]:
    """Σ g_i² b_i² and its derivative in ln ε, for ε ``(..., 1)``, σ and b² ``(..., m)`` (batched); λ_i from the
    kernel's gdls law (eq. 9) at λ_max = a·ε."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return _speed_squared(epsilon, sigma, weights, ratio)


def _speed_squared(epsilon: Array | float, sigma: Array, weights: Array, ratio: Array | float) -> tuple[Array, Array]:
    """:func:`speed_squared` under the caller's ``np.errstate`` (0/0 where σ = λ = 0 is taken out by the where)."""
    x = sigma / epsilon
    x2 = x * x
    lam = gaussian(sigma, ratio * epsilon, epsilon)
    lam2 = lam * lam
    den = sigma * sigma + lam2
    positive = den > 0.0
    term = np.where(positive, sigma * sigma * weights / (den * den), 0.0)
    slope = np.where(positive, -4.0 * term * lam2 * (1.0 + 2.0 * x2) / den, 0.0)
    return term.sum(axis=-1), slope.sum(axis=-1)


def adapted_epsilon(sigma: Array, weights: Array, ratio: Array | float, limit: Array | float, lower: Array) -> Array:
    """ε = max(ε*, ``lower``) per row: σ (c_i) and b² ``(N, m)``; ratio a and ``limit`` = TARGET·Δ ``(N, 1)``
    or scalars; ``lower`` ``(N,)`` the decayed ε or ε_min. One configuration is a batch of one (each row
    iterates on its own: a row gives the same ε alone or in any batch). The returned ε meets the limit (the
    feasible end of each row's bracket)."""
    # a parameter given once stays a number (numpy's arithmetic on it is the same per row, and cheaper)
    count = len(sigma)  # an array parameter has a value per row, or one (size 1) for all
    ratio_rows: Array | float = np.broadcast_to(np.reshape(ratio, (-1, 1)), (count, 1)) if np.ndim(ratio) else float(ratio)
    limits: Array | float = np.broadcast_to(np.reshape(limit, (-1,)), (count,)) if np.ndim(limit) else float(limit)
    target = np.square(limits)
    total, slope = speed_squared(lower[:, None], sigma, weights, ratio_rows)
    epsilon = lower.copy()
    rows = np.flatnonzero(~(total <= target))
    if not len(rows):
        return epsilon
    s, w = sigma[rows], weights[rows]
    if isinstance(ratio_rows, float):
        a: Array | float = ratio_rows
        k = np.full(len(rows), peak_gain(ratio_rows))
    else:
        a = ratio_rows[rows]
        k = np.array([peak_gain(float(v)) for v in a[:, 0]])
    goal = target[rows] if np.ndim(target) else target
    t_lo = t = np.log(lower[rows])
    t_hi = np.log(np.maximum(k * np.sqrt(w.sum(axis=-1)) / np.sqrt(goal) * (1.0 + 1e-9), lower[rows]))
    total, slope = total[rows], slope[rows]
    log_goal = np.log(goal)
    active = np.ones(len(rows), dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # once: ~1 µs a context per step
        for _ in range(_ITERATIONS):
            phi = np.log(total) - log_goal
            feasible = phi <= 0.0
            t_hi = np.where(active & feasible, t, t_hi)
            t_lo = np.where(active & ~feasible, t, t_lo)
            active &= ~(feasible & (phi > -_CLOSE)) & (t_hi - t_lo >= 1e-12)
            if not active.any():
                break
            step = np.where((slope < 0.0) & np.isfinite(phi), -phi * total / slope * (1.0 + 1e-3), 0.0)
            t_new = t + step
            t_new = np.where((t_lo < t_new) & (t_new < t_hi), t_new, 0.5 * (t_lo + t_hi))
            t = np.where(active, t_new, t)
            total, slope = _speed_squared(np.exp(t)[:, None], s, w, a)
    epsilon[rows] = np.exp(t_hi)
    return epsilon


def rule(inputs: RuleInput, p: Mapping[str, Any], state: Array | None, dt: float | None) -> RuleOutput:
    """ε from the law (module docstring), then the G-DLS λ_i at c_i = ‖Jᵀu_i‖."""
    jtu = np.einsum("...kj,...ki->...ij", inputs.jacobian, inputs.u)  # row i: (Jᵀu_i)ᵀ
    sigma = np.sqrt(np.einsum("...ij,...ij->...i", jtu, jtu))
    weights = inputs.components * inputs.components
    ratio, tau, floor = p["adaptive_ratio"], p["adaptive_tau"], p["adaptive_epsilon_min"]
    limit = TARGET * p["max_joint_velocity"]
    single = sigma.ndim == 1
    rows = 1 if single else len(sigma)
    lower = np.broadcast_to(np.reshape(floor, (-1,)) if np.ndim(floor) else floor, (rows,)).astype(float)
    if dt is not None and state is not None and np.shape(state) == (rows,):
        tau_rows = np.reshape(tau, (-1,)) if np.ndim(tau) else tau
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            decay = np.where(np.asarray(tau_rows) > 0.0, np.exp(-dt / np.asarray(tau_rows, dtype=float)), 0.0)
        lower = np.maximum(lower, state * decay)
    bound = p["max_joint_velocity"]
    if single:
        epsilon = adapted_epsilon(sigma[None], weights[None], float(ratio), float(limit), lower)
        lam = gaussian(sigma, float(ratio) * epsilon[0], epsilon[0])
        bound = float(bound)
    else:
        epsilon = adapted_epsilon(sigma, weights, ratio, limit, lower)
        lam = gaussian(sigma, np.reshape(ratio, (-1,)) * epsilon, epsilon)
        bound = np.reshape(bound, (-1,)) if np.ndim(bound) else bound
    return RuleOutput(sigma, lam, 1.0, epsilon, bound)


_DEFAULTS = Parameters.defaults()


def _level(p: Mapping[str, Any]) -> float:
    """λ_max at the floor, a·ε_min: the smallest λ_max the law ever uses (its "damped" threshold); a parameter
    missing from ``p`` takes its default."""
    return float(p.get("adaptive_ratio", _DEFAULTS.adaptive_ratio)) * float(
        p.get("adaptive_epsilon_min", _DEFAULTS.adaptive_epsilon_min)
    )


METHOD = Method(
    "gdls_adaptive",
    Parameters,
    None,
    "G-DLS (paper eq. 9) with epsilon chosen per cycle so that ||qdot|| <= max_joint_velocity",
    linear=False,
    rule=rule,
    stateful=True,
    searched=("adaptive_ratio",),
    damping_level=_level,
)
