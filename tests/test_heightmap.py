"""HeightMap queries (H(x, y) of eq. 14, the normal n_r of IV-B, slices of eq. 16) on hand-worked grids."""

from __future__ import annotations

import numpy as np
import pytest

from quadcrawl.perception import HeightMap, grid_origin


def plane_map(a: float, b: float, c: float, centre=(0.3, -0.2), size=1.0, res=0.04) -> HeightMap:
    return HeightMap.from_function(lambda x, y: a * x + b * y + c, np.array(centre), size, res, t=1.5)


def test_grid_is_centred_and_snapped_to_the_world_lattice():
    origin, n = grid_origin(np.array([1.013, -0.49]), 3.0, 0.04)
    assert n == 75
    # centre snaps to (1.0, -0.48); 75 cells: the middle one (index 37) sits on it
    np.testing.assert_allclose(origin + 37 * 0.04, [1.0, -0.48], atol=1e-12)


def test_height_reads_the_cell_containing_the_point():
    h = np.arange(12.0).reshape(3, 4)  # ny=3, nx=4
    m = HeightMap(0.1, np.array([1.0, 2.0]), h, t=0.0)
    assert m.height(1.0, 2.0) == 0.0
    assert m.height(1.149, 2.0) == 1.0  # within half a cell of centre 1 (1.1)
    assert m.height(1.151, 2.0) == 2.0
    assert m.height(1.3, 2.2) == 11.0
    assert m.height(1.2, 2.1) == 6.0
    # outside the grid (more than half a cell beyond the last centre)
    assert np.isnan(m.height(1.36, 2.0))
    assert np.isnan(m.height(0.94, 2.0))
    assert np.isnan(m.height(1.0, 2.26))
    assert np.isnan(m.height(np.nan, 2.0))
    np.testing.assert_array_equal(m.heights_at(np.array([[1.0, 2.0], [1.3, 2.2], [5.0, 5.0]]))[:2], [0.0, 11.0])


def test_nan_cells_read_nan():
    h = np.zeros((5, 5))
    h[2, 3] = np.nan
    m = HeightMap(0.04, np.zeros(2), h)
    assert np.isnan(m.height(0.12, 0.08))
    assert m.height(0.08, 0.08) == 0.0
    assert m.valid_fraction() == pytest.approx(24 / 25)


def test_map_is_read_only_and_a_copy():
    h = np.zeros((3, 3))
    m = HeightMap(0.04, np.zeros(2), h)
    h[0, 0] = 9.0
    assert m.heights[0, 0] == 0.0
    with pytest.raises(ValueError):
        m.heights[0, 0] = 1.0
    with pytest.raises(ValueError, match="resolution"):
        HeightMap(0.0, np.zeros(2), h)
    with pytest.raises(ValueError, match="heights"):
        HeightMap(0.04, np.zeros(2), np.zeros(3))


@pytest.mark.parametrize(("a", "b"), [(0.0, 0.0), (0.27, 0.0), (0.1, -0.3)])
def test_normal_of_a_plane_is_exact(a, b):
    m = plane_map(a, b, 0.05)
    n_true = np.array([-a, -b, 1.0]) / np.linalg.norm([-a, -b, 1.0])
    np.testing.assert_allclose(m.normal(0.31, -0.17), n_true, atol=1e-10)
    assert m.height(0.32, -0.16) == pytest.approx(a * 0.32 + b * -0.16 + 0.05, abs=1e-12)


def test_normal_ignores_nan_cells_and_needs_three():
    m = plane_map(0.2, 0.1, 0.0)
    h = m.heights.copy()
    rng = np.random.default_rng(3)
    h[rng.random(h.shape) < 0.5] = np.nan  # half the cells unknown: the fit over the rest is still exact
    n = m.with_heights(h).normal(0.3, -0.2, radius_m=0.12)
    np.testing.assert_allclose(n, np.array([-0.2, -0.1, 1.0]) / np.linalg.norm([-0.2, -0.1, 1.0]), atol=1e-10)
    # all unknown -> NaN vector
    assert np.all(np.isnan(m.with_heights(np.full_like(h, np.nan)).normal(0.3, -0.2)))
    # two valid cells only -> NaN
    h2 = np.full_like(h, np.nan)
    ix, iy, _ = m.cell_index(np.array([[0.3, -0.2]]))
    h2[iy[0], ix[0]] = 0.0
    h2[iy[0], ix[0] + 1] = 0.0
    assert np.all(np.isnan(m.with_heights(h2).normal(0.3, -0.2)))
    # three collinear cells -> NaN (rank deficient)
    h2[iy[0], ix[0] - 1] = 0.0
    assert np.all(np.isnan(m.with_heights(h2).normal(0.3, -0.2)))
    # off the map -> NaN
    assert np.all(np.isnan(m.normal(10.0, 0.0)))


def test_normal_of_a_step_edge_tilts_towards_the_lower_side():
    m = HeightMap.from_function(lambda x, y: np.where(x > 0.0, 0.1, 0.0), np.zeros(2), 1.0, 0.04)
    n = m.normal(0.0, 0.0)
    assert n[2] > 0.0 and n[0] < -0.1 and abs(n[1]) < 1e-9


def test_slice_samples_evenly_including_both_ends():
    m = plane_map(0.5, 0.0, 0.0, centre=(0.0, 0.0), size=2.0)
    s = m.slice(np.array([-0.4, 0.0, 9.0]), np.array([0.4, 0.0]), 5)
    np.testing.assert_allclose(s, 0.5 * np.array([-0.4, -0.2, 0.0, 0.2, 0.4]), atol=1e-12)
    s2 = m.slice(np.array([0.8, 0.0]), np.array([1.5, 0.0]), 8)  # runs off the grid
    # cells span x in [-1.0, 0.96] (50 cells, the centre cell 25 at x = 0): covered up to x = 0.98
    assert np.all(np.isfinite(s2[:2])) and np.all(np.isnan(s2[2:]))


def test_map_view_names_its_use():
    from quadcrawl.interface import MapView

    m = HeightMap(0.04, np.zeros(2), np.zeros((3, 3)))
    assert MapView(m, "z_only").use == "z_only" and MapView(m, "full").height_map is m
    with pytest.raises(ValueError, match="MapView.use"):
        MapView(m, "blind")  # blind is no MapView at all (None)


def test_filled_takes_the_median_of_level_neighbours_and_leaves_risers_and_gaps_unknown():
    h = np.zeros((9, 9))
    h[:, 5:] = 0.15  # a riser between columns 4 and 5
    h[1, 1] = 0.01  # a centimetre's roughness on the lower tread
    h[2, 2] = np.nan  # on the lower tread: 8 level neighbours
    h[2, 4] = np.nan  # by the riser: neighbours at two levels
    h[5:8, 1:4] = np.nan  # a 3 x 3 gap: its middle has no known neighbour, its corners 5
    h[0, 8] = np.nan  # a corner cell of the grid: 3 neighbours only
    m = HeightMap(0.04, np.zeros(2), h)
    f = m.filled(flat_m=0.03)
    assert f.heights[2, 2] == 0.0  # the median of seven zeros and one centimetre
    assert np.isnan(f.heights[2, 4])  # a riser's cell is not guessed
    assert np.isnan(f.heights[0, 8])  # too few neighbours
    assert np.isnan(f.heights[6, 2]) and np.isnan(f.heights[5, 2])  # inside the gap (0 and 3 known neighbours)
    assert f.heights[5, 1] == 0.0  # the gap's corner: 5 known neighbours, level
    assert f.heights[1, 1] == 0.01 and np.isnan(m.heights[2, 2])  # known cells unchanged; the map itself too
    rough = h.copy()
    rough[1, 2] = 0.05  # a neighbour 5 cm up: not level within 3 cm
    assert np.isnan(HeightMap(0.04, np.zeros(2), rough).filled(0.03).heights[2, 2])
    full = HeightMap(0.04, np.zeros(2), np.zeros((3, 3)))
    assert full.filled(0.03) is full  # nothing to fill: the same map


def test_median_filtered_keeps_a_steps_edge_and_shrinks_white_noise():
    h = np.zeros((7, 8))
    h[:, 4:] = 0.15  # a riser between columns 3 and 4
    h[3, 2] = 0.08  # a one-cell spike: taken away
    h[0, 0] = np.nan
    m = HeightMap(0.04, np.zeros(2), h)
    f = m.median_filtered()
    np.testing.assert_array_equal(f.heights[:, :4], 0.0)  # the edge stays between columns 3 and 4
    np.testing.assert_array_equal(f.heights[:, 4:], 0.15)
    np.testing.assert_array_equal(m.median_at(np.array([[0.08, 0.12], [0.16, 0.0], [9.0, 9.0]]))[:2], [0.0, 0.15])
    assert np.isnan(m.median_at(np.array([[9.0, 9.0]]))[0])
    rng = np.random.default_rng(0)
    noisy = HeightMap(0.04, np.zeros(2), rng.normal(0.0, 0.02, (60, 60)))
    inner = noisy.median_filtered().heights[1:-1, 1:-1]
    # the median of n Gaussian samples: ~sqrt(pi / (2 n)) of their spread, 0.42 for 9, 0.25 for 25
    assert np.std(inner) == pytest.approx(0.42 * 0.02, rel=0.1)
    assert np.std(noisy.median_filtered(2).heights[2:-2, 2:-2]) == pytest.approx(0.25 * 0.02, rel=0.1)
    np.testing.assert_allclose(noisy.median_at(np.array([[0.4, 0.4]])), noisy.median_filtered().height(0.4, 0.4))
    np.testing.assert_allclose(noisy.median_at(np.array([[0.4, 0.4]]), 2), noisy.median_filtered(2).height(0.4, 0.4))
    assert m.median_filtered(0) is m
    # the 5 x 5 median keeps the edge too, and the cell by the unknown corner is its known cells' median
    np.testing.assert_array_equal(m.median_filtered(2).heights[:, :4], 0.0)
    np.testing.assert_array_equal(m.median_filtered(2).heights[:, 4:], 0.15)
