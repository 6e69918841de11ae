"""Robot model files: built-ins, malformed files, the chain round trip, URDF against DH."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from gdls_ik import RobotModelError, builtin_robots, load_robot

DATA = Path(__file__).parent / "data"
GOOD = """
name: two_link
convention: modified
joints:
  - {name: a, alpha: 0, a: 0, d: 0.1, theta: pi/2, lower: -pi, upper: pi, velocity: 1.5}
  - {name: b, alpha: -pi/2, a: 0.3, d: 0, theta: 0}
tool: {xyz: [0.2, 0, 0], rpy: [0, 0, 0]}
"""


def write(tmp_path: Path, text: str, name: str = "robot.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_builtin_robots_are_the_five_documented():
    assert builtin_robots() == ["amtec", "iiwa14", "irb2000", "panda", "ur5e"]
    dofs = {name: load_robot(name).dof for name in builtin_robots()}
    assert dofs == {"amtec": 7, "iiwa14": 7, "irb2000": 6, "panda": 7, "ur5e": 6}


def test_every_builtin_has_names_limits_and_a_near_singular_configuration(robot):
    assert len(set(robot.joint_names)) == robot.dof
    assert np.all(robot.lower < robot.upper)
    assert np.all(robot.velocity_limit > 0) and np.all(np.isfinite(robot.velocity_limit))
    assert robot.near_singular is not None and robot.home is not None
    sigma = np.linalg.svd(robot.jacobian(robot.near_singular), compute_uv=False)
    assert sigma[-1] < 0.07  # inside the tuner's default sigma range


def test_pi_expressions_and_defaults(tmp_path):
    robot = load_robot(write(tmp_path, GOOD))
    assert robot.joint_names == ("a", "b")
    assert robot.lower[0] == pytest.approx(-np.pi)
    assert robot.lower[1] == -np.inf and robot.velocity_limit[1] == np.inf
    np.testing.assert_allclose(robot.forward(np.zeros(2))[:3, 3], [0.0, 0.5, 0.1], atol=1e-12)


def test_chain_yaml_round_trip_is_exact(tmp_path, robot):
    again = load_robot(write(tmp_path, robot.to_yaml()))
    q = np.linspace(-1, 1, robot.dof)
    np.testing.assert_array_equal(again.forward(q), robot.forward(q))
    np.testing.assert_array_equal(again.jacobian(q), robot.jacobian(q))
    assert again.joint_names == robot.joint_names
    np.testing.assert_array_equal(again.upper, robot.upper)
    np.testing.assert_array_equal(again.near_singular, robot.near_singular)


def test_yaml_text_loads_like_its_file(robot):
    again = load_robot(robot.to_yaml())  # a recording's robot_model, no temporary file
    q = np.linspace(-1, 1, robot.dof)
    np.testing.assert_array_equal(again.forward(q), robot.forward(q))
    np.testing.assert_array_equal(again.jacobian(q), robot.jacobian(q))
    assert (again.name, again.joint_names) == (robot.name, robot.joint_names)  # to_yaml does not carry the description
    for field in ("lower", "upper", "velocity_limit", "near_singular", "home"):
        np.testing.assert_array_equal(getattr(again, field), getattr(robot, field))
    with pytest.raises(RobotModelError, match="robot model text: expected a mapping"):
        load_robot("- just\n- a list\n")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[1, 2", "not valid YAML"),
        ("- just a list", "expected a mapping"),
        ("name: x\nconvention: modified\njoints: []", "non-empty list"),
        ("name: x\nconvention: sideways\njoints: [{name: a, alpha: 0, a: 0, d: 0, theta: 0}]", "'convention' must be"),
        ("name: x\nconvention: modified\njoints: [{name: a, alpha: 0, a: 0, d: 0}]", "lacks DH parameter(s) theta"),
        ("name: x\nconvention: modified\njoints: [{name: a, alpha: zero, a: 0, d: 0, theta: 0}]", "joint 1 alpha"),
        ("name: x\nconvention: modified\njoints: [{name: a, alpha: __import__('os'), a: 0, d: 0, theta: 0}]", "joint 1 alpha"),
        ("name: x\nconvention: modified\njoints: [{name: a, alpha: 0, a: 0, d: 0, theta: 0, lower: 1, upper: 0}]", "below upper"),
        ("name: x\nconvention: modified\njoints: [{name: a, alpha: 0, a: 0, d: 0, theta: 0, velocity: -1}]", "positive"),
        ("name: x\nconvention: modified\njoints: [{alpha: 0, a: 0, d: 0, theta: 0}]", "needs a 'name'"),
        ("name: x\nconvention: modified\njoints: [" + "{name: a, alpha: 0, a: 0, d: 0, theta: 0}, " * 2 + "]", "unique"),
        ("name: x\nconvention: modified\njoints: [{name: a, alpha: 0, a: 0, d: 0, theta: 0, type: ball}]", "type must be"),
        (
            "name: x\nconvention: modified\njoints: [{name: a, alpha: 0, a: 0, d: 0, theta: 0}]\nnear_singular: [1, 2]",
            "near_singular",
        ),
        ("name: x\nconvention: chain\njoints: [{name: a, placement: [[1, 0, 0, 0]], axis: [0, 0, 1]}]", "3 rows"),
        (
            "name: x\nconvention: chain\njoints: [{name: a, placement: [[1,0,0,0],[0,1,0,0],[0,0,1,0]], axis: [0, 0, 0]}]",
            "zero length",
        ),
    ],
)
def test_malformed_model_files_say_what_is_wrong(tmp_path, text, message):
    with pytest.raises(RobotModelError, match=message.replace("(", r"\(").replace(")", r"\)")):
        load_robot(write(tmp_path, text))


def test_unknown_robot_and_missing_file():
    with pytest.raises(RobotModelError, match=r"unknown robot 'r2d2'.*irb2000"):
        load_robot("r2d2")
    with pytest.raises(RobotModelError, match="does not exist"):
        load_robot("/nonexistent/robot.yaml")


def test_urdf_and_dh_models_of_the_ur5e_agree(rng):
    urdf = load_robot(DATA / "ur5e.urdf", base_link="base", tip_link="tool0")
    dh = load_robot("ur5e")
    assert urdf.joint_names == dh.joint_names
    np.testing.assert_allclose(urdf.lower, dh.lower)
    np.testing.assert_allclose(urdf.velocity_limit, dh.velocity_limit)
    q = rng.uniform(-np.pi, np.pi, size=(50, 6))
    # the URDF's 1.570796327 rounds π/2 at the 1e-10 level
    np.testing.assert_allclose(urdf.forward(q), dh.forward(q), atol=1e-9)
    np.testing.assert_allclose(urdf.jacobian(q), dh.jacobian(q), atol=1e-9)
    np.testing.assert_allclose(urdf.jacobian(q[0]), dh.jacobian(q[0]), atol=1e-9)


def test_urdf_from_text_and_from_another_base(rng):
    text = (DATA / "ur5e.urdf").read_text()
    from_world = load_robot(text, base_link="world", tip_link="tool0")
    from_base = load_robot(text, base_link="base", tip_link="tool0")
    q = rng.uniform(-2, 2, 6)
    # world -> base_link is xyz (0.3, -0.2, 0.8) rpy (0, 0, 0.5), then base is turned by pi
    c, s = np.cos(0.5 + np.pi), np.sin(0.5 + np.pi)
    world_base = np.array([[c, -s, 0, 0.3], [s, c, 0, -0.2], [0, 0, 1, 0.8], [0, 0, 0, 1.0]])
    np.testing.assert_allclose(from_world.forward(q), world_base @ from_base.forward(q), atol=1e-12)


@pytest.mark.parametrize(
    ("base", "tip", "message"),
    [
        ("base", "no_such_link", "'no_such_link' is not in the URDF"),
        ("tool0", "base", "is not below"),
        ("base", "camera_link", "no movable joint"),
        ("base_link", "base", "no movable joint"),
        (None, "tool0", "needs base_link and tip_link"),
    ],
)
def test_urdf_errors(base, tip, message):
    with pytest.raises(RobotModelError, match=message):
        load_robot(DATA / "ur5e.urdf", base_link=base, tip_link=tip)


def test_broken_urdf_text():
    with pytest.raises(RobotModelError, match="URDF"):
        load_robot("<robot name='x'><link name='a'/><joint name='j' type='revolute'></robot>", base_link="a", tip_link="b")


def test_a_folder_a_fifo_or_a_non_urdf_file_as_robot_says_what_it_is(tmp_path):
    folder = tmp_path / "models"
    folder.mkdir()
    with pytest.raises(RobotModelError, match="is a folder, not a model file"):
        load_robot(str(folder))
    fifo = tmp_path / "pipe.yaml"
    os.mkfifo(fifo)
    with pytest.raises(RobotModelError, match="is not a regular file"):  # and no read that would block forever
        load_robot(str(fifo))
    garbage = tmp_path / "garbage.urdf"
    garbage.write_text("hello, world\n")
    for links in ({}, {"base_link": "base", "tip_link": "tool0"}):  # not "needs base_link": it is no URDF at all
        with pytest.raises(RobotModelError, match=r"garbage.urdf: not a valid URDF"):
            load_robot(str(garbage), **links)


def test_the_urdf_parsers_reason_is_in_the_error_not_on_stderr(tmp_path, capfd):
    broken = tmp_path / "broken.urdf"
    broken.write_text(
        '<robot name="r"><link name="a"/><joint name="j" type="revolute"><parent link="a"/><child link="b"/>'
        '<axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="1" effort="1"/></joint></robot>'
    )
    with pytest.raises(RobotModelError, match=r"child link \[b\] of joint \[j\] not found"):
        load_robot(str(broken), "a", "b")
    assert "child link" not in capfd.readouterr().err


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan")])
def test_a_robot_built_in_code_with_a_velocity_limit_not_above_zero_is_refused(bad):
    """Model files check it; a Robot built directly did not, and the speed limit divides by it (1/0, NaN)."""
    import dataclasses

    robot = load_robot("irb2000")
    limits = robot.velocity_limit.copy()
    limits[2] = bad
    with pytest.raises(RobotModelError, match=r"joint 'joint_3': velocity limit .*, below the 1e-06 accepted here"):
        dataclasses.replace(robot, velocity_limit=limits)
    assert dataclasses.replace(robot, velocity_limit=np.full(robot.dof, np.inf)).dof == robot.dof  # inf: no limit
