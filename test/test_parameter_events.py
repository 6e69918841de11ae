"""Which parameter changes on ``/parameter_events`` are the recording ik_node's: every node on the graph
publishes there, so a second ik_node's (another arm's, ``/right/ik_node``) must not become this run's Δ."""

from __future__ import annotations

from rcl_interfaces.msg import Parameter, ParameterEvent, ParameterType, ParameterValue

from gdls_ik.recording.parameter_events import node_changes


def event(node: str, value: float) -> ParameterEvent:
    changed = Parameter(name="max_joint_velocity", value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value))
    return ParameterEvent(node=node, changed_parameters=[changed])


def test_the_recording_node_s_changes_only_when_its_name_is_known():
    messages = [(1.0, event("/right/ik_node", 0.3)), (2.0, event("/ik_node", 0.5)), (3.0, event("/sim_arm", 9.0))]
    assert node_changes(messages, "/ik_node") == [(2.0, "max_joint_velocity", 0.5)]
    assert node_changes(messages, "/right/ik_node") == [(1.0, "max_joint_velocity", 0.3)]
    assert node_changes(messages, "/arm_ik") == []  # a renamed node: its own name, whatever its suffix
    # a recording without the node's name (older than that metadata key): every *ik_node
    assert [c[2] for c in node_changes(messages)] == [0.3, 0.5]
