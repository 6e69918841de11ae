"""Cost of ik_node's four limit stages (control/limits) on one command, and on a batch of rows, against the same
stages at anchor commits, in one run.

    .venv/bin/python bench/limit_stages.py [--anchor REV ...] [--rounds 9] [--number 20000] [--rows 400]

Each anchor's ``gdls_ik/control/limits/`` is read with ``git show REV:…`` into a private package and imported
beside the working tree's, so both run in one process on the same inputs. The timings are taken in rounds, each
round running one repeat of every contender in turn (a shared machine's load moves figures by 2× from one minute
to the next; side by side, much less); each figure is the best round's mean per call, with the median round's.

One command is what ik_node's cycle does (``IkController._run``): a new :class:`CycleState`, then every stage of
``limit_stages(robot, config)``'s tuple applied to it, after ``margin.observe(q)`` once. The cases:

    cruise    solved, no joint in a margin, ‖q̇‖ < Δ, within the ramp  (the common cycle)
    limited   solved, ‖q̇‖ > Δ (speed limit acts) and a step larger than a_max·dt (the ramp acts)
    margin    solved, a joint inside its margin moving away (the position stages look, nothing blocks)
    stop      not solved (zeros), ramping down from a moving previous command

In a running cycle each numpy call costs more than in a warm loop of the stages alone (1–3 µs against ~0.5), so
the stages are also timed inside ``IkController.cycle``: the working tree's controller with each contender's
``limit_stages`` put in its place, a joint state and a twist every cycle (the twist changes every cycle, so with
a_max = 20 the ramp acts every cycle; with a_max = inf it never does), µs a whole cycle.

The batch is ``--rows`` commands of every kind (the cases above, scaled and stepped), through ``LimitStages.apply_rows``
— the tuner's replay's call — for anchors that have it. Every case's outputs are checked equal between contenders.
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import subprocess
import sys
import tempfile
import timeit
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from gdls_ik import load_robot
from gdls_ik.control import limits as current
from gdls_ik.control.config import IkConfig
from gdls_ik.control.status import StatusCode
from gdls_ik.resolvers import Resolver

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = "gdls_ik/control/limits"


def anchor_package(rev: str, into: Path, name: str) -> ModuleType:
    """``rev``'s control/limits as the package ``name`` under ``into`` (its imports of itself renamed)."""
    files = subprocess.run(
        ["git", "ls-tree", "--name-only", f"{rev}:{PACKAGE}"], cwd=ROOT, check=True, capture_output=True, text=True
    ).stdout.split()
    (into / name).mkdir()
    for file in files:
        text = subprocess.run(
            ["git", "show", f"{rev}:{PACKAGE}/{file}"], cwd=ROOT, check=True, capture_output=True, text=True
        ).stdout
        (into / name / file).write_text(text.replace("gdls_ik.control.limits", name))
    return importlib.import_module(name)


def one_command_cases(robot, config: IkConfig) -> dict[str, dict[str, Any]]:
    """The inputs of each one-command case (see the module docstring)."""
    resolver = Resolver("gdls", lambda_max=0.05, epsilon=0.03)
    middle = (robot.lower + robot.upper) / 2.0
    q = np.where(np.isfinite(middle), middle, 0.0) + 0.05
    _, jac = robot.forward_and_jacobian(q)
    dt = 0.002
    xdot = np.array([0.02, -0.01, 0.015, 0.0, 0.01, -0.02])
    qdot = resolver.solve(jac, xdot).qdot
    assert np.linalg.norm(qdot) < config.max_joint_velocity
    fast = qdot * (3.0 * config.max_joint_velocity / np.linalg.norm(qdot))
    near = q.copy()
    near[1] = robot.lower[1] + config.joint_limit_margin / 2.0  # in the margin; q̇ pointing away below
    away = qdot.copy()
    away[1] = abs(away[1]) + 1e-3
    base = {"q": q, "jac": jac, "xdot": xdot, "dt": dt, "resolver": resolver, "solved": True}
    return {
        "cruise": {**base, "qdot": qdot, "previous": qdot * 0.999},
        "limited": {**base, "qdot": fast, "previous": np.zeros(robot.dof)},
        "margin": {**base, "q": near, "qdot": away, "previous": away * 0.999},
        "stop": {**base, "qdot": np.zeros(robot.dof), "previous": qdot, "solved": False},
    }


def one_command(package: ModuleType, robot, config: IkConfig, case: dict[str, Any]) -> Callable[[], Any]:
    """One cycle's stages on ``case``, as IkController._run calls them; returns the final state."""
    margin, stages = package.limit_stages(robot, config)
    margin.observe(case["q"])
    CycleState = package.CycleState  # noqa: N806
    qdot, previous, dt, q, solved = case["qdot"], case["previous"], case["dt"], case["q"], case["solved"]
    jac, xdot, resolver = case["jac"], case["xdot"], case["resolver"]
    error = xdot - jac @ qdot

    def run() -> Any:
        state = CycleState(qdot, StatusCode.OK, previous, dt, q)
        if solved:
            state.solved, state.jac, state.xdot, state.error, state.resolver = True, jac, xdot, error, resolver
        for stage in stages:
            stage.apply(state)
        return state

    return run


def batch_inputs(robot, config: IkConfig, count: int) -> dict[str, Any]:
    """``count`` rows drawn from the one-command cases, each scaled by a factor in [−1, 3] (a margin row moving
    in when negative) and its previous command moved at random."""
    cases = list(one_command_cases(robot, config).values())
    rng = np.random.default_rng(7)
    pick = [cases[i] for i in rng.integers(0, len(cases), count)]

    def stack(key: str) -> np.ndarray:
        return np.array([case[key] for case in pick])

    q, jac, solved = stack("q"), stack("jac"), stack("solved")
    qdot = stack("qdot") * rng.uniform(-1.0, 3.0, (count, 1))
    xdot = np.einsum("bij,bj->bi", jac, qdot)
    previous = stack("previous") + rng.normal(0.0, 0.03, qdot.shape)
    dt = rng.uniform(0.002, 0.02, count)
    error = np.zeros_like(xdot)
    return dict(
        q=q, jac=jac, xdot=xdot, qdot=qdot, previous=previous, solved=solved, error=error, dt=dt, resolver=pick[0]["resolver"]
    )


def batch(package: ModuleType, robot, config: IkConfig, rows: dict[str, Any]) -> Callable[[], Any]:
    """``LimitStages.apply_rows`` on the rows, as the tuner's replay calls it; returns the rows."""
    stages = package.LimitStages(robot, config)
    resolver = rows["resolver"]
    codes = np.zeros(len(rows["q"]), dtype=np.int64)

    def run() -> Any:
        part = package.CycleRows(
            rows["qdot"], codes, rows["previous"], rows["dt"], stages.margin.in_margin(rows["q"]), rows["solved"],
            rows["q"], rows["jac"], rows["xdot"], rows["error"], resolver=lambda b: resolver,
        )  # fmt: skip
        stages.apply_rows(part)
        return part

    return run


def controller_loop(package: ModuleType, robot, max_acceleration: float) -> Callable[[], Any]:
    """One IkController cycle with ``package``'s limit stages (a joint state and a twist first)."""
    from gdls_ik.control.controller import IkController

    config = IkConfig(max_joint_acceleration=max_acceleration)
    controller = IkController(robot, config)
    controller.margin, controller.stages = package.limit_stages(robot, config)
    names = list(robot.joint_names)
    q = np.array([0.3, 0.4, -1.2, 0.5, 0.9, -0.4])
    clock = [0.0]

    def run() -> Any:
        clock[0] += 0.002
        k = int(clock[0] * 500) % 10
        controller.set_joint_state(names, (q + 1e-4 * k).tolist(), clock[0])
        controller.set_twist([0.01 * (1 + k), 0.0, 0.0, 0.0, 0.0, 0.0], "", clock[0])
        return controller.cycle(clock[0])

    for _ in range(2000):
        run()
    return run


def outputs(result: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return np.asarray(result.qdot), np.asarray(result.code, dtype=np.int64), np.asarray(result.scale)


def agreement(contenders: dict[str, Callable[[], Any]], case: str) -> None:
    """Every contender's q̇, codes and scales against the tree's: the same codes, q̇ and s within a few ulps
    (an anchor may round differently, e.g. math.hypot against np.hypot.reduce, or not take s down where fl(s·q̇)
    came out an ulp over Δ; the ramp's q̇ − q̇_prev then carries that ulp into a small q̇_i, so q̇ is compared to
    1e-14 of its largest entry); says when not bit for bit."""
    qdot, code, scale = outputs(contenders["tree"]())
    atol = 1e-14 * float(np.max(np.abs(qdot), initial=0.0))
    for name, run in contenders.items():
        got_qdot, got_code, got_scale = outputs(run())
        np.testing.assert_array_equal(got_code.ravel(), code.ravel(), err_msg=f"{name}, {case}")
        np.testing.assert_allclose(got_qdot.ravel(), qdot.ravel(), rtol=1e-14, atol=atol, err_msg=f"{name}, {case}")
        np.testing.assert_allclose(got_scale.ravel(), scale.ravel(), rtol=1e-14, err_msg=f"{name}, {case}")
        if not (np.array_equal(got_qdot.ravel(), qdot.ravel()) and np.array_equal(got_scale.ravel(), scale.ravel())):
            print(f"  ({name}: {case} within 1e-14 of the tree's, not bit for bit)")


def time_rounds(contenders: dict[str, Callable[[], Any]], number: int, rounds: int) -> dict[str, list[float]]:
    """Per-call seconds of each contender, one repeat of each in turn per round."""
    times: dict[str, list[float]] = {name: [] for name in contenders}
    for _ in range(rounds):
        for name, run in contenders.items():
            times[name].append(timeit.timeit(run, number=number) / number)
    return times


def report(title: str, times: dict[str, list[float]], reference: str) -> None:
    best = {name: min(values) for name, values in times.items()}
    print(title)
    for name, values in times.items():
        ratio = best[name] / best[reference]
        median = float(np.median(values)) * 1e6
        print(f"  {name:<14} best {best[name] * 1e6:8.2f} µs  median {median:8.2f} µs  ×{ratio:.2f} of {reference}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--anchor", action="append", help="a git revision to compare against (repeatable; default main)")
    parser.add_argument("--robot", default="irb2000")
    parser.add_argument("--rounds", type=int, default=9)
    parser.add_argument("--number", type=int, default=20000, help="calls a repeat, one command")
    parser.add_argument("--rows", type=int, default=400, help="rows of the batch")
    args = parser.parse_args()
    robot = load_robot(args.robot)
    config = IkConfig()
    print(
        f"{robot.name}, Δ {config.max_joint_velocity}, a_max {config.max_joint_acceleration}, margin {config.joint_limit_margin}"
    )
    print(f"load {os.getloadavg()[0]:.2f}, {os.cpu_count()} CPUs")
    with tempfile.TemporaryDirectory() as work:
        sys.path.insert(0, work)
        packages = {"tree": current}
        for i, rev in enumerate(args.anchor or ["main"]):
            packages[rev] = anchor_package(rev, Path(work), f"_anchor_limits_{i}")
        for case_name, case in one_command_cases(robot, config).items():
            contenders = {name: one_command(package, robot, config, case) for name, package in packages.items()}
            agreement(contenders, case_name)
            report(
                f"one command, {case_name} (the four stages and a new CycleState)",
                time_rounds(contenders, args.number, args.rounds),
                "tree",
            )
        for max_acceleration in (20.0, math.inf):
            contenders = {name: controller_loop(package, robot, max_acceleration) for name, package in packages.items()}
            title = f"IkController.cycle, a_max {max_acceleration} (a whole cycle)"
            report(title, time_rounds(contenders, args.number, args.rounds), "tree")
        rows = batch_inputs(robot, config, args.rows)
        contenders = {
            name: batch(package, robot, config, rows) for name, package in packages.items() if hasattr(package, "LimitStages")
        }
        agreement(contenders, "batch")
        number = max(20, args.number // 100)
        report(f"batch of {args.rows} rows (LimitStages.apply_rows)", time_rounds(contenders, number, args.rounds), "tree")
    print(f"load {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
