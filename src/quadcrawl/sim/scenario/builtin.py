"""Loading scenarios: the built-in ones shipped in ``quadcrawl/scenarios/`` by name, others by path."""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from quadcrawl.errors import ScenarioError
from quadcrawl.sim.scenario.model import Scenario, parse_scenario

__all__ = ["builtin_scenarios", "load_scenario"]

_SCENARIO_PACKAGE = "quadcrawl"
_SCENARIO_FOLDER = "scenarios"


def _builtin_files() -> dict[str, Any]:
    folder = resources.files(_SCENARIO_PACKAGE).joinpath(_SCENARIO_FOLDER)
    found = {}
    for entry in folder.iterdir():
        if entry.name.endswith(".toml") and entry.is_file():
            found[entry.name[: -len(".toml")]] = entry
    return dict(sorted(found.items()))


def _parse_toml(text: str, source: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"scenario {source!r}: malformed TOML: {exc}") from None


def builtin_scenarios() -> dict[str, str]:
    """Return the built-in scenarios: name -> one-line description (its ``description`` key)."""
    out = {}
    for name, entry in _builtin_files().items():
        data = _parse_toml(entry.read_text(encoding="utf-8"), name)
        description = data.get("description", "")
        out[name] = description.strip().splitlines()[0] if isinstance(description, str) and description else ""
    return out


def load_scenario(name_or_path: str) -> Scenario:
    """Load a built-in scenario by name, or a scenario TOML file by path. Raises ``ScenarioError``."""
    looks_like_path = name_or_path.endswith(".toml") or "/" in name_or_path or "\\" in name_or_path
    path = Path(name_or_path)
    if looks_like_path or path.is_file():
        if not path.is_file():
            what = "is not a file" if path.exists() else "file not found"
            raise ScenarioError(f"scenario {name_or_path!r}: {what}")
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ScenarioError(f"scenario {name_or_path!r}: cannot read the file: {exc}") from None
        return parse_scenario(_parse_toml(text, name_or_path), name_or_path)
    builtins = _builtin_files()
    if name_or_path not in builtins:
        raise ScenarioError(
            f"scenario {name_or_path!r}: no built-in scenario of that name and no such file "
            f"(built-in: {', '.join(builtins) or 'none'})"
        )
    text = builtins[name_or_path].read_text(encoding="utf-8")
    return parse_scenario(_parse_toml(text, name_or_path), name_or_path)
