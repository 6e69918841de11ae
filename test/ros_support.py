"""Helpers for the tests with real rclpy: a private context per test, event waits, node subprocesses.

Every test gets its own ROS_DOMAIN_ID (derived from the pid and a counter, so concurrent pytest runs on one
machine do not meet) and localhost-only discovery, and its nodes a namespace of their own.
"""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node

from gdls_ik.review.recording import Recording

ROOT = Path(__file__).resolve().parents[1]
_counter = itertools.count()


def next_domain_id() -> int:
    """1..100, different for each call in this process and (very likely) from other processes' tests."""
    return 1 + (os.getpid() * 7 + next(_counter) * 13) % 100


def ros_env(domain_id: int) -> dict[str, str]:
    env = dict(os.environ)
    env.update(
        ROS_DOMAIN_ID=str(domain_id),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        AMENT_PREFIX_PATH=env.get("AMENT_PREFIX_PATH") or sys.prefix,
        PYTHONUNBUFFERED="1",
    )
    return env


class Ros:
    """An initialised private context with one executor; nodes are added with ``add``."""

    def __init__(self, executor: str = "events") -> None:
        self.domain_id = next_domain_id()
        self.namespace = f"/t{os.getpid()}_{self.domain_id}"
        self.context = Context()
        rclpy.init(context=self.context, domain_id=self.domain_id)
        kind = EventsExecutor if executor == "events" else SingleThreadedExecutor
        self.executor = kind(context=self.context)
        self.nodes: list[Node] = []

    def node(self, name: str) -> Node:
        return self.add(Node(name, context=self.context, namespace=self.namespace))

    def add(self, node: Node) -> Any:
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def kwargs(self) -> dict[str, Any]:
        """Keyword arguments that put a gdls_ik node into this context and namespace."""
        return {"context": self.context, "namespace": self.namespace}

    def spin_until(self, predicate: Callable[[], bool], timeout: float = 5.0) -> bool:
        """Process callbacks until ``predicate()`` holds (True) or ``timeout`` s pass (False)."""
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.005)
        return True

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.002)

    def close(self) -> None:
        for node in self.nodes:
            close = getattr(node, "close", None)
            if close is not None:
                close()
        self.executor.shutdown(timeout_sec=1.0)
        for node in self.nodes:
            node.destroy_node()
        self.context.try_shutdown()


def start_node(module: str, parameters: dict[str, Any], domain_id: int, namespace: str = "") -> subprocess.Popen[str]:
    """``python -m gdls_ik.ros.<module> --ros-args ...`` in its own process on ``domain_id``."""
    args = [sys.executable, "-m", f"gdls_ik.ros.{module}", "--ros-args"]
    if namespace:
        args += ["-r", f"__ns:={namespace}"]
    for name, value in parameters.items():
        args += ["-p", f"{name}:={ros_value(value)}"]
    # A file, not a pipe: a node that logs a lot must never block on a full pipe.
    log = tempfile.TemporaryFile("w+")  # noqa: SIM115 - lives as long as the process, closed with it
    process = subprocess.Popen(args, env=ros_env(domain_id), stdout=log, stderr=subprocess.STDOUT, text=True, cwd=ROOT)
    process.log = log  # type: ignore[attr-defined]
    return process


def ros_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if value == value and abs(value) != float("inf") else (".inf" if value > 0 else "-.inf")
    if isinstance(value, Sequence) and not isinstance(value, str):
        return "[" + ", ".join(ros_value(float(v)) for v in value) + "]"
    return str(value)


def stop_node(process: subprocess.Popen[str], sig: int = signal.SIGINT, timeout: float = 10.0) -> tuple[int, str]:
    """Send ``sig`` and wait; returns (exit code, output)."""
    if process.poll() is None:
        process.send_signal(sig)
    try:
        process.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()
    return process.returncode, output_of(process)


def output_of(process: subprocess.Popen[str]) -> str:
    log = process.log  # type: ignore[attr-defined]
    log.flush()
    log.seek(0)
    return log.read()


def check_stops(recording: Recording, namespace: str, timeout: float, period: float) -> int:
    """From an ik_node recording: every moving→zero transition came at the first cycle after the command timeout.

    The bound is one period after the timeout, plus however late the OS ran that very tick (this VM stalls
    processes by up to ~50 ms now and then); returns the number of stops.
    """
    import numpy as np

    twists = recording.topics[f"{namespace}/twist_cmd"].times(recording.origin_ns)
    commands, times = recording.decode(recording.topics[f"{namespace}/joint_velocity_cmd"])  # s after origin_ns too
    moving = np.array([any(m.data) for m in commands])
    stops = np.flatnonzero(moving[:-1] & ~moving[1:]) + 1
    tolerance = 0.002  # log_time is taken after the cycle's computation, the receipt time before decoding
    for k in stops:
        received = twists[twists < times[k]].max()
        assert times[k - 1] <= received + timeout + tolerance, "a moving command after the timeout"
        assert times[k] > received + timeout, "stopped before the timeout"
        late = max(0.0, times[k] - times[k - 1] - period)
        assert times[k] - received <= timeout + period + late + tolerance
    return len(stops)
