"""The compiled batch (gdls_ik._fast: Solver.batch, Chain.batch) against the numpy batch and the compiled single path.

A batch runs the same C solve as one configuration, row after row with the GIL released, so it equals the
compiled single path bit for bit. Against the numpy batch (``Resolver._gram_batch``, LAPACK's eigh of J·Jᵀ) it
agrees to 1e-12·max|q̇| per row where κ(J) < 20. Beyond that the two Gram solves differ by the numpy
reference's own rounding (about eps·κ² on the undamped directions): against an SVD of J, the compiled batch of
the damped methods is within 1e-12 at every distance from a singularity, and the numpy batch only within
~2e-12. So there the comparison is 1e-11, as test_native.py does for one configuration.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import threading

import numpy as np
import pytest
from conftest import random_configurations
from test_native import mixed_robot

from gdls_ik import InvalidInputError, Resolver, batching, compiled, load_robot
from gdls_ik.kinematics.chain import SerialChain
from gdls_ik.kinematics.robot import Robot
from gdls_ik.resolvers import resolver
from gdls_ik.resolvers.solution import Solution

NATIVE = pytest.mark.skipif(not compiled.NATIVE, reason=f"compiled path not in use: {compiled.REASON}")
METHODS = [
    ("pinv", {}),
    ("dls", {}),
    ("mdls", {}),
    ("gdls", {}),
    ("nakamura", {"manipulability_threshold": 0.05}),
    *[("cdls", {"cdls_scope": s}) for s in resolver.CDLS_SCOPES],
]
METHOD_IDS = [m + (f"-{e['cdls_scope']}" if "cdls_scope" in e else "") for m, e in METHODS]
PARAMETERS = ({"lambda_max": 0.09, "epsilon": 0.037}, {"lambda_max": 0.5, "epsilon": 0.3, "rcond": 1e-3})
FIELDS = ("qdot", "sigma", "damping", "cartesian_error")
TIGHT = 1e-12  # relative, where κ(J) < WELL
WELL = 20.0


def truncated(name: str, dof: int) -> Robot:
    """The first ``dof`` joints of a built-in robot, the tool at the last joint's frame: J has ``dof`` columns."""
    base = load_robot(name)
    c = base.chain
    chain = SerialChain(c.placements[:dof], c.axes[:dof], c.revolute[:dof], np.eye(4))
    near = None if base.near_singular is None else base.near_singular[:dof]
    return Robot(
        name=f"{name}[:{dof}]",
        joint_names=base.joint_names[:dof],
        chain=chain,
        lower=base.lower[:dof],
        upper=base.upper[:dof],
        velocity_limit=base.velocity_limit[:dof],
        near_singular=near,
    )


def robots() -> list[tuple[str, Robot]]:
    rng = np.random.default_rng(3)
    return [
        ("irb2000", load_robot("irb2000")),  # 6-DOF, near_singular is an exact wrist singularity
        ("amtec", load_robot("amtec")),  # 7-DOF
        ("irb2000[:5]", truncated("irb2000", 5)),
        ("amtec[:4]", truncated("amtec", 4)),
        ("mixed-5", mixed_robot(rng, 5)),  # prismatic joints, unaligned axes
        ("mixed-4", mixed_robot(rng, 4)),
    ]


ROBOTS = robots()


def batch_of(robot: Robot, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Random configurations, near the robot's singular one at 1e-2 … 1e-8, exactly at it, and rows with Ẋ = 0."""
    parts = [random_configurations(robot, rng, 200)]
    if robot.near_singular is not None:
        for scale in (1e-2, 1e-4, 1e-6, 1e-8):
            parts.append(robot.near_singular + rng.normal(scale=scale, size=(10, robot.dof)))
        parts.append(np.tile(robot.near_singular, (3, 1)))
    q = np.concatenate(parts)
    xdot = rng.normal(scale=0.2, size=(len(q), 6))
    xdot[::17] = 0.0
    return q, xdot


def condition(jac: np.ndarray) -> np.ndarray:
    sigma = np.linalg.svd(jac, compute_uv=False)
    return sigma[:, 0] / np.maximum(sigma[:, -1], 1e-300)


def relative(got: np.ndarray, ref: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Per row: max |got − ref| over max |scale| (rows where scale is 0 compare absolutely)."""
    norm = np.max(np.abs(scale), axis=1)
    return np.max(np.abs(got - ref), axis=1) / np.where(norm > 0.0, norm, 1.0)


def svd_qdot(r: Resolver, jac: np.ndarray, xdot: np.ndarray) -> np.ndarray:
    """Eq. 7 from an SVD of J (error ~eps·κ, not the Gram matrix's eps·κ²), with the resolver's damping and rcond."""
    u, s, vt = np.linalg.svd(jac, full_matrices=False)
    padded = np.zeros((len(jac), 6))
    padded[:, : s.shape[1]] = s
    lam = r.damping(padded)[:, : s.shape[1]]
    d = s * s + lam * lam
    h = np.where(d > r.rcond**2 * s[:, :1] ** 2, s / np.where(d > 0.0, d, 1.0), 0.0)
    return np.einsum("nij,ni->nj", vt, h * np.einsum("nki,nk->ni", u, xdot))


# ----------------------------------------------------------------------------- the solve


@NATIVE
@pytest.mark.parametrize(("label", "robot"), ROBOTS, ids=[label for label, _ in ROBOTS])
@pytest.mark.parametrize(("method", "extra"), METHODS, ids=METHOD_IDS)
def test_compiled_batch_equals_the_single_path_and_the_numpy_batch(label, robot, method, extra, rng):
    q, xdot = batch_of(robot, rng)
    jac = robot.jacobian(q)
    kappa = condition(jac)
    well = kappa < WELL
    assert well.sum() >= 20  # the tight comparison really ran
    short = robot.dof < 6
    # pinv and nakamura are ill-conditioned themselves; cdls 'smallest' leaves a short J's own σ undamped
    damped = method in ("dls", "gdls", "mdls") or (method == "cdls" and not (short and extra["cdls_scope"] == "smallest"))
    for params in PARAMETERS:
        r = Resolver(method, **extra, **params)
        got = r.solve(jac, xdot)
        assert got.qdot.shape == (len(q), robot.dof) and got.sigma.shape == got.damping.shape == (len(q), 6)
        assert np.array_equal(got.scale, np.ones(len(q)))
        for i in range(0, len(q), 7):  # the single compiled path, bit for bit
            alone = r._fast(jac[i], xdot[i])
            for name in FIELDS:
                assert np.array_equal(getattr(got, name)[i], getattr(alone, name)), (i, name)
        ref = r._gram_batch(jac, xdot)
        dq = relative(got.qdot, ref.qdot, ref.qdot)
        de = relative(got.cartesian_error, ref.cartesian_error, xdot)
        dl = np.max(np.abs(got.damping - ref.damping), axis=1) / r.lambda_max
        assert dq[well].max() <= TIGHT and de[well].max() <= TIGHT and dl[well].max() <= TIGHT
        sigma1 = ref.sigma[:, :1]
        np.testing.assert_allclose(got.sigma**2, ref.sigma**2, rtol=0, atol=1e-13 * sigma1.max())
        assert np.all(got.sigma[:, robot.dof :] == 0.0) and np.all(np.diff(got.sigma, axis=1) <= 0.0)
        still = np.all(xdot == 0.0, axis=1)
        assert np.all(got.qdot[still] == 0.0) and np.all(got.cartesian_error[still] == 0.0)  # Ẋ = 0
        residual = np.einsum("nij,nj->ni", jac, got.qdot) + got.cartesian_error - xdot
        size = np.abs(xdot).max(axis=1) + np.einsum("nij,nj->ni", np.abs(jac), np.abs(got.qdot)).max(axis=1)
        assert np.all(np.abs(residual).max(axis=1) <= 1e-12 * size)
        if damped:  # every row, near and at the singularity too
            assert dq.max() <= 1e-11 and de.max() <= 1e-11 and dl.max() <= 1e-11
            if not short:  # the compiled batch against an SVD of J: 1e-12 everywhere
                assert relative(got.qdot, svd_qdot(r, jac, xdot), ref.qdot).max() <= TIGHT


@NATIVE
def test_batch_inputs_in_any_layout_give_the_same_answer(rng):
    robot = load_robot("amtec")
    q = random_configurations(robot, rng, 50)
    jac, xdot = robot.jacobian(q), rng.normal(size=(50, 6))
    r = Resolver("gdls")
    expected = r.solve(jac, xdot)
    same = {
        "F-ordered": (np.asfortranarray(jac), np.asfortranarray(xdot)),
        "strided": (np.repeat(jac, 2, axis=0)[::2], np.repeat(xdot, 2, axis=1)[:, ::2]),
        "list": (jac.tolist(), xdot.tolist()),
        "big-endian": (jac.astype(">f8"), xdot.astype(">f8")),
    }
    for label, (j, x) in same.items():
        got = r.solve(j, x)
        for name in FIELDS:
            assert np.array_equal(getattr(got, name), getattr(expected, name)), (label, name)
    broadcast = r.solve(jac, xdot[0])  # one twist for every row
    assert np.array_equal(broadcast.qdot, r.solve(jac, np.tile(xdot[0], (50, 1))).qdot)
    empty = r.solve(np.zeros((0, 6, 7)), np.zeros((0, 6)))
    assert empty.qdot.shape == (0, 7) and empty.sigma.shape == (0, 6)


@NATIVE
def test_validation_is_the_numpy_paths(rng):
    robot = load_robot("amtec")
    jac = robot.jacobian(random_configurations(robot, rng, 4))
    xdot = np.ones((4, 6))
    r = Resolver("gdls")
    nan, big = jac.copy(), jac.copy()
    nan[2, 3, 1] = np.nan
    big[1, 0, 0] = 1e31  # ‖J‖² > 1e60 in one row
    for j, x in ((nan, xdot), (big, xdot), (jac, np.where(np.arange(6) == 2, np.inf, xdot)), (jac, xdot[:3]), (jac[:, :5], xdot)):
        with pytest.raises(InvalidInputError):
            r.solve(j, x)


@NATIVE
def test_what_stays_on_numpy(rng, monkeypatch):
    """sdls, the rules, array-valued parameters and J with more than 64 columns never reach the C batch."""
    calls = []
    original = Resolver._compiled_batch

    def counted(self, jac, xdot):
        calls.append(self.name)
        return original(self, jac, xdot)

    monkeypatch.setattr(Resolver, "_compiled_batch", counted)
    robot = load_robot("panda")
    jac = robot.jacobian(random_configurations(robot, rng, 8))
    xdot = rng.normal(size=(8, 6))
    for method in ("sdls", "servo", "gdls_adaptive"):
        r = Resolver(method)
        got = r.solve(jac, xdot)
        assert np.array_equal(got.qdot, r._gram_batch(jac, xdot).qdot)
    lam = np.linspace(0.05, 0.2, 8)
    arrays = Resolver("gdls", lambda_max=lam).solve(jac, xdot)
    for i in (0, 7):
        alone = Resolver("gdls", lambda_max=float(lam[i])).solve(jac[i], xdot[i])
        np.testing.assert_allclose(arrays.qdot[i], alone.qdot, rtol=0, atol=1e-10 * np.abs(alone.qdot).max())
    wide = np.tile(jac, 10)[:, :, :65].copy()
    r = Resolver("gdls")
    assert np.array_equal(r.solve(wide, xdot).qdot, r._gram_batch(wide, xdot).qdot)
    assert calls == []
    r.solve(jac, xdot)
    assert calls == ["gdls"]


# ----------------------------------------------------------------------------- rows without convergence


def limited(r: Resolver, max_sweeps: int) -> object:
    """r's compiled solver with its eigen-solver limited to ``max_sweeps`` sweeps (0: every row fails)."""
    code = compiled.METHOD_CODES[r.name]
    scope = compiled.SCOPE_CODES[r.cdls_scope]
    args = (code, r.lambda_max, r.epsilon, r.manipulability_threshold, r.rcond, scope, Solution)
    return compiled.fast.Solver(*args, max_sweeps=max_sweeps)


@NATIVE
@pytest.mark.parametrize("workers", [1, 2])
def test_rows_without_convergence_are_listed_and_solved_on_numpy(workers, rng, monkeypatch):
    monkeypatch.setattr(batching, "_WORKERS", workers)  # 2: the halves' rows are offset right
    robot = load_robot("amtec")
    count = 2 * compiled.MIN_SPLIT_SOLVE + 6
    jac = robot.jacobian(random_configurations(robot, rng, count))
    zero = np.zeros(count, dtype=bool)
    zero[[0, 5, count // 2 - 1, count // 2, count // 2 + 3, count - 1]] = True
    jac[zero] = 0.0  # a diagonal J·Jᵀ: the eigen-solver converges with no sweep at all
    xdot = rng.normal(size=(count, 6))
    r = Resolver("gdls", lambda_max=0.09, epsilon=0.037)
    reference = r._gram_batch(jac, xdot)
    # the C loop alone: with one sweep only, every row but the zero ones fails, is listed and is NaN
    solver = limited(r, 1)
    out = [np.empty((count, 7)), np.empty((count, 6)), np.empty((count, 6)), np.empty((count, 6))]
    failed = solver.batch(jac, xdot, *out)
    assert failed == np.flatnonzero(~zero).tolist()
    assert np.all(np.isnan(out[0][~zero])) and np.all(np.isnan(out[1][~zero]))
    assert np.array_equal(out[0][zero], np.zeros((zero.sum(), 7)))
    # through the resolver: those rows are numpy's answer, bit for bit; the others the compiled one
    compiled_answer = r.solve(jac, xdot)
    for max_sweeps in (0, 1):
        r._fast = limited(r, max_sweeps)
        got = r.solve(jac, xdot)
        again = ~zero if max_sweeps else np.ones(count, dtype=bool)
        for name in FIELDS:
            value = getattr(got, name)
            assert np.all(np.isfinite(value))
            assert np.array_equal(value[again], getattr(reference, name)[again]), name
            assert np.array_equal(value[~again], getattr(compiled_answer, name)[~again]), name


@NATIVE
def test_injected_failures_are_repaired(rng, monkeypatch):
    """A C loop that reports rows (with garbage in them): the resolver puts numpy's answer there, and only there."""
    monkeypatch.setattr(batching, "_WORKERS", 2)
    robot = load_robot("irb2000")
    count = 2 * compiled.MIN_SPLIT_SOLVE
    jac = robot.jacobian(random_configurations(robot, rng, count))
    xdot = rng.normal(size=(count, 6))
    r = Resolver("mdls")
    clean = r.solve(jac, xdot)
    real = r._fast
    inject = {0: [3], compiled.MIN_SPLIT_SOLVE: [0, 7]}  # by the first row of each half

    class Faulty:
        def __call__(self, j, x):  # a batch is never the single call's
            return None

        def batch(self, j, x, *out):
            first = int(np.flatnonzero(np.all(jac == j[0], axis=(1, 2)))[0])
            assert real.batch(j, x, *out) == []
            for row in inject[first]:
                for array in out:
                    array[row] = 1e300
            return inject[first]

    r._fast = Faulty()
    got = r.solve(jac, xdot)
    rows = [3, compiled.MIN_SPLIT_SOLVE, compiled.MIN_SPLIT_SOLVE + 7]
    reference = r._gram_batch(jac[rows], xdot[rows])
    others = np.setdiff1d(np.arange(count), rows)
    for name in FIELDS:
        assert np.array_equal(getattr(got, name)[rows], getattr(reference, name)), name
        assert np.array_equal(getattr(got, name)[others], getattr(clean, name)[others]), name


@NATIVE
def test_solver_arguments_are_checked(rng):
    r = Resolver("gdls")
    solver = r._fast
    jac, xdot = np.zeros((3, 6, 7)), np.zeros((3, 6))
    good = [np.empty((3, 7)), np.empty((3, 6)), np.empty((3, 6)), np.empty((3, 6))]
    assert solver.batch(jac, xdot, *good) == []
    bad = {
        "float32 J": (jac.astype(np.float32), xdot, *good),
        "F-ordered J": (np.asfortranarray(np.zeros((3, 6, 7))), xdot, *good),
        "(3, 5, 7) J": (np.zeros((3, 5, 7)), xdot, *good),
        "(3, 6, 65) J": (np.zeros((3, 6, 65)), xdot, *good),
        "Ẋ (2, 6)": (jac, xdot[:2], *good),
        "read-only qdot": (jac, xdot, np.zeros((3, 7)).view(), *good[1:]),
        "qdot (3, 6)": (jac, xdot, np.empty((3, 6)), *good[1:]),
        "a list": (jac.tolist(), xdot, *good),
    }
    bad["read-only qdot"][2].setflags(write=False)
    for args in bad.values():
        with pytest.raises((ValueError, TypeError), match="must"):
            solver.batch(*args)
    with pytest.raises(ValueError, match=r"qdot must .* shape \(3, 7\)$"):  # the shape asked for, as numpy prints it
        solver.batch(jac, xdot, np.empty((3, 6)), *good[1:])
    with pytest.raises(ValueError, match=r"shape \(3, 6, 7\)$"):
        solver.batch(np.zeros((3, 5, 7)), xdot, *good)
    whole = np.empty((3, 6))
    shared = {  # accepted before: wrong numbers without an error
        "σ written over Ẋ": (jac, xdot, good[0], xdot, *good[2:]),
        "one array as σ and λ": (jac, xdot, good[0], whole, whole, good[3]),
        "ė_x inside J": (jac, xdot, *good[:3], jac.reshape(-1)[:18].reshape(3, 6)),
    }
    for args in shared.values():
        with pytest.raises(ValueError, match="share memory"):
            solver.batch(*args)
    with pytest.raises(TypeError, match="takes 6 arguments"):
        solver.batch(jac, xdot)
    with pytest.raises(ValueError, match="max_sweeps"):
        compiled.fast.Solver(4, 0.1, 0.1, 0.1, 1e-6, 0, Solution, max_sweeps=61)
    assert compiled.fast.MAX_SWEEPS == 60


@NATIVE
def test_the_loop_releases_the_gil(rng):
    """Another Python thread runs while the C loop does: it sees the output half written (first row done, last
    row not yet), which it cannot while the GIL is held — the call would then be one indivisible step to it.
    Counted, not timed: the batch is tried until the other thread has seen it in progress (at most 20 times)."""
    robot = load_robot("amtec")
    count = 30000
    jac = robot.jacobian(random_configurations(robot, rng, count))
    xdot = rng.normal(size=(count, 6))
    solver = Resolver("gdls")._fast
    out = [np.empty((count, 7)), np.empty((count, 6)), np.empty((count, 6)), np.empty((count, 6))]
    qdot = out[0]
    qdot.fill(np.nan)  # before the watcher starts: np.empty's memory could look half written
    seen = threading.Event()
    polling = threading.Event()
    stop = threading.Event()

    def watch():
        polling.set()
        while not stop.is_set():
            if not math.isnan(qdot[0, 0]) and math.isnan(qdot[-1, 0]):
                seen.set()

    thread = threading.Thread(target=watch)
    thread.start()
    tries = 0
    try:
        polling.wait(30.0)
        while not seen.is_set() and tries < 20:
            tries += 1
            qdot.fill(np.nan)
            solver.batch(jac, xdot, *out)
            assert not math.isnan(qdot[-1, 0])  # the call wrote every row
    finally:
        stop.set()
        thread.join()
    assert tries >= 1 and seen.is_set(), f"the other thread never ran during {tries} batches: the GIL was held"


# ----------------------------------------------------------------------------- FK + J


@NATIVE
def test_compiled_batch_kinematics_equal_the_numpy_chain(rng):
    cases = [*ROBOTS, *((name, load_robot(name)) for name in ("ur5e", "panda", "iiwa14")), ("mixed-7", mixed_robot(rng))]
    for label, robot in cases:
        q = np.concatenate([random_configurations(robot, rng, 300), rng.uniform(-4, 4, size=(20, robot.dof))])
        pose, jac = robot.forward_and_jacobian(q)
        ref_pose, ref_jac = robot.chain.forward_and_jacobian(q)  # numpy
        assert pose.shape == (len(q), 4, 4) and jac.shape == (len(q), 6, robot.dof)
        np.testing.assert_allclose(pose, ref_pose, rtol=0, atol=1e-12, err_msg=label)
        np.testing.assert_allclose(jac, ref_jac, rtol=0, atol=1e-12, err_msg=label)
        for i in range(0, len(q), 37):  # the single compiled path, bit for bit
            one_pose, one_jac = robot.forward_and_jacobian(q[i])
            assert np.array_equal(one_pose, pose[i]) and np.array_equal(one_jac, jac[i]), label


@NATIVE
def test_batch_kinematics_inputs(rng, monkeypatch):
    robot = load_robot("panda")
    q = random_configurations(robot, rng, 20)
    pose, jac = robot.forward_and_jacobian(q)
    for same in (q.tolist(), np.asfortranarray(q), q.astype(">f8"), np.repeat(q, 2, axis=0)[::2]):
        got = robot.forward_and_jacobian(same)
        assert np.array_equal(got[0], pose) and np.array_equal(got[1], jac)
    for bad in (np.where(np.arange(7) == 3, np.nan, q), np.where(np.arange(7) == 1, np.inf, q), q[:, :6], q[None]):
        with pytest.raises(InvalidInputError):
            robot.forward_and_jacobian(bad)
    empty = robot.forward_and_jacobian(np.zeros((0, 7)))
    assert empty[0].shape == (0, 4, 4) and empty[1].shape == (0, 6, 7)
    monkeypatch.setattr(batching, "_WORKERS", 2)  # split over two threads: the same rows
    big = random_configurations(robot, rng, 2 * batching.MIN_SPLIT + 1)
    split_pose, split_jac = robot.forward_and_jacobian(big)
    monkeypatch.setattr(batching, "_WORKERS", 1)
    whole_pose, whole_jac = robot.forward_and_jacobian(big)
    assert np.array_equal(split_pose, whole_pose) and np.array_equal(split_jac, whole_jac)
    with pytest.raises(ValueError, match="jacobian must be"):
        robot._native_batch(q, np.empty((20, 4, 4)), np.empty((20, 6, 6)))
    jacobians = np.empty((20, 6, 7))
    with pytest.raises(ValueError, match="share memory"):  # the pose written into the Jacobians
        robot._native_batch(q, jacobians.reshape(-1)[: 20 * 16].reshape(20, 4, 4), jacobians)


@NATIVE
def test_split_solve_equals_the_whole(rng, monkeypatch):
    robot = load_robot("irb2000")
    count = 2 * compiled.MIN_SPLIT_SOLVE + 1
    jac = robot.jacobian(random_configurations(robot, rng, count))
    xdot = rng.normal(size=(count, 6))
    r = Resolver("cdls", cdls_scope="singular")
    monkeypatch.setattr(batching, "_WORKERS", 2)
    assert len(batching.split(count, compiled.MIN_SPLIT_SOLVE)) == 2 and count < batching.MIN_SPLIT
    split = r.solve(jac, xdot)
    monkeypatch.setattr(batching, "_WORKERS", 1)
    whole = r.solve(jac, xdot)
    for name in FIELDS:
        assert np.array_equal(getattr(split, name), getattr(whole, name))


# ----------------------------------------------------------------------------- GDLS_IK_NATIVE=0


def test_environment_switch_forces_the_numpy_batch(rng):
    env = {**os.environ, compiled.ENVIRONMENT: "0"}
    code = (
        "import json, numpy as np\n"
        "from gdls_ik import Resolver, load_robot\n"
        "robot = load_robot('amtec')\n"
        "q = np.random.default_rng(11).uniform(-1, 1, size=(64, 7))\n"
        "_, jac = robot.forward_and_jacobian(q)\n"
        "r = Resolver('gdls')\n"
        "sol = r.solve(jac, np.full(6, 0.1))\n"
        "print(json.dumps({'batch': robot._native_batch is None, 'fast': r._fast is None,\n"
        "                  'jac': jac.tolist(), 'qdot': sol.qdot.tolist()}))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    off = json.loads(done.stdout)
    assert off["batch"] and off["fast"]
    robot = load_robot("amtec")
    q = np.random.default_rng(11).uniform(-1, 1, size=(64, 7))
    ref_jac = robot.chain.forward_and_jacobian(q)[1]  # the numpy chain, bit for bit
    assert np.array_equal(np.array(off["jac"]), ref_jac)
    xdot = np.broadcast_to(np.full(6, 0.1), (64, 6))
    assert np.array_equal(np.array(off["qdot"]), Resolver("gdls")._gram_batch(ref_jac, xdot).qdot)
