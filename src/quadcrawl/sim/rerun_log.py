"""A run recorded for the Rerun viewer (``quadcrawl run SCENARIO --rerun FILE.rrd``; rerun-sdk, the ``rerun``
extra): an observer of the closed loop that writes, on the simulation's clock (the timeline ``sim_time``,
seconds of simulated time), what a user scrubs through to see why a step went where it went.

Entities (all positions in the world frame [m]; arrows at :func:`~quadcrawl.sim.render_forces.force_scale`):

- ``world/terrain/*`` (static, once): the ground plane and the fixed terrain's boxes and spheres;
  ``world/bodies/*``: the movable ones (stones, bricks, carts, pulleys) at their current poses;
- ``world/robot/trunk``: the trunk's true pose (Transform3D) and a box of its collision size;
  ``world/robot/links/BODY``: every robot body's pose with its visual shapes (HyQ's meshes, static, in the
  body frame): the robot as the video shows it;
- ``world/robot/feet``: the true foot centres (points, labelled, black on the ground in the planner's
  contact set, white in the air); ``world/robot/feet_ref``: the planner's foot references;
- ``world/grf/measured`` and ``world/grf/planned``: the true contact forces and the GRF QP's (arrows);
- ``world/com/actual`` (the true CoM) and ``world/com/target`` (the planner's CoM reference);
  ``world/zmp`` (the centre of pressure of the true GRFs) and ``world/external_force`` (the disturbance
  observer's estimate at the CoM, where the controller has one), as the video draws them;
- ``world/support_polygon``: the polygon of the planner's stance feet (a closed line strip);
- ``world/swing/LEG``: the swinging leg's planned swing trajectory (a line strip from lift-off to the
  target, sampled from the planner's trajectory itself; cleared when the leg lands);
- ``world/height_map``: the height map the controller was delivered (points at its cells, coloured by their
  error against the terrain as the video's tiles are), logged at the map's rate (each new map);
- ``events``: a text log of phase changes (lift-off, touchdown), reschedulings, reflexes (step, slip,
  height, restep), sensor faults, the safe stop, a fall and the goal; ``plots/reflexes/NAME``,
  ``plots/touchdowns``, ``plots/reschedules``: the same counters as scalars; ``plots/grf_z/LEG/{measured,planned}``
  [N] and ``plots/com_error_m``.

The robot is logged at ``rate_hz`` (default 50 Hz, on trunk ticks); events are checked on every trunk tick
(250 Hz) and stamped with the tick's time. The observer reads the world's truth and what the controller
exposes (its plan, trunk output, state, planner): the controller imports nothing of this.
"""

from __future__ import annotations

import logging
import os
import shutil
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

from quadcrawl.errors import QuadcrawlError
from quadcrawl.planning.crawl import CrawlPlanner
from quadcrawl.planning.state_machine import Phase
from quadcrawl.robot.description import LEGS
from quadcrawl.robot.mjcf import ROBOT_VISUAL_GEOM_GROUP
from quadcrawl.sim.bridge import quat_wxyz_to_xyzw
from quadcrawl.sim.loop import ClosedLoop, Observer
from quadcrawl.sim.render_forces import centre_of_pressure, force_scale
from quadcrawl.sim.render_perception import error_colours

__all__ = ["DEFAULT_RATE_HZ", "TIMELINE", "RerunRecorder", "default_blueprint", "require_rerun", "save_screenshot"]

log = logging.getLogger(__name__)

TIMELINE = "sim_time"  # the recording's timeline: simulated time [s]
DEFAULT_RATE_HZ = 50.0  # [Hz] how often the robot is logged (simulated time)
SWING_SAMPLES = 24  # points along a planned swing trajectory
_GROUND_MARGIN_M = 1.5  # [m] an infinite ground plane is drawn this far beyond the terrain and the start
_MEASURED_RGB = (0.1, 0.8, 0.2)  # GRF arrows: the video's green (render_forces.py)
_PLANNED_RGB = (0.15, 0.35, 0.95)
_SWING_RGB = (0.95, 0.55, 0.1)
_POLYGON_RGB = (0.95, 0.85, 0.1)
_STANCE_RGB, _AIR_RGB = (0.05, 0.05, 0.05), (0.95, 0.95, 0.95)
_EYE_OFFSET_M = np.array([-1.2, -3.6, 1.6])  # [m] the 3D view's eye from the robot's start
_EYE_TARGET_M = np.array([1.2, 0.0, -0.4])  # [m] what it looks at: the course ahead of the start
_POLYGON_ORDER = (0, 1, 3, 2)  # LF, RF, RH, LH: around the trunk
_INSTALL_HINT = "pip install 'quadcrawl[rerun]' (or pip install rerun-sdk)"


def require_rerun():
    """The ``rerun`` module; QuadcrawlError (exit status 2 on the CLI) when rerun-sdk is not installed."""
    try:
        import rerun
    except ImportError as exc:
        raise QuadcrawlError(f"--rerun: rerun-sdk is not installed; {_INSTALL_HINT}") from exc
    return rerun


def default_blueprint(rr, start_pos: np.ndarray | None = None):
    """The viewer's layout the recording opens with: the 3D world (its eye behind and right of the robot's
    start ``start_pos`` (3,) [m], looking along the course) beside the vertical GRFs, the
    reflex counters and the event log, on the ``sim_time`` timeline; the side panels collapsed."""
    rrb = rr.blueprint
    eye = None
    if start_pos is not None:
        start = np.asarray(start_pos, dtype=float)
        eye = rrb.EyeControls3D(
            position=(start + _EYE_OFFSET_M).tolist(),
            look_target=(start + _EYE_TARGET_M).tolist(),
            eye_up=[0.0, 0.0, 1.0],
        )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="world", eye_controls=eye),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="plots/grf_z", name="vertical GRFs [N] (measured, planned)"),
                rrb.TimeSeriesView(
                    origin="plots", contents=["plots/reflexes/**", "plots/reschedules"], name="reflexes"
                ),
                rrb.TextLogView(origin="events", name="events"),
                row_shares=[3, 2, 2],
            ),
            column_shares=[3, 2],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline=TIMELINE, state="collapsed"),
    )


def _rr_quat(rr, q_xyzw) -> object:
    return rr.Quaternion(xyzw=[float(v) for v in q_xyzw])


class RerunRecorder(Observer):
    """Writes the run to the Rerun recording ``path`` (.rrd); see the module docstring for the entities.

    The robot is sampled every 1 / ``rate_hz`` simulated seconds (on trunk ticks) into arrays sent as
    columns at the run's end (``rr.send_columns``: a few calls instead of dozens per sample); the events, the
    support polygon, the swing paths and the height map are logged as they happen. ``application_id`` names
    the recording in the viewer; ``samples`` counts the robot's samples.
    """

    def __init__(self, path: Path, rate_hz: float = DEFAULT_RATE_HZ, application_id: str = "quadcrawl") -> None:
        if not rate_hz > 0:
            raise QuadcrawlError(f"rerun: rate_hz {rate_hz!r} must be > 0")
        self.rr = require_rerun()
        self.path = Path(path)
        self.rate_hz = float(rate_hz)
        self.application_id = application_id
        self.rec = None
        self.samples = 0

    # -- start: the static scene ------------------------------------------------------------------------------
    def on_start(self, loop: ClosedLoop) -> None:
        rr, world = self.rr, loop.world
        self.rec = rec = rr.RecordingStream(self.application_id)
        rec.save(self.path, default_blueprint=default_blueprint(rr, world.start_pos))
        rec.set_log_time_enabled(False)  # one timeline: simulated time
        rec.send_recording_name(f"{world.scenario.name} (seed {world.scenario.seed})")
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self.samples = 0
        self._scale = force_scale(loop.controller.robot)  # arrows as long for the robot as HyQ's for HyQ
        self._next_t = world.time
        self._map = None
        self._transitions = 0
        self._counts: dict[str, int] = {}
        self._faults = 0
        self._stopped = False
        self._swinging: set[int] = set()
        self._swing_obj, self._swing_duration = None, None
        keys = ("t", "trunk_pos", "trunk_quat", "body_pos", "body_quat", "feet", "stance", "feet_ref", "com", "com_ref")
        self._rows: dict[str, list] = {k: [] for k in (*keys, "grf", "grf_ref")}
        self._zmp: list[tuple] = []  # per sample: () or (ZMP (3,),)
        self._external: list[tuple] = []  # per sample: () or ((CoM (3,), arrow (3,)),)
        model = world.model
        robot_root = model.body_rootid[world.trunk_body]
        moving = [b for b in range(1, model.nbody) if model.body_weldid[b] != 0]
        self._bodies = np.array(moving, dtype=int)  # every moving body: robot links, stones, carts, ...
        self._body_paths = [
            f"world/robot/links/{model.body(b).name}"
            if model.body_rootid[b] == robot_root
            else f"world/bodies/{model.body(b).name or f'body{b}'}"
            for b in moving
        ]
        world_geoms = [g for g in range(model.ngeom) if model.body_weldid[model.geom_bodyid[g]] == 0]
        self._extent = _scene_extent(model, world.data, world.start_pos)
        self._log_geoms("world/terrain", model, world_geoms, static=True, data=world.data)
        for b, path in zip(moving, self._body_paths, strict=True):
            drawn = [
                g
                for g in range(model.ngeom)
                if model.geom_bodyid[g] == b
                and (model.body_rootid[b] != robot_root or model.geom_group[g] == ROBOT_VISUAL_GEOM_GROUP)
            ]
            self._log_geoms(path, model, drawn, static=True)
        self._log_static_styles(world)

    def _log_static_styles(self, world) -> None:
        """The parts of the sampled entities that do not change: the trunk's box, radii, colours, labels."""
        rr, rec, model = self.rr, self.rec, world.model
        for name in world.names.trunk_geoms:
            g = model.geom(name)
            if g.type[0] == mujoco.mjtGeom.mjGEOM_BOX:
                box = rr.Boxes3D(
                    half_sizes=[g.size.tolist()],
                    centers=[g.pos.tolist()],
                    quaternions=[_rr_quat(rr, quat_wxyz_to_xyzw(g.quat))],
                    colors=[(0.6, 0.6, 0.65)],
                    fill_mode="majorwireframe",
                )
                rec.log("world/robot/trunk", box, static=True)
                break
        rec.log("world/robot/feet", rr.Points3D.from_fields(radii=0.025, labels=list(LEGS)), static=True)
        rec.log("world/robot/feet_ref", rr.Points3D.from_fields(radii=0.012, colors=[_SWING_RGB]), static=True)
        rec.log("world/com/actual", rr.Points3D.from_fields(radii=0.03, colors=[(0.9, 0.1, 0.1)]), static=True)
        rec.log("world/com/target", rr.Points3D.from_fields(radii=0.03, colors=[(0.1, 0.9, 0.9)]), static=True)
        rec.log("world/zmp", rr.Points3D.from_fields(radii=0.03, colors=[(0.6, 0.1, 0.8)]), static=True)
        rec.log("world/external_force", rr.Arrows3D.from_fields(radii=0.012, colors=[(0.9, 0.1, 0.1)]), static=True)
        for path, rgb in (("world/grf/measured", _MEASURED_RGB), ("world/grf/planned", _PLANNED_RGB)):
            rec.log(path, rr.Arrows3D.from_fields(radii=0.008, colors=[rgb]), static=True)

    def _log_geoms(
        self, path: str, model: mujoco.MjModel, geoms: list[int], static: bool, data: mujoco.MjData | None = None
    ) -> None:
        """Log ``geoms`` under ``path``: meshes one by one, the primitives batched by type; in their body's
        frame (model.geom_pos/quat: static shapes, or bodies welded to the world), or with ``data`` at their
        current world poses. Invisible geoms (alpha 0) are left out."""
        rr = self.rr
        by_type: dict[int, list[int]] = {}
        for g in geoms:
            if model.geom_rgba[g, 3] > 0:
                by_type.setdefault(int(model.geom_type[g]), []).append(g)
        for gtype, ids in by_type.items():
            if data is not None:
                pos = data.geom_xpos[ids].copy()
                quat = np.array([_mat_to_wxyz(data.geom_xmat[g]) for g in ids])
            else:
                pos, quat = model.geom_pos[ids].copy(), model.geom_quat[ids].copy()
            colours = model.geom_rgba[ids]
            if gtype == mujoco.mjtGeom.mjGEOM_MESH:
                for g, p, q, c in zip(ids, pos, quat, colours, strict=True):
                    m = model.geom_dataid[g]
                    v0, f0 = model.mesh_vertadr[m], model.mesh_faceadr[m]
                    verts = model.mesh_vert[v0 : v0 + model.mesh_vertnum[m]] @ _wxyz_to_matrix(q).T + p
                    faces = model.mesh_face[f0 : f0 + model.mesh_facenum[m]]
                    mesh = rr.Mesh3D(vertex_positions=verts, triangle_indices=faces, albedo_factor=c)
                    self.rec.log(f"{path}/{model.geom(g).name}", mesh, static=static)
                continue
            shape = self._primitives(gtype, pos, quat, model.geom_size[ids])
            if shape is not None:
                name, archetype, fields = shape
                quats = [_rr_quat(rr, quat_wxyz_to_xyzw(q)) for q in quat]
                batch = archetype(**fields, quaternions=quats, colors=colours, fill_mode="solid")
                self.rec.log(f"{path}/{name}", batch, static=static)

    def _primitives(self, gtype: int, pos: np.ndarray, quat: np.ndarray, size: np.ndarray) -> tuple | None:
        """(entity name, Rerun archetype, its fields but rotation, colour and fill) of MuJoCo primitives of one
        type at pos (n, 3), quat (n, 4) (w, x, y, z), size (n, 3); None for a type not drawn (height fields)."""
        rr, G = self.rr, mujoco.mjtGeom
        if gtype == G.mjGEOM_BOX:
            return "boxes", rr.Boxes3D, {"half_sizes": size, "centers": pos}
        if gtype == G.mjGEOM_PLANE:  # an infinite plane (size 0) is drawn over the scene's extent
            lo, hi = self._extent
            finite = size[:, :2] > 0
            half = np.where(finite, size[:, :2], 0.5 * (hi - lo) + _GROUND_MARGIN_M)
            centres = np.column_stack([np.where(finite, pos[:, :2], 0.5 * (lo + hi)), pos[:, 2]])
            return "planes", rr.Boxes3D, {"half_sizes": np.column_stack([half, np.zeros(len(pos))]), "centers": centres}
        if gtype in (G.mjGEOM_SPHERE, G.mjGEOM_ELLIPSOID):
            half = size if gtype == G.mjGEOM_ELLIPSOID else np.repeat(size[:, :1], 3, axis=1)
            return "spheres", rr.Ellipsoids3D, {"half_sizes": half, "centers": pos}
        if gtype == G.mjGEOM_CYLINDER:
            return "cylinders", rr.Cylinders3D, {"lengths": 2 * size[:, 1], "radii": size[:, 0], "centers": pos}
        if (
            gtype == G.mjGEOM_CAPSULE
        ):  # Rerun's capsule starts at its translation and runs along +z; MuJoCo's is centred
            axes = np.array([_wxyz_to_matrix(q)[:, 2] for q in quat])
            start = pos - axes * size[:, 1:2]
            return "capsules", rr.Capsules3D, {"lengths": 2 * size[:, 1], "radii": size[:, 0], "translations": start}
        return None

    # -- every tick ---------------------------------------------------------------------------------------
    def on_tick(self, loop: ClosedLoop) -> None:
        if not loop.trunk or loop.controller.state is None:
            return None
        world, ctrl = loop.world, loop.controller
        self.rec.set_time(TIMELINE, duration=world.time)
        self._log_events(loop)
        if world.time + 1e-9 >= self._next_t:
            self._sample(world, ctrl)
            self._log_polygon(world, ctrl)
            self._log_swing(ctrl)
            self._next_t += 1.0 / self.rate_hz
        ps = world.perception
        if ps is not None and ps.delivered is not None and ps.delivered is not self._map:
            self._map = ps.delivered
            self._log_height_map(ps)
        return None

    def _sample(self, world, ctrl) -> None:
        """One row of the sampled entities (sent as columns at the end)."""
        rows, data, plan = self._rows, world.data, ctrl.plan
        rows["t"].append(world.time)
        rows["trunk_pos"].append(world.base_pos_in_world())
        rows["trunk_quat"].append(world.base_quat_xyzw())
        rows["body_pos"].append(data.xpos[self._bodies])
        rows["body_quat"].append(data.xquat[self._bodies])
        rows["feet"].append(world.feet_pos_in_world())
        rows["stance"].append(np.asarray(plan.stance, dtype=bool))
        rows["feet_ref"].append(np.array(plan.feet_pos))
        rows["com"].append(world.com_in_world())
        rows["com_ref"].append(np.array(plan.trunk.com_pos))
        rows["grf"].append(world.foot_forces_in_world())
        rows["grf_ref"].append(np.array(ctrl.trunk_out.grf))
        zmp = centre_of_pressure(rows["feet"][-1], rows["grf"][-1])
        self._zmp.append(() if zmp is None else (zmp,))
        w_ext = ctrl.state.external_wrench  # the disturbance observer's estimate (None: no observer)
        scale = self._scale
        shown = w_ext is not None and float(np.linalg.norm(w_ext[:3])) >= scale.min_force_n
        self._external.append(((rows["com"][-1], np.asarray(w_ext[:3]) * scale.external_m_per_n),) if shown else ())
        self.samples += 1

    def _log_polygon(self, world, ctrl) -> None:
        """The support polygon of the planner's stance feet at their true positions."""
        stance = ctrl.plan.stance
        legs = [i for i in _POLYGON_ORDER if stance[i]]
        if len(legs) < 2:
            self.rec.log("world/support_polygon", self.rr.Clear(recursive=False))
            return
        feet = world.feet_pos_in_world()[legs + legs[:1]]
        self.rec.log("world/support_polygon", self.rr.LineStrips3D([feet], radii=0.006, colors=[_POLYGON_RGB]))

    def _log_swing(self, ctrl) -> None:
        """The swinging leg's planned trajectory, sampled from the planner's own (the crawl planner's)."""
        rr, rec = self.rr, self.rec
        planner = ctrl.planner
        leg = None
        if isinstance(planner, CrawlPlanner) and planner.phase is Phase.SWING and planner.swing is not None:
            leg = planner.sm.swing_leg
        for other in self._swinging - ({leg} if leg is not None else set()):
            rec.log(f"world/swing/{LEGS[other]}", rr.Clear(recursive=False))
        self._swinging = {leg} if leg is not None else set()
        if leg is None:
            return
        swing = planner.swing
        if swing is self._swing_obj and self._swing_duration == swing.duration:
            return  # the same trajectory as logged last (a rescheduling changes its duration)
        self._swing_obj, self._swing_duration = swing, swing.duration
        ts = np.linspace(0.0, swing.duration, SWING_SAMPLES)
        path = np.array([swing.reference(float(t))[0] for t in ts])
        rec.log(f"world/swing/{LEGS[leg]}", rr.LineStrips3D([path], radii=0.005, colors=[_SWING_RGB]))

    def _log_height_map(self, ps) -> None:
        hm = ps.delivered
        xs, ys = hm.cell_centres()
        X, Y = np.meshgrid(xs, ys)
        known = np.isfinite(hm.heights)
        x, y, z = X[known], Y[known], hm.heights[known]
        truth = ps.true_map
        err = z - truth.heights_at(np.column_stack([x, y])) if truth is not None else np.full(z.shape, np.nan)
        self.rec.log(
            "world/height_map",
            self.rr.Points3D(np.column_stack([x, y, z]), radii=0.35 * hm.resolution, colors=error_colours(err)[:, :3]),
        )

    def _log_events(self, loop: ClosedLoop) -> None:
        """Text events and counters since the last trunk tick, stamped with this tick's time."""
        rr, rec, ctrl = self.rr, self.rec, loop.controller
        planner = ctrl.planner
        if isinstance(planner, CrawlPlanner):
            new = planner.transitions[self._transitions :]
            self._transitions = len(planner.transitions)
            for tr in new:
                if tr.to is Phase.SWING:
                    rec.log("events", rr.TextLog(f"lift-off {LEGS[tr.leg]}", level="DEBUG"))
                elif tr.to is Phase.LOAD:
                    rec.log("events", rr.TextLog(f"touchdown {LEGS[tr.leg]}", level="DEBUG"))
        status = planner.status
        counts = {"touchdowns": status.touchdowns, "reschedules": status.reschedules}
        counts.update({f"reflexes/{k}": v for k, v in status.reflexes.items()})
        for key, value in counts.items():
            before = self._counts.get(key)
            if value == before:
                continue
            self._counts[key] = value
            rec.log(f"plots/{key}", rr.Scalars([float(value)]))
            if before is None or key == "touchdowns":  # the first value; touchdowns come with their leg above
                continue
            if key.startswith("reflexes/"):
                rec.log("events", rr.TextLog(f"{key.split('/', 1)[1]} reflex (#{value})", level="WARN"))
            else:
                rec.log("events", rr.TextLog(f"{key} {value}", level="INFO"))
        faults = ctrl.sensor_check.events
        for e in faults[self._faults :]:
            rec.log("events", rr.TextLog(f"sensor fault: {e.signal} ({e.reason})", level="WARN"))
        self._faults = len(faults)
        if ctrl.safe_stop is not None and not self._stopped:
            self._stopped = True
            stop = ctrl.safe_stop
            rec.log("events", rr.TextLog(f"safe stop: {stop.signal} ({stop.reason})", level="ERROR"))

    def on_end(self, loop: ClosedLoop) -> None:
        if self.rec is None:
            return
        if loop.stop_reason is not None:
            self.rec.set_time(TIMELINE, duration=loop.world.time)
            level = "ERROR" if loop.stop_reason.startswith("fell") else "INFO"
            self.rec.log("events", self.rr.TextLog(f"run stopped: {loop.stop_reason}", level=level))
        if self.samples:
            self._send_samples()
        self.rec.flush()
        self.rec.disconnect()
        self.rec = None
        log.info("rerun recording %s: %d samples of the robot", self.path, self.samples)

    def _send_samples(self) -> None:
        """The sampled rows as columns, one ``send_columns`` per entity."""
        rr, rec = self.rr, self.rec
        rows = {k: np.asarray(v) for k, v in self._rows.items()}
        n = len(rows["t"])
        times = [rr.TimeColumn(TIMELINE, duration=rows["t"])]

        def send(path: str, columns) -> None:
            rec.send_columns(path, indexes=times, columns=columns)

        quat_xyzw = rows["body_quat"][..., [1, 2, 3, 0]]  # MuJoCo's (w, x, y, z)
        for k, path in enumerate(self._body_paths):
            send(path, rr.Transform3D.columns(translation=rows["body_pos"][:, k], quaternion=quat_xyzw[:, k]))
        send("world/robot/trunk", rr.Transform3D.columns(translation=rows["trunk_pos"], quaternion=rows["trunk_quat"]))
        four = [4] * n
        colours = np.where(rows["stance"][..., None], _STANCE_RGB, _AIR_RGB).reshape(-1, 3)
        send(
            "world/robot/feet",
            rr.Points3D.columns(positions=rows["feet"].reshape(-1, 3), colors=colours).partition(four),
        )
        send("world/robot/feet_ref", rr.Points3D.columns(positions=rows["feet_ref"].reshape(-1, 3)).partition(four))
        send("world/com/actual", rr.Points3D.columns(positions=rows["com"]))
        send("world/com/target", rr.Points3D.columns(positions=rows["com_ref"]))
        zmp = [p for row in self._zmp for p in row]
        send(
            "world/zmp",
            rr.Points3D.columns(positions=np.reshape(zmp, (-1, 3))).partition([len(r) for r in self._zmp]),
        )
        ext = [a for row in self._external for a in row]
        send(
            "world/external_force",
            rr.Arrows3D.columns(
                origins=np.reshape([a[0] for a in ext], (-1, 3)), vectors=np.reshape([a[1] for a in ext], (-1, 3))
            ).partition([len(r) for r in self._external]),
        )
        for path, key in (("world/grf/measured", "grf"), ("world/grf/planned", "grf_ref")):
            f = rows[key]
            shown = np.linalg.norm(f, axis=2, keepdims=True) >= self._scale.min_force_n  # small: no arrow
            vectors = np.where(shown, f * self._scale.grf_m_per_n, 0.0)
            send(
                path,
                rr.Arrows3D.columns(origins=rows["feet"].reshape(-1, 3), vectors=vectors.reshape(-1, 3)).partition(
                    four
                ),
            )
        for leg, name in enumerate(LEGS):
            send(f"plots/grf_z/{name}/measured", rr.Scalars.columns(scalars=rows["grf"][:, leg, 2]))
            send(f"plots/grf_z/{name}/planned", rr.Scalars.columns(scalars=rows["grf_ref"][:, leg, 2]))
        send("plots/com_error_m", rr.Scalars.columns(scalars=np.linalg.norm(rows["com_ref"] - rows["com"], axis=1)))


def save_screenshot(
    rrd: Path, png: Path, time_s: float, size: tuple[int, int] = (1600, 900), settle_s: float = 8.0, port: int = 9877
) -> None:
    """A screenshot ``png`` of the Rerun viewer showing the recording ``rrd`` at simulated time ``time_s`` [s]
    (its default blueprint), from a headless viewer (``rerun --headless``: needs a Vulkan adapter, a GPU's or
    Mesa's lavapipe software one; the viewer binary is rerun-sdk's). ``settle_s`` [s]: the wait for the
    recording to load. Raises QuadcrawlError when no viewer runs here."""
    rr = require_rerun()
    exe = shutil.which("rerun") or str(Path(sys.executable).parent / "rerun")
    if not Path(exe).is_file():
        raise QuadcrawlError("screenshot: the rerun viewer executable was not found (it comes with rerun-sdk)")
    os.environ.setdefault("WGPU_BACKEND", "vulkan")
    try:
        viewer = rr.Viewer.spawn(
            headless=True,
            port=port,
            hide_welcome_screen=True,
            executable_path=exe,
            extra_args=["--window-size", f"{size[0]}x{size[1]}"],
        )
    except Exception as exc:  # no graphics adapter, no free port, ...: the viewer reports it in many ways
        raise QuadcrawlError(f"screenshot: the headless rerun viewer did not start ({exc})") from exc
    try:
        viewer.open(str(Path(rrd).resolve()))
        time.sleep(settle_s)  # the chunks load after `open` answers
        viewer.set_time(TIMELINE, duration=time_s, play_state="paused")
        time.sleep(1.0)
        viewer.save_screenshot(str(Path(png).resolve()))
    except Exception as exc:  # a viewer without a graphics adapter dies: its client raises on the next call
        raise QuadcrawlError(f"screenshot: the headless rerun viewer failed ({exc})") from exc
    finally:
        try:
            viewer.quit()
        except Exception:  # already gone
            log.debug("the headless viewer had already quit")


def _scene_extent(model: mujoco.MjModel, data: mujoco.MjData, start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) lower and upper corners (2,) [m] of every geom but planes, and of the robot's start."""
    lo, hi = start[:2].copy(), start[:2].copy()
    for g in range(model.ngeom):
        if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE:
            r = model.geom_rbound[g]
            lo = np.minimum(lo, data.geom_xpos[g, :2] - r)
            hi = np.maximum(hi, data.geom_xpos[g, :2] + r)
    return lo, hi


def _wxyz_to_matrix(q: np.ndarray) -> np.ndarray:
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(q, dtype=float))
    return R.reshape(3, 3)


def _mat_to_wxyz(xmat: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(xmat, dtype=float).reshape(9))
    return q
