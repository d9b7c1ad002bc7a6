"""Controller parameters: frozen schema dataclasses (quadcrawl.schema) with HyQ-practice defaults, overridable
from a scenario's ``controller`` table (or ``--set controller.NAME=VALUE``) and checked when built.

:class:`ControllerParams` keeps the trunk controller's and the crawl's own tunables flat and nests the
parameters of each part of the planner: ``stepping`` (eqs. 5-12), ``terrain`` (the terrain estimator),
``touchdown`` (haptic touchdown and searching), ``step_reflex``, ``height_reflex`` and ``slip``. In a table
a nested group is a nested table (``controller = { slip = { speed_mps = 0.3 } }``); a few old flat keys
still work as aliases (``step_reflex = false``, ``terrain_estimator = "vertical"``, every stepping field
flat, e.g. ``step_height_m = 0.14``), the other old flat keys fail naming their new place.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from quadcrawl.errors import ConfigError
from quadcrawl.schema import ErrorFactory, Schema, describe_value, from_table, param, same_as, to_dict

__all__ = [
    "HYQ_STEPPING",
    "ControllerParams",
    "DisturbanceObserverParams",
    "HeightReflexParams",
    "LineHoldParams",
    "PerceptionQualityParams",
    "RENAMED_KEYS",
    "SIM_DT",
    "SlipParams",
    "SmartTerrainParams",
    "StepReflexParams",
    "SteppingParams",
    "TerrainParams",
    "TouchdownParams",
    "VisionParams",
    "canonical_key",
    "canonical_table",
]

SIM_DT = 0.001  # [s] simulator and joint-impedance period (1 kHz)

Vec3 = tuple[float, float, float]

LEG_NAMES = ("LF", "RF", "LH", "RH")


# ----------------------------------------------------------------------------------------------------------
# Parts' own parameters
# ----------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SteppingParams(Schema, path="controller.stepping"):
    """Parameters of the heuristic stepping (Section IV-A). Defaults are ours (the paper gives none)."""

    step_length_max_x_m: float = param(0.30, unit="m", gt=0.0, doc="Delta L^max_x0, eq. (6)")
    step_length_transition_x_m: float = param(0.15, unit="m", gt=0.0, doc="Delta L^tr_x0, eq. (7)")
    transition_speed_x_mps: float = param(0.05, unit="m/s", gt=0.0, doc="v_tr for X, eq. (7)")
    step_length_max_y_m: float = param(0.12, unit="m", gt=0.0, doc="Delta L^max_y0")
    step_length_transition_y_m: float = param(0.06, unit="m", gt=0.0, doc="Delta L^tr_y0")
    transition_speed_y_mps: float = param(0.02, unit="m/s", gt=0.0, doc="v_tr for Y")
    heading_step_max_rad: float = param(0.30, unit="rad", gt=0.0, doc="Delta H^max_0")
    heading_step_transition_rad: float = param(0.15, unit="rad", gt=0.0, doc="Delta H^tr_0")
    transition_yaw_rate_radps: float = param(0.05, unit="rad/s", gt=0.0, doc="psi_dot_tr")
    duty_factor: float = param(0.75, gt=0.0, lt=1.0, doc="D: T_mb = (T_cycle - T_lu) D (Section IV-A)")
    load_unload_time_s: float = param(0.2, unit="s", ge=0.0, doc="T_lu, cumulative load + unload time per cycle")
    cycle_time_min_s: float = param(
        0.8,
        unit="s",
        gt=0.0,
        doc="ours: floor of T_cycle, the crawl's fastest cycle (a faster set-point is walked at it)",
    )
    stance_offset_x_m: float = param(
        0.0, unit="m", doc="off_x of eq. (12), positive = away from the base (longer stance)"
    )
    stance_offset_y_m: float = param(0.05, unit="m", doc="off_y of eq. (12), positive = outward (wider stance)")
    apex_ratio: float = param(0.5, gt=0.0, lt=1.0, doc="chi: the swing apex at T_sw chi (Section IV-A)")
    step_height_m: float = param(0.13, unit="m", gt=0.0, doc="s Delta L_z, swing apex height above lift-off")
    # ours: blind, a step up is only known once a foot has climbed it; the swings after it clear such a rise
    step_height_max_m: float = param(
        0.16, unit="m", gt=0.0, doc="ours: largest apex height the sensed rises may ask for"
    )
    step_clearance_m: float = param(
        0.04, unit="m", ge=0.0, doc="ours: apex above the largest rise a foot climbed in the last swings"
    )  # how many last swings: ControllerParams.rise_memory_swings

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.step_height_max_m < self.step_height_m:
            self.fail(
                "step_height_max_m",
                f"must not be below step_height_m ({self.step_height_m:g}), got {self.step_height_max_m:g}",
            )
        if self.cycle_time_min_s <= self.load_unload_time_s:
            self.fail(
                "cycle_time_min_s",
                f"must exceed load_unload_time_s ({self.load_unload_time_s:g}), got {self.cycle_time_min_s:g}",
            )
        for axis, tr, mx in (
            ("x", self.step_length_transition_x_m, self.step_length_max_x_m),
            ("y", self.step_length_transition_y_m, self.step_length_max_y_m),
        ):
            if tr > mx:
                self.fail(
                    f"step_length_transition_{axis}_m", f"must not exceed step_length_max_{axis}_m ({mx:g}), got {tr:g}"
                )
        if self.heading_step_transition_rad > self.heading_step_max_rad:
            self.fail(
                "heading_step_transition_rad",
                f"must not exceed heading_step_max_rad ({self.heading_step_max_rad:g}), "
                f"got {self.heading_step_transition_rad:g}",
            )


# HyQ's crawl: the paper gives no numbers; these give a crawl of about 0.1 m/s with steps of ~0.33 m
# (eq. 8 in its sub-linear part), 0.2 m sideways steps at 0.05 m/s and 0.34 rad heading steps at 0.08 rad/s.
HYQ_STEPPING = SteppingParams(
    step_length_max_x_m=0.45,
    step_length_transition_x_m=0.30,
    transition_speed_x_mps=0.03,
    step_length_max_y_m=0.30,
    step_length_transition_y_m=0.20,
    transition_speed_y_mps=0.02,
    heading_step_max_rad=0.5,
    heading_step_transition_rad=0.35,
    transition_yaw_rate_radps=0.03,
    duty_factor=0.65,
    load_unload_time_s=0.12,
    # 2.0 s, not 0.8: HyQ's phases cannot be as short as eq. (9) asks of a fast set-point (a body motion at the
    # friction limit, a swing at its speed limits). With 0.8 s, 30 s on flat ground at 0.22-0.3 m/s walked 4.35,
    # 4.26, 1.61 and 1.75 m (0.25: 418 ticks of clipped torque, 0.27 and 0.3: 28-38 slips), a turn in place at
    # 0.5 rad/s fell; with 2.0 s (before set_point_speed_max_mps clipped them), 0.3 and 0.5 m/s walked 4.47 and
    # 4.51 m (3-4 clipped ticks, no slip), -0.3 m/s 4.55 m, 0.5 and 1.0 rad/s turned without a slip. No built-in,
    # course or benchmark asks for a cycle this short.
    cycle_time_min_s=2.0,
    stance_offset_x_m=0.0,
    stance_offset_y_m=0.12,
    apex_ratio=0.5,
    # 0.13 m, not 0.10: a foot whose apex is under a riser's top meets the riser's nose at the apex, where
    # neither the step reflex (swing-up) nor a touchdown is right; of the seven blind courses of
    # benchmarks/rough_courses.py (seeds 100-139) that fell at their first riser with 0.10 m, two reached the
    # goal with the touchdown force cone alone, four of the other five with 0.13 m (four with 0.14 m); at the
    # final defaults seeds 100-139 and 200-239 gave 77 of 80
    step_height_m=0.13,
)


@dataclass(frozen=True)
class SmartTerrainParams(Schema):
    """Parameters of the rough-terrain correction of the terrain plane (Section VI-C/D)."""

    threshold: float = param(
        0.002, unit="m", ge=0.0, doc="e_LS above which the vertical fit is corrected (Section VI-D)"
    )
    # Default gain of s = gain * e_LS (eq. 31). With p = 2, (cos(alpha) - 1)^2 is tiny for the tilts a
    # pallet causes (a 4 cm pallet under one foot of the 0.74 m x 0.66 m HyQ stance gives e_LS = 0.02, the
    # paper's value, and triangle tilts of 0.06-0.08 rad, i.e. (cos - 1)^2 of 3e-6..1e-5), so s must be
    # of order 1e6-1e7 for the weights to discriminate. gain = 2e8 gives s = 4e6 there: the three triangles
    # through the raised foot get W = 0.02-0.11 against W = 1 for the flat one, and the corrected normal is
    # 0.007 rad from the previous +z (the plain fit tilts by 0.041 rad). With a 10 cm pallet (e_LS = 0.05)
    # the weights are <= 1e-3 and the corrected normal is within 3e-4 rad of +z (plain fit: 0.10 rad). Since s
    # grows with e_LS and (cos - 1)^2 with the fourth power of the pallet height, a higher pallet is discounted
    # even more strongly; a lower one (e_LS = 0.01, 2 cm) only mildly (weights 0.4-0.8).
    gain: float = param(2.0e8, unit="1/m", ge=0.0, doc="the sensitivity of eq. (31) is s = gain * e_LS")
    p: int = param(2, ge=1, doc="the exponent of eq. (31)")


@dataclass(frozen=True)
class TerrainParams(Schema, path="controller.terrain"):
    """The terrain estimator: the plane through the stance feet (Section VI-C)."""

    estimator: str = param("smart", choices=("vertical", "affine", "smart"), doc="terrain plane fit (VI-C)")
    smart_threshold_m: float = same_as(SmartTerrainParams, "threshold")
    smart_gain: float = same_as(SmartTerrainParams, "gain")
    smart_exponent: int = same_as(SmartTerrainParams, "p")

    @property
    def smart(self) -> SmartTerrainParams:
        """Parameters of the smart terrain estimator (Section VI-C)."""
        return SmartTerrainParams(threshold=self.smart_threshold_m, gain=self.smart_gain, p=self.smart_exponent)


@dataclass(frozen=True)
class TouchdownParams(Schema, path="controller.touchdown"):
    """Haptic touchdown and the searching motion after the nominal swing (Section IV-A)."""

    # 0.65, not 0.5 (the apex): a leg that decelerates at its apex reads as a force on the foot in the torque-based
    # estimate, and turning in place (the foot slow there) ANYmal's RF "touched down" 0.17 m above the ground and
    # the robot fell (turn --robot anymal_c); HyQ's template, stairs-blind, step, stairs, ramp and stones gave the
    # same time to goal, touchdowns, reflexes and torque ratio at 0.65 as at 0.5
    after_fraction: float = param(0.65, ge=0.0, lt=1.0, doc="haptic touchdown accepted after this share of the swing")
    max_speed_mps: float = param(0.3, unit="m/s", gt=0.0, doc="a foot faster than this is not touching down")
    ticks: int = param(2, ge=1, doc="trunk ticks the contact must last to count as a touchdown (debounce)")
    search_speed_mps: float = param(0.15, unit="m/s", gt=0.0, doc="searching motion along -n_t after the swing")
    force_cone_deg: float = param(
        50.0,
        unit="deg",
        gt=0.0,
        le=90.0,
        doc="ours: a touchdown's force lies within this angle of the terrain normal (a riser's face or nose pushes "
        "the foot back: no foothold)",
    )


@dataclass(frozen=True)
class StepReflexParams(Schema, path="controller.step_reflex"):
    """Step reflex (Section V-C): a frontal impact in swing-up retracts the foot and steps over."""

    enabled: bool = param(True, doc="frontal impact in swing-up -> retract and step over (V-C)")
    threshold_n: float = param(60.0, unit="N", gt=0.0, doc="impact force on the swing foot")
    cone_deg: float = param(
        60.0, unit="deg", gt=0.0, le=90.0, doc="half-angle of the impact cone about the swing's backward axis"
    )
    lag_m: float = param(0.03, unit="m", ge=0.0, doc="foot lag behind its reference that confirms an impact")
    height_m: float = param(0.12, unit="m", gt=0.0, doc="r_z, the maximum vertical retraction")
    # 0.3 s: a foot caught on a riser could not follow the retraction and was set on the step's edge
    min_time_s: float = param(0.6, unit="s", gt=0.0, doc="floor of T_rfx (eq. 22)")
    back_min_m: float = param(
        0.04, unit="m", ge=0.0, doc="ours: least backward retraction (a foot pressed on a riser cannot rise along it)"
    )
    past_obstacle_m: float = param(
        0.08, unit="m", ge=0.0, doc="ours: the foothold after a reflex is at least this far beyond the impact point"
    )
    joint_limit_margin_rad: float = param(
        0.05,
        unit="rad",
        ge=0.0,
        doc="ours: a swing foot held back while a joint of its leg is this close to a limit met the leg's own range, "
        "not an obstacle: no reflex",
    )
    max_per_swing: int = param(
        2, ge=1, doc="ours: most reflexes in one swing (a reflex's own swing may meet the obstacle once more)"
    )
    lift_m: float = param(
        0.07,
        unit="m",
        ge=0.0,
        doc="ours: a reflex whose leg has a joint at its limit raises the trunk by up to this (0: never)",
    )
    lift_speed_mps: float = param(0.3, unit="m/s", gt=0.0, doc="ours: the rate of that rise")
    held_reflex: bool = param(
        True,
        doc="ours: in swing-up the impact test is also made about the reference's motion (a foot held on a riser's "
        "face by friction while it rises: a mostly vertical force)",
    )
    # 5 cm: a front foot at its lift-off on wheelbarrow's ramp lagged 3.1 cm behind a reference rising at 2 m/s
    # with 500 N of its own acceleration on it (five false reflexes and a fall at lag_m); the held feet on stairs
    # lagged 5.8-7.1 cm, and a held foot's lag grows by ~8 mm a trunk tick while its reference climbs away
    held_lag_m: float = param(
        0.05, unit="m", ge=0.0, doc="ours: the foot's lag along its reference's motion that confirms a held foot"
    )
    pushed_down_reflex: bool = param(
        True,
        doc="ours: past the apex, a frontal impact whose force points 15 deg or more into the terrain (a riser's nose "
        "caught from below: the ground never pulls a foot down) starts the reflex at once instead of scheduling it",
    )
    # stairs course 1341: a front foot's missed reflex left it 21 cm short of its foothold; the trunk went on for three
    # swings, the leg's HFE reached its stop and the robot fell backwards at its next swing
    missed_restep_fraction: float | None = param(
        0.5,
        gt=0.0,
        doc="ours: a swing whose impact was missed (its reflex scheduled) and whose touchdown lies short of its "
        "foothold by more than this share of its step swings again at once (None in code: at its next turn)",
    )


@dataclass(frozen=True)
class HeightReflexParams(Schema, path="controller.height_reflex"):
    """Height reflex (Section V-B): lower the trunk when the searching leg nears its workspace limit."""

    enabled: bool = param(True, doc="lower the trunk when the searching leg nears its workspace limit (V-B)")
    margin_m: float = param(0.06, unit="m", ge=0.0, doc="distance to the workspace limit that starts it")
    max_m: float = param(0.12, unit="m", ge=0.0, doc="largest lowering")


@dataclass(frozen=True)
class LineHoldParams(Schema, path="controller.line_hold"):
    """The line of travel of a straight set-point held as the heading is (ours; planning/line_hold.py)."""

    enabled: bool = param(
        True, doc="ours: footholds move back towards the line a straight set-point started on (no yaw rate)"
    )
    # crawling sideways at 0.062 m/s on flat ground the feet's centroid crept 5 cm in 40 s (feet sliding at
    # touchdown) while the base swayed 0-10 cm across the travel; forwards on `flat` it stays within 5 cm (bit for
    # bit with the hold)
    deadband_m: float = param(0.05, unit="m", ge=0.0, doc="the feet's centroid this far from the line is left alone")
    gain: float = param(0.5, gt=0.0, le=1.0, doc="the share of the distance beyond the deadband a lift-off takes back")
    max_shift_m: float = param(0.03, unit="m", ge=0.0, doc="the largest shift of one foothold")


@dataclass(frozen=True)
class SlipParams(Schema, path="controller.slip"):
    """Stance-foot slip detection and friction-cone estimation (Section V-A)."""

    enabled: bool = param(True, doc="stance-foot slip detection and friction-cone estimation (V-A)")
    speed_mps: float = param(
        0.25, unit="m/s", gt=0.0, doc="a loaded stance foot sliding faster than this (in the terrain plane) is slipping"
    )
    # a landing foot bounces for ~10 ms
    ticks: int = param(5, ge=1, doc="trunk ticks of that speed that make a slip")
    # a contact's stick-slip chatter: ~1.4 cm
    min_slide_m: float = param(0.02, unit="m", ge=0.0, doc="... and slid this far meanwhile (in the terrain plane)")
    # 0.5 stalled the 22 deg ramp (pyramid faces 0.35 < tan 22 deg = 0.40 once a few slips had lowered mu);
    # 0.6 gives faces of 0.42
    mu_min: float = param(0.6, gt=0.0, doc="lowest friction the estimate may set")
    mu_factor: float = param(
        0.8, gt=0.0, doc="the estimated friction is scaled by this before the trunk controller uses it"
    )
    # off: in MuJoCo the sliding friction is not against the velocity (pyramidal cone), the estimate errs by
    # degrees and HyQ falls on the ramp
    estimate_normal: bool = param(False, doc="the slipping foot's contact normal estimated from the sliding too")
    normal_max_tilt_deg: float = param(
        60.0, unit="deg", gt=0.0, le=180.0, doc="an estimated normal tilted more from the plane's is rejected"
    )
    # on the ramp the followed feet crept farther downhill, the impedance no longer pulling them back, and
    # HyQ fell
    follow_m: float = param(0.0, unit="m", ge=0.0, doc="> 0: a slipped foot's reference follows it beyond this error")
    restep_lost_feet: bool = param(False, doc="experimental: a stance foot that slid off is placed again first")
    foot_lost_m: float = param(0.06, unit="m", gt=0.0, doc="slide from the touchdown point that makes a foot lost")


@dataclass(frozen=True)
class VisionParams(Schema, path="controller.vision"):
    """Vision-based stepping (Section IV-B), clearance optimisation (IV-C) and the stair mode (VII-B): what the
    planner does with a height map. Defaults are ours (the paper gives no numbers)."""

    normal_radius_m: float = param(
        0.08, unit="m", gt=0.0, doc="radius of the map's plane fit that gives the terrain normal n_r (IV-B)"
    )
    clearance_samples: int = param(30, ge=2, doc="N, points of the map slice along the swing (eq. 16)")
    clearance_margin_m: float = param(
        0.05, unit="m", ge=0.0, doc="safety margin added to the largest perpendicular asperity (eq. 16)"
    )
    step_height_max_m: float = param(
        0.22, unit="m", gt=0.0, doc="largest step height the clearance optimisation may ask for"
    )
    # the foot's radius and its lag behind the swing reference (3-6 cm measured on the ramp)
    clearance_dilation_m: float = param(
        0.08, unit="m", ge=0.0, doc="ours: the slice's heights are the highest within this distance along the swing"
    )
    # 2 m/s: what the blind swing's rise peaks at (0.13 m apex at 0.125 s), so flat ground keeps its timing
    rise_speed_max_mps: float = param(
        2.0, unit="m/s", gt=0.0, doc="ours: a full-vision swing lasts long enough that its rise peaks below this"
    )
    # 2.2 m/s: the blind swing's forward speed peaks there on a 0.33 m step in 0.29 s; a longer or higher vision
    # swing of the hind legs in the same time lagged 4-7 cm behind its reference on template-vision's descent,
    # free of any contact, and the lag with the leg's own inertia read as a frontal impact (false step reflexes)
    swing_speed_max_mps: float = param(
        2.2,
        unit="m/s",
        gt=0.0,
        doc="ours: a full-vision swing lasts long enough that its forward speed peaks below this",
    )
    # stair mode (VII-B)
    resequence_tol_m: float = param(
        0.05, unit="m", gt=0.0, doc="feet of a pair more than this apart in height stand on different steps"
    )
    edge_margin_m: float = param(
        0.10, unit="m", ge=0.0, doc="conservative stepping: level ground this far before and after a foothold"
    )
    stair_pitch_fraction: float = param(
        0.5, ge=0.0, le=1.0, doc="ours: in stair mode the trunk pitches by this share of the terrain plane's pitch"
    )
    # stairs course 1000 (16 cm rises): at half the pitch a front foot stepping down to the next tread was 0.89 m
    # from its hip (HyQ reaches 0.765 m) and the robot fell; at the full pitch 1120 fell, its hind HFE at the stop
    stair_descent_lowering: bool = param(
        True,
        doc="ours: on a flight down the trunk is lowered until its downhill hips stand as low as the plane's full "
        "pitch would put them",
    )
    # stairs courses 832 and 836 crossed backwards (15-16 cm rises): a hind foot that led up the flight stood 6 cm
    # before the next riser with its HFE at the stop; folding its knee drove it into the riser, and the robot fell
    stair_lift_room: bool = param(
        True,
        doc="ours: in stair mode the body motion before a swing whose foot stands before a higher riser moves the "
        "trunk back, inside the support triangle, until that leg can lift its foot over the riser's nose",
    )
    stair_lift_shift_max_m: float = param(
        0.10, unit="m", gt=0.0, doc="ours: the farthest the trunk moves back for a foot to lift over a riser's nose"
    )
    # template-vision seeds 0-2: 56, 94, 69 shin contacts with it, 80, 135, 136 without (blind: 90, 122, 88; README)
    conservative_everywhere: bool = param(
        True, doc="ours: conservative stepping with every full map (the paper: in stair mode only)"
    )
    edge_shift_max_m: float = param(
        0.14, unit="m", ge=0.0, doc="conservative stepping: largest shift of a foothold along the swing plane"
    )
    flat_tol_m: float = param(0.025, unit="m", gt=0.0, doc="level: heights within this spread (treads, footholds)")
    # README, stepping back on a descent: a hind leg met its HFE limit mid-swing, a few cm short of the nose it was
    # to pass, while its reference ran on 5-31 cm; the foot came down on the nose and the robot fell off it
    step_back: bool = param(
        True,
        doc="ours: a full-vision swing down a step whose foot is held at a joint limit, short of the nose and lagging "
        "its reference, steps back onto the level tread it leaves",
    )
    stair_min_rise_m: float = param(0.06, unit="m", gt=0.0, doc="stair detector: lowest riser")
    stair_max_rise_m: float = param(0.25, unit="m", gt=0.0, doc="stair detector: highest riser")
    stair_min_tread_m: float = param(0.2, unit="m", gt=0.0, doc="stair detector: shortest tread")
    stair_max_tread_m: float = param(1.0, unit="m", gt=0.0, doc="stair detector: longest tread")


@dataclass(frozen=True)
class PerceptionQualityParams(Schema, path="controller.perception_quality"):
    """How the controller judges the height map and chooses its use (perception.mode = auto; ours, beyond the
    paper's "in multiple ways, according to the quality of the 3D map").

    Two checks against the feet, the robot's haptic ground truth (residual r = map height - the foot's
    estimated z less its radius). (1) At every new map, each stance foot in contact: the robust bias of the
    map (the median of the last ``bias_scans`` scans' residuals: an offset or a drift shows within one scan)
    and its noise (the same stance foot's residual from one scan to the next: 1.4826 median |dr| / sqrt 2 over
    the last ``noise_window`` differences, a static foot sees only the map's white noise). (2) At every
    touchdown: the RMS of the last ``window_touchdowns`` residuals (after the re-registration) less the
    ``trim_touchdowns`` largest (on a clean map a foot that came down on the nose of the step it left gave
    -14.6 cm once on ``stairs``: alone it dropped auto to blind for 8 touchdowns mid-flight). Each measure
    picks a layer, the least of them is used: full (eqs. 14-16) below the ``z_only_above`` threshold, z_only
    (eq. 14) below the ``blind_above`` one, blind (IV-A) above; a layer is left for a better one only once the
    measure is ``hysteresis_m`` (noise: ``noise_hysteresis_m``) below the threshold. Until ``min_scans`` maps
    have been checked against the feet and ``min_noise_samples`` differences measured its noise, auto is
    ``initial_use`` (blind). With ``register_vertically`` (more than the paper) auto shifts the map by the measured
    bias before using it, so a constant offset or a vertical drift is corrected rather than thrown away; the bias
    then picks no layer (without it, |bias| does, at the touchdown thresholds). With ``fill_dropouts`` the map auto
    uses has its isolated unknown cells on level ground filled with their neighbours' median (a dropped cell under a
    foothold sent it to the blind rule mid-flight), and with a measured noise above ``denoise_above_m`` it is the
    map's median over 5 x 5 cells (``denoise_radius_cells``), whose own noise (measured at the stance feet as the
    map's) picks the layer. Pure vision is never corrected. A map older than its latency and a scan period plus
    ``map_timeout_s`` is stale and not used (blind), whatever the mode.

    The touchdown thresholds come from runs with a perfect map: the residuals' RMS over the run was 1.0 cm on
    ``template`` and 1.3 cm on ``stones``, their largest RMS over 8 touchdowns 2.6 cm and 2.35 cm (a foot on a
    stone's flank); 3.5 cm keeps a perfect map on full use with a centimetre of margin. The noise thresholds:
    vision fell on 12 cm stairs with 2 cm of noise (``experiment perception-quality``), a perfect map's
    stance feet measure under 1 mm."""

    window_touchdowns: int = param(8, ge=1, doc="touchdowns in the quality's RMS (two crawl cycles)")
    min_touchdowns: int = param(3, ge=1, doc="touchdown residuals needed before they change the layer")
    trim_touchdowns: int = param(
        1, ge=0, doc="largest touchdown residuals left out of the window's RMS (a foot come down on a step's nose)"
    )
    z_only_above_m: float = param(0.035, unit="m", gt=0.0, doc="touchdown RMS above which auto drops full to z_only")
    blind_above_m: float = param(0.045, unit="m", gt=0.0, doc="touchdown RMS above which auto drops to blind")
    hysteresis_m: float = param(0.01, unit="m", ge=0.0, doc="how far below a threshold the RMS must be to go back up")
    initial_use: str = param(
        "blind", choices=("blind", "z_only", "full"), doc="auto's layer before min_scans maps were checked"
    )
    min_scans: int = param(3, ge=1, doc="maps checked against the stance feet before auto uses a map")
    min_feet: int = param(2, ge=1, doc="stance-foot residuals a map needs to count as checked")
    bias_scans: int = param(2, ge=1, doc="scans whose stance-foot residuals make the bias (their median)")
    noise_window: int = param(120, ge=2, doc="stance-foot scan-to-scan differences in the noise estimate")
    min_noise_samples: int = param(
        20, ge=1, doc="differences needed before the noise estimate counts (and auto uses a map)"
    )
    noise_z_only_above_m: float = param(0.01, unit="m", gt=0.0, doc="map noise above which auto drops full to z_only")
    noise_blind_above_m: float = param(0.014, unit="m", gt=0.0, doc="map noise above which auto drops to blind")
    noise_hysteresis_m: float = param(0.004, unit="m", ge=0.0, doc="how far below a noise threshold to go back up")
    register_vertically: bool = param(True, doc="auto shifts the map by its measured bias (ours; vision never)")
    fill_dropouts: bool = param(
        True, doc="ours: auto fills an unknown cell whose known neighbours (5 of 8 at least) are level (vision never)"
    )
    denoise_above_m: float | None = param(
        0.005,
        unit="m",
        gt=0.0,
        doc="ours: a map noisier than this is used as its median (denoise_radius_cells), whose own measured noise "
        "picks the layer (None in code: never)",
    )
    denoise_radius_cells: int = param(
        2, ge=1, doc="ours: the denoised map's cell is the median of the (2 r + 1) x (2 r + 1) cells around it"
    )
    fill_flat_m: float = param(
        0.03, unit="m", gt=0.0, doc="the spread of the neighbours' heights within which fill_dropouts fills a cell"
    )
    map_timeout_s: float = param(
        0.5, unit="s", gt=0.0, doc="a map older than its latency and a scan period plus this is stale (blind)"
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        for prefix in ("", "noise_"):  # the touchdown RMS's band and the noise's band
            low, high, hyst = (f"{prefix}{n}" for n in ("z_only_above_m", "blind_above_m", "hysteresis_m"))
            z_only, blind, h = getattr(self, low), getattr(self, high), getattr(self, hyst)
            if blind <= z_only:
                self.fail(high, f"must exceed {low} ({z_only:g}), got {blind:g}")
            if h >= z_only:
                self.fail(hyst, f"must be below {low} ({z_only:g}), got {h:g}")


@dataclass(frozen=True)
class DisturbanceObserverParams(Schema, path="controller.observer"):
    """Momentum-based disturbance observer (Section VIII, eqs. 32-36): the external wrench at the CoM."""

    enabled: bool = param(True, doc="estimate the external wrench (RobotState.external_wrench; None when off)")
    form: str = param(
        "momentum",
        choices=("momentum", "spatial"),
        doc="eq. (34) on the centroidal momentum in world axes, or eq. (36) in trunk axes with the v x I v term",
    )
    gain_lin: Vec3 = param(
        (10.0, 10.0, 10.0), unit="1/s", gt=0.0, broadcast=True, doc="G_lin: the force estimate's bandwidth"
    )
    gain_ang: Vec3 = param(
        (10.0, 10.0, 10.0), unit="1/s", gt=0.0, broadcast=True, doc="G_ang: the torque estimate's bandwidth"
    )
    joint_limit_margin_rad: float = param(
        0.01,
        unit="rad",
        ge=0.0,
        doc="the estimate holds while a loaded leg's joint is this close to a limit (its torque misses the stop's)",
    )
    swing_force_ramp_n: tuple[float, float] = param(
        (50.0, 150.0),
        unit="N",
        ge=0.0,
        ordered=True,
        doc="a swinging leg's estimated GRF counts from 0 at the first size |f| to fully at the second",
    )


# ----------------------------------------------------------------------------------------------------------
# The controller
# ----------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ControllerParams(Schema, path="controller"):
    """Every tunable of the controller. Paper defaults where it gives them."""

    trunk_rate_hz: float = param(
        250.0, unit="Hz", gt=0.0, doc="planner and trunk controller rate (joint impedance runs at 1 kHz)"
    )
    kp_joint: float = param(400.0, unit="Nm/rad", gt=0.0, doc="joint impedance stiffness")
    kd_joint: float = param(6.0, unit="Nms/rad", ge=0.0, doc="joint impedance damping")
    kp_com: Vec3 = param(
        (2000.0, 2000.0, 2000.0), unit="N/m", ge=0.0, broadcast=True, doc="virtual-model CoM stiffness (x, y, z, world)"
    )
    kd_com: Vec3 = param((200.0, 200.0, 200.0), unit="Ns/m", ge=0.0, broadcast=True, doc="virtual-model CoM damping")
    kp_ori: Vec3 = param(
        (1000.0, 1000.0, 1000.0), unit="Nm/rad", ge=0.0, broadcast=True, doc="virtual-model orientation stiffness"
    )
    kd_ori: Vec3 = param(
        (100.0, 100.0, 100.0), unit="Nms/rad", ge=0.0, broadcast=True, doc="virtual-model orientation damping"
    )
    contact_threshold_n: float = param(50.0, unit="N", gt=0.0, doc="normal GRF above which a foot is in contact")
    posture_front: Vec3 = param((-0.2, 0.7, -1.4), unit="rad", doc="(HAA, HFE, KFE) of the front legs, standing")
    posture_hind: Vec3 = param((-0.2, -0.7, 1.4), unit="rad", doc="(HAA, HFE, KFE) of the hind legs, standing")
    friction_mu: float = param(0.8, gt=0.0, doc="friction coefficient the trunk controller assumes")
    f_min_n: float = param(10.0, unit="N", ge=0.0, doc="smallest normal force of a loaded stance foot")
    f_max_n: float = param(1500.0, unit="N", gt=0.0, doc="largest normal force of a stance foot")
    qp_solver: str = param("quadprog", choices=("quadprog", "daqp", "proxsuite"), doc="GRF QP solver")
    qp_alpha: float = param(1e-4, gt=0.0, doc="GRF regularisation weight (on f^T f)")
    qp_torque_limits: bool = param(
        True, doc="the GRF QP keeps each stance leg's feed-forward |g_j - J^T f| within the actuators' limits"
    )
    # measured on the template (seeds 0-4): see the README's section on the GRF QP
    qp_torque_margin: float = param(
        0.1, ge=0.0, lt=1.0, doc="share of each actuator's limit the QP leaves to the joint impedance's feedback"
    )
    wrench_weights: tuple[float, float, float, float, float, float] = param(
        (1.0, 1.0, 1.0, 10.0, 10.0, 10.0), ge=0.0, broadcast=True, doc="weights of the wrench error in the GRF QP"
    )
    leg_gravity_compensation: bool = param(True, doc="add the legs' own gravity torques to the feed-forward")
    # -- crawl (Sections III and IV-A) --
    gait_sequence: str = param(
        "RH,RF,LH,LF", doc="swing order for forward travel (the paper's default): each of LF, RF, LH, RH once"
    )
    set_point_speed_max_mps: float = param(
        0.15,
        unit="m/s",
        gt=0.0,
        doc="the crawl's largest horizontal set-point speed: a faster one is clipped to it, with a warning (ours)",
    )
    gait_follows_travel: bool = param(
        True,
        doc="travel backwards or sideways turns the gait sequence, the blind swing frame, the stair detector and"
        " Fig. 4's yaw rule with the direction (ours; false: all as for forward travel)",
    )
    com_margin_m: float = param(
        0.06, unit="m", gt=0.0, doc="d: CoM target distance from the middle of the diagonal (Fig. 6)"
    )
    body_reach_torque_fraction: float | None = param(
        0.8,
        gt=0.0,
        doc="ours: a body motion's CoM target is drawn back towards the CoM where the support legs would need more "
        "than this share of their actuators' torques to carry the trunk there (static shares; None in code: off)",
    )
    body_reach_depth_m: float = param(
        0.03,
        unit="m",
        ge=0.0,
        doc="ours: the CoM target drawn back for the legs' reach stays at least this far inside the support triangle",
    )
    body_motion_friction_fraction: float = param(
        0.6,
        gt=0.0,
        le=1.0,
        doc="ours: share of the friction cone (mu about the terrain normal) a body motion's peak acceleration may "
        "use; slower motions where it would use more",
    )
    body_height_m: float | None = param(
        0.52,
        unit="m",
        ge=0.05,
        le=0.9,
        doc="h_r, CoM height above the terrain plane (None in code: the height at start)",
    )
    height_follows_slope: bool = param(True, doc="h_r scaled by cos(terrain inclination) (Section III)")
    leg_reach_m: float = param(
        0.74, unit="m", gt=0.0, doc="workspace limit: largest HAA-to-foot distance while searching"
    )
    foothold_step_fraction: float = param(
        0.55, gt=0.0, doc="share of the default step placed ahead of the hip (eq. 12: 1)"
    )
    heading_lead_max_deg: float | None = param(
        5.0,
        unit="deg",
        gt=0.0,
        doc="ours: the heading set-point (integral of the commanded yaw rate) runs at most this far ahead of the "
        "trunk's measured yaw while turning (anti-windup; None in code: unlimited)",
    )
    rise_memory_swings: int = param(
        8,
        ge=0,
        doc="ours: the last swings whose rises (touchdown minus lift-off height) raise the swing apex (0: off)",
    )
    shin_contacts: bool = param(
        True, doc="shin contacts (from shin sensors) join the trunk controller's contacts (V-D)"
    )
    shin_f_max_n: float = param(400.0, unit="N", ge=0.0, doc="largest normal force a shin contact may carry")
    fault_timeout_s: float = param(
        0.02, unit="s", gt=0.0, doc="a sensor fault shorter than this is ridden through; a longer one: safe stop"
    )
    safe_stop_join_force_n: float = param(
        15.0,
        unit="N",
        gt=0.0,
        doc="ours: in a safe stop, the estimated normal force at which a foot brought down joins the stance "
        "(scaled with the robot's mass)",
    )
    # auto by default: a run with a full-vision map climbs stairs in stair mode without being told; a blind run
    # (or a map the controller uses for eq. 14 only) never enters it; "on" needs a map (a blind scenario: error)
    stair_mode: str = param(
        "auto",
        choices=("off", "on", "auto"),
        doc="stair locomotion mode (VII-B) on top of vision stepping: auto = stairs detected from the map; "
        "needs perception vision or auto",
    )
    # -- external disturbances (Section VIII) --
    disturbance_compensation: bool = param(
        True, doc="W_d = W_vm + W_g - W_ext: the trunk controller takes the observer's estimate off (eq. 37)"
    )
    zmp_shift: bool = param(
        True, doc="the body motion's CoM target moved by the ZMP shift of the estimated wrench (eqs. 38-40)"
    )
    zmp_shift_filter_s: float = param(
        1.0, unit="s", ge=0.0, doc="ours: the ZMP shift follows the estimate low-passed with this time constant"
    )
    # Measured on `wheelbarrow` (22 deg ramp, ~100 N pull along it): with the shift clamped at 0.15, 0.05 or
    # 0.04 m the crawl stalls on the ramp, slipping (55-90 slips; the lean unloads the hind feet, which carry
    # the pull), at 0.03 m it climbs in 141 s, at 0.02 m in 115 s (compensation alone: 97 s). On flat ground
    # the full shift of the 75 N `pull` is ~5 cm; 2 cm of it is kept.
    zmp_shift_max_m: float = param(
        0.02, unit="m", ge=0.0, doc="ours: the longest ZMP shift of the CoM target (measured on a 22 deg ramp)"
    )
    # -- the planner's parts --
    stepping: SteppingParams = param(HYQ_STEPPING, doc="heuristic stepping (eqs. 5-12)")
    terrain: TerrainParams = param(TerrainParams(), doc="terrain estimator (Section VI-C)")
    touchdown: TouchdownParams = param(TouchdownParams(), doc="haptic touchdown and searching motion")
    step_reflex: StepReflexParams = param(StepReflexParams(), doc="step reflex (Section V-C)")
    height_reflex: HeightReflexParams = param(HeightReflexParams(), doc="height reflex (Section V-B)")
    slip: SlipParams = param(SlipParams(), doc="slip detection (Section V-A)")
    line_hold: LineHoldParams = param(LineHoldParams(), doc="the line of travel held (ours)")
    vision: VisionParams = param(
        VisionParams(), doc="vision stepping, clearance optimisation, stair mode (IV-B, IV-C, VII-B)"
    )
    # -- perception --
    perception_quality: PerceptionQualityParams = param(
        PerceptionQualityParams(), doc="map quality and the choice of its use (perception.mode = auto)"
    )
    observer: DisturbanceObserverParams = param(DisturbanceObserverParams(), doc="disturbance observer (Section VIII)")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.f_min_n > self.f_max_n:
            self.fail("f_min_n", f"must not exceed f_max_n ({self.f_max_n:g}), got {self.f_min_n:g}")
        ratio = 1.0 / (SIM_DT * self.trunk_rate_hz)
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            self.fail(
                "trunk_rate_hz",
                f"must divide the {1 / SIM_DT:.0f} Hz simulation rate (e.g. 1000, 500, 250, 200, 125, 100),"
                f" got {self.trunk_rate_hz:g}",
            )
        legs = [x.strip() for x in self.gait_sequence.split(",")]
        if sorted(legs) != sorted(LEG_NAMES):
            self.fail("gait_sequence", f"must name each of LF, RF, LH, RH once, got {self.gait_sequence!r}")

    @property
    def sequence(self) -> tuple[int, ...]:
        """The gait sequence as leg indices (quadcrawl's LEGS order)."""
        return tuple(LEG_NAMES.index(x.strip()) for x in self.gait_sequence.split(","))

    @property
    def decimation(self) -> int:
        """Simulator ticks per trunk-controller tick."""
        return round(1.0 / (SIM_DT * self.trunk_rate_hz))

    @classmethod
    def from_table(
        cls, table: Mapping[str, Any] | None, *, path: str = "controller", error: ErrorFactory = ConfigError
    ) -> ControllerParams:
        """Defaults overridden by ``table`` (a scenario's ``controller`` table); names, types, bounds checked.

        Integers are accepted for floats; a single number is accepted for a gain vector (all axes the same);
        the old flat keys are resolved as :func:`canonical_table` says. ``path`` names the table in
        messages, ``error`` makes the exception (:class:`~quadcrawl.errors.ConfigError` by default).
        """
        if table is None:
            return cls()
        return from_table(cls, canonical_table(table, path=path, error=error), path, error=error)

    def as_dict(self) -> dict[str, Any]:
        """Plain dict of all parameters, the parts' as nested dicts (for logs and metrics)."""
        return to_dict(self)


# ----------------------------------------------------------------------------------------------------------
# Old flat keys
# ----------------------------------------------------------------------------------------------------------
_STEPPING_KEYS = frozenset(SteppingParams.__dataclass_fields__)
_SWITCHES = ("step_reflex", "height_reflex")  # a boolean sets .enabled, a table is the group itself
RENAMED_KEYS = {  # old flat key -> its key now (inside the controller table)
    "smart_threshold": "terrain.smart_threshold_m",
    "smart_gain": "terrain.smart_gain",
    "smart_exponent": "terrain.smart_exponent",
    "search_speed_mps": "touchdown.search_speed_mps",
    "touchdown_after_fraction": "touchdown.after_fraction",
    "touchdown_max_speed_mps": "touchdown.max_speed_mps",
    "touchdown_ticks": "touchdown.ticks",
    "step_reflex_threshold_n": "step_reflex.threshold_n",
    "step_reflex_cone_deg": "step_reflex.cone_deg",
    "step_reflex_lag_m": "step_reflex.lag_m",
    "step_reflex_height_m": "step_reflex.height_m",
    "step_reflex_min_time_s": "step_reflex.min_time_s",
    "height_reflex_margin_m": "height_reflex.margin_m",
    "height_reflex_max_m": "height_reflex.max_m",
    "slip_speed_mps": "slip.speed_mps",
    "slip_ticks": "slip.ticks",
    "slip_min_slide_m": "slip.min_slide_m",
    "slip_mu_min": "slip.mu_min",
    "slip_mu_factor": "slip.mu_factor",
    "slip_estimate_normal": "slip.estimate_normal",
    "slip_normal_max_tilt_deg": "slip.normal_max_tilt_deg",
    "slip_follow_m": "slip.follow_m",
    "restep_lost_feet": "slip.restep_lost_feet",
    "foot_lost_m": "slip.foot_lost_m",
}


def _alias_target(key: str, value: Any) -> tuple[str, str] | None:
    """The nested (group, field) an old flat key sets, or None where ``key`` is no alias."""
    if key in _SWITCHES and isinstance(value, bool):
        return key, "enabled"
    if key == "slip_detection":
        return "slip", "enabled"
    if key == "terrain_estimator":
        return "terrain", "estimator"
    if key in _STEPPING_KEYS:
        return "stepping", key
    return None


def canonical_key(key: Sequence[str], value: Any) -> tuple[str, ...]:
    """The canonical path (inside the ``controller`` table) of ``key`` set to ``value``: an alias's nested
    place (``("step_height_m",)`` -> ``("stepping", "step_height_m")``), any other key unchanged."""
    target = _alias_target(key[0], value) if len(key) == 1 else None
    return tuple(key) if target is None else target


def canonical_table(table: Any, *, path: str = "controller", error: ErrorFactory = ConfigError) -> dict[str, Any]:
    """``table`` with the old flat keys moved to their nested places (a new dict; nested tables copied).

    ``step_reflex`` / ``height_reflex = true|false`` and ``slip_detection`` set the group's ``enabled``,
    ``terrain_estimator`` sets ``terrain.estimator``, a stepping field given flat sets ``stepping.<field>``;
    the other old flat keys raise naming their new key, and so does an alias given with its nested key.
    """
    if not isinstance(table, Mapping):
        raise error(f"{path}: must be a table, got {describe_value(table)}")
    out: dict[str, Any] = {k: _copy_tables(v) for k, v in table.items() if _alias_target(k, v) is None}
    for key, value in table.items():
        if key in RENAMED_KEYS:
            raise error(f"{path}.{key} was renamed {path}.{RENAMED_KEYS[key]}")
        if key in _SWITCHES and not isinstance(value, bool | Mapping):
            raise error(
                f"{path}.{key}: must be true or false (sets {key}.enabled) or a table, got {describe_value(value)}"
            )
        target = _alias_target(key, value)
        if target is None:
            continue
        group, name = target
        node = out.setdefault(group, {})
        if not isinstance(node, dict):
            raise error(f"{path}.{group}: must be a table, got {describe_value(node)}")
        if name in node:
            raise error(f"{path}.{key}: given twice, as {path}.{key} and as {path}.{group}.{name}")
        node[name] = value
    return out


def _copy_tables(value: Any) -> Any:
    return {k: _copy_tables(v) for k, v in value.items()} if isinstance(value, Mapping) else value
