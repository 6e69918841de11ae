"""Declaring documented parameters, and running a node until SIGINT/SIGTERM with a clean finish."""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from gdls_ik.exceptions import GdlsIkError

EXECUTORS = ("events", "single")


@dataclass(frozen=True)
class Param:
    """A node parameter: default, one-line description, and whether it may change at runtime."""

    name: str
    default: Any
    description: str
    read_only: bool = True


def declare(node: Node, params: Sequence[Param], overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """Declare ``params`` (defaults possibly replaced by ``overrides``) and return their values by name."""
    overrides = overrides or {}
    values = {}
    for p in params:
        descriptor = ParameterDescriptor(description=p.description, read_only=p.read_only)
        values[p.name] = node.declare_parameter(p.name, overrides.get(p.name, p.default), descriptor).value
    return values


def make_executor(kind: str) -> rclpy.executors.Executor:
    """``events``: rclpy's EventsExecutor (C++ event queue, ~3× less CPU at 1 kHz); ``single``: the classic one."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    if kind == "single":
        return SingleThreadedExecutor()
    raise GdlsIkError(f"executor must be one of {EXECUTORS}, got {kind!r}")


class StopFlag:
    """Set by SIGINT/SIGTERM. The nodes install these handlers instead of rclpy's: rclpy's shut the context
    down and also raise KeyboardInterrupt wherever Python happens to be (inside a callback, or half-way
    through destroying the node), so the recording could not be finished reliably.
    """

    def __init__(self) -> None:
        self.raised: int | None = None

    def install(self) -> None:
        for number in (signal.SIGINT, signal.SIGTERM):
            signal.signal(number, self._handle)

    def _handle(self, number: int, frame: object) -> None:
        self.raised = number


def spin(node: Node, executor_kind: str, stop: StopFlag) -> None:
    """Spin until a signal sets ``stop``, the context shuts down, or the node asks to exit.

    Short spin_once calls, not spin(): a Python signal handler only runs between them, and
    EventsExecutor.spin() does not return on a signal in this rclpy (measured: it busy-waits forever).
    """
    executor = make_executor(executor_kind)
    executor.add_node(node)
    try:
        while stop.raised is None and rclpy.ok(context=node.context) and not getattr(node, "exit_requested", False):
            executor.spin_once(timeout_sec=0.1)
    except ExternalShutdownException:
        pass
    finally:
        executor.shutdown(timeout_sec=0.5)


def main_for(make_node: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """``main`` of a node executable: init, build, spin, then close (finishing any recording) and shut down."""
    stop = StopFlag()
    stop.install()
    rclpy.init(args=list(args) if args is not None else sys.argv, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        node = make_node()
        spin(node, getattr(node, "executor_kind", "events"), stop)
        return 0
    except (GdlsIkError, ParameterException) as error:  # bad model or parameters: say why, no traceback
        print(f"[gdls_ik] cannot start: {error}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
