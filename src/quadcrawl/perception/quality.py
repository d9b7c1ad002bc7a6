"""The height map's measured quality, and the use of the map it allows (perception.mode = auto).

The paper uses the map "in multiple ways, according to the quality of the 3D map": blind (IV-A), the
footholds' z from the map (eq. 14), or full vision (eqs. 14-16). It does not say how the quality is known; we
measure it with the one ground truth a walking robot has, its feet. A foot's residual is the map's height
H(x, y) under it (eq. 14's query) less the ground under the foot (its estimated position less its radius):

    r = H(x, y) - (z - foot_radius)

Two checks (ours, more than the paper):

- **Every new map against every stance foot** (:meth:`MapQuality.check_scan`): 2-4 residuals per scan, at
  once, not only at touchdowns. Their median over the last ``bias_scans`` scans is the map's *bias* (an
  offset, or the drift of its vertical registration, shows within one scan; a foot on an edge whose cell
  holds the other level is an outlier the median ignores). A stance foot does not move, so its residual
  changes from scan to scan only by the map's white noise (and, rarely, by a step of the drift): the
  *noise* is 1.4826 median |r_k - r_(k-1)| / sqrt 2 over the last ``noise_window`` differences (robust to
  the drift's steps). Offset and drift are a bias, noise a spread: they are told apart.
- **Every touchdown** (:meth:`MapQuality.add_touchdown`): the RMS of the last ``window_touchdowns``
  residuals, after the re-registration below, less the ``trim_touchdowns`` largest (a horizontal
  registration error shows here, where the terrain has edges, at more than one touchdown; a single foot
  come down on a step's nose is not the map's error).

With ``register_vertically`` the map auto uses is shifted by the measured bias (:meth:`MapQuality.registered`): a
vertical offset or drift is corrected instead of thrown away. Pure vision never is (a bad map must show that it
fails, the paper's point). A dropped cell on level ground (its neighbours known and level) is filled with its
neighbours' median in the map auto uses (``fill_dropouts``): a foothold or a clearance slice on a dropped cell
otherwise falls back to the blind rule in the middle of a flight. A map whose measured noise is above
``denoise_above_m`` is handed on as its median over (2 r + 1) x (2 r + 1) cells, r = ``denoise_radius_cells`` (white
noise down to ~0.25 of itself with r = 2, a step's edge kept), and the noise that picks the layer is then the median
map's, measured the same way at the stance feet: 1.8 cm of noise sent auto blind onto 15.7 cm stairs, where blind
fell. Each measure picks a layer through thresholds with hysteresis (:meth:`MapQuality.layer_for`; the first pick,
from ``initial_use``, without the hysteresis: that layer was no measure's); the least of them is the use. Before
``min_scans`` maps have been checked the
use is ``initial_use`` (blind), and until ``min_noise_samples`` differences have measured the noise: the map
is not trusted before the feet have seen it. Parameters:
:class:`~quadcrawl.config.PerceptionQualityParams`.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from quadcrawl.config import PerceptionQualityParams
from quadcrawl.perception.heightmap import HeightMap

__all__ = ["MAP_LAYERS", "MapQuality"]

MAP_LAYERS = ("blind", "z_only", "full")  # from the least to the most use of the map
_MAD_TO_STD = 1.4826  # a Gaussian's standard deviation per median absolute deviation


class MapQuality:
    """The map's residuals against the feet, its bias and noise, and the layer they allow.

    ``use`` is the layer now (one of :data:`MAP_LAYERS`); ``switches`` counts its changes; ``residuals`` holds
    every touchdown residual so far [m], as the map gave it (not re-registered: ``rms_all_m`` is the map's own
    error, for the metrics); ``rms_recent_m`` is over the window of re-registered touchdown residuals (None
    before the first). ``bias_m`` / ``noise_m`` [m] are the stance feet's measures (None before any);
    ``scans_checked`` counts the maps checked against the stance feet.
    """

    def __init__(self, params: PerceptionQualityParams | None = None) -> None:
        self.params = params or PerceptionQualityParams()
        self.reset()

    def reset(self) -> None:
        """No residuals; the initial layer."""
        p = self.params
        self._window: deque[float] = deque(maxlen=p.window_touchdowns)
        self._scan_residuals: deque[list[float]] = deque(maxlen=p.bias_scans)
        self._diffs: deque[float] = deque(maxlen=p.noise_window)
        self._diffs_median: deque[float] = deque(maxlen=p.noise_window)  # the same on the median map (denoising)
        self._last_feet: dict[int, tuple[float, float, float, float]] = {}  # leg -> (x, y, r, r_median), last scan
        self.residuals: list[float] = []
        self.use = p.initial_use
        self._decided = False  # whether the measures have picked a layer yet (the first pick has no hysteresis)
        self.switches = 0
        self.missed = 0  # touchdowns where the map had no height (NaN cell or off the map)
        self.scans_checked = 0
        self.bias_m: float | None = None
        self.noise_m: float | None = None
        self.noise_median_m: float | None = None  # the median map's (what denoising hands on)
        self._registered: tuple[HeightMap, float, bool, HeightMap] | None = None  # (map, shift, denoised, out)

    @property
    def rms_recent_m(self) -> float | None:
        """RMS [m] of the (re-registered) touchdown residuals in the window, less its ``trim_touchdowns``
        largest (all of them while the window holds no more than that)."""
        w = sorted(r * r for r in self._window)
        if not w:
            return None
        trim = self.params.trim_touchdowns
        if len(w) > trim:
            w = w[: len(w) - trim]
        return math.sqrt(sum(w) / len(w))

    @property
    def rms_all_m(self) -> float | None:
        """RMS [m] of every touchdown residual so far (the map as delivered)."""
        r = self.residuals
        return math.sqrt(sum(x * x for x in r) / len(r)) if r else None

    @property
    def correction_m(self) -> float:
        """The vertical shift [m] auto takes off the map (the bias; 0 without ``register_vertically``)."""
        if not self.params.register_vertically or self.bias_m is None:
            return 0.0
        return self.bias_m

    @property
    def denoising(self) -> bool:
        """Whether the map auto uses is the median of the delivered one (over ``denoise_radius_cells``): its
        measured noise is above ``denoise_above_m``."""
        d = self.params.denoise_above_m
        return d is not None and self.noise_m is not None and self.noise_m > d

    def registered(self, height_map: HeightMap) -> HeightMap:
        """The map auto uses: ``height_map`` with ``fill_dropouts`` its isolated unknown cells on level ground
        filled (:meth:`HeightMap.filled`, at ``fill_flat_m``), while :attr:`denoising` its median
        (:meth:`HeightMap.median_filtered`, over ``denoise_radius_cells``), less :attr:`correction_m`; the same
        map when none of these changes it; cached per map."""
        dz = self.correction_m
        fill, denoise = self.params.fill_dropouts, self.denoising
        if dz == 0.0 and not fill and not denoise:
            return height_map
        c = self._registered
        if c is not None and c[0] is height_map and c[1] == dz and c[2] == denoise:
            return c[3]
        out = height_map.filled(self.params.fill_flat_m) if fill else height_map
        if denoise:
            out = out.median_filtered(self.params.denoise_radius_cells)
        if dz != 0.0:
            out = out.with_heights(out.heights - dz)
        self._registered = (height_map, dz, denoise, out)
        return out

    def residual(self, height_map: HeightMap, ground_point_in_world) -> float:
        """r = H(x, y) - z [m] for a ground point (x, y, z) (a foot less its radius); NaN where the map has
        no height."""
        x, y, z = (float(v) for v in ground_point_in_world)
        return height_map.height(x, y) - z

    def check_scan(self, height_map: HeightMap, stance_ground_points: dict[int, tuple[float, float, float]]) -> None:
        """Check a new map against the stance feet (leg -> its ground point (x, y, z) in the world): the bias,
        the noise (a leg in stance at the last scan too, within half a cell of where it was) and the layer."""
        p = self.params
        res = height_map.resolution
        found: dict[int, tuple[float, float, float, float]] = {}  # leg -> (x, y, r, r_median)
        denoise, cells = p.denoise_above_m is not None, p.denoise_radius_cells
        for leg, point in stance_ground_points.items():
            r = self.residual(height_map, point)
            if not math.isfinite(r):
                continue
            x, y = float(point[0]), float(point[1])
            r_med = float(height_map.median_at(np.array([[x, y]]), cells)[0]) - float(point[2]) if denoise else math.nan
            found[leg] = (x, y, r, r_med)
            last = self._last_feet.get(leg)
            if last is not None and math.hypot(x - last[0], y - last[1]) < 0.5 * res:
                self._diffs.append(r - last[2])
                if math.isfinite(r_med) and math.isfinite(last[3]):
                    self._diffs_median.append(r_med - last[3])
        self._last_feet = found
        if len(found) < p.min_feet:
            return
        self._scan_residuals.append([v[2] for v in found.values()])
        self.scans_checked += 1
        self.bias_m = float(np.median([r for scan in self._scan_residuals for r in scan]))
        if len(self._diffs) >= p.min_noise_samples:
            self.noise_m = _MAD_TO_STD * float(np.median(np.abs(self._diffs))) / math.sqrt(2.0)
        if len(self._diffs_median) >= p.min_noise_samples:
            self.noise_median_m = _MAD_TO_STD * float(np.median(np.abs(self._diffs_median))) / math.sqrt(2.0)
        self._choose()

    def add_touchdown(self, height_map: HeightMap, ground_point_in_world) -> float:
        """Record one touchdown's residual (the map as delivered) and update the layer from the re-registered
        one; returns the residual as delivered (NaN: not counted)."""
        r = self.residual(height_map, ground_point_in_world)
        if not math.isfinite(r):
            self.missed += 1
            return r
        self.residuals.append(r)
        self._window.append(r - self.correction_m)
        self._choose()
        return r

    @staticmethod
    def layer_for(value: float, current: str, z_only_above: float, blind_above: float, hysteresis: float) -> str:
        """The layer a measure ``value`` [m] allows, starting from ``current``: down as soon as a threshold is
        passed, up only once the value is ``hysteresis`` below it."""
        rank = MAP_LAYERS.index(current)
        if value > blind_above:
            target = 0
        elif value > z_only_above:
            target = 1
        else:
            target = 2
        if target > rank:  # going up: the hysteresis band must be cleared
            up_to = 2 if value <= z_only_above - hysteresis else 1 if value <= blind_above - hysteresis else 0
            target = max(rank, min(target, up_to))
        return MAP_LAYERS[target]

    def allowed(self) -> str:
        """The layer the measures allow now, from :attr:`use` (hysteresis): the least of the noise's, the
        touchdown RMS's and (without the re-registration) the bias's; ``initial_use`` until ``min_scans``
        maps have been checked and the noise is measured."""
        p = self.params
        if self.scans_checked < p.min_scans or self.noise_m is None:
            return p.initial_use
        # the first pick is what the measures allow (from the top, no hysteresis: initial_use is no measure's)
        cur = self.use if self._decided else MAP_LAYERS[-1]
        noise = self.noise_m
        if self.denoising and self.noise_median_m is not None:  # the map auto hands on is the median one
            noise = self.noise_median_m
        layers = [
            MAP_LAYERS.index(
                self.layer_for(noise, cur, p.noise_z_only_above_m, p.noise_blind_above_m, p.noise_hysteresis_m)
            )
        ]
        if len(self._window) >= p.min_touchdowns:
            rms = self.rms_recent_m
            layers.append(MAP_LAYERS.index(self.layer_for(rms, cur, p.z_only_above_m, p.blind_above_m, p.hysteresis_m)))
        if not p.register_vertically and self.bias_m is not None:
            layers.append(
                MAP_LAYERS.index(
                    self.layer_for(abs(self.bias_m), cur, p.z_only_above_m, p.blind_above_m, p.hysteresis_m)
                )
            )
        return MAP_LAYERS[min(layers)]

    def _choose(self) -> None:
        new = self.allowed()
        p = self.params
        self._decided = self._decided or (self.scans_checked >= p.min_scans and self.noise_m is not None)
        if new != self.use:
            self.use = new
            self.switches += 1
