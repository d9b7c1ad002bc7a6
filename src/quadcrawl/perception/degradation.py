"""The height map's degradation: what separates a perception system's map from the terrain it measured.

The paper's map "degrades after a few steps, due to sensing inaccuracies, slippage and unexpected
disturbances" (Section IV-B, the accuracy of a height map is "in the order of centimeters"). The model has the
contract's six parts (DESIGN.md, Scenario TOML, ``perception``), each seeded:

- ``noise_std_m``: white Gaussian noise on every cell, drawn afresh at every scan;
- ``drift_m_per_step``: a vertical registration error, a random walk that moves by +- that much (random sign)
  at every touchdown: after n touchdowns its standard deviation is drift * sqrt(n);
- ``xy_drift_m_per_step``: the same for the horizontal registration, a step of that length in a uniformly
  random direction at every touchdown (the map's cells are placed that far from where they were measured);
- ``offset_m``: a constant vertical error;
- ``dropout``: the fraction of cells lost at each scan (NaN), independently per cell and scan;
- ``latency_s``: the planner sees the map of that long ago (:class:`MapDelay`, a buffer of scans).

The true map in, the degraded map out: :meth:`MapDegradation.apply`. The drift state advances with
:meth:`MapDegradation.on_touchdown`, called by whoever knows the touchdowns.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from quadcrawl.perception.heightmap import HeightMap

__all__ = ["DegradationParams", "MapDegradation", "MapDelay"]


@dataclass(frozen=True)
class DegradationParams:
    """The degradation's parameters (the scenario's ``perception`` keys of the same names)."""

    noise_std_m: float = 0.0
    drift_m_per_step: float = 0.0
    xy_drift_m_per_step: float = 0.0
    offset_m: float = 0.0
    dropout: float = 0.0
    latency_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("noise_std_m", "drift_m_per_step", "xy_drift_m_per_step", "latency_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"DegradationParams.{name}: {value!r} must be a finite number >= 0")
        if not math.isfinite(self.offset_m):
            raise ValueError(f"DegradationParams.offset_m: {self.offset_m!r} must be finite")
        if not (0.0 <= self.dropout < 1.0):
            raise ValueError(f"DegradationParams.dropout: {self.dropout!r} must be in [0, 1)")

    @property
    def is_perfect(self) -> bool:
        """Whether the map comes out as measured (and on time)."""
        return not any(
            (
                self.noise_std_m,
                self.drift_m_per_step,
                self.xy_drift_m_per_step,
                self.offset_m,
                self.dropout,
                self.latency_s,
            )
        )


class MapDegradation:
    """Degrades true maps, with the registration drift as its state. ``seed``: an int or a
    ``numpy.random.SeedSequence`` (the scenario's); the noise/dropout stream and the drift stream are separate,
    so the drift's path does not depend on how many scans were taken between touchdowns."""

    def __init__(self, params: DegradationParams, seed: int | np.random.SeedSequence = 0) -> None:
        self.params = params
        self._seed = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        self.reset()

    def reset(self) -> None:
        """Back to no drift, the random streams at their start."""
        scan_seed, drift_seed = self._seed.spawn(2)
        self._rng_scan = np.random.default_rng(scan_seed)
        self._rng_drift = np.random.default_rng(drift_seed)
        self.drift_z_m = 0.0  # [m] accumulated vertical registration error
        self.drift_xy_m = np.zeros(2)  # [m] accumulated horizontal registration error, world (x, y)
        self.touchdowns = 0

    @property
    def vertical_error_m(self) -> float:
        """The map's vertical error now, offset and drift [m] (before the white noise)."""
        return self.params.offset_m + self.drift_z_m

    def on_touchdown(self, count: int = 1) -> None:
        """Advance the registration drift by ``count`` touchdowns."""
        p = self.params
        for _ in range(int(count)):
            self.touchdowns += 1
            if p.drift_m_per_step > 0.0:
                self.drift_z_m += p.drift_m_per_step * (1.0 if self._rng_drift.random() < 0.5 else -1.0)
            if p.xy_drift_m_per_step > 0.0:
                angle = self._rng_drift.uniform(0.0, 2.0 * math.pi)
                self.drift_xy_m = self.drift_xy_m + p.xy_drift_m_per_step * np.array([math.cos(angle), math.sin(angle)])

    def apply(self, true_map: HeightMap) -> HeightMap:
        """The degraded version of ``true_map`` (same grid shape and scan time; the origin moved by the
        horizontal drift). Cells already NaN stay NaN."""
        p = self.params
        h = true_map.heights
        if p.noise_std_m > 0.0:
            h = h + self._rng_scan.normal(0.0, p.noise_std_m, h.shape)
        dz = self.vertical_error_m
        if dz != 0.0:
            h = h + dz
        if p.dropout > 0.0:
            h = np.where(self._rng_scan.random(h.shape) < p.dropout, np.nan, h)
        return HeightMap(true_map.resolution, true_map.origin + self.drift_xy_m, h, true_map.t)


class MapDelay:
    """The latency: scans go in as they are taken (:meth:`push`), and :meth:`latest` gives the newest one
    taken at least ``latency_s`` before now (None until there is one)."""

    def __init__(self, latency_s: float) -> None:
        self.latency_s = float(latency_s)
        self._queue: deque[HeightMap] = deque()
        self._delivered: HeightMap | None = None

    def reset(self) -> None:
        """Forget every scan."""
        self._queue.clear()
        self._delivered = None

    def push(self, scan: HeightMap) -> None:
        """A new scan (its ``t`` is when it was taken; scans in time order)."""
        self._queue.append(scan)

    def latest(self, t: float) -> HeightMap | None:
        """The map the planner sees at time ``t`` [s]."""
        q = self._queue
        limit = t - self.latency_s + 1e-9  # a nanosecond's slack: the clock is a sum of 1 ms steps
        while q and q[0].t <= limit:
            self._delivered = q.popleft()
        return self._delivered
