"""The metrics recorder's block-wise torque-ratio reduction (sim/metrics.py) against the clear per-tick formula,
over a run that crosses block boundaries, with saturated ticks (a weak actuator limit) and a NaN tick."""

from __future__ import annotations

import numpy as np

from quadcrawl.config import ControllerParams
from quadcrawl.controller import build_controller
from quadcrawl.sim import metrics as metrics_mod
from quadcrawl.sim.loop import ClosedLoop, FallCheck, GoalCheck, Observer
from quadcrawl.sim.metrics import MetricsRecorder
from quadcrawl.sim.scenario import load_scenario
from quadcrawl.sim.world import World


class _PerTickRatio(Observer):
    """The reference: max |tau_demand| / limit and the count of ticks above 1, tick by tick."""

    def __init__(self, nan_tick: int) -> None:
        self.nan_tick = nan_tick
        self.max_ratio = 0.0
        self.saturated = 0

    def on_tick(self, loop) -> None:
        ctrl = loop.controller
        if loop.tick == self.nan_tick:  # one broken demand: it must count for neither figure
            ctrl.tau_demand = ctrl.tau_demand.copy()
            ctrl.tau_demand[3] = np.nan
        ratio = float((np.abs(ctrl.tau_demand) / ctrl.limits).max())
        if ratio > self.max_ratio:
            self.max_ratio = ratio
        self.saturated += ratio > 1.0
        return None


def test_blockwise_torque_ratio_equals_the_per_tick_formula(monkeypatch) -> None:
    monkeypatch.setattr(metrics_mod, "_DEMAND_BLOCK_TICKS", 64)  # many blocks, and a partial one at the end
    scn = load_scenario("stand")
    ctrl = build_controller(ControllerParams())
    world = World(scn, ctrl.posture, robot=ctrl.robot)
    ctrl.limits = ctrl.limits * 0.05  # the recorder's view of the limits: most ticks count as saturated
    fall, goal = FallCheck(), GoalCheck(None)
    reference = _PerTickRatio(nan_tick=70)
    recorder = MetricsRecorder(scn, fall, goal)
    # the reference first: it plants the NaN before the recorder reads the tick
    ClosedLoop(world, ctrl).run(0.3, [reference, recorder, fall, goal])  # 300 ticks: 4 blocks and a rest
    assert 0 < reference.saturated < 300
    assert recorder.metrics["max_torque_ratio"] == round(reference.max_ratio, 4)
    assert recorder._max_ratio == reference.max_ratio  # exactly: the same floats, reduced in another order
    assert recorder._saturated_ticks == reference.saturated
