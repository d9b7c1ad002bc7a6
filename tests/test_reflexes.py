"""Reflex triggers on synthetic force and swing histories (Section V), and slip detection on a synthetic
sliding foot: the detector alone, and the crawl planner fed synthetic state histories (the sliding foot's
friction cone passed to the trunk controller, reset at its next touchdown)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from quadcrawl.config import ControllerParams, SlipParams, StepReflexParams
from quadcrawl.estimation.terrain_plane import terrain_frame
from quadcrawl.interface import Command
from quadcrawl.planning.crawl import CrawlPlanner
from quadcrawl.planning.state_machine import Phase
from quadcrawl.planning.swing import StepReflexTrajectory
from quadcrawl.reflexes.slip import estimate_friction, slipping
from quadcrawl.reflexes.step_reflex import StepReflex, TrunkLift, frontal_impact, held_foot, retraction_angle
from synthetic import synthetic_state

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
        # measured on the 22 deg ramp (t = 9.05 s): a hind foot 7 cm in the air, 52 ms into a fast swing; its
        # own acceleration reads as 66 N backwards in the torque-based estimate and it lags by 5 cm
        (
            [-64.0, -4.0, -16.0],
            [0.25, 0.3, 0.067],
            [0.297, 0.3, 0.066],
            [-0.22, -0.12, 2.02],
            [1.04, 0.11, 1.84],
            "a free leg's inertia: the foot flies with its reference",
        ),
    ],
)
def test_frontal_impact_rejects(grf, foot, ref, vel, ref_vel, why) -> None:
    assert not _impact(grf, foot, ref, vel, ref_vel), why


def test_frontal_impact_of_a_foot_that_bounces_off_a_riser() -> None:
    """Measured on stairs-blind (t = 5.08 s): the foot thrown back off the riser's face, far off its reference."""
    assert _impact([-96.0, -21.0, 19.0], [0.966, -0.277, 0.032], [1.0, -0.253, 0.025], [-1.4, -0.86, -2.48],
                   [0.29, -0.01, -0.52])  # fmt: skip


def test_frontal_impact_follows_the_swing_plane_sideways() -> None:
    """Omni-directional: walking sideways (+y), the swing frame's X axis is +y and the cone turns with it."""
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # swing X axis = world +y
    assert _impact([0.0, -120.0, 0.0], [0, 0.10, 0], [0, 0.15, 0], R=R)
    assert not _impact([-120.0, 0.0, 0.0], [0, 0.10, 0], [0, 0.15, 0], R=R)


# Measured on a degraded-map flight (stairs course 7, t = 18.2 s, before the held reflex): a front foot 4 cm before
# a riser, 0.14 s into a fast rise in a swing frame tilted 18 deg up the flight; the foot is stopped on the riser's
# face, 9.5 cm under its reference and 6 cm *ahead* of it (the tilted frame moved the reference back), 775 N mostly
# down on it. The velocities are rounded from the positions 50 ms apart.
HELD = dict(
    grf=np.array([-382.0, 145.0, -659.0]),
    foot_pos=np.array([1.598, 0.334, 0.252]),
    foot_ref=np.array([1.537, 0.328, 0.347]),
    foot_vel=np.array([0.05, 0.0, 0.05]),
    foot_ref_vel=np.array([-0.1, 0.0, 1.9]),
)
R_UP_FLIGHT = np.column_stack(
    [[0.951, 0.015, 0.310], np.cross([-0.310, 0.0, 0.951], [0.951, 0.015, 0.310]), [-0.310, 0.0, 0.951]]
)


def test_a_foot_held_on_a_risers_face_is_no_frontal_impact_but_a_held_foot() -> None:
    h = HELD
    args = (h["grf"], R_UP_FLIGHT, h["foot_pos"], h["foot_ref"], 60.0, 60.0, 0.03, h["foot_vel"], h["foot_ref_vel"])
    assert not frontal_impact(*args)  # ahead of its reference along the swing X axis: Fig. 13's test misses it
    held = (h["grf"], h["foot_pos"], h["foot_ref"], h["foot_vel"], h["foot_ref_vel"], 60.0, 60.0, 0.03)
    assert held_foot(*held)
    # the reflex starts in swing-up with held_reflex (the default), not without it, nor in swing-down
    call = (h["grf"], R_UP_FLIGHT, h["foot_pos"], h["foot_ref"], h["foot_vel"], h["foot_ref_vel"])
    assert StepReflex(StepReflexParams()).check(0, True, *call)
    assert not StepReflex(StepReflexParams(held_reflex=False)).check(0, True, *call)
    down = StepReflex(StepReflexParams())
    assert not down.check(0, False, *call) and not down.pending[0]


@pytest.mark.parametrize(
    ("change", "why"),
    [
        (dict(foot_vel=np.array([-0.1, 0.0, 1.6])), "the foot rises with its reference: a free leg"),
        (dict(foot_ref_vel=np.array([0.0, 0.0, 0.1])), "the reference barely moves"),
        (dict(grf=np.array([-30.0, 0.0, -40.0])), "under the force threshold"),
        (dict(grf=np.array([-300.0, 0.0, 100.0])), "a force that does not oppose the rise"),
        (dict(foot_ref=np.array([1.598, 0.334, 0.27])), "the foot 2 cm under its reference: within the lag"),
        # measured on stairs course 0 (t = 64.39 s) on the way down: a front foot dragged along the tread 0.2 s into
        # its swing, the ground's support on it; about v_ref it lies in the cone and lags 3.8 cm
        (
            dict(
                grf=np.array([-81.0, -28.0, 133.0]),
                foot_pos=np.array([4.666, 0.433, 0.175]),
                foot_ref=np.array([4.713, 0.439, 0.238]),
                foot_vel=np.array([0.52, 0.05, 0.0]),
                foot_ref_vel=np.array([2.2, -0.1, -0.31]),
            ),
            "a foot dragged along a tread: the ground pushes it up, the reference does not rise",
        ),
        (dict(foot_ref_vel=np.array([1.8, 0.0, 0.6])), "a reference moving mostly forward: Fig. 13's own case"),
        (dict(grf=np.array([-600.0, 0.0, 60.0])), "a force that pushes the foot up"),
        # the 22 deg ramp's free hind leg (test_frontal_impact_rejects): its inertia, 66 N, while it flies
        (
            dict(
                grf=np.array([-64.0, -4.0, -16.0]),
                foot_pos=np.array([0.25, 0.3, 0.067]),
                foot_ref=np.array([0.297, 0.3, 0.066]),
                foot_vel=np.array([-0.22, -0.12, 2.02]),
                foot_ref_vel=np.array([1.04, 0.11, 1.84]),
            ),
            "a free leg's inertia",
        ),
    ],
)
def test_held_foot_rejects(change, why) -> None:
    h = {**HELD, **change}
    args = (h["grf"], h["foot_pos"], h["foot_ref"], h["foot_vel"], h["foot_ref_vel"], 60.0, 60.0, 0.03)
    assert not held_foot(*args), why


def test_a_lift_off_transient_is_no_held_foot_at_the_default_lag() -> None:
    """Measured on wheelbarrow's ramp (t = 38.98 s, before held_lag_m): a front foot at its lift-off, its reference
    rising at 2 m/s, the leg's own acceleration (500 N, down) in the torque-based force and 3.1 cm of lag. At
    lag_m (3 cm) it started a reflex, five in the run, and the robot fell; the default held_lag_m rejects it and
    still takes the seed-7 held foot (9.8 cm of lag)."""
    lift_off = dict(
        grf=np.array([-88.0, -67.0, -498.0]),
        foot_pos=np.array([3.165, -0.235, 0.898]),
        foot_ref=np.array([3.164, -0.235, 0.929]),
        foot_vel=np.array([0.16, -0.08, 0.29]),
        foot_ref_vel=np.array([0.06, 0.0, 2.06]),
    )
    lag = StepReflexParams().held_lag_m
    for case, held in ((lift_off, False), (HELD, True)):
        args = (case["grf"], case["foot_pos"], case["foot_ref"], case["foot_vel"], case["foot_ref_vel"])
        assert held_foot(*args, 60.0, 60.0, 0.03)  # at Fig. 13's lag both count
        assert held_foot(*args, 60.0, 60.0, lag) is held
        assert StepReflex(StepReflexParams()).check(0, True, case["grf"], R_UP_FLIGHT, *args[1:]) is held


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


def test_step_reflex_trajectory_near_a_riser_backs_off_and_lands_past_it() -> None:
    """A riser hit right after lift-off (r_x ~ 0): the retraction still goes back by back_min, the foothold is
    moved to past_obstacle beyond the impact point, and no touchdown is taken before half of that is passed."""
    R = np.eye(3)
    foot_now = np.array([0.96, -0.17, 0.05])
    target = np.array([1.00, -0.17, 0.02])  # the blind foothold: on the riser's edge
    traj = StepReflexTrajectory(foot_now, target, R, 0.005, 0.12, 0.6, 0.15, back_min=0.04, past_obstacle=0.08)
    p_up, _, _ = traj.reference(traj.t_retract - 1e-12)
    np.testing.assert_allclose(p_up, foot_now + [-0.04, 0.0, 0.12], atol=1e-9)
    np.testing.assert_allclose(traj.p_tg, [0.96 + 0.08, -0.17, 0.02], atol=1e-12)
    np.testing.assert_allclose(traj.reference(0.6)[0], traj.p_tg, atol=1e-9)
    x_clear = traj.reference(traj.t_clear)[0][0]
    assert x_clear == pytest.approx(0.96 + 0.04, abs=1e-6)
    assert not traj.touchdown_allowed(traj.t_clear - 1e-3, 0.0)
    assert traj.touchdown_allowed(traj.t_clear + 1e-3, 0.0)
    # a foothold already far enough beyond the impact is kept
    far = StepReflexTrajectory(foot_now, target + [0.2, 0, 0], R, 0.005, 0.12, 0.6, 0.15, 0.04, 0.08)
    np.testing.assert_allclose(far.p_tg, target + [0.2, 0, 0], atol=1e-12)


def test_slip_detection_on_a_synthetic_sliding_foot() -> None:
    """A stance foot sliding at 0.5 m/s is slipping; one at rest or bouncing at 5 cm/s is not."""
    rng = np.random.default_rng(3)
    assert slipping(np.array([0.5, 0.0, 0.0]), 0.25)
    assert not slipping(np.zeros(3), 0.25)
    assert not any(slipping(v, 0.25) for v in rng.normal(0.0, 0.03, (100, 3)))
    # the four feet at once, as the planner asks
    np.testing.assert_array_equal(
        slipping(np.array([[0.5, 0, 0], [0, 0, 0], [0, 0.2, 0.2], [0.1, 0, 0]]), 0.25), [True, False, True, False]
    )


def test_friction_estimate_is_the_tangential_over_normal_force() -> None:
    n = np.array([0.0, 0.0, 1.0])
    assert estimate_friction(np.array([30.0, 40.0, 100.0]), n, 0.1, 1.0) == pytest.approx(0.5)
    assert estimate_friction(np.array([5.0, 0.0, 100.0]), n, 0.1, 1.0) == pytest.approx(0.1)  # clipped low
    assert estimate_friction(np.array([50.0, 0.0, -1.0]), n, 0.2, 1.0) == pytest.approx(0.2)  # no normal force
    tilted = np.array([math.sin(0.2), 0.0, math.cos(0.2)])
    f = 100.0 * tilted + 35.0 * np.array([math.cos(0.2), 0.0, -math.sin(0.2)])
    assert estimate_friction(f, tilted, 0.1, 1.0) == pytest.approx(0.35)


# -- the crawl planner's slip detection on synthetic state histories -------------------------------------------

RH = 3  # the first swing leg of the default sequence (RH, RF, LH, LF)
HIPS = np.array([[0.37, 0.21, 0.0], [0.37, -0.21, 0.0], [-0.37, 0.21, 0.0], [-0.37, -0.21, 0.0]])
FEET0 = np.array([[0.37, 0.33, 0.0], [0.37, -0.33, 0.0], [-0.37, 0.33, 0.0], [-0.37, -0.33, 0.0]])
COM0 = np.array([0.0, 0.0, 0.52])
DT = 1.0 / 250.0  # the trunk controller's period [s]
SLOPE = math.radians(20.0)  # a local slope under RH, rising along +x, that the (flat) plane fit cannot see
N_SLOPE = np.array([-math.sin(SLOPE), 0.0, math.cos(SLOPE)])
DOWNHILL = np.array([-math.cos(SLOPE), 0.0, -math.sin(SLOPE)])


def _crawl_with_a_sliding_foot(
    params: ControllerParams,
    leg: int,
    slide_ticks: tuple[int, int],
    speed: float,
    mu,
    direction: np.ndarray = DOWNHILL,
    loaded: bool = True,
):
    """Crawl on synthetic states where ``leg`` slides down the local slope at ``speed`` [m/s] with Coulomb
    friction ``mu`` during the trunk ticks ``slide_ticks`` (first, last + 1); every other foot is still and
    carries a vertical 200 N. ``direction`` (unit, 3) moves the foot another way instead; with ``loaded``
    False the moving foot carries no force and its contact flag is off meanwhile. Returns the planner and, per
    tick, (phase, swing leg, PlannerOutput)."""
    planner = CrawlPlanner(params, HIPS)
    planner.reset(COM0, 0.0, FEET0)
    feet = FEET0.copy()
    fn = 200.0
    history = []
    for k in range(1500):
        vel = np.zeros((4, 3))
        grf = np.tile([0.0, 0.0, fn], (4, 1))
        moving = slide_ticks[0] <= k < slide_ticks[1]
        if moving:
            vel[leg] = speed * np.asarray(direction)
            feet[leg] += vel[leg] * DT
            # Coulomb: at the cone's boundary, against the sliding
            grf[leg] = fn * N_SLOPE - mu * fn * DOWNHILL if loaded else 0.0
        st = synthetic_state(k * DT, feet, vel, grf, COM0)
        if moving and not loaded:
            contacts = st.contacts.copy()
            contacts[leg] = False
            st = dataclasses.replace(st, contacts=contacts)
        out = planner.update(k * DT, st, Command(0.1))
        history.append((planner.phase, planner.sm.swing_leg, out))
    return planner, history


def test_slip_sets_the_sliding_foots_cone_until_its_touchdown() -> None:
    """A stance foot sliding down a local 20 deg slope during the first body motion: one slip; the trunk
    controller gets that foot's normal estimated from the sliding (the slope's, the plane says vertical) and
    mu from the same cone, the other feet keep the plane's; the foot swings with the plane's normal again and
    after its touchdown both are back to the defaults."""
    params = ControllerParams(slip=SlipParams(enabled=True, estimate_normal=True))
    mu_true = 0.78  # 0.8 x 0.78 = 0.62: above the slip.mu_min floor
    planner, history = _crawl_with_a_sliding_foot(params, RH, (10, 30), 0.4, mu_true)
    assert planner.reflexes["slip"] == 1
    assert history[5][0] is Phase.MOVE_BODY and history[40][0] is Phase.MOVE_BODY
    out = history[40][2]  # after the detection, the same body motion
    np.testing.assert_allclose(out.normals[RH], N_SLOPE, atol=1e-9)
    for leg in (0, 1, 2):
        np.testing.assert_allclose(out.normals[leg], [0.0, 0.0, 1.0], atol=1e-12)  # the plane through FEET0
    assert out.mu[RH] == pytest.approx(params.slip.mu_factor * mu_true)
    np.testing.assert_allclose(out.mu[:RH], params.friction_mu)
    # the override holds through the unload ramp; the swinging foot gets the plane's normal
    unload = [o for ph, sw, o in history if ph is Phase.UNLOAD and sw == RH]
    swing = [o for ph, sw, o in history if ph is Phase.SWING and sw == RH]
    assert unload and swing
    np.testing.assert_allclose(unload[0].normals[RH], N_SLOPE, atol=1e-9)
    assert not swing[0].stance[RH]
    np.testing.assert_allclose(swing[0].normals[RH], swing[0].normals[0], atol=1e-12)
    # touchdown (LOAD of RH): the default friction and the plane's normal again
    load = [o for ph, sw, o in history if ph is Phase.LOAD and sw == RH]
    assert load
    assert load[0].mu[RH] == pytest.approx(params.friction_mu)
    np.testing.assert_allclose(load[0].normals[RH], load[0].normals[0], atol=1e-12)
    assert not planner.slipped[RH]


def test_slip_without_the_normal_estimate_takes_mu_about_the_plane() -> None:
    """``slip.estimate_normal = false``: every foot keeps the plane's normal, and mu is the GRF's
    tangential/normal ratio about it (the cone the trunk controller uses), scaled and floored."""
    params = ControllerParams(slip=SlipParams(enabled=True, estimate_normal=False))
    planner, history = _crawl_with_a_sliding_foot(params, RH, (10, 30), 0.4, 0.7)
    assert planner.reflexes["slip"] == 1
    out = history[40][2]
    np.testing.assert_allclose(out.normals, np.tile([0.0, 0.0, 1.0], (4, 1)), atol=1e-12)
    f = 200.0 * N_SLOPE - 0.7 * 200.0 * DOWNHILL
    assert estimate_friction(f, out.normals[RH], 0.0, 10.0) < 0.5 * 0.7  # about the vertical: much less than 0.7
    ratio = estimate_friction(f, out.normals[RH], params.slip.mu_min, params.friction_mu)
    assert out.mu[RH] == pytest.approx(max(params.slip.mu_factor * ratio, params.slip.mu_min))


@pytest.mark.parametrize(
    ("slide_ticks", "speed", "why"),
    [
        ((10, 13), 0.5, "a 12 ms bounce: shorter than slip.ticks"),
        ((10, 20), 0.3, "a 1.2 cm stick-slip chatter: less than slip.min_slide_m"),
        ((10, 30), 0.2, "slower than slip.speed_mps"),
    ],
)
def test_no_slip_for_bounces_chatter_or_creep(slide_ticks, speed, why) -> None:
    params = ControllerParams(slip=SlipParams(enabled=True, estimate_normal=True))
    planner, history = _crawl_with_a_sliding_foot(params, RH, slide_ticks, speed, 0.7)
    assert planner.reflexes["slip"] == 0, why
    assert all(np.allclose(o.normals, o.normals[0]) and np.allclose(o.mu, params.friction_mu) for _, _, o in history)


@pytest.mark.parametrize(
    ("direction", "loaded", "why"),
    [
        ((0.0, 0.0, -1.0), True, "a foot pressed into the ground: it moves along the normal, not on the ground"),
        ((0.6, 0.0, -0.8), False, "a lifted foot set down again, falling forward: no load"),
        ((-1.0, 0.0, 0.0), False, "a foot dragged back in the air: no load"),
    ],
)
def test_no_slip_for_a_foot_that_moves_off_the_ground_or_unloaded(direction, loaded, why) -> None:
    """Only a loaded foot that slides in the terrain plane is slipping: 0.5 m/s for 80 ms (4 cm) along the
    normal, or anywhere without load, is not (a1's front feet, lifted by the trunk's rocking while a hind leg
    swings and set down again, gave 38 slips in 53 s on flat ground)."""
    params = ControllerParams(slip=SlipParams(enabled=True, estimate_normal=True))
    planner, history = _crawl_with_a_sliding_foot(params, RH, (10, 30), 0.5, 0.7, np.array(direction), loaded)
    assert planner.reflexes["slip"] == 0, why
    # the same motion on the ground under load is one
    planner, _ = _crawl_with_a_sliding_foot(params, RH, (10, 30), 0.5, 0.7, np.array([-1.0, 0.0, 0.0]))
    assert planner.reflexes["slip"] == 1


def test_slip_detection_off_changes_nothing() -> None:
    params = ControllerParams(slip=SlipParams(enabled=False, estimate_normal=True))
    planner, history = _crawl_with_a_sliding_foot(params, RH, (10, 30), 0.4, 0.7)
    assert planner.reflexes["slip"] == 0
    assert all(np.allclose(o.mu, params.friction_mu) for _, _, o in history)


def test_trunk_lift_rises_at_its_rate_to_the_room_the_stance_legs_leave() -> None:
    """The rise after a reflex at a joint limit: lift_speed_mps * (t - t0) up to min(lift_m, room), then held;
    one per body motion; none without room or with lift_m = 0; ended by the body motion."""
    p = StepReflexParams(lift_m=0.07, lift_speed_mps=0.3)
    lift = TrunkLift(p)
    assert lift.offset(1.0) == 0.0 and lift.rate(1.0) == 0.0 and not lift.active
    assert lift.start(2.0, room_m=0.2)
    assert lift.offset(2.1) == pytest.approx(0.03) and lift.rate(2.1) == pytest.approx(0.3)
    assert lift.offset(2.5) == pytest.approx(0.07) and lift.rate(2.5) == 0.0  # up after 0.07 / 0.3 s, then held
    assert not lift.start(2.6, room_m=0.2) and lift.count == 1  # one at a time
    lift.end()
    assert lift.offset(2.7) == 0.0 and not lift.active
    assert lift.start(3.0, room_m=0.04) and lift.offset(4.0) == pytest.approx(0.04)  # the stance legs' room
    lift.end()
    assert not lift.start(5.0, room_m=0.0) and lift.count == 2
    assert not TrunkLift(StepReflexParams(lift_m=0.0)).start(0.0, room_m=0.2)
