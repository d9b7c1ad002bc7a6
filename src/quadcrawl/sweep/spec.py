"""The sweep file (``sweeps/*.toml``): what to run, on which seeds, with which variations; parsed and checked.

A sweep names one scenario (a built-in name or a scenario file relative to the sweep file) or a course
generator (a Python function ``seed -> scenario table``), a set of seeds, fixed overrides (``[set]``) and the
keys to vary (``[vary]``), both in the ``--set`` syntax of :mod:`quadcrawl.sim.scenario.overrides`::

    scenario = "flat"
    seeds = { first = 0, count = 4 }       # or a list: seeds = [0, 1, 7]
    [set]
    duration_s = 12.0
    [vary]
    "command.vx" = [0.06, 0.10]             # a list: a grid axis
    "start.yaw_deg" = { uniform = [-3.0, 3.0] }   # a draw per run, from the run's seed
    "terrain.2.count" = { integers = [40, 79] }   # both ends included
    "perception.mode" = { choice = ["blind", "vision"] }

Every problem raises :class:`SweepError` with one line naming the sweep file and the key.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from quadcrawl.errors import QuadcrawlError

__all__ = ["DRAW_KINDS", "Draw", "SweepError", "SweepSpec", "load_spec", "parse_spec"]

DRAW_KINDS = ("uniform", "integers", "choice")
_TOP_KEYS = ("name", "description", "scenario", "generator", "seeds", "set", "vary")


class SweepError(QuadcrawlError):
    """A sweep file is malformed, names something that does not exist, or asks for an impossible run."""


@dataclass(frozen=True)
class Draw:
    """A random draw per run: ``uniform`` over [a, b), ``integers`` in [a, b] (both ends), ``choice`` of the
    listed values (equally likely)."""

    kind: str
    args: tuple[Any, ...]


@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep file. ``scenario`` or ``generator`` (exactly one) says where each run's scenario comes
    from; ``grid`` holds the list axes (key -> values), ``draws`` the random draws (key -> Draw), in file order."""

    source: str
    base_dir: Path
    name: str
    description: str = ""
    scenario: str | None = None
    generator: str | None = None
    seeds: tuple[int, ...] = ()
    sets: dict[str, Any] = field(default_factory=dict)
    grid: dict[str, tuple[Any, ...]] = field(default_factory=dict)
    draws: dict[str, Draw] = field(default_factory=dict)

    @property
    def varied(self) -> tuple[str, ...]:
        """Every varied key: the grid's axes, then the draws."""
        return (*self.grid, *self.draws)


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: Any) -> bool:
    return (_is_int(value) or isinstance(value, float)) and math.isfinite(value)


def _seeds(value: Any, fail) -> tuple[int, ...]:
    if isinstance(value, dict):
        unknown = sorted(set(value) - {"first", "count"})
        if unknown:
            raise fail("seeds", f"unknown key {unknown[0]!r} (a seeds table has first and count)")
        for key in ("first", "count"):
            if key not in value:
                raise fail(f"seeds.{key}", "is missing (seeds = { first = 0, count = 10 } or a list of seeds)")
            if not _is_int(value[key]):
                raise fail(f"seeds.{key}", f"{value[key]!r} must be an integer")
        if value["first"] < 0:
            raise fail("seeds.first", f"{value['first']} must be >= 0")
        if value["count"] < 1:
            raise fail("seeds.count", f"{value['count']} must be >= 1")
        return tuple(range(value["first"], value["first"] + value["count"]))
    if isinstance(value, list):
        if not value:
            raise fail("seeds", "the list is empty")
        for i, s in enumerate(value):
            if not _is_int(s) or s < 0:
                raise fail(f"seeds[{i}]", f"{s!r} must be an integer >= 0")
        if len(set(value)) != len(value):
            raise fail("seeds", "a seed is listed twice")
        return tuple(value)
    raise fail("seeds", f"{value!r} must be a table {{ first = N, count = M }} or a list of seeds")


def _draw(key: str, table: dict, fail) -> Draw:
    where = f"vary.{key!r}"
    kinds = [k for k in table if k in DRAW_KINDS]
    unknown = sorted(set(table) - set(DRAW_KINDS))
    if unknown:
        raise fail(where, f"unknown draw {unknown[0]!r} (one of {', '.join(DRAW_KINDS)}, or a list for a grid axis)")
    if len(kinds) != 1:
        raise fail(where, f"give one draw ({', '.join(DRAW_KINDS)}), not {len(kinds)}")
    kind = kinds[0]
    args = table[kind]
    if not isinstance(args, list) or not args:
        raise fail(f"{where}.{kind}", f"{args!r} must be a non-empty list")
    if kind == "choice":
        return Draw(kind, tuple(args))
    if len(args) != 2:
        raise fail(f"{where}.{kind}", f"{args!r} must be [low, high]")
    low, high = args
    if kind == "uniform":
        if not (_is_number(low) and _is_number(high)):
            raise fail(f"{where}.uniform", f"{args!r} must be two finite numbers")
        if low > high:
            raise fail(f"{where}.uniform", f"[{low}, {high}] is upside down (must be [low, high])")
        return Draw(kind, (float(low), float(high)))
    if not (_is_int(low) and _is_int(high)):
        raise fail(f"{where}.integers", f"{args!r} must be two integers")
    if low > high:
        raise fail(f"{where}.integers", f"[{low}, {high}] is upside down (must be [low, high])")
    return Draw(kind, (low, high))


def _check_key(key: Any, where: str, fail) -> str:
    if not isinstance(key, str) or not key.strip():
        raise fail(where, f"{key!r} is not a scenario key")
    if key.strip() == "seed":
        raise fail(f"{where}.seed", "the seed of each run comes from the sweep's seeds, not from a key")
    return key.strip()


def parse_spec(data: dict[str, Any], source: str, base_dir: Path | str = ".") -> SweepSpec:
    """Validate a sweep table (as read by ``tomllib``) from ``source`` (files it names are relative to
    ``base_dir``). Checks the form only; :func:`quadcrawl.sweep.expand.expand` checks every run's scenario."""

    def fail(key: str, message: str) -> SweepError:
        return SweepError(f"sweep {source!r}: {key}: {message}")

    unknown = sorted(set(data) - set(_TOP_KEYS))
    if unknown:
        raise fail(unknown[0], f"unknown key (known: {', '.join(_TOP_KEYS)})")
    has_scenario, has_generator = "scenario" in data, "generator" in data
    if has_scenario == has_generator:
        raise fail("scenario", "give a scenario (a built-in name or a file) or a generator ('file.py:function'), one")
    for key in ("scenario", "generator", "name", "description"):
        if key in data and (not isinstance(data[key], str) or (key != "description" and not data[key].strip())):
            raise fail(key, f"{data[key]!r} must be a non-empty string")
    if has_generator and ":" not in data["generator"]:
        raise fail("generator", f"{data['generator']!r} must be 'file.py:function' or 'module:function'")
    if "seeds" not in data:
        raise fail("seeds", "is missing (seeds = { first = 0, count = 10 } or a list of seeds)")
    seeds = _seeds(data["seeds"], fail)

    sets = data.get("set", {})
    if not isinstance(sets, dict):
        raise fail("set", f"{sets!r} must be a table of scenario keys (--set syntax) and values")
    fixed = {_check_key(k, "set", fail): v for k, v in sets.items()}

    vary = data.get("vary", {})
    if not isinstance(vary, dict):
        raise fail("vary", f"{vary!r} must be a table of scenario keys (--set syntax)")
    grid: dict[str, tuple[Any, ...]] = {}
    draws: dict[str, Draw] = {}
    for raw_key, value in vary.items():
        key = _check_key(raw_key, "vary", fail)
        if key in fixed:
            raise fail(f"vary.{key!r}", "is also in [set]; give it in one of them")
        if isinstance(value, list):
            if not value:
                raise fail(f"vary.{key!r}", "the grid axis is empty")
            for i, v in enumerate(value):
                if v in value[:i]:
                    raise fail(f"vary.{key!r}", f"{v!r} is listed twice")
            grid[key] = tuple(value)
        elif isinstance(value, dict):
            draws[key] = _draw(key, value, fail)
        else:
            raise fail(f"vary.{key!r}", f"{value!r} must be a list (a grid axis) or a draw {{ uniform = [a, b] }}")

    name = data.get("name") or Path(source).stem
    return SweepSpec(
        source=source,
        base_dir=Path(base_dir),
        name=name,
        description=data.get("description", ""),
        scenario=data.get("scenario"),
        generator=data.get("generator"),
        seeds=seeds,
        sets=fixed,
        grid=grid,
        draws=draws,
    )


def load_spec(path: str | Path) -> SweepSpec:
    """Read and validate the sweep file ``path``. Raises :class:`SweepError`."""
    path = Path(path)
    if not path.is_file():
        raise SweepError(f"sweep {str(path)!r}: {'is not a file' if path.exists() else 'file not found'}")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise SweepError(f"sweep {str(path)!r}: cannot read the file: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise SweepError(f"sweep {str(path)!r}: malformed TOML: {exc}") from None
    return parse_spec(data, str(path), path.parent)
