"""The map's quality against the feet and the layer it allows (perception/quality.py), on synthetic inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadcrawl.config import PerceptionQualityParams
from quadcrawl.errors import ConfigError
from quadcrawl.perception import HeightMap
from quadcrawl.perception.quality import MapQuality

P = PerceptionQualityParams(
    window_touchdowns=4,
    min_touchdowns=2,
    z_only_above_m=0.03,
    blind_above_m=0.06,
    hysteresis_m=0.01,
    min_scans=3,
    min_noise_samples=8,
    trim_touchdowns=0,
)
FEET = {0: (0.4, 0.2, 0.0), 1: (0.4, -0.2, 0.0), 2: (-0.4, 0.2, 0.0), 3: (-0.4, -0.2, 0.0)}  # ground at z = 0


def flat(z: float = 0.0) -> HeightMap:
    return HeightMap.from_function(lambda x, y: np.full_like(x, z), np.zeros(2), 3.0, 0.04)


def noisy(z: float, std: float, rng: np.random.Generator) -> HeightMap:
    m = flat(z)
    return m.with_heights(m.heights + rng.normal(0.0, std, m.heights.shape))


def checked(params: PerceptionQualityParams = P, z: float = 0.0, scans: int = 6) -> MapQuality:
    q = MapQuality(params)
    for _ in range(scans):
        q.check_scan(flat(z), FEET)
    return q


def test_residual_is_map_minus_touchdown_height():
    q = MapQuality(P)
    assert q.residual(flat(0.05), (0.1, 0.2, 0.01)) == pytest.approx(0.04)
    h = flat(0.0).heights.copy()
    h[:] = np.nan
    assert math.isnan(q.add_touchdown(flat().with_heights(h), (0.0, 0.0, 0.0)))
    assert q.missed == 1 and q.residuals == [] and q.rms_all_m is None
    assert math.isnan(q.add_touchdown(flat(), (9.0, 0.0, 0.0)))  # off the map


def test_blind_until_the_map_was_checked_against_the_feet():
    q = MapQuality(P)
    assert q.use == "blind"
    for k in range(2):
        q.check_scan(flat(), FEET)
        assert q.use == "blind", k
    q.check_scan(flat(), {0: FEET[0]})  # one foot: fewer than min_feet, not a check (one difference)
    assert q.use == "blind" and q.scans_checked == 2
    q.check_scan(flat(), FEET)  # three maps checked, but 6 differences: the noise not measured yet
    assert q.use == "blind" and q.scans_checked == 3 and q.noise_m is None
    q.check_scan(flat(), FEET)
    assert q.use == "full" and q.switches == 1
    assert q.bias_m == 0.0 and q.noise_m == 0.0


def test_an_offset_is_measured_within_one_scan_and_registered_away():
    q = checked()
    q.check_scan(flat(0.05), FEET)  # the map jumps 5 cm up
    assert q.bias_m == pytest.approx(0.025)  # half of the two scans' residuals: the median lies between
    q.check_scan(flat(0.05), FEET)
    assert q.bias_m == pytest.approx(0.05) and q.correction_m == pytest.approx(0.05)
    shifted = q.registered(flat(0.05))
    assert shifted.height(0.1, 0.1) == pytest.approx(0.0)
    m = flat(0.05)
    assert q.registered(m) is q.registered(m)  # cached per map
    assert q.use == "full"  # a registered offset costs nothing
    # one scan with bias_scans = 1: the offset is measured by the first scan
    q1 = checked(PerceptionQualityParams(bias_scans=1, min_scans=1))
    q1.check_scan(flat(-0.05), FEET)
    assert q1.bias_m == pytest.approx(-0.05)


def test_a_foot_on_an_edge_is_an_outlier_of_the_median():
    q = MapQuality(PerceptionQualityParams(bias_scans=1, min_scans=1))
    feet = dict(FEET)
    feet[0] = (0.4, 0.2, -0.14)  # its cell holds the upper tread: residual 14 cm
    q.check_scan(flat(0.0), feet)
    assert q.bias_m == pytest.approx(0.0)


def test_without_registration_an_offset_drops_the_layer_at_once():
    p = PerceptionQualityParams(register_vertically=False, bias_scans=1)
    q = checked(p)
    assert q.use == "full"
    q.check_scan(flat(0.05), FEET)  # 5 cm: above z_only_above_m (3.5 cm) and blind_above_m (4.5 cm)
    assert q.use == "blind" and q.correction_m == 0.0
    assert q.registered(flat(0.05)).height(0.0, 0.0) == pytest.approx(0.05)  # not shifted


def test_a_drift_is_followed_scan_by_scan_and_detected_after_k_steps_without_registration():
    # a vertical drift of 1 cm per touchdown (one touchdown per 5 scans): the bias follows it
    p = PerceptionQualityParams(register_vertically=False)
    q = checked(p)
    z = 0.0
    dropped_at = None
    for step in range(1, 10):
        z += 0.01
        for _ in range(5):
            q.check_scan(flat(z), FEET)
        assert q.bias_m == pytest.approx(z)
        if q.use != "full" and dropped_at is None:
            dropped_at = step
    assert dropped_at == 4  # 4 cm > 3.5 cm: z_only after the fourth step
    assert q.use == "blind"  # 9 cm
    # registered (the default): the same drift is taken off every map and the map stays in full use
    q = checked()
    z = 0.0
    for _ in range(9):
        z += 0.01
        for _ in range(5):
            q.check_scan(flat(z), FEET)
    assert q.use == "full" and q.correction_m == pytest.approx(0.09)
    assert q.noise_m == pytest.approx(0.0)  # the drift's steps are rare among the differences: no noise


@pytest.mark.parametrize(("std", "use"), [(0.003, "full"), (0.014, "z_only"), (0.03, "blind")])
def test_noise_is_a_spread_measured_by_the_static_stance_feet(std, use):
    rng = np.random.default_rng(1)
    q = MapQuality(PerceptionQualityParams(noise_z_only_above_m=0.01, noise_blind_above_m=0.02, denoise_above_m=None))
    for _ in range(40):
        q.check_scan(noisy(0.03, std, rng), FEET)  # and a 3 cm offset: a bias, not a spread
    assert q.noise_m == pytest.approx(std, rel=0.35)
    assert q.bias_m == pytest.approx(0.03, abs=1.5 * std)
    assert q.use == use


def test_noise_of_a_clean_map_is_tolerated_with_a_foot_that_moves():
    q = checked(PerceptionQualityParams(), scans=10)
    feet = dict(FEET)
    feet[0] = (0.5, 0.2, 0.03)  # the foot swung and landed elsewhere: no difference counted for it
    q.check_scan(flat(0.0), feet)
    assert q.noise_m == 0.0 and q.use == "full"


def test_touchdown_residuals_pick_a_layer_with_hysteresis():
    q = checked()  # full, the stance feet agree with the map
    q.add_touchdown(flat(0.05), (0.0, 0.0, 0.0))
    assert q.use == "full"  # one residual: fewer than min_touchdowns
    q.add_touchdown(flat(0.05), (0.0, 0.0, 0.0))
    assert q.use == "z_only" and q.switches == 2  # RMS 5 cm: above 3, below 6 (the first switch: blind -> full)
    for _ in range(2):
        q.add_touchdown(flat(0.08), (0.0, 0.0, 0.0))
    assert q.use == "blind" and q.switches == 3  # RMS sqrt((2*25 + 2*64) / 4) = 6.7 cm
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
    assert q.switches == 5
    assert q.rms_all_m == pytest.approx(
        math.sqrt((2 * 25 + 2 * 64 + 4 * 0.045**2 * 1e4 + 4 * 6.25 + 4 * 0.25) / 16) / 100
    )
    q.reset()
    assert (q.use, q.switches, q.residuals, q.bias_m) == ("blind", 0, [], None)


def test_one_large_touchdown_residual_is_trimmed_two_are_not():
    q = checked(PerceptionQualityParams(min_scans=3, min_noise_samples=8))  # window 8, trim 1, 3.5 / 4.5 cm
    for _ in range(7):
        q.add_touchdown(flat(0.0), (0.0, 0.0, -0.005))
    q.add_touchdown(flat(0.0), (0.0, 0.0, 0.146))  # a foot on a nose: -14.6 cm
    assert q.rms_recent_m == pytest.approx(0.005) and q.use == "full"
    q.add_touchdown(flat(0.0), (0.0, 0.0, 0.146))  # again: a map error, not one foot
    assert q.rms_recent_m == pytest.approx(math.sqrt((6 * 0.005**2 + 0.146**2) / 7))
    assert q.use == "blind"


def test_touchdown_residuals_are_judged_after_the_registration():
    q = checked(z=0.05)  # the map 5 cm high, measured by the stance feet
    for _ in range(4):
        q.add_touchdown(flat(0.05), (0.0, 0.0, 0.0))
    assert q.use == "full" and q.rms_recent_m == pytest.approx(0.0)
    assert q.rms_all_m == pytest.approx(0.05)  # the metrics: the map's own error


def test_layer_for_jumps_straight_down_and_climbs_with_hysteresis():
    args = (P.z_only_above_m, P.blind_above_m, P.hysteresis_m)
    assert MapQuality.layer_for(0.2, "full", *args) == "blind"
    assert MapQuality.layer_for(0.001, "blind", *args) == "full"  # clear of both bands: straight up
    assert MapQuality.layer_for(0.045, "blind", *args) == "z_only"
    assert MapQuality.layer_for(0.055, "blind", *args) == "blind"
    assert MapQuality.layer_for(0.025, "z_only", *args) == "z_only"


def test_params_are_checked():
    with pytest.raises(ConfigError, match="blind_above_m"):
        PerceptionQualityParams(z_only_above_m=0.05, blind_above_m=0.04)
    with pytest.raises(ConfigError, match="hysteresis_m"):
        PerceptionQualityParams(hysteresis_m=0.05)
    with pytest.raises(ConfigError, match="initial_use"):
        PerceptionQualityParams(initial_use="sometimes")
    with pytest.raises(ConfigError, match="noise_blind_above_m"):
        PerceptionQualityParams(noise_z_only_above_m=0.02, noise_blind_above_m=0.01)
    with pytest.raises(ConfigError, match="noise_hysteresis_m"):
        PerceptionQualityParams(noise_hysteresis_m=0.05)


def test_the_controller_hands_auto_the_registered_map_and_vision_the_map_as_delivered():
    from quadcrawl.controller import build_controller

    m = flat(0.05)
    vision = build_controller(perception_mode="vision")
    auto = build_controller(perception_mode="auto", robot=vision.robot)
    for ctrl in (vision, auto):
        for _ in range(6):
            ctrl.map_quality.check_scan(m, FEET)  # the feet at z = 0: bias 5 cm
    assert auto._map_view(None) is None
    view = vision._map_view(m)
    assert view.use == "full" and view.height_map is m  # pure vision is never corrected
    view = auto._map_view(m)
    assert view.use == "full" and view.height_map.height(0.0, 0.0) == pytest.approx(0.0)
    fresh = build_controller(perception_mode="auto", robot=vision.robot)
    assert fresh._map_view(m) is None  # not checked against the feet yet: blind


def test_auto_fills_dropped_cells_on_level_ground_and_pure_registration_keeps_the_rest():
    q = checked()
    rng = np.random.default_rng(3)
    m = flat(0.0)
    h = np.where(rng.random(m.heights.shape) < 0.2, np.nan, m.heights)  # 20 % dropout on flat ground
    dropped = m.with_heights(h)
    used = q.registered(dropped)
    assert np.isnan(dropped.heights).mean() > 0.15
    assert np.isnan(used.heights[1:-1, 1:-1]).mean() < 0.025  # those with fewer than 5 known neighbours stay unknown
    assert q.registered(dropped) is used  # cached per map
    off = MapQuality(PerceptionQualityParams(fill_dropouts=False))
    assert off.registered(dropped) is dropped


@pytest.mark.parametrize(("std", "use"), [(0.02, "full"), (0.06, "blind")])
def test_a_noisy_map_is_used_as_its_median_whose_own_noise_picks_the_layer(std, use):
    """2 cm of white noise: blind on the raw map's noise (above 1.4 cm), full on its 5 x 5 median's (the median of
    25 Gaussian samples has ~0.25 of their spread: ~0.53 cm measured, under 1 cm); 6 cm: still blind (over 1.4 cm)."""
    rng = np.random.default_rng(2)
    q, raw = MapQuality(), MapQuality(PerceptionQualityParams(denoise_above_m=None))
    for _ in range(40):
        m = noisy(0.0, std, rng)
        q.check_scan(m, FEET)
        raw.check_scan(m, FEET)
    assert q.noise_m == pytest.approx(std, rel=0.35) and q.denoising
    assert q.noise_median_m == pytest.approx(0.25 * std, rel=0.35)
    assert q.use == use and raw.use == "blind"
    used = q.registered(m)
    assert np.nanstd(used.heights) < 0.4 * std  # the map handed on is the median one
    assert raw.registered(m).heights.std() == pytest.approx(m.heights.std())


def test_a_clean_map_is_not_median_filtered():
    q = checked(PerceptionQualityParams(), scans=30)
    assert q.noise_m == 0.0 and not q.denoising
    m = flat(0.0)
    assert q.registered(m) is m
