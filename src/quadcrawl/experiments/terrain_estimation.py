"""Section VI-C/D: the smart terrain estimator on a pallet (one foot, the lateral pair, the "diamond").

HyQ crawls blind at 0.1 m/s past a pallet under its left feet (the built-in scenario ``pallet``): first LF
alone stands on it, then LF and LH (the lateral pair), then LF steps off (LH alone on it) and LH too. The
crossing is run twice, with the plain vertical fit (eqs. 24-26, ``terrain_estimator = "vertical"``) and with
the smart correction (eqs. 29-31, ``"smart"``). A third case builds the paper's "diamond": a short crawl on
flat ground gives the first-cycle touchdown points of RH (the first leg to step) and LF (the last); two
small pallets of the same height placed there make the four stance feet, after LF's touchdown, two diagonal
feet up and two down.

Measured, at every body-motion start (where the planner fits the plane): the stance feet (the simulator's
foot sites) and which of them stand on a pallet, the e_LS of the vertical fit through them (Section VI-C,
e_LS = ||A x - b||_2) and the one the planner computed from its own state estimate (``plane_history``).
Closed form: for 4 feet the fit's residual vector lies in the one-dimensional null space of A^T, spanned by
a unit vector v; feet raised by h give e_LS = h |sum_{raised} v_k|. On a rectangle v = (1, -1, 1, -1) / 2
in the order LF, RF, LH, RH: one foot up gives h / 2, a diagonal pair h, a lateral pair 0.
Also the trunk's vertical excursion (max - min of the base height) and its roll / pitch excursions in each
phase, plain fit vs smart estimator. The paper: the smart estimator removes the "up and down" motion while
one foot is on the pallet (Section VI-D), and keeps the plane in the diamond.

The up-and-down motion (the headline) is measured on the true whole-robot CoM height while LF alone stands on
the pallet, from LF's second body-motion start there to LH's touchdown on the pallet. The first body motion
on the pallet is left out: there the CoM makes the one-off rise that both estimators share, a quarter of the
pallet height on average, because the plane passes through the feet's mean (the vertical fit's offset; the
correction of eqs. 29-31 changes only the normal); that rise is reported separately (mean CoM height in the
window minus that on flat ground before the pallet). Listed per estimator: the CoM height's excursion
(max - min) and standard deviation in the window, the range of the *planned* CoM heights (the body-motion
targets of eq. 2 started in the window: what the terrain plane asks for), the trunk's roll / pitch
excursions, and, as the floor that no estimator removes (the legs' swings and the trunk controller's
tracking), the same CoM figures on flat ground before the pallet. With the smart estimator the planned
heights are level (Section VI-C); what its true CoM shows beyond the flat-ground floor comes from LF's
touchdowns on the pallet when its blind foothold is put on the level plane, 3/4 of the pallet's height under
the pallet's top: the foot is driven into the pallet and the trunk jolts up (the foothold is the planner's).

The quick variant stops each crossing at ``QUICK_CROSSING_S`` (LH has stepped onto the pallet: the one-foot
window is complete; the later phases and the goal are not reached) and keeps the diamond as it is; its check
asks for no fall instead of the goal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np

from quadcrawl.experiments import Experiment, ExperimentResult

__all__ = ["EXPERIMENT", "run"]

LEGS = ("LF", "RF", "LH", "RH")  # quadcrawl's leg order
SCENARIO = "pallet"  # built-in scenario of the crossing
ESTIMATORS = ("vertical", "smart")  # plain vertical fit vs the Section VI-C correction
PAPER_E_LS_ONE_FOOT_M = 0.02  # [m] Section VI-D, "single pallet example"
PAPER_E_LS_DIAMOND_M = 0.031  # [m] Section VI-D, "diamond" support
PAPER_THRESHOLD_M = 0.002  # [m] threshold of intervention of the correction (Section VI-D)
DIAMOND_PALLET_SIZE_M = (0.25, 0.25)  # [m] footprint of each of the two diamond pallets (our choice)
DIAMOND_LEARN_S = 4.0  # [s] flat crawl that gives the first-cycle touchdowns of RH and LF
DIAMOND_AFTER_S = 3.0  # [s] the diamond run goes on this long after the diamond's body-motion start
FLAT_SKIP = 2  # body motions left out of the flat-ground window: the first lowers the trunk from its start pose
QUICK_CROSSING_S = 24.0  # [s] the quick variant's crossings: LH is on the pallet by then (the one-foot window done)
UP_DOWN_RATIO = 0.75  # the check: smart CoM excursion below this share of the plain fit's (one foot on)
PLANNED_RATIO = 0.2  # ... and the range of its planned CoM heights below this share of the plain fit's
PHASES = {  # phase name -> the set of feet on the pallet
    "one_foot_LF": frozenset({"LF"}),
    "lateral_pair": frozenset({"LF", "LH"}),
    "one_foot_LH": frozenset({"LH"}),
}


@dataclass
class _Run:
    """What one simulation recorded: trunk series and the stance feet at every body-motion start."""

    t: list[float] = field(default_factory=list)  # [s]
    base: list[np.ndarray] = field(default_factory=list)  # (3,) [m] base origin (truth)
    com: list[np.ndarray] = field(default_factory=list)  # (3,) [m] whole-robot CoM (truth)
    rpy: list[np.ndarray] = field(default_factory=list)  # (3,) [rad] trunk roll, pitch, yaw (truth)
    events: list[dict] = field(default_factory=list)  # one per body-motion start
    touchdowns: list[tuple[float, str, np.ndarray]] = field(default_factory=list)  # (t, leg, foot (3,) [m])
    fell: bool = False
    fall_reason: str = ""
    goal_reached: bool = False


def _null_vector(feet_xy: np.ndarray) -> np.ndarray:
    """Unit vector (4,) spanning the null space of A^T, A = [x y 1] of the 4 feet (4, 2) (eq. 25)."""
    A = np.column_stack([feet_xy, np.ones(len(feet_xy))])
    _, _, Vt = np.linalg.svd(A.T)
    v = Vt[-1]
    return v if v[0] >= 0.0 else -v


def _closed_form_e_ls(feet_xy: np.ndarray, raised: np.ndarray, height: float) -> float:
    """e_LS [m] of the vertical fit when the feet ``raised`` (4,) bool are ``height`` [m] above the others."""
    v = _null_vector(feet_xy)
    return float(abs(height * v[raised].sum()))


class _Recorder:
    """An observer of the closed loop (the :class:`quadcrawl.sim.loop.Observer` protocol) that fills ``rec``:
    at every trunk tick the trunk's truth; at every body-motion start (a new entry of the planner's
    ``plane_history``) the stance feet and the planes' residuals; at every touchdown (a transition to LOAD)
    the foot; at the end of every body motion (the transition to UNLOAD) the CoM reference's height, which
    rests there at the body motion's target (eq. 2)."""

    def __init__(self, rec: _Run) -> None:
        self.rec = rec

    def on_start(self, loop) -> None:
        from quadcrawl.estimation.terrain_plane import vertical_fit
        from quadcrawl.mathx.rotations import matrix_to_rpy, quat_xyzw_to_matrix
        from quadcrawl.planning.state_machine import Phase

        self._fit, self._load, self._unload = vertical_fit, Phase.LOAD, Phase.UNLOAD
        self._rpy = lambda quat_xyzw: matrix_to_rpy(quat_xyzw_to_matrix(quat_xyzw))
        self.n_planes = self.n_trans = 0

    def on_tick(self, loop) -> None:
        if not loop.trunk:  # the planner and its histories change on trunk ticks only
            return None
        rec, world, ctrl = self.rec, loop.world, loop.controller
        planner = ctrl.planner
        history = planner.plane_history
        while self.n_planes < len(history):  # a body motion started on this tick: the plane was just fitted
            t_fit, plane = history[self.n_planes]
            self.n_planes += 1
            feet = world.feet_pos_in_world()
            rec.events.append(
                {
                    "t": float(t_fit),
                    "feet": feet,
                    "e_ls_true": self._fit(feet).residual,
                    "e_ls_planner": float(plane.residual),
                    "plane_roll": float(plane.roll),
                    "plane_pitch": float(plane.pitch),
                    "com_target_z": math.nan,  # the CoM target's height [m], known at the body motion's end
                }
            )
        transitions = planner.transitions
        while self.n_trans < len(transitions):
            tr = transitions[self.n_trans]
            self.n_trans += 1
            if tr.to is self._load:  # the leg that touched down
                rec.touchdowns.append((float(tr.t), LEGS[tr.leg], world.feet_pos_in_world()[tr.leg]))
            elif tr.to is self._unload and rec.events:  # the body motion came to rest at its target
                rec.events[-1]["com_target_z"] = float(ctrl.plan.trunk.com_pos[2])
        truth = world.truth()
        rec.t.append(world.time)
        rec.base.append(np.array(truth.base_pos, dtype=float))
        rec.com.append(world.com_in_world())
        rec.rpy.append(self._rpy(truth.base_quat_xyzw))
        return None

    def on_end(self, loop) -> None:
        pass


def _simulate(scn, until_t: float | None = None, stop_on_goal: bool = True) -> tuple[_Run, object]:
    """Run ``scn`` closed-loop (until ``until_t`` [s] or its duration / goal / a fall); returns the record."""
    from quadcrawl.config import ControllerParams
    from quadcrawl.controller import build_controller
    from quadcrawl.sim.loop import ClosedLoop, FallCheck, GoalCheck, scenario_commands
    from quadcrawl.sim.world import World

    ctrl = build_controller(ControllerParams.from_table(scn.controller))
    world = World(scn, ctrl.posture, robot=ctrl.robot)
    rec = _Run()
    fall, goal = FallCheck(), GoalCheck.of(scn.goal, stop=stop_on_goal)
    t_end = scn.duration_s if until_t is None else min(until_t, scn.duration_s)
    ClosedLoop(world, ctrl, scenario_commands(scn, ctrl)).run(t_end, [_Recorder(rec), fall, goal])
    rec.fell, rec.fall_reason = fall.fell, fall.reason or ""
    rec.goal_reached = goal.reached_before(fall)
    return rec, world


def _label_events(rec: _Run, ground_z: float, height: float) -> None:
    """Mark each event's feet on a pallet: higher than the ground feet by more than half its height."""
    for ev in rec.events:
        raised = ev["feet"][:, 2] > ground_z + 0.5 * height
        ev["raised"] = raised
        ev["on_pallet"] = frozenset(leg for leg, r in zip(LEGS, raised, strict=True) if r)
        ev["e_ls_closed_form"] = _closed_form_e_ls(ev["feet"][:, :2], raised, height)


def _phase_windows(rec: _Run, feet_up: frozenset) -> list[tuple[float, float, dict]]:
    """Intervals [t_i, t_{i+1}) between body-motion starts whose stance has exactly ``feet_up`` raised."""
    out = []
    t_last = rec.t[-1] if rec.t else 0.0
    for i, ev in enumerate(rec.events):
        if ev["on_pallet"] == feet_up:
            t1 = rec.events[i + 1]["t"] if i + 1 < len(rec.events) else t_last
            out.append((ev["t"], t1, ev))
    return out


def _merge(windows: list[tuple[float, float, dict]]) -> tuple[float, float] | None:
    """The span (t0, t1) [s] of the first run of consecutive windows, None if there are none."""
    if not windows:
        return None
    t0, t1 = windows[0][0], windows[0][1]
    for a, b, _ in windows[1:]:
        if a - t1 > 1e-6:
            break
        t1 = b
    return t0, t1


def _excursions(rec: _Run, span: tuple[float, float] | None) -> dict | None:
    """Trunk excursions (max - min) over span (t0, t1) [s]: base and CoM height [m], roll and pitch [deg]."""
    if span is None:
        return None
    t = np.asarray(rec.t)
    m = (t >= span[0]) & (t < span[1])
    if not m.any():
        return None
    base_z = np.asarray(rec.base)[:, 2]
    com_z = np.asarray(rec.com)[:, 2]
    rpy = np.degrees(np.asarray(rec.rpy))
    return {
        "t_start_s": round(float(span[0]), 3),
        "t_end_s": round(float(span[1]), 3),
        "base_z_excursion_m": float(np.ptp(base_z[m])),
        "com_z_excursion_m": float(np.ptp(com_z[m])),
        "roll_excursion_deg": float(np.ptp(rpy[m, 0])),
        "pitch_excursion_deg": float(np.ptp(rpy[m, 1])),
    }


def _one_foot_window(rec: _Run, ground_z: float, height: float) -> tuple[float, float] | None:
    """[t0, t1) [s] with LF alone on the pallet, the common step-on rise done: from the second body-motion start
    with LF alone on it to LH's touchdown on the pallet (or the end of LF's phase). None if too short."""
    windows = _phase_windows(rec, PHASES["one_foot_LF"])
    if len(windows) < 2:
        return None
    t0 = windows[1][0]
    t_lh = [t for t, leg, foot in rec.touchdowns if leg == "LH" and t > t0 and foot[2] > ground_z + 0.5 * height]
    span = _merge(windows)
    t1 = min(t_lh[0], span[1]) if t_lh else span[1]
    return (t0, t1) if t1 > t0 else None


def _flat_window(rec: _Run) -> tuple[float, float] | None:
    """[t0, t1) [s] on flat ground before the pallet: from body-motion start FLAT_SKIP to the start of the body
    motion whose swing steps onto the pallet. None if there is no such stretch."""
    i_on = next((i for i, ev in enumerate(rec.events) if ev["on_pallet"]), None)
    if i_on is None or i_on - 1 <= FLAT_SKIP:
        return None
    return rec.events[FLAT_SKIP]["t"], rec.events[i_on - 1]["t"]


def _level_motion(rec: _Run, span: tuple[float, float] | None) -> dict | None:
    """Vertical motion of the CoM over span (t0, t1) [s] (true whole-robot CoM).

    com_z_excursion_m (max - min), com_z_std_m, com_z_mean_m [m] of the CoM height; planned_com_z_range_m
    [m] the range (max - min) of the CoM targets' heights of the body motions started in the span (None
    for fewer than two); roll / pitch excursions [deg] of the trunk.
    """
    if span is None:
        return None
    t = np.asarray(rec.t)
    m = (t >= span[0]) & (t < span[1])
    if m.sum() < 2:
        return None
    com_z = np.asarray(rec.com)[m, 2]
    rpy = np.degrees(np.asarray(rec.rpy)[m])
    planned = [ev["com_target_z"] for ev in rec.events if span[0] <= ev["t"] < span[1]]
    planned = [z for z in planned if not math.isnan(z)]  # NaN: a body motion cut short (no target reached)
    return {
        "t_start_s": round(float(span[0]), 3),
        "t_end_s": round(float(span[1]), 3),
        "n_body_motions": len(planned),
        "com_z_excursion_m": float(np.ptp(com_z)),
        "com_z_std_m": float(np.std(com_z)),
        "com_z_mean_m": float(np.mean(com_z)),
        "planned_com_z_range_m": float(np.ptp(planned)) if len(planned) > 1 else None,
        "roll_excursion_deg": float(np.ptp(rpy[:, 0])),
        "pitch_excursion_deg": float(np.ptp(rpy[:, 1])),
    }


def _e_ls_stats(windows: list[tuple[float, float, dict]]) -> dict | None:
    """e_LS [m] of the vertical fit over the body-motion starts of a phase (truth feet, planner, closed form)."""
    if not windows:
        return None
    evs = [w[2] for w in windows]
    true = np.array([e["e_ls_true"] for e in evs])
    return {
        "n_body_motions": len(evs),
        "e_ls_first_m": float(true[0]),
        "e_ls_mean_m": float(true.mean()),
        "e_ls_min_m": float(true.min()),
        "e_ls_max_m": float(true.max()),
        "e_ls_planner_first_m": float(evs[0]["e_ls_planner"]),
        "e_ls_closed_form_first_m": float(evs[0]["e_ls_closed_form"]),
        "plane_roll_first_deg": math.degrees(evs[0]["plane_roll"]),
        "plane_pitch_first_deg": math.degrees(evs[0]["plane_pitch"]),
        "plane_roll_max_abs_deg": float(max(abs(math.degrees(e["plane_roll"])) for e in evs)),
        "plane_pitch_max_abs_deg": float(max(abs(math.degrees(e["plane_pitch"])) for e in evs)),
    }


def _with(scn, controller: dict | None = None, terrain: list | None = None, **top):
    """A copy of the scenario ``scn`` with the controller table updated / terrain replaced, re-validated."""
    from quadcrawl.sim.scenario import parse_scenario, scenario_to_dict

    data = scenario_to_dict(scn)
    data["controller"] = {**dict(data.get("controller") or {}), **(controller or {})}
    if terrain is not None:
        data["terrain"] = terrain
    data.update(top)
    return parse_scenario(data, scn.source)


def _pallet_height(scn) -> float:
    from quadcrawl.sim.scenario import Box

    boxes = [e for e in scn.terrain if isinstance(e, Box)]
    if len(boxes) != 1:
        raise ValueError(f"scenario {scn.name!r}: expected exactly one box (the pallet), found {len(boxes)}")
    return float(boxes[0].size[2])


def _crossing(scn, estimator: str, until_t: float | None = None) -> tuple[_Run, dict]:
    """The pallet crossing with ``estimator`` (to the goal, or stopped at ``until_t`` [s]): record and numbers."""
    height = _pallet_height(scn)
    rec, _ = _simulate(_with(scn, {"terrain_estimator": estimator}), until_t=until_t)
    ground_z = float(np.median(rec.events[0]["feet"][:, 2])) if rec.events else 0.0
    _label_events(rec, ground_z, height)
    numbers: dict = {
        "terrain_estimator": estimator,
        "fell": rec.fell,
        "fall_reason": rec.fall_reason,
        "goal_reached": rec.goal_reached,
        "sim_time_s": round(rec.t[-1], 3) if rec.t else 0.0,
        "touchdowns": len(rec.touchdowns),
        "phases": {},
    }
    crossing = [ev["t"] for ev in rec.events if ev["on_pallet"]]
    for name, up in PHASES.items():
        windows = _phase_windows(rec, up)
        numbers["phases"][name] = {"e_ls": _e_ls_stats(windows), "trunk": _excursions(rec, _merge(windows))}
    one = _level_motion(rec, _one_foot_window(rec, ground_z, height))
    flat = _level_motion(rec, _flat_window(rec))
    rise = one["com_z_mean_m"] - flat["com_z_mean_m"] if one is not None and flat is not None else None
    numbers["up_and_down"] = {"one_foot_LF": one, "flat_ground": flat, "step_on_rise_m": rise}
    if crossing:
        i_last = max(i for i, ev in enumerate(rec.events) if ev["on_pallet"])
        t_off = rec.events[i_last + 1]["t"] if i_last + 1 < len(rec.events) else rec.t[-1]
        numbers["crossing"] = _excursions(rec, (crossing[0], t_off))
    else:
        numbers["crossing"] = None
    return rec, numbers


def _diamond(scn, height: float) -> tuple[dict, dict]:
    """The diamond case with each estimator: pallets under RH's and LF's first-cycle touchdowns."""
    flat = _with(scn, terrain=[], goal={"x_m": 100.0})  # no goal stop within the short runs
    learn, _ = _simulate(flat, until_t=DIAMOND_LEARN_S)
    first: dict[str, np.ndarray] = {}
    for _t, leg, foot in learn.touchdowns:
        first.setdefault(leg, foot)
    if "RH" not in first or "LF" not in first:
        raise RuntimeError(f"diamond: the flat crawl did not step RH and LF within {DIAMOND_LEARN_S} s")
    sx, sy = DIAMOND_PALLET_SIZE_M
    terrain = [
        {"type": "box", "position": [float(first[leg][0]), float(first[leg][1])], "size": [sx, sy, height]}
        for leg in ("RH", "LF")
    ]
    t_lf = next(t for t, leg, _ in learn.touchdowns if leg == "LF")
    out: dict = {
        "pallet_size_m": [sx, sy, height],
        "pallets_at_m": {leg: [round(float(first[leg][0]), 4), round(float(first[leg][1]), 4)] for leg in ("RH", "LF")},
    }
    per_est: dict = {}
    ground_z = float(np.median(learn.events[0]["feet"][:, 2]))
    for est in ESTIMATORS:
        scn_d = _with(scn, {"terrain_estimator": est}, terrain=terrain, goal={"x_m": 100.0})
        rec, _ = _simulate(scn_d, until_t=t_lf + DIAMOND_AFTER_S + 1.0)
        _label_events(rec, ground_z, height)
        ev = next((e for e in rec.events if e["on_pallet"] == frozenset({"LF", "RH"})), None)
        per_est[est] = {
            "fell": rec.fell,
            "diamond_found": ev is not None,
            "t_s": round(ev["t"], 3) if ev else None,
            "feet_z_m": ev["feet"][:, 2].round(4).tolist() if ev else None,
            "e_ls_m": float(ev["e_ls_true"]) if ev else None,
            "e_ls_planner_m": float(ev["e_ls_planner"]) if ev else None,
            "e_ls_closed_form_m": float(ev["e_ls_closed_form"]) if ev else None,
            "plane_roll_deg": math.degrees(ev["plane_roll"]) if ev else None,
            "plane_pitch_deg": math.degrees(ev["plane_pitch"]) if ev else None,
        }
    out["estimators"] = per_est
    return out, per_est


def _plot(recs: dict[str, _Run], numbers: dict, height: float, path: Path) -> None:  # pragma: no cover - plotting only
    """CoM height (with the planned heights), roll and pitch over time for both estimators, phases shaded and
    the up-and-down windows marked; e_LS per body motion."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colors = {"vertical": "tab:red", "smart": "tab:blue"}
    shade = {"one_foot_LF": "gold", "lateral_pair": "tab:green", "one_foot_LH": "tab:purple"}
    fig, axes = plt.subplots(4, 1, figsize=(11, 11), sharex=True, constrained_layout=True)
    for est, rec in recs.items():
        t = np.asarray(rec.t)
        com = np.asarray(rec.com)
        rpy = np.degrees(np.asarray(rec.rpy))
        axes[0].plot(t, com[:, 2], color=colors[est], lw=1.4, label=f"{est} fit: CoM z")
        ts = [ev["t"] for ev in rec.events]
        axes[0].step(
            ts,
            [ev["com_target_z"] for ev in rec.events],
            where="post",
            color=colors[est],
            lw=0.8,
            ls="--",
            alpha=0.7,
            label=f"{est} fit: planned CoM z (eq. 2)",
        )
        axes[1].plot(t, rpy[:, 0], color=colors[est], lw=1.4, label=f"{est} fit")
        axes[2].plot(t, rpy[:, 1], color=colors[est], lw=1.4, label=f"{est} fit")
        axes[3].plot(ts, [ev["e_ls_true"] for ev in rec.events], "o-", color=colors[est], ms=3, lw=0.8, label=est)
    ref = recs["smart"]  # shade the smart run's phases (the plain run's differ by a few tenths of a second)
    for name, up in PHASES.items():
        for i, (t0, t1, _) in enumerate(_phase_windows(ref, up)):
            for ax in axes:
                ax.axvspan(
                    t0, t1, color=shade[name], alpha=0.15, lw=0, label=name.replace("_", " ") if i == 0 else None
                )
    text = []
    for est in ESTIMATORS:  # the windows of the up-and-down figures, as bars under the curves
        ud = numbers["pallet"][est]["up_and_down"]
        for key, ls in (("one_foot_LF", "-"), ("flat_ground", ":")):
            w = ud[key]
            if w is None:
                continue
            z = float(np.min(np.asarray(recs[est].com)[:, 2])) - (0.004 if est == "smart" else 0.008)
            axes[0].plot([w["t_start_s"], w["t_end_s"]], [z, z], color=colors[est], lw=3, ls=ls, solid_capstyle="butt")
        one, flat = ud["one_foot_LF"], ud["flat_ground"]
        if one is not None:
            text.append(
                f"{est}: LF alone on (bar), CoM z max-min {100 * one['com_z_excursion_m']:.2f} cm, planned"
                f" {100 * (one['planned_com_z_range_m'] or 0.0):.2f} cm, roll {one['roll_excursion_deg']:.1f} deg,"
                f" pitch {one['pitch_excursion_deg']:.1f} deg"
                + (f"; flat ground (dotted) {100 * flat['com_z_excursion_m']:.2f} cm" if flat else "")
            )
    axes[3].axhline(PAPER_E_LS_ONE_FOOT_M, color="k", ls="--", lw=1, label="paper: one foot 0.02 m")
    axes[3].axhline(PAPER_E_LS_DIAMOND_M, color="0.4", ls="-.", lw=1, label="paper: diamond 0.031 m")
    axes[3].axhline(height / 2, color="tab:orange", ls=":", lw=1, label=f"rectangle, one foot: h/2 = {height / 2:g} m")
    for est, marker in (("vertical", "s"), ("smart", "D")):
        d = numbers["diamond"]["estimators"][est]
        if d["e_ls_m"] is not None:
            axes[3].plot(
                [d["t_s"]],
                [d["e_ls_m"]],
                marker,
                color=colors[est],
                mec="k",
                ms=6,
                label=f"diamond ({est} run): {d['e_ls_m']:.3f} m, plane roll {d['plane_roll_deg']:.1f},"
                f" pitch {d['plane_pitch_deg']:.1f} deg",
            )
    axes[0].text(0.01, 0.97, "\n".join(text), transform=axes[0].transAxes, fontsize=8, va="top")
    axes[0].set_ylabel("whole-robot CoM z [m]")
    axes[1].set_ylabel("trunk roll [deg]")
    axes[2].set_ylabel("trunk pitch [deg]")
    axes[3].set_ylabel("e_LS of the vertical fit [m]")
    axes[3].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    lo, hi = axes[0].get_ylim()
    axes[0].set_ylim(lo - 0.3 * (hi - lo), hi)  # room for the legend under the curves
    axes[0].legend(fontsize=7, loc="lower right", ncol=3)
    axes[3].legend(fontsize=7, loc="upper right", ncol=2)
    fig.suptitle(f"Terrain estimation on a {100 * height:g} cm pallet under the left feet (Section VI-C/D)")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(out_dir: Path, crossing_s: float | None = None) -> ExperimentResult:
    """Pallet crossing (plain vs smart) and the diamond into ``out_dir``: ``terrain_estimation.png``.
    ``crossing_s``: stop the crossings there (the quick variant; the check then asks for no fall, not the goal)."""
    from quadcrawl.sim.scenario import load_scenario

    out_dir = Path(out_dir)
    scn = load_scenario(SCENARIO)
    height = _pallet_height(scn)
    recs: dict[str, _Run] = {}
    pallet: dict = {}
    for est in ESTIMATORS:
        recs[est], pallet[est] = _crossing(scn, est, crossing_s)
    diamond, per_est = _diamond(scn, height)

    def _phase(est: str, name: str, key: str) -> dict | None:
        return pallet[est]["phases"][name][key]

    e_one = _phase("vertical", "one_foot_LF", "e_ls")
    e_pair = _phase("vertical", "lateral_pair", "e_ls")
    # The diamond's headline is the smart run's: its feet stand exactly at ground / pallet height (in the
    # plain run the tilted plane shifts the footholds and LF lands on the pallet's edge); both are listed.
    e_dia = per_est["smart"]["e_ls_m"]
    ud = {est: pallet[est]["up_and_down"] for est in ESTIMATORS}
    one = {est: ud[est]["one_foot_LF"] or {} for est in ESTIMATORS}
    flat = {est: ud[est]["flat_ground"] or {} for est in ESTIMATORS}

    def _r(x: float | None) -> float | None:
        return None if x is None else round(float(x), 5)

    # Flat scalars first (the command line prints them, one per line), every detail below.
    numbers: dict = {
        "pallet_height_m": height,
        "e_ls_one_foot_m": _r(e_one["e_ls_first_m"] if e_one else None),
        "e_ls_lateral_pair_m": _r(e_pair["e_ls_first_m"] if e_pair else None),
        "e_ls_diamond_m": _r(e_dia),
        "up_and_down_measured": (
            "true whole-robot CoM height while LF alone is on the pallet, from its 2nd body-motion start there (the"
            " common step-on rise done) to LH's touchdown on the pallet; [m]"
        ),
    }
    for key, src, what in (
        ("com_z_excursion", one, "com_z_excursion_m"),
        ("com_z_std", one, "com_z_std_m"),
        ("planned_com_z_range", one, "planned_com_z_range_m"),
        ("flat_ground_com_z_excursion", flat, "com_z_excursion_m"),
    ):
        for est in ESTIMATORS:
            numbers[f"up_and_down_{key}_{est}_m"] = _r(src[est].get(what))
    for est in ESTIMATORS:
        numbers[f"step_on_rise_{est}_m"] = _r(ud[est]["step_on_rise_m"])
    numbers.update(
        {
            "closed_form_rectangle_m": {"one_foot": height / 2, "lateral_pair": 0.0, "diamond": height},
            "pallet": pallet,
            "diamond": diamond,
            "e_ls_m": {
                "one_foot": e_one["e_ls_first_m"] if e_one else None,
                "one_foot_mean": e_one["e_ls_mean_m"] if e_one else None,
                "lateral_pair": e_pair["e_ls_first_m"] if e_pair else None,
                "diamond": e_dia,
            },
            "one_foot_trunk": {
                est: {**{f"phase_{k}": v for k, v in (_phase(est, "one_foot_LF", "trunk") or {}).items()}, **one[est]}
                for est in ESTIMATORS
            },
        }
    )
    ok_runs = all(
        not pallet[est]["fell"] and (crossing_s is not None or pallet[est]["goal_reached"]) for est in ESTIMATORS
    )
    if crossing_s is not None:
        numbers["crossing_stopped_at_s"] = crossing_s
    z_plain, z_smart = (one[e].get("com_z_excursion_m") for e in ESTIMATORS)
    pl_plain, pl_smart = (one[e].get("planned_com_z_range_m") for e in ESTIMATORS)
    passed = bool(
        ok_runs
        and None not in (z_plain, z_smart, pl_plain, pl_smart)
        and z_smart < UP_DOWN_RATIO * z_plain
        and pl_smart < PLANNED_RATIO * pl_plain
    )

    png = out_dir / "terrain_estimation.png"
    _plot(recs, numbers, height, png)

    def _cm(x: float | None) -> str:
        return "n/a" if x is None else f"{100 * x:.2f} cm"

    def _m(x: float | None) -> str:
        return "n/a" if x is None else f"{x:.3f} m"

    if crossing_s is None:
        outcome = "reached the goal without falling" if ok_runs else "did NOT both reach the goal without falling"
    else:
        outcome = f"did not fall before {crossing_s:g} s (stopped there: quick)" if ok_runs else "did NOT both stay up"
    ne = numbers["e_ls_m"]
    tp, ts = one["vertical"], one["smart"]
    summary = (
        f"{100 * height:g} cm pallet: e_LS of the vertical fit {_m(ne['one_foot'])} with one foot on it "
        f"(paper 0.02; rectangle closed form h/2 = {height / 2:g}), {_m(ne['lateral_pair'])} with the lateral "
        f"pair, {_m(ne['diamond'])} in the diamond (paper 0.031; rectangle h = {height:g}). Up-and-down with LF "
        f"alone on the pallet, after the common step-on rise ({_cm(ud['vertical']['step_on_rise_m'])} plain, "
        f"{_cm(ud['smart']['step_on_rise_m'])} smart): CoM height max - min {_cm(z_plain)} plain fit vs "
        f"{_cm(z_smart)} smart (std {_cm(tp.get('com_z_std_m'))} vs {_cm(ts.get('com_z_std_m'))}; planned CoM "
        f"heights range {_cm(pl_plain)} vs {_cm(pl_smart)}; on flat ground before the pallet "
        f"{_cm(flat['vertical'].get('com_z_excursion_m'))} vs {_cm(flat['smart'].get('com_z_excursion_m'))}), "
        f"trunk roll excursion {tp.get('roll_excursion_deg', float('nan')):.1f} vs "
        f"{ts.get('roll_excursion_deg', float('nan')):.1f} deg, pitch {tp.get('pitch_excursion_deg', float('nan')):.1f}"
        f" vs {ts.get('pitch_excursion_deg', float('nan')):.1f} deg; both runs "
        f"{outcome}."
    )
    paper = {
        "section": "VI-C, VI-D (Fig. 14)",
        "e_ls_one_foot_m": PAPER_E_LS_ONE_FOOT_M,
        "e_ls_diamond_m": PAPER_E_LS_DIAMOND_M,
        "threshold_m": PAPER_THRESHOLD_M,
        "pallet_height": "not given in the paper (on a rectangular stance, e_LS = 0.02 would mean h = 4 cm)",
        "claim": "the smart terrain estimator removes the up/down motion while one foot is on the pallet; "
        "with the lateral pair on it e_LS is small and an inclined plane is estimated; in the diamond the "
        "terms of the raised feet cancel and the previous plane is kept",
        "check": f"passed when both crossings reach the goal, the smart CoM excursion (one foot on) is below "
        f"{UP_DOWN_RATIO:g} x the plain fit's and its planned CoM heights' range below {PLANNED_RATIO:g} x",
    }
    return ExperimentResult("terrain-estimation", numbers, paper, [str(png)], passed, summary)


EXPERIMENT = Experiment(
    name="terrain-estimation",
    description="Section VI-C/D: pallet under one foot, the lateral pair and the diamond; plain vs smart fit",
    run=run,
    quick=partial(run, crossing_s=QUICK_CROSSING_S),
)
