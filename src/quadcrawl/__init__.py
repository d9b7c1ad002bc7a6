"""quadcrawl: the rough-terrain crawl of Focchi et al. on HyQ, in MuJoCo, with a Pinocchio-based controller."""

import os as _os

# Headless rendering: MuJoCo picks its GL backend when it is first imported, so choose EGL here, before any
# quadcrawl module imports mujoco, when nothing else was chosen and there is no display.
if "MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY") and not _os.environ.get("WAYLAND_DISPLAY"):
    _os.environ["MUJOCO_GL"] = "egl"

from quadcrawl.errors import ConfigError, QuadcrawlError, ScenarioError, UnsupportedFeatureError

__all__ = ["ConfigError", "QuadcrawlError", "ScenarioError", "UnsupportedFeatureError", "__version__"]
__version__ = "0.1.0"
