"""config/ik_node.yaml documents every parameter the nodes declare, and loads with --params-file."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from ros_support import ROOT, Ros

from gdls_ik.ros import ik_node, sim_arm, twist_player
from gdls_ik.ros.ik_node import IkNode

CONFIG = ROOT / "config" / "ik_node.yaml"


def _flatten(mapping: dict, prefix: str = "") -> dict:
    flat = {}
    for key, value in mapping.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


@pytest.mark.parametrize(("node", "module"), [("ik_node", ik_node), ("sim_arm", sim_arm), ("twist_player", twist_player)])
def test_the_yaml_lists_exactly_the_declared_parameters_with_their_defaults(node, module):
    section = _flatten(yaml.safe_load(CONFIG.read_text())[f"/**/{node}"]["ros__parameters"])
    declared = {p.name: p.default for p in module.PARAMETERS}
    assert set(section) == set(declared)
    for name, default in declared.items():
        assert section[name] == pytest.approx(default) if isinstance(default, float) else section[name] == default, name


def test_params_file_then_tuned_file_then_overrides(tmp_path: Path):
    tuned = tmp_path / "tuned.yaml"
    tuned.write_text(
        "# provenance comments are ignored by ROS\n"
        "ik_node:\n  ros__parameters:\n    method: mdls\n    lambda_max: 0.2\n    epsilon: 0.05\n    max_joint_velocity: 0.7\n"
    )
    ros = Ros()
    try:
        args = ["--ros-args", "--params-file", str(CONFIG), "--params-file", str(tuned), "-p", "epsilon:=0.06"]
        args += ["-p", "recording.enabled:=false"]
        # The root namespace, as the tuner's "ik_node:" key matches only there (the domain is private anyway).
        node = ros.add(IkNode(cli_args=args, context=ros.context))
        config = node.controller.config
        assert (config.method, config.lambda_max, config.epsilon, config.max_joint_velocity) == ("mdls", 0.2, 0.06, 0.7)
        assert config.rate_hz == 100.0 and node.get_parameter("recording.folder").value == "runs"
    finally:
        ros.close()
