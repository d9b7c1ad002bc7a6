"""The height map's measured quality, and the use of the map it allows (perception.mode = auto).

The paper uses the map "in multiple ways, according to the quality of the 3D map": blind (IV-A), the
footholds' z from the map (eq. 14), or full vision (eqs. 14-16). It does not say how the quality is known; we
measure it with the one ground truth a walking robot has, its feet. At every touchdown the haptic touchdown
height (the foot's estimated position when the contact was detected, less the foot's radius: the ground under
the foot) is compared with the map's height H(x, y) there (eq. 14's query):

    r_k = H(x_k, y_k) - (z_k - foot_radius)

and the quality is the RMS of the last N residuals. A map with an offset or a drift shows it at once; white
noise shows as its standard deviation; a horizontal registration error shows where the terrain has slopes
and edges. Thresholds with hysteresis turn the RMS into a layer (:class:`MapQuality`); its parameters are
:class:`~quadcrawl.config.PerceptionQualityParams`.
"""

from __future__ import annotations

import math
from collections import deque

from quadcrawl.config import PerceptionQualityParams
from quadcrawl.perception.heightmap import HeightMap

__all__ = ["MAP_LAYERS", "MapQuality"]

MAP_LAYERS = ("blind", "z_only", "full")  # from the least to the most use of the map


class MapQuality:
    """Touchdown residuals of the map, their RMS, and the layer they allow.

    ``use`` is the layer now (one of :data:`MAP_LAYERS`); ``switches`` counts its changes; ``residuals`` holds
    every residual so far [m] (``rms_all_m`` over them, for the metrics); ``rms_recent_m`` is over the window
    (None before the first residual).
    """

    def __init__(self, params: PerceptionQualityParams | None = None) -> None:
        self.params = params or PerceptionQualityParams()
        self.reset()

    def reset(self) -> None:
        """No residuals; the initial layer."""
        p = self.params
        self._window: deque[float] = deque(maxlen=p.window_touchdowns)
        self.residuals: list[float] = []
        self.use = p.initial_use
        self.switches = 0
        self.missed = 0  # touchdowns where the map had no height (NaN cell or off the map)

    @property
    def rms_recent_m(self) -> float | None:
        """RMS [m] of the residuals in the window."""
        w = self._window
        return math.sqrt(sum(r * r for r in w) / len(w)) if w else None

    @property
    def rms_all_m(self) -> float | None:
        """RMS [m] of every residual so far."""
        r = self.residuals
        return math.sqrt(sum(x * x for x in r) / len(r)) if r else None

    def residual(self, height_map: HeightMap, ground_point_in_world) -> float:
        """r = H(x, y) - z [m] for a touchdown whose ground point (the foot less its radius) is (x, y, z);
        NaN where the map has no height."""
        x, y, z = (float(v) for v in ground_point_in_world)
        return height_map.height(x, y) - z

    def add_touchdown(self, height_map: HeightMap, ground_point_in_world) -> float:
        """Record one touchdown's residual and update the layer; returns the residual (NaN: not counted)."""
        r = self.residual(height_map, ground_point_in_world)
        if not math.isfinite(r):
            self.missed += 1
            return r
        self._window.append(r)
        self.residuals.append(r)
        if len(self._window) >= self.params.min_touchdowns:
            self._choose(self.rms_recent_m)
        return r

    @staticmethod
    def layer_for(rms: float, current: str, params: PerceptionQualityParams) -> str:
        """The layer an RMS [m] allows, starting from ``current``: down as soon as a threshold is passed, up
        only once the RMS is ``hysteresis_m`` below it."""
        p = params
        h = p.hysteresis_m
        rank = MAP_LAYERS.index(current)
        if rms > p.blind_above_m:
            target = 0
        elif rms > p.z_only_above_m:
            target = 1
        else:
            target = 2
        if target > rank:  # going up: the hysteresis band must be cleared
            up_to = 2 if rms <= p.z_only_above_m - h else 1 if rms <= p.blind_above_m - h else 0
            target = max(rank, min(target, up_to))
        return MAP_LAYERS[target]

    def _choose(self, rms: float) -> None:
        new = self.layer_for(rms, self.use, self.params)
        if new != self.use:
            self.use = new
            self.switches += 1
