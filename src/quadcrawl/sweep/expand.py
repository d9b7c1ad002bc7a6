"""A sweep's runs: seeds x the grid of the list axes, each run's draws from its seed, every scenario checked.

Each run's scenario is the base one (the named scenario, or the generator's table for the run's seed) with
the run's seed, the ``[set]`` overrides, its grid values and its draws applied through the ``--set`` language
(:func:`quadcrawl.sim.scenario.apply_overrides`), so a varied key means what it means on the command line. A
draw comes from a generator seeded by (run seed, key): the same seed gives the same draw in every grid cell
(paired comparisons across the grid) and adding a varied key leaves the others' draws as they were.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import itertools
import json
import math
import sys
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from quadcrawl.errors import QuadcrawlError
from quadcrawl.sweep.spec import Draw, SweepError, SweepSpec

__all__ = ["Run", "cell_values", "draw_value", "expand", "toml_value"]


@dataclass(frozen=True)
class Run:
    """One run of a sweep: plain data, so it travels to any worker (a process, a Ray node)."""

    index: int  # position in the sweep, seeds outermost
    seed: int
    cell: int  # index of its grid cell (the list axes' product, in file order)
    values: dict[str, Any]  # varied key -> this run's value (grid values and draws)
    key: str  # content hash of the resolved scenario: what resuming matches
    scenario: dict[str, Any]  # the resolved scenario table (parse_scenario accepts it)
    source: str

    @property
    def sets(self) -> list[str]:
        """The run's varied values as ``--set`` items."""
        return [f"{k}={toml_value(v)}" for k, v in self.values.items()]


def toml_value(value: Any) -> str:
    """``value`` (as ``tomllib`` returns it) written back as a TOML value, for ``--set key=value``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        return repr(value) if math.isfinite(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"{value!r} has no TOML form")


def draw_value(draw: Draw, seed: int, key: str) -> Any:
    """The value of ``draw`` for the run of ``seed`` and the varied ``key``: reproducible, independent per key."""
    rng = np.random.default_rng([seed, zlib.crc32(key.encode())])
    if draw.kind == "uniform":
        return float(rng.uniform(*draw.args))
    if draw.kind == "integers":
        return int(rng.integers(draw.args[0], draw.args[1], endpoint=True))
    return draw.args[int(rng.integers(len(draw.args)))]


def _load_generator(spec: SweepSpec) -> Callable[[int], dict]:
    target, _, func = spec.generator.rpartition(":")
    where = f"sweep {spec.source!r}: generator {spec.generator!r}"
    if target.endswith(".py"):
        path = (spec.base_dir / target).resolve()
        if not path.is_file():
            raise SweepError(f"{where}: file not found ({path})")
        mod_name = f"_quadcrawl_sweep_generator_{zlib.crc32(str(path).encode()):08x}"
        module_spec = importlib.util.spec_from_file_location(mod_name, path)
        module = importlib.util.module_from_spec(module_spec)
        sys.modules[mod_name] = module
        try:
            module_spec.loader.exec_module(module)
        except Exception as exc:  # the user's file: report it, no traceback
            raise SweepError(f"{where}: importing {path.name} failed: {type(exc).__name__}: {exc}") from None
    else:
        try:
            module = importlib.import_module(target)
        except ImportError as exc:
            raise SweepError(f"{where}: cannot import {target!r}: {exc}") from None
    fn = getattr(module, func, None)
    if not callable(fn):
        raise SweepError(f"{where}: {target} has no function {func!r}")
    return fn


def _base_table(spec: SweepSpec) -> tuple[Callable[[int], Any], str]:
    """A function seed -> the base Scenario of that seed, and the scenario's source name."""
    from quadcrawl.sim.scenario import load_scenario, parse_scenario

    if spec.generator is not None:
        make = _load_generator(spec)

        def generated(seed: int):
            try:
                table = make(seed)
            except Exception as exc:  # the user's generator
                raise SweepError(
                    f"sweep {spec.source!r}: generator {spec.generator!r} failed for seed {seed}: "
                    f"{type(exc).__name__}: {exc}"
                ) from None
            if not isinstance(table, dict):
                raise SweepError(
                    f"sweep {spec.source!r}: generator {spec.generator!r} returned {type(table).__name__}, "
                    "not a scenario table"
                )
            return parse_scenario(table, f"{spec.generator}({seed})")

        return generated, spec.generator
    name = spec.scenario
    path = spec.base_dir / name
    looks_like_path = name.endswith(".toml") or "/" in name or "\\" in name
    ref = str(path) if looks_like_path or path.is_file() else name
    try:
        base = load_scenario(ref)
    except QuadcrawlError as exc:
        raise SweepError(f"sweep {spec.source!r}: scenario: {exc}") from None
    return (lambda _seed: base), ref


def _scenario_key(table: dict[str, Any]) -> str:
    text = json.dumps(table, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def expand(spec: SweepSpec) -> list[Run]:
    """Every run of ``spec`` (seeds outermost, then the grid cells), each scenario validated. Raises
    :class:`SweepError` naming the first run whose scenario is invalid, and the key at fault."""
    from quadcrawl.sim.scenario import apply_overrides, scenario_to_dict

    base_of, source = _base_table(spec)
    fixed = [f"{k}={toml_value(v)}" for k, v in spec.sets.items()]
    cells = cell_values(spec)
    runs: list[Run] = []
    for seed in spec.seeds:
        base = base_of(seed)
        draws = {key: draw_value(d, seed, key) for key, d in spec.draws.items()}
        for cell, grid_values in enumerate(cells):
            values = {**grid_values, **draws}
            sets = fixed + [f"{k}={toml_value(v)}" for k, v in values.items()]
            try:
                scenario = apply_overrides(base, seed=seed, sets=sets)
            except QuadcrawlError as exc:
                shown = ", ".join(f"{k}={toml_value(v)}" for k, v in values.items())
                raise SweepError(
                    f"sweep {spec.source!r}: run {len(runs)} (seed {seed}{', ' + shown if shown else ''}): {exc}"
                ) from None
            table = scenario_to_dict(scenario)
            runs.append(Run(len(runs), seed, cell, values, _scenario_key(table), table, scenario.source))
    return runs


def cell_values(spec: SweepSpec) -> list[dict[str, Any]]:
    """The grid cells in order: list-axis key -> value."""
    cells = list(itertools.product(*spec.grid.values())) if spec.grid else [()]
    return [dict(zip(spec.grid, c, strict=True)) for c in cells]
