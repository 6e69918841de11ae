"""``gdls-compare``: every method on one trajectory, offline, with the paper's parameters; prints a table.

gdls-compare --trajectory irb2000_1
"""

from __future__ import annotations

import argparse
import sys

from gdls_ik.exceptions import GdlsIkError
from gdls_ik.metrics import Metrics, compute_metrics
from gdls_ik.paper import paper_parameters, paper_resolvers
from gdls_ik.robot import load_robot
from gdls_ik.rollout import Rollout, rollout
from gdls_ik.trajectory import builtin_trajectories, load_trajectory

COLUMNS = (
    ("peak ‖q̇‖ rad/s", "peak_qdot_norm", "{:.3g}"),
    ("t>Δ s", "time_above_limit", "{:.2f}"),
    ("∫‖ė_x‖dt", "integral_cartesian_error", "{:.4f}"),
    ("peak ‖ė_x‖", "peak_cartesian_error", "{:.4f}"),
    ("max pos mm", "max_position_error_mm", "{:.2f}"),
    ("final pos mm", "final_position_error_mm", "{:.3f}"),
    ("max rot rad", "max_orientation_error", "{:.4f}"),
    ("peak q̈ rad/s²", "peak_joint_acceleration", "{:.3g}"),
)


def run_metrics(result: Rollout, max_joint_velocity: float, lambda_max: list[float | None]) -> list[Metrics]:
    """Metrics of each row of a rollout."""
    return [
        compute_metrics(
            result.times,
            result.qdot[:, b],
            result.cartesian_error[:, b],
            result.position_error[:, b],
            result.orientation_error[:, b],
            result.damping[:, b],
            max_joint_velocity,
            lambda_max[b],
        )
        for b in range(len(result.labels))
    ]


def markdown_table(labels: list[str], metrics: list[Metrics]) -> str:
    """A Markdown table, one row per run."""
    head = "| method | " + " | ".join(c[0] for c in COLUMNS) + " |"
    rule = "|---" * (len(COLUMNS) + 1) + "|"
    rows = [
        f"| {label} | " + " | ".join(fmt.format(getattr(m, key)) for _, key, fmt in COLUMNS) + " |"
        for label, m in zip(labels, metrics, strict=True)
    ]
    return "\n".join([head, rule, *rows])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="gdls-compare", description=__doc__.splitlines()[0])
    parser.add_argument("--trajectory", default="irb2000_1", help=f"one of {', '.join(builtin_trajectories())} or a YAML path")
    args = parser.parse_args(argv)
    try:
        trajectory = load_trajectory(args.trajectory)
        robot = load_robot(trajectory.robot)
        table = paper_parameters(trajectory.robot)
        resolvers = paper_resolvers(trajectory.robot)
    except GdlsIkError as error:
        print(f"gdls-compare: {error}", file=sys.stderr)
        return 2
    result = rollout(robot, trajectory, resolvers)
    delta = float(table["max_joint_velocity"])
    lambda_max = [table.get(r.name, {}).get("lambda_max") for r in resolvers]
    metrics = run_metrics(result, delta, lambda_max)
    print(f"{trajectory.name}: {trajectory.description}")
    print(
        f"robot {robot.name}, {trajectory.steps} steps of {trajectory.dt * 1000:.0f} ms, "
        f"CLIK gain {trajectory.gain:g}/s, Δ = {delta} rad/s"
    )
    print("parameters: the paper's (config/paper_parameters.yaml)\n")
    print(markdown_table(list(result.labels), metrics))
    return 0


if __name__ == "__main__":
    sys.exit(main())
