"""Fig. 12 (Section IV-D, eqs. 20-21): time rescheduling of a quintic during its phase.

A rest-to-rest quintic from 0 to 1 (a unit displacement, plotted in [m]; the paper's figure gives no axis
values, so the unit step is our choice) of duration T_f = 1 s is rescheduled at t = 0.5 s to T'_f = 0.7 s
(fast) and to T'_f = 1.5 s (slow) with `Quintic.reschedule`, the paper's method: the new quintic passes
through the current point at the switch and keeps v0, a0, pf, vf, af, only its virtual start p'_0 moves.

Measured: the position jump at the switch (the paper's claim: continuous), the velocity and acceleration
just before and after (the method does not keep them: we report the jump), the state at the new end time
and the peak |velocity| and |acceleration| after the switch. For comparison, the same peaks for our C2
alternative `Quintic.replan_from_current`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quadcrawl.experiments import Experiment, ExperimentResult
from quadcrawl.mathx.quintic import Quintic

__all__ = ["EXPERIMENT", "run"]

P_START_M = 0.0  # [m] start of the original rest-to-rest quintic (our choice)
P_TARGET_M = 1.0  # [m] its target
T_F_S = 1.0  # [s] original duration T_f (Fig. 12)
T_SWITCH_S = 0.5  # [s] rescheduling instant t-bar (Fig. 12)
CASES_S = {"fast": 0.7, "slow": 1.5}  # [s] new durations T'_f (Fig. 12 upper and lower plot)
JUMP_TOL_M = 1e-3  # [m] position jump allowed at the switch
TARGET_TOL = 1e-6  # [m], [m/s] final position error and velocity allowed at T'_f
N_SAMPLES = 2001  # samples per curve for the peaks and the plot


def _sample(q: Quintic, t0: float, t1: float, n: int = N_SAMPLES) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times (n,) [s] and the first component's position (n,) [m] and velocity (n,) [m/s] on [t0, t1]."""
    ts = np.linspace(t0, t1, n)
    pva = np.array([[x[0] for x in q.eval(t)] for t in ts])
    return ts, pva[:, 0], pva[:, 1]


def _peaks(q: Quintic, t0: float, t1: float) -> tuple[float, float]:
    """Max |velocity| [m/s] and |acceleration| [m/s^2] of q's first component on [t0, t1], sampled."""
    pva = np.array([[x[0] for x in q.eval(t)] for t in np.linspace(t0, t1, N_SAMPLES)])
    return float(np.max(np.abs(pva[:, 1]))), float(np.max(np.abs(pva[:, 2])))


def _measure(original: Quintic, duration_new: float) -> tuple[Quintic, dict]:
    """The rescheduled quintic for T'_f = duration_new [s] and its numbers."""
    tb = T_SWITCH_S
    new = original.reschedule(tb, duration_new)  # eqs. (20)-(21)
    p_b, v_b, a_b = (float(x[0]) for x in original.eval(tb))
    p_a, v_a, a_a = (float(x[0]) for x in new.eval(tb))
    p_f, v_f, a_f = (float(x[0]) for x in new.eval(duration_new))
    v_max, a_max = _peaks(new, tb, duration_new)
    c2 = original.replan_from_current(tb, duration_new)
    v_max_c2, a_max_c2 = _peaks(c2, 0.0, c2.duration)
    numbers = {
        "duration_new_s": duration_new,
        "virtual_start_p0_new_m": float(new.eval(0.0)[0][0]),
        "position_before_switch_m": p_b,
        "position_after_switch_m": p_a,
        "position_jump_m": abs(p_a - p_b),
        "velocity_before_switch_mps": v_b,
        "velocity_after_switch_mps": v_a,
        "velocity_jump_mps": v_a - v_b,
        "acceleration_before_switch_mps2": a_b,
        "acceleration_after_switch_mps2": a_a,
        "acceleration_jump_mps2": a_a - a_b,
        "final_position_m": p_f,
        "final_position_error_m": abs(p_f - P_TARGET_M),
        "final_velocity_mps": v_f,
        "final_acceleration_mps2": a_f,
        "max_abs_velocity_after_switch_mps": v_max,
        "max_abs_acceleration_after_switch_mps2": a_max,
        "c2_replan_max_abs_velocity_mps": v_max_c2,
        "c2_replan_max_abs_acceleration_mps2": a_max_c2,
    }
    return new, numbers


def _plot(original: Quintic, rescheduled: dict[str, Quintic], path: Path) -> None:
    """Two rows like Fig. 12 (upper: fast, lower: slow), position and velocity columns; writes a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t_end = max([T_F_S, *CASES_S.values()])
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True, constrained_layout=True)
    t_o, p_o, v_o = _sample(original, 0.0, T_F_S)
    for row, (case, new) in enumerate(rescheduled.items()):
        Tn = new.duration
        t_v, p_v, v_v = _sample(new, 0.0, T_SWITCH_S, 400)  # the new polynomial before the switch (not run)
        t_n, p_n, v_n = _sample(new, T_SWITCH_S, Tn)
        for col, (y_o, y_v, y_n, label) in enumerate(
            ((p_o, p_v, p_n, "position [m]"), (v_o, v_v, v_n, "velocity [m/s]"))
        ):
            ax = axes[row, col]
            ax.plot(t_o, y_o, color="tab:blue", lw=2, label=f"original, $T_f$ = {T_F_S:g} s")
            ax.plot(
                t_v, y_v, color="tab:red", lw=1, ls=":", alpha=0.6, label="new polynomial before $\\bar t$ (not run)"
            )
            ax.plot(t_n, y_n, color="tab:red", lw=2, label=f"rescheduled, $T'_f$ = {Tn:g} s")
            ax.axvline(T_SWITCH_S, color="0.4", ls="--", lw=1)
            y_before = float(np.interp(T_SWITCH_S, t_o, y_o))
            ax.plot([T_SWITCH_S], [y_before], "o", mfc="none", mec="k", ms=7, label="just before the switch")
            ax.plot([T_SWITCH_S], [y_n[0]], "o", color="k", ms=4, label=f"just after ($\\bar t$ = {T_SWITCH_S:g} s)")
            lo, hi = min(y_o.min(), y_n.min()), max(y_o.max(), y_n.max())  # the run curves, not the virtual part
            pad = 0.08 * (hi - lo)
            ax.set_ylim(lo - pad, hi + pad)
            ax.axvline(Tn, color="tab:red", ls="-.", lw=0.8, alpha=0.6)
            ax.set_ylabel(label)
            ax.set_xlim(0.0, t_end + 0.05)
            ax.grid(alpha=0.3)
            ax.set_title(f"{case}: $T_f$ = {T_F_S:g} s $\\to$ $T'_f$ = {Tn:g} s, {label.split()[0]}", fontsize=10)
        axes[row, 0].legend(fontsize=8, loc="best")
    for ax in axes[1]:
        ax.set_xlabel("time t [s]")
    fig.suptitle("Time rescheduling (Fig. 12, eqs. 20-21)")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run(out_dir: Path) -> ExperimentResult:
    """Reproduce Fig. 12 into ``out_dir`` (exists): ``rescheduling.png``; returns the numbers."""
    out_dir = Path(out_dir)
    original = Quintic.rest_to_rest(P_START_M, P_TARGET_M, T_F_S)
    rescheduled: dict[str, Quintic] = {}
    numbers: dict = {
        "original": {
            "start_m": P_START_M,
            "target_m": P_TARGET_M,
            "duration_s": T_F_S,
            "switch_time_s": T_SWITCH_S,
            "max_abs_velocity_mps": _peaks(original, 0.0, T_F_S)[0],
            "max_abs_acceleration_mps2": _peaks(original, 0.0, T_F_S)[1],
        }
    }
    for case, Tn in CASES_S.items():
        rescheduled[case], numbers[case] = _measure(original, Tn)
    png = out_dir / "rescheduling.png"
    _plot(original, rescheduled, png)

    passed = all(
        numbers[c]["position_jump_m"] < JUMP_TOL_M
        and numbers[c]["final_position_error_m"] < TARGET_TOL
        and abs(numbers[c]["final_velocity_mps"]) < TARGET_TOL
        for c in CASES_S
    )
    f, s = numbers["fast"], numbers["slow"]
    summary = (
        f"switch at {T_SWITCH_S:g} s: position jump {f['position_jump_m']:.1e} m (fast, T'_f=0.7 s) and "
        f"{s['position_jump_m']:.1e} m (slow, T'_f=1.5 s); target reached at T'_f in both. Velocity is not "
        f"continuous: {f['velocity_before_switch_mps']:.3f} -> {f['velocity_after_switch_mps']:.3f} m/s (fast), "
        f"{s['velocity_before_switch_mps']:.3f} -> {s['velocity_after_switch_mps']:.3f} m/s (slow)."
    )
    paper = {
        "figure": "Fig. 12",
        "original_duration_s": T_F_S,
        "switch_time_s": T_SWITCH_S,
        "new_durations_s": dict(CASES_S),
        "claim": "the new polynomial passes through the same point at the moment of the rescheduling and "
        "continues from t-bar with the new duration, keeping the other boundary conditions (Section IV-D)",
        "velocity_continuity": "not claimed: only the initial point p0 is re-solved (eq. 21)",
        "axis_values": "not given in the paper: unit rest-to-rest step 0 -> 1 chosen here",
    }
    return ExperimentResult("rescheduling", numbers, paper, [str(png)], passed, summary)


EXPERIMENT = Experiment(
    name="rescheduling",
    description="Fig. 12: quintic rescheduled at 0.5 s from T_f = 1 s to 0.7 s and 1.5 s (eqs. 20-21)",
    run=run,
)
