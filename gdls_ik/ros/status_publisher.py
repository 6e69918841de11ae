"""ik_node's ``~/status``: each cycle's status values (:data:`gdls_ik.control.status.STATUS_FIELDS`) as a
std_msgs/Float64MultiArray — every ``status_decimation``-th cycle and on each change of code or command kind — sent while
something subscribes (the recording keeps every status either way).

Statuses are serialized by hand (:class:`gdls_ik.messages.cdr.Float64ArrayEncoder`: the bytes rclpy would
produce, ~15× cheaper). Two are made once: what a cycle says when even building its messages failed
(INTERNAL_ERROR), and while no robot model is known (NO_ROBOT_MODEL).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from gdls_ik.control.status import STATUS_FIELDS, STATUS_LABEL, StatusCode, pack_status
from gdls_ik.messages.cdr import Float64ArrayEncoder
from gdls_ik.ros.watched import WatchedPublisher

_KIND = STATUS_FIELDS.index("command_kind")


def _fixed(encoder: Float64ArrayEncoder, code: StatusCode) -> bytes:
    nothing = np.zeros(6)
    return encoder.encode(pack_status(code, nothing, nothing, 0.0, 0.0, 1.0))


class StatusPublisher(WatchedPublisher):
    """``~/status`` of a node; :meth:`due` says whether a cycle sends its status."""

    def __init__(self, node: Node, every: int) -> None:
        super().__init__(node, Float64MultiArray, "~/status")
        self._encoder = Float64ArrayEncoder(len(STATUS_FIELDS), STATUS_LABEL)
        self.every = every
        self._countdown = 0  # cycles until the next status is due
        self._code: StatusCode | None = None  # the code of the last status sent
        self._kind: float | None = None  # and its command kind
        self.error = _fixed(self._encoder, StatusCode.INTERNAL_ERROR)
        self.waiting = _fixed(self._encoder, StatusCode.NO_ROBOT_MODEL)

    def encode(self, values: Sequence[float] | NDArray[np.float64]) -> bytes:
        return self._encoder.encode(values)

    def due(self, code: StatusCode, status: Sequence[float]) -> bool:
        """Whether this cycle publishes its status: every ``every``-th cycle, and on a new code or command kind
        (``status``: the cycle's values), so that every status in between is the last one's (what the replay
        of a recording takes for the cycles without one)."""
        self._countdown -= 1
        kind = status[_KIND]
        if self._countdown <= 0 or code != self._code or kind != self._kind:
            self._countdown = self.every
            self._code, self._kind = code, kind
            return True
        return False

    def forget(self) -> None:
        """The next status is a change (published): after a cycle that failed."""
        self._code = self._kind = None
