"""The ZMP shift of an external wrench (Section VIII-A, eqs. 38-40) against hand-worked cases, and its hook
into the crawl's CoM target (the ZMP, not the CoM, lands at the support-triangle target)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from quadcrawl.config import ControllerParams
from quadcrawl.interface import Command
from quadcrawl.planning.crawl import CrawlPlanner
from quadcrawl.planning.state_machine import Phase
from quadcrawl.planning.zmp_shift import GRAVITY, shifted_com_target, zmp_from_com, zmp_shift
from synthetic import synthetic_state

M = 85.0  # [kg]
MG = M * GRAVITY  # 833.85 N
H = 0.5  # [m] CoM above the ZMP


def test_no_wrench_no_shift() -> None:
    assert np.array_equal(zmp_shift(np.zeros(6), M, H), [0.0, 0.0])


def test_a_backward_pull_at_the_com_leans_the_com_forward() -> None:
    # f = (-75, 0, 0) N: Delta_x = f_x h / (f_z - m g) = -37.5 / -833.85 = +0.044972 m (the pulley's 75 N)
    d = zmp_shift(np.array([-75.0, 0, 0, 0, 0, 0]), M, H)
    assert d == pytest.approx([37.5 / 833.85, 0.0], abs=1e-9)
    assert d[0] == pytest.approx(0.044972, abs=1e-6)


def test_a_lateral_push_and_pure_torques() -> None:
    # f_y = 100 N: Delta_y = 100 * 0.5 / -833.85 = -0.059963 m (the ZMP moves towards the push's side)
    assert zmp_shift(np.array([0, 100.0, 0, 0, 0, 0]), M, H) == pytest.approx([0.0, -50.0 / 833.85], abs=1e-9)
    # tau_y = 10 N m: Delta_x = 10 / -833.85; tau_x = 10 N m: Delta_y = -10 / -833.85
    assert zmp_shift(np.array([0, 0, 0, 0, 10.0, 0]), M, H) == pytest.approx([-10 / 833.85, 0.0], abs=1e-9)
    assert zmp_shift(np.array([0, 0, 0, 10.0, 0, 0]), M, H) == pytest.approx([0.0, 10 / 833.85], abs=1e-9)
    # tau_z turns the robot about the vertical: no ZMP shift
    assert zmp_shift(np.array([0, 0, 0, 0, 0, 50.0]), M, H) == pytest.approx([0.0, 0.0], abs=1e-12)


def test_a_cart_pulling_back_and_down_behind_the_com() -> None:
    # the wheelbarrow: 100 N back and 60 N down at 0.65 m behind and 0.08 m above the CoM: tau = r x f
    r, f = np.array([-0.65, 0.0, 0.08]), np.array([-100.0, 0.0, -60.0])
    tau = np.cross(r, f)  # (0, -0.08 * 100 - 0.65 * 60, 0) = (0, -47, 0)
    assert tau == pytest.approx([0.0, -47.0, 0.0])
    d = zmp_shift(np.concatenate((f, tau)), M, H)
    # Delta_x = (-100 * 0.5 - 47) / (-60 - 833.85) = 97 / 893.85 = 0.10852 m
    assert d == pytest.approx([97.0 / 893.85, 0.0], abs=1e-9)


def test_eq_38_holds_for_any_wrench() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        w = rng.normal(0.0, [80, 80, 80, 20, 20, 20])
        d = zmp_shift(w, M, H)
        delta = np.array([d[0], d[1], H])  # from the ZMP to the CoM
        moment = np.cross(delta, np.array([0.0, 0.0, -MG]) + w[:3]) + w[3:]
        assert moment[:2] == pytest.approx([0.0, 0.0], abs=1e-9)  # eq. (38): no tangential moment at the ZMP


def test_no_shift_where_the_force_lifts_the_robot() -> None:
    assert np.array_equal(zmp_shift(np.array([50.0, 0, MG + 1.0, 0, 0, 0]), M, H), [0.0, 0.0])
    assert np.array_equal(zmp_shift(np.array([np.nan, 0, 0, 0, 0, 0]), M, H), [0.0, 0.0])


def test_the_target_moves_by_the_shift_clamped() -> None:
    w = np.array([-75.0, 0, 0, 0, 0, 0])
    tg = shifted_com_target(np.array([1.0, 2.0, 0.5]), w, M, 0.0, 0.15)  # eq. (40)
    assert tg == pytest.approx([1.0 + 37.5 / 833.85, 2.0, 0.5])
    assert zmp_from_com(tg, w, M, 0.0) == pytest.approx([1.0, 2.0, 0.0])  # the ZMP lands on the old target
    far = shifted_com_target(np.array([0.0, 0.0, 0.5]), np.array([-600.0, -600.0, 0, 0, 0, 0]), M, 0.0, 0.1)
    assert np.hypot(*far[:2]) == pytest.approx(0.1)
    assert np.array_equal(shifted_com_target(np.array([1.0, 2.0, 0.5]), None, M, 0.0, 0.15), [1.0, 2.0, 0.5])


HIPS = np.array([[0.37, 0.21, 0.0], [0.37, -0.21, 0.0], [-0.37, 0.21, 0.0], [-0.37, -0.21, 0.0]])
FEET = np.array([[0.37, 0.33, 0.0], [0.37, -0.33, 0.0], [-0.37, 0.33, 0.0], [-0.37, -0.33, 0.0]])
COM = np.array([0.0, 0.0, 0.52])


def _first_target(wrench, **params) -> np.ndarray:
    """The CoM target of the first body motion of a crawl planner given a state with ``wrench``."""
    pl = CrawlPlanner(ControllerParams(**params), HIPS, mass_kg=M)
    pl.reset(COM, 0.0, FEET)
    st = replace(synthetic_state(0.0, FEET, np.zeros((4, 3)), np.tile([0, 0, MG / 4], (4, 1)), COM),
                 external_wrench=wrench)  # fmt: skip
    t = 0.0
    while pl.phase is not Phase.MOVE_BODY:
        pl.update(t, replace(st, t=t), Command(0.1))
        t += 0.004
    return pl.body.com.eval(pl.body.com.duration)[0]


def test_the_crawl_moves_its_com_target_by_the_shift_when_on() -> None:
    w = np.array([-75.0, 0, 0, 0, 0, 0])
    plain = _first_target(None)
    shifted = _first_target(w, zmp_shift_max_m=0.15)  # unclamped: eq. (40) itself
    h = plain[2]  # flat ground at z = 0: the CoM target's height over the ZMP
    assert shifted - plain == pytest.approx([*zmp_shift(w, M, h), 0.0], abs=1e-9)
    assert shifted[0] - plain[0] > 0.04  # leans forward against the pull
    assert np.array_equal(_first_target(w, zmp_shift=False), plain)
    clamped = _first_target(w)  # the default clamp keeps 2 cm of the ~5 cm shift
    limit = ControllerParams().zmp_shift_max_m
    assert clamped - plain == pytest.approx([limit, 0.0, 0.0], abs=1e-9)


def test_the_crawls_shift_follows_a_low_passed_estimate() -> None:
    """A push of a few tenths of a second barely leans the next body motion; a pull that lasts fully."""
    from quadcrawl.planning.zmp_shift import ZmpShift

    z = ZmpShift(M, 1.0, 0.15)
    pull = np.array([-75.0, 0, 0, 0, 0, 0])
    z.update(0.004, np.zeros(6))
    for _ in range(75):  # 0.3 s of it
        z.update(0.004, pull)
    assert z.wrench[0] == pytest.approx(-75.0 * (1.0 - np.exp(-0.3)), rel=1e-9)  # first order, tau = 1 s
    for _ in range(1500):  # 6 s more
        z.update(0.004, pull)
    tg = z.target(np.array([0.0, 0.0, H]), 0.0)
    assert tg[0] == pytest.approx(37.5 / 833.85, rel=3e-3)  # e^-6.3 of the way left
    z.update(0.004, np.full(6, np.nan))  # skipped
    assert np.all(np.isfinite(z.wrench))
    z0 = ZmpShift(M, 0.0, 0.15)  # no filter: the estimate itself
    z0.update(0.004, np.zeros(6))
    z0.update(0.004, pull)
    assert np.array_equal(z0.wrench, pull)
