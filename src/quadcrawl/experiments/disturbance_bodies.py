"""Figs. 20-24 (Section VIII-D): pulling a cart up a 22 deg ramp, and leaning against a load on a pulley.

Two experiments, each the built-in scenario run twice at the default parameters, with the observer's estimate
used (``controller.disturbance_compensation`` and ``controller.zmp_shift`` on: eq. 37 and eqs. 38-40) and
unused (both off: the observer still runs and is plotted, nothing acts on it; the paper's "without the
compensation" / "when the estimation is disabled"):

- ``wheelbarrow`` (Figs. 20-22): HyQ pulls a 12 kg four-wheeled cart on a 1 m rope, walking first on the flat
  and then up the 22 deg ramp; 10 kg and 5 kg are dropped into the cart while it climbs (scenario
  ``wheelbarrow``). Plotted: the estimated wrench against the truth (Fig. 21), the trunk's pitch and the LH
  foot's GRF tracking, Z and X (Fig. 22). Measured: whether it reaches the top, and the LH GRF tracking
  error in stance (its 95th percentile and maximum, Z and X; the paper: always below 40 N in Z and 20 N in X
  with the compensation); for scale, the same course without the cart (``no_cart``), and the compensation
  without the ZMP shift (``compensation_only``).
- ``pull`` (Figs. 23-24): HyQ crawls 3 m on flat ground while lifting a 15 kg load through a moving pulley
  (scenario ``pull``: 75 N backwards once the load is off the floor). Plotted: the estimated wrench against
  the truth (Fig. 24). Measured: success, the steady pull, its estimate, the moments (the paper: only f_x is
  significant, moments oscillate about zero) and the GRF tracking.

The true wrench is MuJoCo's own rope tension at the attachment (:meth:`World.external_wrench_truth
<quadcrawl.sim.world.World.external_wrench_truth>`); the controller never sees it.

The quick variants run the on / off pair only, shortened (``QUICK_WHEELBARROW_S``, ``QUICK_PULL_S``): the
goals (and the wheelbarrow's loads) lie past the shortened runs, so they have no pass criterion; they show the
estimate against the truth and the GRF tracking over the first part of each course.
"""

from __future__ import annotations

from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from quadcrawl.experiments import Experiment, ExperimentResult

__all__ = ["PULL", "WHEELBARROW"]

LH = 2  # leg index of LH (LEGS order LF, RF, LH, RH)
STANCE_LOAD_N = 50.0  # [N] an LH sample counts as loaded stance when its true normal force exceeds this
STEADY_AFTER_S = 8.0  # [s] the pulley's steady part of the run starts here (the load lifted after 0.2 s)
CASES = {"on": True, "off": False}  # the observer's estimate used (compensation and ZMP shift) or not
QUICK_WHEELBARROW_S = 20.0  # [s] the quick variant's runs: the empty cart pulled onto the ramp (loads at 42, 55 s)
QUICK_PULL_S = 15.0  # [s] the quick variant's runs: the load lifted and pulled steadily for 7 s


def _run(
    scenario_name: str, use_estimate: bool, extra: tuple[str, ...] = ()
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    from quadcrawl.sim.runner import RunOptions, run_scenario
    from quadcrawl.sim.scenario import apply_overrides, load_scenario

    flag = "true" if use_estimate else "false"
    scenario = apply_overrides(
        load_scenario(scenario_name),
        sets=[f"controller.disturbance_compensation={flag}", f"controller.zmp_shift={flag}", *extra],
    )
    res = run_scenario(scenario, RunOptions(write_log=False))
    return res.metrics, res.series


def _lh_tracking(series: dict[str, np.ndarray]) -> dict[str, float | int | None]:
    """LH GRF tracking error (QP's force - true contact force) in loaded stance: p95 and max |e| of Z and X."""
    des, true = series["grf_des"][:, LH], series["grf_true"][:, LH]
    loaded = (true[:, 2] > STANCE_LOAD_N) & series["contacts"][:, LH].astype(bool)
    if not np.any(loaded):
        return {"samples": 0, "z_p95_n": None, "z_max_n": None, "x_p95_n": None, "x_max_n": None}
    e = np.abs(des[loaded] - true[loaded])
    return {
        "samples": int(loaded.sum()),
        "z_p95_n": round(float(np.percentile(e[:, 2], 95)), 2),
        "z_max_n": round(float(e[:, 2].max()), 2),
        "x_p95_n": round(float(np.percentile(e[:, 0], 95)), 2),
        "x_max_n": round(float(e[:, 0].max()), 2),
    }


def _summary_numbers(metrics: dict[str, Any], series: dict[str, np.ndarray]) -> dict[str, Any]:
    return {
        "success": metrics["success"],
        "fell": metrics["fell"],
        "time_to_goal_s": metrics["time_to_goal_s"],
        "distance_m": metrics["distance_m"],
        "grf_tracking_rms_n": metrics["grf_tracking_rms_n"],
        "min_stability_margin_m": metrics["min_stability_margin_m"],
        "disturbance": metrics.get("disturbance"),
        "lh_grf_tracking": _lh_tracking(series),
        "warnings": metrics["warnings"],
    }


def _plot_wrench(ax_f, ax_t, series: dict[str, np.ndarray], title: str, events: list[float] = ()) -> None:
    t, true, est = series["t"], series["wrench_true"], series["wrench_est"]
    for k, (name, color) in enumerate(zip("xyz", ("tab:red", "tab:green", "tab:blue"), strict=True)):
        ax_f.plot(t, est[:, k], color=color, lw=1.2, label=f"$f_{{ext,{name}}}$ estimated")
        ax_f.plot(t, true[:, k], color=color, lw=0.8, ls="--", alpha=0.8, label=f"$f_{name}$ true")
        ax_t.plot(t, est[:, 3 + k], color=color, lw=1.2, label=rf"$\tau_{{ext,{name}}}$ estimated")
        ax_t.plot(t, true[:, 3 + k], color=color, lw=0.8, ls="--", alpha=0.8, label=rf"$\tau_{name}$ true")
    for ax in (ax_f, ax_t):
        for te in events:
            ax.axvline(te, color="0.3", lw=1, ls=":")
        ax.grid(alpha=0.3)
    ax_f.set_ylabel("force [N]")
    ax_t.set_ylabel("torque [N m]")
    ax_f.set_title(title, fontsize=10)
    ax_f.legend(fontsize=7, ncol=3, loc="best")


def _wheelbarrow_plot(runs: dict[str, tuple[dict, dict]], load_times: list[float], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 2, figsize=(13, 11), sharex="col", constrained_layout=True)
    for col, (case, (_m, s)) in enumerate(runs.items()):
        label = "compensation on" if CASES[case] else "compensation off"
        _plot_wrench(axes[0, col], axes[1, col], s, f"Fig. 21: estimated vs true wrench ({label})", load_times)
        t = s["t"]
        axes[2, col].plot(t, np.degrees(s["rpy"][:, 1]), color="k", lw=1)
        axes[2, col].set_ylabel("pitch [deg]")
        axes[2, col].set_title(f"Fig. 22 (upper): trunk pitch ({label})", fontsize=10)
        axes[2, col].grid(alpha=0.3)
        des, true = s["grf_des"][:, LH], s["grf_true"][:, LH]
        axes[3, col].plot(t, des[:, 2], color="tab:blue", lw=1.2, label="LH $f_z$ desired (QP)")
        axes[3, col].plot(t, true[:, 2], color="tab:blue", lw=0.8, ls="--", label="LH $f_z$ true")
        axes[3, col].plot(t, des[:, 0], color="tab:red", lw=1.2, label="LH $f_x$ desired (QP)")
        axes[3, col].plot(t, true[:, 0], color="tab:red", lw=0.8, ls="--", label="LH $f_x$ true")
        axes[3, col].set_ylabel("GRF [N]")
        axes[3, col].set_xlabel("time [s]")
        axes[3, col].set_title(f"Fig. 22 (lower): LH GRF tracking ({label})", fontsize=10)
        axes[3, col].legend(fontsize=7, ncol=2)
        axes[3, col].grid(alpha=0.3)
        for ax in axes[2:, col]:
            for te in load_times:
                ax.axvline(te, color="0.3", lw=1, ls=":")
    fig.suptitle("Pulling a 12 kg cart up a 22 deg ramp, 10 kg and 5 kg dropped in (dotted lines)")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _shortened(scenario_name: str, duration_s: float | None) -> tuple[str, ...]:
    """The ``--set`` items that cut the scenario to ``duration_s`` (its loads after that left out)."""
    from quadcrawl.sim.scenario import load_scenario, shortening_sets

    return () if duration_s is None else tuple(shortening_sets(load_scenario(scenario_name), duration_s))


def _quick_summary(duration_s: float, numbers: dict[str, Any], goal_x_m: float) -> str:
    on, off = numbers["on"], numbers["off"]
    return (
        f"quick: {duration_s:g} s runs, the goal at x = {goal_x_m:g} m not in reach (no pass criterion); "
        f"compensation on: {'fell' if on['fell'] else 'no fall'}, {on['distance_m']:.2f} m, GRF tracking RMS "
        f"{on['grf_tracking_rms_n']} N, LH p95 Z {on['lh_grf_tracking']['z_p95_n']} N; off: "
        f"{'fell' if off['fell'] else 'no fall'}, {off['distance_m']:.2f} m, GRF tracking RMS "
        f"{off['grf_tracking_rms_n']} N, LH p95 Z {off['lh_grf_tracking']['z_p95_n']} N."
    )


def run_wheelbarrow(out_dir: Path, duration_s: float | None = None) -> ExperimentResult:
    """Figs. 20-22 into ``out_dir``: ``wheelbarrow.png``; the numbers with and without compensation.
    ``duration_s``: shorten the on / off runs to this (the quick variant: no further cases, no verdict)."""
    from quadcrawl.sim.scenario import load_scenario

    scenario = load_scenario("wheelbarrow")
    load_times = [float(t) for t, _kg in scenario.disturbance[0].loads]
    runs = {case: _run("wheelbarrow", use, _shortened("wheelbarrow", duration_s)) for case, use in CASES.items()}
    png = Path(out_dir) / "wheelbarrow.png"
    _wheelbarrow_plot(runs, [t for t in load_times if duration_s is None or t < duration_s], png)
    numbers = {case: _summary_numbers(m, s) for case, (m, s) in runs.items()}
    if duration_s is not None:
        numbers["duration_s"] = duration_s
        summary = _quick_summary(duration_s, numbers, scenario.goal.x_m)
        return ExperimentResult("wheelbarrow", numbers, _WHEELBARROW_PAPER, [str(png)], None, summary)
    # compensation (eq. 37) without the ZMP shift (eqs. 38-40): which of the two the result owes to
    numbers["compensation_only"] = _summary_numbers(*_run("wheelbarrow", True, ("controller.zmp_shift=false",)))
    # the same course without the cart: how well the LH GRF is tracked on this ramp with no disturbance at all
    numbers["no_cart"] = _summary_numbers(*_run("wheelbarrow", True, ("disturbance=[]",)))
    numbers["scenario"] = {
        "cart_kg": scenario.disturbance[0].mass_kg,
        "loads": [list(row) for row in scenario.disturbance[0].loads],
        "ramp_deg": 22.0,
        "goal_x_m": scenario.goal.x_m,
    }
    on, off = numbers["on"], numbers["off"]
    lh, bare = on["lh_grf_tracking"], numbers["no_cart"]["lh_grf_tracking"]
    comp = numbers["compensation_only"]
    passed = bool(on["success"])
    summary = (
        f"with compensation: {'reached' if on['success'] else 'did not reach'} x = {scenario.goal.x_m} m "
        f"(top of the ramp, cart over it) in {on['time_to_goal_s']} s, LH GRF error p95 Z {lh['z_p95_n']} N / "
        f"X {lh['x_p95_n']} N (max {lh['z_max_n']} / {lh['x_max_n']} N); without: "
        f"{'reached' if off['success'] else 'failed'} ({off['time_to_goal_s']} s), LH p95 Z "
        f"{off['lh_grf_tracking']['z_p95_n']} N / X {off['lh_grf_tracking']['x_p95_n']} N; no cart: LH p95 Z "
        f"{bare['z_p95_n']} N / X {bare['x_p95_n']} N; compensation without the ZMP shift: "
        f"{'reached' if comp['success'] else 'failed'} ({comp['time_to_goal_s']} s)."
    )
    return ExperimentResult("wheelbarrow", numbers, _WHEELBARROW_PAPER, [str(png)], passed, summary)


_WHEELBARROW_PAPER = {
    "figures": "Figs. 20-22",
    "setup": "12 kg wheelbarrow on a rope, 10 kg and 5 kg added, 22 deg ramp; about 13.5 kg carried by the robot",
    "with_compensation": "climbs the ramp smoothly; LH GRF tracking error always < 40 N (Z) and < 20 N (X)",
    "without_compensation": "struggles to keep the support polygon from 5 kg of extra load; fails with 15 kg",
    "ours_differs": "a four-wheeled cart: the robot carries only the rope's vertical component (no 13.5 kg)",
}


def _pull_plot(runs: dict[str, tuple[dict, dict]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(13, 7), sharex="col", constrained_layout=True)
    for col, (case, (_m, s)) in enumerate(runs.items()):
        label = "compensation on" if CASES[case] else "compensation off"
        _plot_wrench(axes[0, col], axes[1, col], s, f"Fig. 24: estimated vs true wrench ({label})")
        axes[0, col].axhline(-75.0, color="0.5", lw=1, ls="-.")
        axes[1, col].set_xlabel("time [s]")
    fig.suptitle("Crawling 3 m against a 15 kg load on a moving pulley (75 N, dash-dot)")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_pull(out_dir: Path, duration_s: float | None = None) -> ExperimentResult:
    """Figs. 23-24 into ``out_dir``: ``pull.png``; the numbers with and without compensation. ``duration_s``:
    shorten both runs to this (the quick variant: no verdict)."""
    runs = {case: _run("pull", use, _shortened("pull", duration_s)) for case, use in CASES.items()}
    png = Path(out_dir) / "pull.png"
    _pull_plot(runs, png)
    numbers: dict[str, Any] = {}
    for case, (m, s) in runs.items():
        n = _summary_numbers(m, s)
        steady = s["t"] > STEADY_AFTER_S
        if np.any(steady):
            n["steady_true_force_n"] = [round(float(v), 2) for v in s["wrench_true"][steady, :3].mean(axis=0)]
            n["steady_estimated_force_n"] = [round(float(v), 2) for v in s["wrench_est"][steady, :3].mean(axis=0)]
            n["steady_estimated_torque_mean_nm"] = [
                round(float(v), 2) for v in s["wrench_est"][steady, 3:].mean(axis=0)
            ]
            n["steady_estimated_torque_std_nm"] = [round(float(v), 2) for v in s["wrench_est"][steady, 3:].std(axis=0)]
        numbers[case] = n
    on, off = numbers["on"], numbers["off"]
    if duration_s is not None:
        numbers["duration_s"] = duration_s
        from quadcrawl.sim.scenario import load_scenario

        summary = _quick_summary(duration_s, numbers, load_scenario("pull").goal.x_m) + (
            f" Steady pull after {STEADY_AFTER_S:g} s: {on.get('steady_true_force_n', ['?'])[0]} N, estimated "
            f"{on.get('steady_estimated_force_n', ['?'])[0]} N."
        )
        return ExperimentResult("pull", numbers, _PULL_PAPER, [str(png)], None, summary)
    passed = bool(on["success"])
    summary = (
        f"with compensation: {'crawled' if on['success'] else 'did not crawl'} 3 m in {on['time_to_goal_s']} s "
        f"against a steady {on.get('steady_true_force_n', ['?'])[0]} N (estimated "
        f"{on.get('steady_estimated_force_n', ['?'])[0]} N); without: "
        f"{'crawled' if off['success'] else 'failed'} ({off['time_to_goal_s']} s); GRF tracking RMS "
        f"{on['grf_tracking_rms_n']} N on, {off['grf_tracking_rms_n']} N off."
    )
    return ExperimentResult("pull", numbers, _PULL_PAPER, [str(png)], passed, summary)


_PULL_PAPER = {
    "figures": "Figs. 23-24",
    "setup": "15 kg load on a pulley, the rope led horizontally to the robot's back: 75 N",
    "with_compensation": "pulls 15 kg while walking; f_x rises as the load lifts to a steady 75 N; the moments "
    "oscillate about zero; the GRFs gain a constant forward X component",
    "without_compensation": "the controller accumulates errors and suffers from instability",
}


WHEELBARROW = Experiment(
    name="wheelbarrow",
    description="Figs. 20-22: pulling a cart up a 22 deg ramp, loads dropped in; compensation on and off",
    run=run_wheelbarrow,
    quick=partial(run_wheelbarrow, duration_s=QUICK_WHEELBARROW_S),
)
PULL = Experiment(
    name="pull",
    description="Figs. 23-24: crawling 3 m against a 15 kg load on a pulley (75 N); compensation on and off",
    run=run_pull,
    quick=partial(run_pull, duration_s=QUICK_PULL_S),
)
