"""Body motion phase (Section III, Figs. 4 and 6): the CoM and trunk-orientation targets of the next move,
computed from the *actual* state at touchdown, and their quintic trajectories.

- CoM target: projected into the future support triangle (the three legs that stay down while the next
  leg swings), at distance ``d`` from the middle of the diagonal edge, towards the triangle's inside
  (Fig. 6 right); lifted to the robot height h_r above the terrain plane with the slope scaling of eq. (2).
- Orientation target: roll and pitch of the terrain plane, yaw aligned with the average line of the
  ipsilateral feet (Fig. 4 right).
- Trajectories: quintics with zero boundary velocity and acceleration (Section III), timed so that their peak
  acceleration keeps the ground reaction force inside the friction cone about the terrain normal (ours:
  :func:`friction_limited_duration`).
- Reach (ours): the CoM target is drawn back towards the CoM where the legs could not carry the trunk there
  within their actuators' torques (:func:`reachable_fraction`). Section VII: "the kinematic limits at the HFE
  joints are likely to be hit during the *body motion* phase"; a front leg left behind on a stair's tread
  ends the move with its foot a third of a metre behind its hip and its HFE joint at its stop, and its share
  of the weight asks more torque than its actuator has.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadcrawl.estimation.terrain_plane import PlaneFit
from quadcrawl.mathx.polygon import stability_margin
from quadcrawl.mathx.quintic import Quintic
from quadcrawl.mathx.rotations import rpy_matrix_from_sincos
from quadcrawl.planning.state_machine import sequence_for_quadrant
from quadcrawl.robot.model import LegKinematics

__all__ = [
    "QUINTIC_PEAK_ACCELERATION",
    "BodyMotion",
    "friction_limited_acceleration",
    "friction_limited_duration",
    "com_target_on_slope",
    "diagonal_legs",
    "euler_rates_to_omega",
    "euler_to_omega_dot",
    "robot_height",
    "inside_triangle",
    "barycentric_shares",
    "lift_room_shift",
    "reachable_fraction",
    "stable_fraction",
    "support_triangle_target",
    "yaw_from_ipsilateral_feet",
]

GRAVITY = 9.81  # [m/s^2]
QUINTIC_PEAK_ACCELERATION = 10.0 / math.sqrt(3.0)
"""Peak |s''| T^2 of the rest-to-rest quintic s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 (at tau = 1/2 -+ sqrt(3)/6):
a move of length D in time T peaks at 5.77 D / T^2 [-]."""
SLOWEST_BODY_MOTION = 4.0
"""Ours: a friction-limited body motion lasts at most this many times its nominal duration [-] (where even
standing still is outside the cone, no duration helps)."""

# Leg indices in quadcrawl's order LEGS = (LF, RF, LH, RH).
LF, RF, LH, RH = 0, 1, 2, 3
_DIAGONAL_OF = {LF: RH, RH: LF, RF: LH, LH: RF}


def diagonal_legs(swing_leg: int) -> tuple[int, int]:
    """The two legs that form the diagonal edge of the support triangle left when ``swing_leg`` lifts
    (the legs adjacent to it: e.g. RF and LH for RH), ordered (front, hind)."""
    opposite = _DIAGONAL_OF[swing_leg]
    pair = tuple(sorted(i for i in range(4) if i not in (swing_leg, opposite)))
    return pair[0], pair[1]


def support_triangle_target(feet_xy: np.ndarray, swing_leg: int, d: float) -> np.ndarray:
    """Projected CoM target (2,) [m] inside the future support triangle (Fig. 6 right).

    feet_xy (4, 2) [m] feet positions (world X, Y), ``swing_leg`` the next leg to swing, ``d`` [m] the
    distance from the middle of the diagonal edge, along the edge's normal towards the third foot.
    """
    a, b = diagonal_legs(swing_leg)
    third = _DIAGONAL_OF[swing_leg]
    pa, pb, pc = feet_xy[a], feet_xy[b], feet_xy[third]
    mid = 0.5 * (pa + pb)
    edge = pb - pa
    normal = np.array([-edge[1], edge[0]])
    norm = np.linalg.norm(normal)
    if norm < 1e-9:  # degenerate (feet on top of each other): go towards the third foot
        towards = pc - mid
        n = np.linalg.norm(towards)
        return mid if n < 1e-9 else mid + d * towards / n
    normal /= norm
    if normal @ (pc - mid) < 0:
        normal = -normal
    return inside_triangle(mid + d * normal, np.array([pa, pb, pc]), d)


def inside_triangle(point: np.ndarray, tri: np.ndarray, margin: float) -> np.ndarray:
    """``point`` (2,) [m] moved to the nearest point at least ``margin`` [m] inside every edge of the
    triangle ``tri`` (3, 2) (its incentre where the triangle is too small for that margin).

    Ours: the target of Fig. 6 is ``d`` from the diagonal, but where the feet make a skewed triangle (a
    front foot far ahead on a stair, the other caught behind its riser) it can lie on or beyond another
    edge, and the trunk falls over that edge once the swing leg lifts.
    """
    a, b, c = tri
    la, lb, lc = (float(np.hypot(*(q - r))) for q, r in ((b, c), (c, a), (a, b)))  # sides opposite a, b, c
    perimeter = la + lb + lc
    if perimeter < 1e-9:
        return a.copy()
    incentre = (la * a + lb * b + lc * c) / perimeter
    e1, e2 = b - a, c - a
    area2 = abs(float(e1[0] * e2[1] - e1[1] * e2[0]))
    r = area2 / perimeter  # inradius
    if r <= margin:
        return incentre
    inset = incentre + (tri - incentre) * ((r - margin) / r)  # the triangle of the points >= margin inside
    return _closest_in_triangle(np.asarray(point, dtype=float), inset)


def stable_fraction(start: np.ndarray, end: np.ndarray, tri: np.ndarray, depth: float, iterations: int = 12) -> float:
    """The least share s in [0, 1] of the way from ``start`` to ``end`` (2,) [m] from which on the point lies at
    least ``depth`` [m] inside the triangle ``tri`` (3, 2), its :func:`~quadcrawl.mathx.polygon.stability_margin`
    (1 when ``end`` itself does not)."""
    start, end = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    if stability_margin(end, tri) < depth:
        return 1.0
    if stability_margin(start, tri) >= depth:
        return 0.0
    lo, hi = 0.0, 1.0  # the depth is concave along the segment: outside at lo, deep enough at hi
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if stability_margin(start + mid * (end - start), tri) >= depth:
            hi = mid
        else:
            lo = mid
    return hi


def barycentric_shares(point: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """(3,) the shares of a vertical load at ``point`` (2,) [m] carried by the corners of the triangle ``tri``
    (3, 2) in static equilibrium (its barycentric coordinates; negative ones, outside the triangle, set to
    zero and the rest scaled to sum to one)."""
    a, b, c = (np.asarray(v, dtype=float) for v in tri)
    e1, e2, r = b - a, c - a, np.asarray(point, dtype=float) - a
    det = float(e1[0] * e2[1] - e1[1] * e2[0])
    if abs(det) < 1e-12:
        return np.full(3, 1.0 / 3.0)
    wb = float(r[0] * e2[1] - r[1] * e2[0]) / det
    wc = float(e1[0] * r[1] - e1[1] * r[0]) / det
    w = np.maximum([1.0 - wb - wc, wb, wc], 0.0)
    return w / w.sum()


def reachable_fraction(
    kinematics: LegKinematics,
    q_now: np.ndarray,
    feet: np.ndarray,
    legs: list[int],
    com: np.ndarray,
    com_tg: np.ndarray,
    R_tg: np.ndarray,
    com_in_base: np.ndarray,
    zmp_offset: np.ndarray,
    weight_n: float,
    fraction: float,
    s_min: float = 0.0,
    iterations: int = 8,
) -> float:
    """The share s in [``s_min``, 1] of the move from ``com`` to ``com_tg`` (3,) [m] after which the support legs
    ``legs`` (three leg indices) still carry the trunk within ``fraction`` of their actuators' torques (ours).

    At s the trunk stands with its CoM at com + s (com_tg - com) and the target orientation ``R_tg`` (3, 3)
    (world from base); ``com_in_base`` (3,) [m] is the CoM in the base frame. The feet ``feet`` (4, 3) [m]
    (world) stay where they are and the legs follow by inverse kinematics from ``q_now`` (12,). The legs carry
    the weight ``weight_n`` [N] vertically in the static shares of the point com - ``zmp_offset`` (2,) in their
    triangle (:func:`barycentric_shares`); a leg's torques are J^T R^T f. A pose is within reach when every
    support leg's foot is reached (1 mm) and its torques stay within ``fraction`` of the limits. s = 1 when the
    whole move is; else the largest s found by bisection at which the legs are loaded no further past
    ``fraction`` than at ``s_min`` (a leg already past it is not made worse).
    """
    limits = kinematics.robot.torque_limits
    move = np.asarray(com_tg, dtype=float) - com
    feet = np.asarray(feet, dtype=float)
    tri = feet[legs, :2]
    offset = R_tg @ com_in_base
    rows = [3 * i + k for i in legs for k in range(3)]

    def excess(s: float) -> float:
        c = com + s * move
        res = kinematics.inverse((feet - (c - offset)) @ R_tg, q_now)
        if not bool(np.all(res.residual[legs] < 1e-3)):
            return math.inf
        shares = barycentric_shares(c[:2] - zmp_offset, tri)
        f_base = np.outer(shares * weight_n, R_tg[2])  # (3, 3) the vertical loads in the base frame (R^T f)
        tau = np.einsum("lji,lj->li", res.jacobians[legs], f_base).reshape(-1)  # J^T R^T f per leg
        return max(float((np.abs(tau) / limits[rows]).max()) - fraction, 0.0)

    if excess(1.0) == 0.0:
        return 1.0
    allowed = excess(s_min)
    if allowed == math.inf:  # not even the least move is within reach: the planner's own target stands
        return 1.0
    lo, hi = s_min, 1.0
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if excess(mid) <= allowed + 1e-9:
            lo = mid
        else:
            hi = mid
    return lo


def lift_room_shift(
    kinematics: LegKinematics,
    q_now: np.ndarray,
    feet: np.ndarray,
    leg: int,
    point: np.ndarray,
    com_tg: np.ndarray,
    R_tg: np.ndarray,
    com_in_base: np.ndarray,
    direction: np.ndarray,
    tri: np.ndarray,
    depth_m: float,
    max_shift_m: float,
    iterations: int = 8,
) -> float:
    """[m] how far the CoM target ``com_tg`` (3,) must move along ``direction`` (3,) for the leg ``leg`` to reach
    ``point`` (3,) [m] (world) with the trunk there at the orientation ``R_tg`` (ours; README, room to lift over a
    riser). The shift is measured horizontally: the target moves by shift * ``direction`` with direction's xy
    scaled to a unit vector (its z, scaled alike, the rise per metre: along a terrain plane, say).

    The other feet stay at ``feet`` (4, 3) [m]; the legs follow by inverse kinematics from ``q_now`` (12,), the
    joint box included: a point past a joint's stop is out of reach. ``com_in_base`` (3,) [m] is the CoM in the
    base frame. The move is at most ``max_shift_m``, and no farther than keeps the CoM (its xy) ``depth_m`` inside
    the support triangle ``tri`` (3, 2) (its :func:`~quadcrawl.mathx.polygon.stability_margin`). Returns 0 when
    the point is reached at ``com_tg``, the least shift found by bisection that reaches it, or the largest allowed
    shift when none does (the nearest the trunk may come)."""
    u = np.array(direction, dtype=float)
    norm = float(np.hypot(u[0], u[1]))
    if norm < 1e-9:
        return 0.0
    u /= norm
    offset = R_tg @ com_in_base
    targets = np.asarray(feet, dtype=float).copy()
    targets[leg] = point

    def reached(shift: float) -> bool:
        base = com_tg + shift * u - offset
        res = kinematics.inverse((targets - base) @ R_tg, q_now)
        return bool(res.residual[leg] < 1e-3)

    def stable(shift: float) -> bool:
        return stability_margin((com_tg + shift * u)[:2], tri) >= depth_m

    if reached(0.0):
        return 0.0
    if not stable(0.0):
        return 0.0  # the target itself is shallow: no room to move it
    # the largest stable shift (the depth is concave along the line)
    allowed = max_shift_m if stable(max_shift_m) else _bracket(stable, 0.0, max_shift_m, iterations)[0]
    if allowed <= 0.0 or not reached(allowed):
        return allowed
    return _bracket(reached, 0.0, allowed, iterations)[1]  # the least shift that reaches the point


def _bracket(test, a: float, b: float, iterations: int) -> tuple[float, float]:
    """Bisection of [a, b] where ``test(a) != test(b)``: the last (a, b), a on a's side, b on b's."""
    side_a = test(a)
    for _ in range(iterations):
        mid = 0.5 * (a + b)
        if test(mid) == side_a:
            a = mid
        else:
            b = mid
    return a, b


def _closest_in_triangle(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """The point of the (non-degenerate) triangle ``tri`` (3, 2) closest to ``p`` (2,)."""
    a, b, c = tri
    cross = float((b - a)[0] * (c - a)[1] - (b - a)[1] * (c - a)[0])
    sign = 1.0 if cross > 0 else -1.0
    if all(sign * float((q - o)[0] * (p - o)[1] - (q - o)[1] * (p - o)[0]) >= 0.0 for o, q in ((a, b), (b, c), (c, a))):
        return p.copy()  # inside
    best, best_d2 = p, math.inf
    for o, q in ((a, b), (b, c), (c, a)):
        e = q - o
        s = min(max(float((p - o) @ e) / float(e @ e), 0.0), 1.0)
        x = o + s * e
        d2 = float((p - x) @ (p - x))
        if d2 < best_d2:
            best, best_d2 = x, d2
    return best


def yaw_from_ipsilateral_feet(feet: np.ndarray, travel_quadrant: int = 0, origins: np.ndarray | None = None) -> float:
    """Target yaw [rad] (Fig. 4 right): the heading of v_avg, the mean of the hind-to-front lines of the
    left (LH->LF) and the right (RH->RF) feet, in the world X-Y plane.

    Ours, for travel in another quadrant (1 left, 2 backward, 3 right: quarter turns counter-clockwise), the
    rule in the frame of travel: "front", "hind", "left" and "right" are the legs' places seen facing the way the
    robot goes (to the left: LH, RH, LF, RF), and the trunk's yaw is v_avg's heading less the quarter turns.
    Sideways, the robot's own lines tilt while one pair has stepped and the other not, and the trunk swung
    10-16 deg either way of the heading in 40 s at 0.05-0.1 m/s; the lines across the travel stay parallel.

    Ours, ``origins`` (4, 2) [m]: the point each foot is taken from (none: the world's origin). The planner
    takes the feet from the CoM's path across the travel for a diagonal set-point
    (:meth:`~quadcrawl.planning.crawl.CrawlPlanner._path_across`): in a crawl each foot is placed from where the
    CoM stood at its own lift-off, and the lines through the feet carry the CoM's path between lift-offs."""
    xy = feet[:, :2] if origins is None else feet[:, :2] - origins
    q = travel_quadrant % 4
    if q == 0:
        v = (xy[LF] - xy[LH]) + (xy[RF] - xy[RH])
        return float(np.arctan2(v[1], v[0]))
    lf, rf, lh, rh = sequence_for_quadrant((LF, RF, LH, RH), q)  # the legs at those places, facing the travel
    v = (xy[lf] - xy[lh]) + (xy[rf] - xy[rh])
    yaw = float(np.arctan2(v[1], v[0])) - 0.5 * math.pi * q
    return (yaw + math.pi) % (2.0 * math.pi) - math.pi


def robot_height(feet_stance: np.ndarray, com: np.ndarray, normal: np.ndarray) -> float:
    """Eq. (1): the robot height h_r [m], distance of the CoM from the terrain plane along its normal,
    averaged over the stance feet (c_st, 3) [m] (world frame)."""
    return float(np.mean((com - feet_stance) @ normal))


def com_target_on_slope(proj_xy: np.ndarray, plane: PlaneFit, height: float) -> np.ndarray:
    """Eq. (2): CoM target (3,) [m] above the projected target ``proj_xy`` (2,): the point of the terrain
    plane under it, raised by h_r / cos(alpha) along e_z, alpha the angle between e_z and n_t."""
    z_plane = plane.height_at(float(proj_xy[0]), float(proj_xy[1]))
    cos_alpha = float(plane.normal[2])  # eq. (2): cos(alpha) = e_z^T n_t
    return np.array([proj_xy[0], proj_xy[1], z_plane + height / cos_alpha])


def friction_limited_acceleration(direction: np.ndarray, normal: np.ndarray, mu: float) -> float:
    """The largest a [m/s^2] such that the total ground force m (g e_z + lam u) stays inside the friction cone
    |f_t| <= mu f_n about the unit terrain ``normal`` (3,) for every lam in [-a, a]; ``direction`` (3,) the line u
    along which the CoM accelerates (either sense: a rest-to-rest motion speeds up and slows down). 0 when even
    standing still is outside the cone (a slope steeper than atan(mu)).

    With the feet on one plane the cones add up to one cone about its normal, so this is the condition on the
    summed GRFs. Closed forms: flat ground, u horizontal: a = mu g; a slope alpha, u along its fall line:
    a = g (mu cos(alpha) - sin(alpha))."""
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    u = np.asarray(direction, dtype=float)
    length = float(np.linalg.norm(u))
    gn = GRAVITY * float(n[2])
    g_t = GRAVITY * (np.array([0.0, 0.0, 1.0]) - n[2] * n)  # gravity's reaction: m g e_z = m (gn n + g_t)
    if gn <= 0.0 or float(g_t @ g_t) > (mu * gn) ** 2:
        return 0.0
    if length < 1e-12:
        return math.inf
    u = u / length
    un = float(u @ n)
    u_t = u - un * n
    # |g_t + lam u_t|^2 <= mu^2 (gn + lam un)^2 and gn + lam un >= 0:  qa lam^2 + 2 qb lam + qc <= 0
    qa = float(u_t @ u_t) - mu * mu * un * un
    qb = float(g_t @ u_t) - mu * mu * gn * un
    qc = float(g_t @ g_t) - mu * mu * gn * gn  # < 0: standing is inside
    bound = math.inf
    for sense in (1.0, -1.0):  # the first root in each sense of lam
        a2, b1 = qa, sense * qb  # lam = sense x, x >= 0: qa x^2 + 2 b1 x + qc <= 0
        if abs(a2) < 1e-12:
            root = -qc / (2.0 * b1) if b1 > 0 else math.inf
        else:
            disc = b1 * b1 - a2 * qc
            root = (-b1 + math.sqrt(disc)) / a2 if disc >= 0.0 else math.inf
            if root < 0.0:
                root = math.inf  # opens away from this sense: no bound
        if sense * un < 0.0:  # the normal force vanishes at gn + lam un = 0
            root = min(root, gn / abs(un))
        bound = min(bound, root)
    return bound


def friction_limited_duration(displacement: np.ndarray, normal: np.ndarray, mu: float, duration: float) -> float:
    """The duration [s] of a rest-to-rest quintic move by ``displacement`` (3,) [m]: the nominal ``duration``
    [s], or longer where its peak acceleration QUINTIC_PEAK_ACCELERATION |d| / T^2 would take the ground force
    outside the friction cone of coefficient ``mu`` about the terrain ``normal`` (3,) (ours; the paper times
    body motions from the gait alone). At most SLOWEST_BODY_MOTION times ``duration``."""
    length = float(np.linalg.norm(displacement))
    a_max = friction_limited_acceleration(displacement, normal, mu)
    if length < 1e-9 or a_max == math.inf:
        return duration
    if a_max <= 0.0:
        return SLOWEST_BODY_MOTION * duration
    needed = math.sqrt(QUINTIC_PEAK_ACCELERATION * length / a_max)
    return min(max(duration, needed), SLOWEST_BODY_MOTION * duration)


def _omega_and_omega_dot(
    cp: float, sp: float, cy: float, sy: float, rpy_dot: list[float], rpy_ddot: list[float]
) -> tuple[list[float], list[float]]:
    """`euler_rates_to_omega` and `euler_to_omega_dot` at once, on plain floats (the per-tick path of
    `BodyMotion.reference`): omega = E(rpy) rpy_dot, omega_dot = E rpy_ddot + Edot rpy_dot, with
    E = [[cy cp, -sy, 0], [sy cp, cy, 0], [-sp, 0, 1]]; (cp, sp, cy, sy) the cosines and sines of pitch and yaw."""
    rd, pd, yd = rpy_dot
    rdd, pdd, ydd = rpy_ddot
    omega = [cy * cp * rd - sy * pd, sy * cp * rd + cy * pd, -sp * rd + yd]
    # Edot = [[-cy sp pd - sy cp yd, -cy yd, 0], [-sy sp pd + cy cp yd, -sy yd, 0], [-cp pd, 0, 0]]
    omega_dot = [
        (cy * cp * rdd - sy * pdd) + ((-cy * sp * pd - sy * cp * yd) * rd - cy * yd * pd),
        (sy * cp * rdd + cy * pdd) + ((-sy * sp * pd + cy * cp * yd) * rd - sy * yd * pd),
        (-sp * rdd + ydd) + (-cp * pd * rd),
    ]
    return omega, omega_dot


def euler_rates_to_omega(rpy: np.ndarray, rpy_dot: np.ndarray) -> np.ndarray:
    """World-frame angular velocity (3,) [rad/s] of ZYX Euler angles (roll, pitch, yaw) moving at rpy_dot."""
    return np.array(_euler_kinematics(rpy, rpy_dot, (0.0, 0.0, 0.0))[0])


def euler_to_omega_dot(rpy: np.ndarray, rpy_dot: np.ndarray, rpy_ddot: np.ndarray) -> np.ndarray:
    """World-frame angular acceleration (3,) [rad/s^2]: d/dt (E(rpy) rpy_dot) = E rpy_ddot + Edot rpy_dot."""
    return np.array(_euler_kinematics(rpy, rpy_dot, rpy_ddot)[1])


def _euler_kinematics(rpy, rpy_dot, rpy_ddot) -> tuple[list[float], list[float]]:
    """:func:`_omega_and_omega_dot` from the angles themselves (array-likes (3,))."""
    _, pitch, yaw = (float(v) for v in rpy)
    return _omega_and_omega_dot(
        math.cos(pitch),
        math.sin(pitch),
        math.cos(yaw),
        math.sin(yaw),
        [float(v) for v in rpy_dot],
        [float(v) for v in rpy_ddot],
    )


@dataclass
class BodyMotion:
    """Quintic CoM (3-D) and Euler-angle (roll, pitch, yaw) trajectories of one move-body phase."""

    com: Quintic
    rpy: Quintic

    def __post_init__(self) -> None:
        self._final: tuple | None = None  # (com, rpy, reference) once both quintics have ended: a constant

    @classmethod
    def plan(
        cls,
        com_now: np.ndarray,
        rpy_now: np.ndarray,
        com_target: np.ndarray,
        rpy_target: np.ndarray,
        duration: float,
    ) -> BodyMotion:
        """Rest-to-rest quintics from the actual CoM and orientation to the targets in ``duration`` [s].
        The target yaw is unwrapped to the nearest equivalent of the current yaw."""
        tgt = np.array(rpy_target, dtype=float)
        tgt[2] = rpy_now[2] + (tgt[2] - rpy_now[2] + np.pi) % (2 * np.pi) - np.pi
        return cls(Quintic.rest_to_rest(com_now, com_target, duration), Quintic.rest_to_rest(rpy_now, tgt, duration))

    def reference(self, t: float) -> tuple[np.ndarray, ...]:
        """(com, com_vel, com_acc, R_des, omega, omega_dot) at phase time t [s] (world frame)."""
        com, rpy = self.com, self.rpy
        if t >= com.duration and t >= rpy.duration:  # both at rest at their targets: computed once, copied
            final = self._final
            if final is None or final[0] is not com or final[1] is not rpy:
                final = self._final = (com, rpy, self._reference(t))
            c, cd, cdd, R, w, wd = final[2]
            return c.copy(), cd.copy(), cdd.copy(), R.copy(), w.copy(), wd.copy()
        return self._reference(t)

    def _reference(self, t: float) -> tuple[np.ndarray, ...]:
        c, cd, cdd = self.com.eval_floats(t)
        (roll, pitch, yaw), ed, edd = self.rpy.eval_floats(t)
        cr, sr = math.cos(roll), math.sin(roll)
        cp, sp = math.cos(pitch), math.sin(pitch)
        cy, sy = math.cos(yaw), math.sin(yaw)
        R = rpy_matrix_from_sincos(cr, sr, cp, sp, cy, sy)  # Rz(yaw) Ry(pitch) Rx(roll)
        w, wd = _omega_and_omega_dot(cp, sp, cy, sy, ed, edd)
        return np.array(c), np.array(cd), np.array(cdd), R, np.array(w), np.array(wd)

    def reschedule(self, t_now: float, duration_new: float) -> None:
        """Time rescheduling (Section IV-D): the remaining motion ends at ``duration_new`` [s] instead and the
        new polynomials pass through the current point."""
        self.com = self.com.reschedule(t_now, duration_new)
        self.rpy = self.rpy.reschedule(t_now, duration_new)
