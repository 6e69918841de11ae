"""``demo``: the closed loop as separate processes over real DDS, recorded, then reviewed.

    demo                                  # IRB 2000, trajectory 1 through the wrist singularity, G-DLS
    demo --trajectory amtec_1 --method dls
    demo --trajectory amtec_2 --nullspace joint_centering   # with a secondary task (docs/nullspace.md)
    demo --pose irb2000_wrist             # pose targets across the wrist singularity and back (ik_node/target_pose)
    demo --pose 0.9,0.1,1.2,0,0.7071068,0,0.7071068 --start 0,0.3,-1.2,0,0.4,0   # a pose target of your own

Starts ik_node (recording), sim_arm (at the trajectory's q0) and twist_player (the trajectory, closed loop
from ee_pose) on a private ROS_DOMAIN_ID with localhost-only discovery, waits for the player to finish,
stops the nodes with SIGINT (ik_node then finishes the MCAP), reviews the recording once
(:func:`gdls_ik.review.review_recording`: figures in ``<recording stem>_review/`` beside it) and prints the
demo's short table from that review followed by the review's summary, whose last line says where the figures are.
IK parameters: config/ik_node.yaml, then what :func:`gdls_ik.presets.node.ik_parameters` picks (the tuner's
config/tuned/<robot>.yaml, a tuned-table entry for another ``--method``, or the paper's values); the header
printed first says which were used.

With ``--pose`` the player streams pose targets (:data:`POSE_RUNS` by name, or ``x,y,z,qx,qy,qz,qw`` in the
base frame, repeated for a sequence) instead of a twist trajectory, each for ``--pose-duration`` seconds, from
``--start`` (default: the named run's, else the trajectory's q0); the review then judges the pose tracking
(:mod:`gdls_ik.review.pose_tracking`).

``run_demo`` returns a :class:`DemoResult` carrying the :class:`~gdls_ik.review.ReviewResult`.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gdls_ik.control.interfaces import COMMAND_INTERFACES
from gdls_ik.control.secondary_task import OBJECTIVES
from gdls_ik.exceptions import GdlsIkError
from gdls_ik.kinematics import load_robot
from gdls_ik.kinematics.quaternion import rotation_to_quaternion
from gdls_ik.paths import config_dir
from gdls_ik.presets.node import ik_parameters
from gdls_ik.recording.format import recording_file_name
from gdls_ik.resolvers.methods import METHODS
from gdls_ik.review import RecordingError, ReviewResult, review_recording
from gdls_ik.review.summary import run_table
from gdls_ik.ros.launch_spec import NodeSpec, node_specs
from gdls_ik.ros.processes import stop_processes
from gdls_ik.trajectories.trajectory import builtin_trajectories, load_trajectory


@dataclass(frozen=True)
class PoseRun:
    """Pose targets for the player: each (x, y, z, qx, qy, qz, qw) in the base frame, from the start ``q0``."""

    name: str
    robot: str
    q0: tuple[float, ...]
    targets: tuple[tuple[float, ...], ...]
    description: str


#: Named pose runs: (robot, start configuration, the configurations whose tool poses are the targets, text).
#: irb2000_wrist turns the wrist (q5) from +0.2 through the singularity at q5 = 0 to −0.2 rad, and back.
POSE_RUNS: dict[str, tuple[str, tuple[float, ...], tuple[tuple[float, ...], ...], str]] = {
    "irb2000_wrist": (
        "irb2000",
        (0.0, np.pi / 12, -np.pi / 2, 0.3, 0.2, -0.2),
        ((0.0, np.pi / 12, -np.pi / 2, 0.3, -0.2, -0.2), (0.0, np.pi / 12, -np.pi / 2, 0.3, 0.2, -0.2)),
        "across the wrist singularity (q5 +0.2 → −0.2 rad) and back",
    ),
}


def pose_run(specs: Sequence[str], robot: str, start: Sequence[float] | None = None) -> PoseRun:
    """The pose run of ``--pose``: one name of :data:`POSE_RUNS`, or targets ``x,y,z,qx,qy,qz,qw`` (base frame)
    for ``robot`` from ``start`` (required then).

    Raises:
        GdlsIkError: an unknown name, a target without 7 numbers, or no start for explicit targets.
    """
    if len(specs) == 1 and specs[0] in POSE_RUNS:
        name = specs[0]
        robot_name, q0, goals, text = POSE_RUNS[name]
        model = load_robot(robot_name)
        targets = []
        for goal in goals:
            pose = model.forward_and_jacobian(np.array(goal))[0]
            targets.append((*pose[:3, 3].tolist(), *rotation_to_quaternion(pose[:3, :3])))
        q = tuple(start) if start is not None else q0
        return PoseRun(name, robot_name, q, tuple(targets), text)
    targets = []
    for spec in specs:
        try:
            values = tuple(float(v) for v in spec.split(","))
        except ValueError:
            values = ()
        if len(values) != 7:
            known = ", ".join(POSE_RUNS)
            raise GdlsIkError(f"--pose {spec!r}: not x,y,z,qx,qy,qz,qw (7 numbers) nor a pose run ({known})")
        targets.append(values)
    if start is None:
        raise GdlsIkError("--pose with targets of your own needs --start (the joint positions to start from)")
    return PoseRun("pose targets", robot, tuple(start), tuple(targets), f"{len(targets)} target(s) of the command line")


@dataclass
class DemoResult:
    """What a run left: the recording, its review, and how each process ended."""

    recording: Path
    review: ReviewResult | None
    exit_codes: dict[str, int] = field(default_factory=dict)
    log: Path | None = None
    parameter_source: str = ""
    problems: list[str] = field(default_factory=list)
    latest: str = ""  # the latest.mcap link to the recording, or why there is none

    @property
    def ok(self) -> bool:
        return not self.problems and self.review is not None


def run_demo(
    trajectory_name: str = "irb2000_1",
    *,
    robot: str | None = None,
    method: str | None = None,
    folder: Path = Path("runs"),
    rate_hz: float = 100.0,
    command_interface: str = "velocity",
    domain_id: int | None = None,
    timeout: float = 60.0,
    echo: bool = True,
    nullspace: str | None = None,
    pose: PoseRun | None = None,
    pose_duration: float = 4.0,
) -> DemoResult:
    """Run the loop once; see the module docstring. With ``pose`` the player streams its targets, each for
    ``pose_duration`` s, instead of the trajectory (whose robot is then the pose run's)."""
    trajectory = load_trajectory(trajectory_name)
    # The metadata names a built-in trajectory, or the file path of another, so a review can load it.
    trajectory_spec = trajectory.name if trajectory.name in builtin_trajectories() else str(Path(trajectory_name).resolve())
    if pose is not None:  # no trajectory: the review has no reference path, and judges the pose tracking
        trajectory_spec = ""
    robot = (pose.robot if pose is not None else None) or robot or trajectory.robot
    q0 = list(pose.q0) if pose is not None else list(trajectory.q0)
    duration = pose_duration * len(pose.targets) if pose is not None else trajectory.duration
    folder.mkdir(parents=True, exist_ok=True)
    ik = ik_parameters(robot, method)
    secondary = {"nullspace.objective": nullspace} if nullspace else {}  # ik_node refuses an unknown one at start
    name = recording_file_name(robot, ik.method)
    recording = (folder / name).resolve()
    log_path = recording.with_suffix(".log")
    base = config_dir() / "ik_node.yaml"
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id if domain_id is not None else env.get("ROS_DOMAIN_ID", 10 + os.getpid() % 90))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    env["PYTHONUNBUFFERED"] = "1"
    recording_parameters = {
        "recording.enabled": True,
        "recording.folder": str(recording.parent),
        "recording.file": recording.name,
        "recording.trajectory": trajectory_spec,
    }
    rate = float(rate_hz)
    player = {"rate_hz": rate, "exit_when_done": True}
    specs = node_specs(  # what launch/gdls_ik.launch.py starts, with the demo's own parameter choice
        robot,
        command_interface=command_interface,
        sim=True,
        trajectory=trajectory_spec,
        ik_files=(base, *ik.files),
        overrides={
            "ik_node": {"rate_hz": rate, **recording_parameters, **ik.overrides, **secondary},
            "sim_arm": {"initial_positions": q0, "rate_hz": rate},
            "twist_player": player,
        },
    )
    if pose is not None:  # the player streams the targets (launch_spec starts it for trajectories only)
        targets = [v for target in pose.targets for v in target]
        parameters = {"robot": robot, "target_pose": targets, "pose_duration": float(pose_duration), **player}
        specs.append(NodeSpec("twist_player", (base,), parameters))
    result = DemoResult(recording, None, log=log_path, parameter_source=ik.description)
    if echo:
        if pose is not None:
            print(f"{pose.name}: {pose.description} — {robot}, {len(pose.targets)} target(s), {pose_duration:g} s each")
        else:
            print(f"{trajectory.name}: {trajectory.description} — {robot}, {trajectory.duration:g} s")
        print(relative(f"IK parameters: {ik.description}" + (f"; nullspace.objective={nullspace}" if nullspace else "")))
        print(relative(f"ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}, localhost discovery; node output in {log_path}"))
    processes: dict[str, subprocess.Popen[bytes]] = {}
    with open(log_path, "wb") as log:
        try:
            for spec in specs:  # ik_node first: the recording covers the whole run
                processes[spec.executable] = subprocess.Popen(
                    [sys.executable, "-m", spec.module, *spec.ros_arguments()], stdout=log, stderr=subprocess.STDOUT, env=env
                )
            deadline = time.monotonic() + timeout + duration
            while processes["twist_player"].poll() is None and time.monotonic() < deadline:
                if any(processes[n].poll() is not None for n in ("ik_node", "sim_arm")):
                    result.problems.append("a node exited during the run")
                    break
                time.sleep(0.05)
            if processes["twist_player"].poll() is None:
                result.problems.append(f"twist_player did not finish within {timeout:g} s")
        finally:
            result.exit_codes = stop_processes(processes)
    for node, code in result.exit_codes.items():
        if code != 0:
            result.problems.append(f"{node} exited with {code}")
    if recording.is_file():
        result.latest = _link_latest(recording)
        try:
            result.review = review_recording(recording)
        except RecordingError as error:  # e.g. ik_node died before its first chunk
            result.problems.append(f"review: {error}")
    else:
        result.problems.append(f"no recording at {recording}")
    return result


def relative(text: str) -> str:
    """``text`` with the paths under the working directory written relative to it, as a user typed them
    (``runs/…``, ``config/tuned/…``): the transcript reads the same on every machine."""
    return text.replace(str(Path.cwd()) + os.sep, "")


def _link_latest(recording: Path) -> str:
    """``<folder>/latest.mcap`` → the newest recording, for steps that run after the demo; what the summary
    says of it. A file of that name that is no link is a recording (``recording.file: latest.mcap``, maybe
    being written by its process): it is never removed."""
    latest = recording.parent / "latest.mcap"
    if latest.exists() and not latest.is_symlink():
        return f"{latest} is a recording, not the demo's link: left alone"
    try:
        if latest.is_symlink():
            latest.unlink()
        latest.symlink_to(recording.name)
    except OSError as error:
        return f"no link {latest}: {error}"
    return f"also {latest}"


def format_summary(result: DemoResult) -> str:
    """The short table, any problems, then the review's summary (its last line: where the figures are)."""
    if result.review is None:
        return "no summary: " + "; ".join(result.problems)
    size = result.recording.stat().st_size / 1e6
    lines = [
        f"recording: {result.recording} ({size:.2f} MB; {result.latest})",
        run_table(result.review.analyses[0]),
    ]
    if result.problems:
        lines.append("problems: " + "; ".join(result.problems))
    lines += ["", result.review.summary]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="demo", description=__doc__.splitlines()[0])
    parser.add_argument("--trajectory", default="irb2000_1", help=f"one of {', '.join(builtin_trajectories())} or a YAML path")
    parser.add_argument("--robot", help="robot model (default: the trajectory's)")
    parser.add_argument(
        "--method",
        choices=tuple(METHODS),
        help="resolver (default: the one config/tuned/<robot>.yaml is tuned for, else gdls); another method runs with its "
        "entry in config/tuned/table.yaml",
    )
    parser.add_argument("--folder", type=Path, default=Path("runs"), help="recording folder (default runs/)")
    parser.add_argument("--rate", type=float, default=100.0, help="loop rate of ik_node, sim_arm and twist_player (Hz)")
    parser.add_argument(
        "--command-interface",
        choices=COMMAND_INTERFACES,
        default="velocity",
        help="what ik_node commands sim_arm with: velocity, position or trajectory (default velocity)",
    )
    parser.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID, else derived from the pid)")
    parser.add_argument("--timeout", type=float, default=60.0, help="give up this long after the trajectory's end (s)")
    parser.add_argument(
        "--nullspace",
        choices=OBJECTIVES,
        help="ik_node's nullspace.objective: a secondary task for a 7-joint arm (default: config/ik_node.yaml's, none)",
    )
    parser.add_argument(
        "--pose",
        action="append",
        metavar="TARGET",
        help=f"stream pose targets instead of the trajectory: a pose run ({', '.join(POSE_RUNS)}) or x,y,z,qx,qy,qz,qw "
        "in the base frame (repeat for a sequence; needs --start)",
    )
    parser.add_argument("--start", help="with --pose: the start joint positions q1,q2,… (default: the pose run's)")
    parser.add_argument("--pose-duration", type=float, default=4.0, help="with --pose: seconds each target is sent (default 4)")
    args = parser.parse_args(argv)
    try:
        start = [float(v) for v in args.start.split(",")] if args.start else None
    except ValueError:
        print(f"demo: --start {args.start!r} is not numbers separated by commas", file=sys.stderr)
        return 2
    try:
        robot = args.robot or load_trajectory(args.trajectory).robot
        pose = pose_run(args.pose, robot, start) if args.pose else None
        result = run_demo(
            args.trajectory,
            robot=args.robot,
            method=args.method,
            folder=args.folder,
            rate_hz=args.rate,
            command_interface=args.command_interface,
            domain_id=args.domain_id,
            timeout=args.timeout,
            nullspace=args.nullspace,
            pose=pose,
            pose_duration=args.pose_duration,
        )
    except GdlsIkError as error:
        print(f"demo: {error}", file=sys.stderr)
        return 2
    print(relative(format_summary(result)))
    if not result.ok and result.log is not None and result.log.is_file():
        print("--- last lines of the node output ---\n" + "\n".join(result.log.read_text().splitlines()[-20:]), file=sys.stderr)
    return 0 if result.ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
