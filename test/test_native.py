"""The compiled single-configuration path (gdls_ik._fast) against the numpy / Pinocchio reference.

Tolerances (the helper study behind issue 14): both paths decompose J·Jᵀ, so they differ by the reference's
own rounding, not by a different answer — q̇ and ė_x within 1e-11·max|q̇|, 1e-11·max|Ẋ| at any distance from a
singularity for the damped methods; σ² within 1e-13·σ_1²; λ within 1e-11·λ_max. pinv and nakamura are
ill-conditioned themselves (q̇ ∝ 1/σ_min, λ linear in Π σ_i), so they are compared at 1e-11 only where
κ(J) < 100, and elsewhere through J q̇ + ė_x = Ẋ.
"""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys

import numpy as np
import pytest
from conftest import random_configurations

from gdls_ik import InvalidInputError, InvalidParameterError, Resolver, builtin_robots, compiled, load_robot, solve
from gdls_ik.kinematics.chain import SerialChain
from gdls_ik.kinematics.robot import Robot
from gdls_ik.resolvers import resolver
from gdls_ik.resolvers.methods import METHODS

NATIVE = pytest.mark.skipif(not compiled.NATIVE, reason=f"compiled path not in use: {compiled.REASON}")
DAMPED = [("dls", {}), ("gdls", {}), ("mdls", {}), *[("cdls", {"cdls_scope": s}) for s in resolver.CDLS_SCOPES]]
LAMBDA_MAX, EPSILON = 0.09, 0.037
REST = ("epsilon", "manipulability_threshold", "gamma_max", "rcond", "cdls_scope")  # solve()'s keywords after lambda_max


def test_extension_is_built_in_this_install():
    """`make venv` (pip install -e . with numpy in [build-system]) and colcon compile it; a silent skip fails here."""
    if os.environ.get(compiled.ENVIRONMENT, "1") == "0":
        assert not compiled.NATIVE and "disabled" in compiled.REASON
        pytest.skip(f"{compiled.ENVIRONMENT}=0 forces the numpy path")
    assert compiled.NATIVE, compiled.REASON
    assert compiled.fast is not None and compiled.fast.__name__ == "gdls_ik._fast"


@NATIVE
def test_codes_and_limits_agree_with_the_python_side():
    fast = compiled.fast
    assert {name: getattr(fast, name.upper()) for name in compiled.METHOD_CODES} == compiled.METHOD_CODES
    assert {name: getattr(fast, name.upper()) for name in compiled.SCOPE_CODES} == compiled.SCOPE_CODES
    assert set(compiled.SCOPE_CODES) == set(resolver.CDLS_SCOPES)
    # every method with a damping law of σ alone runs compiled; sdls (a clamp) and the rules (servo, gdls_adaptive) stay numpy
    assert set(compiled.METHOD_CODES) == {name for name, m in METHODS.items() if m.damping is not None and m.rule is None}
    assert fast.MAX_INPUT_SQUARED == resolver.MAX_INPUT_SQUARED
    assert fast.MAX_JOINTS == 64


def test_which_path_runs_is_visible():
    for method in METHODS:
        r = Resolver(method)
        assert (r._fast is not None) == (compiled.NATIVE and method in compiled.METHOD_CODES)
    assert Resolver("gdls", lambda_max=np.array([0.1, 0.2]))._fast is None  # array-valued: numpy only
    robot = load_robot("panda")
    assert (robot._native is not None) == compiled.NATIVE


def _fallback_probe(value: str | None) -> dict:
    env = {k: v for k, v in os.environ.items() if k != compiled.ENVIRONMENT}
    if value is not None:
        env[compiled.ENVIRONMENT] = value
    code = (
        "import json, numpy as np\n"
        "from gdls_ik import Resolver, load_robot\n"
        "from gdls_ik import compiled\nfrom gdls_ik.resolvers import NATIVE\n"
        "robot = load_robot('irb2000')\n"
        "q = robot.near_singular + 0.01\n"
        "_, jac = robot.forward_and_jacobian(q)\n"
        "r = Resolver('gdls')\n"
        "sol = r.solve(jac, np.full(6, 0.1))\n"
        "print(json.dumps({'native': NATIVE, 'reason': compiled.REASON, 'fast': r._fast is not None,\n"
        "                  'chain': robot._native is not None, 'jac': jac.tolist(), 'qdot': sol.qdot.tolist()}))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_environment_switch_forces_the_numpy_path():
    off = _fallback_probe("0")
    assert off == {**off, "native": False, "fast": False, "chain": False}
    assert compiled.ENVIRONMENT in off["reason"]
    # the fallback is the numpy reference, bit for bit the same as this process's reference path
    robot = load_robot("irb2000")
    q = robot.near_singular + 0.01
    np.testing.assert_allclose(off["jac"], robot._single.forward_and_jacobian(q)[1], rtol=0, atol=1e-15)
    reference = Resolver("gdls")._solve_single(np.array(off["jac"]), np.full(6, 0.1))
    np.testing.assert_allclose(off["qdot"], reference.qdot, rtol=1e-14, atol=0)
    on = _fallback_probe(None)
    assert on["native"] == on["fast"] == on["chain"]
    assert on["native"] or not compiled.NATIVE  # (this process may itself run with the switch off)
    scale = np.max(np.abs(reference.qdot))
    np.testing.assert_allclose(on["qdot"], off["qdot"], rtol=0, atol=1e-11 * scale)


# ----------------------------------------------------------------------------- FK + J


def mixed_robot(rng: np.random.Generator, dof: int = 7) -> Robot:
    """A random chain with prismatic joints and unaligned axes (the built-in robots are all revolute, along z)."""
    placements = np.tile(np.eye(4), (dof, 1, 1))
    for k in range(dof):
        a, b = rng.normal(size=3), rng.normal(size=3)
        x = a / np.linalg.norm(a)
        y = b - (b @ x) * x
        y /= np.linalg.norm(y)
        placements[k, :3, :3] = np.column_stack([x, y, np.cross(x, y)])
        placements[k, :3, 3] = rng.normal(scale=0.3, size=3)
    axes = rng.normal(size=(dof, 3))
    axes[0] = [0.0, 0.0, 1.0]
    axes[1] = [1.0, 0.0, 0.0]
    revolute = np.array([True, False, True, True, False, True, True][:dof])
    tool = np.eye(4)
    tool[:3, 3] = [0.05, -0.02, 0.1]
    chain = SerialChain(placements, axes, revolute, tool)
    inf = np.full(dof, np.inf)
    names = tuple(f"j{k}" for k in range(dof))
    return Robot(name="mixed", joint_names=names, chain=chain, lower=-inf, upper=inf, velocity_limit=inf)


@NATIVE
def test_forward_and_jacobian_equal_pinocchio_and_the_numpy_chain(robot, rng):
    configurations = [*random_configurations(robot, rng, 50), robot.near_singular, robot.home, np.zeros(robot.dof)]
    for q in configurations:
        pose, jac = robot.forward_and_jacobian(q)
        assert pose.shape == (4, 4) and jac.shape == (6, robot.dof) and pose.dtype == jac.dtype == np.float64
        ref_pose, ref_jac = robot._single.forward_and_jacobian(q)  # Pinocchio
        np.testing.assert_allclose(pose, ref_pose, rtol=0, atol=1e-12)
        np.testing.assert_allclose(jac, ref_jac, rtol=0, atol=1e-12)
        batch_pose, batch_jac = robot.chain.forward_and_jacobian(q[None])
        np.testing.assert_allclose(jac, batch_jac[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(pose, batch_pose[0], rtol=0, atol=1e-12)


@NATIVE
def test_prismatic_and_unaligned_joints(rng):
    robot = mixed_robot(rng)
    for q in rng.uniform(-2, 2, size=(50, robot.dof)):
        pose, jac = robot.forward_and_jacobian(q)
        ref_pose, ref_jac = robot._single.forward_and_jacobian(q)
        np.testing.assert_allclose(pose, ref_pose, rtol=0, atol=1e-12)
        np.testing.assert_allclose(jac, ref_jac, rtol=0, atol=1e-12)


@NATIVE
def test_kinematics_inputs_the_compiled_chain_hands_back(rng):
    robot = load_robot("amtec")
    q = rng.uniform(-1, 1, size=7)
    pose, jac = robot.forward_and_jacobian(q)
    native = robot._native
    for same in (q.tolist(), q.astype(">f8"), np.repeat(q, 2)[::2]):  # a list and a big-endian copy: converted, then C
        got = robot.forward_and_jacobian(same)
        assert np.array_equal(got[0], pose) and np.array_equal(got[1], jac)
    assert native(q.tolist()) is None and native(q.astype(np.float32)) is None and native(q[:6]) is None
    for bad in (q[:6], np.append(q, 0.0), np.where(np.arange(7) == 2, np.nan, q), np.where(np.arange(7) == 2, np.inf, q)):
        assert native(bad) is None
        with pytest.raises(InvalidInputError):
            robot.forward_and_jacobian(bad)
    assert native(np.full(7, 1e200)) is None  # q·q overflows: refused like the Pinocchio path
    with pytest.raises(InvalidInputError), np.errstate(over="ignore"):
        robot.forward_and_jacobian(np.full(7, 1e200))
    batch_pose, _ = robot.forward_and_jacobian(np.stack([q, q]))  # a batch is the numpy chain's
    np.testing.assert_allclose(batch_pose[1], pose, atol=1e-12)


@NATIVE
def test_robots_and_resolvers_pickle_with_their_compiled_parts(rng):
    for robot in (load_robot("panda"), mixed_robot(rng)):
        q = rng.uniform(-1, 1, size=robot.dof)
        copy = pickle.loads(pickle.dumps(robot))
        assert copy._native is not None
        assert np.array_equal(copy.jacobian(q), robot.jacobian(q)) and np.array_equal(copy.forward(q), robot.forward(q))
    r = Resolver("cdls", lambda_max=0.2, epsilon=0.05, rcond=1e-4, cdls_scope="all")
    copy = pickle.loads(pickle.dumps(r))
    jac, x = rng.normal(size=(6, 7)), rng.normal(size=6)
    assert copy._fast is not None and np.array_equal(copy.solve(jac, x).qdot, r.solve(jac, x).qdot)
    assert pickle.loads(pickle.dumps(r._fast))(jac, x).damping.tolist() == r._fast(jac, x).damping.tolist()


# ----------------------------------------------------------------------------- the solve


def compare(r: Resolver, jac: np.ndarray, xdot: np.ndarray, conditioned: bool = True) -> None:
    """The compiled solve against the numpy reference on one (J, Ẋ), at the module docstring's tolerances."""
    got = r._fast(jac, xdot)
    assert got is not None
    ref = r._solve_single(jac, xdot)
    lam_max = max(float(r.lambda_max), 1e-300)
    sigma1 = max(ref.sigma[0], 1e-300)
    np.testing.assert_allclose(got.sigma**2, ref.sigma**2, rtol=0, atol=1e-13 * sigma1**2)
    assert np.all(np.diff(got.sigma) <= 0.0)
    residual = jac @ got.qdot + got.cartesian_error - xdot
    assert np.max(np.abs(residual)) <= 1e-12 * (np.max(np.abs(xdot)) + np.max(np.abs(jac) @ np.abs(got.qdot)))
    if not conditioned:  # pinv and nakamura near a singularity: the two answers are both this noisy
        return
    scale = np.max(np.abs(ref.qdot))
    np.testing.assert_allclose(got.qdot, ref.qdot, rtol=0, atol=1e-11 * scale)
    np.testing.assert_allclose(got.cartesian_error, ref.cartesian_error, rtol=0, atol=1e-11 * np.max(np.abs(xdot)))
    np.testing.assert_allclose(got.damping, ref.damping, rtol=0, atol=1e-11 * lam_max)


def configurations(robot, rng) -> list[tuple[str, np.ndarray]]:
    """Random ones, near the robot's singular configuration at 1e-2 … 1e-8, and exactly at it."""
    cases = [("random", q) for q in random_configurations(robot, rng, 40)]
    for scale in (1e-2, 1e-4, 1e-6, 1e-8):
        cases += [(f"near {scale:g}", robot.near_singular + rng.normal(scale=scale, size=robot.dof)) for _ in range(4)]
    return [*cases, ("singular", robot.near_singular)]


@NATIVE
@pytest.mark.parametrize("name", builtin_robots())
@pytest.mark.parametrize(("method", "extra"), DAMPED, ids=[m + "-" + "-".join(e.values()) for m, e in DAMPED])
def test_damped_methods_agree_with_the_numpy_reference(name, method, extra, rng):
    robot = load_robot(name)
    resolvers = [
        Resolver(method, lambda_max=LAMBDA_MAX, epsilon=EPSILON, **extra),
        Resolver(method, lambda_max=0.5, epsilon=0.3, rcond=1e-3, **extra),  # the damped region covers more of σ
    ]
    for _, q in configurations(robot, rng):
        jac = robot.jacobian(q)
        xdot = rng.normal(scale=0.2, size=6)
        for r in resolvers:
            compare(r, jac, xdot)


@NATIVE
@pytest.mark.parametrize("name", builtin_robots())
@pytest.mark.parametrize("method", ["pinv", "nakamura"])
def test_ill_conditioned_methods_agree_where_j_is_well_conditioned(name, method, rng):
    robot = load_robot(name)
    r = Resolver(method, lambda_max=LAMBDA_MAX, manipulability_threshold=0.05)
    well = 0
    for _, q in configurations(robot, rng):
        jac = robot.jacobian(q)
        sigma = np.linalg.svd(jac, compute_uv=False)
        conditioned = sigma[-1] > sigma[0] / 100
        well += conditioned
        compare(r, jac, rng.normal(scale=0.2, size=6), conditioned=conditioned)
        if method == "nakamura" and not conditioned:  # λ still agrees to ~1e-7·λ_max, even at the exact singularity
            got, ref = r._fast(jac, np.ones(6)), r._solve_single(jac, np.ones(6))
            np.testing.assert_allclose(got.damping, ref.damping, rtol=0, atol=1e-5 * LAMBDA_MAX)
    assert well >= 10  # the comparison really ran


@NATIVE
def test_exact_singularity_drops_the_lost_direction_alike():
    robot = load_robot("irb2000")
    jac = robot.jacobian(robot.near_singular)
    for method in ("pinv", "dls", "gdls", "mdls", "cdls"):
        r = Resolver(method)
        got, ref = r._fast(jac, np.ones(6)), r._solve_single(jac, np.ones(6))
        assert got.sigma[-1] < 1e-7 and ref.sigma[-1] < 1e-7
        scale = np.max(np.abs(ref.qdot))
        np.testing.assert_allclose(got.qdot, ref.qdot, rtol=0, atol=1e-11 * scale)


@NATIVE
@pytest.mark.parametrize("method", ["pinv", "dls", "cdls", "mdls", "gdls", "nakamura"])
@pytest.mark.parametrize("columns", [1, 3, 5])
def test_short_jacobians_pad_sigma_with_exact_zeros_in_every_path(method, columns, rng):
    robot = load_robot("amtec")
    r = Resolver(method, lambda_max=LAMBDA_MAX, epsilon=EPSILON, manipulability_threshold=0.05)
    for q in random_configurations(robot, rng, 10):
        jac = np.ascontiguousarray(robot.jacobian(q)[:, :columns])
        xdot = rng.normal(size=6)
        got, ref = r._fast(jac, xdot), r._solve_single(jac, xdot)
        batch = r.solve(jac[None], xdot)
        for sol in (got, ref):
            assert sol.qdot.shape == (columns,) and sol.sigma.shape == (6,)
            assert np.all(sol.sigma[columns:] == 0.0) and np.all(sol.sigma[:columns] > 0.0)
        assert np.all(batch.sigma[0, columns:] == 0.0)
        # pinv, and cdls (which damps one of the 6 − n zeros only), are undamped on J's own small σ
        kappa = ref.sigma[0] / ref.sigma[columns - 1]
        compare(r, jac, xdot, conditioned=method not in ("pinv", "cdls") or kappa < 100)
        np.testing.assert_allclose(batch.qdot[0], ref.qdot, rtol=0, atol=1e-9 * np.max(np.abs(ref.qdot)))


@NATIVE
def test_eigen_solver_against_lapack(rng):
    for rank in range(7):
        for _ in range(50):
            a = rng.normal(size=(6, rank)) * 10.0 ** rng.uniform(-3, 3, size=rank)
            g = a @ a.T
            w, v, sweeps = compiled.fast.eigh6(g)
            norm = np.linalg.norm(g, 2) if rank else 1.0
            assert 0 <= sweeps <= 12
            assert np.all(np.diff(w) <= 0.0)
            np.testing.assert_allclose(w, np.linalg.eigvalsh(g)[::-1], rtol=0, atol=1e-14 * norm)
            np.testing.assert_allclose(g @ v, v * w, rtol=0, atol=1e-14 * norm)
            np.testing.assert_allclose(v.T @ v, np.eye(6), rtol=0, atol=1e-14)


def spectra(rng: np.random.Generator) -> list[np.ndarray]:
    """Eigenvalues to build test matrices from: graded down to 1e-14, clustered, repeated, rank-deficient."""
    out = [
        10.0 ** -np.sort(rng.uniform(0.0, 14.0, size=6)),  # graded
        1.0 + np.array([0.0, 1e-15, -1e-15, 1e-10, 3e-10, -2e-10]),  # one tight cluster
        np.array([2.0, 2.0, 2.0, 1e-6, 1e-6 * (1.0 + 1e-9), 0.0]),  # repeated, a small close pair, a zero
        np.array([1.0, 1.0, 1.0, 1.0, 1.0, 1.0]),
    ]
    for rank in range(6):  # exact zeros
        values = np.zeros(6)
        values[:rank] = 10.0 ** rng.uniform(-8.0, 0.0, size=rank)
        out.append(values)
    return out


@NATIVE
def test_eigen_solver_on_graded_clustered_and_rank_deficient_spectra(rng):
    for _ in range(40):
        q, _ = np.linalg.qr(rng.normal(size=(6, 6)))
        for values in spectra(rng):
            g = (q * (values * 10.0 ** rng.uniform(-6.0, 6.0))) @ q.T
            g = 0.5 * (g + g.T)
            w, v, sweeps = compiled.fast.eigh6(g)
            norm = np.linalg.norm(g, 2) if values[0] else 1.0
            assert 0 <= sweeps <= 12
            assert np.all(np.isfinite(w)) and np.all(np.isfinite(v)) and np.all(np.diff(w) <= 0.0)
            np.testing.assert_allclose(w, np.linalg.eigvalsh(g)[::-1], rtol=0, atol=1e-13 * norm)
            np.testing.assert_allclose((v * w) @ v.T, g, rtol=0, atol=1e-13 * norm)
            np.testing.assert_allclose(v.T @ v, np.eye(6), rtol=0, atol=1e-13)


def jacobi_longdouble(g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cyclic Jacobi in long double (eps 1e-19 on x86-64): a reference as accurate on a graded matrix as Jacobi is."""
    a, v = g.astype(np.longdouble), np.eye(6, dtype=np.longdouble)
    tiny = np.finfo(np.longdouble).eps * 1e-3
    for _ in range(30):
        rotated = False
        for p in range(5):
            for q in range(p + 1, 6):
                if abs(a[p, q]) <= tiny * np.sqrt(abs(a[p, p] * a[q, q])):
                    continue
                rotated = True
                theta = (a[q, q] - a[p, p]) / (2 * a[p, q])
                t = (1 if theta >= 0 else -1) / (abs(theta) + np.sqrt(1 + theta * theta))
                c = 1 / np.sqrt(1 + t * t)
                s = t * c
                a[[p, q]] = c * a[p] - s * a[q], s * a[p] + c * a[q]
                a[:, [p, q]] = np.stack([c * a[:, p] - s * a[:, q], s * a[:, p] + c * a[:, q]], axis=1)
                v[:, [p, q]] = np.stack([c * v[:, p] - s * v[:, q], s * v[:, p] + c * v[:, q]], axis=1)
                a[p, q] = a[q, p] = 0
        if not rotated:
            break
    order = np.argsort(np.diag(a))[::-1]
    return np.diag(a)[order], v[:, order]


@NATIVE
@pytest.mark.parametrize("grading", [4.0, 10.0])
def test_eigen_solver_is_as_accurate_as_jacobi_on_graded_matrices(grading, rng):
    """G = D·C·D (C a unit-diagonal matrix of κ ≤ 30, D from 1 down to 10^-grading): J·Jᵀ with rows in different
    units. Jacobi gets every eigenvalue to a few eps relative and the vectors to a few eps; Householder + QL alone
    is off by 1e-8 relative on the small ones, and the damped solves by up to ~3e-12 against an SVD of J. (A Jacobi
    that skips rotations smaller than eps·gap was up to 1.5e-12 off at 1e-10, 3e-6 at 1e-14.)"""
    for trial in range(200):
        q, _ = np.linalg.qr(rng.normal(size=(6, 6)))
        values = rng.uniform(0.1, 3.0, size=6)
        if trial % 2:
            values[-1] = values[-2] * (1.0 + 1e-3 * rng.uniform())  # a close pair
        c = (q * values) @ q.T
        c /= np.sqrt(np.outer(np.diag(c), np.diag(c)))
        d = 10.0 ** -rng.uniform(0.0, grading, size=6)
        g = d[:, None] * c * d[None, :]
        g = 0.5 * (g + g.T)
        w_ref, v_ref = jacobi_longdouble(g)
        w, v, _ = compiled.fast.eigh6(g)
        assert np.max(np.abs(w - w_ref) / w_ref) <= 1e-14
        sign = np.sign(np.sum(v * v_ref.astype(float), axis=0))
        assert np.max(np.abs(v - v_ref * sign)) <= 1e-13


@NATIVE
@pytest.mark.parametrize("coupling", [1e-150, 1e-154, 1e-156, 1e-158, 1e-160, 1e-162, 1e-165])
def test_eigen_solver_with_off_diagonal_entries_near_the_bottom_of_the_float_range(coupling, rng):
    """diag(1..6) coupled by entries whose squares are subnormal: the Householder step drops a column below
    DBL_MIN in norm² instead of building a reflector from digits it lacks (which gave eigenvalues 2e-2 off and
    V non-orthogonal by 1e-2 at 1e-160, with success reported); and the same through a damped solve."""
    g = np.diag(np.arange(1.0, 7.0)) + coupling * (np.ones((6, 6)) - np.eye(6))
    w, v, sweeps = compiled.fast.eigh6(g)
    assert sweeps >= 0
    np.testing.assert_allclose(w, np.arange(6.0, 0.0, -1.0), rtol=0, atol=1e-14)
    np.testing.assert_allclose(v.T @ v, np.eye(6), rtol=0, atol=1e-14)
    np.testing.assert_allclose((v * w) @ v.T, g, rtol=0, atol=1e-14)
    jac = np.zeros((6, 7))
    jac[:, :6] = np.diag(np.linspace(1.0, 0.5, 6))
    jac[0, 1:4] = coupling
    compare(Resolver("dls", lambda_max=0.01), jac, rng.normal(size=6))


@NATIVE
@pytest.mark.parametrize("factor", [1e-100, 1e-20, 1e20, 1e28])
def test_far_scales_are_solved_alike(factor, rng):
    """J scaled far from 1 (still ‖J‖² ≤ 1e60): the power-of-two scaling keeps the eigen-solver inside the float range."""
    robot = load_robot("iiwa14")
    jac = robot.jacobian(random_configurations(robot, rng, 1)[0]) * factor
    lambda_max, epsilon = min(LAMBDA_MAX * factor, 1e6), float(np.clip(EPSILON * factor, 1e-12, 1e6))  # their domains
    for method in ("dls", "gdls", "mdls", "cdls"):
        compare(Resolver(method, lambda_max=lambda_max, epsilon=epsilon), jac, rng.normal(size=6) * min(factor, 1e20))


@NATIVE
def test_inputs_the_compiled_solver_hands_back(rng):
    robot = load_robot("amtec")
    jac = robot.jacobian(robot.near_singular + 0.05)
    x = np.full(6, 0.1)
    r = Resolver("gdls")
    solver = r._fast
    expected = r.solve(jac, x)
    assert solver(jac, x) is not None
    # layouts C reads directly, and inputs converted first: all give the compiled answer exactly
    same = {
        "F-ordered": (np.asfortranarray(jac), x),
        "strided view": (np.repeat(jac, 2, axis=1)[:, ::2], x[::-1][::-1]),
        "list": (jac.tolist(), x.tolist()),
        "big-endian": (jac.astype(">f8"), x.astype(">f8")),
        "read-only": (np.array(jac), x),
    }
    same["read-only"][0].setflags(write=False)
    for label, (j, xx) in same.items():
        got = r.solve(j, xx)
        assert np.array_equal(got.qdot, expected.qdot) and np.array_equal(got.sigma, expected.sigma), label
    # float32 and ints are converted to float64, then solved in C: the same as solving the converted arrays
    j32 = jac.astype(np.float32)
    assert solver(j32, x) is None
    assert np.array_equal(r.solve(j32, x).qdot, r.solve(j32.astype(float), x).qdot)
    ints = np.round(jac * 10).astype(int)
    assert np.array_equal(r.solve(ints, x).qdot, solver(ints.astype(float), x).qdot)
    # refused: the numpy path raises its usual error
    nan = jac.copy()
    nan[2, 3] = np.nan
    big = np.where(np.arange(42).reshape(6, 7) == 3, 1e31, jac)  # ‖J‖² = 1e62 > 1e60
    refused = {
        "NaN in J": (nan, x),
        "inf in Ẋ": (jac, np.array([np.inf, 0, 0, 0, 0, 0])),
        "1e200 in J": (np.where(np.arange(42).reshape(6, 7) == 3, 1e200, jac), x),
        "‖J‖² > 1e60": (big, x),
        "(5, 7) J": (jac[:5].copy(), x),
        "(6, 0) J": (np.zeros((6, 0)), x),
        "Ẋ (1, 6)": (jac, x[None]),
        "Ẋ (5,)": (jac, x[:5].copy()),
    }
    for label, (j, xx) in refused.items():
        assert solver(j, xx) is None, label
        with pytest.raises(InvalidInputError):
            r.solve(j, xx)
    # handed back and solved by numpy: more than 64 joints, a batch
    wide = np.tile(jac, 10)[:, :65].copy()
    assert solver(wide, x) is None
    sol = r.solve(wide, x)
    assert sol.qdot.shape == (65,)
    np.testing.assert_allclose(sol.qdot, r._solve_single(wide, x).qdot, rtol=0, atol=0)
    batch = np.stack([jac, jac])
    assert solver(batch, x) is None and r.solve(batch, x).qdot.shape == (2, 7)
    with pytest.raises(TypeError):
        solver(jac)
    with pytest.raises(TypeError):
        solver(jac, x, x)
    with pytest.raises(TypeError):
        solver(jacobian=jac, xdot=x)


@NATIVE
def test_zero_jacobian_gives_zero_qdot_alike():
    for method in ("pinv", "dls", "cdls", "mdls", "gdls", "nakamura"):
        r = Resolver(method)
        got, ref = r._fast(np.zeros((6, 7)), np.ones(6)), r._solve_single(np.zeros((6, 7)), np.ones(6))
        assert np.array_equal(got.qdot, np.zeros(7)) and np.array_equal(ref.qdot, np.zeros(7))
        assert np.array_equal(got.sigma, ref.sigma) and np.array_equal(got.cartesian_error, np.ones(6))
        np.testing.assert_allclose(got.damping, ref.damping, rtol=1e-15, atol=0)


# ----------------------------------------------------------------------------- the one-shot solve()


def test_one_shot_solve_equals_a_prebuilt_resolver(rng):
    robot = load_robot("panda")
    for method in METHODS:
        for q in random_configurations(robot, rng, 3):
            jac, x = robot.jacobian(q), rng.normal(size=6)
            for params in ({}, {"lambda_max": 0.2, "epsilon": 0.1, "cdls_scope": "all"}, {"rcond": 1e-3, "gamma_max": 0.3}):
                prebuilt = Resolver(method, **params).solve(jac, x)
                for _ in range(2):  # the second call is the cached resolver's
                    once = solve(jac, x, method=method, **params)
                    for field in ("qdot", "sigma", "damping", "cartesian_error"):
                        assert np.array_equal(getattr(once, field), getattr(prebuilt, field)), (method, params, field)


def test_the_cache_never_answers_for_other_parameters():
    jac = load_robot("irb2000").jacobian(np.array([0.1, 0.3, -1.0, 0.2, 0.01, 0.3]))
    x = np.ones(6)
    resolver._cached_resolver.cache_clear()
    # ±0.0: equal and hashing alike, yet another parameter — the sign of zero shows in the damping
    for zero in (0.0, -0.0, 0.0, -0.0):
        sol = solve(jac, x, method="dls", lambda_max=zero)
        assert np.array_equal(np.signbit(sol.damping), np.full(6, np.signbit(zero)))
        ref = Resolver("dls", lambda_max=zero).solve(jac, x)
        assert np.array_equal(np.signbit(ref.damping), np.signbit(sol.damping))
    assert solve(jac, x, method="pinv", rcond=-0.0).qdot.shape == (6,)
    # ints, floats, numpy scalars and bools are separate keys (each builds λ = 1.0, as Resolver does)
    seen = {}
    for value in (1, 1.0, np.float64(1.0), True, 1, 1.0, True):
        sol = solve(jac, x, method="dls", lambda_max=value)
        assert np.array_equal(sol.qdot, Resolver("dls", lambda_max=value).solve(jac, x).qdot)
        cached = resolver._cached_resolver("dls", value, *(resolver.DEFAULTS[k] for k in REST))
        assert cached.lambda_max == 1.0 and type(cached.lambda_max) is float
        assert seen.setdefault(type(value), cached) is cached  # one entry per type, never another type's
    assert len({id(r) for r in seen.values()}) == 4
    assert resolver._cached_resolver.cache_info().currsize == 4  # no zero was cached
    # a NaN is refused every time (nothing that raised is cached)
    nan = float("nan")
    for _ in range(2):
        with pytest.raises(InvalidParameterError):
            solve(jac, x, method="gdls", epsilon=nan)
    # different values are different resolvers; the same ones the same
    a = resolver._cached_resolver("gdls", 0.1, 0.05, 0.034, 0.7, 1e-6, "smallest")
    b = resolver._cached_resolver("gdls", 0.1, 0.05000000000000001, 0.034, 0.7, 1e-6, "smallest")
    assert a is not b and a is resolver._cached_resolver("gdls", 0.1, 0.05, 0.034, 0.7, 1e-6, "smallest")
    assert a.epsilon == 0.05 and b.epsilon == 0.05000000000000001


def test_one_shot_solve_takes_array_parameters_uncached(rng):
    robot = load_robot("amtec")
    jac = robot.jacobian(random_configurations(robot, rng, 3))
    lam = np.array([0.05, 0.1, 0.2])
    before = resolver._cached_resolver.cache_info().currsize
    sol = solve(jac, np.ones(6), method="gdls", lambda_max=lam)
    assert resolver._cached_resolver.cache_info().currsize == before
    for i in range(3):
        alone = solve(jac[i], np.ones(6), method="gdls", lambda_max=float(lam[i]))
        np.testing.assert_allclose(sol.qdot[i], alone.qdot, rtol=0, atol=1e-10 * np.max(np.abs(alone.qdot)))
    with pytest.raises(InvalidInputError):
        solve(jac[0], np.ones(6), lambda_max=lam)
    with pytest.raises(InvalidParameterError):
        solve(jac, np.ones(6), lambda_max=np.array([0.1, -0.1, 0.2]))
    with pytest.raises(TypeError):
        solve(jac[0], np.ones(6), lambda_maxx=0.1)


def test_resolver_parameters_are_read_only():
    r = Resolver("gdls")
    for name in ("method", "lambda_max", "epsilon", "manipulability_threshold", "gamma_max", "rcond", "cdls_scope"):
        with pytest.raises(AttributeError):
            setattr(r, name, getattr(r, name))


def test_a_build_of_another_interface_is_not_used():
    """A stale extension (an older .so a failed rebuild left in place) is refused at import, as if absent, with
    the reason: it would lack functions the package calls (an AttributeError at the first cycle)."""
    import types

    from gdls_ik import compiled

    stale = types.ModuleType("gdls_ik._fast")
    for api in (None, compiled.API - 1, compiled.API + 1):
        if api is not None:
            stale.API = api  # type: ignore[attr-defined]
        module, reason = compiled.usable(stale)
        assert module is None and "stale" in reason and "make native" in reason
    if compiled.fast is not None:
        assert compiled.usable(compiled.fast) == (compiled.fast, "")
