"""The kernel (gdls_ik.native: FK + J, the damping laws, the damped solve) against textbook oracles (test/oracles.py).

FK, J and the joint frames are compared with Pinocchio; the solve with the methods' formulas in SVD form, within
the bound of ``oracles.solve_tolerance`` — stated by conditioning (σ_1, the smallest kept σ_i² + λ_i², λ_max/ε,
and for cdls ``smallest`` the gap σ_5² − σ_6²), never bit for bit.
"""

from __future__ import annotations

import pickle

import numpy as np
import oracles
import pytest
from conftest import random_configurations

from gdls_ik import InvalidInputError, InvalidParameterError, Resolver, builtin_robots, load_robot, native, solve
from gdls_ik.kinematics.chain import SerialChain
from gdls_ik.resolvers import resolver
from gdls_ik.resolvers.methods import METHODS

LAWS = [
    ("pinv", {}),
    ("dls", {}),
    ("dls", {"lambda_max": 0.01}),
    ("gdls", {}),
    ("gdls", {"lambda_max": 0.2, "epsilon": 0.3}),
    ("mdls", {}),
    ("nakamura", {}),
    *[("cdls", {"cdls_scope": s}) for s in resolver.CDLS_SCOPES],
]
LAW_IDS = [m + "".join(f"-{v}" for v in p.values()) for m, p in LAWS]


def jacobian_with(sigma, n, rng):
    """A random 6×n J with the given singular values (rotations from QR of Gaussians)."""
    u, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    v, _ = np.linalg.qr(rng.normal(size=(n, n)))
    s = np.zeros((6, n))
    k = min(6, n)
    s[np.arange(k), np.arange(k)] = sigma[:k]
    return u @ s @ v.T


def spectra(rng, count=40):
    """σ from well conditioned to κ = 1e8, some with a cluster at the bottom (σ_5 ≈ σ_6)."""
    for i in range(count):
        kappa = 10.0 ** rng.uniform(0, 8)
        sigma = np.sort(np.exp(rng.uniform(np.log(1.0 / kappa), 0, 6)))[::-1]
        sigma[0], sigma[-1] = 1.0, 1.0 / kappa
        if i % 4 == 0:
            sigma[-2] = sigma[-1] * (1 + 10.0 ** rng.uniform(-8, -1))
        yield sigma * 10.0 ** rng.uniform(-1, 1)


# ----------------------------------------------------------------------------- kinematics against Pinocchio


def _chains():
    for name in builtin_robots():
        yield name, load_robot(name).chain
    rng = np.random.default_rng(7)
    n = 7
    axes = rng.normal(size=(n, 3))
    placements = np.tile(np.eye(4), (n, 1, 1))
    for k in range(n):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        placements[k, :3, :3] = q * np.sign(np.linalg.det(q))
        placements[k, :3, 3] = rng.normal(scale=0.3, size=3)
    tool = np.eye(4)
    tool[:3, 3] = [0.05, -0.02, 0.1]
    yield "unaligned-prismatic", SerialChain(placements, axes, np.array([1, 0, 1, 1, 0, 1, 1], dtype=bool), tool)


@pytest.mark.parametrize(("label", "chain"), list(_chains()), ids=[label for label, _ in _chains()])
def test_forward_jacobian_and_joint_frames_equal_pinocchio(label, chain, rng):
    """One configuration and a batch: pose, J and every joint frame within 1e-12 of Pinocchio's (metre-sized
    chains: a handful of roundings of unit-sized numbers per joint)."""
    qs = rng.uniform(-np.pi, np.pi, size=(20, chain.dof))
    poses, jacs = chain.forward_and_jacobian(qs)
    for i, q in enumerate(qs):
        ref_pose, ref_jac, ref_frames = oracles.pinocchio_forward_and_jacobian(chain, q)
        pose, jac = chain.forward_and_jacobian(q)
        np.testing.assert_allclose(pose, ref_pose, rtol=0, atol=1e-12)
        np.testing.assert_allclose(jac, ref_jac, rtol=0, atol=1e-12)
        np.testing.assert_allclose(poses[i], pose, rtol=0, atol=1e-15)
        np.testing.assert_allclose(jacs[i], jac, rtol=0, atol=1e-15)
        for k in range(chain.dof):
            np.testing.assert_allclose(chain.joint_frame(q, k), ref_frames[k], rtol=0, atol=1e-12)
    frames = chain.joint_frame(qs, chain.dof - 1)
    assert frames.shape == (20, 4, 4)
    np.testing.assert_allclose(frames[3], chain.joint_frame(qs[3], chain.dof - 1), rtol=0, atol=1e-15)


def test_kinematics_refuse_bad_configurations_and_convert_the_rest(rng):
    robot = load_robot("panda")
    q = rng.uniform(-1, 1, robot.dof)
    jac = robot.forward_and_jacobian(q)[1]
    for same in (q.tolist(), np.asfortranarray(np.stack([q, q]))[0]):
        np.testing.assert_array_equal(robot.forward_and_jacobian(same)[1], jac)
    raw = np.concatenate([np.zeros(1, np.uint8), q.view(np.uint8)]).tobytes()
    misaligned = np.frombuffer(raw, np.float64, robot.dof, 1)
    assert not misaligned.flags.aligned
    np.testing.assert_array_equal(robot.forward_and_jacobian(misaligned)[1], jac)
    strided = np.stack([q, q], axis=1)[:, 0]  # a non-contiguous view
    np.testing.assert_array_equal(robot.forward_and_jacobian(strided)[1], jac)
    for bad in (np.full(robot.dof, np.nan), np.r_[q[:-1], np.inf], q[:-1], np.zeros((2, 3, robot.dof)), "abc"):
        with pytest.raises(InvalidInputError):
            robot.forward_and_jacobian(bad)
    with pytest.raises(InvalidInputError):
        robot.chain.joint_frame(q, robot.dof)


# ----------------------------------------------------------------------------- the solve against eq. 7–9 in SVD form


@pytest.mark.parametrize(("method", "params"), LAWS, ids=LAW_IDS)
@pytest.mark.parametrize("n", [6, 7, 9])
def test_damped_solve_equals_the_textbook_formula_within_its_conditioning(method, params, n, rng):
    """q̇ within oracles.solve_tolerance (by σ_1, d_min, λ_max/ε, cdls-smallest's gap), σ within
    64·ε_mach·σ_1²/σ_i, λ through the law at those σ, and J q̇ + ė_x = Ẋ (eq. 8) to 64·ε_mach·(‖Ẋ‖ + σ_1‖q̇‖)."""
    r = Resolver(method, **params)
    worst = 0.0
    checked = informative = 0  # informative: a bound below ‖q̇‖/2, which q̇ = 0 would break
    for sigma in spectra(rng):
        jac = jacobian_with(sigma, n, rng)
        xdot = rng.normal(size=6)
        if method == "pinv" and sigma[0] / sigma[-1] > 1e3:
            continue  # q̇ ∝ 1/σ_min: the Gram path's κ⁴ against the SVD's κ² (module docstring of oracles)
        if method == "nakamura" and sigma[0] / sigma[-1] > 1e2:
            continue
        ref_q, ref_s, _, _ = oracles.solve(method, jac, xdot, params)
        if method == "cdls" and params["cdls_scope"] == "singular" and np.any(np.abs(ref_s - 0.037) < 1e-6):
            continue  # λ jumps at σ_i = ε
        sol = r.solve(jac, xdot)
        tol = oracles.solve_tolerance(method, jac, xdot, params)
        error = np.linalg.norm(sol.qdot - ref_q)
        worst = max(worst, error / tol)
        assert error <= tol, (sigma, error, tol)
        checked += 1
        informative += tol < 0.5 * np.linalg.norm(ref_q)
        assert np.all(np.abs(sol.sigma - ref_s) <= 64 * oracles.EPS * ref_s[0] ** 2 / np.maximum(ref_s, 1e-300) + 1e-300)
        np.testing.assert_allclose(sol.damping, oracles.damping(method, sol.sigma, params), rtol=1e-14, atol=1e-300)
        residual = np.linalg.norm(jac @ sol.qdot + sol.cartesian_error - xdot)
        assert residual <= 64 * oracles.EPS * (np.linalg.norm(xdot) + ref_s[0] * np.linalg.norm(sol.qdot))
    assert worst > 0.0
    # cdls `smallest` near σ_5 ≈ σ_6 has no defined U_6, and its bound says so (≥ ‖q̇‖ in ~a third of these
    # spectra): the rest must still be cases the bound could fail
    assert informative >= 0.5 * checked, (informative, checked)


@pytest.mark.parametrize(("method", "params"), LAWS, ids=LAW_IDS)
def test_robot_jacobians_near_their_singularities(method, params, robot, rng):
    """The same bound on the robots' own Jacobians, at random configurations and close to the model's
    near-singular one (κ up to ~1e6)."""
    qs = random_configurations(robot, rng, 8)
    if robot.near_singular is not None:
        qs = np.vstack([qs, robot.near_singular + rng.normal(scale=1e-4, size=(8, robot.dof))])
    r = Resolver(method, **params)
    jacs = robot.jacobian(qs)
    xdots = rng.normal(size=(len(qs), 6))
    batch = r.solve(jacs, xdots)
    for jac, xdot, q_batch in zip(jacs, xdots, batch.qdot, strict=True):
        sigma = oracles.svd(jac)[0]
        if method in ("pinv", "nakamura") and sigma[0] / max(sigma[-1], 1e-300) > (1e3 if method == "pinv" else 1e2):
            continue
        ref_q = oracles.solve(method, jac, xdot, params)[0]
        tol = oracles.solve_tolerance(method, jac, xdot, params)
        assert np.linalg.norm(r.solve(jac, xdot).qdot - ref_q) <= tol
        assert np.linalg.norm(q_batch - ref_q) <= tol


@pytest.mark.parametrize("method", ["pinv", "dls", "cdls", "mdls", "gdls", "nakamura"])
@pytest.mark.parametrize("columns", [1, 3, 5])
def test_short_jacobians_pad_sigma_with_exact_zeros(method, columns, rng):
    jac = rng.normal(size=(6, columns))
    for sol in (Resolver(method).solve(jac, np.ones(6)), Resolver(method).solve(jac[None], np.ones((1, 6)))):
        sigma = np.atleast_2d(sol.sigma)[0]
        assert np.all(sigma[columns:] == 0.0) and np.all(sigma[:columns] > 0.0)
        ref = oracles.solve(method, jac, np.ones(6), {})[0]
        np.testing.assert_allclose(np.atleast_2d(sol.qdot)[0], ref, rtol=0, atol=1e-10 * (1 + np.abs(ref).max()))


def test_exact_singularity_drops_the_lost_direction():
    """A J with a zero row (rank 5): pinv drops that direction (q̇ finite, ė_x holds Ẋ's component along it)."""
    jac = np.random.default_rng(3).normal(size=(6, 7))
    jac[2] = 0.0
    xdot = np.ones(6)
    sol = Resolver("pinv").solve(jac, xdot)
    assert np.all(np.isfinite(sol.qdot))
    assert abs(sol.cartesian_error[2] - 1.0) < 1e-12
    np.testing.assert_allclose(jac @ sol.qdot + sol.cartesian_error, xdot, rtol=0, atol=1e-12)


@pytest.mark.parametrize(("method", "params"), LAWS, ids=LAW_IDS)
def test_per_row_parameters_are_each_rows_own(method, params, rng):
    """A batch with λ_max, ε, w_0 one per row (the GA's population) gives each row what its own scalar resolver
    gives (one implementation: the same kernel law; compared within 1e-13 relative)."""
    robot = load_robot("ur5e")
    jacs = robot.jacobian(random_configurations(robot, rng, 16))
    xdot = rng.normal(size=(16, 6))
    values = {
        "lambda_max": rng.uniform(0.01, 0.3, 16),
        "epsilon": rng.uniform(0.01, 0.3, 16),
        "manipulability_threshold": rng.uniform(0.01, 0.1, 16),
    }
    read = {k: v for k, v in values.items() if k in METHODS[method].parameters}
    scope = {"cdls_scope": params["cdls_scope"]} if "cdls_scope" in params else {}
    batch = Resolver(method, **read, **scope).solve(jacs, xdot)
    for i in range(16):
        alone = Resolver(method, **{k: float(v[i]) for k, v in read.items()}, **scope).solve(jacs[i], xdot[i])
        np.testing.assert_allclose(batch.qdot[i], alone.qdot, rtol=0, atol=1e-13 * (1 + np.abs(alone.qdot).max()))
        np.testing.assert_allclose(batch.damping[i], alone.damping, rtol=1e-13, atol=0)


@pytest.mark.parametrize(("method", "params"), LAWS, ids=LAW_IDS)
def test_the_exposed_damping_law_is_the_papers(method, params, rng):
    """Resolver.damping (the kernel's law) against the oracle's law, one set and per-row sets."""
    sigma = np.sort(np.abs(rng.normal(scale=0.1, size=(50, 6))), axis=1)[:, ::-1]
    r = Resolver(method, **params)
    lam = r.damping(sigma)
    for s, got in zip(sigma, lam, strict=True):
        np.testing.assert_allclose(got, oracles.damping(method, s, params), rtol=1e-14, atol=1e-300)
    lm = rng.uniform(0.01, 0.2, 50)
    rows = Resolver(method, **{**params, "lambda_max": lm} if method != "pinv" else params).damping(sigma)
    for i in (0, 17, 49):
        own = {**params, "lambda_max": lm[i]} if method != "pinv" else params
        np.testing.assert_allclose(rows[i], oracles.damping(method, sigma[i], own), rtol=1e-14, atol=1e-300)


def test_inputs_in_any_layout_give_the_same_answer(rng):
    """Lists, float32-exact values, Fortran order, strided and misaligned views are converted; the answer is
    the contiguous float64 one. NaN, inf, wrong shapes and ‖J‖² + ‖Ẋ‖² > 1e60 are refused."""
    jac = load_robot("panda").jacobian(np.full(7, 0.4))
    xdot = rng.normal(size=6)
    ref = Resolver("gdls").solve(jac, xdot).qdot
    raw = np.concatenate([np.zeros(1, np.uint8), jac.view(np.uint8).ravel()]).tobytes()
    misaligned = np.frombuffer(raw, np.float64, jac.size, 1).reshape(6, 7)
    assert not misaligned.flags.aligned
    strided = np.repeat(jac, 2, axis=1)[:, ::2]
    for variant in (jac.tolist(), np.asfortranarray(jac), strided, misaligned):
        np.testing.assert_array_equal(Resolver("gdls").solve(variant, xdot).qdot, ref)
    batch = np.stack([jac, jac])
    for variant in (np.asfortranarray(batch), np.repeat(batch, 2, axis=0)[::2]):
        got = Resolver("gdls").solve(variant, xdot).qdot  # a batch row: Eigen's loops may round it otherwise
        np.testing.assert_allclose(got[1], ref, rtol=0, atol=1e-14 * np.abs(ref).max())
    for bad_j, bad_x in (
        (jac * np.nan, xdot),
        (jac, np.r_[xdot[:5], np.inf]),
        (jac * 1e31, xdot),
        (jac[:5], xdot),
        (jac, xdot[:5]),
    ):
        with pytest.raises(InvalidInputError):
            Resolver("gdls").solve(bad_j, bad_x)
    with pytest.raises(InvalidInputError):
        Resolver("gdls").solve(np.stack([jac, jac * np.nan]), xdot)
    with pytest.raises(InvalidInputError):
        native.solve_batch(batch, np.stack([xdot, xdot]), 4, np.ones(3), 0.1, 0.1, 1e-6, 0)


def test_zero_jacobian_gives_zero_qdot():
    for method in ("pinv", "dls", "gdls", "cdls", "mdls", "nakamura", "sdls", "servo", "gdls_adaptive"):
        sol = Resolver(method).solve(np.zeros((6, 7)), np.ones(6))
        assert np.all(sol.qdot == 0.0), method
        np.testing.assert_array_equal(sol.cartesian_error, np.ones(6))


@pytest.mark.parametrize("scale", [1e-160, 1e-155, 1e-150])
def test_a_tiny_admissible_jacobian_gives_a_finite_answer(scale, rng):
    """An undamped solve on J·1e-160 once returned NaN: σ² is subnormal and UᵢᵀẊ/σ² overflowed. Every admissible
    input gives finite q̇ and ė_x; a direction whose quotient overflows is dropped as lost."""
    jac = rng.normal(size=(6, 7)) * scale
    for method in ("pinv", "dls", "gdls", "cdls", "mdls", "nakamura"):
        sol = Resolver(method).solve(jac, np.ones(6))
        assert np.all(np.isfinite(sol.qdot)) and np.all(np.isfinite(sol.cartesian_error)), method
        batch = Resolver(method).solve(jac[None], np.ones((1, 6)))
        assert np.all(np.isfinite(batch.qdot)), method


def test_robots_and_resolvers_pickle():
    robot = load_robot("irb2000")
    again = pickle.loads(pickle.dumps(robot))
    q = np.full(6, 0.2)
    np.testing.assert_array_equal(again.jacobian(q), robot.jacobian(q))
    r = pickle.loads(pickle.dumps(Resolver("gdls", lambda_max=0.1)))
    np.testing.assert_array_equal(
        r.solve(robot.jacobian(q), np.ones(6)).qdot, Resolver("gdls", lambda_max=0.1).solve(robot.jacobian(q), np.ones(6)).qdot
    )


# ----------------------------------------------------------------------------- the one-shot solve()


def test_one_shot_solve_equals_a_prebuilt_resolver(rng):
    robot = load_robot("panda")
    for method in METHODS:
        for q in random_configurations(robot, rng, 3):
            jac, x = robot.jacobian(q), rng.normal(size=6)
            for values in ({}, {"lambda_max": 0.2, "epsilon": 0.1, "cdls_scope": "all"}, {"rcond": 1e-3, "gamma_max": 0.3}):
                params = {k: v for k, v in values.items() if k in (*METHODS[method].parameters, "rcond")}
                prebuilt = Resolver(method, **params).solve(jac, x)
                for _ in range(2):  # the second call is the cached resolver's
                    once = solve(jac, x, method=method, **params)
                    for field in ("qdot", "sigma", "damping", "cartesian_error"):
                        assert np.array_equal(getattr(once, field), getattr(prebuilt, field)), (method, params, field)


def test_the_cache_never_answers_for_other_parameters():
    jac = load_robot("irb2000").jacobian(np.array([0.1, 0.3, -1.0, 0.2, 0.01, 0.3]))
    x = np.ones(6)
    resolver._RESOLVERS.clear()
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
        cached = resolver._RESOLVERS[("dls", (("lambda_max", value),), (type(value),))]
        assert cached.lambda_max == 1.0 and type(cached.lambda_max) is float
        assert seen.setdefault(type(value), cached) is cached  # one entry per type, never another type's
    assert len({id(r) for r in seen.values()}) == 4
    assert len(resolver._RESOLVERS) == 4  # no zero was cached
    # a NaN is refused every time (nothing that raised is cached)
    nan = float("nan")
    for _ in range(2):
        with pytest.raises(InvalidParameterError):
            solve(jac, x, method="gdls", epsilon=nan)
    # different values are different resolvers; the same ones the same
    jac_x = (jac, x)
    solve(*jac_x, method="gdls", lambda_max=0.1, epsilon=0.05)
    solve(*jac_x, method="gdls", lambda_max=0.1, epsilon=0.05000000000000001)
    a = resolver._RESOLVERS[("gdls", (("lambda_max", 0.1), ("epsilon", 0.05)), (float, float))]
    b = resolver._RESOLVERS[("gdls", (("lambda_max", 0.1), ("epsilon", 0.05000000000000001)), (float, float))]
    solve(*jac_x, method="gdls", lambda_max=0.1, epsilon=0.05)
    assert a is not b and a is resolver._RESOLVERS[("gdls", (("lambda_max", 0.1), ("epsilon", 0.05)), (float, float))]
    assert a.epsilon == 0.05 and b.epsilon == 0.05000000000000001


def test_one_shot_solve_takes_array_parameters_uncached(rng):
    robot = load_robot("amtec")
    jac = robot.jacobian(random_configurations(robot, rng, 3))
    lam = np.array([0.05, 0.1, 0.2])
    before = len(resolver._RESOLVERS)
    sol = solve(jac, np.ones(6), method="gdls", lambda_max=lam)
    assert len(resolver._RESOLVERS) == before
    for i in range(3):
        alone = solve(jac[i], np.ones(6), method="gdls", lambda_max=float(lam[i]))
        np.testing.assert_allclose(sol.qdot[i], alone.qdot, rtol=0, atol=1e-10 * np.max(np.abs(alone.qdot)))
    with pytest.raises(InvalidInputError):
        solve(jac[0], np.ones(6), lambda_max=lam)
    with pytest.raises(InvalidParameterError):
        solve(jac, np.ones(6), lambda_max=np.array([0.1, -0.1, 0.2]))
    with pytest.raises(InvalidParameterError, match="gdls does not take lambda_maxx: it takes lambda_max, epsilon"):
        solve(jac[0], np.ones(6), lambda_maxx=0.1)


def test_resolver_parameters_are_read_only():
    for method in METHODS:
        r = Resolver(method)
        for name in ("method", "rcond", *METHODS[method].parameters):
            with pytest.raises(AttributeError):
                setattr(r, name, getattr(r, name))
