"""Fig. 18 (Section VIII-C): the momentum-based disturbance observer's estimate of a time-varying force.

HyQ stands still; a force of random steps (40-200 N, held 1-3 s, N(0, 20) N white noise) pushes at
[-0.6, 0, 0.08] m in the base (see :mod:`quadcrawl.experiments.standing_disturbance`). The observer (eqs. 32-36)
estimates the full wrench at the CoM from the measured centroidal momentum and the GRFs estimated from the joint
torques. Runs: the paper's simulation gains (G_lin = 100, G_ang = 10) with eq. (34) and with the spatial form
of eq. (36), and our defaults (``controller.observer``). Measured per step: the RMS error of the estimate against
the applied (noisy) force and against the noise-free level, t63 (a first-order observer's time constant, 1/G)
and the settling time; over the run, the force and torque RMS errors against the truth at the CoM.
The quick variant runs the same three cases for 6 s instead of 20 s (fewer force steps).
"""

from __future__ import annotations

import math
from functools import partial
from pathlib import Path

import numpy as np

from quadcrawl.experiments import Experiment, ExperimentResult
from quadcrawl.experiments.standing_disturbance import QUICK_DURATION_S

__all__ = ["EXPERIMENT", "run"]

PAPER_GAINS = {"observer.gain_lin": 100.0, "observer.gain_ang": 10.0}
RUNS = {
    "paper_gains_eq34": {**PAPER_GAINS, "observer.form": "momentum"},
    "paper_gains_eq36": {**PAPER_GAINS, "observer.form": "spatial"},
    "defaults": {},
}
TRUNK_TICK_S = 0.004  # [s] the observer's period (250 Hz): t63 is measured in its ticks


def _clean(x):
    """NaN -> None, recursively (numbers.json is strict JSON)."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_clean(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _median(rows: list[dict], key: str) -> float:
    vals = [r[key] for r in rows if r[key] is not None and math.isfinite(r[key])]
    return round(float(np.median(vals)), 4) if vals else math.nan


def _summarise(run, gain_lin: float) -> dict:
    from quadcrawl.experiments.standing_disturbance import DIRECTION, step_table

    e = run.est - run.truth
    steps = step_table(run)
    u = np.asarray(DIRECTION) / np.linalg.norm(DIRECTION)
    e_level = run.est[:, :3] - run.level[:, None] * u
    return {
        "fell": run.fell,
        "gain_lin": gain_lin,
        "first_order_time_constant_s": round(1.0 / gain_lin, 4),
        "force_rms_error_vs_truth_n": round(float(np.sqrt(np.mean(np.sum(e[:, :3] ** 2, axis=1)))), 2),
        "force_rms_error_vs_level_n": round(float(np.sqrt(np.mean(np.sum(e_level**2, axis=1)))), 2),
        "torque_rms_error_vs_truth_nm": round(float(np.sqrt(np.mean(np.sum(e[:, 3:] ** 2, axis=1)))), 2),
        "median_t63_s": _median(steps, "t63_s"),
        "median_settling_time_s": _median(steps, "settling_time_s"),
        "steps": steps,
    }


def _plot(run, title: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 1, figsize=(10, 9), sharex=True, constrained_layout=True)
    for i, name in enumerate("xyz"):
        ax = axes[i]
        ax.plot(run.t, run.truth[:, i], color="0.6", lw=0.5, label="applied (with noise)")
        ax.plot(run.t, run.est[:, i], color="tab:red", lw=1.2, label="estimate")
        ax.set_ylabel(f"$f_{{ext,{name}}}$ [N]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper right")
    ax = axes[3]
    for i, (name, color) in enumerate(zip("xyz", ("tab:blue", "tab:green", "tab:purple"), strict=True)):
        ax.plot(run.t, run.truth[:, 3 + i], color=color, lw=0.4, alpha=0.4)
        ax.plot(run.t, run.est[:, 3 + i], color=color, lw=1.2, label=f"$\\tau_{{ext,{name}}}$ estimate")
    ax.set_ylabel("torque at the CoM [N m]")
    ax.set_xlabel("time [s]")
    ax.legend(fontsize=8, loc="upper right", ncol=3)
    ax.grid(alpha=0.3)
    fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(out_dir: Path, duration_s: float | None = None) -> ExperimentResult:
    """Reproduce Fig. 18 into ``out_dir``: ``observer.png`` (paper gains, eq. 34); returns the numbers.
    ``duration_s``: simulated time of each standing run (default ``standing_disturbance.DURATION_S``)."""
    from quadcrawl.config import ControllerParams
    from quadcrawl.experiments.standing_disturbance import DURATION_S, simulate_standing

    duration_s = DURATION_S if duration_s is None else duration_s

    out_dir = Path(out_dir)
    numbers: dict = {"duration_s": duration_s}
    png = out_dir / "observer.png"
    default_gain = float(ControllerParams().observer.gain_lin[0])
    for name, keys in RUNS.items():
        rec = simulate_standing(keys, duration_s=duration_s)
        numbers[name] = _summarise(rec, float(keys.get("observer.gain_lin", default_gain)))
        if name == "paper_gains_eq34":
            _plot(rec, "Fig. 18: estimated vs applied external force and torque (G_lin = 100, G_ang = 10, eq. 34)", png)
    main = numbers["paper_gains_eq34"]
    tau = main["first_order_time_constant_s"]
    passed = (
        not any(n["fell"] for n in numbers.values() if isinstance(n, dict))
        and main["median_t63_s"] <= 2.0 * tau + TRUNK_TICK_S
        and main["force_rms_error_vs_level_n"] < 15.0
    )
    summary = (
        f"{duration_s:g} s standing runs. G_lin = 100: t63 {main['median_t63_s'] * 1e3:.0f} ms "
        f"(1/G = {tau * 1e3:.0f} ms), settling "
        f"{main['median_settling_time_s'] * 1e3:.0f} ms (median over the steps); force RMS error "
        f"{main['force_rms_error_vs_level_n']:.1f} N against the step levels, "
        f"{main['force_rms_error_vs_truth_n']:.1f} N against the noisy force (noise 20 N); torque "
        f"{main['torque_rms_error_vs_truth_nm']:.1f} N m. Eq. (36): force "
        f"{numbers['paper_gains_eq36']['force_rms_error_vs_level_n']:.1f} N. Defaults (G_lin = "
        f"{default_gain:g}): {numbers['defaults']['force_rms_error_vs_level_n']:.1f} N, t63 "
        f"{numbers['defaults']['median_t63_s'] * 1e3:.0f} ms."
    )
    paper = {
        "figure": "Fig. 18",
        "setup": "HyQ standing, pure force at [-0.6, 0, 0.08] m (base), random steps 40-200 N in magnitude and "
        "direction, white noise N(0, 20) N",
        "gains": "G_lin = diag(100), G_ang = diag(10) in simulation (diag(10), diag(1) on the real robot)",
        "claim": "the estimator follows promptly the step changes; a small filtering of the noise by the "
        "observer dynamics",
        "eq36_vs_eq34": "no significant improvement seen with eq. (36)",
        "numbers": "none given (plot only)",
        "ours": "the direction is fixed (oblique) per run: the contract's random_steps has one direction",
    }
    return ExperimentResult("observer", _clean(numbers), paper, [str(png)], passed, summary)


EXPERIMENT = Experiment(
    name="observer",
    description="Fig. 18: the disturbance observer's estimate of random force steps on a standing HyQ (VIII)",
    run=run,
    quick=partial(run, duration_s=QUICK_DURATION_S),
)
