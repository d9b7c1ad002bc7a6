"""Reflex triggers on synthetic force and swing histories (Section V), and slip detection on a synthetic
sliding foot."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadcrawl.estimation.terrain_plane import terrain_frame
from quadcrawl.reflexes.slip import estimate_friction, slipping
from quadcrawl.reflexes.step_reflex import StepReflexTrajectory, frontal_impact, retraction_angle

R_FLAT = np.eye(3)  # swing frame = world on flat ground, walking along +x
ARGS = dict(threshold_n=60.0, cone_deg=60.0, lag_m=0.03)


def _impact(grf, foot, ref, vel=None, ref_vel=None, R=R_FLAT) -> bool:
    return frontal_impact(
        np.asarray(grf, float),
        R,
        np.asarray(foot, float),
        np.asarray(ref, float),
        foot_vel=None if vel is None else np.asarray(vel, float),
        foot_ref_vel=None if ref_vel is None else np.asarray(ref_vel, float),
        **ARGS,
    )


def test_frontal_impact_in_the_cone_with_the_foot_held_back_triggers() -> None:
    # The obstacle pushes the foot back and a little down; the foot is 5 cm behind its reference and stopped.
    assert _impact([-120.0, 0.0, -30.0], [0.10, 0, 0.05], [0.15, 0, 0.06], [0.02, 0, 0], [0.8, 0, 0.1])


@pytest.mark.parametrize(
    ("grf", "foot", "ref", "vel", "ref_vel", "why"),
    [
        ([-40.0, 0.0, 0.0], [0.10, 0, 0], [0.15, 0, 0], None, None, "below the force threshold"),
        ([0.0, 0.0, 150.0], [0.10, 0, 0], [0.15, 0, 0], None, None, "a vertical ground force: a touchdown"),
        ([-60.0, 0.0, 130.0], [0.10, 0, 0], [0.15, 0, 0], None, None, "65 deg from the backward axis: outside"),
        ([-120.0, 0.0, 0.0], [0.14, 0, 0], [0.15, 0, 0], None, None, "the foot follows its reference"),
        ([-120.0, 0.0, 0.0], [0.10, 0, 0], [0.15, 0, 0], [0.7, 0, 0], [0.8, 0, 0], "the foot moves freely"),
        ([-120.0, 0.0, 0.0], [0.10, 0, 0], [0.15, 0, 0], [0.0, 0, 0], [0.05, 0, 0], "reference barely moving"),
    ],
)
def test_frontal_impact_rejects(grf, foot, ref, vel, ref_vel, why) -> None:
    assert not _impact(grf, foot, ref, vel, ref_vel), why


def test_frontal_impact_follows_the_swing_plane_sideways() -> None:
    """Omni-directional: walking sideways (+y), the swing frame's X axis is +y and the cone turns with it."""
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # swing X axis = world +y
    assert _impact([0.0, -120.0, 0.0], [0, 0.10, 0], [0, 0.15, 0], R=R)
    assert not _impact([-120.0, 0.0, 0.0], [0, 0.10, 0], [0, 0.15, 0], R=R)


def test_retraction_angle_closed_form() -> None:
    assert retraction_angle(0.1, 0.1) == pytest.approx(math.pi / 4)
    assert retraction_angle(0.0, 0.12) == pytest.approx(math.pi / 2)  # missed reflex: straight up
    assert retraction_angle(0.3, 0.1) == pytest.approx(math.atan2(0.1, 0.3))


@pytest.mark.parametrize("slope_deg", [0.0, 15.0])
def test_step_reflex_trajectory_retracts_back_and_up_then_reaches_the_target(slope_deg: float) -> None:
    a = math.radians(slope_deg)
    R = terrain_frame(np.array([-math.sin(a), 0.0, math.cos(a)]), np.array([1.0, 0.0, 0.0]))
    foot_now = np.array([0.20, 0.30, 0.05])
    target = np.array([0.45, 0.30, 0.02])
    r_x, r_z, T = 0.12, 0.12, 0.5
    traj = StepReflexTrajectory(foot_now, target, R, r_x, r_z, T, search_speed=0.15)
    p0, v0, searching = traj.reference(0.0)
    np.testing.assert_allclose(p0, foot_now, atol=1e-12)
    np.testing.assert_allclose(v0, 0.0, atol=1e-12)
    assert not searching
    p_up, v_up, _ = traj.reference(traj.t_retract - 1e-12)
    np.testing.assert_allclose(p_up, foot_now + R @ np.array([-r_x, 0.0, r_z]), atol=1e-9)  # along alpha_rfx
    np.testing.assert_allclose(v_up, 0.0, atol=1e-6)
    assert traj.alpha == pytest.approx(math.atan2(r_z, r_x))
    p_end, v_end, _ = traj.reference(T)
    np.testing.assert_allclose(p_end, target, atol=1e-9)
    np.testing.assert_allclose(v_end, 0.0, atol=1e-9)
    # touchdown is only accepted in the forward part; the searching motion goes on after T (eq. 22)
    assert not traj.touchdown_allowed(0.5 * traj.t_retract, 0.5)
    assert traj.reference(T + 0.2)[2] is True


def test_slip_detection_on_a_synthetic_sliding_foot() -> None:
    """A stance foot sliding at 0.5 m/s is slipping; one at rest or bouncing at 5 cm/s is not."""
    rng = np.random.default_rng(3)
    assert slipping(np.array([0.5, 0.0, 0.0]), 0.25)
    assert not slipping(np.zeros(3), 0.25)
    assert not any(slipping(v, 0.25) for v in rng.normal(0.0, 0.03, (100, 3)))


def test_friction_estimate_is_the_tangential_over_normal_force() -> None:
    n = np.array([0.0, 0.0, 1.0])
    assert estimate_friction(np.array([30.0, 40.0, 100.0]), n, 0.1, 1.0) == pytest.approx(0.5)
    assert estimate_friction(np.array([5.0, 0.0, 100.0]), n, 0.1, 1.0) == pytest.approx(0.1)  # clipped low
    assert estimate_friction(np.array([50.0, 0.0, -1.0]), n, 0.2, 1.0) == pytest.approx(0.2)  # no normal force
    tilted = np.array([math.sin(0.2), 0.0, math.cos(0.2)])
    f = 100.0 * tilted + 35.0 * np.array([math.cos(0.2), 0.0, -math.sin(0.2)])
    assert estimate_friction(f, tilted, 0.1, 1.0) == pytest.approx(0.35)
