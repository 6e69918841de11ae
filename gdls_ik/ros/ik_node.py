"""``ik_node``: end-effector twists in, damped joint velocities out — a thin adapter over IkController.

Subscribes ``twist_cmd`` (Twist, or TwistStamped with ``twist_stamped: true``), ``~/target_pose`` (PoseStamped:
a pose target for the tool, :mod:`gdls_ik.control.pose_target`; the latest command, twist or pose, wins) and
``joint_states``; serves ``~/pause`` (std_srvs/SetBool: zeros with PAUSED while paused); publishes the command
of its ``command_interface`` — ``joint_velocity_cmd`` (Float64MultiArray in the model's joint order, what a
ros2_control JointGroupVelocityController takes on ``~/commands``), ``joint_position_cmd`` or
``joint_trajectory`` (:mod:`gdls_ik.ros.outputs`; switched at runtime without a jump,
:mod:`gdls_ik.ros.command_switch`) —, ``~/status`` each cycle (or every
``status_decimation``-th and on a change of code), ``~/markers`` (MarkerArray: the manipulability ellipsoid and
the most singular direction, :mod:`gdls_ik.ros.markers`) while something subscribes, and ``/diagnostics`` at
1 Hz, and records the run to MCAP.
Parameters: ``config/ik_node.yaml``; topics and behaviour: ``docs/nodes.md``.

A managed (lifecycle) node: *configure* checks the parameters, loads the robot model (or subscribes to
robot_description and awaits it) and opens the recording; *activate* starts the cycles' publishing;
*deactivate* publishes one stop (zeros, or the arm's positions held) and then nothing; *cleanup* finishes the
recording and drops the model; *shutdown* finishes it too. With ``autostart: true`` (the default) the node
configures and activates itself at start, as an unmanaged node would run; a transition out of order is refused
with the reason (:mod:`gdls_ik.ros.managed`).

    ik_node --ros-args --params-file config/ik_node.yaml --params-file config/tuned/irb2000.yaml

Subscriptions are raw: the inputs (:mod:`gdls_ik.ros.inputs`) decode the bytes the recorder stores, and
outputs are serialized once, published as bytes and recorded (:mod:`gdls_ik.ros.ik_recording`), so recording
adds no (de)serialization. What diagnostics say is decided in :mod:`gdls_ik.ros.diagnostics`, without ROS.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool
from visualization_msgs.msg import MarkerArray

from gdls_ik.control.command import twist_frames
from gdls_ik.control.config import IkConfig
from gdls_ik.control.controller import Counters, Cycle, IkController
from gdls_ik.control.schedule import CycleClock
from gdls_ik.control.status import StatusCode
from gdls_ik.exceptions import GdlsIkError
from gdls_ik.kinematics import Robot
from gdls_ik.recording.format import JOINT_VELOCITY_TOPIC
from gdls_ik.ros.command_switch import CommandOutputs
from gdls_ik.ros.description_topic import DescriptionTopic
from gdls_ik.ros.diagnostics import Diagnostics, NodeState
from gdls_ik.ros.diagnostics_publisher import DiagnosticsPublisher
from gdls_ik.ros.ik_recording import IkRecording, check_recordable
from gdls_ik.ros.inputs import WARN_EVERY, CommandInputs, Loaded
from gdls_ik.ros.managed import ManagedNode
from gdls_ik.ros.markers import MarkerPublisher
from gdls_ik.ros.msg_definitions import type_name
from gdls_ik.ros.outputs import CommandOutput
from gdls_ik.ros.recorder import RunRecorder
from gdls_ik.ros.runtime import Gate, declare, help_text, main_for, plain_value, robot_from_parameters
from gdls_ik.ros.status_publisher import StatusPublisher
from gdls_ik.schema import Section, default_schema

#: The node's parameters: the schema's ``ik_node`` section.
PARAMETERS: Section = default_schema()["ik_node"]
#: IK parameters that may change at runtime (validated as one set by IkConfig before use).
DYNAMIC = tuple(name for name in PARAMETERS.runtime() if name in IkConfig.parameter_names())


class IkNode(ManagedNode):
    """See the module docstring; all decisions are IkController's."""

    def __init__(self, *, overrides: dict[str, Any] | None = None, parameters: Section = PARAMETERS, **node_kwargs: Any) -> None:
        super().__init__("ik_node", **node_kwargs)
        self.active = False  # the cycles publish (lifecycle state active)
        values = declare(self, parameters, overrides)
        self.values = values
        config = self.config = IkConfig.from_parameters(values)
        # The frames a TwistStamped may name: the parameters, else the chain's first and tool links; and any
        # other link of the chain (the robot model's links, gdls_ik.control.command).
        self.base_frame, self.tool_frame = twist_frames(values)
        self.robot: Robot | None = None  # until the model is known (robot: topic waits for robot_description)
        self._robot_yaml = ""  # robot: topic: the model YAML of the description in use
        self.controller: IkController | None = None
        self._commands: CommandOutputs | None = None  # with the model
        self.executor_kind = values["executor"]
        self._schedule = CycleClock(1.0 / config.rate_hz, trigger_on_twist=values["trigger"] == "twist")
        self._stamped = bool(values["twist_stamped"])
        self._twist_type = TwistStamped if self._stamped else Twist
        self.inputs = CommandInputs(self._stamped, lambda text: self.get_logger().warning(text))
        self._internal_gate = Gate(WARN_EVERY)

        self.command_interface = str(values["command_interface"])
        # ~/status and ~/markers go out only while something subscribes (the recording keeps every status)
        self._status_pub = StatusPublisher(self, int(values["status_decimation"]))
        self._markers = MarkerPublisher(self, self.base_frame)
        depth = self._depth = int(values["qos_depth"])
        self._twist_sub = self.create_subscription(self._twist_type, "twist_cmd", self._on_twist, depth, raw=True)
        self._state_sub = self.create_subscription(JointState, "joint_states", self._on_joint_state, depth, raw=True)
        self._pose_sub = self.create_subscription(PoseStamped, "~/target_pose", self._on_pose, depth, raw=True)
        self._pause_request: bool | None = None  # taken by the next cycle (the cycle owns the controller)
        self.create_service(SetBool, "~/pause", self._on_pause)

        self.recording = IkRecording(self, values)  # its metadata: the parameters in effect when it starts
        self.diagnostics = Diagnostics()
        self._diagnostics_out = DiagnosticsPublisher(self, self.diagnostics)
        self._timer = self.create_timer(1.0 / config.rate_hz, self._on_timer)
        self._own_clock = False  # True once the spin loop drives the cycles (own_the_clock)
        self.create_timer(float(values["diagnostics_period"]), self._on_diagnostics)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._descriptions: DescriptionTopic | None = None  # robot: topic, once configured
        self.recording_required = bool(values["recording.required"])
        if values["autostart"]:  # as an unmanaged node: a failure to configure stops the start (main_for: exit 2)
            self.autostart()

    # -- the lifecycle ------------------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Parameters checked, the model loaded (or awaited on robot_description_topic), the recording opened."""
        try:
            values = self.values
            self.config = self.config.validated()
            if self.recording_required:
                check_recordable(values)
            self.recording.prepare()
            robot = robot_from_parameters(values)
            if robot is not None:
                self._start_model(robot)
            else:  # robot: topic — robot_state_publisher's latched description, whenever it comes
                self._descriptions = DescriptionTopic(self, values)
        except Exception as error:  # noqa: BLE001 - rclpy drops a transition callback's exception unlogged
            return self.failed("configure", error)
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active = True
        self.get_logger().info("active: publishing every cycle")
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """One stop (the velocity controller holds the last command), then nothing."""
        self._last_stop()
        self.recording.record_pending()
        self.get_logger().info("inactive: one stop published, then nothing")
        return TransitionCallbackReturn.SUCCESS

    def _last_stop(self) -> None:
        """Publishing ends: one stop (recorded), and the cycles publish nothing from now on."""
        self.active = False
        command = self._stop()
        if self.controller is not None:  # the arm was sent a stop: an activate ramps up from it
            self.controller.stopped()
        if command is not None and self._output is not None:
            self.recording.keep(self._output.topic, command, time.time_ns())

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """The recording finished, the model and its outputs dropped: back to unconfigured."""
        self.close()  # the description listener and its worker stopped too: a new configure starts new ones
        self._descriptions = None
        if self._commands is not None:
            self._commands.close()
        self.robot, self.controller, self._commands, self._robot_yaml = None, None, None, ""
        self.recording.reset()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self.active:
            self.on_deactivate(state)
        self.close()
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active = False
        self.close()
        return TransitionCallbackReturn.SUCCESS

    @property
    def _output(self) -> CommandOutput | None:
        """The command output in use."""
        return self._commands.current if self._commands is not None else None

    @property
    def recorder(self) -> RunRecorder | None:
        """The run's recorder while recording."""
        return self.recording.recorder

    @property
    def recorder_path(self) -> Path | None:
        """The run's first file (it stays known after close)."""
        return self.recording.path

    @property
    def messages_received(self) -> int:
        """Raw twist and joint state messages received, decodable or not."""
        return self.inputs.received

    def _start_model(self, robot: Robot, robot_yaml: str | None = None) -> None:
        """Control (and record) with ``robot`` (whose :meth:`Robot.to_yaml` is ``robot_yaml``, if known) from now on."""
        config, values = self.config, self.values
        # the model is the node's only once the parameters fit it (else robot: topic waits for one they fit)
        controller = IkController(robot, config, base_frame=self.base_frame, tool_frame=self.tool_frame)
        self._commands = CommandOutputs(self, self.command_interface, robot, 1.0 / config.rate_hz, self.recording)
        self.robot, self.controller = robot, controller
        if values["recording.enabled"]:
            self._start_recording(robot_yaml or robot.to_yaml())
        where = f", recording to {self.recorder.path}" if self.recorder else ", not recording"
        self.get_logger().info(
            f"{robot.name} ({robot.dof} joints), {config.method} lambda_max={config.lambda_max:g} "
            f"epsilon={config.epsilon:g} max_joint_velocity={config.max_joint_velocity:g}, {config.rate_hz:g} Hz, "
            f"{self.command_interface} commands{where}"
        )

    def _take_description(self, loaded: Loaded) -> None:
        """On the control thread, a parsed description: the first one starts control; a newer one replaces the
        model only if its joints are the same (a changed arm under a running node is refused), and is nothing
        new if its model is the one in use (a latched description published again). What is said about it is
        throttled (:meth:`DescriptionTopic.say`)."""
        assert self._descriptions is not None
        say = self._descriptions.say
        if isinstance(loaded, str):
            say("not used", f"robot_description not used: {loaded}")
            return
        robot, robot_yaml = loaded
        if self.robot is None:
            try:
                self._start_model(robot, robot_yaml)
                self._robot_yaml = robot_yaml
            except GdlsIkError as error:
                say("not used", f"robot_description not used: {error}")
        elif robot_yaml == self._robot_yaml:
            return
        elif robot.joint_names == self.robot.joint_names:
            assert self.controller is not None and self._commands is not None
            try:
                self.controller.use_robot(robot)  # the loop state carries on: no step to zero while moving
            except GdlsIkError as error:
                say("not used", f"newer robot_description not used: {error}")
                return
            self.robot, self._robot_yaml = robot, robot_yaml
            self._commands.use(robot)
            say("taken", f"newer robot_description taken: {robot.name}, same joints (the recording keeps the first)", error=False)
        else:
            say(
                "refused",
                f"newer robot_description refused: its joints {list(robot.joint_names)} differ from "
                f"{list(self.robot.joint_names)}; restart ik_node for another arm",
            )

    def _start_recording(self, robot_yaml: str) -> None:
        assert self.robot is not None and self._output is not None  # recording starts with the model
        topics: dict[str, tuple[str, type]] = {
            "twist_cmd": (self._twist_sub.topic_name, self._twist_type),
            "joint_states": (self._state_sub.topic_name, JointState),
            "target_pose": (self._pose_sub.topic_name, PoseStamped),
            self._output.topic: (self._output.publisher.topic_name, self._output.message_type),
            "status": (self._status_pub.topic_name, Float64MultiArray),
            "markers": (self._markers.output.topic_name, MarkerArray),
            "diagnostics": (self._diagnostics_out.publisher.topic_name, DiagnosticArray),
            # each cycle's q̇, whatever the interface: one series for the review across interface switches
            "joint_velocity": (self.resolve_topic_name(JOINT_VELOCITY_TOPIC), Float64MultiArray),
        }
        self.recording.start(self.robot, robot_yaml, topics, self._depth)

    # -- callbacks: O(1), none may raise (a message must never kill the node nor delay the cycle) ------------
    # They keep the bytes and the arrival time; the cycle decodes what it uses (gdls_ik.control.schedule says
    # when it runs, also from here when the timer is stuck behind a backlog of messages).
    def _on_twist(self, data: bytes) -> None:
        now, wall = time.monotonic(), time.time_ns()
        self.inputs.twist_arrives(data, now)
        self.recording.keep("twist_cmd", data, wall)
        if self._schedule.message_arrives(now, is_twist=True):
            self._run_cycle(now, by_twist=True)

    def _on_pose(self, data: bytes) -> None:
        now, wall = time.monotonic(), time.time_ns()
        self.inputs.pose_arrives(data, now)
        self.recording.keep("target_pose", data, wall)
        if self._schedule.message_arrives(now):
            self._run_cycle(now)

    def _on_pause(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        """Pause or resume from the next cycle on (the cycle applies it: the controller is the cycle's alone)."""
        if self.controller is None:
            response.success = False
            if self._descriptions is not None:  # robot: topic, configured
                why = f"robot: topic waits on {self.values['robot_description_topic']}"
            elif self.values["robot_description"]:
                why = "the robot_description parameter's URDF is loaded at configure"
            else:
                why = f"robot: {self.values['robot']} is loaded at configure"
            response.message = (
                f"not paused: no robot model yet (lifecycle state {self.lifecycle_state}; {why}); nothing is "
                "commanded until one is loaded"
            )
            return response
        self._pause_request = bool(request.data)
        response.success = True
        response.message = (
            "paused: zeros every cycle, twists and pose targets ignored (counted)"
            if request.data
            else "resumed: the next command starts from the current joint state, ramping up from zero"
        )
        self.get_logger().info(response.message)
        return response

    def _on_joint_state(self, data: bytes) -> None:
        now, wall = time.monotonic(), time.time_ns()
        self.inputs.state_arrives(data, now)
        self.recording.keep("joint_states", data, wall)
        if self._schedule.message_arrives(now):
            self._run_cycle(now)

    def _on_timer(self) -> None:
        now = time.monotonic()
        if self._schedule.timer_fires(now):
            self._run_cycle(now)

    # -- the clock, when gdls_ik.ros.runtime.spin drives it (spun by another executor, the rcl timer does) ----
    def own_the_clock(self) -> None:
        """The spin loop runs the cycles by :meth:`cycle_deadline`; the rcl timer stops. Its timer thread's
        wake-ups (every tick, or every reset while twists stream) cost ~5 % of a core at 1 kHz."""
        self._timer.cancel()
        self._own_clock = True

    def cycle_deadline(self) -> float:
        """Monotonic time at which the next cycle is due."""
        return self._schedule.deadline()

    def on_deadline(self, now: float) -> None:
        """The loop reached :meth:`cycle_deadline`: the timer's job. Never raises (the loop must go on)."""
        try:
            self._on_timer()
        except Exception as error:  # noqa: BLE001
            self._internal_error(error, "cycle skipped")

    # -- the cycle ------------------------------------------------------------------------------------------
    def _run_cycle(self, now: float, by_twist: bool = False) -> None:
        self._schedule.ran(now, by_twist)
        if by_twist and not self._own_clock:  # the timer next fires a period from now, not between twists
            self._timer.reset()
        if not self.active:  # unconfigured or inactive: nothing published; what arrived is still recorded
            self.recording.record_pending()
            return
        wall = time.time_ns()
        try:
            loaded = self._descriptions.take() if self._descriptions is not None else None
            if loaded is not None:
                self._take_description(loaded)
            if self.controller is not None:  # else the inputs wait in their buffers for the model
                request, self._pause_request = self._pause_request, None
                if request is not None:  # before the inputs: those received while paused are ignored
                    self.controller.pause(request)
                self.inputs.apply(self.controller)
                if self._commands is not None and self._commands.pending:  # at the cycle boundary
                    self._commands.switch(self.controller.measured(now), wall)
        except Exception as error:  # noqa: BLE001 - the cycle still runs (on the inputs it had)
            self._internal_error(error)
        self._cycle(now, wall)  # publishes, whatever fails inside
        try:
            self.recording.record_pending()  # after the outputs: recording stays out of the latency
        except Exception as error:  # noqa: BLE001
            self._internal_error(error)

    def _cycle(self, now: float, wall: int) -> None:
        """One cycle at monotonic time ``now``; its outputs are recorded at ``wall`` (ns), the instant the
        inputs were sampled, so the recording shows what the node knew when it decided."""
        cycle: Cycle | None = None
        command: bytes | None = None
        if self.controller is None or self._output is None:  # no model yet: nothing to command, say why
            if self._status_pub.read:
                self._status_pub.publish(self._status_pub.waiting)
            self.diagnostics.window.codes[StatusCode.NO_ROBOT_MODEL] += 1
            return
        status: bytes | None = None
        try:
            cycle = self.controller.cycle(now)  # never raises: zeros with INTERNAL_ERROR if anything failed inside
            measured = self.controller.measured(now) if self._output.needs_positions else None
            command = self._output.publish(cycle.qdot, measured)  # first: what latency is about
            if cycle.code == StatusCode.INTERNAL_ERROR:
                self._internal_error(self.controller.last_error, "stopped")
            if self._status_pub.due(cycle.code, cycle.status):
                status = self._status_pub.encode(cycle.status)
        except Exception as error:  # noqa: BLE001 - belt and braces: the velocity controller holds the last command
            self._internal_error(error, "stopped")
            cycle, status = None, self._status_pub.error
            self._status_pub.forget()  # the next cycle's status is a change: published
            if command is None:
                command = self._stop()
        if status is not None and self._status_pub.read:
            self._status_pub.publish(status)
        if self.recorder is not None:  # recorded with the cycle's inputs once it has published (record_pending)
            if command is not None:
                self.recording.keep(self._output.topic, command, wall)
            if cycle is not None:  # the q̇ behind the command (position/trajectory commands are positions)
                if command is not None and self._output.interface == "velocity":  # the command's very bytes
                    self.recording.keep("joint_velocity", command, wall)
                else:
                    self.recording.keep("joint_velocity", self._output.velocities(cycle.qdot), wall)
            if status is not None:
                self.recording.keep("status", status, wall)
        if cycle is not None:
            self.diagnostics.window.observe(cycle)
            if self._markers.due(now):
                try:
                    markers = self._markers.publish(cycle, self.controller, wall)
                    if markers is not None:
                        self.recording.keep("markers", markers, wall)
                except Exception as error:  # noqa: BLE001 - a drawing must never stop the loop
                    self._internal_error(error, "markers skipped")

    def _stop(self) -> bytes | None:
        """A stop, whatever failed: zero velocities, or the arm's positions held."""
        try:
            if self._output is None or self.controller is None:
                return None
            return self._output.publish_stop(self.controller.measured(time.monotonic()))
        except Exception as error:  # noqa: BLE001 - the last resort must not raise either
            self._internal_error(error, "no stop could be published")
            return None

    # -- diagnostics --------------------------------------------------------------------------------------
    def _on_diagnostics(self) -> None:
        try:
            self._publish_diagnostics()
        except Exception as error:  # noqa: BLE001
            self._internal_error(error)

    def _publish_diagnostics(self) -> None:
        self._status_pub.recount()  # should a matched event go missing
        self._markers.output.recount()
        waiting = self._descriptions.topic if self.robot is None and self._descriptions is not None else ""
        state = NodeState(
            config=self.config,
            counters=self.controller.counters if self.controller is not None else Counters(),
            lifecycle_state=self.lifecycle_state,
            paused=self.controller.paused if self.controller is not None else False,
            recording=self.recording.note,
            recording_required=self.recording_required,
            recording_dropped=self.recording.dropped_total,
            waiting_for=waiting,
        )
        problems = self._diagnostics_out.twist_type_problems(
            self._twist_sub.topic_name, type_name(self._twist_type), self._stamped
        )
        report = self.diagnostics.report(state, problems)
        data = self._diagnostics_out.publish(report, self.robot.name if self.robot is not None else "")
        self.recording.record("diagnostics", data)

    # -- parameters ---------------------------------------------------------------------------------------
    def _on_set_parameters(self, parameters: Sequence[Parameter]) -> SetParametersResult:
        """IK parameters as one set (IkConfig's checks), and ``command_interface`` (switched at the next cycle):
        all taken, or none."""
        changes = {p.name: plain_value(PARAMETERS[p.name], p.value) for p in parameters if p.name in DYNAMIC}
        interface = next((p.value for p in parameters if p.name == "command_interface"), None)
        if not changes and interface is None:
            return SetParametersResult(successful=True)
        commands = self._commands
        before = commands.requested if commands is not None else None
        try:
            if interface is not None:
                PARAMETERS["command_interface"].check(interface)
                if commands is not None:
                    commands.request(interface)  # its publisher made now, outside the cycle
            config = self.config.with_parameters(changes)
            if self.controller is not None:
                self.controller.configure(config)
        except GdlsIkError as error:
            if commands is not None:
                commands.requested = before
            return SetParametersResult(successful=False, reason=str(error))
        self.config = config
        if interface is not None:
            changes["command_interface"] = self.command_interface = str(interface)
            if commands is not None and self.controller is not None and not self.active and commands.pending:
                commands.switch(None, None)  # nothing moves: switched now, no stop
        self.values.update(changes)  # in effect: what a recording started from now on says it ran with
        self.recording.parameters_changed()
        self.get_logger().info("parameters changed: " + ", ".join(f"{k}={v}" for k, v in changes.items()))
        return SetParametersResult(successful=True)

    # -- housekeeping -------------------------------------------------------------------------------------
    def _internal_error(self, error: BaseException | None, consequence: str = "message dropped") -> None:
        gate = self._internal_gate
        if gate.open():
            self.get_logger().error(f"internal error ({consequence}): {error!r}" + gate.suppressed_note())

    def close(self) -> None:
        """Finish the recording (summary and footer); called on SIGINT/SIGTERM. Inputs received since the last
        cycle are recorded first: nothing the node received is missing from its recording. An active node sends
        one stop first: a signal ends it without a lifecycle transition, and the velocity controller would hold
        the last command."""
        try:
            if self.active:
                self._last_stop()
            self.recording.record_pending()
        except Exception as error:  # noqa: BLE001 - the recording must still be finished
            self._internal_error(error)
        if self._descriptions is not None:
            self._descriptions.close()
        self.recording.close()


def main(args: Sequence[str] | None = None) -> int:
    summary = (__doc__ or "").strip().split("\n\n")[0].replace("``", "")
    return main_for(IkNode, args, help=lambda: help_text("ik_node", PARAMETERS, summary))


if __name__ == "__main__":
    raise SystemExit(main())
