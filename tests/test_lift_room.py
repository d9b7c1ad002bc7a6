"""Room to lift over a riser (ours, ``vision.stair_lift_room``; README, stair mode): the nose a foot before a
higher riser must pass, against the map's geometry; the trunk's move that brings that point within the leg's
joints, against the inverse kinematics it is defined by (reached there, not a centimetre sooner, the CoM kept
inside the support triangle); the planner's use of it, forward and backward; and the stairs courses crossed
backwards whose falls it removed."""

from __future__ import annotations

import numpy as np
import pytest

from quadcrawl.config import ControllerParams
from quadcrawl.controller import build_controller
from quadcrawl.interface import Command, MapView
from quadcrawl.mathx.polygon import stability_margin
from quadcrawl.planning.body_motion import lift_room_shift
from quadcrawl.planning.crawl import CrawlPlanner
from quadcrawl.planning.stairs import riser_lift_point
from quadcrawl.robot.model import LegKinematics, RobotModel
from synthetic import synthetic_state
from synthetic_map import GridMap, stairs_profile
from test_vision_stepping import crawl_on

LF, RF, LH, RH = 0, 1, 2, 3
R_FOOT, MARGIN, FLAT = 0.02, 0.05, 0.025
KW = {"foot_radius_m": R_FOOT, "look_ahead_m": 0.30, "flat_m": FLAT, "margin_m": MARGIN}


@pytest.fixture(scope="module")
def kin() -> LegKinematics:
    return LegKinematics(RobotModel())


def _fine(x0: float, rise: float, direction: int = 1) -> GridMap:
    """A flight of 45 cm treads from ``x0`` along +x on a 1 cm grid (cells centred on multiples of 1 cm)."""
    return GridMap(stairs_profile(x0, rise, 0.45, 3, direction), x_range=(-2.0, 2.0), resolution=0.01)


def test_the_lift_point_is_one_radius_before_the_riser_and_the_margin_over_its_nose() -> None:
    foot = np.array([0.20, 0.1, R_FOOT])  # on the ground, 6.5 cm before a 16 cm riser at x = 0.285
    p = riser_lift_point(foot, np.array([1.0, 0.0]), _fine(0.285, 0.16), **KW)
    assert p is not None
    assert p[0] == pytest.approx(0.285 - R_FOOT, abs=0.011)  # the map's cells and samples are 1 cm
    assert p[1] == pytest.approx(0.1)
    assert p[2] == pytest.approx(0.16 + R_FOOT + MARGIN)
    on_tread = np.array([0.50, -0.2, 0.16 + R_FOOT])  # standing on the first tread: the next riser at 0.735
    p = riser_lift_point(on_tread, np.array([1.0, 0.0]), _fine(0.285, 0.16), **KW)
    assert p is not None and p[0] == pytest.approx(0.735 - R_FOOT, abs=0.011)
    assert p[2] == pytest.approx(0.32 + R_FOOT + MARGIN)
    # a flight falling along +x from x = -0.5 (its risers at -0.5, -0.05, 0.4), climbed along -x from its foot
    foot = np.array([0.45, 0.0, -0.48 + R_FOOT])
    backwards = riser_lift_point(foot, np.array([-1.0, 0.0]), _fine(-0.5, 0.16, -1), **KW)
    assert backwards is not None and backwards[0] == pytest.approx(0.4 + R_FOOT, abs=0.011)
    assert backwards[2] == pytest.approx(-0.32 + R_FOOT + MARGIN)


def test_no_lift_point_on_level_or_falling_ground_beyond_the_look_ahead_or_off_the_map() -> None:
    foot = np.array([0.20, 0.0, R_FOOT])
    ahead = np.array([1.0, 0.0])
    assert riser_lift_point(foot, ahead, GridMap(lambda x, y: 0.0 * x), **KW) is None
    assert riser_lift_point(foot, ahead, _fine(0.285, 0.16, -1), **KW) is None  # a step down
    assert riser_lift_point(foot, ahead, _fine(0.55, 0.16), **KW) is None  # 35 cm ahead: past 0.30
    assert riser_lift_point(foot, ahead, _fine(0.285, 0.02), **KW) is None  # within the level tolerance
    unknown = GridMap(stairs_profile(0.285, 0.16, 0.45, 3), resolution=0.01, unknown=lambda x, y: x > 0.25)
    assert riser_lift_point(foot, ahead, unknown, **KW) is None
    assert riser_lift_point(foot, np.zeros(2), _fine(0.285, 0.16), **KW) is None


def _stance(kin: LegKinematics, behind_m: float, x: float = -0.03) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """HyQ level with its base 0.55 m up over (``x``, -0.08) (-0.03: 8 cm inside the triangle of RF, LH, RH at
    their default places about the origin; 0.03: of LF, RF, RH), LF's foot ``behind_m`` behind its own: joints
    (12,), feet (4, 3) on the ground, CoM (3,) (the base origin)."""
    p = ControllerParams()
    q0 = np.array([*p.posture_front, *p.posture_front, *p.posture_hind, *p.posture_hind])
    com = np.array([x, -0.08, 0.55])
    feet = kin.foot_positions(q0) + [0.0, 0.0, 0.55]
    feet[:, 2] = R_FOOT
    feet[LF, 0] -= behind_m
    return kin.inverse(feet - com, q0).q, feet, com


def _reached(kin, q, feet, leg, point, com) -> bool:
    targets = feet.copy()
    targets[leg] = point
    res = kin.inverse(targets - com, q)
    lo, hi = kin.robot.joint_lower, kin.robot.joint_upper
    return bool(res.residual[leg] < 1e-3 and np.all(res.q >= lo - 1e-9) and np.all(res.q <= hi + 1e-9))


def test_the_trunk_moves_back_as_little_as_lets_the_foot_reach_the_nose(kin) -> None:
    q, feet, com = _stance(kin, 0.15)  # LF 15 cm back, 3 cm before a 16 cm riser: its HFE would pass the stop
    point = riser_lift_point(feet[LF], np.array([1.0, 0.0]), _fine(feet[LF, 0] + 0.05, 0.16), **KW)
    tri = feet[[RF, LH, RH], :2]
    back = np.array([-1.0, 0.0, 0.0])
    args = (kin, q, feet, LF, point, com, np.eye(3), np.zeros(3), back, tri, 0.03)
    assert not _reached(kin, q, feet, LF, point, com)
    shift = lift_room_shift(*args, 0.10)
    assert 0.02 < shift < 0.10  # 6.9 cm measured
    assert _reached(kin, q, feet, LF, point, com + shift * back)
    assert not _reached(kin, q, feet, LF, point, com + (shift - 0.005) * back)  # bisection to 0.4 mm of 10 cm
    assert stability_margin((com + shift * back)[:2], tri) >= 0.03
    assert lift_room_shift(*args, 0.03) == pytest.approx(0.03)  # not room enough: as far as allowed
    near = riser_lift_point(feet[RF], np.array([1.0, 0.0]), _fine(feet[RF, 0] + 0.05, 0.16), **KW)
    assert lift_room_shift(kin, q, feet, RF, near, com, np.eye(3), np.zeros(3), back, tri, 0.03, 0.10) == 0.0
    shallow = np.array([0.02, -0.02, 0.55])  # 2.8 cm from the diagonal RF-LH: no room to move
    assert stability_margin(shallow[:2], tri) < 0.03
    assert lift_room_shift(kin, q, feet, LF, point, shallow, np.eye(3), np.zeros(3), back, tri, 0.03, 0.10) == 0.0


def test_the_triangle_stops_the_move_short_of_the_room_asked(kin) -> None:
    q, feet, com = _stance(kin, 0.25)  # 25 cm back: the hip must come 10 cm back and more
    point = riser_lift_point(feet[LF], np.array([1.0, 0.0]), _fine(feet[LF, 0] + 0.05, 0.16), **KW)
    tri = feet[[RF, LH, RH], :2]
    left = np.array([0.0, 1.0, 0.0])
    shift = lift_room_shift(kin, q, feet, LF, point, com, np.eye(3), np.zeros(3), left, tri, 0.05, 1.0)
    # sideways (+y) the triangle's edge LH-RF is met first: the largest stable shift, to the bisection's 4 mm
    assert shift > 0.0 and stability_margin((com + [0.0, shift, 0.0])[:2], tri) == pytest.approx(0.05, abs=4e-3)


def _planner_before_a_riser(kin: LegKinematics, leg: int, quadrant: int, params: ControllerParams | None = None):
    """A planner about to swing ``leg``, travelling in ``quadrant`` (0 forward, 2 backward), the leg's foot 15 cm
    back along the travel from its default place and 3 cm before a 16 cm riser, stair mode on, the full map."""
    robot = kin.robot
    pl = build_controller(params or ControllerParams(), robot=robot).planner
    sign = 1.0 if quadrant == 0 else -1.0
    q, feet, com = _stance(kin, 0.0, -0.03 * sign)
    feet[leg, 0] -= sign * 0.15
    q = kin.inverse(feet - com, q).q
    st = synthetic_state(0.0, feet, np.zeros((4, 3)), np.tile([0.0, 0.0, 200.0], (4, 1)), com)
    st = type(st)(**{**st.__dict__, "q": q})
    pl.reset(st.com, 0.0, feet)
    pl.travel_quadrant = quadrant
    pl.sm.sequence = tuple(s for s in (leg, *[i for i in range(4) if i != leg]))
    pl.sm.index = 0
    x0 = feet[leg, 0] + sign * (R_FOOT + 0.03)
    up = stairs_profile(sign * x0, 0.16, 0.45, 3)  # rising along the travel from x0

    def profile(x, y):
        return up(sign * x, y)

    pl._map = MapView(GridMap(profile, x_range=(-2.0, 2.0), resolution=0.01), "full")
    pl.stairs_active = True
    return pl, st


@pytest.mark.parametrize(("leg", "quadrant"), [(LF, 0), (LH, 2)])
def test_the_planner_moves_the_body_target_back_before_a_leg_that_must_lift_over_a_riser(kin, leg, quadrant) -> None:
    """Forward a front leg, backward a hind leg leads up a flight; the target moves back against the travel by
    lift_room_shift's amount, the counter counts it. Off, or not in stair mode, the target stands."""
    pl, st = _planner_before_a_riser(kin, leg, quadrant)
    assert pl.sm.swing_leg == leg
    com_tg = st.com.copy()
    moved = pl._room_to_lift(st, com_tg, np.eye(3))
    travel = np.array([1.0, 0.0, 0.0]) if quadrant == 0 else np.array([-1.0, 0.0, 0.0])
    shift = float((com_tg - moved) @ travel)
    assert 0.02 < shift <= ControllerParams().vision.stair_lift_shift_max_m + 1e-9
    assert moved[1] == pytest.approx(com_tg[1]) and moved[2] == pytest.approx(com_tg[2])  # level plane: height kept
    assert pl.vision_counts["lift_room_shifts"] == 1
    off = ControllerParams.from_table({"vision": {"stair_lift_room": False}})
    pl_off, st_off = _planner_before_a_riser(kin, leg, quadrant, off)
    assert np.array_equal(pl_off._room_to_lift(st_off, com_tg, np.eye(3)), com_tg)
    pl_off, st_off = _planner_before_a_riser(kin, leg, quadrant)
    pl_off.stairs_active = False
    assert np.array_equal(pl_off._room_to_lift(st_off, com_tg, np.eye(3)), com_tg)
    assert pl_off.vision_counts["lift_room_shifts"] == 0


def test_hyqs_com_stands_ahead_of_its_hips_centre() -> None:
    """The README's reason why a flight climbed backwards needs the rule more than one climbed forwards: at the
    default posture HyQ's CoM (Pinocchio's) stands 3.9 cm ahead of its hips' centre, so the body motion, which
    places the CoM in the support triangle, leaves the hind hips ~8 cm farther ahead of it walking backwards than
    the front hips walking forwards."""
    import pinocchio as pin

    robot = RobotModel()
    p = ControllerParams()
    q = np.array([*p.posture_front, *p.posture_front, *p.posture_hind, *p.posture_hind])
    com = pin.centerOfMass(robot.model, robot.model.createData(), robot.q_pin(np.zeros(3), np.array([0, 0, 0, 1.0]), q))
    ahead = float(com[0] - robot.hips_in_base[:, 0].mean())
    assert ahead == pytest.approx(0.039, abs=1e-3)


def _stair_lifts(monkeypatch, params: ControllerParams | None = None) -> list[tuple[bool, float, float]]:
    """Every stair-mode body motion of :func:`crawl_on` (HyQ's kinematics) climbing backwards at 0.1 m/s up a
    flight of 16 cm x 45 cm steps whose next swing's foot stands before a riser: (the riser's lift point reached
    at the final CoM target, the target's shift back [m], its depth in the support triangle [m])."""
    kin = LegKinematics(RobotModel())
    up = stairs_profile(0.6, 0.16, 0.45, 4)
    m = GridMap(lambda x, y: up(-x, y), x_range=(-3.5, 1.5), resolution=0.02)  # rising along -x from -0.6
    room = CrawlPlanner._room_to_lift
    seen: list[tuple[bool, float, float]] = []

    def room_recorded(pl, st, com_tg, R_tg):
        out = room(pl, st, com_tg, R_tg)
        if pl.stairs_active:
            leg = pl.sm.swing_leg
            vp = pl.p.vision
            point = riser_lift_point(st.feet_pos[leg], pl._travel_axis(st), pl._map.height_map,
                                     foot_radius_m=pl.foot_radius, look_ahead_m=pl.sp.step_length_max_x_m,
                                     flat_m=vp.flat_tol_m, margin_m=vp.clearance_margin_m)  # fmt: skip
            if point is not None:
                targets = st.feet_pos.copy()
                targets[leg] = point
                res = kin.inverse((targets - out) @ R_tg, st.q)  # the CoM is the base here
                tri = st.feet_pos[[i for i in range(4) if i != leg], :2]
                seen.append((bool(res.residual[leg] < 1e-3), float(np.linalg.norm(out[:2] - com_tg[:2])),
                             stability_margin(out[:2], tri)))  # fmt: skip
        return out

    with monkeypatch.context() as mp:
        mp.setattr(CrawlPlanner, "_room_to_lift", room_recorded)
        crawl_on(m, "full", 30.0, params, Command(-0.1), kin)
    return seen


def test_every_leading_foot_before_a_riser_is_left_room_to_lift(monkeypatch) -> None:
    """Many times in one climb: every body motion before a swing from in front of a riser ends with the riser's
    nose within the leg's reach, or with the trunk moved back as far as it may go (10 cm, or the triangle's
    depth); without the rule some of them leave it out of reach."""
    depth, most = ControllerParams().body_reach_depth_m, ControllerParams().vision.stair_lift_shift_max_m
    seen = _stair_lifts(monkeypatch)
    moved = [s for s in seen if s[1] > 0.0]
    assert len(seen) >= 8 and len(moved) >= 4  # 20 and 6 measured
    for reached, shift, margin in seen:
        assert reached or shift == pytest.approx(most) or margin == pytest.approx(depth, abs=5e-3)
    off = _stair_lifts(monkeypatch, ControllerParams.from_table({"vision": {"stair_lift_room": False}}))
    assert sum(not reached for reached, _, _ in off) >= 2  # 7 of 20 measured


@pytest.mark.slow
def test_flights_climbed_backwards_with_room_to_lift_the_leading_feet() -> None:
    """benchmarks/stairs_courses.py's courses 832 and 836 crossed backwards (`--travel backward`: five rises of
    15.0 cm and three of 15.7 cm, full map) fell on the first flight at 921dfae (30.7 s, 19.8 s): a hind foot that
    led the climb stood 2-6 cm before the next riser with its HFE at the stop, folding the knee drove it into the
    riser and the step reflex could not lift it. With ``vision.stair_lift_room`` both reach their goals (118.4 s and
    80.8 s measured)."""
    from seeded_runs import run_table, travelled
    from stairs_courses import stairs_course

    for seed in (832, 836):
        m = run_table(travelled(stairs_course(seed), "backward"))
        assert m["success"] is True and m["fell"] is False, (seed, m["warnings"])
