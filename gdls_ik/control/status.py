"""The ik_node status: a code per cycle and the damping diagnostics, packed into a flat float array.

Published each cycle on ``~/status`` as ``std_msgs/Float64MultiArray`` (ROS 2 has no custom messages
without a build), with the field names in ``layout.dim[0].label`` joined by commas. ``review`` reads it back
with :func:`unpack_status`.
"""

from __future__ import annotations

from collections.abc import Mapping
from enum import IntEnum
from typing import Any

import numpy as np
from numpy.typing import NDArray


class StatusCode(IntEnum):
    """What limited the output this cycle (the most severe condition wins)."""

    OK = 0  #: undamped, within every limit
    DAMPING = 1  #: some λ_i above 1e-3·λ_max (or any λ_i > 0 for methods without λ_max)
    VELOCITY_LIMITED = 2  #: q̇ scaled down to respect a per-joint speed limit or Δ (direction kept)
    JOINT_LIMIT = 3  #: a joint inside its position-limit margin was stopped toward the limit
    STALE_COMMAND = 4  #: no twist for longer than command_timeout: ramping to zero / holding zero
    NO_JOINT_STATE = 5  #: no (or a stale) joint state: ramping to zero / holding zero
    INVALID_INPUT = 6  #: the last twist or joint state was rejected (NaN/inf/oversized/malformed)
    INTERNAL_ERROR = 7  #: something failed inside the cycle (an exception, a non-finite result): zeros, at once
    NO_ROBOT_MODEL = 8  #: no robot model yet (robot: topic, before robot_description arrives): nothing commanded
    PAUSED = 9  #: paused (``~/pause``): zeros every cycle, command inputs ignored (counted)
    POSE_REACHED = 10  #: the pose target is within pose.position_tolerance and pose.orientation_tolerance: zeros


#: How severe each code is, for "the worst of a period": the code's value, but the codes appended later rank as
#: the idle states they are — POSE_REACHED just above OK, PAUSED beside STALE_COMMAND (both hold zero).
SEVERITY: dict[StatusCode, float] = {
    **{code: float(code) for code in StatusCode},
    StatusCode.POSE_REACHED: 0.5,
    StatusCode.PAUSED: 4.5,
}


class CommandKind(IntEnum):
    """Which command drives the loop (the status' ``command_kind``): the latest one received wins."""

    TWIST = 0  #: twist_cmd (also before any command: every recording from before pose targets)
    POSE = 1  #: ~/target_pose


#: The codes of cycles where the resolver ran, so that the status' σ_i and λ_i are the cycle's own. STALE_COMMAND
#: and NO_JOINT_STATE cycles ramp to zero and repeat the last σ and λ; an INVALID_INPUT cycle may have solved
#: on the previous joint state, but its status does not say so, and it is not counted.
SOLVED_CODES: tuple[StatusCode, ...] = (StatusCode.OK, StatusCode.DAMPING, StatusCode.VELOCITY_LIMITED, StatusCode.JOINT_LIMIT)


def damping_threshold(lambda_max: float | None) -> float:
    """The λ a cycle must exceed to count as damped: 10⁻³·λ_max, or 0 for a method without λ_max (None).

    A Gaussian's far tail is never exactly 0, hence the relative floor; methods without λ_max (pinv, sdls)
    report exactly 0 when they do not act.
    """
    return 1e-3 * float(lambda_max) if lambda_max is not None else 0.0


def is_damped(damping: NDArray[np.float64], lambda_max: float | None) -> NDArray[np.bool_]:
    """Whether max_i λ_i exceeds :func:`damping_threshold`, for λ ``(6,)`` (a 0-d array) or a stack ``(K, 6)``."""
    return np.max(np.asarray(damping, dtype=float), axis=-1) > damping_threshold(lambda_max)


#: Order of the fields in the status array: code, σ_min, ‖ė_x‖, ‖q̇‖, the velocity scale, λ_1..λ_6, σ_1..σ_6,
#: then the secondary task's ‖N q̇₀‖ and the task error it causes (0 with nullspace.objective none;
#: gdls_ik/control/secondary_task.py), the command kind (:class:`CommandKind`) and, for a pose target, the
#: position (m) and orientation (rad) errors of the tool from it (0 for twists).
STATUS_FIELDS: tuple[str, ...] = (
    "code",
    "sigma_min",
    "cartesian_error_norm",
    "qdot_norm",
    "velocity_scale",
    *(f"lambda_{i}" for i in range(1, 7)),
    *(f"sigma_{i}" for i in range(1, 7)),
    "null_speed",
    "null_task_error",
    "command_kind",
    "pose_position_error",
    "pose_orientation_error",
)
STATUS_LABEL = ",".join(STATUS_FIELDS)
#: Fields added after the first recordings, with the value a recording without them means (no secondary task,
#: twists only).
LATER_FIELDS: dict[str, float] = {
    "null_speed": 0.0,
    "null_task_error": 0.0,
    "command_kind": float(CommandKind.TWIST),
    "pose_position_error": 0.0,
    "pose_orientation_error": 0.0,
}
#: The fields every recorded status has had.
FIRST_FIELDS: tuple[str, ...] = tuple(f for f in STATUS_FIELDS if f not in LATER_FIELDS)


def pack_status(
    code: StatusCode,
    sigma: NDArray[np.float64],
    damping: NDArray[np.float64],
    cartesian_error_norm: float,
    qdot_norm: float,
    velocity_scale: float,
    null_speed: float = 0.0,
    null_task_error: float = 0.0,
    command_kind: CommandKind = CommandKind.TWIST,
    pose_position_error: float = 0.0,
    pose_orientation_error: float = 0.0,
) -> list[float]:
    """The status array in :data:`STATUS_FIELDS` order."""
    sigmas = sigma.tolist()  # Python floats in one call (map(float, …) costs ~1 µs per array)
    return [
        float(code),
        float(sigmas[-1]),
        float(cartesian_error_norm),
        float(qdot_norm),
        float(velocity_scale),
        *damping.tolist(),
        *sigmas,
        float(null_speed),
        float(null_task_error),
        float(command_kind),
        float(pose_position_error),
        float(pose_orientation_error),
    ]


def unpack_status(data: NDArray[np.float64] | list[float]) -> dict[str, NDArray[np.float64]]:
    """Field name → values, for one status array ``(22,)`` or a stack of them ``(K, 22)``."""
    array = np.asarray(data, dtype=float)
    if array.shape[-1] != len(STATUS_FIELDS):
        raise ValueError(f"a status array has {len(STATUS_FIELDS)} entries, got {array.shape[-1]}")
    fields = {name: array[..., i] for i, name in enumerate(STATUS_FIELDS)}
    fields["lambda"] = array[..., 5:11]
    fields["sigma"] = array[..., 11:17]
    return fields


def status_every(parameters: Mapping[str, Any]) -> int:
    """How often a run's status was published, from its recorded parameters: every ``status_decimation``-th
    cycle (and at each change of code or command kind; 1: every cycle). Not a runtime parameter: one a run."""
    value = parameters.get("status_decimation", 1)
    return value if isinstance(value, int) and not isinstance(value, bool) and value > 1 else 1


def status_order(label: str, length: int) -> list[int] | None:
    """Where each of :data:`STATUS_FIELDS` sits in a status array of ``length`` entries whose layout label is
    ``label`` (see :func:`labelled_status`): -1 for a field of :data:`LATER_FIELDS` an older recording lacks;
    None for another layout."""
    names = label.split(",") if label else []
    if names and len(names) == length and set(FIRST_FIELDS) <= set(names):
        return [names.index(f) if f in names else -1 for f in STATUS_FIELDS]
    if len(FIRST_FIELDS) <= length <= len(STATUS_FIELDS):  # unlabelled: LATER_FIELDS were appended in order
        return [k if k < length else -1 for k in range(len(STATUS_FIELDS))]
    return None


def labelled_status(data: NDArray[np.float64] | list[float], label: str) -> NDArray[np.float64] | None:
    """A status array in :data:`STATUS_FIELDS` order from a message's ``data`` and its layout ``label`` (field
    names joined by commas, any order, more fields allowed); an array of :data:`STATUS_FIELDS`' length whose
    label does not name them is taken as it is. None otherwise (another layout).

    Older recordings lack :data:`LATER_FIELDS` (their label names :data:`FIRST_FIELDS` only, or an unlabelled
    array has their 17 entries): those fields get the values of :data:`LATER_FIELDS`.
    """
    values = np.asarray(data, dtype=float)
    order = status_order(label, len(values))
    if order is None:
        return None
    return np.array([values[i] if i >= 0 else LATER_FIELDS[f] for f, i in zip(STATUS_FIELDS, order, strict=True)])
