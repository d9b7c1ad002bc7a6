"""Heuristic stepping for the blind crawl (Section IV-A, eqs. 5-12), as pure functions.

Every vector here is in the horizontal frame H (footnote 9: the base origin and yaw, world roll/pitch),
positions measured from the base origin. The step lengths are the body displacement per cycle.

The paper gives no numeric values for these parameters; the defaults of `SteppingParams` are ours, sized
for HyQ's crawl (legs about 0.6 m long, hips 0.37 m ahead/behind and 0.21 m beside the base origin).

Reading of eq. (7): the printed ``G = Delta L''_x0 / (Delta L^max_x0 v_tr)`` is taken as
``G = Delta L^tr_x0 / (Delta L^max_x0 v_tr)``, the transition step named in the text. Then eq. (8) has
slope A G = 2 Delta L^tr / (pi v_tr) at zero speed and A atan(G v_tr) at v_tr, a little under
(2/pi) Delta L^tr; the cycle time at low speed (eq. 9's limit) is that slope, A G.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from quadcrawl.config import SteppingParams
from quadcrawl.errors import ConfigError

__all__ = [
    "StepPlan",
    "SteppingParams",
    "arctan_step_gains",
    "cycle_time",
    "default_step",
    "default_step_about_hip",
    "blind_foothold",
    "foothold_in_horizontal",
    "heading_step_at_hip",
    "phase_durations",
    "saturated_step_length",
    "stance_offset_for_hip",
    "step_about_foot",
]


def arctan_step_gains(step_max: float, step_transition: float, v_transition: float) -> tuple[float, float]:
    """A = 2 Delta L^max / pi (eq. 6) and G = Delta L^tr / (Delta L^max v_tr) (eq. 7, see module docstring)."""
    A = 2.0 * step_max / np.pi  # eq. (6)
    G = step_transition / (step_max * v_transition)  # eq. (7)
    return A, G


def saturated_step_length(v: float, step_max: float, step_transition: float, v_transition: float) -> float:
    """Delta L_0 = A atan(G v) (eq. 8): odd in v, slope A G at 0, saturating at +-step_max.

    Same units as step_max (e.g. [m] for v [m/s], [rad] for a yaw rate [rad/s]).
    """
    A, G = arctan_step_gains(step_max, step_transition, v_transition)
    return float(A * np.arctan(G * v))  # eq. (8)


def _component_cycle_time(v: float, step_max: float, step_transition: float, v_transition: float) -> float:
    """Delta L_0 / v, one term of eq. (9); at v = 0 its limit A G (the low-speed cycle time)."""
    A, G = arctan_step_gains(step_max, step_transition, v_transition)
    x = G * abs(v)
    if x < 1e-8:
        return float(A * G)
    return float(A * np.arctan(x) / abs(v))


def cycle_time(velocity_xy_mps: np.ndarray, yaw_rate_radps: float, params: SteppingParams) -> float:
    """T_cycle [s] = min(Delta L_x0 / v_x, Delta L_y0 / v_y, Delta H_0 / psi_dot) (eq. 9).

    Each ratio is even in its speed, decreasing with it, and tends to A G at zero speed, which is used
    there (so T_cycle is continuous in the set-point). Floored at params.cycle_time_min_s (ours).
    """
    vx, vy = np.asarray(velocity_xy_mps, dtype=float)
    p = params
    T = min(
        _component_cycle_time(vx, p.step_length_max_x_m, p.step_length_transition_x_m, p.transition_speed_x_mps),
        _component_cycle_time(vy, p.step_length_max_y_m, p.step_length_transition_y_m, p.transition_speed_y_mps),
        _component_cycle_time(
            yaw_rate_radps, p.heading_step_max_rad, p.heading_step_transition_rad, p.transition_yaw_rate_radps
        ),
    )  # eq. (9)
    return max(T, p.cycle_time_min_s)


def phase_durations(cycle_time_s: float, params: SteppingParams) -> tuple[float, float]:
    """(T_mb, T_sw) [s] = ((T_cycle - T_lu) D, (T_cycle - T_lu)(1 - D)) (Section IV-A, after eq. 9)."""
    free = float(cycle_time_s) - params.load_unload_time_s
    if free <= 0:
        raise ConfigError(
            f"stepping.cycle_time: {cycle_time_s!r} must exceed load_unload_time_s ({params.load_unload_time_s})"
        )
    return free * params.duty_factor, free * (1.0 - params.duty_factor)


@dataclass(frozen=True)
class StepPlan:
    """Output of F (eq. 5): step_xy (2,) [m] body displacement per cycle in H, heading_step [rad],
    cycle_time, move_body_time (T_mb), swing_time (T_sw) [s]."""

    step_xy: np.ndarray
    heading_step: float
    cycle_time: float
    move_body_time: float
    swing_time: float

    @property
    def rates(self) -> tuple[float, float, float]:
        """(vx [m/s], vy [m/s], yaw rate [rad/s]) the steps make at the cycle time: the set-point, or less
        where the cycle time is at its floor (``cycle_time_min_s``)."""
        T = self.cycle_time
        return float(self.step_xy[0]) / T, float(self.step_xy[1]) / T, self.heading_step / T


def default_step(velocity_xy_mps: np.ndarray, yaw_rate_radps: float, params: SteppingParams) -> StepPlan:
    """F(v^r_xy, psi_dot^r) of eq. (5): [Delta L_x0, Delta L_y0, Delta H_0, T_sw] and the timing.

    Each component comes from eq. (8), T_cycle from eq. (9), T_mb, T_sw from D and T_lu. Ours: a component
    whose own cycle time is longer than T_cycle is shortened to v T_cycle, so every component of the
    set-point is tracked at the common cycle (the paper says only that T_cycle is "adjusted to the
    minimum"); no component exceeds its eq. (8) value, hence none exceeds its maximum.
    """
    vx, vy = np.asarray(velocity_xy_mps, dtype=float)
    p = params
    T = cycle_time((vx, vy), yaw_rate_radps, p)
    raw = (
        (vx, saturated_step_length(vx, p.step_length_max_x_m, p.step_length_transition_x_m, p.transition_speed_x_mps)),
        (vy, saturated_step_length(vy, p.step_length_max_y_m, p.step_length_transition_y_m, p.transition_speed_y_mps)),
        (
            yaw_rate_radps,
            saturated_step_length(
                yaw_rate_radps, p.heading_step_max_rad, p.heading_step_transition_rad, p.transition_yaw_rate_radps
            ),
        ),
    )
    steps = [float(np.sign(L) * min(abs(L), abs(v) * T)) for v, L in raw]
    T_mb, T_sw = phase_durations(T, p)
    step_xy = np.array(steps[:2])
    step_xy.setflags(write=False)
    return StepPlan(step_xy, steps[2], T, T_mb, T_sw)


def heading_step_at_hip(heading_step_rad: float, hip_pos_in_h: np.ndarray) -> np.ndarray:
    """Delta L_h0 = E_xy ([0 0 Delta H_0]^T x x_hip) (eq. 10), (2,) [m].

    hip_pos_in_h (3,) [m] from the base origin to the swing leg's hip. This is the linearised (small-angle)
    displacement of the hip under a yaw of Delta H_0 about the base origin, as in the paper.
    """
    x_hip = np.asarray(hip_pos_in_h, dtype=float)
    return heading_step_rad * np.array([-x_hip[1], x_hip[0]])  # eq. (10): z x r = (-r_y, r_x)


def default_step_about_hip(step_xy_m: np.ndarray, heading_step_rad: float, hip_pos_in_h: np.ndarray) -> np.ndarray:
    """Default step about the hip, Delta L_bar_xy0 = Delta L_xy0 + Delta L_h0 (eq. 11), (2,) [m]."""
    return np.asarray(step_xy_m, dtype=float) + heading_step_at_hip(heading_step_rad, hip_pos_in_h)  # eq. (11)


def stance_offset_for_hip(hip_pos_in_h: np.ndarray, params: SteppingParams) -> np.ndarray:
    """off_xy (2,) [m] of eq. (12) for one leg (ours: signed by the hip's side, so positive values move
    the foot away from the base, front/hind by stance_offset_x_m and outward by stance_offset_y_m)."""
    x_hip = np.asarray(hip_pos_in_h, dtype=float)
    sx = 1.0 if x_hip[0] >= 0 else -1.0
    sy = 1.0 if x_hip[1] >= 0 else -1.0
    return np.array([sx * params.stance_offset_x_m, sy * params.stance_offset_y_m])


def step_about_foot(
    default_step_xy_m: np.ndarray,
    stance_offset_xy_m: np.ndarray,
    hip_pos_in_h: np.ndarray,
    foot_pos_in_h: np.ndarray,
) -> np.ndarray:
    """Delta L_xy = Delta L_bar_xy0 + E_xy (off_xy + x_hip - x_f) (eq. 12), (2,) [m]: the swing step from
    the actual foot position at lift-off. x_hip, x_f (3,) [m] from the base origin; off_xy (2,)."""
    x_hip = np.asarray(hip_pos_in_h, dtype=float)
    x_f = np.asarray(foot_pos_in_h, dtype=float)
    off = np.asarray(stance_offset_xy_m, dtype=float)
    return np.asarray(default_step_xy_m, dtype=float) + off + x_hip[:2] - x_f[:2]  # eq. (12)


def foothold_in_horizontal(
    step_xy_m: np.ndarray,
    heading_step_rad: float,
    hip_pos_in_h: np.ndarray,
    foot_pos_in_h: np.ndarray,
    params: SteppingParams,
) -> np.ndarray:
    """Target foothold XY (2,) [m] from the base origin in H: x_f + Delta L_xy (eqs. 10-12).

    Equal to x_hip + off_xy + Delta L_bar_xy0: the foot lands a full default step ahead of its hip
    (plus the stance offset), whatever it was at lift-off, which is why the paper refers the step to the hip.
    """
    L_bar = default_step_about_hip(step_xy_m, heading_step_rad, hip_pos_in_h)
    off = stance_offset_for_hip(hip_pos_in_h, params)
    dL = step_about_foot(L_bar, off, hip_pos_in_h, foot_pos_in_h)
    return np.asarray(foot_pos_in_h, dtype=float)[:2] + dL


def blind_foothold(
    plan: StepPlan,
    step_fraction: float,
    hip_pos_in_h: np.ndarray,
    foot_liftoff_in_h: np.ndarray,
    rise_along_plane: Callable[[float, float], float],
    params: SteppingParams,
) -> np.ndarray:
    """The blind foothold (3,) [m] in H of a leg lifting off at ``foot_liftoff_in_h`` (3,): eqs. (10)-(12) for
    XY, with the default step scaled by ``step_fraction`` (k; the paper's eq. (12) reads k = 1), and eq. (13)
    for Z: the step is taken *along* the terrain plane from the lift-off foot, so the foothold's height is the
    lift-off foot's plus the plane's rise over the step (``rise_along_plane(dx, dy)`` [m]), not the plane's
    own height there (the plane does not pass through a foot on a pallet).

    H's X and Y are horizontal; ``hip_pos_in_h`` (3,) [m] and the lift-off foot are from H's origin.
    """
    k = float(step_fraction)
    xy = foothold_in_horizontal(k * plan.step_xy, k * plan.heading_step, hip_pos_in_h, foot_liftoff_in_h, params)
    foot = np.asarray(foot_liftoff_in_h, dtype=float)
    dx, dy = float(xy[0] - foot[0]), float(xy[1] - foot[1])
    return np.array([xy[0], xy[1], foot[2] + rise_along_plane(dx, dy)])  # eq. (13): x_lo + p(T_sw)
