"""Scenario files: the strictly validated schema of DESIGN.md's "Scenario TOML" section (docs/scenario.md).

A scenario says which robot runs for how long, where it starts, what success means, what the user commands,
what the robot perceives, how the controller is tuned, which terrain it crosses, which disturbances act
on it and which sensor faults it meets. The schema is written once, as schema dataclasses
(:mod:`quadcrawl.schema`): :mod:`.model` holds the top-level keys and tables, :mod:`.elements` the terrain,
disturbance and fault types (tagged by ``type``); the parser, its messages, :func:`scenario_to_dict` and
the documentation (:mod:`.docs`) derive from them. The ``controller`` table is validated by
:class:`~quadcrawl.config.ControllerParams`' own schema.

:func:`load_scenario` reads a built-in name or a TOML path (:mod:`.builtin`); :func:`parse_scenario`
validates a table already read; :func:`apply_overrides` applies the command line's ``--seed``,
``--duration``, ``--perception`` and ``--set key=value`` options and re-validates the whole scenario
(:mod:`.overrides`).

Every problem raises :class:`~quadcrawl.errors.ScenarioError` with one line that names the source, the field
path and what is wrong, e.g.::

    scenario 'foo.toml': terrain[2].diameter: range [0.12, 0.04] is upside down (must be [min, max] ...)

Units are SI throughout: metres, seconds, newtons, kilograms; angles in degrees where the key ends in
``_deg``, rates in rad/s.
"""

from __future__ import annotations

from quadcrawl.sim.scenario.builtin import builtin_scenarios, load_scenario
from quadcrawl.sim.scenario.elements import (
    DEFAULT_FRICTION,
    FAULT_SIGNALS,
    Box,
    Bricks,
    Cart,
    CourseElement,
    Disturbance,
    FreezeFault,
    NanFault,
    Pulley,
    Push,
    Ramp,
    RandomSteps,
    SensorFault,
    Stairs,
    Step,
    Stones,
    TerrainElement,
    Wrench,
    course_elements,
    element_end_x,
    element_rise,
)
from quadcrawl.sim.scenario.model import (
    PERCEPTION_MODES,
    CommandSchedule,
    Goal,
    Perception,
    Scenario,
    SensorNoise,
    Start,
    parse_scenario,
    scenario_error,
    scenario_to_dict,
)
from quadcrawl.sim.scenario.overrides import apply_overrides, shortening_sets

__all__ = [
    "DEFAULT_FRICTION",
    "Box",
    "Bricks",
    "Cart",
    "CommandSchedule",
    "CourseElement",
    "Disturbance",
    "FAULT_SIGNALS",
    "FreezeFault",
    "Goal",
    "NanFault",
    "Perception",
    "PERCEPTION_MODES",
    "Pulley",
    "Push",
    "Ramp",
    "RandomSteps",
    "Scenario",
    "SensorFault",
    "SensorNoise",
    "Start",
    "Stairs",
    "Step",
    "Stones",
    "TerrainElement",
    "Wrench",
    "apply_overrides",
    "builtin_scenarios",
    "course_elements",
    "element_end_x",
    "element_rise",
    "load_scenario",
    "parse_scenario",
    "scenario_error",
    "scenario_to_dict",
    "shortening_sets",
]
