"""The body motion kept within the legs' reach (ours, after Section VII's remark that HyQ's HFE limits are hit in
the body motion phase): the triangle geometry against closed forms, the static load shares against the
equilibrium they must satisfy, the torques of the reach test against virtual work by finite differences of
the feet, the planner's use of it, and the stair courses whose falls it removed."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from seeded_runs import run_table  # benchmarks/ (pytest pythonpath)
from stairs_courses import stairs_course

from quadcrawl.config import ControllerParams
from quadcrawl.controller import build_controller
from quadcrawl.mathx.polygon import stability_margin
from quadcrawl.planning.body_motion import (
    GRAVITY,
    barycentric_shares,
    reachable_fraction,
    stable_fraction,
)
from quadcrawl.robot.model import LegKinematics, RobotModel
from synthetic import synthetic_state

TRI = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
LF, RF, LH, RH = 0, 1, 2, 3


@pytest.fixture(scope="module")
def kin() -> LegKinematics:
    return LegKinematics(RobotModel())


def test_the_stability_margin_is_the_triangles_depth_closed_form() -> None:
    """stable_fraction's measure of depth: the project's stability margin, on a triangle."""
    assert stability_margin(np.array([0.1, 0.2]), TRI) == pytest.approx(0.1)  # nearest edge: x = 0
    assert stability_margin(np.array([0.3, 0.3]), TRI) == pytest.approx(0.4 / math.sqrt(2.0))  # the hypotenuse
    assert stability_margin(np.array([-0.2, 0.5]), TRI) == pytest.approx(-0.2)  # outside
    assert stability_margin(np.array([0.3, 0.3]), TRI[::-1]) == pytest.approx(0.4 / math.sqrt(2.0))  # either winding


def test_barycentric_shares_are_the_static_equilibrium_of_a_vertical_load() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        tri = rng.uniform(-1.0, 1.0, (3, 2))
        w = rng.dirichlet(np.ones(3))
        point = w @ tri
        shares = barycentric_shares(point, tri)
        # the three vertical forces balance the load and its moments about the point
        assert shares.sum() == pytest.approx(1.0)
        np.testing.assert_allclose(shares @ tri, point, atol=1e-9)
        assert np.all(shares >= 0.0)
    outside = barycentric_shares(np.array([-1.0, 0.5]), TRI)  # beyond the edge x = 0: its corners carry it
    assert outside[1] == 0.0 and outside.sum() == pytest.approx(1.0)


def test_stable_fraction_stops_at_the_depth_asked_for() -> None:
    start, end = np.array([-0.5, 0.25]), np.array([0.25, 0.25])
    s = stable_fraction(start, end, TRI, 0.1)
    assert stability_margin(start + s * (end - start), TRI) == pytest.approx(0.1, abs=1e-3)
    assert stability_margin(start + (s - 0.01) * (end - start), TRI) < 0.1
    assert stable_fraction(np.array([0.2, 0.2]), end, TRI, 0.1) == 0.0  # already deep enough
    assert stable_fraction(start, np.array([0.05, 0.5]), TRI, 0.1) == 1.0  # the end itself is not


def _standing(kin: LegKinematics) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """HyQ's default posture with the base at the origin, level: joints (12,), feet (4, 3), CoM in base (3,)."""
    p = ControllerParams()
    q = np.array([*p.posture_front, *p.posture_front, *p.posture_hind, *p.posture_hind])
    return q, kin.foot_positions(q), np.array([0.0, 0.0, 0.0])


def _torque_ratio_by_virtual_work(kin: LegKinematics, q: np.ndarray, legs, shares, weight: float) -> float:
    """max |tau| / limit of the support legs holding ``shares`` of ``weight`` vertically, with tau_j = f . dp/dq_j
    from central differences of the feet (the base level: world and base axes agree)."""
    limits = kin.robot.torque_limits
    worst, h = 0.0, 1e-6
    for k, leg in enumerate(legs):
        f = np.array([0.0, 0.0, shares[k] * weight])  # the ground pushes the foot up
        for j in range(3 * leg, 3 * leg + 3):
            dq = np.zeros(12)
            dq[j] = h
            dp = (kin.foot_positions(q + dq)[leg] - kin.foot_positions(q - dq)[leg]) / (2 * h)
            worst = max(worst, abs(float(f @ dp)) / limits[j])  # the joint's torque against the load: -J^T f
    return worst


def test_reachable_fraction_stops_where_a_support_leg_reaches_its_torque_share(kin) -> None:
    q0, feet, com_in_base = _standing(kin)
    weight = 85.0 * GRAVITY
    legs = [LF, RF, RH]  # LH about to swing
    com = np.zeros(3)
    com_tg = np.array([0.45, -0.05, 0.0])  # far forward, over the front feet: the hind leg is left behind
    fraction = 0.65  # standing on the diagonal LF-RH asks 0.61 of RH's HFE torque
    s = reachable_fraction(kin, q0, feet, legs, com, com_tg, np.eye(3), com_in_base, np.zeros(2), weight, fraction)
    assert 0.0 < s < 1.0
    for frac_of_s, below in ((s, True), (s + 0.02, False)):
        c = com + frac_of_s * (com_tg - com)
        res = kin.inverse(feet - c, q0)
        assert np.all(res.converged[legs])
        shares = barycentric_shares(c[:2], feet[legs, :2])
        ratio = _torque_ratio_by_virtual_work(kin, res.q, legs, shares, weight)
        if below:
            assert fraction - 0.02 < ratio <= fraction + 1e-3
        else:
            assert ratio > fraction


def test_reachable_fraction_is_one_for_a_move_within_reach(kin) -> None:
    q0, feet, com_in_base = _standing(kin)
    s = reachable_fraction(
        kin, q0, feet, [LF, RF, RH], np.zeros(3), np.array([0.05, -0.05, 0.0]), np.eye(3), com_in_base,
        np.zeros(2), 85.0 * GRAVITY, 0.8,
    )  # fmt: skip
    assert s == 1.0


def test_planner_draws_a_body_motion_back_within_the_legs_reach() -> None:
    """A hind foot left 0.62 m behind its hip: the target asked would load it past its torques; the planner's target
    stops short of it, still inside the support triangle. Without the check (None) the target stands."""
    robot = RobotModel()
    ctrl = build_controller(robot=robot)
    pl = ctrl.planner
    kin = LegKinematics(robot)
    q0, feet_b, _ = _standing(kin)
    base = np.array([0.0, 0.0, 0.6])
    feet = feet_b + base
    feet[LH, 0] -= 0.25  # LH, a support leg of RH's swing, far behind its hip
    feet[RH, 0] -= 0.25
    st = synthetic_state(0.0, feet, np.zeros((4, 3)), np.tile([0.0, 0.0, 200.0], (4, 1)), base)
    st = dataclasses.replace(st, q=kin.inverse(feet - base, q0).q)
    pl.reset(st.com, 0.0, feet)
    assert pl.sm.swing_leg == RH  # the sequence's first
    far = base + np.array([0.3, 0.1, 0.0])
    drawn = pl._within_reach(st, far, np.eye(3))
    assert pl.reach_limited == 1 and pl.status.reflexes["reach"] == 1  # metrics.json: reflexes.reach
    assert 0.0 < float((drawn - base) @ (far - base)) < float((far - base) @ (far - base))
    assert stability_margin(drawn[:2], feet[[LF, RF, LH], :2]) >= ControllerParams().body_reach_depth_m - 1e-3
    off = build_controller(ControllerParams(body_reach_torque_fraction=None), robot=robot).planner
    off.reset(st.com, 0.0, feet)
    np.testing.assert_array_equal(off._within_reach(st, far, np.eye(3)), far)
    assert "reach" not in off.status.reflexes


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1012, 1103])
def test_stairs_with_a_front_foot_left_behind_on_a_tread(seed: int) -> None:
    """benchmarks/stairs_courses.py's courses 1012 (15.8 cm rises, full map) and 1103 (15 cm, a degraded map):
    both fell before the reach check. A front foot was left on a tread a third of a metre behind its hip, its
    HFE at the stop; 1103 tipped forward over it on the top landing (522 ticks of saturated torques), 1012 drove
    the foot into the riser three swings running."""
    m = run_table(stairs_course(seed))
    assert m["success"] is True and m["fell"] is False, m["warnings"]
