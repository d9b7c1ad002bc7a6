"""The momentum-based disturbance observer (Section VIII, eqs. 32-36) on a synthetic rigid body with a known
wrench (constant and stepped: first-order convergence at the rate the gains set, both forms), its parts
(the known wrench of eq. 32, the contact weights), and on the simulated HyQ: a constant wrench is estimated at
the CoM, and compensating it (eq. 37) cuts the GRF tracking error."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadcrawl.estimation.disturbance_observer import WrenchObserver, contact_weights, known_wrench
from quadcrawl.mathx.rotations import skew

DT_TRUNK = 0.004  # [s] the observer's period (250 Hz)
SUBSTEPS = 8  # physics steps of the synthetic body per observer tick
MASS = 85.0  # [kg]
INERTIA_B = np.diag([4.0, 11.0, 13.0])  # [kg m^2] body-frame inertia about the CoM, asymmetric
GRAVITY = np.array([0.0, 0.0, -9.81])


def _exp_so3(w: np.ndarray) -> np.ndarray:
    angle = float(np.linalg.norm(w))
    if angle < 1e-12:
        return np.eye(3) + skew(w)
    k = skew(w / angle)
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * k @ k


class RigidBody:
    """A free rigid body: Newton-Euler in the world (linear) and the body frame (Euler's equations), integrated
    with small steps; ``wrench(t)`` the total external wrench (6,) at the CoM, world axes, besides gravity."""

    def __init__(self, omega_b=(0.4, -0.3, 0.6)) -> None:
        self.v = np.array([0.1, -0.05, 0.02])
        self.R = np.eye(3)
        self.w_b = np.array(omega_b, dtype=float)

    def momentum(self) -> np.ndarray:
        """h = [m v ; I_world omega] (6,), world axes."""
        return np.concatenate((MASS * self.v, self.R @ (INERTIA_B @ self.w_b)))

    @property
    def omega(self) -> np.ndarray:
        return self.R @ self.w_b

    def step(self, dt: float, wrench: np.ndarray) -> None:
        f = wrench[:3] + MASS * GRAVITY
        tau_b = self.R.T @ wrench[3:]
        self.v = self.v + dt * f / MASS

        # Euler's equations, midpoint: I w_dot = tau - w x I w
        def wdot(w):
            return np.linalg.solve(INERTIA_B, tau_b - np.cross(w, INERTIA_B @ w))

        w_mid = self.w_b + 0.5 * dt * wdot(self.w_b)
        self.w_b = self.w_b + dt * wdot(w_mid)
        self.R = self.R @ _exp_so3(dt * w_mid)


def _known(t: float) -> np.ndarray:
    """A known wrench that varies in time (contacts carrying most of the weight, swaying)."""
    return np.array(
        [
            20.0 * math.sin(3 * t),
            -15.0 * math.cos(2 * t),
            0.9 * MASS * 9.81,
            4.0 * math.sin(t),
            -3.0,
            2.0 * math.cos(5 * t),
        ]
    )


def _run(obs: WrenchObserver, w_ext, t_end: float, known=None, **body) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Drive ``obs`` with the body under ``known(t)`` (default :func:`_known`) + ``w_ext(t)``; returns t (n,),
    estimates (n, 6), truth (n, 6)."""
    _known = known or globals()["_known"]
    body = RigidBody(**body)
    ts, est, tru = [], [], []
    t = 0.0
    dt = DT_TRUNK / SUBSTEPS
    while t <= t_end + 1e-9:
        wk = _known(t) + np.concatenate((MASS * GRAVITY, np.zeros(3)))  # W_known of eq. (32): gravity included
        est.append(obs.update(t, body.momentum(), wk, body.R, body.omega).copy())
        tru.append(w_ext(t))
        ts.append(t)
        for k in range(SUBSTEPS):  # the known and unknown wrenches as they are between the ticks
            tk = t + k * dt
            body.step(dt, _known(tk) + w_ext(tk))
        t += DT_TRUNK
    return np.array(ts), np.array(est), np.array(tru)


W1 = np.array([30.0, -20.0, 50.0, 5.0, -3.0, 2.0])
W2 = np.array([-60.0, 10.0, -40.0, -4.0, 6.0, -1.0])
GAIN_LIN, GAIN_ANG = 20.0, 8.0


OMEGA_MAX = float(np.linalg.norm(RigidBody().w_b))  # [rad/s] the body's turn rate (|omega| is conserved... nearly)


def _lag(form: str, gain: float) -> float:
    """The spatial form filters in the trunk's axes: a wrench fixed in the world turns there at |omega|, and a
    first-order filter of bandwidth G lags it by ~|omega| / G of its size (eq. 34 in world axes: none)."""
    return 1.5 * OMEGA_MAX / gain if form == "spatial" else 0.0


@pytest.mark.parametrize("form", ["momentum", "spatial"])
def test_a_constant_wrench_is_estimated_as_a_first_order_filter(form) -> None:
    obs = WrenchObserver(GAIN_LIN, GAIN_ANG, form)
    t, est, tru = _run(obs, lambda t: W1, 2.0)
    gains = np.array([GAIN_LIN] * 3 + [GAIN_ANG] * 3)
    for axis in range(6):
        block = np.linalg.norm(W1[:3] if axis < 3 else W1[3:])
        assert abs(est[-1, axis] - W1[axis]) <= 0.3 + _lag(form, gains[axis]) * block, (form, axis)
        # first order from zero: est = W (1 - exp(-G t)); at t = 1/G it has covered 1 - 1/e of the way
        k = int(round(1.0 / gains[axis] / DT_TRUNK))
        expected = W1[axis] * (1.0 - math.exp(-gains[axis] * t[k]))
        assert abs(est[k, axis] - expected) <= 0.03 * abs(W1[axis]) + _lag(form, gains[axis]) * block, (form, axis)


@pytest.mark.parametrize("form", ["momentum", "spatial"])
def test_a_stepped_wrench_is_followed_at_the_gains_rate(form) -> None:
    t_step = 1.0
    obs = WrenchObserver(GAIN_LIN, GAIN_ANG, form)
    t, est, tru = _run(obs, lambda t: W1 if t < t_step else W2, 2.5)
    gains = np.array([GAIN_LIN] * 3 + [GAIN_ANG] * 3)
    k0 = int(np.searchsorted(t, t_step))
    for axis in range(6):
        tau = 1.0 / gains[axis]
        block = np.linalg.norm((W2 - W1)[:3] if axis < 3 else (W2 - W1)[3:])
        slack = 0.02 + _lag(form, gains[axis]) * block / abs(W1[axis] - W2[axis])
        for multiple in (1.0, 2.0):
            k = k0 + int(round(multiple * tau / DT_TRUNK))
            remaining = (est[k, axis] - W2[axis]) / (W1[axis] - W2[axis])
            # the step enters the momentum over the tick after t_step: up to one tick late
            expected = math.exp(-gains[axis] * (t[k] - t_step))
            assert expected * 0.9 - slack <= remaining <= expected * math.exp(gains[axis] * DT_TRUNK) + slack, (
                form, axis, multiple
            )  # fmt: skip
    if form == "momentum":
        assert np.allclose(est[-1], W2, atol=0.3)


def test_both_forms_agree_with_equal_gains_per_axis() -> None:
    a, b = WrenchObserver(15.0, 15.0, "momentum"), WrenchObserver(15.0, 15.0, "spatial")
    _, est_a, _ = _run(a, lambda t: W1 if t < 0.5 else W2, 1.0)
    _, est_b, _ = _run(b, lambda t: W1 if t < 0.5 else W2, 1.0)
    # the same estimate but for the spatial form's lag in the turning trunk axes (|omega| / G of the wrench)
    assert np.max(np.abs(est_a[-50:] - est_b[-50:])) < 1.5 * OMEGA_MAX / 15.0 * np.linalg.norm(W2[:3])
    slow = [WrenchObserver(15.0, 15.0, f) for f in ("momentum", "spatial")]
    no_torque = np.concatenate((W1[:3], np.zeros(3)))

    def known(t):  # the same forces, no torque: the body keeps turning slowly, as a crawling trunk
        return np.concatenate((_known(t)[:3], np.zeros(3)))

    est = [_run(o, lambda t: no_torque, 1.0, known, omega_b=(0.02, -0.01, 0.03))[1] for o in slow]
    assert np.max(np.abs(est[0][-50:] - est[1][-50:])) < 0.1  # [N] at a crawl's turn rates the forms agree


def test_without_the_v_x_Iv_term_the_spatial_form_would_be_wrong() -> None:
    """The rotating body's momentum in trunk axes changes by -omega x h with no wrench at all: the spatial form
    must compensate it (eq. 36), or a spinning body would show a torque."""
    obs = WrenchObserver(15.0, 15.0, "spatial")
    _, est, _ = _run(obs, lambda t: np.zeros(6), 1.0)
    assert np.max(np.abs(est[-50:])) < 0.2
    body = RigidBody()
    h_b = np.concatenate((MASS * body.v, INERTIA_B @ body.w_b))  # R = I: world and trunk axes coincide
    assert np.linalg.norm(np.cross(body.w_b, h_b[3:])) > 1.0  # the term is not negligible here [N m]


def test_non_finite_readings_hold_the_estimate_and_it_continues_without_a_jump() -> None:
    obs = WrenchObserver(10.0, 10.0)
    h = np.zeros(6)
    w_known = np.zeros(6)
    for k in range(100):  # a constant external force of 50 N along x: the momentum grows by 50 N s / s
        h[0] = 50.0 * k * DT_TRUNK
        obs.update(k * DT_TRUNK, h, w_known)
    before = obs.wrench.copy()
    assert obs.update(100 * DT_TRUNK, np.full(6, np.nan), w_known) is obs.wrench
    assert np.array_equal(obs.wrench, before)
    h[0] = 50.0 * 101 * DT_TRUNK
    after = obs.update(101 * DT_TRUNK, h, w_known)
    assert np.allclose(after, before)  # restarted where it continues the estimate
    with pytest.raises(ValueError, match="gains"):
        WrenchObserver(0.0, 1.0)
    with pytest.raises(ValueError, match="form"):
        WrenchObserver(1.0, 1.0, "other")


def test_a_hold_keeps_the_estimate_and_the_observer_resumes_from_it() -> None:
    obs = WrenchObserver(10.0, 10.0)
    h = np.zeros(6)
    for k in range(100):
        h[0] = 50.0 * k * DT_TRUNK
        obs.update(k * DT_TRUNK, h, np.zeros(6))
    before = obs.wrench.copy()
    for _ in range(100, 150):  # the known wrench is unknown for 0.2 s (a shin contact, a joint at its stop)
        assert np.array_equal(obs.hold(), before)
    assert obs.held_ticks == 50
    h[0] += 10.0  # the momentum moved meanwhile: no jump when the observer resumes
    assert np.allclose(obs.update(150 * DT_TRUNK, h, np.zeros(6)), before)
    for k in range(151, 300):
        h[0] += 50.0 * DT_TRUNK
        obs.update(k * DT_TRUNK, h, np.zeros(6))
    assert obs.wrench[0] == pytest.approx(50.0, abs=0.5)


def test_the_known_wrench_is_gravity_plus_the_weighted_grfs_and_their_moments() -> None:
    com = np.array([0.1, 0.0, 0.5])
    feet = np.array([[0.5, 0.3, 0.0], [0.5, -0.3, 0.0], [-0.3, 0.3, 0.0], [-0.3, -0.3, 0.0]])
    grf = np.array([[0.0, 0.0, 200.0], [10.0, 0.0, 200.0], [0.0, 0.0, 200.0], [0.0, 5.0, 200.0]])
    w = known_wrench(MASS, GRAVITY, com, feet, grf, np.array([1.0, 1.0, 0.5, 0.0]))
    f = grf[0] + grf[1] + 0.5 * grf[2]
    assert np.allclose(w[:3], MASS * GRAVITY + f)
    tau = sum(np.cross(feet[i] - com, s * grf[i]) for i, s in enumerate((1.0, 1.0, 0.5, 0.0)))
    assert np.allclose(w[3:], tau)


def test_a_swinging_leg_counts_by_its_force_and_a_stance_leg_fully() -> None:
    grf = np.array([[0.0, 0.0, 30.0], [-60.0, 0.0, 80.0], [-200.0, 0.0, 0.0], [0.0, 0.0, 5.0]])
    w = contact_weights(grf, np.array([True, True, True, False]), (50.0, 150.0))
    assert np.allclose(w, [0.0, 0.5, 1.0, 1.0])  # |f| = 30, 100, 200 (a riser's push: across the normal), 5


def test_the_plain_float_wrench_and_weights_match_numpys_formulas() -> None:
    """known_wrench and contact_weights (plain floats for speed) against the array formulas of eq. (32) and
    the ramp, on random forces; a NaN force gives a NaN weight, as np.clip does."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        com, feet, grf = rng.normal(size=3), rng.normal(size=(4, 3)), rng.normal(size=(4, 3)) * 150.0
        weights, swinging = rng.uniform(size=4), rng.uniform(size=4) < 0.5
        f = grf * weights[:, None]
        expected = np.concatenate((MASS * GRAVITY + f.sum(axis=0), np.cross(feet - com, f).sum(axis=0)))
        assert np.allclose(known_wrench(MASS, GRAVITY, com, feet, grf, weights), expected, rtol=1e-12, atol=1e-9)
        ramp = np.clip((np.linalg.norm(grf, axis=1) - 50.0) / 100.0, 0.0, 1.0)
        w = contact_weights(grf, swinging, (50.0, 150.0))
        assert np.allclose(w, np.where(swinging, ramp, 1.0), rtol=0.0, atol=1e-12)
    grf[1] = np.nan
    w = contact_weights(grf, np.array([True, True, False, False]), (50.0, 150.0))
    assert np.isnan(w[1]) and w[2] == w[3] == 1.0


# -- the simulated HyQ -------------------------------------------------------------------------------------
WRENCH = (
    '[{type = "wrench", point_in_base = [-0.6, 0.0, 0.08], force = [-80.0, 30.0, -60.0], torque = [0.0, 5.0, 0.0]}]'
)


def _stand(*sets: str):
    from quadcrawl.sim.runner import RunOptions, run_scenario
    from quadcrawl.sim.scenario import apply_overrides, load_scenario

    scn = apply_overrides(load_scenario("stand"), duration_s=3.0, sets=[f"disturbance={WRENCH}", *sets])
    return run_scenario(scn, RunOptions(write_log=False))


def test_standing_hyq_estimates_a_constant_wrench_at_the_com_and_compensation_cuts_the_grf_error() -> None:
    on = _stand()
    s = on.series
    late = s["t"] > 1.5  # ten time constants of the default gains
    err = s["wrench_est"][late] - s["wrench_true"][late]
    truth = s["wrench_true"][late]
    assert np.allclose(truth[:, :3], [-80.0, 30.0, -60.0])  # the applied force, world frame (the trunk is level)
    assert np.max(np.linalg.norm(err[:, :3], axis=1)) < 8.0  # [N] of 105 N (the GRF estimate's ~4 % bias)
    assert np.max(np.linalg.norm(err[:, 3:], axis=1)) < 5.0  # [N m] of ~60 N m
    m = on.metrics["disturbance"]
    assert m["force_rms_error_n"] is not None and m["torque_rms_error_nm"] is not None
    off = _stand("controller.disturbance_compensation=false")
    assert on.metrics["grf_tracking_rms_n"] < 0.5 * off.metrics["grf_tracking_rms_n"]
    assert on.metrics["com_tracking_rms_m"] < 0.5 * off.metrics["com_tracking_rms_m"]
    # the same run without the observer: no estimate, the metrics say so
    none = _stand("controller.observer.enabled=false")
    assert none.metrics["disturbance"] == {"force_rms_error_n": None, "torque_rms_error_nm": None}
    assert none.metrics["grf_tracking_rms_n"] == off.metrics["grf_tracking_rms_n"]  # the estimate unused: same run


def test_with_external_wrench_is_dataclasses_replace() -> None:
    """The controller's cheap copy of a state with the observer's estimate equals dataclasses.replace's, and
    the copy stays frozen and leaves the original alone."""
    import dataclasses

    from synthetic import synthetic_state

    st = synthetic_state(0.5, np.ones((4, 3)), np.zeros((4, 3)), np.full((4, 3), 200.0), np.array([0.0, 0.0, 0.6]))
    w = np.arange(6.0)
    a, b = st.with_external_wrench(w), dataclasses.replace(st, external_wrench=w)
    assert type(a) is type(b)
    assert all(getattr(a, f.name) is getattr(b, f.name) for f in dataclasses.fields(st))
    assert st.external_wrench is None
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.t = 1.0  # type: ignore[misc]
