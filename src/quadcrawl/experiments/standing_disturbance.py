"""The standing runs of Section VIII-C (Figs. 18 and 19), shared by the ``observer`` and ``compensation``
experiments: HyQ standing still on flat ground (the ``stand`` scenario) with a ``random_steps`` force at
``[-0.6, 0, 0.08]`` m in the base: levels uniform in 40-200 N held 1-3 s, white noise N(0, 20) N per 1 kHz tick.

The paper's steps change in magnitude *and* direction; the contract's ``random_steps`` keeps one direction,
chosen here oblique, (-0.6, 0.48, -0.64) (backwards, to the left and down): every component of the force and
of the torque about the CoM is then exercised.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["DIRECTION", "DURATION_S", "QUICK_DURATION_S", "StandingRun", "simulate_standing", "step_table"]

POINT_IN_BASE = (-0.6, 0.0, 0.08)  # [m] application point (Section VIII-C)
MAGNITUDE_N = (40.0, 200.0)  # [N] range of the step levels
HOLD_S = (1.0, 3.0)  # [s] ours: the paper's Fig. 18 shows steps held for one to a few seconds
NOISE_STD_N = 20.0  # [N] white noise (the paper's N(0, 20))
DIRECTION = (-0.6, 0.48, -0.64)  # ours (unit vector), see the module docstring
DURATION_S = 20.0  # [s] simulated time of each run
QUICK_DURATION_S = 6.0  # [s] the same runs, shortened, for the experiments' quick variants (2-5 force steps)
PAPER_SIM_GAINS = {"gain_lin": 100.0, "gain_ang": 10.0}  # Section VIII-C, the simulation's G_lin, G_ang


@dataclass
class StandingRun:
    """One run's record, one row per trunk tick: t (n,), est / truth (n, 6) the external wrench at the CoM
    (estimate; applied truth), level (n,) the noise-free step level [N], grf_err (n,) the norm of the stacked
    GRF tracking error of the fully loaded stance feet [N], com_err (n,) |CoM - planned CoM| [m]; the step
    levels (starts [s], magnitudes [N]); fell."""

    t: np.ndarray
    est: np.ndarray
    truth: np.ndarray
    level: np.ndarray
    grf_err: np.ndarray
    com_err: np.ndarray
    level_starts: list[float] = field(default_factory=list)
    level_magnitudes: list[float] = field(default_factory=list)
    fell: bool = False


def scenario_sets(
    controller: dict[str, object], duration_s: float = DURATION_S, seed: int = 0, noise_std_n: float = NOISE_STD_N
) -> list[str]:
    """The ``--set`` overrides of the ``stand`` scenario for one run with the given controller keys."""
    d = ", ".join(f"{v:g}" for v in DIRECTION)
    p = ", ".join(f"{v:g}" for v in POINT_IN_BASE)
    sets = [
        f"duration_s={duration_s:g}",
        f"seed={seed}",
        'disturbance=[{ type = "random_steps", '
        f"point_in_base = [{p}], magnitude_n = [{MAGNITUDE_N[0]:g}, {MAGNITUDE_N[1]:g}], "
        f"hold_s = [{HOLD_S[0]:g}, {HOLD_S[1]:g}], noise_std_n = {noise_std_n:g}, direction = [{d}] }}]",
    ]
    for key, value in controller.items():
        text = str(value).lower() if isinstance(value, bool) else (f'"{value}"' if isinstance(value, str) else value)
        sets.append(f"controller.{key}={text}")
    return sets


def simulate_standing(
    controller: dict[str, object], duration_s: float = DURATION_S, seed: int = 0, noise_std_n: float = NOISE_STD_N
) -> StandingRun:
    """Run the standing robot under the random steps with the controller keys given (e.g.
    ``{"observer.gain_lin": 100, "disturbance_compensation": False}``) and record it."""
    from quadcrawl.config import ControllerParams
    from quadcrawl.controller import build_controller
    from quadcrawl.sim.loop import ClosedLoop, FallCheck, scenario_commands
    from quadcrawl.sim.metrics import true_wrench_at_com
    from quadcrawl.sim.scenario import apply_overrides, load_scenario
    from quadcrawl.sim.world import World

    scn = apply_overrides(load_scenario("stand"), sets=scenario_sets(controller, duration_s, seed, noise_std_n))
    ctrl = build_controller(ControllerParams.from_table(scn.controller))
    world = World(scn, ctrl.posture, robot=ctrl.robot)
    steps = world.disturbances.random_steps[0]
    rows: dict[str, list] = {k: [] for k in ("t", "est", "truth", "level", "grf_err", "com_err")}

    class _Recorder:
        def on_start(self, loop) -> None:
            pass

        def on_tick(self, loop) -> None:
            if not loop.trunk:
                return None
            com = world.com_in_world()
            plan, out = ctrl.plan, ctrl.trunk_out
            full = plan.stance & (plan.load_scale > 0.999)
            e = (out.grf - world.foot_forces_in_world())[full]
            rows["t"].append(world.time)
            rows["est"].append(ctrl.state.external_wrench.copy())
            rows["truth"].append(true_wrench_at_com(world, com))
            rows["level"].append(steps.level_at(world.time))
            rows["grf_err"].append(float(np.sqrt(np.sum(e * e))))
            rows["com_err"].append(float(np.linalg.norm(plan.trunk.com_pos - com)))
            return None

        def on_end(self, loop) -> None:
            pass

    fall = FallCheck()
    ClosedLoop(world, ctrl, scenario_commands(scn)).run(scn.duration_s, [_Recorder(), fall])
    arrays = {k: np.asarray(v, dtype=float) for k, v in rows.items()}
    return StandingRun(
        **arrays,
        level_starts=[t for t in steps.level_starts if t < scn.duration_s],
        level_magnitudes=steps.level_magnitudes[: len([t for t in steps.level_starts if t < scn.duration_s])],
        fell=fall.fell,
    )


def step_table(run: StandingRun, settle_fraction: float = 0.1, settle_floor_n: float = 10.0) -> list[dict]:
    """Per step (each level after the first): its start [s], the level before and after [N], the RMS error of
    the force estimate against the applied (noisy) truth and against the noise-free level [N] over the hold,
    t63 (the time the estimate along the force's direction takes to cover 63 % of the step: 1/G for a first-
    order observer) and the settling time: until the estimate (a 5-tick moving mean against the noise) first
    comes within max(``settle_fraction`` of the step, ``settle_floor_n``) of the new level [s]."""
    u = np.asarray(DIRECTION) / np.linalg.norm(DIRECTION)
    along = run.est[:, :3] @ u
    smooth = np.convolve(along, np.ones(5) / 5.0, mode="same")
    out = []
    starts = run.level_starts
    for k in range(1, len(starts)):
        t0 = starts[k]
        t1 = starts[k + 1] if k + 1 < len(starts) else float(run.t[-1])
        sel = (run.t >= t0) & (run.t < t1)
        if sel.sum() < 10:
            continue
        before, after = run.level_magnitudes[k - 1], run.level_magnitudes[k]
        step = after - before
        ts = run.t[sel]
        err_truth = run.est[sel, :3] - run.truth[sel, :3]
        err_level = run.est[sel, :3] - after * u
        frac = (along[sel] - before) / step if abs(step) > 1e-9 else np.ones(sel.sum())
        reached = np.nonzero(frac >= 1.0 - math.exp(-1.0))[0]
        t63 = float(ts[reached[0]] - t0) if reached.size else math.nan
        inside = np.nonzero(np.abs(smooth[sel] - after) <= max(settle_fraction * abs(step), settle_floor_n))[0]
        settle = float(ts[inside[0]] - t0) if inside.size else math.nan
        out.append({
            "t_s": round(t0, 3),
            "from_n": round(before, 1),
            "to_n": round(after, 1),
            "rms_error_vs_truth_n": round(float(np.sqrt(np.mean(np.sum(err_truth**2, axis=1)))), 2),
            "rms_error_vs_level_n": round(float(np.sqrt(np.mean(np.sum(err_level**2, axis=1)))), 2),
            "t63_s": round(t63, 3),
            "settling_time_s": round(settle, 3),
        })  # fmt: skip
    return out
