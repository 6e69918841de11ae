"""``robot: topic``: the robot model from robot_state_publisher's latched description on
``robot_description_topic``, received by a listener process (:mod:`gdls_ik.ros.description_listener`: a huge
description never enters the node's process), parsed by the worker process of
:class:`gdls_ik.ros.inputs.DescriptionLoader` (off the control thread) and taken by a cycle
(:meth:`DescriptionTopic.take`).

Anyone on the graph can publish the topic: what the node says about a description goes through a throttle per
kind of line (:meth:`DescriptionTopic.say`: not used, refused for its joints, taken as the newer model; a line
a ``WARN_EVERY`` at most of each, with the count of those held back), so a flood of descriptions costs the
cycle a clock reading each, not a log call, and a flood of one kind does not hide a line of another."""

from __future__ import annotations

from typing import Any

from rclpy.node import Node

from gdls_ik.ros.description_listener import DescriptionListener
from gdls_ik.ros.inputs import WARN_EVERY, DescriptionLoader, Loaded
from gdls_ik.ros.runtime import Gate


class DescriptionTopic:
    """The listener (latched: the description published before the node started arrives too) and its loader."""

    def __init__(self, node: Node, values: dict[str, Any]) -> None:
        self.loader = DescriptionLoader(values["base_link"] or None, values["tip_link"] or None)
        self.topic = node.resolve_topic_name(str(values["robot_description_topic"]))
        self._node = node
        self._gates: dict[str, Gate] = {}
        try:
            self.listener = DescriptionListener(
                self.topic,
                node.context.get_domain_id(),
                node.get_name(),
                node.get_namespace(),
                self._on_description,
                self._refused,
                node.get_logger().error,
            )
        except BaseException:  # the listener could not start (no process, no descriptor): the worker goes too
            self.loader.close()
            raise
        node.get_logger().info(f"waiting for the robot model on {self.topic} (status NO_ROBOT_MODEL until then)")

    def _on_description(self, data: bytes) -> None:
        refused = self.loader.offer(data)  # handed to the worker, or refused at once (too large)
        if refused is not None:
            self._refused(refused)

    def _refused(self, reason: str) -> None:
        self.say("not used", f"robot_description not used: {reason}")

    def say(self, kind: str, text: str, error: bool = True) -> None:
        """``text`` logged (an error, else info) unless a line of ``kind`` went out within ``WARN_EVERY``; from
        the listener's thread or the cycle's (a race of the two may let a second line through: harmless)."""
        gate = self._gates.get(kind)
        if gate is None:
            gate = self._gates[kind] = Gate(WARN_EVERY)
        if gate.open():
            logger = self._node.get_logger()
            if error:  # one call site a severity: rclpy refuses a site that changes it (ValueError)
                logger.error(text + gate.suppressed_note())
            else:
                logger.info(text + gate.suppressed_note())

    def take(self) -> Loaded | None:
        """A description the worker has parsed (a model, or why not), if one is ready."""
        return self.loader.take()

    def close(self) -> None:
        """The listener and the worker stopped (the node ends, or a managed node's cleanup)."""
        self.listener.close()
        self.loader.close()
