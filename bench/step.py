"""Per-step cost of FK + Jacobian + G-DLS against KDL, the batched path against numpy's SVD, solve() against a Resolver.

    .venv/bin/python bench/step.py [--batch 10000] [--number 20000] [--rounds 7]

Every figure comes from this run, and every ratio from figures measured side by side: the timings are taken in
rounds, each round running one repeat of every contender in turn, and each figure is the best round (min over
rounds of the mean per call). Interleaving matters on a shared machine, where the load moves figures by 2× from
one minute to the next; ratios within a run move much less.

KDL's ChainIkSolverVel_wdls runs in a long-lived /usr/bin/python3 subprocess (Debian python3-pykdl and
python3-numpy; bench/kdl_step.py) that times one repeat whenever asked, so its repeats are interleaved with ours;
it is skipped with a message when absent. KDL is timed two ways — reusing its JntArrays (what a careful node
does) and allocating them per call (pykdl_utils-style helpers) — both with FK and the numpy↔KDL copies.
Ours is the public API: ``robot.forward_and_jacobian(q)`` then ``resolver.solve(jac, xdot)``, on whichever path
``gdls_ik.resolvers.NATIVE`` names (the compiled one when built); the numpy fallback is timed too.

The batch (``--batch`` random configurations) is timed three ways: as it runs (the compiled loops, their halves
in two threads), on one thread (what it costs when the second core is busy: ``gdls_ik.batching`` with one
worker), and on the numpy path (``GDLS_IK_NATIVE=0``'s: the numpy chain and ``Resolver._gram_batch`` in two
halves). The anchor is FK + J (the same public call, so the compiled loop too) + ``np.linalg.svd`` of the
batch; it is also timed with the numpy chain's FK + J, the anchor as it was before the compiled batch.

Goals (issue 14): single step ≤ 1.2× KDL with reused JntArrays and ≤ 1.0× with fresh ones; batched ≤ 0.5× numpy's
batched SVD; the one-shot ``solve(...)`` ≤ 1.3× a prebuilt ``Resolver.solve``.
KDL's wdls damps every direction with σ_i < ε by λ·√(1 − (σ_min/ε)²) — our ``cdls`` with
``cdls_scope="singular"`` — so its output is checked against ours too.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
import timeit
from collections.abc import Callable
from pathlib import Path

import numpy as np

from gdls_ik import Resolver, batching, compiled, load_robot, solve
from gdls_ik.compiled import NATIVE

KDL_PYTHON = "/usr/bin/python3"
LAMBDA_MAX, EPSILON = 0.09, 0.037
GOALS = {"reused": 1.2, "fresh": 1.0, "batched": 0.5, "one_shot": 1.3}


class Kdl:
    """bench/kdl_step.py in a subprocess: ``round(number)`` times one repeat of each KDL variant."""

    def __init__(self, robot, q: np.ndarray, xdot: np.ndarray) -> None:
        job = {
            "placements": robot.chain.placements.tolist(),
            "tool": robot.chain.tool.tolist(),
            "q": q.tolist(),
            "xdot": xdot.tolist(),
            "lambda_max": LAMBDA_MAX,
            "epsilon": EPSILON,
        }
        script = Path(__file__).with_name("kdl_step.py")
        self.process = subprocess.Popen(
            [KDL_PYTHON, str(script)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        self.qdot = np.array(self._ask(job)["qdot"])

    def _ask(self, payload: dict) -> dict:
        assert self.process.stdin is not None and self.process.stdout is not None
        self.process.stdin.write(json.dumps(payload) + "\n")
        self.process.stdin.flush()
        line = self.process.stdout.readline()
        if not line:
            error = self.process.stderr.read().strip() if self.process.stderr else ""
            raise RuntimeError(error.splitlines()[-1] if error else f"exit {self.process.wait()}")
        return json.loads(line)

    def round(self, number: int) -> dict[str, float]:
        return self._ask({"number": number})

    def close(self) -> None:
        if self.process.stdin:
            self.process.stdin.close()
        self.process.wait(timeout=30)


def start_kdl(robot, q: np.ndarray, xdot: np.ndarray) -> Kdl | str:
    try:
        return Kdl(robot, q, xdot)
    except FileNotFoundError:
        return f"{KDL_PYTHON} not found"
    except (RuntimeError, OSError, ValueError) as error:
        return str(error) or type(error).__name__


def per_call(fn: Callable[[], object], number: int) -> Callable[[], float]:
    """One timing repeat of ``number`` calls, in µs per call."""
    return lambda: timeit.timeit(fn, number=number) / number * 1e6


def interleaved(contenders: dict[str, Callable[[], float | dict[str, float]]], rounds: int) -> dict[str, float]:
    """Best (min) µs of each contender over ``rounds`` rounds, each round running every contender once in turn."""
    best: dict[str, float] = {}
    for _ in range(rounds):
        for name, repeat in contenders.items():
            figures = repeat()
            for key, value in figures.items() if isinstance(figures, dict) else [(name, figures)]:
                best[key] = min(best.get(key, np.inf), value)
    return best


def mark(ratio: float, goal: float) -> str:
    return f"{ratio:.2f}× {'✓' if ratio <= goal else '✗'}"


def measure(name: str, args: argparse.Namespace, rng: np.random.Generator) -> dict:
    robot = load_robot(name)
    fallback_robot = load_robot(name)
    object.__setattr__(fallback_robot, "_native", None)  # what GDLS_IK_NATIVE=0 runs: Pinocchio + numpy
    object.__setattr__(fallback_robot, "_native_batch", None)  # and the numpy chain for a batch
    resolver = Resolver("gdls", lambda_max=LAMBDA_MAX, epsilon=EPSILON)
    fallback = Resolver("gdls", lambda_max=LAMBDA_MAX, epsilon=EPSILON)
    fallback._fast = None
    q = rng.uniform(-1.0, 1.0, size=(args.batch, robot.dof))
    q[:8] = robot.near_singular + rng.normal(scale=0.02, size=(8, robot.dof))
    xdot = rng.normal(scale=0.1, size=(args.batch, 6))
    q0, x0 = q[0], xdot[0]
    jac0 = robot.jacobian(q0)

    def step() -> None:
        _, jac = robot.forward_and_jacobian(q0)
        resolver.solve(jac, x0)

    def step_fallback() -> None:
        _, jac = fallback_robot.forward_and_jacobian(q0)
        fallback.solve(jac, x0)

    def one_shot() -> None:
        solve(jac0, x0, method="gdls", lambda_max=LAMBDA_MAX, epsilon=EPSILON)

    def prebuilt() -> None:
        resolver.solve(jac0, x0)

    number = args.number
    kdl = start_kdl(robot, q[:8], xdot[:8])
    contenders: dict[str, Callable[[], float | dict[str, float]]] = {
        "single": per_call(step, number),
        "kinematics": per_call(lambda: robot.forward_and_jacobian(q0), number),
        "fallback": per_call(step_fallback, number // 4),
        "svd": per_call(lambda: np.linalg.svd(jac0, full_matrices=False), number // 4),
        "one_shot": per_call(one_shot, number),
        "prebuilt": per_call(prebuilt, number),
    }
    if isinstance(kdl, Kdl):
        contenders["kdl"] = lambda: kdl.round(number)
    for fn in (step, step_fallback, one_shot, prebuilt):
        fn()
    single = interleaved(contenders, args.rounds)

    def batched() -> float:
        start = time.perf_counter()
        _, jac = robot.forward_and_jacobian(q)
        resolver.solve(jac, xdot)
        return (time.perf_counter() - start) / args.batch * 1e6

    def batched_one_thread() -> float:
        workers = batching._WORKERS
        batching._WORKERS = 1  # map_halves runs the whole batch in this thread
        try:
            return batched()
        finally:
            batching._WORKERS = workers

    def batched_fallback() -> float:
        start = time.perf_counter()
        _, jac = fallback_robot.forward_and_jacobian(q)
        fallback.solve(jac, xdot)
        return (time.perf_counter() - start) / args.batch * 1e6

    def batch_svd() -> float:
        start = time.perf_counter()
        np.linalg.svd(robot.jacobian(q), full_matrices=False)
        return (time.perf_counter() - start) / args.batch * 1e6

    def batch_svd_numpy_chain() -> float:  # the anchor as it was before the compiled batch FK + J
        start = time.perf_counter()
        np.linalg.svd(robot.chain.jacobian(q), full_matrices=False)
        return (time.perf_counter() - start) / args.batch * 1e6

    batched()  # warms the thread pool
    batch_contenders = {
        "batched": batched,
        "batched_one": batched_one_thread,
        "batched_fallback": batched_fallback,
        "batch_svd": batch_svd,
        "batch_svd_numpy_chain": batch_svd_numpy_chain,
    }
    batch = interleaved(batch_contenders, args.rounds)
    figures = {"robot": robot, **single, **batch, "kdl": kdl if isinstance(kdl, str) else None}
    if isinstance(kdl, Kdl):
        kdl_like = Resolver("cdls", lambda_max=LAMBDA_MAX, epsilon=EPSILON, cdls_scope="singular")
        ours = kdl_like.solve(robot.jacobian(q[:8]), xdot[:8])
        figures["agreement"] = float(np.max(np.abs(kdl.qdot - ours.qdot)) / np.max(np.abs(ours.qdot)))
        kdl.close()
    return figures


def kdl_version() -> str:
    try:
        done = subprocess.run(
            [KDL_PYTHON, "-c", "import sys, numpy; print(sys.version.split()[0], numpy.__version__)"],
            capture_output=True,
            text=True,
            timeout=60,
            check=True,
        )
    except (OSError, subprocess.SubprocessError):
        return "absent"
    python, numpy_version = done.stdout.split()
    return f"{KDL_PYTHON} {python}, numpy {numpy_version}, Debian python3-pykdl"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=10000)
    parser.add_argument("--number", type=int, default=20000, help="calls per timing repeat")
    parser.add_argument("--rounds", type=int, default=7, help="interleaved rounds (the best one counts)")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    path = "compiled (gdls_ik._fast)" if NATIVE else f"numpy ({compiled.REASON})"
    load_before = os.getloadavg()[0]
    rows = [measure(name, args, rng) for name in ("irb2000", "amtec")]
    load_after = os.getloadavg()[0]
    print(
        f"single-configuration path: {path}; Python {platform.python_version()}, numpy {np.__version__}; "
        f"KDL: {kdl_version()}; load average {load_before:.1f} → {load_after:.1f} on {os.cpu_count()} CPUs; "
        f"best of {args.rounds} interleaved rounds of {args.number} calls"
    )
    print()
    print(
        "| robot | ours: FK+J+gdls, 1 config | of which FK+J | numpy fallback (Pinocchio + numpy) | numpy SVD alone | "
        "KDL FK+wdls from Python (reused / fresh JntArrays) | KDL CartToJnt alone | "
        f"ours ÷ KDL reused (goal ≤ {GOALS['reused']}×) | ours ÷ KDL fresh (goal ≤ {GOALS['fresh']}×) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if r["kdl"] is None:
            kdl_cells = (
                f"{r['lean_us']:.1f} / {r['fresh_us']:.1f} µs",
                f"{r['bare_us']:.1f} µs",
                mark(r["single"] / r["lean_us"], GOALS["reused"]),
                mark(r["single"] / r["fresh_us"], GOALS["fresh"]),
            )
        else:
            kdl_cells = (f"skipped: {r['kdl']}", "–", "–", "–")
        print(
            f"| {r['robot'].name} ({r['robot'].dof}-DOF) | {r['single']:.2f} µs | {r['kinematics']:.2f} µs | "
            f"{r['fallback']:.1f} µs | {r['svd']:.1f} µs | " + " | ".join(kdl_cells) + " |"
        )
    print()
    print(
        f"| robot | ours batched per config (N={args.batch}) | the same on one thread | numpy fallback batched | "
        f"FK+J + numpy batched SVD per config | batched ÷ SVD (goal ≤ {GOALS['batched']}×) | one thread ÷ SVD | "
        f"one-shot solve(...) | prebuilt Resolver.solve | solve ÷ prebuilt (goal ≤ {GOALS['one_shot']}×) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['robot'].name} ({r['robot'].dof}-DOF) | {r['batched']:.2f} µs | {r['batched_one']:.2f} µs | "
            f"{r['batched_fallback']:.2f} µs | {r['batch_svd']:.2f} µs | "
            f"{mark(r['batched'] / r['batch_svd'], GOALS['batched'])} | "
            f"{mark(r['batched_one'] / r['batch_svd'], GOALS['batched'])} | "
            f"{r['one_shot']:.2f} µs | {r['prebuilt']:.2f} µs | "
            f"{mark(r['one_shot'] / r['prebuilt'], GOALS['one_shot'])} |"
        )
    print()
    for r in rows:
        old = r["batch_svd_numpy_chain"]
        print(
            f"{r['robot'].name}: the anchor with the numpy chain's FK + J instead of the compiled one (as before the "
            f"compiled batch): {old:.2f} µs; batched ÷ it {r['batched'] / old:.2f}×, on one thread {r['batched_one'] / old:.2f}×"
        )
    for r in rows:
        if "agreement" in r:
            print(f"{r['robot'].name}: KDL wdls vs our cdls(cdls_scope='singular'), max relative difference {r['agreement']:.1e}")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
