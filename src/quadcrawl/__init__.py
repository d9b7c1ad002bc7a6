"""quadcrawl: the rough-terrain crawl of Focchi et al. on HyQ, in MuJoCo, with a Pinocchio-based controller.

The Python API (each name is imported on first use, so ``import quadcrawl`` stays cheap)::

    from quadcrawl import Command, ControllerParams, build_controller       # the controller, for any robot I/O
    from quadcrawl import load_scenario, apply_overrides, run_scenario       # scenarios in the simulator
    from quadcrawl import World, ClosedLoop, Observer                        # the simulator's loop

See the README's "Python API" section for an example.
"""

import importlib as _importlib
import os as _os

# Headless rendering: MuJoCo picks its GL backend when it is first imported, so choose EGL here, before any
# quadcrawl module imports mujoco, when nothing else was chosen and there is no display.
if "MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY") and not _os.environ.get("WAYLAND_DISPLAY"):
    _os.environ["MUJOCO_GL"] = "egl"

from quadcrawl.errors import ConfigError, QuadcrawlError, ScenarioError, UnsupportedFeatureError

_LAZY = {
    "Command": "quadcrawl.interface",
    "JointReadings": "quadcrawl.interface",
    "PlannerOutput": "quadcrawl.interface",
    "PlannerStatus": "quadcrawl.interface",
    "RobotState": "quadcrawl.interface",
    "Sensors": "quadcrawl.interface",
    "ControllerParams": "quadcrawl.config",
    "Controller": "quadcrawl.controller",
    "build_controller": "quadcrawl.controller",
    "ClosedLoop": "quadcrawl.sim.loop",
    "Observer": "quadcrawl.sim.loop",
    "scenario_commands": "quadcrawl.sim.loop",
    "RunOptions": "quadcrawl.sim.runner",
    "RunResult": "quadcrawl.sim.runner",
    "run_scenario": "quadcrawl.sim.runner",
    "Scenario": "quadcrawl.sim.scenario",
    "apply_overrides": "quadcrawl.sim.scenario",
    "load_scenario": "quadcrawl.sim.scenario",
    "parse_scenario": "quadcrawl.sim.scenario",
    "World": "quadcrawl.sim.world",
}

__all__ = ["ConfigError", "QuadcrawlError", "ScenarioError", "UnsupportedFeatureError", "__version__", *_LAZY]
__version__ = "0.1.0"


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'quadcrawl' has no attribute {name!r}")
    value = getattr(_importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
