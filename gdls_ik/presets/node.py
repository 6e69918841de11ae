"""Which parameters ik_node runs with for a robot and a method, and where they come from (the demo's policy).

The tuner's ``config/tuned/<robot>.yaml`` when it exists — for another method than the one it names, that
method's entry in ``config/tuned/table.yaml`` for the same objective and Δ (refused when there is none) — else
the paper's values for the method with the robot's Δ, else ik_node's defaults.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gdls_ik.control.config import IkConfig
from gdls_ik.exceptions import GdlsIkError
from gdls_ik.kinematics.robot import builtin_limits
from gdls_ik.paths import tuned_dir
from gdls_ik.presets.paper import paper_parameters
from gdls_ik.presets.params_file import PARAMETERS, load_params_file, node_key, read_provenance
from gdls_ik.presets.sets import SDLS_SEARCH, ParameterSetError, tuned_set
from gdls_ik.resolvers.methods import METHODS

#: The tuner's objective of the shipped config/tuned/<robot>.yaml (its provenance names it; this when it does not).
TUNED_OBJECTIVE = "static"
_NODE = IkConfig()  # ik_node's defaults
#: What the demo reports of a parameter set, in this order.
_SHOWN = ("method", "lambda_max", "epsilon", "manipulability_threshold", "gamma_max", "cdls_scope", "max_joint_velocity")


@dataclass(frozen=True)
class IkParameters:
    """ik_node's parameter files and ``-p`` overrides for the demo, the method they set, and where they come from."""

    files: list[Path]
    overrides: dict[str, Any]
    method: str
    description: str


def _describe(values: dict[str, Any]) -> str:
    """``method=..., <its parameters>, max_joint_velocity=...`` (parameters the method does not use left out)."""
    method = METHODS.get(str(values.get("method")))
    used = ("method", *(method.parameters if method else _SHOWN), "max_joint_velocity")
    shown = [k for k in _SHOWN if k in values and k in used]
    return ", ".join(f"{k}={values[k]:.6g}" if isinstance(values[k], float) else f"{k}={values[k]}" for k in shown)


def _ik_node_section(path: Path) -> dict[str, Any]:
    """The ik_node parameters of a params file (the tuner writes ``ik_node``; ``/ik_node``, ``/**/ik_node`` also)."""
    _, data = load_params_file(path)
    for node in ("ik_node", "/**/ik_node"):
        section = data.get(node_key(data, node))
        if isinstance(section, dict) and isinstance(section.get(PARAMETERS), dict):
            return dict(section[PARAMETERS])
    return {}


def ik_parameters(robot: str, method: str | None = None, folder: Path | None = None) -> IkParameters:
    """The parameters the demo gives ik_node for ``robot`` and ``method`` (None: the tuned file's, else gdls).

    ``folder``: the folder holding ``<robot>.yaml`` and ``table.yaml`` (default: the package's ``config/tuned``).

    Raises:
        GdlsIkError: ``method`` differs from the tuned file's and the tuned table has no entry for it.
    """
    folder = folder or tuned_dir()
    tuned = folder / f"{robot}.yaml"
    if tuned.is_file():
        values = _ik_node_section(tuned)
        tuned_method = str(values.get("method", _NODE.method))
        if method is None or method == tuned_method:
            return IkParameters([tuned], {}, tuned_method, f"{tuned} (tuned): {_describe({'method': tuned_method, **values})}")
        return _tuned_entry(robot, method, tuned, tuned_method, values, folder / "table.yaml")
    method = method or _NODE.method
    try:
        table = paper_parameters(robot)
    except GdlsIkError:
        defaults = {**_NODE.as_dict(), "method": method}
        where = "config/ik_node.yaml defaults (no tuned file, no paper values for this robot)"
        return IkParameters([], {"method": method}, method, f"{where}: {_describe(defaults)}")
    delta = builtin_limits(robot)["max_joint_velocity"] or _NODE.max_joint_velocity
    overrides: dict[str, Any] = {"method": method, "max_joint_velocity": float(delta)}
    overrides.update(table.get(method) or {})
    return IkParameters([], overrides, method, f"the paper's values ({tuned.name} not found): {_describe(overrides)}")


def _tuned_entry(robot: str, method: str, tuned: Path, tuned_method: str, values: dict[str, Any], table: Path) -> IkParameters:
    """``method``'s entry in the tuned table, for the objective and Δ the tuned file was made with."""
    provenance = read_provenance(tuned) or {}
    objective = str((provenance.get("problem") or {}).get("objective", TUNED_OBJECTIVE))
    refused = f"--method {method}: {tuned.name} is tuned for {tuned_method}, and"
    try:
        parameter_set = tuned_set(robot, objective, float(values.get("max_joint_velocity", _NODE.max_joint_velocity)), table)
    except ParameterSetError as error:
        raise GdlsIkError(f"{refused} {error}") from None
    entry = parameter_set.methods.get(method)
    if entry is None or SDLS_SEARCH in entry.values():  # SDLS_SEARCH: the study's stand-in for an untuned sdls
        raise GdlsIkError(f"{refused} {table} has no {robot}.{objective}.{method} entry: tune it, or leave --method out")
    delta = parameter_set.provenance.get(method, {}).get("max_joint_velocity", parameter_set.max_joint_velocity)
    overrides = {"method": method, **entry, "max_joint_velocity": float(delta)}
    where = f"{table} {robot}.{objective}.{method}" if entry else f"{method} (no parameters), Δ of {tuned.name}"
    where += f" (--method {method}; {tuned.name} is tuned for {tuned_method})"
    return IkParameters([], overrides, method, f"{where}: {_describe(overrides)}")
