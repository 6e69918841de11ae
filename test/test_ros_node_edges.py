"""ik_node in-process, its cycles run at chosen instants: a reactivation ramps up from the deactivate's stop, a
robot_description the parameters do not fit leaves it waiting, the recording queue's drops reach diagnostics,
and closing an active node (a signal) sends a stop first.

The node stamps each arrival with ``time.monotonic()`` and the tests run the cycles at instants of their own, so
:func:`simulated_clock` gives the node's module a monotonic clock the test sets: a twist's age is then the
test's, whatever the machine's uptime (a clock starting at 1000 s met a real one below it on a freshly booted
machine: every twist was 300 s old and timed out)."""

from __future__ import annotations

import time

import numpy as np
import pytest
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from gdls_ik.ros import ik_node
from gdls_ik.ros.conversions import twist_message
from gdls_ik.ros.ik_node import IkNode

NAMES = ["joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6"]
GENERIC = [0.3, 0.4, -1.2, 0.5, 0.9, -0.4]
TWIST = [0.05, -0.02, 0.03, 0.05, 0.0, -0.1]
ACCELERATION, PERIOD = 5.0, 0.01


class SimulatedClock:
    """``monotonic()`` is ``now``, which the test advances; ``time_ns()`` stays the real one (the recording's)."""

    def __init__(self, start: float) -> None:
        self.now = start

    def monotonic(self) -> float:
        return self.now

    time_ns = staticmethod(time.time_ns)


@pytest.fixture
def clock(monkeypatch: pytest.MonkeyPatch) -> SimulatedClock:
    """ik_node's ``time`` module replaced, for that module alone, by a clock the test sets."""
    simulated = SimulatedClock(1000.0)
    monkeypatch.setattr(ik_node, "time", simulated)
    return simulated


def test_reactivation_ramps_up_from_the_stop_deactivate_published(ros, clock):
    overrides = {
        "robot": "irb2000",
        "rate_hz": 1 / PERIOD,
        "max_joint_acceleration": ACCELERATION,
        "recording.enabled": False,
    }
    node = ros.add(IkNode(overrides=overrides, **ros.kwargs()))
    node.own_the_clock()  # the cycles run only when this test says
    assert node._output is not None
    publisher = node._output.publisher
    sent: list[np.ndarray] = []
    publish = publisher.publish
    publisher.publish = lambda data: (sent.append(np.array(deserialize_message(data, Float64MultiArray).data)), publish(data))
    state = serialize_message(JointState(name=NAMES, position=GENERIC))
    twist = serialize_message(twist_message(TWIST))

    def cycles(count: int) -> None:
        for _ in range(count):
            node._on_joint_state(state)
            node._on_twist(twist)
            clock.now += PERIOD
            node._run_cycle(clock.now)

    cycles(200)  # up to speed
    speed = np.abs(sent[-1]).max()
    assert speed > 3 * ACCELERATION * PERIOD  # several ramp steps above zero
    sent.clear()
    assert node.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
    assert len(sent) == 1 and not sent[0].any()  # one stop
    cycles(5)
    assert len(sent) == 1  # then nothing
    assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
    sent.clear()
    cycles(3)
    # the arm was sent zeros: the first command after activating is one ramp step from zero
    assert np.abs(sent[0]).max() <= 2 * ACCELERATION * PERIOD + 1e-9


def test_a_description_the_parameters_do_not_fit_leaves_the_node_waiting_for_one_they_fit(ros, clock):
    """A 6-entry nullspace.posture: a 7-joint description is refused, and the 6-joint one after it is taken."""
    from gdls_ik.kinematics import load_robot

    posture = [0.0] * 6
    overrides = {"robot": "topic", "nullspace.objective": "posture", "nullspace.posture": posture, "recording.enabled": False}
    node = ros.add(IkNode(overrides=overrides, **ros.kwargs()))
    node.own_the_clock()
    assert node._descriptions is not None
    for robot in (load_robot("iiwa14"), load_robot("irb2000")):
        node._descriptions.loader._ready = (robot, robot.to_yaml())  # as the worker would hand it over
        node._run_cycle(clock.now)
    assert node.controller is not None and node.robot is not None and node.robot.name == "irb2000"


def test_messages_the_recording_backlog_dropped_are_in_diagnostics(ros, clock, tmp_path, monkeypatch):
    """More messages between two cycles than the backlog holds (here 2): the oldest are dropped, counted in
    recording_dropped_total, and make the period a WARN."""
    import collections

    from diagnostic_msgs.msg import DiagnosticArray

    from gdls_ik.ros import ik_recording

    overrides = {"robot": "irb2000", "recording.folder": str(tmp_path), "recording.file": "dropped.mcap"}
    node = ros.add(IkNode(overrides=overrides, **ros.kwargs()))
    node.own_the_clock()
    assert node.recorder is not None
    monkeypatch.setattr(ik_recording, "RECORD_BACKLOG", 2)
    node.recording.backlog = collections.deque(maxlen=2)
    reports: list[DiagnosticArray] = []
    diagnostics = node._diagnostics_out.publisher
    publish = diagnostics.publish
    diagnostics.publish = lambda data: (reports.append(deserialize_message(data, DiagnosticArray)), publish(data))
    state = serialize_message(JointState(name=NAMES, position=GENERIC))
    for _ in range(5):
        for _ in range(4):  # four joint states before the next cycle: two of them dropped
            node._on_joint_state(state)
        node._run_cycle(clock.now)
        clock.now += PERIOD
    node._publish_diagnostics()
    status = reports[-1].status[0]
    values = {v.key: v.value for v in status.values}
    assert int(values["recording_dropped_total"]) >= 10
    assert status.level != b"\x00" and "dropped" in status.message


def test_closing_an_active_node_publishes_a_stop_first(ros, clock):
    """SIGINT/SIGTERM end ik_node through close() (runtime.main_for), not through the lifecycle: while active, it
    sends one stop before it goes, or the velocity controller would hold the last command forever."""
    node = ros.add(IkNode(overrides={"robot": "irb2000", "rate_hz": 1 / PERIOD, "recording.enabled": False}, **ros.kwargs()))
    node.own_the_clock()
    assert node._output is not None
    publisher = node._output.publisher
    sent: list[np.ndarray] = []
    publish = publisher.publish
    publisher.publish = lambda data: (sent.append(np.array(deserialize_message(data, Float64MultiArray).data)), publish(data))
    state = serialize_message(JointState(name=NAMES, position=GENERIC))
    twist = serialize_message(twist_message(TWIST))
    for _ in range(50):
        node._on_joint_state(state)
        node._on_twist(twist)
        node._run_cycle(clock.now)
        clock.now += PERIOD
    assert sent[-1].any()  # moving
    before = len(sent)
    node.close()
    node.close()  # a second close sends nothing more
    assert len(sent) == before + 1 and not sent[-1].any()  # one stop, the last command


def test_the_recorded_parameters_are_dumped_at_configure_not_in_the_cycle_that_takes_the_model(ros, clock, tmp_path, monkeypatch):
    """robot: topic starts its recording in the cycle that takes the model: the parameters' YAML (tens of ms)
    must be ready by then, also after a parameter change, a cleanup and a configure; and that run says the
    value it ran with."""
    from rclpy.parameter import Parameter

    from gdls_ik.kinematics import load_robot
    from gdls_ik.review import read_recording
    from gdls_ik.ros import ik_recording

    overrides = {"robot": "topic", "recording.folder": str(tmp_path), "autostart": False}
    node = ros.add(IkNode(overrides=overrides, **ros.kwargs()))
    node.own_the_clock()
    assert node.set_parameters([Parameter("lambda_max", value=0.07)])[0].successful
    assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
    assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
    robot = load_robot("irb2000")
    assert node._descriptions is not None
    node._descriptions.loader._ready = (robot, robot.to_yaml())  # as the worker would hand it over
    dumps: list[float] = []  # yaml.safe_dump calls from here on (the module is yaml itself: any caller's)
    safe_dump = ik_recording.yaml.safe_dump
    monkeypatch.setattr(ik_recording.yaml, "safe_dump", lambda *a, **k: (dumps.append(clock.now), safe_dump(*a, **k))[1])
    node._run_cycle(clock.now)
    assert node.robot is not None and node.recording.path is not None
    assert dumps == []  # nothing dumped in the cycle
    node.close()
    assert read_recording(node.recording.path).ik_parameters()["lambda_max"] == 0.07


def test_a_description_listener_that_cannot_start_fails_the_configure_with_its_reason(ros, monkeypatch):
    """A listener process that cannot be spawned (no descriptors left) is a failed configure, logged, and the
    description worker already started is stopped: not an exception out of the transition callback."""
    from gdls_ik.ros import description_topic

    closed: list[bool] = []

    class Loader(description_topic.DescriptionLoader):
        def close(self) -> None:
            closed.append(True)
            super().close()

    def no_listener(*args: object, **kwargs: object) -> None:
        raise OSError(24, "Too many open files")

    monkeypatch.setattr(description_topic, "DescriptionLoader", Loader)
    monkeypatch.setattr(description_topic, "DescriptionListener", no_listener)
    node = ros.add(IkNode(overrides={"robot": "topic", "recording.enabled": False, "autostart": False}, **ros.kwargs()))
    assert node.trigger_configure() == TransitionCallbackReturn.FAILURE
    assert isinstance(node._transition_error, OSError) and node._descriptions is None
    assert closed == [True]


def test_a_flood_of_refused_descriptions_is_said_once_a_second_and_one_equal_to_the_model_is_nothing_new(ros, clock):
    """Anyone can publish robot_description: a refusal every cycle was an ERROR line every cycle (~0.2 ms of rclpy
    logging each, 10× the cycle), and the same description published again reconfigured the model and said so
    every time. Now: one line a WARN_EVERY (with the count held back), and the model in use is left alone."""
    from gdls_ik.kinematics import load_robot
    from gdls_ik.ros.inputs import WARN_EVERY

    node = ros.add(IkNode(overrides={"robot": "topic", "recording.enabled": False}, **ros.kwargs()))
    node.own_the_clock()
    assert node._descriptions is not None
    node._descriptions.say("check info", "an info line", error=False)  # rclpy's own logger: both severities
    node._descriptions.say("check error", "an error line")
    lines: list[str] = []
    logger = node.get_logger()
    node.get_logger = lambda: type("Log", (), {"error": lines.append, "info": lines.append, "warning": logger.warning})()
    started = time.monotonic()
    for k in range(1000):
        node._descriptions.loader._ready = f"unknown robot {k}"  # as the worker hands a refusal over
        clock.now += 0.001
        node._run_cycle(clock.now)
    elapsed = time.monotonic() - started
    assert 1 <= len(lines) <= 2 + elapsed / WARN_EVERY, lines[:5]
    robot = load_robot("irb2000")
    node._descriptions.loader._ready = (robot, robot.to_yaml())
    node._run_cycle(clock.now)
    assert node.controller is not None
    moved = load_robot("irb2000").to_yaml().replace("name: irb2000", "name: irb2000_tool")
    from gdls_ik.kinematics.robot import load_robot as load_text

    newer = load_text(moved)
    node._descriptions.loader._ready = (newer, moved)  # another model of the same joints, right after the flood
    node._run_cycle(clock.now)
    assert any("newer robot_description taken" in line for line in lines), lines[-3:]  # not hidden by it
    robot = newer
    used: list[object] = []
    node.controller.use_robot = used.append  # type: ignore[method-assign]
    for _ in range(50):
        node._descriptions.loader._ready = (load_text(moved), moved)  # the model in use, published again
        node._run_cycle(clock.now)
    assert used == [] and node.robot is robot


def test_a_description_that_is_no_urdf_is_refused_not_read_as_a_robot_name_or_a_path(tmp_path):
    """``"ur5e"`` on the topic was taken as the built-in UR5e (on a UR10 driver: same joint names, the wrong
    Jacobian), and a path as the file it names, read whole whatever its size."""
    from std_msgs.msg import String

    from gdls_ik.exceptions import GdlsIkError
    from gdls_ik.ros.inputs import robot_from_description
    from gdls_ik.ros.runtime import robot_from_parameters

    big = tmp_path / "model.yaml"
    big.write_text("x" * 1000)
    for text in ("ur5e", str(big), "name: arm\njoints: []\n"):
        with pytest.raises(GdlsIkError, match="no URDF"):
            robot_from_description(serialize_message(String(data=text)), "base_link", "tool0")
        values = {"robot_description": text, "base_link": "base_link", "tip_link": "tool0", "robot": ""}
        with pytest.raises(GdlsIkError, match="no URDF"):
            robot_from_parameters(values)


def test_with_status_decimation_a_change_of_command_kind_is_published_at_once(ros):
    """The replay of a recording takes, for a cycle without a status, the last status before it: that holds only
    if a switch between twist and pose target is published when it happens, as a change of code is (it lagged
    up to N − 1 cycles: stale twists replayed for cycles that tracked a pose, and the reverse)."""
    from gdls_ik.control.status import CommandKind, StatusCode, pack_status

    node = ros.add(IkNode(overrides={"robot": "irb2000", "recording.enabled": False, "status_decimation": 10}, **ros.kwargs()))
    status = node._status_pub
    twist = pack_status(StatusCode.OK, np.zeros(6), np.zeros(6), 0.0, 0.0, 1.0, command_kind=CommandKind.TWIST)
    pose = pack_status(StatusCode.OK, np.zeros(6), np.zeros(6), 0.0, 0.0, 1.0, command_kind=CommandKind.POSE)
    sent = [status.due(StatusCode.OK, twist) for _ in range(5)] + [status.due(StatusCode.OK, pose)]
    sent += [status.due(StatusCode.OK, pose) for _ in range(3)] + [status.due(StatusCode.OK, twist)]
    assert sent == [True, False, False, False, False, True, False, False, False, True]


def test_a_recording_that_raises_inside_stops_and_every_cycle_still_publishes(ros, clock, tmp_path):
    """A failure the run does not catch itself (here its writes raise): the recording stops with the reason, and
    the cycles, the raw subscriptions' callbacks and the flush timer go on without it. Before, with the recording
    on the cycle's thread, it reached the callers: an inactive node's cycle, a recorded-only topic's callback and
    the flush timer have no guard of their own, and would have raised into the executor."""
    overrides = {"robot": "irb2000", "rate_hz": 1 / PERIOD, "recording.folder": str(tmp_path)}
    node = ros.add(IkNode(overrides=overrides, **ros.kwargs()))
    node.own_the_clock()
    recorder = node.recorder
    assert recorder is not None and node._output is not None
    sent: list[bytes] = []
    publish = node._output.publisher.publish
    node._output.publisher.publish = lambda data: (sent.append(data), publish(data))

    def broken(*_args: object) -> None:
        raise RuntimeError("a bug in the recorder")

    recorder.run.record = broken  # type: ignore[method-assign]
    recorder.run.record_all = broken  # type: ignore[method-assign]
    state = serialize_message(JointState(name=NAMES, position=GENERIC))
    for _ in range(5):
        node._on_joint_state(state)
        before = len(sent)
        node._run_cycle(clock.now)
        assert len(sent) == before + 1  # every cycle published
        clock.now += PERIOD
    recorder._writes("ee_pose")(b"\x00\x01\x00\x00" + bytes(60))  # a raw callback: no exception
    recorder.flush()
    assert not recorder.health.ok and "a bug in the recorder" in str(recorder.health)
    assert not node.recording.backlog
    node.close()
