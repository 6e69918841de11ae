"""``gdls-tune`` (``ros2 run gdls_ik tune``): tune a method's parameters offline and write them to a ROS 2 params file.

    gdls-tune --robot irb2000 --max-joint-velocity 0.8 --seed 1 --out config/tuned/irb2000.yaml
    gdls-tune --robot amtec --method mdls --objective trajectory --trajectory amtec_1
    gdls-tune --table config/tuned/table.yaml --sigma-range auto
    gdls-tune --robot my_arm.urdf --from-recording runs/*.mcap --holdout held_out.mcap --apply /ik_node

Exit codes: 0 written (or printed with --dry-run); 1 no candidate met ‖q̇*‖ ≤ Δ (nothing written);
2 bad input, or tuned values worse than the current ones on the held-out runs (without --force) — one line on
stderr, and any existing file untouched; 3 written, but the node given to --apply refused the values (it keeps
its own: all or none).
"""

from __future__ import annotations

import argparse
import math
import shlex
import sys
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from gdls_ik.control.config import IkConfig
from gdls_ik.exceptions import GdlsIkError
from gdls_ik.kinematics.robot import Robot, load_robot
from gdls_ik.presets.params_file import ParamsFileError, atomic_write, check_writable, write_parameters
from gdls_ik.recording.reader import read_metadata, run_files
from gdls_ik.resolvers.resolver import CDLS_SCOPES
from gdls_ik.tuning.objective import NoDampingToTuneError, ReplayObjective, penalised
from gdls_ik.tuning.progress import ProgressBar
from gdls_ik.tuning.recorded_run import ReplayRun, check_replayable, extract_run, same_robot
from gdls_ik.tuning.replay import EPSILON_REACH, epsilon_reach
from gdls_ik.tuning.settings import (
    CODINGS,
    DEFAULT_BOUNDS,
    GENE_PARAMETERS,
    OBJECTIVES,
    REDUCTIONS,
    SCALARS,
    SCHEMA,
    SIGMA_SWEEPS,
    TUNABLE,
    TWIST_SETS,
    TuneSettings,
    default_max_joint_velocity,
    max_joint_velocity_source,
    searched_parameters,
)
from gdls_ik.tuning.tuned_table import TABLE_METHODS, TABLE_OBJECTIVES, TABLE_ROBOTS, build_table, render_table
from gdls_ik.tuning.tuner import TuneResult, tune

PROG = "gdls-tune"
USAGE_ERROR = 2
INFEASIBLE = 1


class _Parser(argparse.ArgumentParser):
    """argparse whose errors are one line on stderr and exit code 2."""

    def error(self, message: str) -> NoReturn:
        print(f"{PROG}: {message}", file=sys.stderr)
        raise SystemExit(USAGE_ERROR)


def _help(name: str, text: str | None = None, default: str | None = None) -> str:
    """An option's help from the schema's ``tuner`` entry: its description, default (``default`` overrides the
    schema's, for a default that depends on other options) and domain."""
    entry = SCHEMA[name]
    default = default or (None if entry.default is None else str(entry.default))
    shown = "" if default is None else f"default {default}; "
    return f"{text or entry.description} ({shown}{entry.domain.text})".replace("%", "%%")


#: The GA's size for --from-recording unless given: two genes scored by replaying whole runs. Measured on a
#: 10-minute recording (bench/tune.py): 50 × 40 finds an objective within 0.6 % of Table 1's 300 × 100 in
#: about a ninth of the time (33–43 s against 384 s on this 2-core machine).
RECORDING_GA = {"population": 50, "generations": 40}


def _parser() -> _Parser:
    d = TuneSettings()
    text = (__doc__ or "").replace("``", "").split("\n\n")
    p = _Parser(prog=PROG, description=text[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.epilog = "\n\n".join([*text[1:], "Every choice is explained in docs/tuning.md."])
    problem = p.add_argument_group("problem (eq. 10-12)")
    problem.add_argument("--robot", help="built-in robot or model path (default irb2000; table: irb2000 and amtec)")
    problem.add_argument("--base-link", help="a URDF --robot: the chain's first link")
    problem.add_argument("--tip-link", help="a URDF --robot: the chain's tool link")
    problem.add_argument("--method", choices=TUNABLE, help=_help("method", "method to tune (table: all)"))
    problem.add_argument("--max-joint-velocity", type=float, metavar="DELTA", help=_help("max_joint_velocity"))
    problem.add_argument(
        "--objective", choices=OBJECTIVES, help=_help("objective", default=f"{d.objective}, replay with --from-recording")
    )
    problem.add_argument("--reduce", choices=REDUCTIONS, default=d.reduce, help=_help("reduce"))
    problem.add_argument("--sigma-range", nargs="+", metavar="SIGMA", help="LOW HIGH, or 'auto' (default 0 0.07, the paper's)")
    problem.add_argument("--sigma-points", type=int, default=d.sigma_points, help=_help("sigma_points"))
    problem.add_argument("--sigma-sweep", choices=SIGMA_SWEEPS, default=d.sigma_sweep, help=_help("sigma_sweep"))
    problem.add_argument(
        "--configuration", type=float, nargs="+", metavar="Q",
        help="static objective: q for U and σ_i (default: the robot file's near_singular; without one, e.g. a URDF, "
        "the q of smallest σ_min(J) found by minimising it from seeded starts inside the joint limits)",
    )  # fmt: skip
    problem.add_argument("--twist-set", choices=TWIST_SETS, default=d.twist_set, help=_help("twist_set"))
    problem.add_argument(
        "--twist", type=float, nargs=6, action="append", metavar="X", help="a fixed twist vx vy vz wx wy wz (repeatable)"
    )
    problem.add_argument("--twist-samples", type=int, default=d.twist_samples, help=_help("twist_samples"))
    problem.add_argument("--max-linear-speed", type=float, metavar="V", help=_help("max_linear_speed"))
    problem.add_argument("--max-angular-speed", type=float, metavar="W", help=_help("max_angular_speed"))
    problem.add_argument("--trajectory", action="append", metavar="NAME", help="trajectory objective: name or YAML (repeatable)")
    problem.add_argument("--cdls-scope", choices=CDLS_SCOPES, default=d.cdls_scope, help=_help("cdls_scope"))
    recorded = p.add_argument_group("from recordings (docs/tuning.md: Tuning from recordings)")
    recorded.add_argument(
        "--from-recording", nargs="+", action="extend", metavar="FILE",
        help="recorded ik_node runs to replay (objective replay; any file of a split run stands for the run)",
    )  # fmt: skip
    recorded.add_argument("--holdout", nargs="+", action="extend", metavar="FILE", help="held-out runs, scored, never tuned on")
    recorded.add_argument(
        "--force", action="store_true", help="write even when worse on the held-out runs than the current values"
    )
    ga = p.add_argument_group("genetic algorithm (Table 1)")
    for name, (low, high) in DEFAULT_BOUNDS.items():
        flag = "--" + name.replace("_", "-") + "-bounds"
        ga.add_argument(
            flag, type=float, nargs=2, metavar=("LOW", "HIGH"), help=f"search interval of {name} (default {low:g} {high:g})"
        )
    ga.add_argument("--bits", type=int, default=d.bits, help=_help("bits"))
    ga.add_argument("--coding", choices=CODINGS, default=d.coding, help=_help("coding"))
    for name in ("population", "generations"):  # None: Table 1's, or RECORDING_GA's with --from-recording
        default = f"default {getattr(d, name)}, {RECORDING_GA[name]} with --from-recording"
        ga.add_argument(f"--{name}", type=int, help=f"{SCHEMA[name].description} ({default}; {SCHEMA[name].domain.text})")
    ga.add_argument("--saturate", type=int, default=d.saturate, help=_help("saturate"))
    ga.add_argument("--tolerance", type=float, default=d.tolerance, help=_help("tolerance"))
    ga.add_argument("--elitism", type=int, default=d.elitism, help=_help("elitism"))
    ga.add_argument("--penalty", type=float, default=d.penalty, help=_help("penalty"))
    ga.add_argument("--crossover-probability", type=float, default=d.crossover_probability, help=_help("crossover_probability"))
    ga.add_argument(
        "--mutation-probability", type=float, nargs=2, default=list(d.mutation_probability), metavar=("LOW_FIT", "HIGH_FIT"),
        help="adaptive rates for below- and above-average solutions (default 0.10 0.02)",
    )  # fmt: skip
    ga.add_argument("--seed", type=int, default=d.seed, help=_help("seed"))
    out = p.add_argument_group("output")
    out.add_argument("--out", type=Path, help="params file to merge into (default config/tuned/<robot>.yaml)")
    out.add_argument("--node", default="ik_node", help="node section to write (default ik_node)")
    out.add_argument("--dry-run", action="store_true", help="tune and print, write nothing")
    out.add_argument("--table", type=Path, metavar="PATH", help="tune every robot × objective × method into a table instead")
    out.add_argument("--jobs", type=int, default=1, help="table: tunes run in parallel processes (default 1)")
    out.add_argument("--quiet", action="store_true", help="no progress bar")
    out.add_argument("--apply", metavar="NODE", help="set the written values on this running ik_node, all or none")
    out.add_argument("--apply-timeout", type=float, default=10.0, metavar="S", help="wait for NODE this long (default 10)")
    return p


def _sigma_range(values: list[str] | None) -> tuple[float, float] | str:
    if values is None:
        return TuneSettings().sigma_range
    if values == ["auto"]:
        return "auto"
    if len(values) != 2:
        raise GdlsIkError("--sigma-range takes LOW HIGH or 'auto'")
    try:
        low, high = (float(v) for v in values)
    except ValueError:
        raise GdlsIkError(f"--sigma-range takes numbers or 'auto', got {' '.join(values)}") from None
    return low, high


def _settings(args: argparse.Namespace) -> TuneSettings:
    """The settings the options give: every schema setting by its own name (``--sigma-points`` → ``sigma_points``),
    then the pairs, tables and lists; a table run leaves robot, method and objective open (None here)."""
    bounds = {name: tuple(getattr(args, f"{name}_bounds")) for name in DEFAULT_BOUNDS if getattr(args, f"{name}_bounds")}
    given = {name: getattr(args, name) for name in SCALARS if getattr(args, name, None) is not None}
    return TuneSettings(
        **given,
        robot=args.robot or "irb2000",
        sigma_range=_sigma_range(args.sigma_range),
        configuration=tuple(args.configuration) if args.configuration else None,
        twists=tuple(tuple(t) for t in args.twist) if args.twist else None,
        trajectories=tuple(args.trajectory) if args.trajectory else None,
        bounds={**DEFAULT_BOUNDS, **bounds},
        mutation_probability=tuple(args.mutation_probability),
    )


def summary(result: TuneResult) -> str:
    """What a tune prints: the parameters, the objective and the constraint."""
    values = "  ".join(f"{k} = {v:.6g}" if isinstance(v, float) else f"{k} = {v}" for k, v in result.parameters.items())
    s = result.settings
    where = f"σ in [{s.sigma_range[0]:g}, {s.sigma_range[1]:.4g}]" if s.objective == "static" else ", ".join(s.trajectories or ())
    if s.objective == "replay":
        where = f"{len(s.recordings or ())} recorded run(s)"
    return "\n".join(
        [
            f"{result.robot} {result.method}, {s.objective} objective ({where}), "
            f"Δ = {result.max_joint_velocity:g} rad/s, seed {s.seed}",
            f"  {values}",
            f"  {result.objective_label} = {result.objective:.6g}   peak ‖q̇*‖ = {result.peak_joint_velocity:.6g} rad/s   "
            f"margin {result.constraint_margin:.3g}",
            f"  {result.generations} generations, {result.evaluations} candidates scored, {result.seconds:.2f} s",
        ]
    )


#: The keys ik_node declares that a tune sets: the method, every resolver parameter, and Δ.
NODE_KEYS = ("method", *GENE_PARAMETERS, "cdls_scope", "max_joint_velocity")


def node_parameters(result: TuneResult) -> dict[str, Any]:
    """What goes under ``ik_node: ros__parameters:``: the method, its tuned parameters and Δ."""
    values = {"method": result.method, **result.parameters, "max_joint_velocity": result.max_joint_velocity}
    return {k: v for k, v in values.items() if k in NODE_KEYS}


def _tune_and_report(
    args: argparse.Namespace,
    robot: Robot,
    settings: TuneSettings,
    measure: str,
    delta: float,
    problem: ReplayObjective | None = None,
) -> TuneResult:
    """The GA run with its progress bar (unless ``--quiet``), its summary and warnings printed, and the reason
    on stderr when no candidate is feasible (the caller then writes nothing)."""
    bar = None if args.quiet else ProgressBar(measure, delta)
    try:
        result = tune(robot, settings=settings, problem=problem, progress=bar)
    finally:
        if bar is not None:
            bar.close()
    print(summary(result))
    for warning in result.warnings:
        print(f"{PROG}: warning: {warning}", file=sys.stderr)
    if not result.feasible:
        print(f"{PROG}: not written: no parameters meet ‖q̇*‖ ≤ Δ; raise Δ, widen the bounds or lower the speeds", file=sys.stderr)
    return result


def _run_one(args: argparse.Namespace, settings: TuneSettings) -> int:
    if args.apply and args.dry_run:
        raise GdlsIkError("--apply sets the values it writes: drop --dry-run (the file is the record of what was applied)")
    if args.from_recording or args.holdout:
        return _run_from_recordings(args, settings)
    robot = load_robot(settings.robot, args.base_link, args.tip_link)
    settings = replace(settings, robot=robot.name)
    if args.max_joint_velocity is None and robot.max_joint_velocity is None:  # a URDF: say where Δ came from
        delta = default_max_joint_velocity(robot)
        if delta is not None:
            print(f"Δ = {delta:g} rad/s: {max_joint_velocity_source(robot, None)} (--max-joint-velocity overrides)")
    resolved = settings.resolve(robot)  # bad settings fail here, before any work
    path = args.out or Path("config") / "tuned" / f"{robot.name}.yaml"
    if not args.dry_run:
        check_writable(path)
    measure = {"integral": "∫‖ė_x‖", "mean": "mean ‖ė_x‖", "max": "max ‖ė_x‖"}[resolved.reduce]
    result = _tune_and_report(args, robot, settings, measure, float(resolved.max_joint_velocity or 0.0))
    if not result.feasible:
        return INFEASIBLE
    if args.dry_run:
        return 0
    values = node_parameters(result)
    write_parameters(path, values, result.provenance(), node=args.node)
    keys = ", ".join(values)
    print(f"wrote {path} ({args.node}: {keys})")
    return _apply(args, values)


# -- from recordings -------------------------------------------------------------------------------------------
APPLY_REFUSED = 3


def _apply(args: argparse.Namespace, values: dict[str, Any]) -> int:
    """``--apply NODE``: set ``values`` on the running node, all or none, and print its answer."""
    if not args.apply:
        return 0
    from gdls_ik.ros.apply_parameters import apply_parameters  # rclpy: only when asked for

    answer = apply_parameters(args.apply, values, timeout=args.apply_timeout, on_resend=lambda line: print(line, file=sys.stderr))
    print(answer.text())
    return 0 if answer.successful else APPLY_REFUSED


def _distinct_runs(paths: list[str]) -> list[str]:
    """One path per run: the files of a split run (a shell glob names them all) count once."""
    seen: set[tuple[str, ...]] = set()
    out = []
    for path in paths:
        key = tuple(str(f) for f in run_files(path))
        if key not in seen:
            seen.add(key)
            out.append(path)
    return out


def _runs_of(paths: list[str]) -> set[str]:
    """What makes two runs the same: each file of the runs ``paths`` name (resolved), and each run's identity in
    its metadata — its ``run`` name, its node and when it started (a copy under another name is the same run;
    two runs of one ``recording.file`` name in two folders are not)."""
    keys: set[str] = set()
    for path in paths:
        for file in run_files(path):
            keys.add(str(Path(file).resolve()))
            metadata = read_metadata(file)
            if metadata.get("run") and metadata.get("started_at"):
                keys.add(f"run:{metadata['run']}|{metadata.get('node', '')}|{metadata['started_at']}")
    return keys


def _check_held_out(train: list[str], held: list[str]) -> None:
    """Refuse a held-out run that is (a file, a copy, a split part of) a training run: it would be tuned on."""
    training = _runs_of(train)
    for path in held:
        if _runs_of([path]) & training:
            raise GdlsIkError(
                f"{path} is (part of) a run --from-recording tunes on: a held-out run must be one the GA never "
                "sees; pick other runs (a shell glob may name both)"
            )


def _read_runs(paths: list[str], robot: Robot | None) -> list[ReplayRun]:
    runs = [extract_run(path, robot) for path in _distinct_runs(paths)]
    for run in runs:
        for note in run.notes:
            print(f"{PROG}: note: {run.name}: {note}", file=sys.stderr)
    return runs


def current_values(runs: list[ReplayRun], method: str) -> tuple[dict[str, float], str]:
    """The parameters to beat: the first run's recorded ones if it ran ``method``, else the paper's (the node's
    defaults)."""
    names = searched_parameters(method)
    for run in runs:
        if run.parameters.get("method") == method and all(p in run.parameters for p in names):
            return {p: float(run.parameters[p]) for p in names}, f"recorded in {run.name}"
    defaults = IkConfig()
    return {p: float(getattr(defaults, p)) for p in names}, "the paper's (ik_node's defaults)"


#: Held-out scores closer than this fraction of the problem's scale (the training and held-out objectives) are
#: equal: the tuned values are not worse.
HELD_OUT_RESOLUTION = 1e-9


def _score(problem: ReplayObjective, values: dict[str, float], settings: TuneSettings) -> tuple[float, float, float]:
    """(objective, peak ‖q̇*‖, penalised score) of one parameter set."""
    evaluation = problem.evaluate({p: np.array([v]) for p, v in values.items()})
    delta = float(settings.max_joint_velocity or 0.0)
    score = penalised(evaluation, delta, problem.bound, settings.penalty)
    return float(evaluation.objective[0]), float(evaluation.peak_joint_velocity[0]), float(score[0])


def _recorded_delta(run: ReplayRun) -> float | None:
    """The smallest ``max_joint_velocity`` the run's node ran with: the recorded ik parameters' and any it was
    changed to while it recorded (``/parameter_events``); None if none is recorded."""
    values = [run.parameters.get("max_joint_velocity")]
    values += [value for _, name, value in run.parameter_changes if name == "max_joint_velocity"]
    valid = [float(v) for v in values if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0.0]
    return min(valid) if valid else None


def recorded_max_joint_velocity(robot: Robot, runs: list[ReplayRun], given: float | None) -> tuple[float, str]:
    """Δ for a tune from ``runs`` and where it came from: ``given``, else the ``max_joint_velocity`` the runs were
    recorded with (the smallest if they differ: the tuned values must not raise the bound any node ran under),
    else the robot's default (:func:`default_max_joint_velocity`).

    Raises:
        GdlsIkError: none of these gives one.
    """
    if given is not None:
        return float(given), "given"
    deltas = [(run.name, _recorded_delta(run)) for run in runs]
    recorded = [(name, value) for name, value in deltas if value is not None]
    if recorded:
        name, delta = min(recorded, key=lambda item: item[1])
        unrecorded = [name for name, value in deltas if value is None]
        missing = f"; not recorded in {', '.join(unrecorded)}" if unrecorded else ""
        if all(value == delta for _, value in recorded):
            where = name if len(recorded) == 1 else f"all {len(recorded)} runs"
            return delta, f"the max_joint_velocity ik_node ran with, recorded in {where}{missing}"
        others = ", ".join(f"{n} {v:g}" for n, v in recorded if v != delta)
        return delta, f"the smallest max_joint_velocity the runs were recorded with, {name}'s ({others}{missing})"
    model = default_max_joint_velocity(robot)
    if model is None:
        raise GdlsIkError(f"robot {robot.name!r} has no joint velocity limits and the runs record no max_joint_velocity: "
                          "pass --max-joint-velocity")  # fmt: skip
    return model, f"{max_joint_velocity_source(robot, None)}, the runs record none"


@dataclass(frozen=True)
class RecordedProblem:
    """What ``--from-recording`` sets up: the arm, the resolved settings, the replay objective (None for another
    objective), and the training and held-out runs."""

    robot: Robot
    settings: TuneSettings
    problem: ReplayObjective | None
    runs: list[ReplayRun]
    held: list[ReplayRun]


def recorded_problem(args: argparse.Namespace, settings: TuneSettings) -> RecordedProblem:
    """The problem ``--from-recording`` (and ``--holdout``) pose, stating on stdout what it took from where."""
    if not args.from_recording:
        raise GdlsIkError("--holdout needs --from-recording (the runs to tune on)")
    robot = load_robot(args.robot, args.base_link, args.tip_link) if args.robot else None
    if args.holdout:
        _check_held_out(args.from_recording, args.holdout)
    runs = _read_runs(args.from_recording, robot)
    robot = robot or runs[0].robot
    assert robot is not None
    for run in runs[1:]:  # without --robot: every run must be of the first one's arm
        if run.robot is not None and not same_robot(robot, run.robot):
            raise GdlsIkError(f"{run.name} records robot {run.robot.name!r}, not {robot.name!r} like {runs[0].name}")
    held = _read_runs(args.holdout, robot) if args.holdout else []
    for run in held:  # before the GA, as a training run is (the held-out objective is built after it)
        check_replayable(run)
    delta, source = recorded_max_joint_velocity(robot, [*runs, *held], args.max_joint_velocity)
    print(f"Δ = {delta:g} rad/s: {source} (--max-joint-velocity overrides)")
    linear = max(run.max_speeds()[0] for run in runs)
    angular = max(run.max_speeds()[1] for run in runs)
    # the static objective's twist caps: given, the robot file's, or the recorded twists' maxima
    given_linear, given_angular = args.max_linear_speed, args.max_angular_speed
    max_linear = given_linear if given_linear is not None else robot.max_linear_speed or linear
    max_angular = given_angular if given_angular is not None else robot.max_angular_speed or angular
    objective = args.objective or "replay"
    bounds = dict(settings.bounds)
    if objective == "replay" and "epsilon" in searched_parameters(settings.method) and not args.epsilon_bounds:
        reach = epsilon_reach(robot, runs, delta)
        if reach > 0.0:
            bounds["epsilon"] = (DEFAULT_BOUNDS["epsilon"][0], max(EPSILON_REACH * reach, 2 * DEFAULT_BOUNDS["epsilon"][0]))
            print(
                f"ε searched in [{bounds['epsilon'][0]:g}, {bounds['epsilon'][1]:.4g}]: {EPSILON_REACH:g}·σ_Δ, σ_Δ = "
                f"max |u_minᵀẊ|/Δ where it exceeds σ_min = {reach:.4g} (--epsilon-bounds overrides)"
            )
    chosen = replace(
        settings,
        robot=robot.name,
        objective=objective,
        recordings=tuple(str(Path(p)) for p in _distinct_runs(args.from_recording)),
        max_joint_velocity=delta,
        bounds=bounds,
        max_linear_speed=float(max_linear),
        max_angular_speed=float(max_angular),
    ).resolve(robot)
    problem = ReplayObjective(robot, chosen, runs) if objective == "replay" else None
    if problem is not None:
        print(f"replay: {problem.describe()}")
    return RecordedProblem(robot, chosen, problem, runs, held)


def _run_from_recordings(args: argparse.Namespace, settings: TuneSettings) -> int:
    """``--from-recording``: the replay objective (or the static one, with the recordings' robot and speeds)."""
    population = RECORDING_GA["population"] if args.population is None else args.population
    generations = RECORDING_GA["generations"] if args.generations is None else args.generations
    settings = replace(settings, population=population, generations=generations)
    setup = recorded_problem(args, settings)
    robot, chosen, problem, runs, held = setup.robot, setup.settings, setup.problem, setup.runs, setup.held
    delta = float(chosen.max_joint_velocity or 0.0)
    path = args.out or Path("config") / "tuned" / f"{robot.name}.yaml"
    if not args.dry_run:
        check_writable(path)
    measure = {"integral": "Σ∫‖ė_x‖", "mean": "mean ‖ė_x‖", "max": "max ‖ė_x‖"}[chosen.reduce]
    result = _tune_and_report(args, robot, chosen, measure, delta, problem)
    if not result.feasible:
        return INFEASIBLE
    if held and _held_out_is_worse(args, robot, chosen, problem, runs, held, measure, result):
        return USAGE_ERROR
    if args.dry_run:
        return 0
    values = node_parameters(result)
    write_parameters(path, values, result.provenance(), node=args.node)
    print(f"wrote {path} ({args.node}: {', '.join(values)})")
    return _apply(args, values)


def _held_out_is_worse(
    args: argparse.Namespace,
    robot: Robot,
    chosen: TuneSettings,
    problem: ReplayObjective | None,
    runs: list[ReplayRun],
    held: list[ReplayRun],
    measure: str,
    result: TuneResult,
) -> bool:
    """Whether the tuned values score worse than the current ones on the held-out runs (and ``--force`` is not
    given: then it says so on stderr), after printing both on the training and the held-out runs.

    Held-out runs that never come near a singularity cannot tell the parameter sets apart (every candidate is the
    pseudo-inverse there): one line says so, and the tuned values count as not worse.
    """
    training = problem or ReplayObjective(robot, replace(chosen, objective="replay"), runs)
    try:
        holdout = ReplayObjective(robot, replace(chosen, objective="replay"), held)
    except NoDampingToTuneError:  # the settings are the training's: only the held-out runs can fail here
        names = ", ".join(run.name for run in held)
        print(
            f"{PROG}: note: the held-out run(s) {names} never come near a singularity (no solved cycle with a twist "
            f"and σ_min < σ_w = {training.reach:.3g}): they cannot tell the parameter sets apart; the tuned values "
            "count as not worse",
            file=sys.stderr,
        )
        return False
    current, source = current_values(runs, chosen.method)
    tuned = {p: float(result.parameters[p]) for p in current}
    rows = [("tuned", tuned), (f"current ({source})", current)]
    print(f"{'parameters':<44} {'training':>12} {'held-out':>12} {'held-out peak ‖q̇*‖':>20}")
    scores = {}
    trained = []
    for label, values in rows:
        train, _, _ = _score(training, values, chosen)
        held_value, held_peak, held_score = _score(holdout, values, chosen)
        scores[label] = held_score
        trained.append(abs(train))
        text = "  ".join(f"{k} {v:.4g}" for k, v in values.items())
        print(f"{label + ': ' + text:<44} {train:>12.6g} {held_value:>12.6g} {held_peak:>20.4g}")
    # worse by more than rounding: 1e-9 of the problem's scale (held-out scores of ~1e-18, both candidates the
    # pseudo-inverse there, differ by their last bits)
    resolution = HELD_OUT_RESOLUTION * max(*trained, *(abs(v) for v in scores.values()))
    worse = scores["tuned"] > scores[rows[1][0]] + resolution
    if worse and not args.force:
        print(
            f"{PROG}: not written: the tuned values score {scores['tuned']:.6g} on the held-out runs, worse than the current "
            f"values' {scores[rows[1][0]]:.6g} (penalised {measure}); --force writes them anyway",
            file=sys.stderr,
        )
        return True
    return False


def _run_table(args: argparse.Namespace, settings: TuneSettings, argv: list[str]) -> int:
    # the table is the static study's: options of a params file or of recordings do not apply to it
    ignored = {
        "--dry-run": args.dry_run,
        "--out": args.out is not None,
        "--apply": bool(args.apply),
        "--from-recording": bool(args.from_recording),
        "--holdout": bool(args.holdout),
    }
    given = [name for name, on in ignored.items() if on]
    if given:
        raise GdlsIkError(f"--table writes the study's table of static tunes: {', '.join(given)} cannot go with it")
    robots = [args.robot] if args.robot else list(TABLE_ROBOTS)
    objectives = [args.objective] if args.objective else list(TABLE_OBJECTIVES)
    methods = [args.method] if args.method else list(TABLE_METHODS)
    for robot in robots:  # fail on bad settings before hours of work
        model = load_robot(robot)
        for objective in objectives:
            replace(settings, robot=model.name, objective=objective).resolve(model)
    folder = Path(args.table).resolve().parent
    if not folder.is_dir():
        raise ParamsFileError(f"cannot write {args.table}: folder {folder} does not exist")
    if args.jobs < 1:
        raise GdlsIkError(f"--jobs must be >= 1, got {args.jobs}")

    def report(result: TuneResult) -> None:
        if not args.quiet:
            print(summary(result), flush=True)
            for warning in result.warnings:
                print(f"{PROG}: warning: {warning}", file=sys.stderr)

    table = build_table(replace(settings, robot=robots[0]), robots, objectives, methods, report, jobs=args.jobs)
    header = (
        "Tuned parameters per robot, objective and method, for the study. Made by:\n"
        f"  gdls-tune {shlex.join(argv)}\n"
        "Each entry: the method's parameters (what gdls_ik.Resolver takes), then notes: the objective's value\n"
        "and measure, the peak ‖q̇*‖ and the margin Δ − peak (>= 0: the constraint holds), the problem's settings,\n"
        "seed and date. docs/tuning.md explains the objectives and why these differ from the paper's values."
    )
    atomic_write(Path(args.table), render_table(table, header))
    print(f"wrote {args.table}")
    return 0


def main(argv: list[str] | None = None) -> int:
    arguments = list(sys.argv[1:] if argv is None else argv)
    if "--ros-args" in arguments:  # ros2 run may append ROS arguments; the tuner takes none
        arguments = arguments[: arguments.index("--ros-args")]
    args = _parser().parse_args(arguments)
    try:
        settings = _settings(args)
        if args.table is not None:
            return _run_table(args, settings, arguments)
        return _run_one(args, settings)
    except GdlsIkError as error:
        print(f"{PROG}: {error}", file=sys.stderr)
        return USAGE_ERROR
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted, nothing written", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
