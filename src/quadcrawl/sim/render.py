"""Offscreen rendering from a camera that follows the robot, and MP4 writing.

Headless machines render with EGL (``MUJOCO_GL=egl``), which ``quadcrawl/__init__.py`` selects when no GL
backend was chosen and no display exists (MuJoCo reads it when first imported).
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from quadcrawl.errors import QuadcrawlError

__all__ = ["FollowRenderer", "write_video"]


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

    def render(self) -> np.ndarray:
        """The current frame (H, W, 3) uint8. Shadows and reflections are off: on a CPU (software EGL) they
        cost ~3x the rest of the frame (measured: 169 ms against 52 ms at 640x480)."""
        self._r.update_scene(self.world.data, camera=self.camera)
        self._r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        self._r.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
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
