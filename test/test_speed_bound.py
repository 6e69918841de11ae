"""‖q̇‖ ≤ Δ and |q̇_i| ≤ v_i hold for the numbers that go out, not only in exact arithmetic.

Scaled by s = 1/w, fl(s·q̇) comes out an ulp over Δ for ~28 % of random vectors (and over v_i for ~1.5 %); the
speed limit and gdls_adaptive's own bound both end with :func:`gdls_ik.resolvers.speed_bound.settled`, which takes
s down by rounding where that happens. Checked with the norm the node uses (``np.hypot.reduce``), strictly.
"""

from __future__ import annotations

import math

import numpy as np

from gdls_ik import load_robot
from gdls_ik.control.config import IkConfig
from gdls_ik.control.limits import CycleState, LimitStages
from gdls_ik.control.limits.speed import SpeedLimit
from gdls_ik.control.status import StatusCode
from gdls_ik.resolvers import Resolver
from gdls_ik.resolvers.speed_bound import bounded

ROBOT = load_robot("irb2000")


def test_the_speed_limit_gives_commands_within_delta_and_every_joint_limit_to_the_last_bit():
    rng = np.random.default_rng(11)
    qdot = rng.normal(size=(20_000, ROBOT.dof)) * rng.uniform(1.0, 100.0, (20_000, 1))
    for delta, velocity in ((0.8, np.full(ROBOT.dof, math.inf)), (math.inf, np.array([0.5, 0.6, 0.7, 1.0, 1.2, 1.5]))):
        limit = SpeedLimit(velocity, delta)
        s = limit.scales(qdot)
        out = qdot * s[:, None]
        assert np.all(np.hypot.reduce(out, -1) <= delta)
        assert np.all(np.abs(out) <= velocity)
        w = np.maximum(np.maximum.reduce(np.abs(qdot) / velocity, -1), np.hypot.reduce(qdot, -1) / delta)
        formula = 1.0 / np.maximum(w, 1.0)
        assert np.all(s <= formula) and np.all(s >= formula * (1.0 - 1e-14))  # lowered by rounding only
        assert np.count_nonzero(s < formula) > 100  # the case this is about: not vacuous


def test_the_node_cycle_stage_sends_what_it_clipped_within_delta():
    config = IkConfig(max_joint_velocity=0.8, max_joint_acceleration=math.inf, joint_limit_margin=0.0)
    stages = LimitStages(ROBOT, config)
    rng = np.random.default_rng(12)
    q = np.zeros(ROBOT.dof)
    over = 0
    for _ in range(2000):
        qdot = rng.normal(size=ROBOT.dof) * rng.uniform(0.5, 5.0)
        state = CycleState(qdot, StatusCode.OK, qdot, 0.01, q)
        state.solved = True
        stages.apply(state)
        assert math.hypot(*state.qdot.tolist()) <= 0.8
        over += state.code == StatusCode.VELOCITY_LIMITED
    assert over > 1000


def test_gdls_adaptive_meets_delta_exactly_along_the_lost_direction_of_a_singular_jacobian():
    """Stepped (the law's state on), twists along u_6 of the IRB 2000's exactly singular wrist plus noise: the
    rounding of the resolver's own clip had 20 of 1200 steps an ulp over Δ, which the node's speed limit then
    clipped again (VELOCITY_LIMITED, for a law that meets Δ by construction)."""
    delta = 1e-3
    jac = ROBOT.jacobian(np.array([0.3, -1.0, 1.2, 0.4, 0.0, 0.7]))
    lost = np.linalg.svd(jac)[0][:, -1]
    limit = SpeedLimit(np.full(ROBOT.dof, math.inf), delta)
    rng = np.random.default_rng(2)
    for _ in range(300):
        resolver = Resolver("gdls_adaptive", max_joint_velocity=delta, rcond=0.0)
        xdot = 10 ** rng.uniform(2, 8) * lost + rng.normal(size=6) * 10 ** rng.uniform(-6, 0)
        for _ in range(4):
            qdot = resolver.step(jac, xdot, 0.001).qdot
            assert np.hypot.reduce(qdot) <= delta
            assert limit.scale(qdot) == 1.0
    batch = Resolver("gdls_adaptive", max_joint_velocity=delta, rcond=0.0).solve(
        np.broadcast_to(jac, (200, 6, ROBOT.dof)), rng.normal(size=(200, 6)) * 1e6 + 1e7 * lost
    )
    assert np.all(np.hypot.reduce(batch.qdot, -1) <= delta)


def test_a_nan_row_is_left_to_the_finiteness_check_and_an_infinite_one_gets_zero():
    qdot = np.array([[np.nan, 1.0], [np.inf, 1.0], [3.0, 4.0]])
    with np.errstate(invalid="ignore"):
        s = bounded(qdot, 1.0)
    assert math.isnan(s[0]) and s[1] == 0.0 and np.hypot(*(qdot[2] * s[2])) <= 1.0


def test_long_chains_and_a_delta_per_row_are_bounded_too():
    """A URDF chain may have hundreds of joints (the norm's rounding grows with n), and a batch may carry Δ per row."""
    rng = np.random.default_rng(13)
    for n in (6, 300, 1000):
        qdot = rng.normal(size=(500, n)) * 10.0 ** rng.uniform(-3, 3, (500, 1))
        delta = 10.0 ** rng.uniform(-9, 1, 500)
        s = bounded(qdot, delta)
        out = qdot * s[:, None]
        assert np.all(np.hypot.reduce(out, -1) <= delta) and np.all(np.linalg.norm(out, axis=-1) <= delta)
        assert all(math.hypot(*row) <= d for row, d in zip(out.tolist(), delta.tolist(), strict=True))
        assert np.all(s >= 1.0 / np.maximum(np.hypot.reduce(qdot, -1) / delta, 1.0) * (1.0 - 64 * n * 2.0**-52))
