"""Per-step cost of FK + Jacobian + G-DLS: single configuration and batched, against numpy's SVD and KDL.

    .venv/bin/python bench/step.py [--batch 10000] [--number 20000]

Prints one table, all figures measured in this run (best of 7 repeats). KDL's ChainIkSolverVel_wdls runs in
a subprocess under /usr/bin/python3 (Debian python3-pykdl and python3-numpy); skipped with a message if absent.
Goals (issue 2): single 7-DOF step ≤ 1.2× KDL wdls-from-Python including its conversions; batched ≤ 4 µs per
configuration.
KDL's wdls damps every direction with σ_i < ε by λ·√(1 − (σ_min/ε)²) — our ``cdls`` with
``cdls_scope="singular"`` — so its output is checked against ours too.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import time
import timeit
from pathlib import Path

import numpy as np

from gdls_ik import Resolver, load_robot

KDL_PYTHON = "/usr/bin/python3"
LAMBDA_MAX, EPSILON = 0.09, 0.037


def best(fn, number: int) -> float:
    fn()
    return min(timeit.repeat(fn, number=number, repeat=7)) / number * 1e6


def kdl_figures(robot, q: np.ndarray, xdot: np.ndarray, number: int) -> dict | str:
    job = {
        "placements": robot.chain.placements.tolist(),
        "tool": robot.chain.tool.tolist(),
        "q": q.tolist(),
        "xdot": xdot.tolist(),
        "lambda_max": LAMBDA_MAX,
        "epsilon": EPSILON,
        "number": number,
    }
    script = Path(__file__).with_name("kdl_step.py")
    try:
        done = subprocess.run(
            [KDL_PYTHON, str(script)], input=json.dumps(job), capture_output=True, text=True, timeout=300, check=False
        )
    except FileNotFoundError:
        return f"{KDL_PYTHON} not found"
    if done.returncode != 0:
        return done.stderr.strip().splitlines()[-1] if done.stderr.strip() else f"exit {done.returncode}"
    return json.loads(done.stdout)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=10000)
    parser.add_argument("--number", type=int, default=20000, help="calls per timing repeat")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    resolver = Resolver("gdls", lambda_max=LAMBDA_MAX, epsilon=EPSILON)
    rows = []
    for name in ("irb2000", "amtec"):
        robot = load_robot(name)
        q = rng.uniform(-1.0, 1.0, size=(args.batch, robot.dof))
        q[:8] = robot.near_singular + rng.normal(scale=0.02, size=(8, robot.dof))
        xdot = rng.normal(scale=0.1, size=(args.batch, 6))
        q0, x0 = q[0], xdot[0]
        jac0 = robot.jacobian(q0)

        def step(robot=robot, q0=q0, x0=x0) -> None:
            _, jac = robot.forward_and_jacobian(q0)
            resolver.solve(jac, x0)

        single = best(step, args.number)
        kinematics = best(lambda robot=robot, q0=q0: robot.forward_and_jacobian(q0), args.number)
        svd = best(lambda jac0=jac0: np.linalg.svd(jac0, full_matrices=False), args.number)
        robot.forward_and_jacobian(q[:64])  # warm the thread pool
        batch_times = []
        for _ in range(5):
            start = time.perf_counter()
            _, jac = robot.forward_and_jacobian(q)
            resolver.solve(jac, xdot)
            batch_times.append((time.perf_counter() - start) / args.batch * 1e6)
        batched = min(batch_times)
        start = time.perf_counter()
        np.linalg.svd(robot.jacobian(q), full_matrices=False)
        batch_svd = (time.perf_counter() - start) / args.batch * 1e6
        kdl = kdl_figures(robot, q[:8], xdot[:8], args.number)
        if isinstance(kdl, dict):
            kdl_like = Resolver("cdls", lambda_max=LAMBDA_MAX, epsilon=EPSILON, cdls_scope="singular")
            ours = kdl_like.solve(robot.jacobian(q[:8]), xdot[:8])
            agreement = float(np.max(np.abs(np.array(kdl["qdot"]) - ours.qdot)) / np.max(np.abs(ours.qdot)))
        rows.append((robot, single, kinematics, svd, batched, batch_svd, kdl, agreement if isinstance(kdl, dict) else None))

    print(
        "| robot | ours: FK+J+gdls, 1 config | of which FK+J (Pinocchio) | numpy SVD alone | KDL FK+wdls from Python "
        "(reused JntArrays / fresh) | KDL CartToJnt alone | ours ÷ KDL (reused / fresh) | ours batched per config "
        f"(N={args.batch}) | numpy batched SVD per config |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for robot, single, kinematics, svd, batched, batch_svd, kdl, _ in rows:
        if isinstance(kdl, dict):
            kdl_cells = (
                f"{kdl['lean_us']:.1f} / {kdl['fresh_us']:.1f} µs",
                f"{kdl['bare_us']:.1f} µs",
                f"{single / kdl['lean_us']:.2f}× / {single / kdl['fresh_us']:.2f}×",
            )
        else:
            kdl_cells = (f"skipped: {kdl}", "–", "–")
        print(
            f"| {robot.name} ({robot.dof}-DOF) | {single:.1f} µs | {kinematics:.1f} µs | {svd:.1f} µs | {kdl_cells[0]} | "
            f"{kdl_cells[1]} | {kdl_cells[2]} | {batched:.2f} µs | {batch_svd:.2f} µs |"
        )
    for robot, *_, agreement in rows:
        if agreement is not None:
            print(f"{robot.name}: KDL wdls vs our cdls(cdls_scope='singular'), max relative difference {agreement:.1e}")


if __name__ == "__main__":
    main()
