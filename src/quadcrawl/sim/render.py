"""Watching a run: offscreen rendering from a camera that follows the robot and MP4 writing (a video
recorder observing the closed loop), and MuJoCo's interactive viewer paced at real time (another observer).

Headless machines render with EGL (``MUJOCO_GL=egl``), which ``quadcrawl/__init__.py`` selects when no GL
backend was chosen and no display exists (MuJoCo reads it when first imported).
"""

from __future__ import annotations

import time
from pathlib import Path

import mujoco
import numpy as np

from quadcrawl.errors import QuadcrawlError
from quadcrawl.sim.loop import ClosedLoop, Observer
from quadcrawl.sim.render_forces import ForceScale, draw_forces, force_scale
from quadcrawl.sim.render_perception import draw_height_map

__all__ = ["VIDEO_FPS", "FollowRenderer", "PassiveViewer", "VideoRecorder", "write_video"]

VIDEO_FPS = 30  # [frames per simulated second]
VIEWER_FPS = 60.0  # [Hz] how often the interactive viewer is redrawn (wall clock)


class FollowRenderer:
    """Renders ``world`` from its ``follow`` camera (tracks the robot's CoM) into RGB frames (H, W, 3)."""

    def __init__(self, world, width: int = 640, height: int = 480) -> None:
        try:
            self._r = mujoco.Renderer(world.model, height=height, width=width)
        except Exception as exc:  # GL context creation fails in many different ways
            raise QuadcrawlError(
                f"cannot render video: no OpenGL context ({exc}); on a headless machine set MUJOCO_GL=egl"
                " or MUJOCO_GL=osmesa"
            ) from exc
        self.world = world
        self.camera = world.model.camera("follow").id
        self._force_scale: ForceScale | None = None  # the robot's arrow scales, from the first loop drawn

    def render(self, loop: ClosedLoop | None = None) -> np.ndarray:
        """The current frame (H, W, 3) uint8; with the closed ``loop``, the forces drawn in (GRFs, estimated
        external force, ZMP: :mod:`quadcrawl.sim.render_forces`). Shadows and reflections are off: on a CPU
        (software EGL) they cost ~3x the rest of the frame (measured: 169 ms against 52 ms at 640x480)."""
        self._r.update_scene(self.world.data, camera=self.camera)
        draw_height_map(self._r.scene, self.world)  # what the planner sees (render_perception.py)
        self._r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        self._r.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        if loop is not None:
            if self._force_scale is None:
                self._force_scale = force_scale(loop.controller.robot)
            draw_forces(self._r.scene, loop, self._force_scale)
        return self._r.render().copy()

    def close(self) -> None:
        """Free the GL context."""
        self._r.close()


def write_video(path: Path, frames: list[np.ndarray], fps: int) -> None:
    """Write RGB frames to an H.264 MP4 at ``fps`` frames per second (ffmpeg from imageio-ffmpeg)."""
    import imageio.v2 as imageio

    if not frames:
        raise QuadcrawlError(f"no frames to write to {path}")
    with imageio.get_writer(path, fps=fps, codec="libx264", quality=7, macro_block_size=8) as w:
        for f in frames:
            w.append_data(f)


class VideoRecorder(Observer):
    """Renders a frame (H, W, 3) of the follow camera every ``speed`` / ``fps`` simulated seconds into
    ``frames``; :meth:`write` makes the MP4 at ``fps``, so it plays ``speed`` times faster than real time (and
    rendering, most of a video run's cost, takes 1 / ``speed`` of the time). The GL context is created at the
    run's start and freed at its end."""

    def __init__(self, width: int = 640, height: int = 480, fps: int = VIDEO_FPS, speed: float = 1.0) -> None:
        if not speed > 0.0:
            raise ValueError(f"video speed must be > 0, got {speed!r}")
        self.size = (width, height)
        self.fps = fps
        self.speed = float(speed)
        self.frames: list[np.ndarray] = []
        self._renderer: FollowRenderer | None = None
        self._next_t = 0.0

    def on_start(self, loop: ClosedLoop) -> None:
        self._renderer = FollowRenderer(loop.world, *self.size)
        self.frames = []
        self._next_t = 0.0

    def on_tick(self, loop: ClosedLoop) -> None:
        if loop.world.time >= self._next_t:
            self.frames.append(self._renderer.render(loop))
            self._next_t += self.speed / self.fps
        return None

    def on_end(self, loop: ClosedLoop) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def write(self, path: Path) -> None:
        """Write the frames recorded to an MP4 at ``path``."""
        write_video(path, self.frames, self.fps)


class PassiveViewer(Observer):
    """MuJoCo's interactive viewer on the world, redrawn at ``VIEWER_FPS`` and paced so that simulated time
    runs at real time (or slower, where the machine cannot keep up). Closing the window stops the run."""

    def __init__(self) -> None:
        self._viewer = None

    def on_start(self, loop: ClosedLoop) -> None:
        import mujoco.viewer

        self._viewer = mujoco.viewer.launch_passive(loop.world.model, loop.world.data)
        self._sim0, self._wall0 = loop.world.time, time.perf_counter()
        self._next_sync = self._wall0

    def on_tick(self, loop: ClosedLoop) -> str | None:
        viewer = self._viewer
        ahead = (loop.world.time - self._sim0) - (time.perf_counter() - self._wall0)  # [s] sim ahead of wall
        if ahead > 1e-3:  # sleep in steps of a millisecond or more (shorter sleeps overshoot)
            time.sleep(ahead)
        now = time.perf_counter()
        if now >= self._next_sync:
            if not viewer.is_running():
                return "viewer closed"
            if loop.world.perception is not None:  # the map the planner sees, as in the video
                with viewer.lock():
                    viewer.user_scn.ngeom = 0
                    draw_height_map(viewer.user_scn, loop.world)
            viewer.sync()
            self._next_sync = now + 1.0 / VIEWER_FPS
        return None

    def on_end(self, loop: ClosedLoop) -> None:
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
