"""The terrain estimator of the crawl (Section VI): a plane through the stance feet, refitted at every body-motion
start (right after a touchdown and its load phase), by the vertical fit (VI-A), the affine fit (VI-B) or the
vertical fit with the rough-terrain correction (VI-C, :mod:`quadcrawl.estimation.terrain_smart`)."""

from __future__ import annotations

import numpy as np

from quadcrawl.config import TerrainParams
from quadcrawl.estimation.terrain_plane import PlaneFit, affine_fit, vertical_fit
from quadcrawl.estimation.terrain_smart import SmartTerrainEstimator

__all__ = ["TerrainEstimator"]


class TerrainEstimator:
    """The terrain plane, with its history: ``plane`` (the last fit), ``history`` [(t [s], PlaneFit)]."""

    def __init__(self, params: TerrainParams) -> None:
        self.params = params
        self._smart = SmartTerrainEstimator(params.smart) if params.estimator == "smart" else None
        self._fit = affine_fit if params.estimator == "affine" else vertical_fit
        self.plane: PlaneFit = vertical_fit(np.zeros((0, 3)))
        self.history: list[tuple[float, PlaneFit]] = []

    def reset(self, feet_pos_in_world: np.ndarray) -> PlaneFit:
        """Start from the plane through the feet (4, 3) [m] standing at the start; forget the history."""
        self.plane = self._fit(feet_pos_in_world)
        if self._smart is not None:
            self._smart.reset(self.plane.normal)
        self.history = []
        return self.plane

    def update(self, t: float, feet_pos_in_world: np.ndarray) -> PlaneFit:
        """The plane through the stance feet (n, 3) [m] at time t [s] (the last normal is the fallback when the
        feet do not determine a plane)."""
        if self._smart is not None:
            self.plane = self._smart.update(feet_pos_in_world)  # Section VI-C: corrected when e_LS is large
        else:
            self.plane = self._fit(feet_pos_in_world, fallback_normal=self.plane.normal)
        self.history.append((t, self.plane))
        return self.plane
