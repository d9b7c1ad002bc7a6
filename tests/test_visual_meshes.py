"""A robot's looks: URDF <visual> elements parsed (robot/description.py), their meshes converted and cached
(robot/visual_meshes.py), and added to the MuJoCo model as visual-only geoms (robot/mjcf.py) that change
nothing of the physics."""

from __future__ import annotations

import functools
import logging
import sys
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pytest

from quadcrawl.errors import ConfigError
from quadcrawl.robot import mjcf
from quadcrawl.robot.description import _parse_urdf, load_description, resolve_mesh_uri
from quadcrawl.robot.mjcf import ROBOT_COLLISION_GEOM_GROUP, ROBOT_VISUAL_GEOM_GROUP, add_robot
from quadcrawl.robot.visual_meshes import _load, cache_dir, load_visual_mesh
from quadcrawl.sim.metrics import without_wall_clock
from quadcrawl.sim.runner import RunOptions, run_scenario
from quadcrawl.sim.scenario import apply_overrides, load_scenario

pytest.importorskip("trimesh")

_URDF = """<?xml version="1.0"?>
<robot name="toy">
  <material name="red"><color rgba="1 0 0 1"/></material>
  <link name="base">
    <inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
    <visual>
      <origin xyz="0.1 0 0" rpy="0 0 1.5707963267948966"/>
      <geometry><mesh filename="package://toy_description/meshes/part.stl" scale="2 1 1"/></geometry>
      <material name="red"/>
    </visual>
    <visual>
      <geometry><mesh filename="../meshes/part.stl"/></geometry>
      <material name="inline"><color rgba="0 0 1 0.5"/></material>
    </visual>
    <visual><geometry><box size="0.2 0.1 0.05"/></geometry></visual>
    <visual><geometry><mesh filename="package://toy_description/meshes/missing.dae"/></geometry></visual>
    <visual><geometry><capsule radius="0.1" length="0.2"/></geometry></visual>
  </link>
</robot>
"""


@pytest.fixture
def toy_package(tmp_path):
    """A ROS-style package toy_description/{robots/toy.urdf, meshes/part.stl} (a unit tetrahedron)."""
    import trimesh

    pkg = tmp_path / "share" / "toy_description"
    (pkg / "robots").mkdir(parents=True)
    (pkg / "meshes").mkdir()
    tetra = trimesh.Trimesh(
        vertices=[[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], faces=[[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]
    )
    tetra.export(pkg / "meshes" / "part.stl")
    urdf = pkg / "robots" / "toy.urdf"
    urdf.write_text(_URDF)
    return urdf


@pytest.fixture
def mesh_cache(tmp_path, monkeypatch):
    """An empty mesh cache of this test's own (and no memo of files read before)."""
    monkeypatch.setenv("QUADCRAWL_CACHE_DIR", str(tmp_path / "cache"))
    _load.cache_clear()
    yield cache_dir()
    _load.cache_clear()


def test_visuals_parsed_generally(toy_package, caplog):
    with caplog.at_level(logging.WARNING):
        _, links, _ = _parse_urdf(toy_package)
    mesh, relative, box, missing = links["base"].visuals  # the capsule is no URDF geometry: skipped
    part = toy_package.parent.parent / "meshes" / "part.stl"
    assert mesh.kind == "mesh" and mesh.mesh_path == part  # package:// from the directories above the URDF
    assert mesh.scale == (2.0, 1.0, 1.0) and mesh.rgba == (1.0, 0.0, 0.0, 1.0)  # the named material
    assert np.allclose(mesh.pos, [0.1, 0, 0]) and np.allclose(mesh.rot @ [1, 0, 0], [0, 1, 0])
    assert relative.mesh_path.resolve() == part and relative.rgba == (
        0.0,
        0.0,
        1.0,
        0.5,
    )  # relative path, inline colour
    assert box.kind == "box" and box.size == pytest.approx((0.2, 0.1, 0.05)) and box.rgba is None
    assert missing.mesh_path is None and "missing.dae" in caplog.text
    # package directories given first; file:// URIs
    other = toy_package.parent.parent.parent
    assert resolve_mesh_uri("package://toy_description/meshes/part.stl", Path("/nowhere/x.urdf"), (other,)) == part
    assert resolve_mesh_uri(f"file://{part}", Path("/nowhere/x.urdf")) == part
    assert resolve_mesh_uri("package://nothing/part.stl", toy_package) is None


def test_hyq_visuals_resolve():
    desc = load_description("hyq")
    meshes = [v for link in desc.links.values() for v in link.visuals if v.kind == "mesh"]
    assert len(meshes) == 13  # trunk + 4 x (hip assembly, upper leg, lower leg)
    assert all(v.mesh_path is not None and v.mesh_path.suffix == ".dae" for v in meshes)
    assert desc.links["lf_lowerleg"].visuals[0].rgba == (1.0, 1.0, 1.0, 1.0)  # material "white"
    foot = desc.links["lf_foot"].visuals[0]
    assert foot.kind == "sphere" and foot.size[0] == pytest.approx(desc.foot_radius) and foot.rgba[:3] == (0, 0, 0)


def test_dae_converted_once_then_cached(mesh_cache, monkeypatch):
    """HyQ's lower leg (COLLADA) converted: its far end is the foot joint (0.346 m along x) plus the foot's
    radius; a second process reads the cache without trimesh; the scale multiplies the vertices."""
    desc = load_description("hyq")
    path = desc.links["lf_lowerleg"].visuals[0].mesh_path
    parts = load_visual_mesh(path)
    assert len(parts) == 1 and parts[0].faces.shape[1] == 3 and parts[0].faces.max() < len(parts[0].vertices)
    foot_x = desc.joints["lf_foot_joint"].pos[0]
    assert parts[0].vertices[:, 0].max() == pytest.approx(foot_x + desc.foot_radius, abs=0.01)
    assert parts[0].rgba == pytest.approx((0.88, 0.88, 0.88, 1.0), abs=0.01)  # the file's diffuse colour
    assert len(list(mesh_cache.glob("lowerleg-*.npz"))) == 1
    _load.cache_clear()
    monkeypatch.setitem(sys.modules, "trimesh", None)  # a conversion would fail now
    again = load_visual_mesh(path)
    assert np.array_equal(again[0].vertices, parts[0].vertices) and np.array_equal(again[0].faces, parts[0].faces)
    with pytest.raises(ConfigError, match="trimesh is not installed"):
        load_visual_mesh(path, scale=(2.0, 1.0, 1.0))  # another scale: another entry, to convert


def test_damaged_cache_entry_converted_again(mesh_cache, toy_package):
    part = toy_package.parent.parent / "meshes" / "part.stl"
    first = load_visual_mesh(part, (2.0, 1.0, 1.0))
    assert first[0].vertices[:, 0].max() == pytest.approx(2.0)  # scaled along x
    (entry,) = mesh_cache.glob("part-*.npz")
    entry.write_bytes(b"not an npz")
    _load.cache_clear()
    assert np.array_equal(load_visual_mesh(part, (2.0, 1.0, 1.0))[0].vertices, first[0].vertices)
    with pytest.raises(ConfigError, match="not readable as a mesh"):
        load_visual_mesh(toy_package)  # the URDF itself is no mesh


def _hyq_model(visuals: bool) -> tuple[mujoco.MjModel, mjcf.MjRobotNames]:
    spec = mujoco.MjSpec()
    names = add_robot(spec, load_description("hyq"), visuals=visuals)
    return spec.compile(), names


def test_visual_geoms_are_visual_only():
    model, names = _hyq_model(True)
    bare, _ = _hyq_model(False)
    assert len(names.visual_geoms) == 21 and model.nmesh == 6  # 15 mesh geoms (trunk: 3 parts), 6 primitives
    for name in names.visual_geoms:
        g = model.geom(name)
        assert g.contype[0] == 0 and g.conaffinity[0] == 0 and g.group[0] == ROBOT_VISUAL_GEOM_GROUP
    collision = [g for g in range(model.ngeom) if model.geom(g).name not in names.visual_geoms]
    assert len(collision) == bare.ngeom
    assert all(model.geom_group[g] == ROBOT_COLLISION_GEOM_GROUP for g in collision)
    # the same bodies, masses and inertias as without them
    for field in ("body_mass", "body_inertia", "body_ipos", "body_iquat", "body_pos", "body_quat"):
        assert np.array_equal(getattr(model, field), getattr(bare, field)), field
    # the meshes sit on their links (MuJoCo moves a mesh to its inertial frame and the geom with it): in the
    # trunk frame, HyQ's trunk (the .dae) is 1.29 m long, centred on the trunk's origin
    trunk = model.geom("trunk_visual0_2")
    m = trunk.dataid[0]
    verts = model.mesh_vert[model.mesh_vertadr[m] : model.mesh_vertadr[m] + model.mesh_vertnum[m]]
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, trunk.quat)
    in_trunk = verts @ R.reshape(3, 3).T + trunk.pos
    assert in_trunk[:, 0].min() == pytest.approx(-0.645, abs=0.01) and in_trunk[:, 0].max() == pytest.approx(
        0.645, abs=0.01
    )


def test_unbuildable_visuals_keep_the_primitives_drawn(toy_package):
    """A visual whose mesh file is missing: the others are built, the collision shapes stay drawn (group 0)."""
    missing = _parse_urdf(toy_package)[1]["base"].visuals[3]
    desc = load_description("hyq")
    links = {**desc.links, "lf_upperleg": replace(desc.links["lf_upperleg"], visuals=(missing,))}
    spec = mujoco.MjSpec()
    names = add_robot(spec, replace(desc, links=links))
    model = spec.compile()
    assert len(names.visual_geoms) == 20
    assert model.geom(names.foot_geoms["LF"]).group[0] == 0


def test_physics_bit_identical_with_visual_meshes(monkeypatch):
    """A short run with the visual meshes gives the same metrics and log, bit for bit, as one without."""
    scn = apply_overrides(load_scenario("template"), duration_s=1.2)  # the first swing starts at 0.9 s
    with_meshes = run_scenario(scn, RunOptions(write_log=False))
    monkeypatch.setattr("quadcrawl.sim.world.add_robot", functools.partial(add_robot, visuals=False))
    bare = run_scenario(scn, RunOptions(write_log=False))
    assert without_wall_clock(with_meshes.metrics) == without_wall_clock(bare.metrics)
    for key, value in with_meshes.series.items():
        assert np.array_equal(value, bare.series[key], equal_nan=True), key
