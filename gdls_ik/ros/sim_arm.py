"""``sim_arm``: a kinematic arm that follows ``joint_velocity_cmd``, ``joint_position_cmd`` or ``joint_trajectory``
(whichever command interface ik_node runs) and publishes ``joint_states`` and ``ee_pose``.

Integration, limits and its own command timeout are :class:`gdls_ik.simulation.arm.SimulatedArm`'s; this node
converts messages and runs it at ``rate_hz``.

    sim_arm --ros-args -p robot:=irb2000 -p "initial_positions:=[0.0, 0.2618, -1.5708, 0.0, 0.15, 0.0]"
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator, Sequence
from typing import Any

from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from gdls_ik.control.joint_state import JointStateMatcher
from gdls_ik.exceptions import InvalidInputError
from gdls_ik.ros.conversions import pose_message, stamp
from gdls_ik.ros.runtime import declare, help_text, main_for, robot_from_parameters
from gdls_ik.schema import Section, default_schema
from gdls_ik.simulation.arm import SimulatedArm

#: The node's parameters: the schema's ``sim_arm`` section.
PARAMETERS: Section = default_schema()["sim_arm"]


class SimArmNode(Node):
    def __init__(self, *, overrides: dict[str, Any] | None = None, parameters: Section = PARAMETERS, **node_kwargs: Any) -> None:
        super().__init__("sim_arm", **node_kwargs)
        values = declare(self, parameters, overrides)
        robot = robot_from_parameters(values)
        assert robot is not None  # robot: topic is ik_node's only (robot_from_parameters refuses it here)
        self.robot = robot
        home = robot.home if robot.home is not None else [0.0] * robot.dof
        q0 = values["initial_positions"] or [float(v) for v in home]
        self.arm = SimulatedArm(robot, q0, command_timeout=values["command_timeout"])
        self.executor_kind = values["executor"]
        self._base_frame = values["base_frame"]
        self._state_pub = self.create_publisher(JointState, "joint_states", 10)
        self._pose_pub = self.create_publisher(PoseStamped, "ee_pose", 10)
        self._state = JointState(name=list(robot.joint_names))
        # Every command interface ik_node offers (gdls_ik.control.interfaces): the last message of any wins.
        self.create_subscription(Float64MultiArray, "joint_velocity_cmd", self._on_command, 10)
        self.create_subscription(Float64MultiArray, "joint_position_cmd", self._on_position, 10)
        self.create_subscription(JointTrajectory, "joint_trajectory", self._on_trajectory, 10)
        self._matcher = JointStateMatcher(robot.joint_names)
        self._period = 1.0 / float(values["rate_hz"])
        self.create_timer(1.0 / float(values["rate_hz"]), self._on_timer)
        self.get_logger().info(f"{robot.name} at q = {[round(float(v), 4) for v in self.arm.q]}, {values['rate_hz']:g} Hz")

    def _on_command(self, message: Float64MultiArray) -> None:
        with self._guarded("command"):
            self.arm.command(message.data, time.monotonic())

    def _on_position(self, message: Float64MultiArray) -> None:
        with self._guarded("position command"):
            self.arm.command_position(message.data, self._period, time.monotonic())

    def _on_trajectory(self, message: JointTrajectory) -> None:
        with self._guarded("trajectory"):
            if len(message.points) != 1:
                raise InvalidInputError(f"a streamed trajectory has one point, got {len(message.points)}")
            point = message.points[0]
            target = self._matcher.positions(list(message.joint_names), list(point.positions))
            horizon = point.time_from_start.sec + point.time_from_start.nanosec * 1e-9
            self.arm.command_position(target, horizon, time.monotonic())

    @contextlib.contextmanager
    def _guarded(self, what: str) -> Iterator[None]:
        try:
            yield
        except InvalidInputError as error:
            self.get_logger().warning(f"rejected {what}: {error}", throttle_duration_sec=1.0)
        except Exception as error:  # noqa: BLE001 - a message must never kill the node
            self.get_logger().error(f"internal error: {error!r}", throttle_duration_sec=1.0)

    def _on_timer(self) -> None:
        try:
            q, qdot = self.arm.step(time.monotonic())
            now = time.time_ns()
            self._state.header.stamp = stamp(now)
            self._state.position = q.tolist()
            self._state.velocity = qdot.tolist()
            self._state_pub.publish(self._state)
            pose, _ = self.robot.forward_and_jacobian(q)
            self._pose_pub.publish(pose_message(pose, self._base_frame, now))
        except Exception as error:  # noqa: BLE001
            self.get_logger().error(f"internal error: {error!r}", throttle_duration_sec=1.0)


def main(args: Sequence[str] | None = None) -> int:
    summary = (__doc__ or "").strip().split("\n\n")[0].replace("``", "")
    return main_for(SimArmNode, args, help=lambda: help_text("sim_arm", PARAMETERS, summary))


if __name__ == "__main__":
    raise SystemExit(main())
