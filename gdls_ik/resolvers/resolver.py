"""Solve ``J q̇ = Ẋ`` with any method: one configuration (the node's step) or a batch (tuner, study).

``Resolver`` holds a method and its validated parameters; ``solve`` is the one-call form. Both take ``rcond`` and
the parameters the method declares (its module's ``Parameters``, :class:`~gdls_ik.resolvers.methods.method.MethodParameters`:
names, defaults and domains from the schema), nothing else.

The singular values and left singular vectors of J (eq. 2) come from the eigen-decomposition of the 6×6
Gram matrix ``J Jᵀ = U Σ² Uᵀ``, in the kernel (:mod:`gdls_ik.native`: Eigen's ``SelfAdjointEigenSolver``).
With ``σ_i V_i = Jᵀ U_i``, eq. 7 and eq. 8 become

    h_i = 1 / (σ_i² + λ_i²),    q̇* = Jᵀ Σ_i h_i · U_i U_iᵀ Ẋ   (7),    ė_x = Ẋ − J q̇* = Σ_i λ_i² h_i · U_i U_iᵀ Ẋ   (8).

The price is resolution at an exact singularity: σ_i below ~1e-8·σ_1 come out as about that size rather
than 1e-16 (λ_i of every damped method is then the same to ~1e-12). A J with n < 6 columns has 6 − n
singular values that are exactly zero, and they are reported as such. Directions with
σ_i² + λ_i² ≤ (rcond·σ_1)² are dropped (h_i = 0): pinv's truncation, and the guard for an undamped
exact singularity in any method; ė_x then holds their whole component. So is an undamped direction whose
σ_i² is so small (subnormal, a J of ~1e-155) that U_iᵀẊ / σ_i² overflows: every admissible input gives a
finite answer.

The methods with a damping law (pinv, dls, cdls, mdls, gdls, nakamura) solve in the kernel, one configuration
or a batch (its halves in two threads when large, the GIL released), with one parameter set or one per row (the
tuner's population). sdls and the methods with a rule take σ and U from the kernel's decomposition and run
their rule on numpy.

A method with a *rule* instead of a damping law (``servo``, ``gdls_adaptive``: :class:`~gdls_ik.resolvers.methods.method.Rule`)
sees σ, U, b = UᵀẊ and J and returns the σ and λ to solve with and a scale on q̇; a rule that promises a bound
‖q̇‖ ≤ Δ (:attr:`RuleOutput.bound`) gets it enforced on the solved q̇ (q̇·min(1, Δ/‖q̇‖), in the reported scale):
the rounding of Jᵀu_i along a lost direction (~ε_mach·σ_1) can be as large as the term the rule models.
Stateless and stateful use:

- :meth:`Resolver.solve` is stateless: every call (and every batch row) stands alone. ``gdls_adaptive`` then
  uses ε = max(ε*, ε_min), no time filter.
- :meth:`Resolver.step` is a control loop's call, ``dt`` seconds after the previous one: a stateful method
  (``gdls_adaptive``'s filtered ε) carries one state per batch row from step to step (:meth:`Resolver.reset`
  forgets it; a batch of another size starts afresh). For every other method it is :meth:`solve`. The
  controller and the offline rollouts call it; the limit stages' re-solves call :meth:`solve`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gdls_ik.batching import concatenate, map_halves
from gdls_ik.exceptions import InvalidInputError, InvalidParameterError
from gdls_ik.native import LAWS, MAX_INPUT_SQUARED, SCOPES, decomposition, solve_batch
from gdls_ik.native import solve as kernel_solve
from gdls_ik.resolvers.methods import METHODS, sdls
from gdls_ik.resolvers.methods.method import Method, MethodParameters, RuleInput, checked_number
from gdls_ik.resolvers.solution import Solution
from gdls_ik.resolvers.speed_bound import settled, worst
from gdls_ik.schema import default_schema

Array = NDArray[np.float64]

TWIST_DIM = 6
#: The resolver's parameters (schema sections ``resolver`` and ``resolver_api``).
_SCHEMA = {**default_schema()["resolver"], **default_schema()["resolver_api"]}
CDLS_SCOPES: tuple[str, ...] = _SCHEMA["cdls_scope"].domain.choices or ()
#: Defaults of every method's parameters and rcond (the paper's G-DLS parameters for the IRB 2000, Buss & Kim's γ_max).
DEFAULTS: dict[str, Any] = {name: p.default for name, p in _SCHEMA.items() if name != "method"}
#: The kernel's damping-law arguments besides σ; a method that does not read one passes its default (unused).
_KERNEL_ARGUMENTS = ("lambda_max", "epsilon", "manipulability_threshold")
#: ‖J‖² + ‖Ẋ‖² above this is refused: every σ_i ≤ 1e30, so no damping law over- or underflows (schema comments).
MAX_INPUT_SQUARED = MAX_INPUT_SQUARED
#: A batch solve from this many rows on is split over two threads (gdls_ik.batching.map_halves): a row costs
#: ~2 µs, the hand-off to the pool ~40 µs.
MIN_SPLIT_SOLVE = 1024


def method_arguments(method: str, values: Mapping[str, Any]) -> dict[str, Any]:
    """The entries of ``values`` that ``method`` reads (``METHODS[method].parameters``), typed for
    :class:`Resolver` (numbers as float, cdls_scope as str); the rest are left out.

    Raises:
        InvalidParameterError: unknown method, or a numeric parameter that is not a number.
    """
    if method not in METHODS:
        raise InvalidParameterError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
    out: dict[str, Any] = {}
    numeric = METHODS[method].numeric
    for key in METHODS[method].parameters:
        if key in values:
            try:
                out[key] = float(values[key]) if key in numeric else str(values[key])
            except (TypeError, ValueError):
                raise InvalidParameterError(f"{key} must be a number, got {values[key]!r}") from None
    return out


class Resolver:
    """A method (``pinv``, ``dls``, ``cdls``, ``mdls``, ``gdls``, ``sdls``, ``nakamura``, ``servo``,
    ``gdls_adaptive``) with its parameters: ``rcond`` and those the method declares (``METHODS[method].parameters``;
    ``Resolver("gdls", lambda_max=0.09, epsilon=0.037)``), read back as attributes (``resolver.epsilon``).

    Numeric parameters may be arrays of shape ``(N,)`` for a batch solve, one set per configuration. Every
    value is checked against the schema (``gdls_ik/schema/parameters.yaml``, section ``resolver``). The
    parameters are read-only once built (:func:`solve` shares resolvers).

    Raises:
        InvalidParameterError: unknown method, a parameter the method does not take (the message lists those it
            does), a value outside its domain (``lambda_max`` outside [0, 1e6], ``epsilon`` outside [1e-12, 1e6], …).
    """

    __slots__ = (
        "_dt",
        "_law",
        "_law_batch",
        "_law_code",
        "_method",
        "_rcond",
        "_scalar",
        "_single",
        "_sizes",
        "_values",
        "state",
    )

    def __init__(self, method: str = "gdls", *, rcond: float = DEFAULTS["rcond"], **parameters: Any) -> None:
        if method not in METHODS:
            raise InvalidParameterError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
        self._method = METHODS[method]
        self._values: MethodParameters = self._method.values(parameters)
        rcond_value = checked_number("rcond", rcond)
        if not isinstance(rcond_value, float):
            raise InvalidParameterError(f"rcond must be one number, got {rcond!r}")
        self._rcond = rcond_value
        numeric = [getattr(self._values, p) for p in self._method.numeric]
        self._scalar = all(isinstance(v, float) for v in numeric)
        self._law = self._law_parameters(1)
        self._law_batch = self._law if self._scalar else self._law_parameters(2)  # (N, 1) against σ (N, 6)
        self._sizes = frozenset(int(np.size(v)) for v in numeric)
        #: A stateful method's state after the last :meth:`step` (one entry per batch row), None before.
        self.state: Array | None = None
        self._dt: float | None = None  # the current call's dt (None: a stateless solve)
        #: The kernel's damping-law code (None: sdls or a rule, solved on numpy from the kernel's decomposition).
        self._law_code: int | None = LAWS.get(method)
        # the single-configuration kernel call's parameters (None: not a damping law, or array-valued)
        self._single: tuple[int, float, float, float, float, int] | None = None
        if self._law_code is not None and self._scalar:
            lambda_max, epsilon, threshold = (float(self._kernel_argument(name)) for name in _KERNEL_ARGUMENTS)
            self._single = (self._law_code, lambda_max, epsilon, threshold, self._rcond, self._scope_code)

    def __getattr__(self, name: str) -> Any:
        """A parameter of the method by name (``resolver.epsilon``); AttributeError for one it does not read."""
        if name.startswith("_"):  # the slots themselves (before __init__ sets them, e.g. while unpickling)
            raise AttributeError(name)
        if name in self._method.parameters:
            return getattr(self._values, name)
        raise AttributeError(
            f"{self._method.name} has no parameter {name!r}; it takes {', '.join(self._method.parameters) or 'none'}"
        )

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickled as its method, rcond and parameters (rebuilt, so checked again), with its state."""
        return _rebuilt, (self._method.name, self._rcond, self._values.as_dict()), (None, {"state": self.state})

    @property
    def method(self) -> Method:
        """The method: its name, parameters and damping law."""
        return self._method

    @property
    def values(self) -> MethodParameters:
        """The method's checked parameters (its module's ``Parameters``, frozen)."""
        return self._values

    @property
    def rcond(self) -> float:
        """The truncation threshold."""
        return self._rcond

    @property
    def _scope_code(self) -> int:
        return SCOPES[str(self._kernel_argument("cdls_scope"))]

    def _kernel_argument(self, name: str) -> Any:
        return getattr(self._values, name, DEFAULTS[name])

    @classmethod
    def from_values(cls, method: str, values: Mapping[str, Any]) -> Resolver:
        """The resolver for ``method`` from a mapping that may hold more (a params file, a recording's parameters):
        only the parameters the method reads are taken.

        Raises:
            InvalidParameterError: unknown method or a value outside its domain.
        """
        return cls(method, **method_arguments(method, values))

    def _law_parameters(self, ndim: int) -> dict[str, Any]:
        """The damping law's parameters, the numeric ones shaped ``(N, 1)`` against a batch ``(N, m)`` of σ when
        array-valued (a choice is one value for every row)."""
        values = self._values.as_dict()
        if not self._scalar and ndim >= 2:
            values.update({k: np.reshape(values[k], (-1, 1)) for k in self._method.numeric})
        return values

    @property
    def name(self) -> str:
        return self.method.name

    @property
    def rows(self) -> int | None:
        """How many parameter sets an array-valued resolver holds; None for scalar parameters."""
        if self._scalar:
            return None
        return max(self._sizes)

    @property
    def kernel_law(self) -> bool:
        """True when the method is a damping law the kernel solves (not sdls, not a rule)."""
        return self._law_code is not None

    def parameters(self) -> dict[str, Any]:
        """The parameters this method reads, by name."""
        return self._values.as_dict()

    def reset(self) -> None:
        """Forget a stateful method's state: the next :meth:`step` starts afresh."""
        self.state = None

    def damping(self, sigma: Array) -> Array:
        """λ_i for singular values ``sigma`` (``(..., m)``, descending); zeros for sdls and for the methods
        with a rule (servo: none; gdls_adaptive: λ depends on the twist too)."""
        sigma = np.asarray(sigma, dtype=float)
        if self.method.damping is None:
            return np.zeros_like(sigma)
        return self.method.damping(sigma, self._law if self._scalar else self._law_parameters(sigma.ndim))

    def solve(self, jacobian: Array, xdot: Array) -> Solution:
        """Joint velocities for the twist ``xdot`` (``[v; ω]``, base frame) under ``jacobian``; stateless.

        ``jacobian (6, n), xdot (6,)`` → single; ``jacobian (N, 6, n), xdot (N, 6) or (6,)`` → batch.

        Raises:
            InvalidInputError: wrong shapes, or NaN/inf in the inputs.
        """
        single = self._single
        if single is not None:
            try:
                return Solution(*kernel_solve(jacobian, xdot, *single))
            except InvalidInputError:
                pass  # a batch, or refused: the checks below say which, with their message
        self._dt = None
        return self._checked_solve(jacobian, xdot)

    def step(self, jacobian: Array, xdot: Array, dt: float) -> Solution:
        """:meth:`solve` as one step of a loop, ``dt`` seconds (≥ 0; ``inf``: afresh) after the previous step:
        a stateful method continues from its :attr:`state` and stores the new one (module docstring).

        Raises:
            InvalidInputError: as :meth:`solve`, or a negative or NaN ``dt``.
        """
        if not self.method.stateful:
            return self.solve(jacobian, xdot)
        if not dt >= 0.0:  # also NaN
            raise InvalidInputError(f"dt must be >= 0, got {dt!r}")
        self._dt = float(dt)
        return self._checked_solve(jacobian, xdot)

    def _checked_solve(self, jacobian: Array, xdot: Array) -> Solution:
        jac = np.asarray(jacobian, dtype=float)
        twist = np.asarray(xdot, dtype=float)
        if jac.ndim == 2 and jac.shape[0] == TWIST_DIM and twist.shape == (TWIST_DIM,) and jac.shape[1] > 0:
            # One dot product catches NaN and inf (and magnitudes above ~1e150, overflowing to inf).
            if not np.vdot(jac, jac) + twist @ twist <= MAX_INPUT_SQUARED:  # also False for NaN and inf
                raise InvalidInputError("jacobian and xdot must be finite, with ‖J‖² + ‖Ẋ‖² ≤ 1e60")
            if not self._scalar:
                raise InvalidInputError("array-valued parameters need a batch of Jacobians (N, 6, n)")
            return self._solve_single(jac, twist)
        if jac.ndim == 3 and jac.shape[1] == TWIST_DIM and jac.shape[2] > 0 and twist.shape[-1:] == (TWIST_DIM,):
            count = jac.shape[0]
            if twist.ndim == 1:
                twist = np.broadcast_to(twist, (count, TWIST_DIM))
            if twist.shape != (count, TWIST_DIM):
                raise InvalidInputError(f"xdot must be (6,) or ({count}, 6) for {count} Jacobians, got {twist.shape}")
            if not self._scalar and not self._sizes <= {1, count}:
                raise InvalidInputError(f"array-valued parameters must have {count} entries")
            size = np.einsum("nij,nij->n", jac, jac) + np.einsum("ni,ni->n", twist, twist)
            if not np.all(size <= MAX_INPUT_SQUARED):  # also False for NaN and inf
                raise InvalidInputError("jacobian and xdot must be finite, with ‖J‖² + ‖Ẋ‖² ≤ 1e60 per configuration")
            return self._solve_batch(jac, twist)
        raise InvalidInputError(
            f"expected jacobian (6, n) with xdot (6,), or (N, 6, n) with (N, 6); got {jac.shape} and {twist.shape}"
        )

    def _solve_single(self, jac: Array, xdot: Array) -> Solution:
        if self._single is not None:
            return Solution(*kernel_solve(jac, xdot, *self._single))
        sigma, u = decomposition(jac)
        if self.method.rule is not None:
            return self._ruled(jac, xdot, sigma, u, self._law)
        return self._sdls(jac, xdot, sigma, u)

    def _sdls(self, jac: Array, xdot: Array, sigma: Array, u: Array) -> Solution:
        keep = sigma > self.rcond * sigma[..., :1]
        v = np.swapaxes(jac, -1, -2) @ u / np.where(keep, sigma, 1.0)[..., None, :]
        gamma = self._law["gamma_max"] if self._scalar or jac.ndim == 2 else self._law_batch["gamma_max"]
        qdot, lam = sdls.solve(jac, sigma, u, np.where(keep[..., None, :], v, 0.0), xdot, gamma, keep)
        scale = 1.0 if jac.ndim == 2 else np.ones(len(jac))
        return Solution(qdot, sigma, lam, xdot - np.einsum("...ij,...j->...i", jac, qdot), scale)

    def _ruled(self, jac: Array, xdot: Array, sigma: Array, u: Array, law: dict[str, Any]) -> Solution:
        """A method with a rule (module docstring): its σ, λ and scale, then eq. 7 with the rcond guard."""
        assert self.method.rule is not None
        b = np.einsum("...ki,...k->...i", u, xdot)
        dt = self._dt
        out = self.method.rule(RuleInput(jac, sigma, u, b, xdot), law, self.state, dt)
        if dt is not None:
            self.state = out.state
        sig, lam = out.sigma, out.damping
        d = sig * sig + lam * lam
        keep = d > self.rcond * self.rcond * (sigma[..., :1] * sigma[..., :1])
        h = np.divide(1.0, d, out=np.zeros_like(d), where=keep)
        scale = np.asarray(out.scale, dtype=float)
        qdot = np.einsum("...kj,...k->...j", jac, np.einsum("...ki,...i->...k", u, h * b))
        if out.bound is not None:  # the rule's ‖q̇‖ ≤ Δ, by construction (module docstring), exact when rounded
            scale = np.broadcast_to(scale, qdot.shape[:-1]).astype(float)
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                over = worst(qdot * scale[..., None], out.bound)
                limited = over > 1.0  # NaN: not limited, its s stays the rule's
                if limited.any():
                    scale = np.where(limited, settled(qdot, scale / np.fmax(over, 1.0), out.bound), scale)
        if scale.ndim:
            qdot = qdot * scale[..., None]
        elif scale != 1.0:
            qdot = qdot * float(scale)
        error = xdot - np.einsum("...ij,...j->...i", jac, qdot)
        if jac.ndim == 2:
            return Solution(qdot, sig, lam, error, float(scale))
        return Solution(qdot, sig, lam, error, np.broadcast_to(scale, (len(jac),)).copy())

    def _solve_batch(self, jac: Array, xdot: Array) -> Solution:
        count = len(jac)
        if self._law_code is None:
            sigma, u = decomposition(jac)
            if self.method.rule is not None:
                return self._ruled(jac, xdot, sigma, u, self._law_batch)
            return self._sdls(jac, xdot, sigma, u)
        rows = [np.broadcast_to(self._kernel_argument(name), (count,)) for name in _KERNEL_ARGUMENTS]
        law, rcond, scope = self._law_code, self._rcond, self._scope_code

        def part(j: Array, x: Array, lam: Array, eps: Array, w0: Array) -> Solution:
            return Solution(*solve_batch(j, x, law, lam, eps, w0, rcond, scope), np.ones(len(j)))

        return concatenate(map_halves(part, jac, xdot, *rows, min_split=MIN_SPLIT_SOLVE))


def _rebuilt(method: str, rcond: float, values: dict[str, Any]) -> Resolver:
    return Resolver(method, rcond=rcond, **values)


#: Validated resolvers of :func:`solve`, by (method, the keywords' (name, value) pairs in call order, their types):
#: 1, 1.0, True and np.float64(1.0) are separate keys (they all build λ = 1.0 today, but a key never stands for
#: another type). At most :data:`CACHED` entries (then it starts afresh); a refused value is never stored.
_RESOLVERS: dict[tuple[str, tuple[tuple[str, Any], ...], tuple[type, ...]], Resolver] = {}
CACHED = 64


def solve(jacobian: Array, xdot: Array, method: str = "gdls", **parameters: Any) -> Solution:
    """One-call form of ``Resolver(method, **parameters).solve(jacobian, xdot)``: the same keywords as
    :class:`Resolver` (``rcond`` and the method's parameters, ``gdls_adaptive``'s ``max_joint_velocity`` among them).

    Example::

        sol = solve(J, xdot, method="gdls", lambda_max=0.09, epsilon=0.037)
        sol.qdot, sol.sigma, sol.damping, sol.cartesian_error

    The validated resolver is cached by its parameters (64 sets), so a call costs about a prebuilt
    ``Resolver.solve``. Array-valued parameters, and a zero (−0.0 equals 0.0 and hashes alike, yet is another
    parameter), build a resolver per call.

    Raises:
        InvalidParameterError, InvalidInputError: as :class:`Resolver` (a parameter the method does not take
            among them) and :meth:`Resolver.solve`.
    """
    try:
        values = parameters.values()
        if 0 in values:  # ±0.0 are equal and hash alike, yet are other parameters (an array's comparison raises)
            raise TypeError
        key = (method, tuple(parameters.items()), tuple(map(type, values)))
        resolver = _RESOLVERS.get(key)  # an array is unhashable: TypeError
        if resolver is None:
            resolver = Resolver(method, **parameters)
            if len(_RESOLVERS) >= CACHED:
                _RESOLVERS.clear()
            _RESOLVERS[key] = resolver
    except (TypeError, ValueError):  # a zero, an array; or refused (and refused again below, with its reason)
        resolver = Resolver(method, **parameters)
    return resolver.solve(jacobian, xdot)
