"""Other robots (issue 13, item 3): every built-in quadruped of example-robot-data loads from its URDF, stands,
crawls on flat ground and climbs a 10 deg ramp with HyQ's parameters scaled to it (no tuning); a user's own URDF
works from a scenario table, and a key that is missing and cannot be derived is an error naming it (exit 2)."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from quadcrawl.cli import main
from quadcrawl.config import ControllerParams
from quadcrawl.errors import ConfigError, ScenarioError
from quadcrawl.robot.description import LEGS, load_description
from quadcrawl.robot.gait import controller_defaults, controller_params, robot_scale
from quadcrawl.robot.model import LegKinematics, RobotModel
from quadcrawl.robot.robots import BUILTIN_ROBOTS, RobotSpec, example_robot_data_file
from quadcrawl.sim.runner import RunOptions, run_scenario
from quadcrawl.sim.scenario import apply_overrides, load_scenario, parse_scenario

ROBOTS = tuple(BUILTIN_ROBOTS)
GO2 = "go2_description/urdf/go2.urdf"  # mesh feet: needs foot_radius_m

RAMP = """\
name = "ramp10"
description = "Blind: up a 10 deg ramp 2 m long onto its top (goal x = 3 m)"
duration_s = 60.0
command = { vx = 0.1 }
goal = { x_m = 3.0 }
terrain = [ { type = "ramp", x = 0.5, length = 2.0, width = 2.0, angle_deg = 10.0 } ]
"""


def _run(scenario):
    return run_scenario(scenario, RunOptions(write_log=False)).metrics


@pytest.mark.parametrize("name", ROBOTS)
def test_builtin_description_loads(name):
    desc = load_description(name)
    assert set(desc.leg_joint_names) == set(LEGS) == set(desc.foot_link_names)
    joints = [j for leg in LEGS for j in desc.leg_joint_names[leg]]
    assert len(set(joints)) == 12
    robot = RobotModel(desc)
    assert robot.foot_radius > 0.0 and robot.mass > 5.0
    assert np.all(robot.torque_limits > 0) and np.all(robot.joint_lower < robot.joint_upper)
    # the legs are named by where their hips are: LF at +x +y, RH at -x -y
    signs = np.sign(robot.hips_in_base[:, :2])
    assert signs.tolist() == [[1, 1], [1, -1], [-1, 1], [-1, -1]]


def test_hyq_keeps_its_names_and_defaults():
    desc = load_description("hyq")
    assert desc.leg_joint_names["RH"] == ("rh_haa_joint", "rh_hfe_joint", "rh_kfe_joint")
    assert desc.foot_link_names == {leg: f"{leg.lower()}_foot" for leg in LEGS}
    robot = RobotModel(desc)
    assert robot_scale(robot).length == 1.0 and robot_scale(robot).mass == 1.0
    assert controller_defaults(robot) == ControllerParams()
    assert np.array_equal(robot.mirror_signs, np.ones(12))


@pytest.mark.parametrize("name", [n for n in ROBOTS if n != "hyq"])
def test_scaled_stance_is_reachable_and_on_the_ground(name):
    """The derived standing posture: inside the joint limits, the feet below their hips and level, the knees
    bent the way the limits (or the table) say, the trunk's target height below the standing CoM."""
    robot = RobotModel(load_description(name))
    p = controller_defaults(robot)
    q = robot.posture(p.posture_front, p.posture_hind)
    assert np.all(q >= robot.joint_lower) and np.all(q <= robot.joint_upper)
    feet = LegKinematics(robot).foot_positions(q)
    assert np.ptp(feet[:, 2]) < 1e-6  # level
    assert np.all(np.abs(feet[:, 1]) >= np.abs(robot.hips_in_base[:, 1]))  # not inward of the hips
    assert np.all(np.linalg.norm(feet - robot.hips_in_base, axis=1) < p.leg_reach_m - p.height_reflex.margin_m)
    scale = robot_scale(robot)
    # the step lengths and gains follow lambda and mu (the unit rule), the timings sqrt(lambda)
    assert p.stepping.step_length_max_x_m == pytest.approx(0.45 * scale.length)
    assert p.contact_threshold_n == pytest.approx(50.0 * scale.mass)
    assert p.safe_stop_join_force_n == pytest.approx(15.0 * scale.mass)
    assert p.kp_joint == pytest.approx(400.0 * scale.mass * scale.length)
    assert p.stepping.cycle_time_min_s == pytest.approx(2.0 * np.sqrt(scale.length))
    assert p.trunk_rate_hz == 250.0
    assert p.set_point_speed_max_mps == pytest.approx(0.15 * np.sqrt(scale.length))  # HyQ's at the Froude-equal speed


def test_user_table_overrides_the_scaled_defaults():
    robot = RobotModel(load_description("a1"))
    p = controller_params(robot, {"kp_joint": 50, "stepping": {"step_height_m": 0.06}})
    base = controller_defaults(robot)
    assert p.kp_joint == 50.0 and p.stepping.step_height_m == 0.06
    assert p.stepping.step_length_max_x_m == base.stepping.step_length_max_x_m  # the rest stays scaled


def _user_scenario(tmp_path: Path, robot: str, **extra) -> Path:
    path = tmp_path / "mine.toml"
    lines = ['name = "mine"', "duration_s = 3.0", f"robot = {robot}", "command = { vx = 0.1 }"]
    path.write_text("\n".join(lines + [f"{k} = {v}" for k, v in extra.items()]) + "\n")
    return path


def test_user_robot_from_a_urdf_path_stands(tmp_path):
    """go2 is no built-in: a table with its URDF's path and the foot radius its mesh feet do not give."""
    urdf = example_robot_data_file(GO2, "go2")
    path = _user_scenario(tmp_path, f'{{ urdf = "{urdf}", foot_radius_m = 0.022 }}')
    m = _run(apply_overrides(load_scenario(str(path)), duration_s=1.5))
    assert m["robot"] == "go2" and not m["fell"]


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ('{ package_dirs = ["."] }', "robot.urdf"),
        ('{ urdf = "GO2" }', "robot.foot_radius_m"),
        (
            '{ urdf = "GO2", foot_radius_m = 0.02, '
            'feet = { LF = "nope", RF = "FR_foot", LH = "RL_foot", RH = "RR_foot" } }',
            "robot.feet.LF",
        ),
        ('{ urdf = "GO2", foot_radius_m = 0.02, feet = { LF = "FL_foot" } }', "robot.feet.RF"),
        ('{ urdf = "GO2", foot_radius_m = -1 }', "robot.foot_radius_m"),
        ('{ urdf = "no/such.urdf" }', "robot.urdf"),
        ('"spot"', "robot"),
        ('{ urdf = "ANYMAL_B" }', "robot.knees"),
    ],
)
def test_bad_user_robot_exits_2_naming_the_key(tmp_path, capsys, table, key):
    table = table.replace("GO2", str(example_robot_data_file(GO2, "go2")))
    table = table.replace(
        "ANYMAL_B", str(example_robot_data_file("anymal_b_simple_description/robots/anymal.urdf", "anymal_b"))
    )
    path = _user_scenario(tmp_path, table)
    assert main(["run", str(path), "--quiet", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"{key}:" in err and "Traceback" not in err


def test_robot_flag_overrides_the_scenario(tmp_path, capsys):
    assert main(["run", "stand", "--robot", "go1", "--duration", "1", "--quiet", "--json", "--out", str(tmp_path)]) == 0
    assert '"robot": "go1"' in capsys.readouterr().out
    assert main(["run", "stand", "--robot", "spot", "--quiet", "--out", str(tmp_path)]) == 2


def test_small_robot_crawls_on_flat_ground():
    """The representative run: a1 (13.7 kg, legs 0.4 m: lambda 0.57, mu 0.16) crawls with no tuning, and no
    reflex fires on flat ground (until session 10 its front feet, lifted by the trunk's rocking while the
    diagonal hind leg swung, were taken for slips when set down: 7 in these 10 s)."""
    m = _run(apply_overrides(load_scenario("flat"), duration_s=10.0, sets=["robot=a1"]))
    assert not m["fell"] and m["distance_m"] > 0.7
    assert m["reflexes"]["height"] == 0 and m["max_torque_ratio"] < 0.9
    assert m["reflexes"]["slip"] == 0


def test_set_point_above_the_crawl_speed_is_clipped_with_a_warning():
    m = _run(apply_overrides(load_scenario("flat"), duration_s=1.0, sets=["robot=a1", "command.vx=0.3"]))
    assert any("clipped to this robot's largest crawl speed 0.114 m/s" in w for w in m["warnings"])


@pytest.mark.slow
@pytest.mark.parametrize("name", ROBOTS)
def test_builtin_robot_stands_crawls_and_climbs(name):
    """Each built-in: stands 5 s, crawls 3 m on flat ground, climbs a 10 deg ramp onto its top (blind)."""
    stand = _run(apply_overrides(load_scenario("stand"), duration_s=5.0, sets=[f"robot={name}"]))
    assert stand["success"] and not stand["fell"] and abs(stand["distance_m"]) < 0.05
    flat = _run(apply_overrides(load_scenario("flat"), sets=[f"robot={name}", "goal.x_m=3.0"]))
    assert flat["success"] and flat["goal_reached"] and not flat["fell"], flat["warnings"]
    ramp = _run(apply_overrides(parse_scenario(tomllib.loads(RAMP), "ramp10"), sets=[f"robot={name}"]))
    assert ramp["success"] and ramp["goal_reached"] and not ramp["fell"], ramp["warnings"]


def test_description_errors_name_the_key():
    go2 = example_robot_data_file(GO2, "go2")
    with pytest.raises(ConfigError, match=r"robot\.foot_radius_m: cannot be derived"):
        load_description(RobotSpec("go2", go2))
    with pytest.raises(ScenarioError, match=r"robot: unknown value 'spot'"):
        parse_scenario({"name": "x", "duration_s": 1.0, "robot": "spot"}, "x")
