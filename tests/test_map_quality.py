"""The map's quality from touchdown residuals and the layer it allows (perception/quality.py), hand-worked."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadcrawl.config import PerceptionQualityParams
from quadcrawl.errors import ConfigError
from quadcrawl.perception import HeightMap
from quadcrawl.perception.quality import MapQuality

P = PerceptionQualityParams(
    window_touchdowns=4, min_touchdowns=2, z_only_above_m=0.03, blind_above_m=0.06, hysteresis_m=0.01
)


def flat(z: float = 0.0) -> HeightMap:
    return HeightMap.from_function(lambda x, y: np.full_like(x, z), np.zeros(2), 3.0, 0.04)


def test_residual_is_map_minus_touchdown_height():
    q = MapQuality(P)
    assert q.residual(flat(0.05), (0.1, 0.2, 0.01)) == pytest.approx(0.04)
    h = flat(0.0).heights.copy()
    h[:] = np.nan
    assert math.isnan(q.add_touchdown(flat().with_heights(h), (0.0, 0.0, 0.0)))
    assert q.missed == 1 and q.residuals == [] and q.rms_all_m is None
    assert math.isnan(q.add_touchdown(flat(), (9.0, 0.0, 0.0)))  # off the map


def test_rms_over_the_window_and_over_the_run():
    q = MapQuality(P)
    for z in (0.01, -0.01, 0.03, 0.0, 0.0, 0.0):  # residuals = -z on a flat map at 0
        q.add_touchdown(flat(), (0.0, 0.0, z))
    assert q.rms_all_m == pytest.approx(math.sqrt((1 + 1 + 9) * 1e-4 / 6))
    assert q.rms_recent_m == pytest.approx(math.sqrt(9e-4 / 4))  # the last four: 0.03, 0, 0, 0


def test_layers_with_hysteresis():
    q = MapQuality(P)
    assert q.use == "full"
    q.add_touchdown(flat(0.05), (0.0, 0.0, 0.0))
    assert q.use == "full"  # one residual: fewer than min_touchdowns
    q.add_touchdown(flat(0.05), (0.0, 0.0, 0.0))
    assert q.use == "z_only" and q.switches == 1  # RMS 5 cm: above 3, below 6
    for _ in range(2):
        q.add_touchdown(flat(0.08), (0.0, 0.0, 0.0))
    assert q.use == "blind" and q.switches == 2  # RMS sqrt((2*25 + 2*64) / 4) = 6.7 cm
    # good residuals again: RMS falls through 6 cm (still blind: hysteresis to 5 cm), then below 5: z_only
    seen = []
    for _ in range(4):
        q.add_touchdown(flat(0.045), (0.0, 0.0, 0.0))
        seen.append((round(q.rms_recent_m, 4), q.use))
    assert seen[0] == (round(math.sqrt((2 * 0.0064 + 0.045**2 + 0.0025) / 4), 4), "blind")
    assert seen[-1] == (0.045, "z_only")
    for _ in range(4):
        q.add_touchdown(flat(0.025), (0.0, 0.0, 0.0))
    assert q.use == "z_only"  # 2.5 cm: below 3 but not below 3 - 1 cm
    for _ in range(4):
        q.add_touchdown(flat(0.005), (0.0, 0.0, 0.0))
    assert q.use == "full"
    assert q.switches == 4
    q.reset()
    assert (q.use, q.switches, q.residuals) == ("full", 0, [])


def test_layer_for_jumps_straight_down_and_climbs_one_band_at_a_time():
    assert MapQuality.layer_for(0.2, "full", P) == "blind"
    assert MapQuality.layer_for(0.001, "blind", P) == "full"  # clear of both bands: straight up
    assert MapQuality.layer_for(0.045, "blind", P) == "z_only"
    assert MapQuality.layer_for(0.055, "blind", P) == "blind"


def test_params_are_checked():
    with pytest.raises(ConfigError, match="blind_above_m"):
        PerceptionQualityParams(z_only_above_m=0.05, blind_above_m=0.04)
    with pytest.raises(ConfigError, match="hysteresis_m"):
        PerceptionQualityParams(hysteresis_m=0.05)
    with pytest.raises(ConfigError, match="initial_use"):
        PerceptionQualityParams(initial_use="sometimes")
