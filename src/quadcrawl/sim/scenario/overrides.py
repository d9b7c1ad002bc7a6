"""The ``--set key=value`` language of the command line, and the other run overrides of a scenario.

A key is a dotted path into the scenario table (``command.vx``, ``controller.step_reflex.threshold_n``), with
array elements by index (``terrain.0.friction`` or ``terrain[0].friction``); the value is a TOML value, a
bare word that is none being taken as a string. Missing tables on the way are created, so a nested
controller key can be set on a scenario whose ``controller`` table does not have that group; an old flat
controller key is set in its nested place (:func:`quadcrawl.config.canonical_key`). The result is
validated as a whole, as a file would be.
"""

from __future__ import annotations

import tomllib
from collections.abc import Sequence
from typing import Any

from quadcrawl.config import canonical_key
from quadcrawl.errors import ScenarioError
from quadcrawl.sim.scenario.model import Scenario, parse_scenario, scenario_to_dict

__all__ = ["apply_overrides", "shortening_sets"]


def _parse_value(text: str) -> Any:
    """Parse ``text`` as a TOML value; a bare word that is no TOML value is taken as a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text.strip()


def _split_key(key: str) -> list[str | int]:
    """Split ``a.b[2].c`` or ``a.b.2.c`` into ``["a", "b", 2, "c"]``."""
    parts: list[str | int] = []
    for piece in key.replace("[", ".").replace("]", "").split("."):
        if piece == "":
            raise ValueError("empty key part")
        parts.append(int(piece) if piece.isdigit() else piece)
    return parts


def _set_path(data: dict[str, Any], parts: list[str | int], value: Any) -> None:
    node: Any = data
    for depth, part in enumerate(parts[:-1]):
        shown = ".".join(str(p) for p in parts[: depth + 1])
        if isinstance(part, int):
            if not isinstance(node, list) or not 0 <= part < len(node):
                size = len(node) if isinstance(node, list) else 0
                raise ValueError(f"{shown}: no element {part} (there are {size})")
            node = node[part]
        else:
            if not isinstance(node, dict):
                raise ValueError(f"{shown}: the parent is not a table")
            if part not in node:
                node[part] = {}
            node = node[part]
            if not isinstance(node, dict | list):
                raise ValueError(f"{shown}: is a value, not a table")
    last = parts[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or not 0 <= last < len(node):
            raise ValueError(f"no element {last} to set")
        node[last] = value
    else:
        if not isinstance(node, dict):
            raise ValueError("the parent is not a table")
        node[last] = value


def apply_overrides(
    scenario: Scenario,
    *,
    seed: int | None = None,
    duration_s: float | None = None,
    perception_mode: str | None = None,
    sets: Sequence[str] = (),
) -> Scenario:
    """Return ``scenario`` with the command line's overrides applied, re-validated as a whole.

    ``seed``, ``duration_s`` [s] and ``perception_mode`` replace those fields; each ``sets`` item is
    ``key=value`` with a dotted key (``command.vx=0.2``, ``controller.kp_joint=300``,
    ``terrain.0.friction=0.5`` or ``terrain[0].friction=0.5``) and a TOML value
    (bare words are strings). Raises ``ScenarioError``.
    """
    data = scenario_to_dict(scenario)
    if seed is not None:
        data["seed"] = seed
    if duration_s is not None:
        data["duration_s"] = duration_s
    if perception_mode is not None:
        data["perception"]["mode"] = perception_mode
    for item in sets:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ScenarioError(f"scenario {scenario.source!r}: --set {item!r}: must be key=value")
        try:
            parts = _split_key(key)
            value = _parse_value(text)
            if len(parts) == 2 and parts[0] == "controller" and isinstance(parts[1], str):
                parts = ["controller", *canonical_key(parts[1:], value)]  # an old flat key's nested place
            _set_path(data, parts, value)
        except ValueError as exc:
            raise ScenarioError(f"scenario {scenario.source!r}: --set {item!r}: {exc}") from None
    return parse_scenario(data, scenario.source)


def shortening_sets(scenario: Scenario, duration_s: float) -> list[str]:
    """The ``--set`` items that cut ``scenario`` to ``duration_s`` [s]: the duration, and each cart's loads
    that would land after the new end left out (a scenario refuses loads after its end)."""
    sets = [f"duration_s={duration_s:g}"]
    for i, item in enumerate(scenario.disturbance):
        loads = tuple(getattr(item, "loads", ()))
        kept = [(t, kg) for t, kg in loads if t <= duration_s]
        if len(kept) != len(loads):
            sets.append(f"disturbance.{i}.loads=[" + ", ".join(f"[{t:g}, {kg:g}]" for t, kg in kept) + "]")
    return sets
