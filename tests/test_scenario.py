"""The scenario schema: defaults, every built-in file, strict refusals with one-line messages, overrides."""

from __future__ import annotations

import copy
import re
import tomllib
from pathlib import Path
from typing import Any

import pytest

from quadcrawl.errors import ScenarioError
from quadcrawl.sim.scenario import (
    Box,
    Bricks,
    Cart,
    CommandSchedule,
    FreezeFault,
    NanFault,
    Pulley,
    Push,
    Ramp,
    RandomSteps,
    Stairs,
    Step,
    Stones,
    Wrench,
    apply_overrides,
    builtin_scenarios,
    load_scenario,
    parse_scenario,
    scenario_to_dict,
)
from quadcrawl.sim.scenario.docs import parameters_markdown, scenario_markdown

FULL_TOML = """
name = "my-course"
description = "everything DESIGN.md shows"
duration_s = 120
robot = "hyq"
seed = 0
start = { position = [0.0, 0.0], yaw_deg = 0.0 }
goal = { x_m = 6.0 }
command = { vx = 0.1, vy = 0.0, yaw_rate = 0.0 }
perception.mode = "blind"
perception.noise_std_m = 0.0
perception.drift_m_per_step = 0.0
perception.offset_m = 0.0
perception.dropout = 0.0
perception.latency_s = 0.0
controller = { step_reflex = true, terrain_estimator = "smart" }
sensors = { base_pos_noise_std_m = 0.01, gyro_bias_radps = [0.0, 0.0, 0.001], foot_force_sensors = true }

terrain = [
  { type = "ramp",   x = 1.0, length = 2.0, width = 2.0, angle_deg = 15.0 },
  { type = "step",   x = 3.0, height = 0.10 },
  { type = "stones", x = 3.5, length = 2, width = 1.2, count = 60, diameter = [0.04, 0.12], movable = true },
  { type = "bricks", x = 6.0, length = 1.5, width = 1.2, count = 20, movable = true },
  { type = "box",    position = [2.0, 0.2], size = [1.2, 0.8, 0.12], yaw_deg = 0.0 },
  { type = "stairs", x = 8.0, rise = 0.14, tread = 0.48, count = 5, direction = "up", turn_deg = 0.0 },
]

disturbance = [
  { type = "wrench", point_in_base = [-0.6, 0.0, 0.08], force = [0, 0, 0], torque = [0, 0, 0] },
  {type="random_steps", point_in_base=[-0.6, 0, 0.08], magnitude_n=[40, 200], hold_s=[1, 3], noise_std_n=20},
  { type = "push", t = 5.0, duration_s = 0.2, force = [0, 150, 0] },
  { type = "cart", mass_kg = 27, attach_in_base = [-0.6, 0, 0.08], rope_length_m = 1.0 },
  { type = "pulley", mass_kg = 15 },
]
faults = [
  { type = "nan",    signal = "base_pose", t = 10.0, duration_s = 0.01 },
  { type = "freeze", signal = "imu",       t = 20.0, duration_s = 0.5 },
]
"""


def minimal(**extra: Any) -> dict[str, Any]:
    """The smallest valid scenario table, plus ``extra`` keys."""
    return {"name": "t", "duration_s": 1.0, **extra}


def error_of(data: dict[str, Any]) -> str:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data, "test.toml")
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith("scenario 'test.toml': ")
    return message


def test_full_design_example_parses(tmp_path: Path) -> None:
    path = tmp_path / "full.toml"
    path.write_text(FULL_TOML)
    s = load_scenario(str(path))
    assert s.name == "my-course" and s.duration_s == 120.0 and s.goal.x_m == 6.0
    assert s.controller["terrain"]["estimator"] == "smart"  # the old flat key in its nested place
    assert s.sensors.base_pos_noise_std_m == 0.01 and s.sensors.foot_force_sensors is True
    assert s.sensors.gyro_bias_radps == (0.0, 0.0, 0.001)
    assert [type(e) for e in s.terrain] == [Ramp, Step, Stones, Bricks, Box, Stairs]
    assert [type(d) for d in s.disturbance] == [Wrench, RandomSteps, Push, Cart, Pulley]
    assert s.terrain[2].diameter == (0.04, 0.12) and s.terrain[3].size == (0.20, 0.10, 0.06)
    assert s.disturbance[1].direction == (-1.0, 0.0, 0.0)
    assert s.disturbance[4].attach_in_base == (-0.6, 0.0, 0.08)
    assert s.faults == (NanFault("base_pose", 10.0, 0.01), FreezeFault("imu", 20.0, 0.5))
    assert s.source == str(path)
    with pytest.raises(TypeError):
        s.controller["step_reflex"] = False  # type: ignore[index]


def test_defaults() -> None:
    s = parse_scenario(minimal(), "x")
    assert (s.robot, s.seed, s.start.position, s.start.yaw_deg, s.goal.x_m) == (
        "hyq",
        0,
        (0.0, 0.0),
        0.0,
        None,
    )
    assert s.command.at(3.0) == (0.0, 0.0, 0.0)
    assert s.perception.mode == "blind" and s.terrain == () and s.disturbance == ()
    assert s.sensors.joint_vel_noise_std_radps == 0.0 and s.sensors.foot_force_sensors is False
    assert dict(s.controller) == {}
    assert isinstance(s.duration_s, float)  # an int in TOML becomes a float


def test_command_schedule_is_piecewise_constant() -> None:
    c = CommandSchedule(vx=0.05, schedule=((1.0, 0.1, 0.0, 0.0), (3.0, 0.2, 0.05, 0.1)))
    assert c.at(0.0) == (0.05, 0.0, 0.0)
    assert c.at(0.999) == (0.05, 0.0, 0.0)
    assert c.at(1.0) == (0.1, 0.0, 0.0)
    assert c.at(2.9) == (0.1, 0.0, 0.0)
    assert c.at(3.0) == (0.2, 0.05, 0.1)
    assert c.at(100.0) == (0.2, 0.05, 0.1)
    s = parse_scenario(minimal(command={"schedule": [[0, 0.1, 0, 0], [2, 0, 0, 0.2]]}), "x")
    assert s.command.at(2.5) == (0.0, 0.0, 0.2)


def test_builtins_load_and_match_the_brief() -> None:
    names = builtin_scenarios()
    assert {"stand", "push-lateral", "push-longitudinal", "push", "terrain-zoo"} <= set(names)
    assert all(desc and "\n" not in desc for desc in names.values())
    for name in names:
        assert load_scenario(name).name == name
    stand = load_scenario("stand")
    assert stand.duration_s == 10.0 and stand.goal.x_m is None and stand.command.at(5.0) == (0.0, 0.0, 0.0)
    lateral = load_scenario("push-lateral")
    assert lateral.duration_s == 6.0
    assert lateral.disturbance == (Push(t=2.0, duration_s=0.3, force=(0.0, 100.0, 0.0)),)
    longitudinal = load_scenario("push-longitudinal")
    assert longitudinal.disturbance == (Push(t=2.0, duration_s=0.3, force=(100.0, 0.0, 0.0)),)
    both = load_scenario("push")
    assert both.duration_s == 7.0
    assert both.disturbance == (
        Push(t=2.0, duration_s=0.3, force=(100.0, 0.0, 0.0)),
        Push(t=4.0, duration_s=0.3, force=(0.0, 100.0, 0.0)),
    )
    zoo = load_scenario("terrain-zoo")
    assert zoo.duration_s == 1.0
    assert {type(e) for e in zoo.terrain} == {Ramp, Step, Stones, Bricks, Box, Stairs}


def test_unknown_builtin_lists_the_available_ones() -> None:
    with pytest.raises(ScenarioError, match=r"'nope'.*built-in: .*push-lateral.*stand"):
        load_scenario("nope")


def test_missing_file() -> None:
    with pytest.raises(ScenarioError, match="file not found"):
        load_scenario("/nonexistent/dir/x.toml")


def test_malformed_toml_names_the_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text('name = "x"\nduration_s = 1\ncommand = { vx = }\n')
    with pytest.raises(ScenarioError, match=r"bad\.toml.*malformed TOML.*line 3") as info:
        load_scenario(str(path))
    assert "\n" not in str(info.value)


def test_the_message_of_the_brief() -> None:
    data = minimal()
    data["terrain"] = [
        {"type": "ramp", "x": 0.0, "length": 1.0, "angle_deg": 5.0},
        {"type": "step", "x": 1.0, "height": 0.1},
        {"type": "stones", "x": 2.0, "length": 1.0, "width": 1.0, "count": 3, "diameter": [0.12, 0.04]},
    ]
    assert error_of(data) == (
        "scenario 'test.toml': terrain[2].diameter: range [0.12, 0.04] is upside down "
        "(must be [min, max] with 0 < min <= max)"
    )


STONES = {"type": "stones", "x": 0.0, "length": 1.0, "width": 1.0, "count": 3, "diameter": [0.04, 0.1]}
STAIRS = {"type": "stairs", "x": 0.0, "rise": 0.1, "tread": 0.4, "count": 3}


@pytest.mark.parametrize(
    ("data", "pattern"),
    [
        ({"duration_s": 1.0}, r"name: required key is missing"),
        ({"name": "t"}, r"duration_s: required key is missing"),
        (minimal(duration_s=0), r"duration_s: must be > 0, got 0"),
        (minimal(duration_s=-3.0), r"duration_s: must be > 0"),
        (minimal(duration_s=True), r"duration_s: must be a number, got a boolean"),
        (minimal(duration_s="10"), r"duration_s: must be a number, got a string"),
        (minimal(duration_s=float("nan")), r"duration_s: must be a finite number"),
        (minimal(colour="red"), r"colour: unknown key \(allowed: name, description, duration_s"),
        (minimal(robot="anymal"), r"robot: unknown value 'anymal' \(allowed: 'hyq', 'anymal_c', 'a1', 'go1'"),
        (minimal(seed=1.5), r"seed: must be an integer"),
        (minimal(seed=-1), r"seed: must be >= 0"),
        (
            minimal(start={"position": [0.0]}),
            r"start.position: must be an array of 2 numbers, got 1 elements",
        ),
        (minimal(start={"pos": [0.0, 0.0]}), r"start.pos: unknown key \(allowed: position, yaw_deg\)"),
        (minimal(goal={"x_m": "far"}), r"goal.x_m: must be a number"),
        (minimal(goal=3.0), r"goal: must be a table"),
        (minimal(command={"vx": False}), r"command.vx: must be a number, got a boolean"),
        (
            minimal(command={"schedule": [[0, 1, 2]]}),
            r"command.schedule\[0\]: must be an array of 4 numbers \[t, vx, vy, yaw_rate\], got 3",
        ),
        (
            minimal(command={"schedule": [[1, 0, 0, 0], [1, 0, 0, 0]]}),
            r"schedule\[1\]\[0\]: times must be increasing",
        ),
        (minimal(command={"schedule": [[0, 0, "a", 0]]}), r"command.schedule\[0\]\[2\]: must be a number"),
        (
            minimal(perception={"mode": "xray"}),
            r"perception.mode: unknown value 'xray' \(allowed: 'blind', 'vision'",
        ),
        (minimal(perception={"dropout": 1.5}), r"perception.dropout: must be < 1, got 1.5"),
        (minimal(perception={"dropout": 1.0}), r"perception.dropout: must be < 1, got 1"),
        (minimal(perception={"noise_std_m": -0.01}), r"perception.noise_std_m: must be >= 0, got -0.01"),
        (minimal(perception={"drift_m_per_step": -0.01}), r"perception.drift_m_per_step: must be >= 0"),
        (minimal(perception={"xy_drift_m_per_step": -0.01}), r"perception.xy_drift_m_per_step: must be >= 0"),
        (minimal(perception={"rate_hz": 0}), r"perception.rate_hz: must be > 0, got 0"),
        (minimal(perception={"rate_hz": 1000}), r"perception.rate_hz: must be <= 250"),
        (minimal(perception={"resolution_m": 0.07}), r"perception.resolution_m: 0.07 m does not divide size_m = 3 m"),
        (minimal(perception={"resolution_m": 0.0}), r"perception.resolution_m: must be > 0"),
        (minimal(perception={"size_m": 0.1, "resolution_m": 0.05}), r"perception.resolution_m: .* 2 cells per side"),
        (minimal(perception={"offset_m": "high"}), r"perception.offset_m: must be a number"),
        (minimal(perception={"dropout": -0.1}), r"perception.dropout: must be >= 0"),
        (minimal(perception={"latency_s": -0.1}), r"perception.latency_s: must be >= 0"),
        (minimal(controller=[1]), r"controller: must be a table"),
        (
            minimal(sensors={"gyro_noise": 0.1}),
            r"sensors.gyro_noise: unknown key \(allowed: base_pos_noise_std_m",
        ),
        (
            minimal(sensors={"joint_pos_noise_std_rad": -1.0}),
            r"sensors.joint_pos_noise_std_rad: must be >= 0",
        ),
        (minimal(sensors={"base_vel_bias_mps": [0, 0]}), r"sensors.base_vel_bias_mps: must be an array of 3"),
        (minimal(sensors={"foot_force_sensors": 1}), r"sensors.foot_force_sensors: must be true or false"),
        (minimal(terrain={"type": "ramp"}), r"terrain: must be an array of tables"),
        (
            minimal(terrain=[{"type": "lava", "x": 0}]),
            r"terrain\[0\].type: unknown type 'lava' \(allowed: ramp, step",
        ),
        (minimal(terrain=[{"x": 0}]), r"terrain\[0\].type: required key is missing"),
        (
            minimal(terrain=[{"type": "step", "x": 0, "height": 0.1, "color": 1}]),
            r"terrain\[0\].color: unknown key \(allowed: type, x, height, friction\)",
        ),
        (
            minimal(terrain=[{"type": "ramp", "x": 0, "length": 1, "angle_deg": 60}]),
            r"angle_deg: must be < 60",
        ),
        (
            minimal(terrain=[{"type": "ramp", "x": 0, "length": 1, "angle_deg": -60}]),
            r"angle_deg: must be > -60",
        ),
        (
            minimal(terrain=[{"type": "ramp", "x": 0, "length": -1, "angle_deg": 5}]),
            r"terrain\[0\].length: must be > 0",
        ),
        (
            minimal(terrain=[{"type": "ramp", "x": 0, "length": 1, "angle_deg": 5, "friction": 0}]),
            r"terrain\[0\].friction: must be > 0, got 0",
        ),
        (minimal(terrain=[{**STONES, "count": 2.5}]), r"terrain\[0\].count: must be an integer"),
        (minimal(terrain=[{**STONES, "count": -1}]), r"terrain\[0\].count: must be >= 0"),
        (minimal(terrain=[{**STONES, "width": -1.0}]), r"terrain\[0\].width: must be > 0"),
        (
            minimal(terrain=[{**STONES, "diameter": [-0.1, 0.1]}]),
            r"terrain\[0\].diameter: range \[-0.1, 0.1\]",
        ),
        (minimal(terrain=[{**STONES, "movable": "yes"}]), r"terrain\[0\].movable: must be true or false"),
        (minimal(terrain=[{**STAIRS, "rise": 0}]), r"terrain\[0\].rise: must be > 0"),
        (minimal(terrain=[{**STAIRS, "direction": "sideways"}]), r"terrain\[0\].direction: unknown value"),
        (minimal(terrain=[{**STAIRS, "count": 0}]), r"terrain\[0\].count: must be >= 1"),
        (
            minimal(terrain=[{"type": "bricks", "x": 0, "length": 1, "width": 1, "count": 2, "size": [0.2, 0, 0.1]}]),
            r"terrain\[0\].size\[1\]: must be > 0",
        ),
        (
            minimal(terrain=[{"type": "box", "size": [1, 1, 1]}]),
            r"terrain\[0\].position: required key is missing",
        ),
        (
            minimal(terrain=[{"type": "step", "x": 2.0, "height": 0.1}, {"type": "step", "x": 1.0, "height": 0.1}]),
            r"terrain\[1\].x: course elements must have non-decreasing x",
        ),
        (
            minimal(
                terrain=[
                    {"type": "ramp", "x": 0.0, "length": 1.0, "angle_deg": 5.0},
                    {"type": "ramp", "x": 0.5, "length": 1.0, "angle_deg": 5.0},
                ]
            ),
            r"terrain\[1\].x: overlaps terrain\[0\] \(ramp\), which ends at x = 1",
        ),
        (
            minimal(terrain=[{**STAIRS, "turn_deg": 90}, {"type": "step", "x": 5.0, "height": 0.1}]),
            r"terrain\[0\].turn_deg: stairs that turn must be the last course element",
        ),
        (
            minimal(disturbance=[{"type": "tornado"}]),
            r"disturbance\[0\].type: unknown type 'tornado' \(allowed: wrench",
        ),
        (
            minimal(disturbance=[{"type": "push", "t": 1, "force": [1, 0, 0]}]),
            r"disturbance\[0\].duration_s: required",
        ),
        (
            minimal(disturbance=[{"type": "push", "t": 1, "duration_s": -0.1, "force": [1, 0, 0]}]),
            r"disturbance\[0\].duration_s: must be > 0",
        ),
        (minimal(disturbance=[{"type": "cart", "mass_kg": -27}]), r"disturbance\[0\].mass_kg: must be > 0"),
        (
            minimal(disturbance=[{"type": "pulley", "mass_kg": True}]),
            r"disturbance\[0\].mass_kg: must be a number",
        ),
        (
            minimal(disturbance=[{"type": "random_steps", "magnitude_n": [200, 40], "hold_s": [1, 3]}]),
            r"disturbance\[0\].magnitude_n: range \[200, 40\] is upside down",
        ),
        (
            minimal(disturbance=[{"type": "random_steps", "magnitude_n": [0, 40], "hold_s": [0, 3]}]),
            r"disturbance\[0\].hold_s: range \[0, 3\] must be \[min, max\] with 0 < min <= max",
        ),
        (
            minimal(
                disturbance=[{"type": "random_steps", "magnitude_n": [0, 4], "hold_s": [1, 3], "direction": [0, 0, 0]}]
            ),
            r"disturbance\[0\].direction: must be a non-zero vector",
        ),
        (
            minimal(disturbance=[{"type": "wrench", "force": [1, 2]}]),
            r"disturbance\[0\].force: must be an array of 3",
        ),
    ],
)
def test_refusals(data: dict[str, Any], pattern: str) -> None:
    message = error_of(data)
    assert re.search(pattern, message), message


NAN = {"type": "nan", "signal": "imu", "t": 1.0, "duration_s": 0.1}


@pytest.mark.parametrize(
    ("fault", "pattern"),
    [
        ({**NAN, "type": "spike"}, r"faults\[0\]\.type: unknown type 'spike' \(allowed: nan, freeze\)"),
        ({k: v for k, v in NAN.items() if k != "type"}, r"faults\[0\]\.type: required key is missing"),
        (
            {**NAN, "signal": "lidar"},
            r"faults\[0\]\.signal: unknown value 'lidar' \(allowed: 'base_pose', 'base_twist', 'imu',",
        ),
        ({**NAN, "signal": "height_map"}, r"faults\[0\]\.signal: 'height_map' needs a height map to fail"),
        ({**NAN, "signal": "foot_forces"}, r"faults\[0\]\.signal: 'foot_forces' needs foot force sensors"),
        ({**NAN, "t": -1.0}, r"faults\[0\]\.t: must be >= 0, got -1"),
        ({**NAN, "duration_s": 0}, r"faults\[0\]\.duration_s: must be > 0, got 0"),
        ({**NAN, "duration_s": "long"}, r"faults\[0\]\.duration_s: must be a number, got a string"),
        ({k: v for k, v in NAN.items() if k != "t"}, r"faults\[0\]\.t: required key is missing"),
        ({**NAN, "when": 3}, r"faults\[0\]\.when: unknown key"),
    ],
)
def test_fault_refusals(fault: dict[str, Any], pattern: str) -> None:
    message = error_of(minimal(faults=[fault]))
    assert re.search(pattern, message), message


def test_foot_force_faults_need_foot_force_sensors() -> None:
    fault = {**NAN, "signal": "foot_forces"}
    s = parse_scenario(minimal(faults=[fault], sensors={"foot_force_sensors": True}), "x")
    assert s.faults[0].signal == "foot_forces"


def test_course_may_touch_but_boxes_do_not_count() -> None:
    data = minimal(
        terrain=[
            {"type": "ramp", "x": 0.0, "length": 1.0, "angle_deg": 5.0},
            {"type": "box", "position": [-5.0, 0.0], "size": [1, 1, 1]},  # no x: not part of the course
            {"type": "step", "x": 1.0, "height": 0.1},  # starts exactly where the ramp ends
            {"type": "stairs", "x": 1.0, "rise": 0.1, "tread": 0.3, "count": 2, "turn_deg": 45},
        ]
    )
    assert len(parse_scenario(data, "x").terrain) == 4


def test_ints_are_accepted_for_floats() -> None:
    s = parse_scenario(minimal(start={"position": [1, 2], "yaw_deg": 90}), "x")
    assert s.start.position == (1.0, 2.0) and isinstance(s.start.position[0], float)


def test_round_trip_through_dict(tmp_path: Path) -> None:
    path = tmp_path / "full.toml"
    path.write_text(FULL_TOML)
    s = load_scenario(str(path))
    again = parse_scenario(scenario_to_dict(s), s.source)
    assert again == s


def test_overrides() -> None:
    base = load_scenario("stand")
    s = apply_overrides(
        base,
        seed=7,
        duration_s=30,
        perception_mode="vision",
        sets=[
            "command.vx=0.2",
            "controller.kp_joint=300",
            "goal.x_m=4",
            "sensors.base_pos_noise_std_m=0.01",
            "sensors.foot_force_sensors=true",
            "start.position=[1, 2]",
            "name=renamed",
            "controller.terrain_estimator=smart",
            'controller.qp_solver="daqp"',
        ],
    )
    assert (s.seed, s.duration_s, s.perception.mode) == (7, 30.0, "vision")
    assert s.command.vx == 0.2 and s.goal.x_m == 4.0 and s.sensors.base_pos_noise_std_m == 0.01
    assert s.sensors.foot_force_sensors is True and s.start.position == (1.0, 2.0) and s.name == "renamed"
    # the old flat key lands in its nested place (quadcrawl.config.canonical_key)
    assert scenario_to_dict(s)["controller"] == {
        "kp_joint": 300,
        "terrain": {"estimator": "smart"},
        "qp_solver": "daqp",
    }
    assert base.seed == 0 and base.command.vx == 0.0  # the original is untouched
    # A later --set wins over the keyword options.
    assert apply_overrides(base, duration_s=5, sets=["duration_s=8"]).duration_s == 8.0


def test_overrides_into_lists() -> None:
    zoo = load_scenario("terrain-zoo")
    s = apply_overrides(zoo, sets=["terrain[0].friction=0.5", "terrain.1.height=-0.2"])
    assert s.terrain[0].friction == 0.5 and s.terrain[1].height == -0.2
    assert zoo.terrain[0].friction is None


@pytest.mark.parametrize(
    ("item", "pattern"),
    [
        ("duration_s", r"--set 'duration_s': must be key=value"),
        ("duration_s=-1", r"duration_s: must be > 0"),
        ("command.speed=1", r"command.speed: unknown key"),
        ("perception.mode=xray", r"perception.mode: unknown value 'xray'"),
        ("duration_s.x=1", r"--set 'duration_s.x=1': duration_s: is a value, not a table"),
        ("terrain.9.x=1", r"--set 'terrain.9.x=1': terrain.9: no element 9"),
        ("seed=true", r"seed: must be an integer"),
    ],
)
def test_override_refusals(item: str, pattern: str) -> None:
    with pytest.raises(ScenarioError, match=pattern):
        apply_overrides(load_scenario("terrain-zoo"), sets=[item])


def test_parse_does_not_mutate_its_input() -> None:
    data = minimal(controller={"slip": {"ticks": 3}, "step_reflex": False}, terrain=[dict(STONES)])
    snapshot = copy.deepcopy(data)
    parse_scenario(data, "x")
    assert data == snapshot


def test_stones_and_bricks_may_lie_over_other_course_elements() -> None:
    """Stones and bricks lie on the course ground (e.g. bricks on a descending ramp, Fig. 2): no overlap error."""
    scn = parse_scenario(
        minimal(
            terrain=[
                {"type": "ramp", "x": 1.0, "length": 2.0, "angle_deg": -10.0},
                {**STONES, "x": 1.2},
                {"type": "bricks", "x": 1.5, "length": 1.0, "width": 1.0, "count": 5},
                {"type": "step", "x": 3.0, "height": 0.05},
            ]
        ),
        "t",
    )
    assert len(scn.terrain) == 4


@pytest.mark.parametrize(
    ("page", "render"), [("scenario.md", scenario_markdown), ("parameters.md", parameters_markdown)]
)
def test_the_reference_pages_are_generated_from_the_schema(page: str, render) -> None:
    text = (Path(__file__).resolve().parents[1] / "docs" / page).read_text(encoding="utf-8")
    assert text == render(), f"docs/{page} is out of date: run python -m quadcrawl.sim.scenario.docs"


def test_the_scenario_page_documents_every_key() -> None:
    text = scenario_markdown()
    for key in scenario_to_dict(parse_scenario(tomllib.loads(FULL_TOML), "x")):
        assert f"| `{key}" in text, key
    for cls in (
        Ramp,
        Step,
        Stones,
        Bricks,
        Box,
        Stairs,
        Wrench,
        RandomSteps,
        Push,
        Cart,
        Pulley,
        NanFault,
        FreezeFault,
    ):
        assert f'### `type = "{cls.TYPE}"`' in text
    assert "| `diameter` | [2 x float] | required | m | [min, max] with 0 < min <= max |" in text
    assert "| `angle_deg` | float | required | deg | (-60, 60) |" in text
    params = parameters_markdown()
    assert "| `controller.slip.speed_mps` | float | `0.25` | m/s | > 0 |" in params
    assert "| `controller.stepping.step_height_m` | float | `0.13` | m | > 0 |" in params  # HYQ_STEPPING's
    assert "| `touchdown_ticks` | `touchdown.ticks` |" in params
    assert "| `controller.fault_timeout_s` | float | `0.02` | s | > 0 |" in params


@pytest.mark.parametrize(
    ("controller", "message"),
    [
        ({"kp_jiont": 300}, "controller.kp_jiont: unknown key (allowed: trunk_rate_hz, kp_joint, "),
        ({"touchdown_ticks": 3}, "controller.touchdown_ticks was renamed controller.touchdown.ticks"),
        ({"slip": {"speed_mps": 0}}, "controller.slip.speed_mps: must be > 0, got 0"),
        ({"step_reflex": "on"}, "controller.step_reflex: must be true or false (sets step_reflex.enabled) or a table"),
    ],
)
def test_the_controller_table_is_validated_at_load_time(controller: dict[str, Any], message: str) -> None:
    assert error_of(minimal(controller=controller)).startswith(f"scenario 'test.toml': {message}")


def test_a_bad_controller_key_in_a_file_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text('name = "x"\nduration_s = 1\n[controller.slip]\nticks = 0\n')
    with pytest.raises(
        ScenarioError, match=rf"^scenario '{re.escape(str(path))}': controller\.slip\.ticks: must be >= 1"
    ):
        load_scenario(str(path))


def test_the_controller_table_keeps_old_flat_keys_in_their_nested_places() -> None:
    s = parse_scenario(minimal(controller={"step_height_m": 0.14, "step_reflex": False, "kp_com": [1, 2, 3]}), "x")
    assert scenario_to_dict(s)["controller"] == {
        "kp_com": [1, 2, 3],
        "stepping": {"step_height_m": 0.14},
        "step_reflex": {"enabled": False},
    }
    with pytest.raises(TypeError):
        s.controller["stepping"]["step_height_m"] = 0.2  # type: ignore[index]
    p = s.controller_params
    assert p.stepping.step_height_m == 0.14 and not p.step_reflex.enabled and p.kp_com == (1.0, 2.0, 3.0)
    assert load_scenario("step").controller_params.stepping.step_height_m == 0.13  # built-ins: default heights


def test_elements_built_in_code_are_checked_too() -> None:
    with pytest.raises(ScenarioError, match=r"^Push\.t: must be >= 0, got -1$"):
        Push(t=-1.0, duration_s=0.3, force=(0.0, 1.0, 0.0))
    with pytest.raises(ScenarioError, match=r"^Stones\.diameter: range \[0\.2, 0\.1\] is upside down"):
        Stones(x=0.0, length=1.0, width=1.0, count=3, diameter=(0.2, 0.1))
    with pytest.raises(ScenarioError, match=r"^command\.schedule\[1\]\[0\]: times must be increasing, got 1 after 2$"):
        CommandSchedule(schedule=((2.0, 0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)))
