"""ik_node's parameter changes as a recording holds them: ``/parameter_events`` (rcl_interfaces/ParameterEvent).

A recording's ``ik_parameters`` metadata are the values in effect when it started; a change while it records is
a ParameterEvent from the node. The messages come decoded by the caller's reader (``mcap_ros2``'s, by the
channel's schema: a nested message no decoder of ours reads); this module says which are ik_node's and what
each changed value is.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

#: The message type of the channel.
PARAMETER_EVENT_TYPE = "rcl_interfaces/msg/ParameterEvent"
#: The end of the name of the node whose events are ik_node's (whatever its namespace or a remap's prefix).
IK_NODE_SUFFIX = "ik_node"


#: rcl_interfaces/ParameterType → the ParameterValue field holding it (5–9 the arrays).
_FIELDS = {
    1: "bool_value",
    2: "integer_value",
    3: "double_value",
    4: "string_value",
    5: "byte_array_value",
    6: "bool_array_value",
    7: "integer_array_value",
    8: "double_array_value",
    9: "string_array_value",
}


def parameter_value(value: Any) -> Any:
    """A decoded rcl_interfaces/ParameterValue as Python: bool, int, float or str; arrays as lists; None unset."""
    kind = int(value.type)
    if kind not in _FIELDS:
        return None
    found = getattr(value, _FIELDS[kind])
    return list(found) if kind >= 5 else found


def node_changes(messages: Iterable[tuple[float, Any]], node: str = "") -> list[tuple[float, str, Any]]:
    """``(t, name, value)`` for each parameter the recording node changed, in time order; ``messages``: (time,
    decoded ParameterEvent). ``node``: its fully qualified name (the recording's ``node`` metadata): every
    ik_node on the graph publishes on ``/parameter_events``, and another's changes are not this run's. Without
    it (a recording older than that key), a node whose name ends with :data:`IK_NODE_SUFFIX`."""
    changes = []
    for t, message in sorted(messages, key=lambda m: m[0]):
        if of_node(message, node):
            changes += [(t, p.name, parameter_value(p.value)) for p in message.changed_parameters]
    return changes


def of_node(message: Any, node: str) -> bool:
    """Whether the decoded ParameterEvent ``message`` is the recording node's (see :func:`node_changes`)."""
    name = str(message.node)
    return name == node if node else name.endswith(IK_NODE_SUFFIX)
