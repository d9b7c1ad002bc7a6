"""Run a scenario closed-loop: the world, the controller, and the observers that measure and record it
(metrics and the time-series log, the fall and goal checks, the video, a progress callback).

The metrics are computed from the simulator's truth, never fed back to the controller; their keys follow the
contract of DESIGN.md (metrics.json), see :mod:`quadcrawl.sim.metrics`.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from quadcrawl.controller import Controller, build_controller
from quadcrawl.robot.gait import controller_params
from quadcrawl.robot.model import RobotModel
from quadcrawl.sim.loop import ClosedLoop, FallCheck, GoalCheck, Observer, Progress, scenario_commands
from quadcrawl.sim.metrics import MetricsRecorder
from quadcrawl.sim.scenario import Scenario
from quadcrawl.sim.scenario.model import scenario_error
from quadcrawl.sim.world import World, scenario_robot

__all__ = ["RunOptions", "RunResult", "run_scenario", "scenario_controller", "scenario_robot"]

log = logging.getLogger(__name__)


@dataclass
class RunOptions:
    """How to run: output folder (metrics.json, log.npz, video.mp4), video on/off, progress callback."""

    out_dir: Path | None = None
    video: bool = False
    video_size: tuple[int, int] = (640, 480)
    video_speed: float = 1.0  # the video plays this many times faster than real time
    progress: Callable[[float], None] | None = None  # called with the fraction of the run done
    write_log: bool = True
    rerun_path: Path | None = None  # a Rerun recording of the run (sim/rerun_log.py; needs rerun-sdk)


@dataclass
class RunResult:
    """Metrics (the metrics.json content) plus the in-memory time series (for tests and experiments)."""

    metrics: dict[str, Any]
    series: dict[str, np.ndarray] = field(default_factory=dict)


def scenario_controller(scenario: Scenario, robot: RobotModel | None = None) -> Controller:
    """The controller of a scenario run: its robot's, with the parameters scaled to it
    (:func:`~quadcrawl.robot.gait.controller_params`) and overridden by the scenario's ``controller`` table."""
    robot = robot or scenario_robot(scenario)
    params = controller_params(robot, scenario.controller, error=scenario_error(scenario.source or scenario.name))
    perception = scenario.perception
    return build_controller(params, robot=robot, perception_mode=perception.mode, map_age_s=perception.map_age_s)


def run_scenario(scenario: Scenario, options: RunOptions | None = None) -> RunResult:
    """Simulate ``scenario`` for its duration (or until it falls / reaches the goal) and measure it."""
    opts = options or RunOptions()
    out = Path(opts.out_dir) if opts.out_dir is not None else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)  # fail before simulating, not after
    ctrl = scenario_controller(scenario)
    world = World(scenario, ctrl.posture, robot=ctrl.robot)
    fall, goal = FallCheck(), GoalCheck.of(scenario.goal)
    recorder = MetricsRecorder(scenario, fall, goal)
    observers: list[Observer] = [recorder, fall, goal]
    video = None
    if opts.video:
        from quadcrawl.sim.render import VideoRecorder

        video = VideoRecorder(*opts.video_size, speed=opts.video_speed)
        observers.append(video)
    if opts.rerun_path is not None:
        from quadcrawl.sim.rerun_log import RerunRecorder

        Path(opts.rerun_path).parent.mkdir(parents=True, exist_ok=True)
        observers.append(RerunRecorder(opts.rerun_path))
    if opts.progress is not None:
        observers.append(Progress(opts.progress))
    ClosedLoop(world, ctrl, scenario_commands(scenario, ctrl)).run(scenario.duration_s, observers)
    if out is not None:
        (out / "metrics.json").write_text(json.dumps(recorder.metrics, indent=2) + "\n")
        if opts.write_log:
            np.savez_compressed(out / "log.npz", **recorder.series)
        if video is not None:
            video.write(out / "video.mp4")
    return RunResult(metrics=recorder.metrics, series=recorder.series)
