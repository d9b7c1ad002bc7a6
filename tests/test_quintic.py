"""Quintics (eqs. 17-19), time rescheduling (eqs. 20-21, Fig. 12) and the two-piece swing Z profile."""

from __future__ import annotations

import numpy as np
import pytest

from quadcrawl.errors import ConfigError
from quadcrawl.mathx.quintic import Quintic, swing_z_two_pieces

TOL = 1e-9


def min_jerk(tau: float) -> float:
    """s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, the rest-to-rest shape."""
    return 10 * tau**3 - 15 * tau**4 + 6 * tau**5


def min_jerk_rate(tau: float) -> float:
    return 30 * tau**2 * (1 - tau) ** 2


def test_general_boundary_conditions_hold_at_both_ends():
    rng = np.random.default_rng(0)
    p0, v0, a0, pf, vf, af = rng.normal(size=(6, 3))
    T = 0.8
    q = Quintic.from_boundary(p0, v0, a0, pf, vf, af, T)
    for got, want in zip(q.eval(0.0), (p0, v0, a0), strict=True):
        np.testing.assert_allclose(got, want, atol=TOL)
    for got, want in zip(q.eval(T), (pf, vf, af), strict=True):
        np.testing.assert_allclose(got, want, atol=1e-8)
    assert q.dim == 3


def test_derivatives_match_finite_differences():
    rng = np.random.default_rng(1)
    q = Quintic.from_boundary(*rng.normal(size=(6, 2)), 1.3)
    h = 1e-6
    for t in (0.2, 0.65, 1.1):
        p_plus, v_plus, _ = q.eval(t + h)
        p_minus, v_minus, _ = q.eval(t - h)
        _, v, a = q.eval(t)
        np.testing.assert_allclose((p_plus - p_minus) / (2 * h), v, atol=1e-6)
        np.testing.assert_allclose((v_plus - v_minus) / (2 * h), a, atol=1e-5)


def test_rest_to_rest_matches_closed_form_and_midpoint_is_average():
    p0, pf, T = np.array([0.1, -0.2, 0.5]), np.array([0.4, 0.3, 0.45]), 1.2
    q = Quintic.rest_to_rest(p0, pf, T)
    for t in np.linspace(0.0, T, 7):
        tau = t / T
        p, v, _ = q.eval(t)
        np.testing.assert_allclose(p, p0 + (pf - p0) * min_jerk(tau), atol=TOL)
        np.testing.assert_allclose(v, (pf - p0) * min_jerk_rate(tau) / T, atol=TOL)
    np.testing.assert_allclose(q.eval(T / 2)[0], (p0 + pf) / 2, atol=TOL)
    for t in (0.0, T):
        _, v, a = q.eval(t)
        np.testing.assert_allclose(v, 0.0, atol=TOL)
        np.testing.assert_allclose(a, 0.0, atol=TOL)


def test_eval_is_clamped_outside_the_interval():
    q = Quintic.rest_to_rest([0.0], [1.0], 1.0)
    np.testing.assert_allclose(q.eval(-0.5)[0], [0.0])
    p, v, a = q.eval(3.0)
    np.testing.assert_allclose(p, [1.0], atol=TOL)
    np.testing.assert_allclose(v, [0.0], atol=TOL)
    np.testing.assert_allclose(a, [0.0], atol=TOL)


def test_bad_duration_raises_config_error():
    with pytest.raises(ConfigError):
        Quintic.rest_to_rest(0.0, 1.0, 0.0)
    with pytest.raises(ConfigError):
        Quintic.rest_to_rest(0.0, 1.0, float("nan"))


@pytest.mark.parametrize("T_new", [0.7, 1.5])
def test_fig12_reschedule_passes_through_current_point_and_reaches_target(T_new):
    # Fig. 12: T_f = 1 s, rescheduled at t = 0.5 s to T'_f = 0.7 s (faster) or 1.5 s (slower)
    p0, pf = np.array([0.0, 0.2]), np.array([1.0, -0.1])
    q = Quintic.rest_to_rest(p0, pf, 1.0)
    t_bar = 0.5
    r = q.reschedule(t_bar, T_new)
    assert r.duration == T_new
    assert np.max(np.abs(r.eval(t_bar)[0] - q.eval(t_bar)[0])) < 1e-9  # eq. (20)
    p_end, v_end, a_end = r.eval(T_new)
    np.testing.assert_allclose(p_end, pf, atol=TOL)
    np.testing.assert_allclose(v_end, 0.0, atol=1e-8)
    np.testing.assert_allclose(a_end, 0.0, atol=1e-8)
    _, v0_new, a0_new, *_ = r.boundary()  # the other initial conditions are unchanged (eq. 21)
    np.testing.assert_allclose(v0_new, 0.0, atol=TOL)
    np.testing.assert_allclose(a0_new, 0.0, atol=TOL)


@pytest.mark.parametrize("T_new", [0.7, 1.5])
def test_reschedule_is_position_continuous_only(T_new):
    """The paper claims (and eq. 21 gives) continuity of position; the velocity jumps by the closed form.

    Rest-to-rest from 0 to 1: p'(t) = p'0 + (1 - p'0) s(t / T'), so p'0 = (1/2 - s(tau)) / (1 - s(tau)) with
    tau = 0.5 / T', and the new velocity at the switch is (1 - p'0) s'(tau) / T'.
    """
    q = Quintic.rest_to_rest(0.0, 1.0, 1.0)
    r = q.reschedule(0.5, T_new)
    tau = 0.5 / T_new
    p0_new = (0.5 - min_jerk(tau)) / (1.0 - min_jerk(tau))
    np.testing.assert_allclose(r.eval(0.0)[0], [p0_new], atol=TOL)
    v_old = q.eval(0.5)[1][0]
    v_new = r.eval(0.5)[1][0]
    assert v_old == pytest.approx(1.875)
    assert v_new == pytest.approx((1.0 - p0_new) * min_jerk_rate(tau) / T_new, abs=TOL)
    # faster rescheduling speeds up, slower slows down, so the switch is C0, not C1
    assert (v_new > v_old) if T_new < 1.0 else (v_new < v_old)


def test_reschedule_closed_form_matches_a_linear_solve_for_general_boundaries():
    # p'(t_bar) is affine in p'0: p'(t_bar) = q(t_bar) + p'0 r(t_bar), an independent route to eq. (21)
    rng = np.random.default_rng(2)
    p0, v0, a0, pf, vf, af = rng.normal(size=(6, 3))
    q = Quintic.from_boundary(p0, v0, a0, pf, vf, af, 1.0)
    t_bar, T_new = 0.4, 1.3
    rs = q.reschedule(t_bar, T_new)
    base = Quintic.from_boundary(0.0, v0, a0, pf, vf, af, T_new).eval(t_bar)[0]
    unit = Quintic.from_boundary(1.0, 0.0, 0.0, 0.0, 0.0, 0.0, T_new).eval(t_bar)[0]
    p0_expected = (q.eval(t_bar)[0] - base) / unit
    np.testing.assert_allclose(rs.eval(0.0)[0], p0_expected, atol=1e-9)
    np.testing.assert_allclose(rs.eval(t_bar)[0], q.eval(t_bar)[0], atol=1e-9)
    for got, want in zip(rs.boundary()[1:], (v0, a0, pf, vf, af), strict=True):
        np.testing.assert_allclose(got, want, atol=1e-8)


def test_reschedule_rejects_a_switch_after_the_new_end():
    q = Quintic.rest_to_rest(0.0, 1.0, 1.0)
    with pytest.raises(ConfigError):
        q.reschedule(0.5, 0.4)
    with pytest.raises(ConfigError):
        q.reschedule(1.5, 2.0)


@pytest.mark.parametrize("T_new", [0.7, 1.5])
def test_replan_from_current_is_c2_at_the_switch(T_new):
    q = Quintic.rest_to_rest([0.0, 0.3], [1.0, 0.1], 1.0)
    r = q.replan_from_current(0.5, T_new)
    assert r.duration == pytest.approx(T_new - 0.5)
    for got, want in zip(r.eval(0.0), q.eval(0.5), strict=True):
        np.testing.assert_allclose(got, want, atol=TOL)
    np.testing.assert_allclose(r.eval(r.duration)[0], [1.0, 0.1], atol=1e-9)


def test_swing_z_passes_through_apex_with_zero_vertical_velocity():
    T_sw, chi, h, z_end = 0.6, 0.4, 0.1, -0.03
    prof = swing_z_two_pieces(h, T_sw, chi, z_end)
    assert prof.t_apex == pytest.approx(T_sw * chi)
    assert prof.duration == pytest.approx(T_sw)
    z, vz, az = prof.eval(T_sw * chi)
    assert z == pytest.approx(h, abs=TOL)
    assert vz == pytest.approx(0.0, abs=TOL)
    assert az == pytest.approx(0.0, abs=TOL)
    for t, z_want in ((0.0, 0.0), (T_sw, z_end)):
        z, vz, az = prof.eval(t)
        assert z == pytest.approx(z_want, abs=TOL)
        assert vz == pytest.approx(0.0, abs=1e-8)
        assert az == pytest.approx(0.0, abs=1e-8)
    ts = np.linspace(0.0, T_sw, 601)
    zs = np.array([prof.eval(t)[0] for t in ts])
    assert zs.max() == pytest.approx(h, abs=1e-9)  # the apex is the highest point
    # continuity across the junction
    eps = 1e-7
    before, after = prof.eval(T_sw * chi - eps), prof.eval(T_sw * chi + eps)
    assert abs(before[0] - after[0]) < 1e-9 and abs(before[1] - after[1]) < 1e-6


@pytest.mark.parametrize("chi", [0.0, 1.0, -0.1, 1.2])
def test_swing_apex_ratio_outside_open_unit_interval_raises(chi):
    with pytest.raises(ConfigError):
        swing_z_two_pieces(0.1, 0.5, chi)
