"""The review on recordings the real nodes make (ik_node records; sim_arm and twist_player close the loop over DDS)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytest.importorskip("gdls_ik.ros.ik_node")

from gdls_ik import Resolver, load_robot
from gdls_ik.review import read_recording, review_recording
from gdls_ik.study.latency import delayed_rollout
from gdls_ik.trajectory import load_trajectory

PNG = b"\x89PNG\r\n\x1a\n"
#: Damped enough that neither the node's ‖q̇‖ ≤ Δ scaling nor its 20 rad/s² acceleration bound acts
#: (offline: peak ‖q̇‖ 0.60 rad/s, peak q̈ 0.42 rad/s²), so the node computes what the study's resolver does.
IK = {"method": "gdls", "lambda_max": 0.3, "epsilon": 0.3, "max_joint_velocity": 0.8}


def _flag(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(repr(float(v)) for v in value) + "]"
    return repr(value) if isinstance(value, float) else str(value)


def launch(folder: Path, trajectory_name: str = "irb2000_1") -> dict[str, subprocess.Popen]:
    """The three nodes on a private domain, ik_node recording to ``folder/run.mcap``."""
    trajectory = load_trajectory(trajectory_name)
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(101 + os.getpid() % 100)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    parameters = {
        "ik_node": {
            "robot": trajectory.robot,
            **IK,
            "recording.folder": str(folder),
            "recording.file": "run.mcap",
            "recording.trajectory": trajectory.name,
            "recording.flush_period": 0.2,
        },
        "sim_arm": {"robot": trajectory.robot, "initial_positions": list(trajectory.q0)},
        "twist_player": {"trajectory": trajectory.name, "exit_when_done": True},
    }
    log = (folder / "nodes.log").open("wb")
    processes = {}
    for node, values in parameters.items():
        args = [arg for name, value in values.items() for arg in ("-p", f"{name}:={_flag(value)}")]
        processes[node] = subprocess.Popen(
            [sys.executable, "-m", f"gdls_ik.ros.{node}", "--ros-args", *args], stdout=log, stderr=subprocess.STDOUT, env=env
        )
    return processes


def stop(processes: dict[str, subprocess.Popen]) -> None:
    for process in processes.values():
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
    for process in processes.values():
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def wait_for_twists(path: Path, timeout: float = 20.0) -> None:
    """Until the recording holds commanded twists (the player has started), read as a torn file."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.is_file() and path.stat().st_size > 4096:
            try:
                topic = read_recording(path).topics.get("/twist_cmd")
            except Exception:  # noqa: BLE001 - a file being written may not parse yet
                topic = None
            if topic is not None and topic.count:
                return
        time.sleep(0.1)
    raise AssertionError(f"no twists recorded within {timeout} s; see {path.parent / 'nodes.log'}")


def bracket(trajectory_name: str = "irb2000_1") -> list:
    """The study's run of the same resolver with 0–2 steps of pose and command delay (gdls_ik.study.latency)."""
    trajectory = load_trajectory(trajectory_name)
    robot = load_robot(trajectory.robot)
    resolver = Resolver("gdls", lambda_max=IK["lambda_max"], epsilon=IK["epsilon"])
    return [delayed_rollout(robot, trajectory, resolver, a, b).metrics(0.8) for a in range(3) for b in range(3)]


def test_review_of_a_complete_node_recording_matches_the_study(tmp_path):
    processes = launch(tmp_path)
    try:
        processes["twist_player"].wait(timeout=40)
    finally:
        stop(processes)
    assert processes["ik_node"].returncode == 0, (tmp_path / "nodes.log").read_text()[-2000:]
    review = review_recording(tmp_path / "run.mcap", tmp_path / "review")
    (analysis,) = review.analyses
    assert analysis.recording.complete
    assert "VELOCITY_LIMITED" not in analysis.status_time  # the node's limits did not act (see IK)
    offline = bracket()
    # DDS timing moves the run within what 0–2 periods of delay do offline; 5 % on top for jitter beyond 2 periods
    for key in ("max_position_error_mm", "peak_qdot_norm", "integral_cartesian_error"):
        values = [getattr(m, key) for m in offline]
        got = getattr(analysis.metrics, key)
        assert 0.95 * min(values) <= got <= 1.05 * max(values), (key, got, min(values), max(values))
    assert all(p.read_bytes().startswith(PNG) and p.stat().st_size > 5000 for p in review.figures)


def test_review_of_a_sigkilled_node_recording(tmp_path):
    processes = launch(tmp_path)
    try:
        wait_for_twists(tmp_path / "run.mcap")
        time.sleep(2.5)  # into the singular region
        processes["ik_node"].send_signal(signal.SIGKILL)
        processes["ik_node"].wait(timeout=10)
    finally:
        stop(processes)
    assert processes["ik_node"].returncode == -signal.SIGKILL
    review = review_recording(tmp_path / "run.mcap", tmp_path / "review")
    (analysis,) = review.analyses
    assert analysis.recording.truncated and "TRUNCATED" in review.summary
    counts = {t.name: t.count for t in analysis.topics}
    assert counts["/ik_node/status"] > 100 and counts["/joint_states"] > 100
    trace = analysis.trace
    assert 1.5 < trace.times[-1] < 3.5  # killed ~2.5 s in; at most one flush period (0.2 s) lost
    assert np.isfinite(analysis.metrics.max_position_error_mm) and len(trace.error_times) > 100
    assert analysis.metrics.peak_qdot_norm <= 0.8
    assert len(review.figures) == 4 and all(p.read_bytes().startswith(PNG) for p in review.figures)
