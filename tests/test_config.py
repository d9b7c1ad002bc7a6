"""ControllerParams: defaults, nested groups, the old flat keys (aliases and renames), TOML and --set."""

from __future__ import annotations

import dataclasses
import re
import tomllib

import pytest

from quadcrawl.config import (
    HYQ_STEPPING,
    ControllerParams,
    HeightReflexParams,
    SlipParams,
    SmartTerrainParams,
    SteppingParams,
    StepReflexParams,
    TerrainParams,
    TouchdownParams,
    canonical_key,
    canonical_table,
)
from quadcrawl.errors import ConfigError, ScenarioError
from quadcrawl.sim.scenario import apply_overrides, load_scenario


def params_of(table: dict) -> ControllerParams:
    return ControllerParams.from_table(table)


def error_of(table: dict) -> str:
    with pytest.raises(ConfigError) as info:
        ControllerParams.from_table(table)
    message = str(info.value)
    assert "\n" not in message
    return message


# -- defaults ----------------------------------------------------------------------------------------------
def test_defaults_are_unchanged() -> None:
    """The values of the flat ControllerParams before the groups (commit c56349b), as literals."""
    p = ControllerParams()
    assert (p.trunk_rate_hz, p.kp_joint, p.kd_joint, p.contact_threshold_n) == (250.0, 400.0, 6.0, 50.0)
    assert p.posture_front == (-0.2, 0.7, -1.4) and p.posture_hind == (-0.2, -0.7, 1.4)
    assert (p.friction_mu, p.f_min_n, p.f_max_n, p.qp_solver, p.qp_alpha) == (0.8, 10.0, 1500.0, "quadprog", 1e-4)
    assert p.wrench_weights == (1.0, 1.0, 1.0, 10.0, 10.0, 10.0)
    assert (p.gait_sequence, p.com_margin_m, p.body_height_m, p.leg_reach_m) == ("RH,RF,LH,LF", 0.06, 0.52, 0.74)
    assert (p.foothold_step_fraction, p.shin_contacts, p.shin_f_max_n) == (0.55, True, 400.0)
    assert p.terrain == TerrainParams("smart", 0.002, 2e8, 2)
    assert p.terrain.smart == SmartTerrainParams(threshold=0.002, gain=2e8, p=2)
    assert p.touchdown == TouchdownParams(after_fraction=0.65, max_speed_mps=0.3, ticks=2, search_speed_mps=0.15)
    assert p.step_reflex == StepReflexParams(True, 60.0, 60.0, 0.03, 0.12, 0.6, 0.04, 0.08)  # T_rfx floor: stairs
    assert p.height_reflex == HeightReflexParams(True, 0.06, 0.12)
    assert p.slip == SlipParams(True, 0.25, 5, 0.02, 0.6, 0.8, False, 60.0, 0.0, False, 0.06)
    assert p.stepping is HYQ_STEPPING
    assert (HYQ_STEPPING.step_length_max_x_m, HYQ_STEPPING.duty_factor, HYQ_STEPPING.stance_offset_y_m) == (
        0.45,
        0.65,
        0.12,
    )
    assert SteppingParams().step_length_max_x_m == 0.30 and SteppingParams().duty_factor == 0.75
    assert p.sequence == (3, 1, 2, 0) and p.decimation == 4


def test_as_dict_nests_the_groups() -> None:
    d = ControllerParams().as_dict()
    assert d["kp_com"] == [2000.0, 2000.0, 2000.0]
    assert d["slip"]["speed_mps"] == 0.25 and d["stepping"]["step_height_m"] == 0.13
    assert ControllerParams.from_table(d) == ControllerParams()  # the dict is a valid table


# -- aliases -----------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("table", "expected"),
    [
        ({"step_reflex": False}, {"step_reflex": StepReflexParams(enabled=False)}),
        ({"height_reflex": False}, {"height_reflex": HeightReflexParams(enabled=False)}),
        ({"slip_detection": False}, {"slip": SlipParams(enabled=False)}),
        ({"terrain_estimator": "affine"}, {"terrain": TerrainParams(estimator="affine")}),
    ],
)
def test_switch_aliases(table: dict, expected: dict) -> None:
    assert params_of(table) == dataclasses.replace(ControllerParams(), **expected)


@pytest.mark.parametrize("name", [f.name for f in dataclasses.fields(SteppingParams)])
def test_every_stepping_field_works_flat(name: str) -> None:
    value = getattr(HYQ_STEPPING, name)
    new = value * 0.9 if value else 0.01  # stays valid: all lie inside their bounds with margin
    p = params_of({name: new})
    assert getattr(p.stepping, name) == pytest.approx(new)
    assert p.stepping == dataclasses.replace(HYQ_STEPPING, **{name: getattr(p.stepping, name)})
    assert params_of({"stepping": {name: new}}) == p


def test_aliases_merge_with_nested_tables_and_refuse_a_key_given_twice() -> None:
    p = params_of({"step_height_m": 0.14, "stepping": {"duty_factor": 0.7}, "step_reflex": False})
    assert p.stepping.step_height_m == 0.14 and p.stepping.duty_factor == 0.7 and not p.step_reflex.enabled
    message = error_of({"step_height_m": 0.14, "stepping": {"step_height_m": 0.12}})
    assert message == (
        "controller.step_height_m: given twice, as controller.step_height_m and as controller.stepping.step_height_m"
    )
    assert "given twice" in error_of({"terrain_estimator": "affine", "terrain": {"estimator": "smart"}})
    assert "controller.stepping: must be a table" in error_of({"stepping": 3, "step_height_m": 0.1})
    assert re.match(r"controller\.step_reflex: must be true or false .* or a table", error_of({"step_reflex": 1}))


def test_canonical_table_and_key() -> None:
    table = {"step_reflex": False, "slip_detection": True, "step_height_m": 0.1, "kp_joint": 300, "slip": {"ticks": 3}}
    assert canonical_table(table) == {
        "kp_joint": 300,
        "slip": {"ticks": 3, "enabled": True},
        "step_reflex": {"enabled": False},
        "stepping": {"step_height_m": 0.1},
    }
    assert table["slip"] == {"ticks": 3}  # the input is untouched
    assert canonical_key(("step_height_m",), 0.1) == ("stepping", "step_height_m")
    assert canonical_key(("step_reflex",), False) == ("step_reflex", "enabled")
    assert canonical_key(("step_reflex",), {"threshold_n": 80}) == ("step_reflex",)
    assert canonical_key(("terrain_estimator",), "affine") == ("terrain", "estimator")
    assert canonical_key(("slip", "ticks"), 3) == ("slip", "ticks")
    assert canonical_key(("kp_joint",), 3) == ("kp_joint",)


# -- renames -----------------------------------------------------------------------------------------------
# The flat keys of ControllerParams before the groups that are neither kept nor aliases.
OLD_FLAT_KEYS = (
    "smart_threshold smart_gain smart_exponent search_speed_mps touchdown_after_fraction touchdown_max_speed_mps"
    " touchdown_ticks step_reflex_threshold_n step_reflex_cone_deg step_reflex_lag_m step_reflex_height_m"
    " step_reflex_min_time_s height_reflex_margin_m height_reflex_max_m slip_speed_mps slip_ticks slip_min_slide_m"
    " slip_mu_min slip_mu_factor slip_estimate_normal slip_normal_max_tilt_deg slip_follow_m restep_lost_feet"
    " foot_lost_m"
).split()


@pytest.mark.parametrize("old", OLD_FLAT_KEYS)
def test_every_other_old_flat_key_names_its_new_key(old: str) -> None:
    match = re.fullmatch(rf"controller\.{old} was renamed controller\.(\w+)\.(\w+)", error_of({old: 1}))
    assert match, old
    group, name = match.groups()
    assert name in old or old.startswith("smart") or old == "search_speed_mps", (old, name)  # a recognisable name
    default = getattr(getattr(ControllerParams(), group), name)
    if isinstance(default, bool):
        new: object = not default
    elif isinstance(default, int):
        new = default + 1
    else:
        new = 0.5 * default if default else 0.01  # stays inside the bounds of every renamed key
    p = params_of({group: {name: new}})
    assert getattr(getattr(p, group), name) == new


def test_a_few_renames_literally() -> None:
    assert error_of({"touchdown_ticks": 3}) == "controller.touchdown_ticks was renamed controller.touchdown.ticks"
    assert (
        error_of({"smart_threshold": 0.1})
        == "controller.smart_threshold was renamed controller.terrain.smart_threshold_m"
    )
    assert (
        error_of({"restep_lost_feet": True})
        == "controller.restep_lost_feet was renamed controller.slip.restep_lost_feet"
    )
    assert error_of({"slip_follow_m": 0.1}) == "controller.slip_follow_m was renamed controller.slip.follow_m"


# -- nested tables -----------------------------------------------------------------------------------------
def test_nested_tables_from_toml() -> None:
    data = tomllib.loads(
        """
        [controller]
        kp_joint = 300
        step_reflex = { threshold_n = 80 }
        slip = { speed_mps = 0.3, ticks = 4 }
        [controller.terrain]
        estimator = "vertical"
        smart_gain = 1e7
        [controller.touchdown]
        ticks = 3
        """
    )
    p = ControllerParams.from_table(data["controller"])
    assert p.kp_joint == 300.0 and isinstance(p.kp_joint, float)
    assert p.step_reflex == StepReflexParams(threshold_n=80.0)
    assert p.slip.speed_mps == 0.3 and p.slip.ticks == 4 and p.slip.enabled
    assert p.terrain.estimator == "vertical" and p.terrain.smart.gain == 1e7
    assert p.touchdown.ticks == 3 and p.touchdown.after_fraction == 0.65
    assert p.stepping is HYQ_STEPPING  # a group not given keeps its default


def test_a_nested_stepping_table_starts_from_the_hyq_values() -> None:
    p = params_of({"stepping": {"step_height_m": 0.14}})
    assert p.stepping == dataclasses.replace(HYQ_STEPPING, step_height_m=0.14)


# -- errors name the dotted path ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"slip": {"speed_mps": -1}}, "controller.slip.speed_mps: must be > 0, got -1"),
        ({"slip": {"ticks": 0}}, "controller.slip.ticks: must be >= 1, got 0"),
        ({"slip": {"ticks": 2.5}}, "controller.slip.ticks: must be an integer, got a number (2.5)"),
        ({"touchdown": {"after_fraction": 1}}, "controller.touchdown.after_fraction: must be < 1, got 1"),
        ({"step_reflex": {"cone_deg": 95}}, "controller.step_reflex.cone_deg: must be <= 90, got 95"),
        (
            {"step_reflex": {"enabled": "yes"}},
            "controller.step_reflex.enabled: must be true or false, got a string ('yes')",
        ),
        ({"terrain": {"smart_exponent": 0}}, "controller.terrain.smart_exponent: must be >= 1, got 0"),
        ({"terrain": {"smart_gain": -1.0}}, "controller.terrain.smart_gain: must be >= 0, got -1"),
        (
            {"terrain_estimator": "flat"},
            "controller.terrain.estimator: unknown value 'flat' (allowed: 'vertical', 'affine', 'smart')",
        ),
        ({"stepping": {"duty_factor": 1.0}}, "controller.stepping.duty_factor: must be < 1, got 1"),
        ({"duty_factor": 0.0}, "controller.stepping.duty_factor: must be > 0, got 0"),
        (
            {"load_unload_time_s": 2.5},
            "controller.stepping.cycle_time_min_s: must exceed load_unload_time_s (2.5), got 2",
        ),
        ({"height_reflex": {"margin_m": -0.1}}, "controller.height_reflex.margin_m: must be >= 0, got -0.1"),
        ({"kp_com": [1.0, -2.0, 3.0]}, "controller.kp_com[1]: must be >= 0, got -2"),
        ({"kp_com": [1.0, 2.0]}, "controller.kp_com: must be a number or an array of 3 numbers, got 2 elements"),
        ({"posture_front": 0.1}, "controller.posture_front: must be an array of 3 numbers, got a number (0.1)"),
        ({"body_height_m": 1.0}, "controller.body_height_m: must be <= 0.9, got 1"),
        ({"kp_joint": float("nan")}, "controller.kp_joint: must be a finite number, got nan"),
        (
            {"gait_sequence": "LF,LF,RH,RF"},
            "controller.gait_sequence: must name each of LF, RF, LH, RH once, got 'LF,LF,RH,RF'",
        ),
        (
            {"slip": {"speed": 1}},
            "controller.slip.speed: unknown key (allowed: enabled, speed_mps, ticks, min_slide_m, ",
        ),
        ({"slip": 3}, "controller.slip: must be a table, got an integer (3)"),
    ],
)
def test_errors_name_the_dotted_path(table: dict, message: str) -> None:
    assert error_of(table).startswith(message)


def test_unknown_key_lists_the_known_ones() -> None:
    message = error_of({"kp_jiont": 300})
    assert message.startswith("controller.kp_jiont: unknown key (allowed: trunk_rate_hz, kp_joint, ")
    assert "stepping, terrain, touchdown, step_reflex, height_reflex, slip" in message  # more groups may follow
    assert message.endswith("did you mean 'kp_joint'?")


def test_groups_built_in_code_are_checked_too() -> None:
    with pytest.raises(ConfigError, match=r"^controller\.slip\.mu_factor: must be > 0, got 0$"):
        SlipParams(mu_factor=0.0)
    with pytest.raises(ConfigError, match=r"^controller\.touchdown\.ticks: must be an integer, got a number"):
        TouchdownParams(ticks=2.0)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"^controller\.terrain: must be a TerrainParams"):
        ControllerParams(terrain="smart")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"^controller\.f_min_n: must not exceed f_max_n \(5\), got 10$"):
        ControllerParams(f_max_n=5.0)


# -- through the scenario and --set ------------------------------------------------------------------------
def run_params(sets: list[str], scenario: str = "stand") -> ControllerParams:
    return ControllerParams.from_table(apply_overrides(load_scenario(scenario), sets=sets).controller)


def test_set_nested_keys() -> None:
    p = run_params(
        [
            "controller.step_reflex.threshold_n=80",
            "controller.step_reflex.cone_deg=45",
            "controller.slip.enabled=false",
            "controller.terrain.estimator=vertical",
            "controller.stepping.duty_factor=0.7",
        ]
    )
    assert p.step_reflex == StepReflexParams(threshold_n=80.0, cone_deg=45.0)
    assert not p.slip.enabled and p.terrain.estimator == "vertical" and p.stepping.duty_factor == 0.7


def test_set_aliases_and_nested_keys_together() -> None:
    """A switch set false, then a key of its group; a flat stepping key over a scenario's own value."""
    p = run_params(["controller.step_reflex=false", "controller.step_reflex.threshold_n=80"])
    assert p.step_reflex == StepReflexParams(enabled=False, threshold_n=80.0)
    p = run_params(["controller.step_height_m=0.12"], scenario="step")  # step.toml keeps the default 0.10
    assert p.stepping.step_height_m == 0.12
    assert run_params([], scenario="step").stepping.step_height_m == 0.13


@pytest.mark.parametrize(
    ("item", "message"),
    [
        ("controller.slip_speed_mps=0.3", "controller.slip_speed_mps was renamed controller.slip.speed_mps"),
        ("controller.slip.speed_mps=-1", "controller.slip.speed_mps: must be > 0, got -1"),
        ("controller.touchdown.tick=3", "controller.touchdown.tick: unknown key"),
    ],
)
def test_set_errors_name_the_scenario_and_the_key(item: str, message: str) -> None:
    with pytest.raises((ScenarioError, ConfigError), match=re.escape(message)):
        run_params([item])
