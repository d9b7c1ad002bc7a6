"""Run a scenario closed-loop: the world, the controller, metrics, the time-series log and the video.

The metrics are computed from the simulator's truth (what an observer of the experiment measures), never
fed back to the controller. Keys follow the contract of DESIGN.md (metrics.json).
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from quadcrawl.config import SIM_DT, ControllerParams
from quadcrawl.controller import build_controller
from quadcrawl.errors import UnsupportedFeatureError
from quadcrawl.interface import Command
from quadcrawl.mathx.polygon import stability_margin
from quadcrawl.mathx.rotations import matrix_to_rpy, quat_xyzw_to_matrix
from quadcrawl.sim.scenario import Scenario
from quadcrawl.sim.world import World

__all__ = ["RunOptions", "RunResult", "run_scenario", "FALL_HEIGHT_M", "FALL_TILT_DEG"]

log = logging.getLogger(__name__)

FALL_HEIGHT_M = 0.30  # [m] base origin closer than this to the course ground: fallen
FALL_TILT_DEG = 50.0  # [deg] trunk tilted beyond this from the vertical: fallen
VIDEO_FPS = 30  # [frames per simulated second]


@dataclass
class RunOptions:
    """How to run: output folder (metrics.json, log.npz, video.mp4), video on/off, progress callback."""

    out_dir: Path | None = None
    video: bool = False
    video_size: tuple[int, int] = (640, 480)
    progress: Callable[[float], None] | None = None  # called with the fraction of the run done
    write_log: bool = True


@dataclass
class RunResult:
    """Metrics (the metrics.json content) plus the in-memory time series (for tests and experiments)."""

    metrics: dict[str, Any]
    series: dict[str, np.ndarray] = field(default_factory=dict)


def _check_supported(scenario: Scenario) -> None:
    if scenario.perception.mode != "blind":
        raise UnsupportedFeatureError(
            f"perception mode {scenario.perception.mode!r} is accepted by the schema but the vision layers"
            " come with the perception milestone; use 'blind'"
        )


def _stats_us(samples: list[float]) -> dict[str, float | None]:
    if not samples:
        return {"median": None, "p99": None, "max": None}
    a = np.asarray(samples) * 1e6
    return {
        "median": round(float(np.median(a)), 2),
        "p99": round(float(np.percentile(a, 99)), 2),
        "max": round(float(a.max()), 2),
    }


def run_scenario(scenario: Scenario, options: RunOptions | None = None) -> RunResult:
    """Simulate ``scenario`` for its duration (or until it falls / reaches the goal) and measure it."""
    opts = options or RunOptions()
    _check_supported(scenario)
    params = ControllerParams.from_table(scenario.controller)
    if opts.out_dir is not None:
        Path(opts.out_dir).mkdir(parents=True, exist_ok=True)  # fail before simulating, not after
    ctrl = build_controller(params)
    command_at = scenario.command.at
    world = World(scenario, ctrl.posture, robot=ctrl.robot)
    renderer = None
    frames: list[np.ndarray] = []
    if opts.video:
        from quadcrawl.sim.render import FollowRenderer

        renderer = FollowRenderer(world, *opts.video_size)

    n_ticks = int(round(scenario.duration_s / SIM_DT))
    dec = params.decimation
    inv_limits = 1.0 / ctrl.limits
    demand = np.empty(12)
    goal_x = scenario.goal.x_m
    start_xy = world.start_pos[:2].copy()

    tick_s: list[float] = []
    physics_s: list[float] = []
    com_err2: list[float] = []
    grf_err2: list[float] = []
    margins: list[float] = []
    max_ratio = 0.0
    saturated_ticks = 0
    qp_failures = 0
    fell = False
    fall_reason = ""
    goal_time: float | None = None
    series: dict[str, list] = {
        k: []
        for k in (
            "t",
            "com",
            "com_des",
            "base_pos",
            "rpy",
            "tau",
            "grf_des",
            "grf_true",
            "contacts",
            "dist_force",
        )
    }
    next_frame_t = 0.0
    wall0 = time.perf_counter()
    progress_every = max(1, n_ticks // 200)
    k = 0
    for k in range(n_ticks):
        s = world.sensors() if ctrl.needs_full_sensors else world.joint_readings()
        t0 = time.perf_counter()
        tau = ctrl.step(s, Command(*command_at(world.time)))
        tick_s.append(time.perf_counter() - t0)
        np.abs(ctrl.tau_demand, out=demand)
        ratio = float((demand * inv_limits).max())
        if ratio > max_ratio:
            max_ratio = ratio
        saturated_ticks += ratio > 1.0
        t1 = time.perf_counter()
        world.step(tau)
        physics_s.append(time.perf_counter() - t1)
        if k % dec == 0:
            truth = world.truth(foot_forces=True)
            com = world.com_in_world()
            plan, out = ctrl.plan, ctrl.trunk_out
            dcom = plan.trunk.com_pos - com
            com_err2.append(float(dcom.dot(dcom)))
            stance = plan.stance & (plan.load_scale > 0.999)
            n_stance = int(stance.sum())
            if n_stance:
                e = out.grf - truth.foot_force_in_world
                grf_err2.extend((e * e).sum(axis=1)[stance].tolist())
                if n_stance >= 3:
                    feet_true = world.data.site_xpos[world.io.foot_site]
                    margins.append(stability_margin(com[:2], feet_true[stance, :2]))
            qp_failures += out.qp_status not in ("optimal", "solved")
            R = quat_xyzw_to_matrix(truth.base_quat_xyzw)
            tilt = math.degrees(math.acos(min(max(float(R[2, 2]), -1.0), 1.0)))
            base_x, base_z = truth.base_pos[[0, 2]].tolist()
            height = base_z - float(world.terrain.ground_height_at(base_x))
            if height < FALL_HEIGHT_M:
                fell, fall_reason = True, f"trunk {height:.2f} m above the ground at t={world.time:.2f} s"
            elif tilt > FALL_TILT_DEG:
                fell, fall_reason = True, f"trunk tilted {tilt:.0f} deg at t={world.time:.2f} s"
            elif world.io.trunk_touches(world.data):
                fell, fall_reason = True, f"trunk touched the ground at t={world.time:.2f} s"
            series["t"].append(world.time)
            series["com"].append(com)
            series["com_des"].append(plan.trunk.com_pos.copy())
            series["base_pos"].append(truth.base_pos)
            series["rpy"].append(matrix_to_rpy(R))
            series["tau"].append(tau.copy())
            series["grf_des"].append(out.grf.copy())
            series["grf_true"].append(truth.foot_force_in_world)
            series["contacts"].append(ctrl.state.contacts.copy())
            series["dist_force"].append(world.disturbances.last_force_in_world.copy())
            if fell:
                log.info("fell: %s", fall_reason)
                break
            if goal_x is not None and base_x >= goal_x:
                goal_time = world.time
                break
        if renderer is not None and world.time >= next_frame_t:
            frames.append(renderer.render())
            next_frame_t += 1.0 / VIDEO_FPS
        if opts.progress is not None and k % progress_every == 0:
            opts.progress(k / n_ticks)
    wall = time.perf_counter() - wall0
    if opts.progress is not None:
        opts.progress(1.0)

    status = ctrl.planner.status
    truth = world.truth()
    R = quat_xyzw_to_matrix(truth.base_quat_xyzw)
    yaw = float(np.degrees(matrix_to_rpy(R)[2]))
    sim_time = world.time
    goal_reached = goal_time is not None
    success = (not fell) and (goal_reached if goal_x is not None else True)
    distance = float(truth.base_pos[0] - start_xy[0])
    warnings = world.warnings()
    if saturated_ticks:
        warnings.append(f"torque demand exceeded the actuator limit on {saturated_ticks} tick(s); clipped")
    if qp_failures:
        warnings.append(f"GRF QP not solved to optimality on {qp_failures} trunk tick(s)")
    if fell:
        warnings.append(f"fell: {fall_reason}")
    metrics: dict[str, Any] = {
        "scenario": scenario.name,
        "seed": scenario.seed,
        "robot": scenario.robot,
        "perception": scenario.perception.mode,
        "success": bool(success),
        "fell": bool(fell),
        "goal_reached": bool(goal_reached) if goal_x is not None else None,
        "time_to_goal_s": round(goal_time, 3) if goal_time is not None else None,
        "distance_m": round(distance, 4),
        "mean_speed_mps": round(distance / sim_time, 4) if sim_time > 0 else 0.0,
        "sim_time_s": round(sim_time, 3),
        "wall_time_s": round(wall, 3),
        "realtime_factor": round(sim_time / wall, 3) if wall > 0 else None,
        "controller_tick_us": _stats_us(tick_s),
        "physics_step_us": _stats_us(physics_s),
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
        "max_torque_ratio": round(max_ratio, 4),
        "com_tracking_rms_m": round(math.sqrt(float(np.mean(com_err2))), 5) if com_err2 else None,
        "grf_tracking_rms_n": round(math.sqrt(float(np.mean(grf_err2))), 3) if grf_err2 else None,
        "min_stability_margin_m": round(float(min(margins)), 4) if margins else None,
        "warnings": warnings,
    }
    if scenario.disturbance:
        metrics["disturbance"] = {"force_rms_error_n": None, "torque_rms_error_nm": None}
    arrays = {key: np.asarray(v) for key, v in series.items()}
    if opts.out_dir is not None:
        out = Path(opts.out_dir)
        out.mkdir(parents=True, exist_ok=True)
        (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
        if opts.write_log:
            np.savez_compressed(out / "log.npz", **arrays)
        if renderer is not None:
            from quadcrawl.sim.render import write_video

            write_video(out / "video.mp4", frames, VIDEO_FPS)
    if renderer is not None:
        renderer.close()
    return RunResult(metrics=metrics, series=arrays)
