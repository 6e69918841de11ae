"""Writing tuned parameters into ROS 2 params files: merge, atomic replace, provenance, and rcl's parser."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml

from gdls_ik.paths import config_dir
from gdls_ik.presets.params_file import (
    BEGIN,
    ParamsFileError,
    atomic_write,
    check_writable,
    format_value,
    read_provenance,
    validate_params,
    write_parameters,
)

TUNED = {"method": "gdls", "lambda_max": 0.17658, "epsilon": 0.3441260196841382, "max_joint_velocity": 0.8}

EXISTING = textwrap.dedent(
    """\
    # Someone's header comment: kept.
    ik_node:
      ros__parameters:
        robot: irb2000          # the model
        method: dls             # replaced by the tune
        lambda_max: 0.09
        rate_hz: 1000.0
        frames: [base_link, tool0]
        recording:
          enabled: true
          folder: runs
        label: "1e-3"           # a string that looks like a number
    sim_arm:
      ros__parameters:
        rate_hz: 100.0
        initial_positions: [0.0, 0.2618, -1.5708, 0.0, 0.15, 0.0]
    """
)


def _unchanged_lines(before: str, after: str, touched: set[str]) -> None:
    """Every line of ``before`` that does not set one of ``touched`` is in ``after``, in order."""
    kept = [line for line in before.splitlines() if line.split(":")[0].strip() not in touched]
    remaining = iter(after.splitlines())
    for line in kept:
        assert any(candidate == line for candidate in remaining), f"line lost or reordered: {line!r}"


def test_merge_sets_the_keys_and_keeps_every_other_key_value_and_comment(tmp_path):
    path = tmp_path / "irb2000.yaml"
    path.write_text(EXISTING)
    write_parameters(path, TUNED, {"robot": "irb2000", "seed": 1})
    after = path.read_text()
    data = yaml.safe_load(after)
    expected = yaml.safe_load(EXISTING)
    expected["ik_node"]["ros__parameters"].update(TUNED)
    assert data == expected  # values: every other key and section exactly as before
    assert isinstance(data["ik_node"]["ros__parameters"]["label"], str)
    _unchanged_lines(EXISTING, after, set(TUNED))  # text: comments and other lines byte-for-byte
    assert "    method: gdls            # replaced by the tune" in after  # an edited line keeps its comment, at its column
    assert read_provenance(path) == {"robot": "irb2000", "seed": 1}


def test_a_second_tune_replaces_its_values_and_its_provenance_block(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text(EXISTING)
    write_parameters(path, TUNED, {"seed": 1})
    first = path.read_text()
    write_parameters(path, {**TUNED, "lambda_max": 0.2}, {"seed": 2})
    second = path.read_text()
    assert second.count(BEGIN) == 1 and read_provenance(path) == {"seed": 2}
    assert yaml.safe_load(second)["ik_node"]["ros__parameters"]["lambda_max"] == 0.2
    assert first.replace("lambda_max: 0.17658", "lambda_max: 0.2").replace("seed: 1", "seed: 2") == second


def test_a_new_file_and_a_file_without_the_node_get_a_section(tmp_path):
    fresh = tmp_path / "fresh.yaml"
    write_parameters(fresh, TUNED)
    assert yaml.safe_load(fresh.read_text()) == {"ik_node": {"ros__parameters": TUNED}}
    other = tmp_path / "other.yaml"
    other.write_text("sim_arm:\n  ros__parameters:\n    rate_hz: 100.0\n")
    write_parameters(other, TUNED)
    text = other.read_text()
    assert text.startswith("sim_arm:\n  ros__parameters:\n    rate_hz: 100.0\n")
    assert yaml.safe_load(text)["ik_node"]["ros__parameters"] == TUNED


def test_flow_style_falls_back_to_reemitting_the_same_values(tmp_path):
    path = tmp_path / "flow.yaml"
    original = "ik_node: {ros__parameters: {method: dls, rate_hz: 500.0, gains: [1, 2]}}\n"
    original += "/**:\n  ros__parameters:\n    use_sim_time: false\n"
    path.write_text(original)
    write_parameters(path, TUNED)
    expected = yaml.safe_load(original)
    expected["ik_node"]["ros__parameters"].update(TUNED)
    assert yaml.safe_load(path.read_text()) == expected


def test_a_namespaced_node_key_is_merged_not_duplicated(tmp_path):
    path = tmp_path / "ns.yaml"
    path.write_text("/ik_node:\n  ros__parameters:\n    method: dls\n")
    write_parameters(path, TUNED)
    data = yaml.safe_load(path.read_text())
    assert list(data) == ["/ik_node"] and data["/ik_node"]["ros__parameters"] == TUNED


@pytest.mark.parametrize(
    "content",
    [
        (config_dir() / "robots" / "irb2000.yaml").read_text(),  # a robot model, not a params file
        "- 1\n- 2\n",
        "ik_node: 3\n",
        "ik_node:\n  ros__parameters: [1, 2]\n",
        "ik_node:\n  ros__parameters:\n    a: 1\n  b: 2\n",
        "ik_node: {ros__parameters: {a: 1}\n",  # not YAML
        "\x00\x01binary",
    ],
)
def test_a_file_that_is_not_a_params_file_is_refused_and_left_untouched(tmp_path, content):
    path = tmp_path / "bad.yaml"
    path.write_text(content)
    before = path.stat()
    with pytest.raises(ParamsFileError):
        write_parameters(path, TUNED)
    assert path.read_text() == content and path.stat().st_mtime_ns == before.st_mtime_ns
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.yaml"]  # no temporary file left


def test_a_failing_rename_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    path = tmp_path / "p.yaml"
    path.write_text(EXISTING)

    def refuse(src: str, dst: str) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", refuse)
    with pytest.raises(ParamsFileError, match="No space left"):
        write_parameters(path, TUNED)
    assert path.read_text() == EXISTING
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.yaml"]


def test_write_goes_through_a_symlink_and_keeps_the_mode(tmp_path):
    target = tmp_path / "real.yaml"
    target.write_text(EXISTING)
    target.chmod(0o640)
    link = tmp_path / "link.yaml"
    link.symlink_to(target)
    write_parameters(link, TUNED)
    assert link.is_symlink() and yaml.safe_load(target.read_text())["ik_node"]["ros__parameters"]["method"] == "gdls"
    assert target.stat().st_mode & 0o777 == 0o640


@pytest.mark.parametrize("value", [0.0, 1.0, 1e-05, 0.1, 0.12179751277943084, 2.5e16, 123456.0, 3, True, "gdls", "1e-3", "yes"])
def test_values_read_back_with_the_same_type_and_value(value):
    text = format_value(value)
    assert yaml.safe_load(f"k: {text}")["k"] == value
    assert type(yaml.safe_load(f"k: {text}")["k"]) is type(value)
    if isinstance(value, float):
        assert "." in text  # rcl_yaml_param_parser reads a number without '.' or exponent as an integer


def test_atomic_write_refuses_a_missing_folder(tmp_path):
    with pytest.raises(ParamsFileError):
        atomic_write(tmp_path / "missing" / "p.yaml", "a: 1\n")


def test_validate_accepts_namespaces_and_wildcards():
    data = {"/**": {"ros__parameters": {"use_sim_time": False}}, "robot1": {"ik_node": {"ros__parameters": {"a": 1}}}}
    assert validate_params(data, "x") is data
    assert validate_params(None, "x") == {}


RCL_LOADER = textwrap.dedent(
    """\
    import sys
    import rclpy
    from rclpy.node import Node
    rclpy.init(args=["--ros-args", "--params-file", sys.argv[1], "--params-file", sys.argv[2]])
    node = Node("ik_node")
    for name, default in (("method", "pinv"), ("lambda_max", 0.0), ("epsilon", 1.0), ("max_joint_velocity", 1.0),
                          ("rate_hz", 1.0), ("robot", "")):
        node.declare_parameter(name, default)  # typed as the node declares them: a double must stay a double
        print(name, repr(node.get_parameter(name).value))
    node.destroy_node()
    rclpy.shutdown()
    """
)


@pytest.mark.ros
def test_the_written_file_loads_with_rcl_params_file_after_the_node_defaults(tmp_path):
    """rclpy parses the file with rcl_yaml_param_parser at init; a declared double gets a double."""
    pytest.importorskip("rclpy")
    defaults = tmp_path / "ik_node.yaml"
    defaults.write_text(EXISTING)
    tuned = tmp_path / "irb2000.yaml"
    write_parameters(tuned, TUNED, {"robot": "irb2000", "note": "a: b # not a key"})
    script = tmp_path / "load.py"
    script.write_text(RCL_LOADER)
    env = {**os.environ, "ROS_DOMAIN_ID": "87", "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    run = subprocess.run(
        [sys.executable, str(script), str(defaults), str(tuned)], capture_output=True, text=True, timeout=60, env=env
    )
    assert run.returncode == 0, run.stderr
    values = dict(line.split(" ", 1) for line in run.stdout.splitlines())
    assert values["method"] == "'gdls'" and values["lambda_max"] == repr(TUNED["lambda_max"])
    assert values["epsilon"] == repr(TUNED["epsilon"]) and values["max_joint_velocity"] == "0.8"
    assert values["rate_hz"] == "1000.0" and values["robot"] == "'irb2000'"  # from the defaults file


@pytest.mark.ros
def test_rcl_rejects_a_provenance_key_but_not_a_comment_block(tmp_path):
    """Why provenance is a comment block: a top-level key without ros__parameters breaks --params-file."""
    pytest.importorskip("rclpy")
    script = tmp_path / "load.py"
    script.write_text(RCL_LOADER)
    sibling = tmp_path / "sibling.yaml"
    sibling.write_text("ik_node:\n  ros__parameters:\n    method: gdls\nprovenance:\n  seed: 1\n")
    env = {**os.environ, "ROS_DOMAIN_ID": "88", "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    run = subprocess.run(
        [sys.executable, str(script), str(sibling), str(sibling)], capture_output=True, text=True, timeout=60, env=env
    )
    assert run.returncode != 0 and "ros__parameters" in run.stderr
    with pytest.raises(ParamsFileError):
        write_parameters(sibling, TUNED)
    assert Path(sibling).read_text().endswith("seed: 1\n")


def test_comments_survive_beside_block_sequences_and_multi_line_values(tmp_path):
    """A params file as people write them: block lists, a folded string, comment lines between the keys."""
    path = tmp_path / "p.yaml"
    original = textwrap.dedent(
        """\
        ik_node:
          ros__parameters:
            # the arm
            robot: topic
            joint_names:
              - joint_1   # shoulder
              - joint_2
            note: >
              a folded
              string
            lambda_max: 0.09    # replaced by the tune
        """
    )
    path.write_text(original)
    write_parameters(path, {**TUNED, "answer": "yes"})
    after = path.read_text()
    expected = yaml.safe_load(original)
    expected["ik_node"]["ros__parameters"].update({**TUNED, "answer": "yes"})
    assert yaml.safe_load(after) == expected  # "yes" stays a string for PyYAML and rcl (YAML 1.1)
    for line in ("    # the arm", "      - joint_1   # shoulder", "    note: >", "      a folded"):
        assert line in after.splitlines(), line
    edited = next(line for line in after.splitlines() if line.startswith("    lambda_max:"))
    assert edited.startswith("    lambda_max: 0.17658 ") and edited.endswith(" # replaced by the tune")


def test_a_file_holding_inf_keeps_it_and_takes_the_tuned_values(tmp_path):
    """``max_joint_acceleration: .inf`` (none) is a documented value: the merge failed on it ("cannot write a
    non-finite parameter value inf"), after the whole GA. The file's own non-finite values stay as YAML spells
    them; a new one is still refused."""
    path = tmp_path / "ik.yaml"
    path.write_text("ik_node:\n  ros__parameters:\n    max_joint_acceleration: .inf   # none\n    lambda_max: 0.09\n")
    check_writable(path)
    write_parameters(path, {"lambda_max": 0.12, "epsilon": 0.05})
    text = path.read_text()
    assert "max_joint_acceleration: .inf   # none" in text
    assert yaml.safe_load(text)["ik_node"]["ros__parameters"] == {
        "max_joint_acceleration": float("inf"),
        "lambda_max": 0.12,
        "epsilon": 0.05,
    }
    with pytest.raises(ParamsFileError, match="non-finite"):
        write_parameters(path, {"epsilon": float("nan")})
