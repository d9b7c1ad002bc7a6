"""The metrics of a run (metrics.json) and its time-series log, measured by an observer of the closed loop.

The metrics come from the simulator's truth (what an observer of the experiment measures), never fed back to
the controller. Keys and meanings follow the contract (DESIGN.md, metrics.json): ``success`` means the goal
was reached before the duration without a fall (without a goal: no fall for the whole duration);
``distance_m`` is the trunk's progress along the course (+x); ``max_torque_ratio`` the largest |torque
demand| / limit on any tick; ``com_tracking_rms_m`` the RMS distance of the true CoM from the planned one and
``grf_tracking_rms_n`` the RMS error of the QP's forces against the true contact forces of fully loaded
stance feet, on trunk ticks; ``min_stability_margin_m`` the smallest distance of the CoM's projection to the
edge of the true stance feet's support polygon (three feet or more); ``controller_tick_us`` the controller's
cost over all ticks, ``trunk_tick_us`` over the trunk ticks (250 Hz) and ``impedance_tick_us`` over the
impedance-only ticks (1 kHz) alone, ``physics_step_us`` the physics step's, each {median, p99, max} [us];
``safe_stop`` null, or ``{t, signal, reason}`` when a sensor fault stopped the crawl (the controller's
``safe_stop``; then ``success`` is false); ``sensor_faults`` the faults the controller's checks saw (ridden
through or not), the first :data:`MAX_FAULTS_LISTED`; ``perception`` null when blind, else {mode,
map_error_rms_m, switches} (the controller's touchdown residuals of the map, auto's changes of layer);
``height_map_scan_us`` {median, p99, max} per scan and ``height_map_wall_share`` (the scans' wall time over the
closed loop's), null values without a height map.

The log holds one sample per trunk tick: t, com, com_des, base_pos, rpy, tau, grf_des, grf_true, contacts,
dist_force, and the external wrench at the CoM (force, torque; world): wrench_true (the disturbances' truth) and
wrench_est (the observer's estimate; NaN without an observer) (see :data:`SERIES`).

``disturbance {force_rms_error_n, torque_rms_error_nm}`` (scenarios with a disturbance): the RMS of the norm of
the observer's force and torque error against the true wrench at the robot's CoM, over the trunk ticks (None
without an observer).
"""

from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np

from quadcrawl.mathx.polygon import stability_margin
from quadcrawl.mathx.rotations import matrix_to_rpy, quat_xyzw_to_matrix, quat_xyzw_to_rpy
from quadcrawl.sim.loop import ClosedLoop, FallCheck, GoalCheck, Observer
from quadcrawl.sim.scenario import Scenario

__all__ = ["MAX_FAULTS_LISTED", "SERIES", "WALL_CLOCK_KEYS", "MetricsRecorder", "stats_us", "without_wall_clock"]

log = logging.getLogger(__name__)

# The per-tick torque ratio is reduced in blocks: one numpy reduction per block of ticks instead of three
# numpy calls per tick (the same floats: the elementwise |tau| / limit, then maxima).
_DEMAND_BLOCK_TICKS = 1000

MAX_FAULTS_LISTED = 20  # sensor faults listed in the metrics (a flapping sensor could give thousands)

SERIES = (
    "t", "com", "com_des", "base_pos", "rpy", "tau", "grf_des", "grf_true", "contacts", "dist_force",
    "wrench_true", "wrench_est",
)  # fmt: skip

# The metrics.json keys measured by the wall clock (they differ between two runs of the same scenario and seed);
# every other key is a function of the scenario and its seed alone, bit for bit (docs/metrics.md).
WALL_CLOCK_KEYS = frozenset(
    {
        "wall_time_s",
        "realtime_factor",
        "controller_tick_us",
        "trunk_tick_us",
        "impedance_tick_us",
        "physics_step_us",
        "height_map_scan_us",
        "height_map_wall_share",
    }
)


def stats_us(samples: list[float]) -> dict[str, float | None]:
    """{median, p99, max} [us] of durations [s] (None each when there are none), rounded to 0.01 us."""
    if not samples:
        return {"median": None, "p99": None, "max": None}
    a = np.asarray(samples) * 1e6
    return {
        "median": round(float(np.median(a)), 2),
        "p99": round(float(np.percentile(a, 99)), 2),
        "max": round(float(a.max()), 2),
    }


def without_wall_clock(metrics: dict[str, Any]) -> dict[str, Any]:
    """``metrics`` without its :data:`WALL_CLOCK_KEYS`: what two runs of the same scenario and seed must share."""
    return {key: value for key, value in metrics.items() if key not in WALL_CLOCK_KEYS}


class MetricsRecorder(Observer):
    """Measures a run of ``scenario`` for metrics.json and the log. ``fall`` and ``goal`` are the run's fall
    and goal checks (observers of the same loop), read at its end. After the run: ``metrics`` (the dict of
    metrics.json) and ``series`` (the log, name -> array with one row per trunk tick)."""

    def __init__(self, scenario: Scenario, fall: FallCheck, goal: GoalCheck) -> None:
        self.scenario = scenario
        self.fall = fall
        self.goal = goal
        self.metrics: dict[str, Any] = {}
        self.series: dict[str, np.ndarray] = {}

    def on_start(self, loop: ClosedLoop) -> None:
        self._world, self._ctrl = loop.world, loop.controller
        self._inv_limits = 1.0 / self._ctrl.limits
        self._demands = np.empty((_DEMAND_BLOCK_TICKS, 12))  # this block's torque demands [Nm], one row a tick
        self._n_demands = 0
        self._disturbed = bool(self.scenario.disturbance)
        self._start_xy = loop.world.start_pos[:2].copy()
        self._max_ratio = 0.0
        self._saturated_ticks = 0
        self._qp_failures = 0
        self._com_err2: list[float] = []
        self._grf_err2: list[float] = []
        self._margins: list[float] = []
        self._series: dict[str, list] = {k: [] for k in SERIES}

    def on_tick(self, loop: ClosedLoop) -> None:
        n = self._n_demands
        self._demands[n] = self._ctrl.tau_demand
        self._n_demands = n + 1
        if n + 1 == _DEMAND_BLOCK_TICKS:
            self._reduce_demands()
        if loop.trunk:
            self._trunk_tick(loop.tau)
        return None

    def _reduce_demands(self) -> None:
        """Fold the buffered ticks' torque demands into the largest |demand| / limit and the saturated ticks."""
        n, self._n_demands = self._n_demands, 0
        ratios = (np.abs(self._demands[:n]) * self._inv_limits).max(axis=1)  # (n,) one per tick
        # a tick whose ratio is NaN counts for neither (fmax skips NaN; NaN > 1 is False)
        self._max_ratio = float(np.fmax.reduce(ratios, initial=self._max_ratio))
        self._saturated_ticks += int((ratios > 1.0).sum())

    def _trunk_tick(self, tau: np.ndarray) -> None:
        world, ctrl = self._world, self._ctrl
        # the truth an observer needs, read directly (cheaper than a whole TruthState)
        base_pos, foot_force = world.base_pos_in_world(), world.foot_forces_in_world()
        com = world.com_in_world()
        plan, out = ctrl.plan, ctrl.trunk_out
        dcom = plan.trunk.com_pos - com
        self._com_err2.append(float(dcom.dot(dcom)))
        # fully loaded stance feet, on plain floats (cheaper than numpy's calls for four legs; the same sums)
        legs = [
            i
            for i, (s_i, l_i) in enumerate(zip(plan.stance.tolist(), plan.load_scale.tolist(), strict=True))
            if s_i and l_i > 0.999
        ]
        if legs:
            e = (out.grf - foot_force).tolist()
            for i in legs:
                ex, ey, ez = e[i]
                self._grf_err2.append(ex * ex + ey * ey + ez * ez)  # ((x + y) + z): numpy's row sum of three
            if len(legs) >= 3:
                self._margins.append(stability_margin(com[:2], world.feet_pos_in_world()[legs, :2]))
        self._qp_failures += out.qp_status not in ("optimal", "solved")
        s = self._series
        s["t"].append(world.time)
        s["com"].append(com)
        s["com_des"].append(plan.trunk.com_pos.copy())
        s["base_pos"].append(base_pos)
        s["rpy"].append(quat_xyzw_to_rpy(world.base_quat_xyzw()))
        s["tau"].append(tau.copy())
        s["grf_des"].append(out.grf.copy())
        s["grf_true"].append(foot_force)
        s["contacts"].append(ctrl.state.contacts.copy())
        # without a disturbance the truth is zero (the world's sum would be, term by term)
        wrench_true = true_wrench_at_com(world, com) if self._disturbed else _NO_WRENCH
        s["dist_force"].append(wrench_true[:3].copy())  # forces and ropes
        s["wrench_true"].append(wrench_true)
        est = ctrl.state.external_wrench
        s["wrench_est"].append(est.copy() if est is not None else _NO_ESTIMATE)

    def on_end(self, loop: ClosedLoop) -> None:
        self._reduce_demands()
        self.series = {key: np.asarray(v) for key, v in self._series.items()}
        self.metrics = self._metrics(loop)

    def _perception(self) -> dict[str, Any] | None:
        """metrics ``perception``: null when blind, else {mode, map_error_rms_m, switches} (the controller's
        touchdown residuals of the map over the run, and how often auto changed the map's use)."""
        mode = self.scenario.perception.mode
        if mode == "blind":
            return None
        q = self._ctrl.map_quality
        rms = q.rms_all_m
        return {
            "mode": mode,
            "map_error_rms_m": round(rms, 5) if rms is not None else None,
            "switches": q.switches if mode == "auto" else 0,
        }

    def _perception_warnings(self) -> list[str]:
        p = self.scenario.perception
        out = []
        if p.mode == "blind":
            keys = p.degradation_keys_set
            if keys:
                out.append(f"perception is blind: {', '.join('perception.' + k for k in keys)} had no effect")
            return out
        ctrl = self._ctrl
        if ctrl.stale_map_ticks:
            out.append(f"height map stale or empty on {ctrl.stale_map_ticks} trunk tick(s): stepped blind then")
        if ctrl.map_quality.missed:
            out.append(f"height map had no height under the foot at {ctrl.map_quality.missed} touchdown(s)")
        return out

    def _metrics(self, loop: ClosedLoop) -> dict[str, Any]:
        scenario, world, ctrl = self.scenario, self._world, self._ctrl
        fell, fall_reason = self.fall.fell, self.fall.reason
        if fell:
            log.info("fell: %s", fall_reason)
        has_goal = scenario.goal.defined
        goal_time = self.goal.time_s if self.goal.reached_before(self.fall) else None
        status = ctrl.planner.status
        truth = world.truth()
        yaw = float(np.degrees(matrix_to_rpy(quat_xyzw_to_matrix(truth.base_quat_xyzw))[2]))
        sim_time, wall = world.time, loop.wall_s
        goal_reached = goal_time is not None
        stop = ctrl.safe_stop
        success = (not fell) and stop is None and (goal_reached if has_goal else True)
        distance = float(truth.base_pos[0] - self._start_xy[0])
        warnings = world.warnings()
        if self._saturated_ticks:
            warnings.append(f"torque demand exceeded the actuator limit on {self._saturated_ticks} tick(s); clipped")
        if self._qp_failures:
            warnings.append(f"GRF QP not solved to optimality on {self._qp_failures} trunk tick(s)")
        if fell:
            warnings.append(f"fell: {fall_reason}")
        if stop is not None:
            warnings.append(
                f"safe stop at t={ctrl.safe_stop_t:.3f} s: {stop.signal} ({stop.reason} since t={stop.t_start:.3f} s)"
            )
        events = ctrl.sensor_check.events
        if len(events) > MAX_FAULTS_LISTED:
            warnings.append(f"{len(events)} sensor faults seen; sensor_faults lists the first {MAX_FAULTS_LISTED}")
        if ctrl.bad_torque_ticks:
            warnings.append(f"non-finite joint torques replaced by zero on {ctrl.bad_torque_ticks} tick(s)")
        warnings += self._perception_warnings()
        warnings += status.warnings
        com_err2, grf_err2, margins = self._com_err2, self._grf_err2, self._margins
        metrics: dict[str, Any] = {
            "scenario": scenario.name,
            "seed": scenario.seed,
            "robot": ctrl.robot.desc.name,
            "perception": self._perception(),
            "success": bool(success),
            "fell": bool(fell),
            "goal_reached": bool(goal_reached) if has_goal else None,
            "time_to_goal_s": round(goal_time, 3) if goal_time is not None else None,
            "distance_m": round(distance, 4),
            "mean_speed_mps": round(distance / sim_time, 4) if sim_time > 0 else 0.0,
            "sim_time_s": round(sim_time, 3),
            "wall_time_s": round(wall, 3),
            "realtime_factor": round(sim_time / wall, 3) if wall > 0 else None,
            "controller_tick_us": stats_us(loop.trunk_tick_s + loop.impedance_tick_s),
            "trunk_tick_us": stats_us(loop.trunk_tick_s),
            "impedance_tick_us": stats_us(loop.impedance_tick_s),
            "physics_step_us": stats_us(loop.physics_s),
            "touchdowns": status.touchdowns,
            "reschedules": status.reschedules,
            "reflexes": {
                **status.reflexes,
                "shin": ctrl.shin_events if scenario.sensors.shin_contact_sensors else None,
            },
            "final_pose": {
                "x": round(float(truth.base_pos[0]), 4),
                "y": round(float(truth.base_pos[1]), 4),
                "yaw_deg": round(yaw, 3),
            },
            "max_torque_ratio": round(self._max_ratio, 4),
            "com_tracking_rms_m": round(math.sqrt(float(np.mean(com_err2))), 5) if com_err2 else None,
            "grf_tracking_rms_n": round(math.sqrt(float(np.mean(grf_err2))), 3) if grf_err2 else None,
            "min_stability_margin_m": round(float(min(margins)), 4) if margins else None,
            "safe_stop": (
                {"t": round(ctrl.safe_stop_t, 3), "signal": stop.signal, "reason": stop.reason}
                if stop is not None
                else None
            ),
            "sensor_faults": [
                {
                    "signal": e.signal,
                    "reason": e.reason,
                    "t_start": round(e.t_start, 3),
                    "t_end": round(e.t_end, 3) if e.t_end is not None else None,
                }
                for e in events[:MAX_FAULTS_LISTED]
            ],
            "warnings": warnings,
        }
        # the map's cost: each scan (degradation included), and the perception system's share of the closed
        # loop's wall time (null values without a map)
        ps = world.perception
        metrics["height_map_scan_us"] = stats_us(ps.scan_durations_s if ps is not None else [])
        metrics["height_map_wall_share"] = round(ps.cost_s / wall, 4) if ps is not None and wall > 0 else None
        if scenario.disturbance:
            metrics["disturbance"] = disturbance_errors(self.series["wrench_est"], self.series["wrench_true"])
        return metrics


_NO_ESTIMATE = np.full(6, np.nan)
_NO_WRENCH = np.zeros(6)  # the truth of a world without any disturbance (read-only, shared)
_NO_WRENCH.flags.writeable = False
_NO_ESTIMATE.flags.writeable = False


def true_wrench_at_com(world, com: np.ndarray) -> np.ndarray:
    """The true external wrench (6,) [N, N m] at the robot's CoM ``com`` (3,) [m], world axes: the force
    disturbances and the ropes of carts and pulleys (:meth:`~quadcrawl.sim.world.World.external_wrench_truth`,
    about the whole robot's CoM, which ``com`` is)."""
    del com  # the world's truth is about the same CoM (data.subtree_com of the trunk)
    return world.external_wrench_truth()


def disturbance_errors(estimate: np.ndarray, truth: np.ndarray) -> dict[str, float | None]:
    """``{force_rms_error_n, torque_rms_error_nm}``: RMS over the rows of |est - truth| for the force and the
    torque parts of (n, 6) wrenches; None each without an estimate (NaN rows) or samples."""
    est, tru = np.asarray(estimate, dtype=float).reshape(-1, 6), np.asarray(truth, dtype=float).reshape(-1, 6)
    if est.shape[0] == 0 or not np.all(np.isfinite(est)):
        return {"force_rms_error_n": None, "torque_rms_error_nm": None}
    e = est - tru
    return {
        "force_rms_error_n": round(math.sqrt(float(np.mean(np.sum(e[:, :3] ** 2, axis=1)))), 3),
        "torque_rms_error_nm": round(math.sqrt(float(np.mean(np.sum(e[:, 3:] ** 2, axis=1)))), 3),
    }
