"""MoveIt Servo's singularity rule (method ``servo``) against its documented thresholds, and the
speed-adaptive G-DLS law (``gdls_adaptive``) against its guarantee ‖q̇*‖ ≤ Δ on random twists and Jacobians."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from gdls_ik import Resolver, load_robot
from gdls_ik.control.config import IkConfig
from gdls_ik.control.controller import IkController
from gdls_ik.control.status import StatusCode, unpack_status
from gdls_ik.exceptions import InvalidParameterError
from gdls_ik.resolvers.methods import METHODS, gdls_adaptive, servo
from gdls_ik.resolvers.methods.method import RuleInput
from gdls_ik.resolvers.operator import OperatorCache

JAZZY = {
    "lower_singularity_threshold": 17.0,
    "hard_stop_singularity_threshold": 30.0,
    "leaving_singularity_threshold_multiplier": 2.0,
}
ROBOTS = ("irb2000", "amtec", "ur5e", "panda", "iiwa14")


# -- Servo's rule ---------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kappa", "towards", "away"),
    [
        (10.0, 1.0, 1.0),
        (17.0, 1.0, 1.0),  # at the lower threshold: not yet
        (20.0, 1 - 3 / 13, 1 - 3 / 26),  # away: the ramp ends at 17 + 2·13 = 43
        (23.5, 0.5, 0.75),
        (29.9, 1 - 12.9 / 13, 1 - 12.9 / 26),
        (30.0, 0.0, 0.0),  # the hard stop, whatever the direction
        (35.0, 0.0, 0.0),
        (math.inf, 0.0, 0.0),
        (math.nan, 0.0, 0.0),
    ],
)
def test_servo_scale_at_its_documented_thresholds(kappa, towards, away):
    assert float(servo.singularity_scale(kappa, True, JAZZY)) == pytest.approx(towards, abs=1e-12)
    assert float(servo.singularity_scale(kappa, False, JAZZY)) == pytest.approx(away, abs=1e-12)


def test_servo_scale_is_monotone_between_the_thresholds_and_the_multiplier_sets_the_leaving_ramp():
    kappa = np.linspace(0.0, 60.0, 6001)
    for multiplier in (0.5, 1.0, 2.0, 3.0):
        p = {**JAZZY, "leaving_singularity_threshold_multiplier": multiplier}
        for direction in (True, False):
            scale = servo.singularity_scale(kappa, direction, p)
            assert np.all(np.diff(scale) <= 1e-15) and scale.min() >= 0.0 and scale.max() <= 1.0
            assert np.all(scale[kappa <= 17.0] == 1.0) and np.all(scale[kappa >= 30.0] == 0.0)
        band = (kappa > 17.0) & (kappa < 30.0)
        away = servo.singularity_scale(kappa[band], False, p)
        # moving away the ramp would reach 0 at κ_low + m·(κ_hard − κ_low): "m times" the slope's run
        assert away == pytest.approx(np.clip(1.0 - (kappa[band] - 17.0) / (multiplier * 13.0), 0.0, 1.0), abs=1e-12)
    direction = np.array([True, True, False, True])
    codes = servo.status(servo.singularity_scale(np.array([10.0, 20.0, 20.0, 30.0]), direction, JAZZY), direction)
    assert codes.tolist() == [0, 1, 3, 2]  # NO_WARNING, DECELERATE approaching / leaving, HALT


def _jacobian(sigma, n, rng):
    u, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    v, _ = np.linalg.qr(rng.normal(size=(n, n)))
    s = np.zeros((6, n))
    k = min(6, n)
    s[np.arange(k), np.arange(k)] = sigma[:k]
    return u @ s @ v.T


def test_servo_resolver_is_pinv_times_the_scale_and_halts_at_the_hard_stop():
    rng = np.random.default_rng(3)
    for kappa in (5.0, 16.9, 20.0, 29.0, 30.5, 100.0):  # not at a threshold itself: σ rounds differently in a batch
        jac = _jacobian(np.array([1.0, 0.8, 0.6, 0.4, 0.2, 1.0 / kappa]), 6, rng)
        xdot = rng.normal(size=6)
        solution = Resolver("servo").solve(jac, xdot)
        pinv = Resolver("pinv").solve(jac, xdot).qdot
        expected = {float(servo.singularity_scale(kappa, d, JAZZY)) for d in (True, False)}
        assert min(abs(solution.scale - e) for e in expected) < 1e-9
        assert solution.qdot == pytest.approx(solution.scale * pinv, abs=1e-9)
        assert np.all(solution.damping == 0.0)
        batch = Resolver("servo").solve(np.stack([jac, jac]), np.stack([xdot, xdot]))
        assert batch.scale == pytest.approx([solution.scale] * 2) and batch.qdot[1] == pytest.approx(solution.qdot)


def test_servo_halts_the_ur5e_at_its_all_zero_configuration_and_lets_a_regular_pose_through():
    robot = load_robot("ur5e")
    halted = Resolver("servo").solve(robot.jacobian(np.zeros(6)), np.array([0.1, 0.0, -0.2, 0.0, 0.0, 0.0]))
    assert halted.scale == 0.0 and np.all(halted.qdot == 0.0)
    home = robot.jacobian(robot.home)
    free = Resolver("servo", lower_singularity_threshold=1e3, hard_stop_singularity_threshold=2e3).solve(home, np.ones(6) * 0.1)
    assert free.scale == 1.0 and free.qdot == pytest.approx(Resolver("pinv").solve(home, np.ones(6) * 0.1).qdot)


@pytest.mark.parametrize(("lower", "hard"), [(116.981, 24.6045), (30.0, 30.0)])
def test_servo_refuses_a_lower_threshold_not_below_the_hard_stop_in_the_resolver_the_config_and_a_batch(lower, hard):
    pair = {"lower_singularity_threshold": lower, "hard_stop_singularity_threshold": hard}
    reason = f"lower_singularity_threshold = {lower:g} must be below hard_stop_singularity_threshold = {hard:g}"
    with pytest.raises(InvalidParameterError, match=re.escape(reason)):
        Resolver("servo", **pair)
    with pytest.raises(InvalidParameterError, match=re.escape(reason)):
        IkConfig(method="servo").with_parameters(pair)  # what the node validates a parameter change with
    with pytest.raises(InvalidParameterError, match=re.escape(reason)):
        IkConfig().with_parameters({**pair, "method": "servo"})
    unused = IkConfig(method="gdls").with_parameters(pair)  # another method's node does not read them ...
    with pytest.raises(InvalidParameterError, match=re.escape(reason)):
        unused.with_parameters({"method": "servo"})  # ... but cannot switch to servo with them
    batch = {name: np.array([17.0, value]) for name, value in pair.items()}
    batch["hard_stop_singularity_threshold"][0] = 30.0  # row 0 fine, row 1 not
    with pytest.raises(InvalidParameterError, match=re.escape(reason) + r" \(batch row 1\)"):
        Resolver("servo", **batch)
    swapped = Resolver("servo", lower_singularity_threshold=hard, hard_stop_singularity_threshold=lower + 1.0).values.as_dict()
    assert (swapped["lower_singularity_threshold"], swapped["hard_stop_singularity_threshold"]) == (hard, lower + 1.0)


@pytest.mark.parametrize("name", ROBOTS)
def test_the_jacobian_rate_from_j_alone_matches_finite_differences(name):
    robot = load_robot(name)
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = rng.uniform(-2.0, 2.0, robot.dof)
        w = rng.normal(size=robot.dof)
        h = 1e-6
        numeric = (robot.jacobian(q + h * w) - robot.jacobian(q - h * w)) / (2 * h)
        assert servo.jacobian_rate(robot.jacobian(q), w) == pytest.approx(numeric, abs=1e-7 * (1 + np.abs(numeric).max()))


def _in_band(robot, rng, count):
    found = []
    while len(found) < count:
        q = rng.uniform(-math.pi, math.pi, robot.dof)
        s = np.linalg.svd(robot.jacobian(q), compute_uv=False)
        if 17.0 < s[0] / s[-1] < 30.0:
            found.append(q)
    return found


def test_the_rate_direction_test_says_whether_the_command_raises_kappa():
    robot = load_robot("ur5e")
    rng = np.random.default_rng(11)
    right = 0
    configurations = _in_band(robot, rng, 60)
    for q in configurations:
        jac = robot.jacobian(q)
        xdot = rng.normal(size=6) * 0.1
        qdot = np.linalg.pinv(jac) @ xdot
        kappa = np.linalg.cond(jac)
        rises = np.linalg.cond(robot.jacobian(q + 1e-6 * qdot)) > kappa
        w, u = np.linalg.eigh(jac @ jac.T)
        sigma, u = np.sqrt(np.maximum(w[::-1], 0.0)), u[:, ::-1]
        said = bool(servo.towards(RuleInput(jac, sigma, u, u.T @ xdot, xdot), "rate")[0])
        right += said == rises
    assert right == len(configurations)


def test_the_first_order_test_orients_u6_like_servos_probe_does():
    """Servo flips U_6 when κ at q + J⁺(0.01·U_6) is not larger; first_order is that test to first order."""
    robot = load_robot("ur5e")
    rng = np.random.default_rng(5)
    agree = total = 0
    for q in _in_band(robot, rng, 200):
        jac = robot.jacobian(q)
        w, u = np.linalg.eigh(jac @ jac.T)
        sigma, u = np.sqrt(np.maximum(w[::-1], 0.0)), u[:, ::-1]
        u6 = u[:, -1]
        probe = q + np.linalg.pinv(jac) @ (0.01 * u6)
        servo_sign = 1.0 if np.linalg.cond(robot.jacobian(probe)) > sigma[0] / sigma[-1] else -1.0
        xdot = rng.normal(size=6)
        said = bool(servo.towards(RuleInput(jac, sigma, u, u.T @ xdot, xdot), "first_order")[0])
        agree += said == (servo_sign * (u6 @ xdot) > 0)
        total += 1
    assert agree / total > 0.95  # 98.7–98.9 % in the research notes; they part where κ is not monotone over the probe


# -- the adaptive law -----------------------------------------------------------------------------------
def test_peak_gain_table():
    assert gdls_adaptive.peak_gain(0.53) == pytest.approx(1.209, abs=1e-3)
    assert gdls_adaptive.peak_gain(2.43) == pytest.approx(0.688, abs=1e-3)
    assert gdls_adaptive.peak_gain(1.0) == pytest.approx(0.893, abs=1e-3)
    for a in (1e-3, 0.1, 0.53, 5.0, 1000.0):  # an upper bound of the gain on a dense grid
        x = np.geomspace(1e-7, 50.0, 200001)
        assert np.max(x / (x * x + a * a * np.exp(-2 * x * x))) <= gdls_adaptive.peak_gain(a)


def _random_case(rng):
    n = int(rng.choice([5, 6, 7]))
    sigma = np.sort(10.0 ** rng.uniform(-8.0, 0.5, 6))[::-1]
    rank = int(rng.choice([6, 6, 5, 4]))
    sigma[rank:] = 0.0
    return _jacobian(sigma, n, rng), rng.normal(size=6) * 10.0 ** rng.uniform(-4.0, 2.0)


def test_the_adaptive_law_meets_delta_on_random_jacobians_and_twists_single_and_batched():
    rng = np.random.default_rng(13)
    worst = 0.0
    for ratio in (0.53, 2.43):
        for delta in (0.1, 1.0):
            resolver = Resolver("gdls_adaptive", adaptive_ratio=ratio, max_joint_velocity=delta)
            cases = [_random_case(rng) for _ in range(300)]
            for jac, xdot in cases:
                qdot = resolver.solve(jac, xdot).qdot
                worst = max(worst, float(np.linalg.norm(qdot)) / delta)
            by_size: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}
            for jac, xdot in cases:
                by_size.setdefault(jac.shape[1], []).append((jac, xdot))
            for group in by_size.values():
                batch = resolver.solve(np.stack([j for j, _ in group]), np.stack([x for _, x in group]))
                worst = max(worst, float(np.linalg.norm(batch.qdot, axis=-1).max()) / delta)
    assert worst <= 1.0


def test_the_adaptive_law_is_the_least_damping_that_meets_delta():
    """ε* is minimal: G-DLS with the same ratio and a slightly smaller ε breaks the target (unless at the floor)."""
    rng = np.random.default_rng(17)
    checked = 0
    for _ in range(200):
        jac, xdot = _random_case(rng)
        resolver = Resolver("gdls_adaptive", max_joint_velocity=0.5)
        rule_input = _inputs(jac, xdot)
        out = gdls_adaptive.rule(rule_input, resolver._law, None, None)
        epsilon = float(np.asarray(out.state)[0])
        if epsilon <= 1e-3:
            continue
        smaller = epsilon * (1 - 1e-5)
        speed, _ = gdls_adaptive.speed_squared(smaller, out.sigma, rule_input.components**2, 0.53)
        assert math.sqrt(float(speed)) > gdls_adaptive.TARGET * 0.5 * (1 - 1e-6)
        checked += 1
    assert checked > 50


def _inputs(jac, xdot):
    w, u = np.linalg.eigh(jac @ jac.T)
    sigma, u = np.sqrt(np.maximum(w[::-1], 0.0)), u[:, ::-1]
    return RuleInput(jac, sigma, u, u.T @ xdot, xdot)


def test_qdot_norm_is_monotone_in_epsilon_at_a_fixed_ratio():
    rng = np.random.default_rng(19)
    grid = np.geomspace(1e-4, 1e3, 200)
    for _ in range(100):
        jac, xdot = _random_case(rng)
        inputs = _inputs(jac, xdot)
        speed, _ = gdls_adaptive.speed_squared(grid[:, None], np.broadcast_to(inputs.sigma, (200, 6)), inputs.components**2, 0.53)
        assert np.all(np.diff(speed) <= 1e-12 * speed[:-1] + 1e-300)


def test_the_time_filter_keeps_the_guarantee_under_a_switching_twist_and_decays_with_tau():
    robot = load_robot("irb2000")
    rng = np.random.default_rng(23)
    resolver = Resolver("gdls_adaptive", adaptive_tau=0.3, max_joint_velocity=0.8)
    q = np.array([0.0, np.pi / 12, -np.pi / 2, 0.0, 0.02, 0.0])
    direction = rng.normal(size=6)
    epsilons = []
    for k in range(600):
        speed = 5.0 if (k // 200) % 2 == 0 else 0.05
        jac = robot.jacobian(q + 0.01 * np.sin(0.05 * k))
        qdot = resolver.step(jac, speed * direction, 0.01).qdot
        assert np.linalg.norm(qdot) <= 0.8
        assert resolver.state is not None
        epsilons.append(float(resolver.state[0]))
    fall = np.array(epsilons[200:260])
    assert np.all(fall[1:] >= fall[:-1] * math.exp(-0.01 / 0.3) * (1 - 1e-12))  # never faster than τ allows
    assert epsilons[260] < epsilons[199]  # and it does come down
    batch = Resolver("gdls_adaptive", max_joint_velocity=0.8)
    for k in range(50):
        jac = robot.jacobian(np.stack([q, q + 0.1]))
        qdot = batch.step(jac, np.stack([direction, 0.01 * direction]) * (3.0 if k < 25 else 0.1), 0.01).qdot
        assert np.linalg.norm(qdot, axis=-1).max() <= 0.8
    assert batch.state is not None and batch.state.shape == (2,)


def test_at_exact_singularities_the_law_meets_delta():
    rng = np.random.default_rng(29)
    for name, q in (("irb2000", [0.0, np.pi / 12, -np.pi / 2, 0.0, 0.0, 0.0]), ("ur5e", np.zeros(6)), ("amtec", np.zeros(7))):
        jac = load_robot(name).jacobian(np.asarray(q, dtype=float))
        resolver = Resolver("gdls_adaptive", max_joint_velocity=0.6)
        twists = rng.normal(size=(500, 6)) * 10.0 ** rng.uniform(-3, 1, (500, 1))
        batch = resolver.solve(np.broadcast_to(jac, (500, *jac.shape)), twists)
        assert np.linalg.norm(batch.qdot, axis=-1).max() <= 0.6
        assert max(np.linalg.norm(resolver.solve(jac, x).qdot) for x in twists[:50]) <= 0.6


def test_the_bound_holds_along_the_lost_direction_of_an_exactly_singular_jacobian():
    """The twist along the lost direction u_6 of an exactly singular J: the rounding of Jᵀu_6 (~ε_mach·σ_1) is as
    large as the term the law models, so without the resolver's final min(1, Δ/‖q̇‖) ‖q̇‖/Δ reached 1.29 (IRB 2000
    wrist), 7.8 (random 6×1 Jacobians) and 49 (rcond = 0). Single and batched, the bound holds."""
    delta = 1e-3
    jac = load_robot("irb2000").jacobian(np.array([0.3, -1.0, 1.2, 0.4, 0.0, 0.7]))
    rng = np.random.default_rng(5)
    cases = [(jac, 0.0), (jac, 1e-6)]
    cases += [(rng.normal(size=(6, 1)), rcond) for _ in range(100) for rcond in (0.0, 1e-6)]
    worst = 0.0
    for j, rcond in cases:
        u = np.linalg.svd(j)[0]
        resolver = Resolver("gdls_adaptive", max_joint_velocity=delta, rcond=rcond)
        for xdot in (1e6 * u[:, -1], 1e6 * u[:, -1] + 1e-3 * u[:, 0]):
            sol = resolver.solve(j, xdot)
            worst = max(worst, float(np.linalg.norm(sol.qdot)) / delta)
            batch = resolver.solve(np.stack([j, j]), np.stack([xdot, -xdot]))
            worst = max(worst, float(np.linalg.norm(batch.qdot, axis=-1).max()) / delta)
            assert np.all(np.isfinite(sol.qdot)) and 0.0 <= sol.scale <= 1.0
    assert worst <= 1.0


# -- declarations: linearity, the operator cache, the controller ------------------------------------------
def test_only_methods_linear_in_the_twist_get_an_operator():
    assert {name for name, m in METHODS.items() if not m.linear} == {"sdls", "servo", "gdls_adaptive"}
    jac = load_robot("irb2000").jacobian(np.array([0.0, 0.3, -1.2, 0.0, 0.4, 0.0]))
    for name in METHODS:
        cache = OperatorCache(Resolver(name), build_after=1)
        cache.reset(jac)
        cache.solve(np.ones(6) * 0.1)
        assert (cache._operator is not None) == METHODS[name].linear


def test_the_controller_runs_both_methods_with_the_stateful_step():
    robot = load_robot("irb2000")
    q0 = np.array([0.0, np.pi / 12, -np.pi / 2, 0.0, 0.05, 0.0])
    for method, code in (("gdls_adaptive", StatusCode.DAMPING), ("servo", StatusCode.DAMPING)):
        controller = IkController(robot, IkConfig(method=method, max_joint_velocity=0.8, rate_hz=1000.0))
        controller.set_joint_state(robot.joint_names, q0.tolist(), 0.0)
        q = q0.copy()
        for k in range(200):
            now = k * 1e-3
            controller.set_twist([0.0, 0.25, 0.0, 0.0, 0.0, 0.0], "", now)
            cycle = controller.cycle(now)
            assert cycle.code in (StatusCode.OK, StatusCode.DAMPING)  # never VELOCITY_LIMITED: the law meets Δ
            assert np.linalg.norm(cycle.qdot) <= 0.8
            q = q + 1e-3 * cycle.qdot
            controller.set_joint_state(robot.joint_names, q.tolist(), now + 5e-4)
        fields = unpack_status(cycle.status)
        if method == "servo":  # κ = 35 at this start: Servo's hard stop, the status says scale 0
            assert cycle.code == code and float(fields["velocity_scale"]) == 0.0 and np.all(cycle.qdot == 0.0)
        else:
            assert controller.resolver.state is not None


# -- the study's two tables ------------------------------------------------------------------------------
def test_servo_and_sweep_tables_come_from_one_command_each(tmp_path):
    from gdls_ik.study.cli import main

    assert main(["--servo", "--out", str(tmp_path), "--trajectory", "ur5e_zero_jog", "--no-figures", "--workers", "1"]) == 0
    table = (tmp_path / "servo.md").read_text()
    servo_row = next(line for line in table.splitlines() if "| servo |" in line)
    assert servo_row.split("|")[3].strip() == "1.68"  # halted from t = 0: σ_6 = 0 at the UR5e's all-zero pose
    adaptive_row = next(line for line in table.splitlines() if "| gdls_adaptive |" in line)
    assert adaptive_row.split("|")[5].strip() == "1.00"  # the whole path
    assert main(["--sweep", "--out", str(tmp_path), "--trajectory", "ur5e_zero_jog", "--no-figures", "--workers", "1"]) == 0
    sweep = (tmp_path / "sweep.md").read_text()
    assert sweep.count("| ur5e_zero_jog |") == 5 and "| adaptive |" in sweep
    assert "for the adaptive rows, at most: 0.00 s" in sweep  # the law never needs the node's clip


def test_a_configuration_alone_gets_the_epsilon_it_gets_in_a_batch():
    """One root finder for one configuration and for batches (the single path was a second copy of the Newton
    iteration, 2e-9 apart from the batch's): each row's ε is the same alone or in a batch, to the bit."""
    robot = load_robot("irb2000")
    rng = np.random.default_rng(31)
    q = rng.uniform(-1.0, 1.0, (60, 6))
    q[:20, 4] = 1e-6 * rng.normal(size=20)  # near the wrist singularity: the root is iterated for
    jac = robot.jacobian(q)
    twists = rng.normal(size=(60, 6)) * 10.0 ** rng.uniform(-2, 1, (60, 1))
    batch = Resolver("gdls_adaptive", max_joint_velocity=0.6)
    batch.step(jac, twists, 0.01)
    iterated = 0
    for k in range(60):
        alone = Resolver("gdls_adaptive", max_joint_velocity=0.6)
        alone.step(jac[k], twists[k], 0.01)
        assert alone.state is not None and batch.state is not None
        assert alone.state[0] == batch.state[k], k
        iterated += alone.state[0] > 1e-3
    assert iterated >= 10


def test_a_servo_halt_from_solving_again_without_a_joint_at_its_margin_is_in_the_status():
    """method servo, a 6-joint arm, a joint at its margin pushed further: the stage solves again without it, and
    the five joints left have σ_6 = 0, κ = ∞, so Servo's rule halts the arm (as Servo's own default,
    halt_all_joints_in_cartesian_mode, halts every joint). The command was zeros but the status said
    velocity_scale 1.0; it now says 0, as a halt for a singularity does."""
    robot = load_robot("irb2000")
    q = np.array([0.0, 0.2618, 0.3, 0.0, 0.8, 0.0])
    scales = {}
    for method in ("servo", "gdls"):
        controller = IkController(robot, IkConfig(method=method, joint_limit_margin=0.8, max_joint_acceleration=math.inf))
        controller.set_joint_state(robot.joint_names, q.tolist(), 0.0)
        controller.set_twist([0.3, 0.0, 0.0, 0.0, 0.0, 0.0], "", 0.0)
        cycle = controller.cycle(0.0)
        assert cycle.code == StatusCode.JOINT_LIMIT
        scales[method] = (float(unpack_status(cycle.status)["velocity_scale"]), bool(np.any(cycle.qdot)))
    assert scales["servo"] == (0.0, False)  # halted, and said so
    assert scales["gdls"][1] and scales["gdls"][0] > 0.0  # the other joints carry the motion


def test_gdls_adaptive_tunes_and_takes_a_parameter_of_one_value_for_every_row():
    """The GA hands Δ as an array of one value for a whole population's rows: the root finder broadcast it
    before, and once it kept parameters given once as numbers it indexed that array by row (IndexError)."""
    from gdls_ik.tuning import tune

    sigma = np.abs(np.random.default_rng(3).normal(size=(5, 6))) * 0.1
    weights = np.full((5, 6), 4.0)
    epsilon = gdls_adaptive.adapted_epsilon(sigma, weights, np.array([0.53]), np.array([0.8]), np.full(5, 1e-3))
    alone = [
        gdls_adaptive.adapted_epsilon(sigma[k : k + 1], weights[k : k + 1], 0.53, 0.8, np.full(1, 1e-3))[0] for k in range(5)
    ]
    assert epsilon.tolist() == alone and min(alone) > 1e-3
    result = tune("irb2000", method="gdls_adaptive", sigma_range="auto", population=6, generations=1, seed=1)
    assert set(result.parameters) == {"adaptive_ratio"} and result.parameters["adaptive_ratio"] > 0.0
