"""What every node executable shares: its parameters declared from the schema (checked against their domains,
with ROS descriptors that carry the ranges), the robot model they name, ``--help``, and running until
SIGINT/SIGTERM with a clean finish."""

from __future__ import annotations

import faulthandler
import math
import signal
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any, Protocol, runtime_checkable

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.context import Context
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor, TimeoutObject
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter as RosParameter
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import ok, try_shutdown

from gdls_ik.exceptions import GdlsIkError, RobotModelError
from gdls_ik.kinematics import Robot, load_robot, robot_from_urdf
from gdls_ik.native._exit_after import Watchdog
from gdls_ik.ros.processes import DUMP_SIGNAL
from gdls_ik.schema import Parameter, Section, default_schema

EXECUTORS: tuple[str, ...] = default_schema()["executor"]["executor"].domain.choices or ()
_ROS_TYPES = {
    "bool": RosParameter.Type.BOOL,
    "int": RosParameter.Type.INTEGER,
    "double": RosParameter.Type.DOUBLE,
    "string": RosParameter.Type.STRING,
    "double_array": RosParameter.Type.DOUBLE_ARRAY,
}


def descriptor(parameter: Parameter) -> ParameterDescriptor:
    """The ROS descriptor of a schema parameter: description (with unit and domain), read-only, and the range.

    ROS ranges are closed, so an open bound (``rate_hz`` in (0, 10000]) shows as its closed hull and the
    schema's own check refuses the edge; a range is left out where it holds an infinite bound
    (``ros2 param describe`` would print it, but rcl's YAML checks then reject nothing anyway).
    """
    unit = f" [{parameter.unit}]" if parameter.unit else ""
    text = f"{parameter.description}{unit}; {parameter.domain.text}"
    result = ParameterDescriptor(description=text, read_only=parameter.read_only, type=_ROS_TYPES[parameter.type].value)
    bounds = parameter.domain.bounds
    if bounds is not None:
        low, high = bounds
        if parameter.type == "int":
            result.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
        elif math.isfinite(low) and math.isfinite(high):
            result.floating_point_range = [FloatingPointRange(from_value=low, to_value=high, step=0.0)]
        else:
            result.floating_point_range = [
                FloatingPointRange(from_value=low if math.isfinite(low) else -sys.float_info.max, to_value=high, step=0.0)
            ]
    if parameter.domain.choices is not None:
        result.additional_constraints = "one of " + ", ".join(parameter.domain.choices)
    return result


def declare(node: Node, section: Section, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """Declare every parameter of ``section`` (defaults possibly replaced by ``overrides``) and return their values.

    Each value is checked against its domain first, so a bad start says why in the schema's words (one line,
    ``main_for`` exits 2); only then does the parameter get its descriptor with the range, which rclpy enforces
    on every later change. An empty-list default (``initial_positions``) is declared by type with no value (None).

    Raises:
        InvalidParameterError: a value outside its domain.
    """
    overrides = overrides or {}
    values: dict[str, Any] = {}
    for name, parameter in section.items():
        full = descriptor(parameter)
        loose = ParameterDescriptor(description=full.description, type=full.type)  # no range, not yet read-only
        default = overrides.get(name, parameter.default)
        if default == []:  # rclpy cannot type []: a dynamically typed parameter, None unless overridden
            full.dynamic_typing, full.type = True, 0
            loose = ParameterDescriptor(description=full.description, dynamic_typing=True)
            default = None
        value = plain_value(parameter, node.declare_parameter(name, default, loose).value)
        parameter.check(value)
        values[name] = value
        node.set_descriptor(name, full)
    return values


def plain_value(parameter: Any, value: Any) -> Any:
    """A parameter's value as the node keeps it: a double array as a list of floats (rclpy gives an
    ``array.array`` for one set through the parameter service, which YAML cannot dump), unset as empty."""
    if parameter.type == "double_array":
        return [] if value is None else [float(v) for v in value]
    return value


class Gate:
    """A log throttle that costs one clock reading when closed (rclpy's ``throttle_duration_sec`` inspects the
    caller's frame on every call, ~0.2 ms, too much for a per-message warning under a flood)."""

    def __init__(self, period: float) -> None:
        self.period = period
        self._next = -math.inf
        self.suppressed = 0

    def open(self) -> bool:
        now = time.monotonic()
        if now < self._next:
            self.suppressed += 1
            return False
        self._next = now + self.period
        return True

    def suppressed_note(self) -> str:
        """`` (N more since the last)`` for the line about to be printed, and the count restarts."""
        count, self.suppressed = self.suppressed, 0
        return f" ({count} more like it since the last)" if count else ""


#: The one line a node without a model prints at start (``robot`` has no default, as MoveIt's move_group_name).
MISSING_ROBOT = "parameter robot is not set (it has no default): "


def robot_from_parameters(values: dict[str, Any]) -> Robot | None:
    """The model the ``robot``, ``robot_description``, ``base_link`` and ``tip_link`` parameters (the schema's
    ``robot_model`` group) name; None for ``robot: topic`` (a node that takes the model from a topic)."""
    if values["robot_description"]:
        base, tip = values["base_link"] or None, values["tip_link"] or None
        return robot_from_urdf(values["robot_description"], base, tip, "robot_description")
    if not values["robot"]:
        topic = "robot_description_topic" in values  # ik_node's: the usual choice on a real arm
        usual = "on a real arm set robot: topic (the URDF from robot_description_topic); else " if topic else ""
        raise RobotModelError(f"{MISSING_ROBOT}{usual}set robot to a built-in name or a model YAML / URDF path")
    if values["robot"] == "topic":
        if "robot_description_topic" not in values:
            raise RobotModelError("robot: topic is ik_node's (the model from robot_description_topic): give this node a model")
        return None
    return load_robot(values["robot"], values["base_link"] or None, values["tip_link"] or None)  # a URDF path needs them


def help_text(executable: str, section: Section, summary: str) -> str:
    """``--help``: usage, what the node does, and every parameter with its default, domain and unit."""
    return "\n".join(
        [
            f"usage: {executable} [--help] [--ros-args --params-file FILE -p NAME:=VALUE ...]",
            "",
            summary,
            "",
            "parameters (config/ik_node.yaml documents them; [runtime]: may change with `ros2 param set`):",
            section.help(),
        ]
    )


def make_executor(kind: str, context: Context | None = None) -> rclpy.executors.Executor:
    """``events``: rclpy's EventsExecutor (C++ event queue, ~3× less CPU at 1 kHz); ``single``: the classic one."""
    if kind == "events":
        from rclpy.experimental.events_executor import EventsExecutor

        return EventsExecutor(context=context)
    if kind == "single":
        return SingleThreadedExecutor(context=context)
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


@runtime_checkable
class Clocked(Protocol):
    """A node whose cycles the spin loop runs by deadline rather than by an rcl timer (IkNode)."""

    def own_the_clock(self) -> None: ...
    def cycle_deadline(self) -> float: ...
    def on_deadline(self, now: float) -> None: ...


#: Seconds between two looks of the spin loop at rclpy's ok() (a shut-down context ends the loop this late at most).
OK_PERIOD = 0.05


def spin(node: Node, executor_kind: str, stop: StopFlag) -> None:
    """Spin until a signal sets ``stop``, the context shuts down, or the node asks to exit.

    Short spin_once calls, not spin(): a Python signal handler only runs between them, and
    EventsExecutor.spin() does not return on a signal in this rclpy (measured: it busy-waits forever).
    A :class:`Clocked` node's cycles run from here, each spin_once waiting at most until the next is due;
    spun by any other executor, such a node keeps its rcl timer.

    rclpy's Python executors (``single``) restart their wait, and their walk over the ready entities from the
    first subscription, whenever spin_once's arguments change: a new float timeout each call let a twist flood
    starve the joint states (0.5 s gaps, 43 % of the cycles without a fresh state in bench/flood.py). So they
    get one :class:`rclpy.executors.TimeoutObject` whose value is updated, as rclpy's own
    spin_until_future_complete does: the walk goes on to the next ready entity, and a new wait uses the new value.
    """
    executor = make_executor(executor_kind, node.context)
    executor.add_node(node)
    clock = node if isinstance(node, Clocked) else None
    # the EventsExecutor (C++) takes a float; rclpy's Python executors the object (see above)
    holder = TimeoutObject(0.1) if isinstance(executor, SingleThreadedExecutor) else None
    if clock is not None:
        clock.own_the_clock()
    asked = -math.inf  # when rclpy's ok() was last asked: 0.8 µs a call, twice a 1 kHz cycle; every OK_PERIOD s
    try:
        while stop.raised is None and not getattr(node, "exit_requested", False):
            now = time.monotonic()
            if now - asked >= OK_PERIOD:
                if not ok(context=node.context):
                    break
                asked = now
            if clock is None:
                executor.spin_once(timeout_sec=0.1)
                continue
            # Each spin_once handles one event, so the deadline is looked at after every message, whatever
            # their rate; a deadline that did not move (a failed cycle) leaves timeout 0: messages still flow.
            deadline = clock.cycle_deadline()
            if now >= deadline:
                clock.on_deadline(now)
                deadline, now = clock.cycle_deadline(), time.monotonic()
            timeout = min(0.1, max(0.0, deadline - now))
            if holder is None:
                executor.spin_once(timeout_sec=timeout)
            else:
                holder.timeout = timeout
                executor.spin_once(timeout_sec=holder)  # type: ignore[arg-type]  # rclpy accepts it (see above)
    except ExternalShutdownException:
        pass
    finally:
        # Detach first: destroy_node() wakes the node's executor, and waking a shut-down EventsExecutor
        # can block forever (seen: sim_arm hung in destroy_node → _wake_executor until SIGKILLed).
        node.executor = None  # type: ignore[assignment]  # rclpy's setter takes None: removes it from the executor
        executor.shutdown(timeout_sec=0.5)


def wants_help(args: Sequence[str]) -> bool:
    """``-h`` or ``--help`` before any ``--ros-args``."""
    own = list(args[1:])
    if "--ros-args" in own:
        own = own[: own.index("--ros-args")]
    return "-h" in own or "--help" in own


def main_for(make_node: Callable[[], Node], args: Sequence[str] | None = None, *, help: Callable[[], str] | None = None) -> int:
    """``main`` of a node executable: init, build, spin, then close (finishing any recording) and shut down.

    ``--help`` prints ``help()`` and exits 0 before anything starts (no node, no recording).
    """
    argv = list(args) if args is not None else sys.argv
    if help is not None and wants_help(argv):
        print(help())
        return 0
    stop = StopFlag()
    stop.install()
    faulthandler.register(DUMP_SIGNAL, all_threads=True)  # a stop that hangs shows where (processes.stop_processes)
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except _rclpy.RCLError as error:  # e.g. an unparseable -p: rcl has logged the detail
        print(f"[gdls_ik] cannot start: bad --ros-args: {str(error).splitlines()[0]}", file=sys.stderr)
        return 2
    node = None
    code = 0
    try:
        node = make_node()
        spin(node, getattr(node, "executor_kind", "events"), stop)
    except (GdlsIkError, ParameterException) as error:  # bad model or parameters: say why, no traceback
        print(f"[gdls_ik] cannot start: {error}", file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if close is not None:
                close()  # the recording is finished first: what follows is only tidying up
        # rclpy's destroy_node has been seen to block forever in destroy_when_not_in_use (1 run in ~20 under
        # load) holding the GIL: a stopped node must leave promptly, so a watchdog thread that needs no GIL
        # (a Python timer never ran there: sim_arm stayed until SIGKILL) ends the process with its code.
        watchdog = Watchdog(
            SHUTDOWN_GRACE, code, f"[gdls_ik] rclpy did not finish shutting down within {SHUTDOWN_GRACE:g} s; exiting now\n"
        )
        faulthandler.dump_traceback_later(SHUTDOWN_GRACE * 0.9)  # where it hung, just before
        if node is not None:
            node.destroy_node()
        try_shutdown()
        watchdog.cancel()
        faulthandler.cancel_dump_traceback_later()
    return code


#: Seconds a node may take to tidy up after its recording is closed before the watchdog ends the process.
SHUTDOWN_GRACE = 3.0
