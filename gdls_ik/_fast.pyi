"""Type stub of the optional C extension gdls_ik._fast (sources in native/; see compiled.py)."""

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

API: int
MAX_JOINTS: int
MAX_SWEEPS: int
MAX_INPUT_SQUARED: float
PINV: int
DLS: int
CDLS: int
MDLS: int
GDLS: int
NAKAMURA: int
SMALLEST: int
SINGULAR: int
ALL: int

class Solver:
    def __init__(
        self,
        method: int,
        lambda_max: float,
        epsilon: float,
        manipulability_threshold: float,
        rcond: float,
        scope: int,
        factory: Callable[[Array, Array, Array, Array], Any],
        max_sweeps: int = ...,
    ) -> None: ...
    def __call__(self, jacobian: Any, xdot: Any, /) -> Any: ...
    def cycle(
        self, jacobian: Any, xdot: Any, previous: Any, limits: Any, dt: float, /
    ) -> tuple[Array, Array, Array, list[float], int] | None: ...
    def batch(
        self, jacobian: Array, xdot: Array, qdot: Array, sigma: Array, damping: Array, cartesian_error: Array, /
    ) -> list[int]: ...

class Chain:
    def __init__(self, inner_placements: Any, inner_tool: Any, revolute: Any) -> None: ...
    @property
    def dof(self) -> int: ...
    def forward_and_jacobian(self, q: Any, /) -> tuple[Array, Array] | None: ...
    def batch(self, q: Array, pose: Array, jacobian: Array, /) -> None: ...

def eigh6(g: Array, /) -> tuple[Array, Array, int]: ...
def in_margin(q: Any, low: Any, high: Any, /) -> bool | None: ...
def write_messages(
    pending: Any,
    channels: dict[str, int],
    stamped: dict[int, bool],
    counts: dict[int, int],
    chunk: bytearray,
    indexes: dict[int, bytearray],
    span: list[int],
    chunk_size: int,
    /,
) -> int: ...
def twist_array(data: bytes, max_linear: float, max_angular: float, /) -> Array | None: ...
def joint_positions(data: bytes, layout: tuple[int, int, bytes, int, tuple[int, ...]], /) -> Array | None: ...
