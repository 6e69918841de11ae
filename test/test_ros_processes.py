"""The nodes as separate processes over real DDS (a private domain per test), the demo, and the ament layout."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped, Twist
from ros_support import (
    ROOT,
    Ros,
    check_stops,
    logged_process,
    next_domain_id,
    output_of,
    recorded_stalls,
    ros_env,
    spin_until_noting_stalls,
    stalled_within,
    start_node,
    stop_node,
    stopped_at,
)
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from gdls_ik import Resolver, load_robot
from gdls_ik.control.status import StatusCode, unpack_status
from gdls_ik.exceptions import GdlsIkError
from gdls_ik.presets.node import ik_parameters
from gdls_ik.presets.paper import paper_parameters
from gdls_ik.presets.sets import tuned_set
from gdls_ik.review import read_recording
from gdls_ik.review.summary import twist_span
from gdls_ik.ros.conversions import twist_message
from gdls_ik.ros.demo import format_summary, main, run_demo
from gdls_ik.ros.processes import DUMP_SIGNAL

NAMES = ["joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6"]
#: Twist → zeros seen by the test, in command timeouts: not a timing measurement, a never-stopping node fails it.
END_TO_END_BOUND = 5
GENERIC = np.array([0.3, 0.4, -1.2, 0.5, 0.9, -0.4])
DATA = ROOT / "test" / "data"


class Peer:
    """The test's side of the graph: publishers and collected messages."""

    def __init__(self, ros: Ros) -> None:
        self.node = ros.node("peer")
        self.twist = self.node.create_publisher(Twist, "twist_cmd", 10)
        self.state = self.node.create_publisher(JointState, "joint_states", 10)
        self.commands: list[tuple[float, np.ndarray]] = []
        self.states: list[JointState] = []
        self.poses: list[PoseStamped] = []
        self.node.create_subscription(
            Float64MultiArray, "joint_velocity_cmd", lambda m: self.commands.append((time.monotonic(), np.array(m.data))), 100
        )
        self.node.create_subscription(JointState, "joint_states", self.states.append, 100)
        self.node.create_subscription(PoseStamped, "ee_pose", self.poses.append, 100)


def test_cross_process_output_equals_the_core_solution_and_stale_stops(ros, tmp_path):
    period, timeout = 0.01, 0.1
    ik = start_node(
        "ik_node",
        {
            "robot": "irb2000",
            "rate_hz": 1 / period,
            "command_timeout": timeout,
            "joint_state_timeout": 10.0,
            "max_joint_acceleration": 1e4,
            "recording.folder": str(tmp_path),
            "recording.file": "cross.mcap",
        },
        ros.domain_id,
        ros.namespace,
    )
    try:
        peer = Peer(ros)
        assert ros.spin_until(lambda: peer.twist.get_subscription_count() > 0, 30.0), output_of(ik)
        twist = np.array([0.05, -0.02, 0.03, 0.05, 0.0, -0.1])
        expected = Resolver("gdls", lambda_max=0.09, epsilon=0.037).solve(load_robot("irb2000").jacobian(GENERIC), twist).qdot

        def converged() -> bool:
            peer.state.publish(JointState(name=list(reversed(NAMES)), position=GENERIC[::-1].tolist()))
            peer.twist.publish(twist_message(twist))
            ros.spin_for(0.01)
            return bool(peer.commands) and np.allclose(peer.commands[-1][1], expected, rtol=0, atol=1e-12)

        assert ros.spin_until(converged, 30.0), f"last command {peer.commands[-1:]} vs {expected}"
        trials, stops, stalls = 20, [], []
        wall = time.time() - time.monotonic()  # the recording's clock less this one's
        for _ in range(trials):
            peer.commands.clear()
            while not (peer.commands and peer.commands[-1][1].any()):
                peer.state.publish(JointState(name=NAMES, position=GENERIC.tolist()))
                peer.twist.publish(twist_message(twist))
                ros.spin_for(0.01)
            sent = time.monotonic()
            peer.twist.publish(twist_message(twist))
            peer.commands.clear()
            stopped, stalled = spin_until_noting_stalls(ros, lambda: stopped_at(peer.commands) is not None, 30.0, sent)
            assert stopped, "never stopped"
            stop = stopped_at(peer.commands)
            assert timeout <= stop - sent  # a stall can only lengthen it
            stops.append((sent, stop))
            stalls += stalled
    finally:
        code, output = stop_node(ik)
    assert code == 0, output
    recording = read_recording(tmp_path / "cross.mcap")
    # End to end over two DDS hops between processes a loaded machine schedules late (232 and 262 ms seen): only
    # a bound a broken timeout fails, on the time both processes ran: this one's stalls (gaps between the turns of
    # its spin loop) and the node's (gaps between its recorded cycles, every 10 ms else) taken off, which a
    # machine giving either no CPU for a while adds (0.98 s seen with both stopped for up to 1 s at a time).
    # check_stops below holds the node's own clock to one period.
    cycles = recording.topics[f"{ros.namespace}/joint_velocity_cmd"].times()
    stalls += recorded_stalls(cycles, -wall)
    ran = [(stop - sent) - stalled_within(stalls, sent, stop) for sent, stop in stops]
    assert max(ran) < END_TO_END_BOUND * timeout, (np.round(ran, 4), np.round([b - a for a, b in stops], 4))
    # Each trial stopped once; a test process stalled for a timeout between two twists adds a stop, rightly,
    # and check_stops holds every stop, extra or not, to the timeout's timing.
    assert check_stops(recording, ros.namespace, timeout, period) >= trials


@pytest.mark.parametrize("interface", ["velocity", "position", "trajectory"])
def test_closed_loop_with_sim_arm_moves_the_tool_as_commanded(ros, interface):
    """Each command interface moves sim_arm along the commanded twist, and a stale command halts it."""
    q0 = GENERIC.tolist()
    sim = start_node("sim_arm", {"robot": "irb2000", "initial_positions": q0, "rate_hz": 100.0}, ros.domain_id, ros.namespace)
    parameters = {"robot": "irb2000", "rate_hz": 100.0, "recording.enabled": False, "command_interface": interface}
    ik = start_node("ik_node", parameters, ros.domain_id, ros.namespace)
    try:
        peer = Peer(ros)
        assert ros.spin_until(lambda: bool(peer.poses) and peer.twist.get_subscription_count() > 0, 30.0)
        velocity = np.array([0.03, -0.02, 0.01])

        def moving() -> bool:
            peer.twist.publish(twist_message([*velocity, 0, 0, 0]))
            ros.spin_for(0.01)
            return bool(peer.states) and np.abs(np.array(peer.states[-1].velocity)).max() > 0

        assert ros.spin_until(moving, 30.0)
        ros.spin_for(0.2)  # past the acceleration ramp
        peer.poses.clear()
        end = time.monotonic() + 1.0
        # a second of the twist and 50 poses at least (100 Hz), however long a loaded machine takes to send them
        while time.monotonic() < end or (len(peer.poses) <= 50 and time.monotonic() < end + 60.0):
            peer.twist.publish(twist_message([*velocity, 0, 0, 0]))
            ros.spin_for(0.01)
        stamps = np.array([p.header.stamp.sec + p.header.stamp.nanosec * 1e-9 for p in peer.poses])
        positions = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in peer.poses])
        # The median of the per-step velocities, not a fit over the second: a process stalled by a loaded machine
        # stops the arm for a few steps (sim_arm integrates at most 50 ms a step, ik_node times out after 0.1 s).
        measured = np.median(np.diff(positions, axis=0) / np.diff(stamps)[:, None], axis=0)
        assert len(stamps) > 50
        np.testing.assert_allclose(measured, velocity, atol=0.1 * np.linalg.norm(velocity))
        # the arm reports the velocities ik_node commands (same joint order); among its latest states, not
        # necessarily the last: a loaded machine's stall makes ik_node publish zeros for a cycle now and then
        latest = peer.states[-1]
        assert list(latest.name) == NAMES and any(np.abs(np.array(s.velocity)).max() > 0 for s in peer.states[-50:])
        # no twist: ik_node goes stale, sim_arm stops (waited for, not timed: the cross-process test times stops)
        assert ros.spin_until(lambda: not np.array(peer.states[-1].velocity).any(), 5.0), peer.states[-1].velocity
    finally:
        results = [stop_node(p) for p in (ik, sim)]
    assert all(code == 0 for code, _ in results), [out for _, out in results]


def test_reading_a_process_output_while_it_writes_loses_none_of_it():
    """output_of reads the log from its start while the process goes on writing: every line, in order (the
    log's offset is shared, and a seek(0) to read it moved it back under the writer, which then overwrote its
    first lines)."""
    lines = 60_000
    writer = f"import sys\nfor i in range({lines}):\n    sys.stdout.write(str(i) + '\\n'); sys.stdout.flush()"
    process = logged_process([sys.executable, "-c", writer])
    reads = 0
    while process.poll() is None:
        output_of(process)
        reads += 1
    assert process.wait() == 0 and reads > 10
    assert output_of(process) == "".join(f"{i}\n" for i in range(lines))


def test_a_node_shows_its_stacks_on_the_dump_signal_and_still_stops_cleanly(ros):
    # stop_processes sends DUMP_SIGNAL to a node that ignored SIGINT for its grace period, before the SIGKILL
    sim = start_node("sim_arm", {"robot": "irb2000", "rate_hz": 100.0}, ros.domain_id, ros.namespace)
    try:
        peer = Peer(ros)
        assert ros.spin_until(lambda: bool(peer.states), 30.0)
        sim.send_signal(DUMP_SIGNAL)
        # faulthandler heads each stack "Current thread …" or "Thread …", "(most recent call first)"
        assert ros.spin_until(lambda: "in spin" in output_of(sim), 10.0), output_of(sim)
        count = len(peer.states)
        assert ros.spin_until(lambda: len(peer.states) > count + 5, 10.0)  # still running
    finally:
        code, output = stop_node(sim)
    assert code == 0 and "(most recent call first)" in output, output


def test_demo_runs_the_loop_and_summarises_the_recording(tmp_path):
    short = tmp_path / "short_line.yaml"  # away from singularities, so the closed loop ends on the path
    short.write_text(
        "name: short_line\nrobot: irb2000\ndescription: a short straight line\n"
        f"q0: {GENERIC.tolist()}\npath: {{type: offset, offset: [0.03, 0.06, -0.06]}}\n"
        "duration: 1.0\ndt: 0.01\ngain: 5.0\nmax_joint_velocity: 0.8\n"
    )
    # --method dls: another method than config/tuned/irb2000.yaml's gdls, so its tuned entry is used
    result = run_demo(str(short), method="dls", folder=tmp_path / "runs", domain_id=next_domain_id(), timeout=40.0, echo=False)
    assert result.ok, (result.problems, result.log.read_text()[-3000:] if result.log else "")
    assert result.exit_codes == {"ik_node": 0, "sim_arm": 0, "twist_player": 0}
    (analysis,) = result.review.analyses
    s = analysis.metrics
    assert len(analysis.trace.error_times) > 0  # the position error was recomputed, not left at its default
    assert 0 < s.peak_joint_velocity <= 0.8 + 1e-9  # Δ holds
    assert np.isfinite(s.max_position_error_mm) and s.final_position_error_mm < s.max_position_error_mm + 1e-9
    assert s.final_position_error_mm < 5.0  # the closed loop ends on the path
    assert 0.9 < twist_span(analysis) < 3.0 and sum(analysis.status_counts.values()) > 100
    recording = analysis.recording
    assert recording.complete and recording.metadata["trajectory"] == str(short)
    tuned = tuned_set("irb2000", "static", 0.8).methods["dls"]
    assert recording.ik_parameters()["method"] == "dls" and recording.ik_parameters()["lambda_max"] == tuned["lambda_max"]
    assert "_dls_" in result.recording.name and "table.yaml irb2000.static.dls" in result.parameter_source
    assert (tmp_path / "runs" / "latest.mcap").resolve() == result.recording
    # the review's figures, and the printed summary ending with where they are
    folder = result.recording.with_name(f"{result.recording.stem}_review")
    assert len(result.review.figures) == 6 and all(p.parent == folder and p.is_file() for p in result.review.figures)
    assert format_summary(result).splitlines()[-1] == f"figures    6 PNG in {folder}/"


def test_demo_parameters_follow_the_method_asked_for(tmp_path):
    tuned = ROOT / "config" / "tuned" / "irb2000.yaml"
    for method in (None, "gdls"):  # the tuned file's own method, or none asked for: the tuned file
        chosen = ik_parameters("irb2000", method)
        assert (chosen.files, chosen.overrides, chosen.method) == ([tuned], {}, "gdls")
        assert chosen.description.startswith(f"{tuned} (tuned): method=gdls, lambda_max=0.178592")
    table = tuned_set("irb2000", "static", 0.8)
    for method in ("dls", "cdls", "sdls", "nakamura"):  # another method: its entry for the same objective
        chosen = ik_parameters("irb2000", method)
        assert chosen.files == [] and chosen.method == method
        assert chosen.overrides == {"method": method, **table.methods[method], "max_joint_velocity": 0.8}
        assert f"irb2000.static.{method}" in chosen.description and "is tuned for gdls" in chosen.description
    assert ik_parameters("irb2000", "pinv").overrides == {"method": "pinv", "max_joint_velocity": 0.8}
    # no tuned file: the paper's values for the method
    paper = ik_parameters("irb2000", "dls", folder=tmp_path)
    values = paper_parameters("irb2000")
    assert paper.overrides == {"method": "dls", "max_joint_velocity": load_robot("irb2000").max_joint_velocity, **values["dls"]}
    assert paper.files == [] and paper.description.startswith("the paper's values")


def test_demo_refuses_a_method_without_a_tuned_entry(tmp_path, capsys):
    (tmp_path / "irb2000.yaml").write_text("ik_node:\n  ros__parameters:\n    method: gdls\n    lambda_max: 0.2\n")
    (tmp_path / "table.yaml").write_text("irb2000:\n  static:\n    gdls: {lambda_max: 0.2, epsilon: 0.3}\n")
    with pytest.raises(GdlsIkError, match=r"--method mdls: irb2000.yaml is tuned for gdls, and .* no irb2000.static.mdls entry"):
        ik_parameters("irb2000", "mdls", folder=tmp_path)
    (tmp_path / "table.yaml").write_text("irb2000:\n  trajectory:\n    mdls: {lambda_max: 0.2, epsilon: 0.3}\n")
    with pytest.raises(GdlsIkError, match=r"no irb2000.static entry"):
        ik_parameters("irb2000", "mdls", folder=tmp_path)
    # the command line: an unknown method is refused before anything starts
    with pytest.raises(SystemExit) as refused:
        main(["--method", "magic", "--folder", str(tmp_path)])
    assert refused.value.code == 2 and "invalid choice: 'magic'" in capsys.readouterr().err


def test_ament_layout_finds_the_executables_like_ros2_run(tmp_path):
    """colcon build into a temporary workspace; then ament_index_python finds what `ros2 run gdls_ik X` needs."""
    colcon = Path(sys.executable).with_name("colcon")
    if not colcon.exists():
        pytest.fail("colcon is not installed in this venv: `make venv` installs requirements.txt")
    build = subprocess.run(
        [
            str(colcon),
            "--log-base",
            "log",
            "build",
            "--base-paths",
            str(ROOT),
            "--build-base",
            "build",
            "--install-base",
            "install",
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    prefix = tmp_path / "install" / "gdls_ik"
    site = next(prefix.glob("lib/python3*/site-packages"))
    # colcon compiled the kernel (gdls_ik.native._kernel, required: without it the package does not import)
    assert list((site / "gdls_ik" / "native").glob("_kernel*.so")), build.stdout[-3000:] + build.stderr[-3000:]
    env = ros_env(next_domain_id())
    env["AMENT_PREFIX_PATH"] = os.pathsep.join([str(prefix), sys.prefix])
    env["PYTHONPATH"] = str(site)
    # ros2run's lookup: get_package_prefix(package) / lib / package / executable, executable bit set
    probe = (
        "import os, sys\n"
        "from ament_index_python.packages import get_package_prefix, get_package_share_directory, get_resources\n"
        "assert 'gdls_ik' in get_resources('packages')\n"
        "prefix = get_package_prefix('gdls_ik')\n"
        "for name in ('ik_node', 'sim_arm', 'twist_player', 'demo'):\n"
        "    path = os.path.join(prefix, 'lib', 'gdls_ik', name)\n"
        "    assert os.path.isfile(path) and os.access(path, os.X_OK), path\n"
        "share = get_package_share_directory('gdls_ik')\n"
        "items = ('package.xml', 'config/ik_node.yaml', 'config/robots/irb2000.yaml', 'config/trajectories/irb2000_1.yaml',\n"
        "         'config/tuned/irb2000.yaml', 'launch/gdls_ik.launch.py')\n"
        "for item in items:\n"
        "    assert os.path.isfile(os.path.join(share, item)), item\n"
        "print(prefix)\n"
    )
    found = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, timeout=60)
    assert found.returncode == 0, found.stderr
    assert Path(found.stdout.strip()) == prefix
    # the installed executable runs from the install (its own package code and share/config), not the source tree
    executable = prefix / "lib" / "gdls_ik" / "ik_node"
    process = subprocess.Popen(
        [str(executable), "--ros-args", "-p", "recording.enabled:=false", "-p", "robot:=panda"],
        env=env,
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    line = ""
    deadline = time.monotonic() + 30
    while "joints" not in line and time.monotonic() < deadline and process.poll() is None:
        line = process.stdout.readline()
    process.send_signal(signal.SIGINT)
    rest, _ = process.communicate(timeout=15)
    assert "panda (7 joints)" in line, line + rest
    assert process.returncode == 0, rest
    where = subprocess.run(
        [sys.executable, "-c", "import gdls_ik.paths as r; print(r.__file__); print(r.config_dir())"],
        env=env,
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    module, config = where.stdout.split()
    assert module.startswith(str(site)) and Path(config) == prefix / "share" / "gdls_ik" / "config"


def test_a_urdf_published_once_and_latched_by_another_process_drives_ik_node(ros):
    """robot: topic — ik_node waits (NO_ROBOT_MODEL, no command) until robot_state_publisher-style latched
    robot_description arrives, then controls the chain between base_link and tip_link; the frames default to them."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    parameters = {
        "robot": "topic",
        "base_link": "base_link",
        "tip_link": "tool0",
        "recording.enabled": False,
        # inputs stay fresh through a stall of this process on a busy machine, and a low q̈ bound makes a restart
        # of the loop at the swap visible whatever the timing: the command would ramp up from zero again
        "command_timeout": 5.0,
        "joint_state_timeout": 5.0,
        "max_joint_acceleration": 0.5,
    }
    ik = start_node("ik_node", parameters, ros.domain_id, ros.namespace)
    try:
        peer = Peer(ros)
        status: list[np.ndarray] = []
        peer.node.create_subscription(Float64MultiArray, "ik_node/status", lambda m: status.append(np.array(m.data)), 100)
        assert ros.spin_until(lambda: len(status) > 5, 30.0), output_of(ik)
        assert unpack_status(status[-1])["code"] == StatusCode.NO_ROBOT_MODEL and not peer.commands  # waits, commands nothing
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
        describer = ros.node("robot_state_publisher")
        description = describer.create_publisher(String, "/robot_description", latched)
        description.publish(String(data=(DATA / "ur5e.urdf").read_text()))
        ur5e = load_robot(DATA / "ur5e.urdf", "base_link", "tool0")
        q = np.array([0.2, -1.2, 1.4, -1.6, -1.4, 0.3])
        twist = np.array([0.02, 0.0, -0.01, 0.0, 0.0, 0.05])
        expected = Resolver("gdls").solve(ur5e.jacobian(q), twist).qdot

        def driven() -> bool:
            peer.state.publish(JointState(name=list(ur5e.joint_names), position=q.tolist()))
            peer.twist.publish(twist_message(twist))
            ros.spin_for(0.01)
            return bool(peer.commands) and np.allclose(peer.commands[-1][1], expected, atol=1e-9)

        assert ros.spin_until(driven, 30.0), (peer.commands[-1:], expected, output_of(ik)[-2000:])
        # A newer description of the same joints (a 10 cm tool), republished on the same latched publisher as
        # robot_state_publisher does, is taken without a stop: the loop carries on (no zero command while the
        # twist and joint states keep coming); one with other joints is refused and the model in use stays.
        text = (DATA / "ur5e.urdf").read_text()
        longer = text.replace(
            '<parent link="flange"/><child link="tool0"/><origin xyz="0 0 0"',
            '<parent link="flange"/><child link="tool0"/><origin xyz="0 0 0.1"',
        )
        assert longer != text
        tooled = load_robot(longer, "base_link", "tool0")
        expected = Resolver("gdls").solve(tooled.jacobian(q), twist).qdot
        swap = len(peer.commands)
        description.publish(String(data=longer))
        assert ros.spin_until(driven, 30.0), (peer.commands[-1:], expected, output_of(ik)[-2000:])
        steady = float(np.linalg.norm(peer.commands[swap - 1][1]))
        slowest = min(float(np.linalg.norm(command)) for _, command in peer.commands[swap:])
        assert slowest > 0.8 * steady, f"the loop restarted at the model swap: |q̇| {steady:.4f} → {slowest:.4f}"
        other = longer.replace('"wrist_3_joint"', '"wrist_3_renamed"')
        description.publish(String(data=other))
        assert ros.spin_until(lambda: "newer robot_description refused" in output_of(ik), 30.0), output_of(ik)[-2000:]
        refused = len(peer.commands)
        assert ros.spin_until(lambda: driven() and len(peer.commands) > refused + 5, 30.0)  # still the tooled model
    finally:
        code, output = stop_node(ik)
    assert code == 0, output
    assert "newer robot_description taken: " in output, output


def test_truncated_joint_states_get_one_throttled_reason_and_no_fast_cdr_line_each(ros):
    """A rogue publisher's truncated JointStates (what rclpy's own deserializer answers with a Fast CDR "sequence
    size exceeds remaining buffer" line on stderr per message) are refused by ik_node's decoder: a throttled
    warning, nothing from Fast CDR, and the good source beside it still drives the arm. Counted, not timed."""
    from rclpy.serialization import serialize_message

    ik = start_node("ik_node", {"robot": "irb2000", "rate_hz": 100.0, "recording.enabled": False}, ros.domain_id, ros.namespace)
    try:
        peer = Peer(ros)
        q = [0.3, 0.4, -1.2, 0.5, 0.9, -0.4]
        rogue = JointState(name=NAMES + [f"extra_{i}" for i in range(994)], position=q + [0.0] * 994)
        truncated = serialize_message(rogue)[:300]
        good = serialize_message(JointState(name=NAMES, position=q))
        twist = serialize_message(twist_message([0.02, 0, 0, 0, 0, 0]))
        sent = 0

        def driven() -> bool:
            nonlocal sent
            # Truncated states on both sides of the good one. The cycle decodes the newest first, down to the first
            # accepted, so only a truncated one newer than the good one is decoded. A node running late runs its
            # cycle in the callback of the first message after each pause: were that the good one, no truncated
            # state would ever be decoded (0 warnings for 995 sent, seen with the processes stopped at random).
            for k in range(5):
                if k == 2:
                    peer.state.publish(good)
                    peer.twist.publish(twist)
                peer.state.publish(truncated)
                sent += 1
            ros.spin_for(0.01)
            return sent >= 500 and bool(peer.commands) and bool(np.any(peer.commands[-1][1]))

        assert ros.spin_until(driven, 60.0), output_of(ik)[-2000:]
    finally:
        code, output = stop_node(ik)
    assert code == 0, output
    assert "sequence size exceeds" not in output
    warnings = [line for line in output.splitlines() if "rejected joint state" in line]
    assert 1 <= len(warnings) < sent / 10, (len(warnings), sent)  # a reason, throttled (not one per message)


def test_the_demo_links_latest_mcap_but_never_removes_a_recording_of_that_name(tmp_path):
    """A run recording with ``recording.file: latest.mcap`` (its writer holding the file) was unlinked by the demo
    to make its link: a recording belongs to the process that writes it."""
    from gdls_ik.recording.file_writer import RecordingFile
    from gdls_ik.ros.demo import _link_latest

    first, second = tmp_path / "a.mcap", tmp_path / "b.mcap"
    first.write_bytes(b"x")
    second.write_bytes(b"y")
    assert _link_latest(first) == f"also {tmp_path / 'latest.mcap'}"
    assert _link_latest(second).startswith("also ") and (tmp_path / "latest.mcap").resolve() == second
    (tmp_path / "latest.mcap").unlink()
    other = RecordingFile(tmp_path / "latest.mcap")  # another process's run, being written
    try:
        note = _link_latest(second)
        assert "left alone" in note and (tmp_path / "latest.mcap").is_file() and not (tmp_path / "latest.mcap").is_symlink()
    finally:
        other.close()
