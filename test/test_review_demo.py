"""`make demo`'s run, reviewed, agrees with the offline study of the same trajectory and parameters.

The demo's loop differs from the study's rollout in timing only — three unsynchronised 100 Hz processes over
DDS — and, when the resolver's output exceeds them, in ik_node's speed and acceleration limits. The tolerance
is what those do offline: :func:`gdls_ik.study.latency.delayed_rollout` with 0–2 steps of pose and command
delay, with ik_node's limits applied to its output, brackets the recorded metrics; 5 % is added for jitter
beyond two periods (DDS p99 latency reaches ~8 ms here, docs/study.md).
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytest.importorskip("gdls_ik.ros.demo")

from gdls_ik import Resolver
from gdls_ik.limits import JointLimits
from gdls_ik.review import review_recording
from gdls_ik.study.latency import delayed_rollout
from gdls_ik.study.parameters import ParameterSet
from gdls_ik.study.run import run_trajectory
from gdls_ik.trajectory import load_trajectory

KEYS = ("max_position_error_mm", "peak_qdot_norm", "integral_cartesian_error")


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    folder = tmp_path_factory.mktemp("demo")
    env = dict(os.environ, AMENT_PREFIX_PATH=os.environ.get("AMENT_PREFIX_PATH", sys.prefix))
    command = [sys.executable, "-m", "gdls_ik.ros.demo", "--folder", str(folder), "--domain-id", str(151 + os.getpid() % 50)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=90, env=env)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    return review_recording(folder / "latest.mcap", folder / "review")


def node_limits(robot, parameters):
    """ik_node's output stage: ‖q̇‖ ≤ Δ and |q̇_i| ≤ v_i by one scale, then |Δq̇_i| ≤ a_max·dt."""
    limits = JointLimits(
        robot.lower,
        robot.upper,
        robot.velocity_limit,
        max_joint_velocity=float(parameters["max_joint_velocity"]),
        max_acceleration=float(parameters.get("max_joint_acceleration", np.inf)),
    )
    return lambda previous, target, dt: limits.limit_acceleration(previous, target * limits.speed_scale(target), dt)


def test_demo_review_agrees_with_the_offline_study(demo):
    (analysis,) = demo.analyses
    assert analysis.recording.complete and analysis.trajectory is not None and analysis.metrics is not None
    p = analysis.parameters
    trajectory = load_trajectory(analysis.trajectory.name)
    resolver = Resolver(p["method"], lambda_max=p["lambda_max"], epsilon=p["epsilon"], gamma_max=p["gamma_max"])
    stage = node_limits(analysis.robot, p)
    offline = [
        delayed_rollout(analysis.robot, trajectory, resolver, a, b, stage).metrics(p["max_joint_velocity"])
        for a in range(3)
        for b in range(3)
    ]
    for key in KEYS:
        values = [getattr(m, key) for m in offline]
        got = getattr(analysis.metrics, key)
        assert 0.95 * min(values) <= got <= 1.05 * max(values), (key, got, min(values), max(values))
    if "VELOCITY_LIMITED" not in analysis.status_time and analysis.metrics.peak_joint_acceleration < 0.5 * stage_bound(p):
        # the node's limits did not act, so the bracket's undelayed member is the study's own case
        keys = {"pinv": (), "dls": ("lambda_max",), "sdls": ("gamma_max",)}.get(p["method"], ("lambda_max", "epsilon"))
        params = {k: float(p[k]) for k in keys}
        case = run_trajectory(trajectory, [ParameterSet("demo", p["max_joint_velocity"], {p["method"]: params}, "")]).cases[0]
        for key in KEYS:
            assert getattr(case.metrics[p["method"]], key) == pytest.approx(getattr(offline[0], key), rel=1e-6)


def stage_bound(parameters) -> float:
    return float(parameters.get("max_joint_acceleration", np.inf))


def test_demo_review_writes_its_figures(demo):
    assert len(demo.figures) == 4
    assert all(p.read_bytes().startswith(b"\x89PNG") and p.stat().st_size > 5000 for p in demo.figures)
    assert "complete" in demo.summary and "/ik_node/status" in demo.summary
