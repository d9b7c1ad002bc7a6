"""Fig. 19 (Section VIII-C): GRF tracking with and without the compensation of the estimated wrench (eq. 37).

The standing random-steps runs of :mod:`quadcrawl.experiments.standing_disturbance` (the paper's simulation
gains G_lin = 100, G_ang = 10) with ``controller.disturbance_compensation`` off and on. Measured: the norm of the
GRF tracking error (the QP's forces against the true contact forces, stacked over the stance feet) per trunk
tick, its mean and RMS, the ratio off / on (the paper: almost two orders of magnitude), and the CoM's distance
from its reference (without compensation the virtual model's spring takes the force: f / K_p). The pair is run
again without the force's white noise, which no observer follows (it sets the floor of the error with
compensation). The quick variant runs the four cases for 6 s instead of 20 s.
"""

from __future__ import annotations

from functools import partial
from pathlib import Path

import numpy as np

from quadcrawl.experiments import Experiment, ExperimentResult
from quadcrawl.experiments.standing_disturbance import QUICK_DURATION_S

__all__ = ["EXPERIMENT", "run"]

GAINS = {"observer.gain_lin": 100.0, "observer.gain_ang": 10.0}
CASES = {"without": False, "with": True}


def _numbers(rec) -> dict:
    g = rec.grf_err
    return {
        "fell": rec.fell,
        "grf_error_norm_mean_n": round(float(np.mean(g)), 2),
        "grf_error_norm_rms_n": round(float(np.sqrt(np.mean(g * g))), 2),
        "grf_error_norm_median_n": round(float(np.median(g)), 2),
        "grf_error_norm_p95_n": round(float(np.percentile(g, 95)), 2),
        "com_error_rms_m": round(float(np.sqrt(np.mean(rec.com_err**2))), 4),
        "com_error_max_m": round(float(np.max(rec.com_err)), 4),
    }


def _plot(records: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True, constrained_layout=True)
    colors = {"without": "tab:blue", "with": "tab:red"}
    for case, rec in records.items():
        axes[0].semilogy(rec.t, np.maximum(rec.grf_err, 1e-2), color=colors[case], lw=0.8,
                         label=f"{case} compensation")  # fmt: skip
        axes[1].plot(rec.t, rec.com_err * 100.0, color=colors[case], lw=1.0, label=f"{case} compensation")
    rec = next(iter(records.values()))
    ax2 = axes[0].twinx()
    ax2.plot(rec.t, rec.level, color="0.5", lw=0.8, ls="--")
    ax2.set_ylabel("force step level [N] (dashed)")
    axes[0].set_ylabel("|GRF tracking error| [N]")
    axes[0].legend(fontsize=8, loc="upper left")
    axes[0].grid(alpha=0.3, which="both")
    axes[1].set_ylabel("|CoM - reference| [cm]")
    axes[1].set_xlabel("time [s]")
    axes[1].grid(alpha=0.3)
    fig.suptitle("Fig. 19: norm of the GRF tracking error with (red) and without (blue) compensation")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(out_dir: Path, duration_s: float | None = None) -> ExperimentResult:
    """Reproduce Fig. 19 into ``out_dir``: ``compensation.png``; returns the numbers. ``duration_s``: simulated
    time of each standing run (default ``standing_disturbance.DURATION_S``)."""
    from quadcrawl.experiments.standing_disturbance import DURATION_S, simulate_standing

    out_dir = Path(out_dir)
    d = DURATION_S if duration_s is None else duration_s
    records = {
        case: simulate_standing({**GAINS, "disturbance_compensation": on}, duration_s=d) for case, on in CASES.items()
    }
    numbers: dict = {case: _numbers(rec) for case, rec in records.items()}
    # the same steps without their white noise (which no observer can follow at 1 kHz: it sets the floor)
    for case, on in CASES.items():
        numbers[f"{case}_noise_free"] = _numbers(
            simulate_standing({**GAINS, "disturbance_compensation": on}, duration_s=d, noise_std_n=0.0)
        )
    for suffix in ("", "_noise_free"):
        off, on = numbers[f"without{suffix}"], numbers[f"with{suffix}"]
        numbers[f"ratio_mean{suffix}"] = round(off["grf_error_norm_mean_n"] / on["grf_error_norm_mean_n"], 2)
        numbers[f"ratio_rms{suffix}"] = round(off["grf_error_norm_rms_n"] / on["grf_error_norm_rms_n"], 2)
    numbers["duration_s"] = d
    png = out_dir / "compensation.png"
    _plot(records, png)
    off, on = numbers["without"], numbers["with"]
    passed = not any(n["fell"] for n in numbers.values() if isinstance(n, dict)) and numbers["ratio_mean"] > 1.0
    summary = (
        f"{d:g} s standing runs. GRF tracking error norm: {off['grf_error_norm_mean_n']:.1f} N mean without "
        f"compensation, "
        f"{on['grf_error_norm_mean_n']:.1f} N with (x{numbers['ratio_mean']:.1f}; paper: almost two orders of "
        f"magnitude); without the force's 20 N white noise "
        f"{numbers['without_noise_free']['grf_error_norm_mean_n']:.1f} N vs "
        f"{numbers['with_noise_free']['grf_error_norm_mean_n']:.1f} N (x{numbers['ratio_mean_noise_free']:.1f}). "
        f"CoM error {off['com_error_rms_m'] * 100:.1f} cm vs {on['com_error_rms_m'] * 100:.1f} cm RMS."
    )
    paper = {
        "figure": "Fig. 19",
        "claim": "the compensation improves the GRF tracking by almost two orders of magnitude",
        "ratio": "~100 (read from the plot)",
        "setup": "the Fig. 18 simulation: standing HyQ, random force steps at [-0.6, 0, 0.08] m (base)",
    }
    return ExperimentResult("compensation", numbers, paper, [str(png)], passed, summary)


EXPERIMENT = Experiment(
    name="compensation",
    description="Fig. 19: GRF tracking error with and without the compensation of the estimated wrench (eq. 37)",
    run=run,
    quick=partial(run, duration_s=QUICK_DURATION_S),
)
