"""q̇ = M·Ẋ at a fixed J: the linear methods' solve as one matrix product once J stops changing.

For a damping law of σ alone (eq. 9) λ_i depends on σ_i only, so at a fixed J the solve is linear in Ẋ:
q̇* = M Ẋ with M = J⁺_λ = Jᵀ Σ_i U_i U_iᵀ/(σ_i² + λ_i²) (eq. 7). A node gets twists faster than joint states:
on one J it solves the first twists fully (their σ, λ are J's) and, from the ``build_after``-th, builds M from
six solves (one per unit twist) and answers the next twists with one product. σ and λ do not change with Ẋ,
so the last full solve's are the cycle's. A method declares whether it is linear (:attr:`Method.linear`):
sdls (clamps), servo (a scale that depends on Ẋ) and gdls_adaptive (λ from Ẋ) are not, and always solve fully
— through :meth:`Resolver.step` when the caller passes ``dt``, so that a stateful method keeps its state.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from gdls_ik.resolvers.resolver import TWIST_DIM, Resolver
from gdls_ik.resolvers.solution import Solution

Array = NDArray[np.float64]
_UNITS = np.eye(TWIST_DIM)  # row i: the unit twist e_i, whose solve is M's column i


class OperatorCache:
    """Solves on one J at a time (:meth:`reset` for a new one); ``solve`` returns (q̇, ė_x, the full solve or None)."""

    def __init__(self, resolver: Resolver, build_after: int | None = None) -> None:
        """``build_after``: full solves on one J before M is built (default: 12 for a method the kernel solves,
        where a solve (~4 µs) is not much dearer than M·Ẋ and the J − M·Ẋ error (~2.7 µs), so M, six solves,
        pays only when a joint state carries more than ~12 twists; 3 for the others, ~30 µs a solve)."""
        self.resolver = resolver
        self.build_after = build_after if build_after is not None else (12 if resolver.kernel_law else 3)
        self._linear = resolver.method.linear
        self._jac: Array | None = None
        self._operator: Array | None = None
        self._solves = 0

    def reset(self, jac: Array) -> None:
        self._jac = jac
        self._operator = None
        self._solves = 0

    def solve(self, xdot: Array, dt: float | None = None) -> tuple[Array, Array, Solution | None]:
        """q̇ and ė_x for ``xdot`` on the current J; the Solution when a full solve ran (None: M·Ẋ).

        ``dt``: time since the previous solve, for a stateful method (:meth:`Resolver.step`); None: stateless.
        """
        jac = self._jac
        assert jac is not None, "reset(J) first"
        if self._operator is not None:
            qdot = self._operator.dot(xdot)  # ndarray.dot: 0.4 µs on 6×6 by 6 where `@` takes 1.3 µs here
            return qdot, xdot - jac.dot(qdot), None
        solution = self.resolver.solve(jac, xdot) if dt is None else self.resolver.step(jac, xdot, dt)
        self._solves += 1
        # M costs a batch of six solves: worth it only when twists come faster than states.
        if self._solves == self.build_after and self._linear:
            if self.resolver.kernel_law:  # six single kernel solves cost less than a batch call of six
                columns = np.array([self.resolver.solve(jac, unit).qdot for unit in _UNITS])
            else:
                columns = self.resolver.solve(np.broadcast_to(jac, (TWIST_DIM, *jac.shape)), _UNITS).qdot
            self._operator = np.ascontiguousarray(columns.T)
        return solution.qdot, solution.cartesian_error, solution
