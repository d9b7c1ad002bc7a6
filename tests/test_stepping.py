"""Heuristic stepping (Section IV-A, eqs. 5-12)."""

from __future__ import annotations

import numpy as np
import pytest

from quadcrawl.config import HYQ_STEPPING
from quadcrawl.errors import ConfigError
from quadcrawl.planning.stepping import (
    SteppingParams,
    arctan_step_gains,
    cycle_time,
    default_step,
    default_step_about_hip,
    foothold_in_horizontal,
    heading_step_at_hip,
    phase_durations,
    saturated_step_length,
    stance_offset_for_hip,
    step_about_foot,
)

P = SteppingParams()
LX = (P.step_length_max_x_m, P.step_length_transition_x_m, P.transition_speed_x_mps)
HIP_LF = np.array([0.37, 0.21, 0.0])  # [m] HyQ-like hip offsets from the base origin
HIP_RH = np.array([-0.37, -0.21, 0.0])


def test_gains_follow_eqs_6_and_7():
    A, G = arctan_step_gains(*LX)
    assert A == pytest.approx(2 * LX[0] / np.pi)
    assert G == pytest.approx(LX[1] / (LX[0] * LX[2]))


def test_eq8_is_linear_at_low_speed_with_slope_A_G():
    A, G = arctan_step_gains(*LX)
    slope = A * G  # = 2 Delta L^tr / (pi v_tr)
    for v in (1e-5, 1e-4):
        assert saturated_step_length(v, *LX) == pytest.approx(slope * v, rel=1e-6)
    # below v_tr the curve stays within atan(r)/r of the tangent line, r = G v_tr = Delta L^tr / Delta L^max
    r = G * LX[2]
    for v in np.linspace(1e-3, LX[2], 10):
        ratio = saturated_step_length(v, *LX) / (slope * v)
        assert np.arctan(r) / r - 1e-12 <= ratio <= 1.0


def test_eq8_saturates_at_the_maximum_and_is_odd():
    speeds = np.linspace(0.0, 50.0, 400)
    steps = np.array([saturated_step_length(v, *LX) for v in speeds])
    assert np.all(np.diff(steps) > 0)
    assert np.all(steps < LX[0])
    assert saturated_step_length(1e4, *LX) == pytest.approx(LX[0], abs=1e-5)
    for v in (0.01, 0.05, 0.3):
        assert saturated_step_length(-v, *LX) == pytest.approx(-saturated_step_length(v, *LX))


def test_cycle_time_is_the_minimum_of_the_three_components():
    A, G = arctan_step_gains(*LX)
    # standing still: the low-speed limit A G (the defaults give the same one for x, y and heading)
    assert cycle_time((0.0, 0.0), 0.0, P) == pytest.approx(A * G)
    vx = 0.15
    assert cycle_time((vx, 0.0), 0.0, P) == pytest.approx(saturated_step_length(vx, *LX) / vx)  # eq. (9)
    assert cycle_time((-vx, 0.0), 0.0, P) == pytest.approx(cycle_time((vx, 0.0), 0.0, P))
    t_x = cycle_time((vx, 0.0), 0.0, P)
    t_both = cycle_time((vx, 0.05), 0.0, P)
    assert t_both <= t_x
    # very fast: floored
    assert cycle_time((10.0, 0.0), 0.0, P) == pytest.approx(P.cycle_time_min_s)


def test_phase_durations_follow_duty_factor_and_load_unload_time():
    T = 2.0
    T_mb, T_sw = phase_durations(T, P)
    assert T_mb + T_sw + P.load_unload_time_s == pytest.approx(T)
    assert T_mb == pytest.approx((T - P.load_unload_time_s) * P.duty_factor)
    assert T_sw / T_mb == pytest.approx((1 - P.duty_factor) / P.duty_factor)
    with pytest.raises(ConfigError):
        phase_durations(P.load_unload_time_s, P)


def test_default_step_tracks_every_velocity_component_at_the_common_cycle():
    v = np.array([0.08, -0.02])
    yaw_rate = 0.03
    plan = default_step(v, yaw_rate, P)
    np.testing.assert_allclose(plan.step_xy / plan.cycle_time, v, atol=1e-12)
    assert plan.heading_step / plan.cycle_time == pytest.approx(yaw_rate)
    assert abs(plan.step_xy[0]) <= saturated_step_length(abs(v[0]), *LX) + 1e-15
    T_mb, T_sw = phase_durations(plan.cycle_time, P)
    assert (plan.move_body_time, plan.swing_time) == pytest.approx((T_mb, T_sw))


def test_default_step_stays_within_the_maximum_when_the_cycle_is_floored():
    plan = default_step((5.0, 0.0), 0.0, P)
    assert plan.cycle_time == pytest.approx(P.cycle_time_min_s)
    assert 0.0 < plan.step_xy[0] < P.step_length_max_x_m
    # the rates the steps make: the set-point's below the floor, less above it (the planner warns then)
    assert default_step((0.1, -0.04), 0.05, HYQ_STEPPING).rates == pytest.approx((0.1, -0.04, 0.05))
    fast = default_step((0.3, 0.0), 0.0, HYQ_STEPPING)
    assert fast.cycle_time == HYQ_STEPPING.cycle_time_min_s == 2.0
    assert fast.rates == pytest.approx((fast.step_xy[0] / 2.0, 0.0, 0.0))
    assert 0.2 < fast.rates[0] < 0.21  # eq. (8)'s 0.407 m step every 2 s


def test_heading_step_sign_turns_the_hips_counter_clockwise():
    dH = 0.1
    for hip in (HIP_LF, HIP_RH):
        dL = heading_step_at_hip(dH, hip)
        assert hip[0] * dL[1] - hip[1] * dL[0] > 0.0  # counter-clockwise about the base origin for dH > 0
        assert dL @ hip[:2] == pytest.approx(0.0)
        # first order of the exact rotation of the hip
        c, s = np.cos(1e-4), np.sin(1e-4)
        exact = np.array([[c, -s], [s, c]]) @ hip[:2] - hip[:2]
        np.testing.assert_allclose(heading_step_at_hip(1e-4, hip), exact, atol=1e-8)  # O(dH^2)
    np.testing.assert_allclose(heading_step_at_hip(dH, HIP_LF), [-0.021, 0.037], atol=1e-12)
    np.testing.assert_allclose(heading_step_at_hip(-dH, HIP_LF), [0.021, -0.037], atol=1e-12)


def test_eq12_foothold_is_hip_plus_offset_plus_default_step():
    foot = np.array([0.30, 0.25, -0.6])  # lift-off foot, anywhere
    step = np.array([0.1, 0.0])
    L_bar = default_step_about_hip(step, 0.0, HIP_LF)
    off = stance_offset_for_hip(HIP_LF, P)
    np.testing.assert_allclose(off, [P.stance_offset_x_m, P.stance_offset_y_m])
    dL = step_about_foot(L_bar, off, HIP_LF, foot)
    np.testing.assert_allclose(dL, [0.1 + 0.37 - 0.30, 0.0 + 0.21 - 0.25 + 0.05], atol=1e-12)
    target = foothold_in_horizontal(step, 0.0, HIP_LF, foot, P)
    np.testing.assert_allclose(target, [0.47, 0.26], atol=1e-12)
    # a different lift-off foot lands in the same place: the step is referred to the hip
    np.testing.assert_allclose(foothold_in_horizontal(step, 0.0, HIP_LF, foot + 0.05, P), target, atol=1e-12)
    # right hind: the offset points outward (negative y)
    np.testing.assert_allclose(stance_offset_for_hip(HIP_RH, P), [-P.stance_offset_x_m, -P.stance_offset_y_m])


def test_eq11_default_step_adds_the_heading_part():
    step = np.array([0.1, 0.02])
    np.testing.assert_allclose(
        default_step_about_hip(step, 0.2, HIP_RH), step + heading_step_at_hip(0.2, HIP_RH), atol=1e-15
    )


@pytest.mark.parametrize(
    "kwargs",
    [
        {"duty_factor": 1.0},
        {"apex_ratio": 0.0},
        {"step_length_max_x_m": -0.1},
        {"step_length_transition_x_m": 0.5},
        {"load_unload_time_s": 1.0},
        {"heading_step_transition_rad": 1.0},
    ],
)
def test_bad_parameters_raise_config_error(kwargs):
    with pytest.raises(ConfigError, match=next(iter(kwargs)).split("_")[0]):
        SteppingParams(**kwargs)
