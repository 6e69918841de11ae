"""Tuning from recordings: runs recorded by a real ik_node, replayed through its cycle for every candidate."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import PoseStamped, Twist
from rclpy.node import Node
from ros_support import Ros, start_node, stop_node
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

from gdls_ik import load_robot
from gdls_ik.control.limits import CycleState, LimitStages
from gdls_ik.control.status import StatusCode
from gdls_ik.exceptions import GdlsIkError, InvalidParameterError
from gdls_ik.recording.reader import run_files
from gdls_ik.resolvers import Resolver
from gdls_ik.ros.conversions import pose_message, twist_message
from gdls_ik.ros.ik_node import IkNode
from gdls_ik.ros.sim_arm import SimArmNode
from gdls_ik.tuning import TuneSettings, read_provenance, tune
from gdls_ik.tuning.cli import RECORDING_GA, main
from gdls_ik.tuning.objective import ReplayObjective, penalised
from gdls_ik.tuning.recorded_run import ReplayError, extract_run
from gdls_ik.tuning.replay import (
    Window,
    damping_reach,
    replay,
    replay_together,
    replay_windows,
    singular_profile,
)
from gdls_ik.tuning.settings import default_max_joint_velocity
from gdls_ik.tuning.singular import find_near_singular

#: IRB 2000 home (q5 = 0.15): the wrist singularity q5 = 0 lies 0.15 rad away.
HOME = [0.0, np.pi / 12, -np.pi / 2, 0.0, 0.15, 0.0]
RATE = 100.0


def wrist_twist(speed: float = 0.3, across: float = 0.04) -> list[float]:
    """A constant base-frame twist from HOME through the wrist singularity, as an operator holding a stick sends:
    the motion that turns q5 towards 0 at ``speed`` rad/s, plus ``across`` along u₆ of J at q5 = 0, the direction
    the singularity loses (without it the path needs no damping at all)."""
    robot = load_robot("irb2000")
    qdot = np.zeros(robot.dof)
    qdot[4] = -speed
    u, _, _ = np.linalg.svd(robot.jacobian(np.array(robot.near_singular)))
    return [float(v) for v in robot.jacobian(np.array(HOME)) @ qdot + across * u[:, -1]]


def record_teleop(
    ros: Ros,
    folder: Path,
    name: str,
    seconds: float,
    twist: list[float],
    *,
    robot: str = "irb2000",
    q0: list[float] | None = None,
    parameters: dict | None = None,
    process: bool = False,
    kill: bool = False,
    operator: Callable[[Ros, Node, float], bool] | None = None,
) -> Path:
    """A run of a real ik_node (recording; in this process, or its own with ``process``: then ``kill`` ends it with
    SIGKILL, leaving a torn file) driving a simulated arm in this process, ``twist`` streamed at RATE for
    ``seconds``. ``operator(ros, probe, elapsed)``, if given, is called once before the stream (elapsed < 0: to
    connect) and every period before the twist, and may do more (pause the node, send a pose target); the twist
    is sent when it returns True. Returns the run's first file."""
    overrides = {
        "robot": robot,
        "rate_hz": RATE,
        "recording.folder": str(folder),
        "recording.file": name,
        "recording.flush_period": 0.1,
        **(parameters or {}),
    }
    node = None if process else ros.add(IkNode(overrides=overrides, **ros.kwargs()))
    child = start_node("ik_node", overrides, ros.domain_id, ros.namespace) if process else None
    arm = ros.add(
        SimArmNode(
            overrides={"robot": robot, "rate_hz": RATE, "initial_positions": [float(v) for v in q0 or HOME]}, **ros.kwargs()
        )
    )
    probe = ros.node(f"operator_{name.replace('.', '_').replace('-', '_')}")
    publisher = probe.create_publisher(Twist, "twist_cmd", 100)
    commands: list[int] = []
    probe.create_subscription(Float64MultiArray, "joint_velocity_cmd", lambda m: commands.append(1), 10)
    assert ros.spin_until(lambda: publisher.get_subscription_count() > 0 and len(commands) > 5, 30.0)
    if operator is not None:
        operator(ros, probe, -1.0)
    start = time.monotonic()
    next_at = start
    while time.monotonic() - start < seconds:
        if operator is None or operator(ros, probe, time.monotonic() - start):
            publisher.publish(twist_message(twist))
        next_at += 1.0 / RATE
        ros.spin_for(max(0.0, next_at - time.monotonic()))
    ros.spin_for(0.3)
    if child is not None:
        if kill:
            child.kill()
            child.wait(timeout=10)
        else:
            code, output = stop_node(child)
            assert code == 0, output
        path = folder / name
    else:
        assert node is not None
        path = node.recorder_path
        node.close()
        ros.executor.remove_node(node)
    ros.executor.remove_node(arm)
    arm.destroy_node()
    assert path is not None and path.exists()
    return path


#: The held-out test's training run: far from the wrist singularity (q5 = 0.9 → 0.6), recorded with strong damping.
FAR = [0.0, np.pi / 12, -np.pi / 2, 0.0, 0.9, 0.0]
STRONG = {"lambda_max": 0.3, "epsilon": 0.12}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Runs of a real ik_node, made once: through the wrist singularity (whole, split, torn), of another robot, and
    one far from any singularity."""
    folder = tmp_path_factory.mktemp("recordings")
    harness = Ros()
    try:
        made = {
            "wrist": record_teleop(harness, folder / "wrist", "wrist.mcap", 3.0, wrist_twist()),
            "split": record_teleop(
                harness,
                folder / "split",
                "split.mcap",
                3.0,
                wrist_twist(),
                parameters={"recording.max_file_size": 40_000, "recording.chunk_size": 4096},
            ),
            "torn": record_teleop(harness, folder / "torn", "torn.mcap", 3.0, wrist_twist(), process=True, kill=True),
            "ur5e": record_teleop(
                harness, folder / "ur5e", "ur5e.mcap", 1.0, [0.02, 0, 0, 0, 0, 0], robot="ur5e", q0=[0, -1.2, 1.2, -1.5, -1.5, 0]
            ),
            "far": record_teleop(harness, folder / "far", "far.mcap", 1.0, wrist_twist(across=0.0), q0=FAR, parameters=STRONG),
            "fast": record_teleop(harness, folder / "fast", "fast.mcap", 3.0, wrist_twist(across=0.08)),
            "decimated": record_teleop(
                harness, folder / "decimated", "decimated.mcap", 2.0, wrist_twist(), parameters={"status_decimation": 10}
            ),
        }
    finally:
        harness.close()
    return made


def tune_cli(*args: str) -> tuple[int, str, str]:
    """``gdls-tune`` in this process: (exit code, stdout, stderr)."""
    import contextlib
    import io

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["--quiet", *args])
    return code, out.getvalue(), err.getvalue()


SMALL_GA = ("--population", "24", "--generations", "6", "--seed", "3")


def test_a_replay_with_the_recorded_parameters_reproduces_the_recorded_run(runs):
    """The node's own parameters replayed through its cycle on the simulated arm give back what it did: the same
    path of q (the recorded one came from the same model's simulated arm, integrated in real time) and commands."""
    robot = load_robot("irb2000")
    run = extract_run(runs["wrist"], robot)
    assert run.complete and run.active.sum() > 0.8 * run.cycles > 100
    parameters = {p: np.array([float(run.parameters[p])]) for p in ("lambda_max", "epsilon")}
    resolver = Resolver("gdls", **parameters)
    window = Window(int(np.argmax(run.active)), run.cycles)
    q_path = []
    score = replay(robot, run, window, resolver, lambda b: Resolver("gdls"), run.config, trace=q_path)
    replayed = np.array(q_path)[:, 0]  # (cycles, n), row 0
    recorded = np.array([run.state(k) for k in range(window.start, window.stop)])
    # The recorded q lags the command by a joint-state period and the arm ran on its own clock: a few mrad. A stall
    # of this process longer than the simulated arm's step cap (SimulatedArm.max_step, 50 ms) moved that arm less
    # than the replay, which holds the command as a velocity controller does: at most Δ per second of excess.
    holds = run.holds()[window.start : window.stop]
    stalled = float(np.clip(holds - 0.05, 0.0, None).sum())
    assert np.abs(replayed - recorded).max() < 0.03 + run.config.max_joint_velocity * stalled
    assert np.abs(replayed[-1] - replayed[0]).max() > 0.2  # it moved (not vacuous)
    assert score.peak_joint_velocity[0] > 0.5


def test_a_run_with_status_decimation_is_replayed_at_every_cycle_not_every_tenth(runs):
    """With status_decimation: 10 the status comes every tenth cycle: the replay took its times for the cycles and
    ran at a tenth of the node's rate, so a tune on it could break Δ on the cycles it skipped. The commands mark
    every cycle; each cycle takes the last status before it."""
    from gdls_ik.recording.reader import read_recording

    robot = load_robot("irb2000")
    decimated = extract_run(runs["decimated"], robot)
    recording = read_recording(runs["decimated"])
    commands = recording.find("std_msgs/msg/Float64MultiArray", "/joint_velocity")
    status = recording.find("std_msgs/msg/Float64MultiArray", "/status")
    assert commands is not None and status is not None
    assert status.count < commands.count / 3  # the status did come every tenth cycle (or on a change)
    assert decimated.cycles == commands.count  # a cycle for every command: every cycle the node ran
    assert any("status_decimation" in note for note in decimated.notes)
    assert decimated.active.sum() > 0.8 * decimated.cycles


def status_messages(path: Path) -> int:
    """How many status messages (one a cycle) the MCAP file at ``path`` holds, read with the mcap library."""
    from mcap.reader import make_reader

    with path.open("rb") as stream:
        return sum(1 for _, channel, _ in make_reader(stream).iter_messages() if channel.topic.endswith("ik_node/status"))


def test_a_split_run_counts_as_one_and_a_torn_one_gives_what_it_holds(runs):
    files = run_files(runs["split"])
    assert len(files) >= 2
    robot = load_robot("irb2000")
    first, last = extract_run(files[0], robot), extract_run(files[-1], robot)
    assert first.cycles == last.cycles and first.files == last.files == tuple(files)
    # The run's cycles are all its files' status messages, not one file's part. Counted per file with the mcap
    # library: how many cycles the node ran in 3 s depends on the machine's speed, what the files hold does not.
    per_file = [status_messages(f) for f in files]
    assert first.cycles == sum(per_file) and max(per_file) < first.cycles
    torn = extract_run(runs["torn"], robot)
    assert not torn.complete and torn.active.sum() > 50
    code, out, err = tune_cli("--from-recording", *map(str, files), str(runs["torn"]), "--dry-run", *SMALL_GA)
    assert code == 0, err
    assert "2 run(s)" in out


def test_a_recording_tune_takes_the_recording_ga_size_unless_given(runs, tmp_path):
    """--from-recording without --population runs RECORDING_GA's population; a given --generations still wins."""
    out = tmp_path / "tuned.yaml"
    code, _, err = tune_cli("--from-recording", str(runs["wrist"]), "--out", str(out), "--generations", "2", "--seed", "3")
    assert code == 0, err
    ga = read_provenance(out)["ga"]
    assert (ga["population"], ga["generations"]) == (RECORDING_GA["population"], 2)


def test_a_recording_of_another_robot_is_refused(runs):
    code, out, err = tune_cli("--robot", "irb2000", "--from-recording", str(runs["ur5e"]), "--dry-run")
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and "ur5e" in err and "irb2000" in err


def test_the_windows_drop_only_cycles_that_do_not_change_the_objective(runs):
    """σ_w from the law: for gdls ε_hi·√(ln 10³); the windowed objective equals the whole run's within the bound
    the module docstring states, while replaying fewer cycles."""
    robot = load_robot("irb2000")
    assert damping_reach("gdls", {"lambda_max": (0.0, 1.0), "epsilon": (1e-4, 0.05)}, {}) == pytest.approx(
        0.05 * np.sqrt(np.log(1e3)), rel=0.03
    )
    assert damping_reach("dls", {"lambda_max": (0.0, 1.0)}, {}) == np.inf
    run = extract_run(runs["far"], robot)
    sigma, _ = singular_profile(robot, run)
    assert sigma.min() > 0.15  # far from the singularity
    settings = TuneSettings(objective="replay", recordings=(str(runs["far"]),), max_joint_velocity=0.8)
    narrow = replace(settings, bounds={**settings.bounds, "epsilon": (1e-4, 0.06)}).resolve(robot)
    wide = replace(settings, bounds={**settings.bounds, "epsilon": (1e-4, 1.0)}).resolve(robot)
    with pytest.raises(InvalidParameterError, match="never come near a singularity"):
        ReplayObjective(robot, narrow, [run])  # σ_w = 0.16 < σ_min everywhere: nothing to replay
    whole = ReplayObjective(robot, wide, [run])
    assert sum(int(run.active[w.start : w.stop].sum()) for _, w, _ in whole.windows) == run.active.sum()  # every solved cycle
    values = {"lambda_max": np.array([0.0, 0.05, 0.3]), "epsilon": np.array([0.01, 0.03, 0.05])}
    error = whole.evaluate(values).objective
    # every one of these damps below 1e-3·λ_max at σ ≥ 0.16: (1e-3·λ_max/σ)²·∫‖Ẋ‖ bounds what the windows leave out
    assert np.all(error <= (1e-3 * 0.3 / 0.15) ** 2 * whole.bound + 1e-12)


def test_a_real_ga_on_a_recording_beats_the_recorded_parameters(runs):
    robot = load_robot("irb2000")
    run = extract_run(runs["wrist"], robot)
    settings = TuneSettings(objective="replay", recordings=(str(runs["wrist"]),), population=30, generations=8, seed=2).resolve(
        robot
    )
    problem = ReplayObjective(robot, settings, [run])
    result = tune(robot, settings=settings, problem=problem)
    current = {p: np.array([float(run.parameters[p])]) for p in ("lambda_max", "epsilon")}
    tuned = {p: np.array([result.parameters[p]]) for p in ("lambda_max", "epsilon")}
    delta = 0.8
    score_current = penalised(problem.evaluate(current), delta, problem.bound, settings.penalty)[0]
    score_tuned = penalised(problem.evaluate(tuned), delta, problem.bound, settings.penalty)[0]
    assert result.feasible and score_tuned <= score_current
    assert result.objective == pytest.approx(problem.evaluate(tuned).objective[0], rel=1e-9)


def test_a_result_worse_on_the_held_out_runs_is_not_written_unless_forced(runs, tmp_path):
    """Tuned on a run far from the singularity with λ_max bounded to 0.01, any result damps too little for a
    held-out run through it (‖q̇*‖ ≈ |u₆ᵀẊ|/(2λ_max) ≫ Δ) where the recorded strong damping meets Δ: refused, exit 2,
    one line, nothing written; --force writes."""
    out_file = tmp_path / "tuned.yaml"
    bounds = ("--epsilon-bounds", "1e-4", "1", "--lambda-max-bounds", "0", "0.01")  # σ_w ≫ σ_min: all of the far run
    args = ("--from-recording", str(runs["far"]), "--holdout", str(runs["fast"]), *bounds, "--out", str(out_file), *SMALL_GA)
    code, out, err = tune_cli(*args)
    assert code == 2, (out, err)
    refusals = [line for line in err.splitlines() if "not written" in line]  # after the tune's own warnings
    assert len(refusals) == 1 and "held-out" in refusals[0] and not out_file.exists(), err
    assert "current (recorded in far.mcap)" in out
    code, out, err = tune_cli(*args, "--force")
    assert code == 0, err
    provenance = read_provenance(out_file)
    assert provenance is not None and provenance["problem"]["objective"] == "replay"
    assert provenance["problem"]["recordings"] == [str(runs["far"])]
    written = yaml.safe_load(out_file.read_text())["ik_node"]["ros__parameters"]
    assert written["lambda_max"] <= 0.01 and written["method"] == "gdls"


def test_a_urdf_arm_needs_no_robot_file():
    """Δ from the URDF's slowest joint (stated), a near-singular configuration found by minimising σ_min."""
    urdf = Path(__file__).parent / "data" / "ur5e.urdf"
    robot = load_robot(urdf, base_link="base", tip_link="tool0")
    q, sigma = find_near_singular(robot)
    assert sigma < 1e-5 and np.all(q >= robot.lower) and np.all(q <= robot.upper)
    assert default_max_joint_velocity(robot) == pytest.approx(float(robot.velocity_limit.min()))
    code, out, err = tune_cli(
        "--robot",
        str(urdf),
        "--base-link",
        "base",
        "--tip-link",
        "tool0",
        "--max-linear-speed",
        "0.2",
        "--max-angular-speed",
        "0.5",
        "--dry-run",
        *SMALL_GA,
    )
    assert code == 0, err
    assert f"Δ = {robot.velocity_limit.min():g} rad/s: the smallest joint velocity limit of the model" in out


def test_a_urdf_arm_without_speed_caps_is_refused_naming_the_flags():
    """A URDF has no speed caps: the static objective has no twist, and the one-line error names the way out."""
    urdf = Path(__file__).parent / "data" / "ur5e.urdf"
    code, out, err = tune_cli("--robot", str(urdf), "--base-link", "base", "--tip-link", "tool0", "--dry-run", *SMALL_GA)
    assert code == 2, (out, err)
    assert err.count("\n") == 1 and "no twist to resolve" in err, err
    for flag in ("--max-linear-speed", "--max-angular-speed", "--from-recording"):
        assert flag in err, err


def test_a_recording_tune_keeps_the_max_joint_velocity_the_node_ran_with(runs, tmp_path):
    """Δ with --from-recording is the one the recorded node ran with, not the model's slowest joint (π rad/s on the
    UR5e): printed, and written to the params file (which --apply would set on the node); a given Δ still wins."""
    run = extract_run(runs["ur5e"])
    recorded = float(run.parameters["max_joint_velocity"])
    assert run.robot is not None and recorded < float(run.robot.velocity_limit.min())  # not vacuous: they differ
    out_file = tmp_path / "tuned.yaml"
    tune = ("--from-recording", str(runs["ur5e"]), "--objective", "static", *SMALL_GA)
    code, out, err = tune_cli(*tune, "--out", str(out_file))
    assert code == 0, err
    assert f"Δ = {recorded:g} rad/s: the max_joint_velocity ik_node ran with, recorded in ur5e.mcap" in out, out
    assert f"Δ = {recorded:g} rad/s, seed 3" in out, out
    written = yaml.safe_load(out_file.read_text())["ik_node"]["ros__parameters"]
    assert written["max_joint_velocity"] == pytest.approx(recorded)
    code, out, err = tune_cli(*tune, "--dry-run", "--max-joint-velocity", "0.5")
    assert code == 0 and "Δ = 0.5 rad/s: given" in out, (out, err)


def test_of_runs_recorded_at_different_speeds_the_slowest_bounds_the_tune(runs):
    """Runs recorded at different Δ: the smallest, named in the printed line (the others' too)."""
    from gdls_ik.tuning.cli import recorded_max_joint_velocity

    robot = load_robot("irb2000")
    wrist, far = extract_run(runs["wrist"], robot), extract_run(runs["far"], robot)
    slow = replace(far, parameters={**far.parameters, "max_joint_velocity": 0.5})
    delta, source = recorded_max_joint_velocity(robot, [wrist, slow], None)
    assert delta == 0.5 and "smallest" in source and "far.mcap" in source and "wrist.mcap 0.8" in source
    unrecorded = replace(wrist, parameters={})
    assert recorded_max_joint_velocity(robot, [unrecorded], None) == (0.8, "the robot file's, the runs record none")
    assert recorded_max_joint_velocity(robot, [wrist, slow], 1.5) == (1.5, "given")


def test_a_max_joint_velocity_lowered_while_recording_bounds_the_tune(ros, tmp_path):
    """Δ lowered on the running node while it records (on /parameter_events): the tune takes the lowered Δ, not
    the start value of the recording's metadata, which --apply would set back."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    from gdls_ik.tuning.cli import recorded_max_joint_velocity

    state: dict[str, object] = {}

    def lower(ros: Ros, probe: Node, elapsed: float) -> bool:
        if elapsed < 0:
            state["client"] = probe.create_client(SetParameters, "ik_node/set_parameters")
        elif elapsed > 0.5 and "lowered" not in state:
            request = SetParameters.Request(parameters=[Parameter("max_joint_velocity", value=0.5).to_parameter_msg()])
            assert ros.call(state["client"], request).results[0].successful  # sent again if its answer is lost
            state["lowered"] = True
        return True

    path = record_teleop(ros, tmp_path, "lowered.mcap", 1.5, wrist_twist(), operator=lower)
    assert state.get("lowered")
    robot = load_robot("irb2000")
    run = extract_run(path, robot)
    assert run.parameters["max_joint_velocity"] == 0.8  # the metadata: in effect when the recording started
    lowered = [v for _, n, v in run.parameter_changes if n == "max_joint_velocity"]
    assert lowered and set(lowered) == {0.5}  # once, or again if the service's answer was lost and it was resent
    delta, _ = recorded_max_joint_velocity(robot, [run], None)
    assert delta == 0.5


def test_held_out_runs_that_never_come_near_a_singularity_do_not_block_the_tune(runs, tmp_path):
    """Held-out runs far from any singularity cannot tell the parameter sets apart: one line says so and names them,
    and the tuned values are written (not refused as worse, not the training data's error)."""
    out_file = tmp_path / "tuned.yaml"
    bounds = ("--epsilon-bounds", "1e-4", "0.05")  # σ_w = 0.13 < σ_min of the far run everywhere
    code, out, err = tune_cli(
        "--from-recording", str(runs["wrist"]), "--holdout", str(runs["far"]), *bounds, "--out", str(out_file), *SMALL_GA
    )
    assert code == 0, (out, err)
    notes = [line for line in err.splitlines() if "cannot tell the parameter sets apart" in line]
    assert len(notes) == 1 and "far.mcap" in notes[0], err
    assert "there is no damping to tune" not in err and "not written" not in err, err
    assert out_file.exists() and "ik_node" in yaml.safe_load(out_file.read_text())


def test_the_help_says_what_the_defaults_are(capsys, monkeypatch):
    """--help states the defaults the code takes, and every schema setting of the tuner has its flag."""
    from gdls_ik.tuning.cli import _parser, _settings
    from gdls_ik.tuning.settings import SCHEMA

    monkeypatch.setenv("COLUMNS", "2000")  # no wrapping (textwrap would break --from-recording at its hyphens)
    with pytest.raises(SystemExit):
        main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "default static, replay with --from-recording" in text
    assert "with --from-recording the max_joint_velocity the runs were recorded with" in text
    assert "the model's smallest joint velocity limit" in text
    assert "found by minimising it" in text
    assert text.count("with --from-recording, where it gives none or 0, the largest") == 2
    assert "(replay:" in text
    flags = {action.dest for action in _parser()._actions}
    assert set(SCHEMA) <= flags, set(SCHEMA) - flags
    assert _settings(_parser().parse_args(["--penalty", "3"])).penalty == 3.0


def test_the_progress_bar_redraws_on_a_terminal_and_prints_lines_on_a_pipe():
    import io

    from gdls_ik.tuning.progress import ProgressBar

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    pipe, terminal = io.StringIO(), Terminal()
    for stream in (pipe, terminal):
        bar = ProgressBar("Σ∫‖ė_x‖", 0.8, stream=stream)
        for generation in range(1, 21):
            bar(generation, 40, 1.0 / generation, 0.5)
        bar.close()
    lines = pipe.getvalue().splitlines()
    assert len(lines) == 2 and all("ETA" in line and "gen" in line and "best" in line for line in lines)
    assert "\r" not in pipe.getvalue()
    assert terminal.getvalue().count("\r") == 20 and terminal.getvalue().endswith("\n")


def test_windows_replayed_in_lockstep_score_as_one_at_a_time(runs):
    """The batched replay of several windows (rows window-major) gives each row the numbers its window gives alone,
    also when the windows' node parameters differ (each config's limit stages on its own rows)."""
    robot = load_robot("irb2000")
    run = extract_run(runs["wrist"], robot)
    first = int(np.argmax(run.active))
    windows = [Window(first, first + 60), Window(first + 40, first + 150), Window(first + 100, run.cycles)]
    configs = [run.config, run.config.updated(max_joint_velocity=0.3), run.config]
    values = {"lambda_max": np.array([0.05, 0.2, 0.6]), "epsilon": np.array([0.01, 0.03, 0.08])}
    alone = [
        replay(robot, run, w, Resolver("gdls", **values), lambda b: Resolver("gdls"), c)
        for w, c in zip(windows, configs, strict=True)
    ]
    tiled = Resolver("gdls", **{p: np.tile(v, len(windows)) for p, v in values.items()})
    segments = list(zip([run] * 3, windows, configs, strict=True))
    together = replay_together(robot, segments, tiled, lambda b: Resolver("gdls"))
    for i, score in enumerate(alone):
        block = slice(3 * i, 3 * i + 3)
        np.testing.assert_allclose(together.error_integral[block], score.error_integral, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(together.peak_joint_velocity[block], score.peak_joint_velocity, rtol=1e-12)
    assert np.all(together.error_integral > 0)  # every window damps (not vacuous)
    faster = replay(robot, run, windows[1], Resolver("gdls", **values), lambda b: Resolver("gdls"), run.config)
    assert not np.allclose(faster.error_integral, alone[1].error_integral, rtol=1e-3)  # the slower Δ mattered


# -- what the node did besides solving twists: pauses and pose targets ------------------------------------------
#: The span (s after the stream starts) of the operator's pause, and of the pose target sent instead of twists.
PAUSE = (1.0, 1.6)
POSE = (1.0, 1.8)


def pausing(ros: Ros, probe: Node, elapsed: float, state: dict = {}) -> bool:  # noqa: B006 - one run at a time
    """Pauses ik_node (~/pause) over PAUSE and resumes it; twists keep streaming (the node ignores them)."""
    if elapsed < 0:
        state[id(probe)] = probe.create_client(SetBool, "ik_node/pause")
        assert state[id(probe)].wait_for_service(timeout_sec=30.0)
        return False
    client = state[id(probe)]
    want = PAUSE[0] <= elapsed < PAUSE[1]
    if state.get((id(probe), "on"), False) != want:
        assert ros.call(client, SetBool.Request(data=want)).success
        state[(id(probe), "on")] = want
    return True


def pose_targeting(ros: Ros, probe: Node, elapsed: float, state: dict = {}) -> bool:  # noqa: B006 - one run at a time
    """Over POSE, a pose target 3 cm from HOME's tool position on ~/target_pose instead of twists."""
    if elapsed < 0:
        publisher = state[id(probe)] = probe.create_publisher(PoseStamped, "ik_node/target_pose", 10)
        assert ros.spin_until(lambda: publisher.get_subscription_count() > 0, 30.0)
        target = load_robot("irb2000").forward(np.array(HOME))
        target[:3, 3] += [0.03, 0.0, -0.02]
        state[(id(probe), "target")] = target
        return False
    if not POSE[0] <= elapsed < POSE[1]:
        return True
    state[id(probe)].publish(pose_message(state[(id(probe), "target")], "", time.time_ns()))
    return False


@pytest.fixture(scope="module")
def operated(tmp_path_factory):
    """Runs of a real ik_node through the wrist singularity with a pause in them, and with a pose target."""
    folder = tmp_path_factory.mktemp("operated")
    harness = Ros()
    try:
        made = {
            "paused": record_teleop(harness, folder / "paused", "paused.mcap", 3.0, wrist_twist(), operator=pausing),
            "pose": record_teleop(harness, folder / "pose", "pose.mcap", 3.0, wrist_twist(), operator=pose_targeting),
        }
    finally:
        harness.close()
    return made


def recorded_codes(path: Path) -> np.ndarray:
    """The status code of every recorded cycle, in time order."""
    from gdls_ik.recording.reader import read_recording

    recording = read_recording(path)
    messages, _ = recording.decode(next(t for t in recording.topics.values() if t.name.endswith("ik_node/status")))
    return np.array([int(m.data[0]) for m in messages])


def recorded_parameters_replay(run, robot, window, trace):
    resolver = Resolver("gdls", **{p: np.array([float(run.parameters[p])]) for p in ("lambda_max", "epsilon")})
    return replay(robot, run, window, resolver, lambda b: Resolver("gdls"), run.config, trace=trace)


def test_a_paused_span_is_replayed_as_the_zeros_the_node_published(operated):
    """While paused the node published zeros and ignored the twists that kept coming; resumed, it ramped up from
    zero. The replay does the same: no step out of a paused cycle, and the recorded path otherwise."""
    robot = load_robot("irb2000")
    run = extract_run(operated["paused"], robot)
    codes = recorded_codes(operated["paused"])
    assert len(codes) == run.cycles
    np.testing.assert_array_equal(run.paused, codes == StatusCode.PAUSED)
    # the pause's length is the node's wall time: its cycles are held to the recorded codes above, not to seconds
    assert 10 < run.paused.sum() < run.cycles - 10 and not run.active[run.paused].any()
    assert any("paused cycle" in note for note in run.notes)
    window = Window(int(np.argmax(run.active)), run.cycles)
    trace: list[np.ndarray] = []
    recorded_parameters_replay(run, robot, window, trace)
    replayed = np.array(trace)[:, 0]
    recorded = np.array([run.state(k) for k in range(window.start, window.stop)])
    paused = run.paused[window.start : window.stop]
    held = replayed[1:][paused[:-1]] - replayed[:-1][paused[:-1]]  # the step out of each paused cycle
    assert np.abs(held).max() == 0.0
    holds = run.holds()[window.start : window.stop]
    stalled = float(np.clip(holds - 0.05, 0.0, None).sum())  # see the reproduction test above
    assert np.abs(replayed - recorded).max() < 0.03 + run.config.max_joint_velocity * stalled
    assert np.abs(replayed[-1] - replayed[0]).max() > 0.2  # it moved before and after the pause (not vacuous)


def test_pose_target_cycles_are_not_replayed_and_the_windows_go_on_after_them(operated):
    """The pose law's twist is not recorded: the cycles that tracked the pose target are counted and cut out of
    the windows, the part after them replayed from the recorded state."""
    robot = load_robot("irb2000")
    run = extract_run(operated["pose"], robot)
    assert 10 < run.pose.sum() < run.cycles - 10 and not run.active[run.pose].any()  # not vacuous, any timing
    assert any(f"{int(run.pose.sum())} cycle(s) tracking a pose target" in note for note in run.notes)
    windows = replay_windows(run, np.zeros(run.cycles), np.inf, 0.2)  # σ_w = inf: every solved cycle
    assert len(windows) == 2 and not any(run.pose[w.start : w.stop].any() for w in windows)
    assert windows[0].stop <= np.argmax(run.pose) and windows[1].start >= len(run.pose) - np.argmax(run.pose[::-1])
    for window in windows:
        trace: list[np.ndarray] = []
        recorded_parameters_replay(run, robot, window, trace)
        replayed = np.array(trace)[:, 0]
        recorded = np.array([run.state(k) for k in range(window.start, window.stop)])
        holds = run.holds()[window.start : window.stop]
        stalled = float(np.clip(holds - 0.05, 0.0, None).sum())
        assert np.abs(replayed - recorded).max() < 0.03 + run.config.max_joint_velocity * stalled


def test_the_replay_scores_as_the_node_cycle_run_row_by_row(runs):
    """The batched replay (every candidate a row of the limit stages) against the same replay written out with
    the node's one-command path (LimitStages.apply on a CycleState per candidate and cycle): scores and paths agree
    to rounding (rtol 1e-9: the resolver's batched and single solves agree to 1e-12 of max|q̇|, summed over
    ~300 cycles)."""
    robot = load_robot("irb2000")
    run = extract_run(runs["fast"], robot)
    config = run.config.updated(max_joint_velocity=0.5, joint_limit_margin=0.05)
    window = Window(int(np.argmax(run.active)), run.cycles)
    values = {"lambda_max": np.array([0.0, 0.02, 0.3]), "epsilon": np.array([0.01, 0.03, 0.08])}
    trace: list[np.ndarray] = []
    score = replay(robot, run, window, Resolver("gdls", **values), lambda b: Resolver("gdls"), config, trace)
    stages, integral, peak, limited = LimitStages(robot, config), np.zeros(3), np.zeros(3), 0
    for b in range(3):
        resolver = Resolver("gdls", **{p: float(v[b]) for p, v in values.items()})
        q, previous, last = run.state(window.start), run.previous_command(window.start), float(run.times[window.start - 1])
        for j, k in enumerate(range(window.start, window.stop)):
            np.testing.assert_allclose(trace[j][b], q, rtol=0, atol=1e-9)
            t = float(run.times[k])
            dt, last = min(max(t - last, 0.0), 2.0 / config.rate_hz), t
            state = CycleState(np.zeros(robot.dof), StatusCode.OK, previous, dt, q)
            if run.active[k]:
                jac = robot.jacobian(q)
                solution = resolver.solve(jac, run.twist[k])
                state.qdot, state.error, state.solved, state.jac, state.xdot = (
                    solution.qdot,
                    solution.cartesian_error,
                    True,
                    jac,
                    run.twist[k],
                )
                state.resolver = resolver
                integral[b] += np.linalg.norm(solution.cartesian_error) * run.holds()[k]
                peak[b] = max(peak[b], np.linalg.norm(solution.qdot))
            stages.margin.observe(q)
            stages.apply(state)
            limited += state.code == StatusCode.VELOCITY_LIMITED
            previous = state.qdot
            q = np.clip(q + run.holds()[k] * state.qdot, robot.lower, robot.upper)
    np.testing.assert_allclose(score.error_integral, integral, rtol=1e-9)
    np.testing.assert_allclose(score.peak_joint_velocity, peak, rtol=1e-9)
    assert limited > 20 and not run.tool.any()  # the speed limit acted (Δ = 0.5), base-frame twists


def test_the_replay_solves_the_cycles_the_node_solved(runs, operated):
    """The freshness rule (control/twist_freshness.py), the pause and the joint-state timeout, applied to the
    recorded receive times, give back which cycles the real node solved (its recorded status codes), but for a
    cycle or two where the twist's age crossed command_timeout between the node's clock and the recorder's."""
    from gdls_ik.control.status import SOLVED_CODES

    robot = load_robot("irb2000")
    for path in (runs["wrist"], runs["torn"], operated["paused"], operated["pose"]):
        run = extract_run(path, robot)
        solved = np.isin(recorded_codes(path), [int(c) for c in SOLVED_CODES]) & ~run.pose
        assert solved.sum() > 100
        assert (run.active != solved).sum() <= 2, path.name


def test_a_held_out_run_that_is_a_training_run_is_refused_before_the_ga(runs, tmp_path):
    """The same file in both lists, a copy of it, or a later file of a split training run was accepted: the
    "held-out" score was the training one, and the values were written as if checked on unseen runs."""
    import shutil

    split_files = run_files(runs["split"])
    assert len(split_files) > 1
    copy = tmp_path / "copy.mcap"
    shutil.copyfile(runs["wrist"], copy)
    out_file = tmp_path / "tuned.yaml"
    for train, held in ((runs["wrist"], runs["wrist"]), (runs["wrist"], copy), (split_files[0], split_files[-1])):
        code, _, err = tune_cli("--from-recording", str(train), "--holdout", str(held), "--out", str(out_file), *SMALL_GA)
        assert code == 2 and "is (part of) a run --from-recording tunes on" in err, err
        assert not out_file.exists()


def test_a_model_of_the_same_joints_and_kinematics_but_other_limits_is_another_robot(runs):
    """same_robot said it compared the limits and did not: a --robot model with joint limits of ±0.1 rad replayed
    an IRB 2000 recording (the replay clips the arm to them) and gave other tuned values, without a word."""
    robot = load_robot("irb2000")
    tight = replace(robot, lower=np.full(robot.dof, -0.1), upper=np.full(robot.dof, 0.1))
    slow = replace(robot, velocity_limit=robot.velocity_limit * 0.5)
    for other in (tight, slow):
        with pytest.raises(ReplayError, match=r"not 'irb2000'|records robot"):
            extract_run(runs["wrist"], other)
    assert extract_run(runs["wrist"], load_robot("irb2000")).cycles > 0


def test_a_split_run_with_a_file_missing_says_so(runs, tmp_path):
    """The middle file of a split run gone: the replay went on as if the run were whole, without a word."""
    import shutil

    files = run_files(runs["split"])
    assert len(files) >= 3
    for path in files:
        shutil.copyfile(path, tmp_path / path.name)
    (tmp_path / files[1].name).unlink()
    run = extract_run(tmp_path / files[0].name, load_robot("irb2000"))
    assert any("files missing" in note and files[1].name in note for note in run.notes), run.notes


def test_the_replay_is_not_integrated_through_a_gap_without_cycles(runs):
    """A second without cycles (the node inactive, a missing file, a long stall) counted as one cycle's hold: the
    replayed arm moved on the last command for all of it. The hold is one period there, and no window spans it."""
    run = extract_run(runs["wrist"], load_robot("irb2000"))
    k = run.cycles // 2
    while k in run.gaps():  # (a stall of the recording machine may have left gaps of its own)
        k += 1
    gapped = replace(run, times=np.where(np.arange(run.cycles) > k, run.times + 2.0, run.times))
    assert gapped.gaps().tolist() == sorted({*run.gaps().tolist(), k})
    assert gapped.holds()[k] == 1.0 / run.config.rate_hz and gapped.holds().max() <= gapped.gap
    windows = replay_windows(gapped, np.zeros(run.cycles), np.inf, 0.2)  # every solved cycle
    assert windows and not any(w.start <= g < w.stop - 1 for w in windows for g in gapped.gaps().tolist()), windows


def test_two_runs_of_one_file_name_in_two_folders_are_two_runs(ros, tmp_path):
    """A fixed recording.file gives every run the same run name: a day's run held out against another day's was
    refused as "a run --from-recording tunes on". The identity is the name, the node and the start."""
    from gdls_ik.tuning.cli import _check_held_out

    first = record_teleop(ros, tmp_path / "day1", "teleop.mcap", 0.5, wrist_twist())
    second = record_teleop(ros, tmp_path / "day2", "teleop.mcap", 0.5, wrist_twist())
    _check_held_out([str(first)], [str(second)])  # not refused
    with pytest.raises(GdlsIkError, match="tunes on"):
        _check_held_out([str(first)], [str(first)])


def test_held_out_scores_equal_but_for_rounding_do_not_refuse_the_write(runs, tmp_path, monkeypatch):
    """Held-out scores of ~1e-18 (both sets the pseudo-inverse there) differ in their last bits: 3.69e-18 against
    3.59e-18 was "worse", and nothing was written. Scores within 1e-9 of the problem's scale are equal."""
    from gdls_ik.tuning import cli

    score = cli._score
    calls: list[int] = []

    def scored(problem, values, settings):  # the real training scores; held-out ones at the rounding level
        objective, peak, penalised_score = score(problem, values, settings)
        calls.append(1)
        held_out = len(calls) % 2 == 0  # each row: training first, then held-out
        if not held_out:
            return objective, peak, penalised_score
        return 3.69e-18 if len(calls) == 2 else 3.59e-18, peak, 3.69e-18 if len(calls) == 2 else 3.59e-18

    monkeypatch.setattr(cli, "_score", scored)
    out_file = tmp_path / "tuned.yaml"
    args = ("--from-recording", str(runs["wrist"]), "--holdout", str(runs["fast"]), "--out", str(out_file), *SMALL_GA)
    code, _, err = tune_cli(*args)
    assert len(calls) == 4 and code == 0 and out_file.exists(), (code, err)
