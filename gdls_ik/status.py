"""The ik_node status: a code per cycle and the damping diagnostics, packed into a flat float array.

Published each cycle on ``~/status`` as ``std_msgs/Float64MultiArray`` (ROS 2 has no custom messages
without a build), with the field names in ``layout.dim[0].label`` joined by commas. ``review`` reads it back
with :func:`unpack_status`.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np
from numpy.typing import NDArray


class StatusCode(IntEnum):
    """What limited the output this cycle (the most severe condition wins)."""

    OK = 0  #: undamped, within every limit
    DAMPING = 1  #: some λ_i above 1e-3·λ_max (or any λ_i > 0 for methods without λ_max)
    VELOCITY_LIMITED = 2  #: q̇ scaled down to respect a per-joint speed limit (direction kept)
    JOINT_LIMIT = 3  #: a joint inside its position-limit margin was stopped toward the limit
    STALE_COMMAND = 4  #: no twist for longer than command_timeout: ramping to zero / holding zero
    NO_JOINT_STATE = 5  #: no (or a stale) joint state: ramping to zero / holding zero
    INVALID_INPUT = 6  #: the last twist or joint state was rejected (NaN/inf/oversized/malformed)


#: Order of the fields in the status array: code, σ_min, ‖ė_x‖, ‖q̇‖, the velocity scale, λ_1..λ_6, σ_1..σ_6.
STATUS_FIELDS: tuple[str, ...] = (
    "code",
    "sigma_min",
    "cartesian_error_norm",
    "qdot_norm",
    "velocity_scale",
    *(f"lambda_{i}" for i in range(1, 7)),
    *(f"sigma_{i}" for i in range(1, 7)),
)
STATUS_LABEL = ",".join(STATUS_FIELDS)


def pack_status(
    code: StatusCode,
    sigma: NDArray[np.float64],
    damping: NDArray[np.float64],
    cartesian_error_norm: float,
    qdot_norm: float,
    velocity_scale: float,
) -> list[float]:
    """The status array in :data:`STATUS_FIELDS` order."""
    return [
        float(code),
        float(sigma[-1]),
        float(cartesian_error_norm),
        float(qdot_norm),
        float(velocity_scale),
        *map(float, damping),
        *map(float, sigma),
    ]


def unpack_status(data: NDArray[np.float64] | list[float]) -> dict[str, NDArray[np.float64]]:
    """Field name → values, for one status array ``(17,)`` or a stack of them ``(K, 17)``."""
    array = np.asarray(data, dtype=float)
    if array.shape[-1] != len(STATUS_FIELDS):
        raise ValueError(f"a status array has {len(STATUS_FIELDS)} entries, got {array.shape[-1]}")
    fields = {name: array[..., i] for i, name in enumerate(STATUS_FIELDS)}
    fields["lambda"] = array[..., 5:11]
    fields["sigma"] = array[..., 11:17]
    return fields
