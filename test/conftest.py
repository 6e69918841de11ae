"""Shared fixtures: the built-in robots and a seeded random generator.

``ROS_HOME`` points into a temporary folder for the whole session: a node started without
``recording.folder`` records under ``$ROS_HOME/gdls_ik/recordings`` (and ROS logs under ``$ROS_HOME/log``),
never into the user's ``~/.ros``. The header names it; a session that passes removes it; any other (a failure,
a rerun, an interrupt, a collection error) keeps it, with its ROS logs, and says where.
"""

from __future__ import annotations

import os
import shutil
import tempfile

import numpy as np
import pytest

ROS_HOME = os.environ["ROS_HOME"] = tempfile.mkdtemp(prefix="gdls_ik_ros_home_")

from gdls_ik import builtin_robots, load_robot


def pytest_report_header(config: pytest.Config) -> str:
    return f"ROS_HOME: {ROS_HOME}"


_troubled: list[str] = []  # a test that failed or was run again: its ROS logs are kept


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    if report.outcome != "passed" and report.outcome != "skipped":  # failed, or pytest-rerunfailures' "rerun"
        _troubled.append(report.nodeid)


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    clean = exitstatus in (pytest.ExitCode.OK, pytest.ExitCode.NO_TESTS_COLLECTED) and not _troubled
    if clean:
        shutil.rmtree(ROS_HOME, ignore_errors=True)
    else:  # failures, reruns, an interrupt (a hung ROS test), a collection or usage error
        print(f"\nROS logs and recordings of this session kept in {ROS_HOME}")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261212)


@pytest.fixture(params=builtin_robots())
def robot(request: pytest.FixtureRequest):
    return load_robot(request.param)


def random_configurations(robot, rng: np.random.Generator, count: int) -> np.ndarray:
    """Configurations inside the joint limits (clipped to ±π where a joint has none)."""
    lower = np.maximum(robot.lower, -np.pi)
    upper = np.minimum(robot.upper, np.pi)
    return rng.uniform(lower, upper, size=(count, robot.dof))
