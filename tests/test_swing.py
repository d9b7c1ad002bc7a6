"""Swing trajectory (Section IV-A, eq. 13) and the searching motion, in flat and tilted swing frames, the
touchdown gate and time rescheduling (Section IV-D)."""

from __future__ import annotations

import numpy as np
import pytest

from quadcrawl.estimation.terrain_plane import terrain_frame
from quadcrawl.planning.swing import SwingTrajectory

T_SW = 0.8  # [s]
CHI = 0.5  # apex ratio
STEP_H = 0.1  # [m]
SEARCH = 0.05  # [m/s]
P_LO = np.array([0.37, -0.33, 0.02])  # [m] lift-off
P_TG = np.array([0.52, -0.31, 0.02])  # [m] target at the same height


def flat(p_lo=P_LO, p_tg=P_TG, duration=T_SW, chi=CHI) -> SwingTrajectory:
    return SwingTrajectory(p_lo, p_tg, np.eye(3), duration, STEP_H, chi, SEARCH)


def slope_frame(deg: float) -> np.ndarray:
    """Terrain frame of a plane rising along +X by ``deg``."""
    a = np.radians(deg)
    n = np.array([-np.sin(a), 0.0, np.cos(a)])
    return terrain_frame(n, np.array([1.0, 0.0, 0.0]))


def test_swing_starts_at_liftoff_and_ends_at_target_at_rest() -> None:
    sw = flat()
    p, v, searching = sw.reference(0.0)
    np.testing.assert_allclose(p, P_LO, atol=1e-12)
    np.testing.assert_allclose(v, 0.0, atol=1e-12)
    assert searching is False
    p, v, searching = sw.reference(T_SW)
    np.testing.assert_allclose(p, P_TG, atol=1e-12)
    np.testing.assert_allclose(v, 0.0, atol=1e-12)
    assert searching is False


def test_swing_velocity_is_the_derivative_of_position() -> None:
    sw = flat()
    h = 1e-6
    for t in (0.05, 0.3, 0.41, 0.7):
        fd = (sw.reference(t + h)[0] - sw.reference(t - h)[0]) / (2 * h)
        np.testing.assert_allclose(sw.reference(t)[1], fd, atol=1e-6)


@pytest.mark.parametrize("chi", [0.5, 0.35, 0.7])
def test_apex_on_flat_ground_is_step_height_above_liftoff(chi: float) -> None:
    sw = flat(chi=chi)
    t_apex = chi * T_SW
    p, v, _ = sw.reference(t_apex)
    assert p[2] - P_LO[2] == pytest.approx(STEP_H, abs=1e-12)
    assert v[2] == pytest.approx(0.0, abs=1e-12)
    # XY at the apex time: the rest-to-rest quintic's shape s(chi) = 10 chi^3 - 15 chi^4 + 6 chi^5
    s = 10 * chi**3 - 15 * chi**4 + 6 * chi**5
    np.testing.assert_allclose(p[:2], P_LO[:2] + s * (P_TG - P_LO)[:2], atol=1e-12)
    # the apex is the highest point
    zs = [sw.reference(t)[0][2] for t in np.linspace(0.0, T_SW, 161)]
    assert max(zs) == pytest.approx(P_LO[2] + STEP_H, abs=1e-12)
    assert min(zs) >= P_LO[2] - 1e-12


def test_search_after_the_end_goes_down_the_normal() -> None:
    sw = flat()
    for dt in (1e-3, 0.1, 0.5, 2.0):
        p, v, searching = sw.reference(T_SW + dt)
        assert searching is True
        np.testing.assert_allclose(p, P_TG - np.array([0.0, 0.0, SEARCH * dt]), atol=1e-12)
        np.testing.assert_allclose(v, [0.0, 0.0, -SEARCH], atol=1e-12)


def test_tilted_swing_frame_apex_and_search_along_the_tilted_normal() -> None:
    R = slope_frame(20.0)
    n = R[:, 2]
    assert n[2] == pytest.approx(np.cos(np.radians(20.0)), abs=1e-12)
    # lift-off and target on the slope, one step up it along x_t
    step = 0.15
    p_lo = np.array([0.3, 0.2, 0.3 * np.tan(np.radians(20.0))])
    p_tg = p_lo + step * R[:, 0]
    sw = SwingTrajectory(p_lo, p_tg, R, T_SW, STEP_H, CHI, SEARCH)
    np.testing.assert_allclose(sw.reference(0.0)[0], p_lo, atol=1e-12)
    np.testing.assert_allclose(sw.reference(T_SW)[0], p_tg, atol=1e-12)
    p_apex = sw.reference(CHI * T_SW)[0]
    mid = p_lo + 0.5 * (p_tg - p_lo)  # s(0.5) = 0.5
    np.testing.assert_allclose(p_apex - mid, STEP_H * n, atol=1e-12)  # along the tilted normal
    # the swing stays in the plane spanned by x_t and n_t (no sideways motion)
    for t in np.linspace(0.0, T_SW, 17):
        assert (sw.reference(t)[0] - p_lo) @ R[:, 1] == pytest.approx(0.0, abs=1e-12)
    # search along -n_t
    p, v, searching = sw.reference(T_SW + 0.4)
    assert searching
    np.testing.assert_allclose(p, p_tg - SEARCH * 0.4 * n, atol=1e-12)
    np.testing.assert_allclose(v, -SEARCH * n, atol=1e-12)


def test_target_above_liftoff_keeps_clearance() -> None:
    """A target higher than the step height (e.g. on a step): the apex rises above the target."""
    p_tg = P_LO + np.array([0.15, 0.0, 0.12])
    sw = flat(p_tg=p_tg)
    np.testing.assert_allclose(sw.reference(T_SW)[0], p_tg, atol=1e-12)
    zs = np.array([sw.reference(t)[0][2] for t in np.linspace(0.0, T_SW, 161)])
    assert zs.max() >= p_tg[2] - 1e-12


@pytest.mark.parametrize("fraction", [0.0, 0.3, 0.6])
def test_touchdown_allowed_threshold(fraction: float) -> None:
    sw = flat()
    thr = fraction * T_SW
    if thr > 0:
        assert not sw.touchdown_allowed(thr - 1e-6, fraction)
        assert not sw.touchdown_allowed(0.0, fraction)
    assert sw.touchdown_allowed(thr, fraction)
    assert sw.touchdown_allowed(thr + 1e-6, fraction)
    assert sw.touchdown_allowed(T_SW + 3.0, fraction)  # while searching


@pytest.mark.parametrize(
    ("t_now", "T_new"),
    [(0.1, 1.2), (0.2, 0.6), (0.3, 0.9), (0.5, 1.0), (0.6, 0.9), (0.45, 1.6)],  # rise and fall, longer/shorter
)
def test_reschedule_is_continuous_and_reaches_the_target(t_now: float, T_new: float) -> None:
    sw = flat()
    p_before = sw.reference(t_now)[0]
    assert sw.reschedule(t_now, T_new) is True
    assert sw.duration == T_new
    assert np.linalg.norm(sw.reference(t_now)[0] - p_before) < 1e-9
    p, v, searching = sw.reference(T_new)
    np.testing.assert_allclose(p, P_TG, atol=1e-9)
    np.testing.assert_allclose(v, 0.0, atol=1e-9)
    assert searching is False
    assert sw.reference(T_new + 0.2)[2] is True
    np.testing.assert_allclose(sw.reference(T_new + 0.2)[0], P_TG - [0, 0, SEARCH * 0.2], atol=1e-9)


def test_reschedule_on_a_tilted_frame_is_continuous() -> None:
    R = slope_frame(20.0)
    p_lo = np.array([0.0, 0.0, 0.0])
    p_tg = 0.15 * R[:, 0]
    sw = SwingTrajectory(p_lo, p_tg, R, T_SW, STEP_H, CHI, SEARCH)
    p_before = sw.reference(0.25)[0]
    assert sw.reschedule(0.25, 1.1)
    assert np.linalg.norm(sw.reference(0.25)[0] - p_before) < 1e-9
    np.testing.assert_allclose(sw.reference(1.1)[0], p_tg, atol=1e-9)


@pytest.mark.parametrize(
    ("t_now", "T_new"),
    [
        (0.7, 0.8),  # t_now / T_new > 0.8
        (0.5, 0.5),  # no time left
        (0.5, 0.4),  # new end in the past
        (0.8, 1.5),  # the swing is already over
        (1.0, 2.0),  # searching
        (0.35, 0.8),  # rise: within 80 % of the new apex time
    ],
)
def test_too_late_reschedule_returns_false_and_changes_nothing(t_now: float, T_new: float) -> None:
    sw = flat()
    ts = np.linspace(0.0, T_SW + 0.5, 27)
    before = [sw.reference(t) for t in ts]
    assert sw.reschedule(t_now, T_new) is False
    assert sw.duration == T_SW
    for t, (p, v, s) in zip(ts, before, strict=True):
        p2, v2, s2 = sw.reference(t)
        np.testing.assert_array_equal(p2, p)
        np.testing.assert_array_equal(v2, v)
        assert s2 == s
