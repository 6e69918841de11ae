"""The review reads contract recordings (whole, torn, foreign) and recomputes what the offline rollout knows."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")  # the contract writer serializes with rclpy; the review itself does not need it

from recording_helpers import REVIEW_IK as IK
from recording_helpers import ContractWriter, copy_without, write_rollout

from gdls_ik import Resolver, load_robot
from gdls_ik.evaluation.trace import Trace
from gdls_ik.review import RecordingError, compare_recordings, read_recording, review_recording
from gdls_ik.review.cli import main as review_main
from gdls_ik.simulation.rollout import rollout
from gdls_ik.trajectories.trajectory import load_trajectory

HERE = Path(__file__).parent
PNG = b"\x89PNG\r\n\x1a\n"
GDLS = {"method": "gdls", "lambda_max": 0.09, "epsilon": 0.037}


@pytest.fixture(scope="module")
def irb():
    trajectory = load_trajectory("irb2000_1")
    robot = load_robot("irb2000")
    result = rollout(robot, trajectory, [Resolver("gdls", lambda_max=0.09, epsilon=0.037), Resolver("dls", lambda_max=0.09)])
    return trajectory, robot, result


def record(path: Path, irb, row: int = 0, parameters: dict | None = None, **kwargs) -> Path:
    trajectory, robot, result = irb
    writer = ContractWriter(path)
    write_rollout(writer, robot, result, row, {**(parameters or GDLS), **IK}, trajectory.name, **kwargs)
    writer.close()
    return path


def rollout_trace(result, row: int) -> Trace:
    return Trace(
        "rollout",
        result.times,
        result.qdot[:, row],
        np.linalg.norm(result.cartesian_error[:, row], axis=-1),
        result.sigma[:, row],
        result.damping[:, row],
        np.arange(len(result.position_error)) * result.dt,
        result.position_error[:, row],
        result.orientation_error[:, row],
        0.09,
        0.037,
    )


def test_review_recomputes_the_rollouts_numbers(tmp_path, irb):
    _, _, result = irb
    path = record(tmp_path / "run.mcap", irb, stale_for=0.5)
    review = review_recording(path, tmp_path / "figures")
    (analysis,) = review.analyses
    assert analysis.recording.complete and not analysis.recording.problems
    counts = {t.name: t.count for t in analysis.topics}
    assert counts["/twist_cmd"] == 500 and counts["/joint_states"] == 550 and counts["/ik_node/status"] == 550
    rates = {t.name: t.rate_hz for t in analysis.topics}
    assert rates["/joint_states"] == pytest.approx(100.0, rel=1e-3)
    expected = rollout_trace(result, 0).metrics(0.8)
    got = analysis.metrics
    # the recomputed tracking error (FK of the recorded joint states, recorded model) is the rollout's
    assert got.max_position_error_mm == pytest.approx(expected.max_position_error_mm, rel=1e-9)
    assert got.max_orientation_error == pytest.approx(expected.max_orientation_error, rel=1e-9)
    assert got.peak_joint_velocity == pytest.approx(expected.peak_joint_velocity, rel=1e-12)
    assert got.integral_cartesian_error == pytest.approx(expected.integral_cartesian_error, rel=1e-9)
    assert got.time_above_limit == pytest.approx(expected.time_above_limit, abs=1e-6)
    assert analysis.status_time["STALE_COMMAND"] == pytest.approx(0.5, abs=1e-6)
    # the stale cycles after the run report the last λ but are not counted as damped; the rest is the rollout's
    assert got.time_damped == pytest.approx(expected.time_damped, abs=1e-6)
    assert analysis.status_time["DAMPING"] == pytest.approx(got.time_damped, abs=1e-9)
    assert analysis.stale_events == [(pytest.approx(5.0, abs=1e-5), pytest.approx(0.5, abs=1e-6))]  # status 3 µs after
    assert analysis.command_gaps == []  # the twists stop at the end, they do not pause
    # time near a singularity: every cycle holds 10 ms; the 50 stale cycles report the last σ
    from gdls_ik.review.cycles import NEAR_SINGULAR

    sigma_min = result.sigma[:, 0].min(axis=1)
    near = np.count_nonzero(sigma_min < NEAR_SINGULAR) + 50 * (sigma_min[-1] < NEAR_SINGULAR)
    assert 0 < near < 550 and analysis.time_near_singular == pytest.approx(near * result.dt, abs=1e-6)
    text = review.summary
    for needle in ("complete", "/ik_node/status", "peak ‖q̇‖", "69.76 mm", "STALE_COMMAND episode", "against the reference"):
        assert needle in text, needle
    names = sorted(p.name for p in review.figures)
    assert names == [
        "cartesian_error.png",
        "damping.png",
        "joint_velocities.png",
        "limit_distance.png",
        "markers.png",
        "tracking_error.png",
    ]
    for png in review.figures:
        data = png.read_bytes()
        assert data.startswith(PNG) and len(data) > 5000


def test_receive_jitter_moves_the_numbers_by_what_timing_explains(tmp_path, irb):
    """Receive times jittered by up to 2 ms: the reference is then evaluated up to 2 ms off, which at the
    trajectory's peak speed 0.25 m/s is 0.5 mm; the per-cycle values are unchanged."""
    _, _, result = irb
    path = record(tmp_path / "jitter.mcap", irb, jitter_ns=2_000_000, seed=3)
    (analysis,) = review_recording(path, draw_figures=False).analyses
    expected = rollout_trace(result, 0).metrics(0.8)
    assert abs(analysis.metrics.max_position_error_mm - expected.max_position_error_mm) <= 0.5
    assert analysis.metrics.peak_joint_velocity == pytest.approx(expected.peak_joint_velocity, rel=1e-12)
    assert analysis.metrics.integral_cartesian_error == pytest.approx(expected.integral_cartesian_error, rel=0.02)


def test_on_uneven_steps_status_time_and_time_damped_agree(tmp_path, irb):
    """Jittered receive times make every step a different length; the status's time and the metrics' integrals
    weigh a cycle by the same hold time (until the next cycle), so time DAMPING is time damped exactly."""
    path = record(tmp_path / "jitter.mcap", irb, jitter_ns=4_000_000, seed=5, stale_for=0.3)
    (analysis,) = review_recording(path, draw_figures=False).analyses
    steps = np.diff(analysis.trace.times)
    assert steps.max() - steps.min() > 5e-3  # uneven indeed
    assert analysis.metrics.time_damped > 1.0
    assert analysis.status_time["DAMPING"] == pytest.approx(analysis.metrics.time_damped, rel=1e-12)
    ok = analysis.status_time.get("OK", 0.0)
    assert analysis.status_time["DAMPING"] + ok + analysis.status_time["STALE_COMMAND"] == pytest.approx(
        analysis.trace.times[-1] - analysis.trace.times[0] + steps[-1], rel=1e-12
    )  # the holds tile the run


def test_stale_cycles_holding_a_damped_lambda_are_not_time_damped(tmp_path):
    """The player stops in the damped phase: the stale cycles after it still report that λ, and do not count."""
    trajectory, robot = load_trajectory("irb2000_1"), load_robot("irb2000")
    result = rollout(robot, trajectory, [Resolver("gdls", lambda_max=0.09, epsilon=0.037)], steps=200)
    assert result.damping[-1, 0].max() > 1e-3 * 0.09  # damped at the last step
    path = record(tmp_path / "stopped.mcap", (trajectory, robot, result), stale_for=0.5)
    (analysis,) = review_recording(path, draw_figures=False).analyses
    stale = analysis.trace.times >= 2.0 - 1e-6
    assert stale.sum() == 50 and np.all(analysis.trace.damping[stale].max(axis=-1) > 1e-3 * 0.09)
    assert analysis.metrics.time_damped == pytest.approx(rollout_trace(result, 0).metrics(0.8).time_damped, abs=1e-6)
    assert analysis.metrics.time_damped == pytest.approx(2.0, abs=1e-6)
    assert analysis.status_time["DAMPING"] == pytest.approx(analysis.metrics.time_damped, abs=1e-9)


def test_the_recorded_methods_parameters_are_the_ones_it_reads(tmp_path, irb):
    """nakamura's threshold is w₀, not a σ level; dls has no ε; the summary shows what the method reads."""
    nakamura = {"method": "nakamura", "lambda_max": 0.09, "manipulability_threshold": 0.034, "epsilon": 0.037}
    (analysis,) = review_recording(record(tmp_path / "n.mcap", irb, 0, nakamura), draw_figures=False).analyses
    assert (analysis.trace.lambda_max, analysis.trace.epsilon) == (0.09, None)
    dls = {"method": "dls", "lambda_max": 0.09, "epsilon": 0.037, "gamma_max": 0.5}  # ik_node records them all
    review = review_recording(record(tmp_path / "d.mcap", irb, 1, dls), draw_figures=False)
    assert (review.analyses[0].trace.lambda_max, review.analyses[0].trace.epsilon) == (0.09, None)
    assert "ik_node    dls (lambda_max 0.09); max_joint_velocity 0.8" in review.summary


WRITER = """
import sys
sys.path.insert(0, {here!r})
from pathlib import Path
from recording_helpers import ContractWriter, write_rollout
from gdls_ik import Resolver, load_robot
from gdls_ik.simulation.rollout import rollout
from gdls_ik.trajectories.trajectory import load_trajectory
trajectory, robot = load_trajectory("irb2000_1"), load_robot("irb2000")
result = rollout(robot, trajectory, [Resolver("gdls", lambda_max=0.09, epsilon=0.037)])
writer = ContractWriter(Path({path!r}), chunk_size=16 * 1024)
print("ready", flush=True)
write_rollout(writer, robot, result, 0, {params!r}, "irb2000_1", flush_every=10, pace=0.004)
writer.close()
print("finished", flush=True)
"""


def test_review_of_a_sigkilled_recording(tmp_path, irb):
    _, _, result = irb
    path = tmp_path / "killed.mcap"
    code = WRITER.format(here=str(HERE), path=str(path), params={**GDLS, **IK})
    process = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, env=os.environ.copy())
    assert process.stdout.readline().strip() == "ready"
    time.sleep(1.0)  # ~200 of 500 cycles at 4 ms each
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=10)
    assert process.returncode == -signal.SIGKILL
    recording = read_recording(path)
    assert recording.truncated
    review = review_recording(path, tmp_path / "killed_review")
    (analysis,) = review.analyses
    assert "TRUNCATED" in review.summary
    cycles = len(analysis.trace.times)
    assert 20 <= cycles < 500
    # the prefix that survived is the rollout's prefix, exactly
    np.testing.assert_allclose(analysis.trace.qdot, result.qdot[:cycles, 0], atol=1e-15)
    prefix = np.linalg.norm(result.position_error[: len(analysis.trace.error_times), 0], axis=-1).max() * 1000
    assert analysis.metrics.max_position_error_mm == pytest.approx(prefix, rel=1e-9)
    assert all(p.read_bytes().startswith(PNG) for p in review.figures) and len(review.figures) == 6


def test_compare_overlays_two_runs(tmp_path, irb, capsys):
    a = record(tmp_path / "gdls.mcap", irb, 0)
    b = record(tmp_path / "dls.mcap", irb, 1, {"method": "dls", "lambda_max": 0.09})
    assert review_main(["--compare", str(a), str(b), "--out", str(tmp_path / "cmp")]) == 0
    out = capsys.readouterr().out
    assert "gdls" in out and "dls" in out and "max pos mm" in out
    assert "69.76" in out and "52.04" in out  # the rollout's values for each (test_study's table)
    result = compare_recordings(a, b, tmp_path / "cmp2")
    assert [t.trace.label for t in result.analyses] == ["gdls", "dls"]
    assert len(result.figures) == 4 and all(p.stat().st_size > 5000 for p in result.figures)


def test_foreign_and_corrupt_files_are_refused_with_a_reason(tmp_path, capsys):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(os.urandom(4096))
    assert review_main([str(junk)]) == 2
    assert "not an MCAP file" in capsys.readouterr().err

    assert review_main([str(tmp_path / "missing.mcap")]) == 2
    assert "cannot open" in capsys.readouterr().err

    from mcap.writer import Writer
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    from gdls_ik.ros.msg_definitions import message_definition

    foreign = tmp_path / "chatter.mcap"
    with foreign.open("wb") as stream:
        writer = Writer(stream)
        writer.start(profile="ros2", library="someone else")
        schema = writer.register_schema("std_msgs/msg/String", "ros2msg", message_definition("std_msgs/msg/String").encode())
        channel = writer.register_channel("/chatter", "cdr", schema)
        writer.add_message(channel, 1, serialize_message(String(data="hi")), 1)
        writer.finish()
    assert review_main([str(foreign)]) == 2
    err = capsys.readouterr().err
    assert "not a gdls_ik recording" in err and "/chatter (std_msgs/msg/String)" in err

    header_only = tmp_path / "header_only.mcap"
    header_only.write_bytes(foreign.read_bytes()[:40])
    with pytest.raises(RecordingError):
        read_recording(header_only)
    assert review_main([str(header_only)]) == 2


def _chunks(path: Path) -> list:
    from mcap.reader import make_reader

    with path.open("rb") as stream:
        return sorted(make_reader(stream).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)


def test_a_damaged_middle_keeps_what_precedes_and_follows_it(tmp_path, irb):
    """A chunk whose record length is absurd: reading resumes at the next chunk that checks out."""
    path = record(tmp_path / "whole.mcap", irb)
    data = bytearray(path.read_bytes())
    middle = _chunks(path)[len(_chunks(path)) // 2].chunk_start_offset
    data[middle + 1 : middle + 9] = b"\xff" * 8  # the chunk record's length: now absurd
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(data))
    recording = read_recording(damaged)
    assert recording.complete and len(recording.damage) == 1  # the footer is still there: the rest was read
    assert f"byte {middle}" in recording.problems[0] and "lost" in recording.problems[0]
    assert 400 < recording.topics["/joint_states"].count < 500  # one chunk of ~20 cycles lost, not the rest
    review = review_recording(damaged, draw_figures=False)
    assert "DAMAGED" in review.summary and review.analyses[0].metrics is not None
    # the lost chunk is lost data, not a gap in the twists (a stalled sender): the same gaps as the whole file
    whole = review_recording(path, draw_figures=False).analyses[0]
    assert review.analyses[0].command_gaps == whole.command_gaps, (review.analyses[0].command_gaps, whole.command_gaps)


def test_corrupt_bytes_are_reported_and_skipped_never_turned_into_numbers(tmp_path, irb, capsys):
    """2000 bytes XORed a third into a complete recording: once exit 0, "file complete", peak ‖q̇‖ =
    inf, a false "above Δ" and numpy warnings. Now the chunks failing their CRC are skipped and reported with
    their time span, and every number comes from chunks that checked out."""
    import warnings

    _, _, result = irb
    path = record(tmp_path / "whole.mcap", irb, stale_for=0.5)
    data = bytearray(path.read_bytes())
    at = len(data) // 3
    noise = np.random.default_rng(7).integers(1, 256, 2000, dtype=np.uint8)
    data[at : at + 2000] = (np.frombuffer(bytes(data[at : at + 2000]), np.uint8) ^ noise).tobytes()
    corrupt = tmp_path / "corrupt.mcap"
    corrupt.write_bytes(bytes(data))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a numpy RuntimeWarning fails the test
        assert review_main([str(corrupt), "--no-figures"]) == 0
        (analysis,) = review_recording(corrupt, draw_figures=False).analyses
    out = capsys.readouterr()
    assert "RuntimeWarning" not in out.err
    assert "DAMAGED" in out.out and "file       complete" not in out.out
    damage = analysis.recording.damage
    assert damage and all(d.start_ns and d.end_ns and d.end_ns > d.start_ns for d in damage)
    assert any("lost" in line and " s to " in line for line in out.out.splitlines())  # the time span, in s
    m = analysis.metrics
    assert all(np.isfinite(v) for v in m.as_dict().values())
    expected = rollout_trace(result, 0).metrics(0.8)
    assert m.peak_joint_velocity <= expected.peak_joint_velocity * (1 + 1e-12)  # nothing the run did not do
    assert m.time_above_limit <= expected.time_above_limit + 1e-9
    lost = 550 - len(analysis.trace.times)
    assert 0 < lost < 120  # at most the few chunks the 2000 bytes touched (~20 cycles each)


def test_tool_frame_twists_without_status_are_recomputed_from_the_model(tmp_path, irb):
    """TwistStamped in the tool frame and no status topic: σ, λ and ė_x come from the joint states, the
    commands, the recorded model and method — and equal the rollout's."""
    trajectory, robot, result = irb
    writer = ContractWriter(tmp_path / "stamped.mcap", stamped=True)
    parameters = {**GDLS, **IK, "tool_frame": "tool0"}
    write_rollout(
        writer,
        robot,
        result,
        0,
        parameters,
        trajectory.name,
        tool_frame="tool0",
        record_status=False,
        parameter_change=(2.0, "lambda_max", 0.2),
    )
    writer.close()
    review = review_recording(tmp_path / "stamped.mcap", draw_figures=False)
    (analysis,) = review.analyses
    assert any("no status topic" in note for note in analysis.notes)
    trace = analysis.trace
    np.testing.assert_allclose(trace.sigma, result.sigma[:, 0], atol=1e-9)
    np.testing.assert_allclose(trace.damping, result.damping[:, 0], atol=1e-9)
    np.testing.assert_allclose(trace.cartesian_error_norm, np.linalg.norm(result.cartesian_error[:, 0], axis=-1), atol=1e-9)
    assert analysis.status_time == {} and "no ik_node status recorded" in review.summary
    assert analysis.parameter_changes == ["2.00 s: lambda_max → 0.2"] and "lambda_max → 0.2" in review.summary


def test_recording_hands_out_its_robot_parameters_and_messages_by_name(tmp_path, irb):
    _, robot, result = irb
    recording = read_recording(record(tmp_path / "run.mcap", irb))
    q = result.q[10, 0]
    np.testing.assert_array_equal(load_robot(recording.robot_model()).forward(q), robot.forward(q))
    assert recording.ik_parameters() == {**GDLS, **IK}
    twists = recording.messages("/twist_cmd")
    assert len(twists) == recording.topics["/twist_cmd"].count == 500
    np.testing.assert_allclose([m.linear.x for m in twists], result.twist[:, 0, 0], rtol=0, atol=0)
    with pytest.raises(KeyError):
        recording.messages("/no_such_topic")

    recording.metadata.pop("robot_model")
    recording.metadata["ik_parameters"] = "[1, 2"
    with pytest.raises(RecordingError, match="no robot_model"):
        recording.robot_model()
    with pytest.raises(RecordingError, match="ik_parameters is not YAML"):
        recording.ik_parameters()


def test_a_fifo_or_a_device_is_refused_not_read(tmp_path):
    """gdls-review on a FIFO once blocked forever in open(); now it says what the path is and exits 2."""
    fifo = tmp_path / "pipe.mcap"
    os.mkfifo(fifo)
    for target in (fifo, Path("/dev/zero")):
        try:
            done = subprocess.run(
                [sys.executable, "-m", "gdls_ik.review.cli", str(target)], capture_output=True, text=True, timeout=120
            )
        except subprocess.TimeoutExpired:
            pytest.fail(f"gdls-review blocked on {target}")
        assert done.returncode == 2, done.stderr
        assert done.stderr.count("\n") == 1 and "not a regular file" in done.stderr, done.stderr


def _long_recording(path: Path, irb, cycles: int) -> Path:
    """``cycles`` cycles of ik_node's topics at 1 kHz, the rollout's serialized messages over and over (fast)."""
    from rclpy.serialization import serialize_message
    from recording_helpers import recording_metadata
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    from gdls_ik.control.status import STATUS_LABEL, StatusCode, pack_status
    from gdls_ik.ros.conversions import twist_message

    trajectory, robot, result = irb
    writer = ContractWriter(path)
    writer.metadata(recording_metadata(robot, {**GDLS, **IK}, trajectory.name))
    channels = writer.channels
    pool = []
    for k in range(len(result.times)):
        state = JointState(name=list(robot.joint_names), position=[float(v) for v in result.q[k, 0]])
        command = Float64MultiArray(data=[float(v) for v in result.qdot[k, 0]])
        status = Float64MultiArray(data=pack_status(StatusCode.DAMPING, result.sigma[k, 0], result.damping[k, 0], 0.01, 0.5, 1.0))
        status.layout.dim = [MultiArrayDimension(label=STATUS_LABEL, size=17, stride=17)]
        pool.append([serialize_message(m) for m in (twist_message(result.twist[k, 0]), state, command, status)])
    recorder = writer.recorder
    start = 1_700_000_000_000_000_000
    for k in range(cycles):
        twist, state, command, status = pool[k % len(pool)]
        t = start + k * 1_000_000
        recorder.write(channels["/twist_cmd"], twist, t)
        if k % 10 == 0:
            recorder.write(channels["/joint_states"], state, t)
        recorder.write(channels["/joint_velocity_cmd"], command, t + 1000)
        recorder.write(channels["/ik_node/status"], status, t + 1000)
        if k % 500 == 0:
            recorder.flush()
    writer.close()
    return path


def test_the_reviews_memory_does_not_grow_with_the_recording(tmp_path, irb, monkeypatch):
    """The review once held every message's bytes and decoded objects (~21× the file in RAM). Now windows are
    analysed and dropped and the figures' trace is capped, so 4× the recording costs about the same memory —
    and the numbers are the same as from one window over everything."""
    import tracemalloc

    from gdls_ik.review import run_scan, series

    small = _long_recording(tmp_path / "small.mcap", irb, 10_000)
    large = _long_recording(tmp_path / "large.mcap", irb, 40_000)
    whole = review_recording(large, draw_figures=False).analyses[0]  # defaults: one window, no decimation
    monkeypatch.setattr(run_scan, "WINDOW", 2_000)
    monkeypatch.setattr(run_scan, "MARGIN", 0.5)
    monkeypatch.setattr(series, "TRACE_POINTS", 1_000)
    peaks = {}
    for path in (small, large):
        tracemalloc.start()
        (analysis,) = review_recording(path, draw_figures=False).analyses
        peaks[path.name] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    assert peaks["large.mcap"] < 1.5 * peaks["small.mcap"], peaks
    assert len(analysis.trace.times) <= 2_000 and analysis.decimated > 1
    assert any("figures drawn from" in note for note in analysis.notes)
    for key, value in whole.metrics.as_dict().items():
        assert getattr(analysis.metrics, key) == pytest.approx(value, rel=1e-9, abs=1e-12), key
    assert analysis.status_time == pytest.approx(whole.status_time, rel=1e-9)
    assert analysis.status_counts == whole.status_counts == {"DAMPING": 40_000}


def test_nothing_of_a_runs_scan_outlives_its_review(tmp_path, irb):
    """A fleet worker reviews run after run in constant memory only if a run's buffers go with its review:
    once a reference cycle (each reader's column callback a method of the scan) kept them until the cyclic
    collector ran, so that a worker held two runs at once (peak RSS 307 MB against 253 MB for one run)."""
    import gc

    from gdls_ik.review.analysis import analyse
    from gdls_ik.review.run_scan import RunScan

    path = record(tmp_path / "run.mcap", irb)
    gc.collect()
    gc.disable()  # only reference counting frees what the review leaves: what a cycle holds stays
    try:
        analysis = analyse(path)
        assert analysis.metrics is not None
        del analysis
        left = sum(isinstance(o, RunScan) for o in gc.get_objects())
    finally:
        gc.enable()
    assert left == 0


def test_without_a_robot_model_the_commands_are_read_at_the_length_of_the_first(tmp_path, irb):
    """No robot_model metadata: the per-cycle q̇ are read at the length of the first command (before: every one
    skipped as "not of length 6" although all were, and no peak ‖q̇‖)."""
    path = record(tmp_path / "run.mcap", irb)
    (original,) = review_recording(path, draw_figures=False).analyses
    bare = copy_without(path, tmp_path / "bare" / "run.mcap", drop_metadata="robot_model")
    review = review_recording(bare, draw_figures=False)
    (analysis,) = review.analyses
    assert "robot_model" not in analysis.recording.metadata
    assert not any("not of length" in p for p in analysis.recording.problems), analysis.recording.problems
    assert "not of length" not in review.summary
    peak = analysis.metrics.peak_joint_velocity
    assert peak == pytest.approx(original.metrics.peak_joint_velocity, rel=1e-12) and peak > 0


RUN = "irb2000_gdls_20261212T000000.000Z"


def test_the_fleet_reads_a_copy_of_a_file_once_and_names_it(tmp_path, irb, capsys):
    """A run's file and its byte copy under another name (before: two identical rows, "2 run(s)", no note), and
    a split run with a copy of its second file (before: a row for the copy too)."""
    import shutil

    from gdls_ik.review.fleet import fleet_runs

    original = record(tmp_path / "made" / "run.mcap", irb)
    copies = tmp_path / "copies"
    copy_without(original, copies / "a.mcap", metadata={"run": RUN, "split_index": "0"})
    shutil.copy(copies / "a.mcap", copies / "b.mcap")
    assert fleet_runs(copies) == [[copies / "a.mcap"]]
    assert review_main([str(copies), "--sort", "run", "--no-figures", "--out", str(tmp_path / "out")]) == 0
    printed = capsys.readouterr().out
    assert "1 run(s), 1 reviewed" in printed and "b.mcap is a copy of a.mcap (the same bytes): read once" in printed
    assert len([line for line in printed.splitlines() if line.startswith("a ")]) == 1

    split = tmp_path / "split"
    first, second = split / f"{RUN}.mcap", split / f"{RUN}_0001.mcap"
    copy_without(original, first, metadata={"run": RUN, "split_index": "0"})
    copy_without(record(tmp_path / "made2" / "run.mcap", irb, row=1), second, metadata={"run": RUN, "split_index": "1"})
    shutil.copy(second, split / "z_copy.mcap")
    assert fleet_runs(split) == [[first, second]]
    assert review_main([str(split), "--jobs", "1", "--no-figures", "--out", str(tmp_path / "out2")]) == 0
    printed = capsys.readouterr().out
    assert "1 run(s), 1 reviewed" in printed and f"z_copy.mcap is a copy of {second.name}" in printed


def test_a_folder_of_one_run_with_csv_and_sort_is_the_fleet_table(tmp_path, irb, capsys):
    """Before: a folder of one run was reviewed as one recording whatever the options: exit 0 and no CSV."""
    import csv

    folder = tmp_path / "runs"
    record(folder / "run.mcap", irb)
    table = tmp_path / "table.csv"
    assert review_main([str(folder), "--csv", str(table), "--sort", "peak_qdot", "--no-figures"]) == 0
    assert "1 run(s), 1 reviewed" in capsys.readouterr().out
    (row,) = list(csv.DictReader(table.open()))
    assert row["run"] == "run" and float(row["peak_qdot"]) > 0


def test_a_run_recorded_with_status_decimation_is_reviewed_at_every_cycle(tmp_path, irb):
    """With status_decimation: 10 the status comes every tenth cycle (and at each change of code): the review
    took the status' times for the cycles, so it counted a tenth of them and measured q̈ over ten-cycle steps
    (0.838 → 0.132 rad/s² in one run). The commands mark every cycle; each takes the last status before it."""
    every = review_recording(record(tmp_path / "every" / "run.mcap", irb), draw_figures=False).analyses[0]
    decimated_path = record(
        tmp_path / "decimated" / "run.mcap", irb, parameters={**GDLS, "status_decimation": 10}, status_every=10
    )
    decimated = review_recording(decimated_path, draw_figures=False).analyses[0]
    assert sum(decimated.status_counts.values()) < sum(every.status_counts.values()) / 3  # decimated indeed
    assert every.metrics is not None and decimated.metrics is not None and decimated.trace is not None
    assert len(decimated.trace.times) == len(every.trace.times)
    assert decimated.metrics.peak_joint_acceleration == pytest.approx(every.metrics.peak_joint_acceleration, rel=1e-9)
    assert decimated.metrics.peak_joint_velocity == pytest.approx(every.metrics.peak_joint_velocity, rel=1e-12)
    from gdls_ik.review.summary import run_table

    line = run_table(decimated).splitlines()[1]
    assert line.startswith("500 cycles (51 status messages: status_decimation 10)"), line
