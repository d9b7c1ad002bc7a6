"""The height map's degradation (perception.degradation): each part by its statistics, its seeding, the delay."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadcrawl.perception import HeightMap
from quadcrawl.perception.degradation import DegradationParams, MapDegradation, MapDelay


def flat(t: float = 0.0, z: float = 0.2) -> HeightMap:
    return HeightMap.from_function(lambda x, y: np.full_like(x, z), np.zeros(2), 3.0, 0.04, t=t)


def test_noise_is_white_with_the_given_std():
    deg = MapDegradation(DegradationParams(noise_std_m=0.02), seed=1)
    scans = np.stack([deg.apply(flat()).heights - 0.2 for _ in range(8)])  # 8 x 5625 cells
    n = scans.size
    assert abs(scans.mean()) < 4 * 0.02 / math.sqrt(n)
    assert scans.std() == pytest.approx(0.02, rel=0.02)
    # fresh at each scan: successive scans uncorrelated
    r = np.corrcoef(scans[0].ravel(), scans[1].ravel())[0, 1]
    assert abs(r) < 4 / math.sqrt(scans[0].size)


def test_offset_is_constant():
    deg = MapDegradation(DegradationParams(offset_m=-0.05), seed=2)
    deg.on_touchdown(7)
    np.testing.assert_allclose(deg.apply(flat()).heights, 0.15, atol=1e-15)


def test_dropout_loses_the_given_fraction_independently():
    deg = MapDegradation(DegradationParams(dropout=0.3), seed=3)
    a, b = (np.isnan(deg.apply(flat()).heights) for _ in range(2))
    n = a.size
    for m in (a, b):
        assert m.mean() == pytest.approx(0.3, abs=4 * math.sqrt(0.3 * 0.7 / n))
    # independent between scans: P(both) = 0.09
    assert (a & b).mean() == pytest.approx(0.09, abs=4 * math.sqrt(0.09 * 0.91 / n))
    # the kept cells are unchanged
    kept = deg.apply(flat()).heights
    assert np.all(kept[np.isfinite(kept)] == 0.2)


def test_vertical_drift_is_a_random_walk_of_the_given_step():
    d, steps, seeds = 0.01, 25, 1500
    finals, increments = [], []
    for seed in range(seeds):
        deg = MapDegradation(DegradationParams(drift_m_per_step=d), seed=seed)
        prev = 0.0
        for _ in range(steps):
            deg.on_touchdown()
            increments.append(deg.drift_z_m - prev)
            prev = deg.drift_z_m
        finals.append(deg.drift_z_m)
    increments, finals = np.array(increments), np.array(finals)
    np.testing.assert_allclose(np.abs(increments), d, atol=1e-15)  # every touchdown moves it by exactly d
    assert (increments > 0).mean() == pytest.approx(0.5, abs=4 * math.sqrt(0.25 / increments.size))
    # std after n steps: d sqrt(n) (= 5 cm); the std estimate's relative error ~ 1 / sqrt(2 seeds)
    assert finals.std() == pytest.approx(d * math.sqrt(steps), rel=4 / math.sqrt(2 * seeds))
    assert abs(finals.mean()) < 4 * d * math.sqrt(steps / seeds)
    # the map moves with it
    deg = MapDegradation(DegradationParams(drift_m_per_step=d), seed=5)
    deg.on_touchdown(3)
    np.testing.assert_allclose(deg.apply(flat()).heights, 0.2 + deg.drift_z_m, atol=1e-15)
    assert abs(deg.drift_z_m) in (pytest.approx(0.01), pytest.approx(0.03))


def test_xy_drift_steps_by_its_length_in_random_directions():
    d, steps, seeds = 0.02, 16, 1000
    finals, angles = [], []
    for seed in range(seeds):
        deg = MapDegradation(DegradationParams(xy_drift_m_per_step=d), seed=seed)
        prev = np.zeros(2)
        for _ in range(steps):
            deg.on_touchdown()
            step = deg.drift_xy_m - prev
            assert np.linalg.norm(step) == pytest.approx(d, abs=1e-15)
            angles.append(math.atan2(step[1], step[0]))
            prev = deg.drift_xy_m
        finals.append(deg.drift_xy_m)
    angles, finals = np.array(angles), np.array(finals)
    n = angles.size
    # uniform directions: E[cos] = E[sin] = 0, E[cos^2] = 1/2
    assert abs(np.cos(angles).mean()) < 4 * math.sqrt(0.5 / n)
    assert abs(np.sin(angles).mean()) < 4 * math.sqrt(0.5 / n)
    assert (np.cos(angles) ** 2).mean() == pytest.approx(0.5, abs=4 * math.sqrt(0.125 / n))
    # RMS distance after n steps: d sqrt(n)
    rms = math.sqrt(float((finals**2).sum(axis=1).mean()))
    assert rms == pytest.approx(d * math.sqrt(steps), rel=0.08)


def test_xy_drift_moves_the_terrain_in_the_map():
    step_map = HeightMap.from_function(lambda x, y: np.where(x > 0.0, 0.1, 0.0), np.zeros(2), 3.0, 0.04)
    deg = MapDegradation(DegradationParams(xy_drift_m_per_step=0.08), seed=9)
    deg.on_touchdown()
    e = deg.drift_xy_m
    out = deg.apply(step_map)
    xs = np.linspace(-0.5, 0.5, 41)
    true = np.array([step_map.height(x, 0.3) for x in xs])
    seen = np.array([out.height(x + e[0], 0.3 + e[1]) for x in xs])
    np.testing.assert_array_equal(seen, true)  # the map's terrain sits e away from the truth


def test_same_seed_same_map_and_streams_separate():
    p = DegradationParams(noise_std_m=0.01, drift_m_per_step=0.01, dropout=0.1)
    a, b = MapDegradation(p, seed=4), MapDegradation(p, seed=4)
    a.on_touchdown(3)
    b.on_touchdown(3)
    np.testing.assert_array_equal(a.apply(flat()).heights, b.apply(flat()).heights)
    assert not np.array_equal(MapDegradation(p, seed=5).apply(flat()).heights, a.apply(flat()).heights)
    # scans between touchdowns do not change the drift's path
    c = MapDegradation(p, seed=4)
    for _ in range(3):
        c.apply(flat())
        c.on_touchdown()
    assert c.drift_z_m == a.drift_z_m
    c.reset()
    assert c.drift_z_m == 0.0 and c.touchdowns == 0


def test_params_are_checked():
    for kw in ({"noise_std_m": -0.1}, {"dropout": 1.0}, {"dropout": -0.1}, {"latency_s": -1.0}, {"offset_m": math.nan}):
        with pytest.raises(ValueError, match=next(iter(kw))):
            DegradationParams(**kw)
    assert DegradationParams().is_perfect and not DegradationParams(offset_m=0.01).is_perfect


def test_delay_gives_the_scan_of_latency_ago():
    delay = MapDelay(0.25)
    assert delay.latest(0.0) is None
    for k in range(10):  # scans at 10 Hz
        delay.push(flat(t=0.1 * k))
    assert delay.latest(0.2) is None  # nothing is 0.25 s old yet
    assert delay.latest(0.25).t == pytest.approx(0.0)
    assert delay.latest(0.349).t == pytest.approx(0.0)
    assert delay.latest(0.35).t == pytest.approx(0.1)
    assert delay.latest(0.7).t == pytest.approx(0.4)
    assert delay.latest(0.7).t == pytest.approx(0.4)  # asking again: the same map
    assert MapDelay(0.0).latest(0.0) is None
    d0 = MapDelay(0.0)
    d0.push(flat(t=1.0))
    assert d0.latest(1.0).t == 1.0
