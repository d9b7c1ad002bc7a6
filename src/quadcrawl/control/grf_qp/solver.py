"""The GRF QP as the trunk controller calls it: :class:`GrfQp` builds the problem of
:mod:`~quadcrawl.control.grf_qp.problem` in a cached :class:`~quadcrawl.control.grf_qp.workspace.Workspace`,
hands it to a backend of :mod:`~quadcrawl.control.grf_qp.backends` and checks what comes back.

:meth:`GrfQp.solve` never raises on numerical trouble (infeasible bounds, non-finite inputs, solver
failure); it returns a status and a safe fallback instead. It raises only on programming errors (wrong
shapes) and on invalid parameters (:class:`~quadcrawl.errors.ConfigError`).
"""

from __future__ import annotations

import logging
import math
import operator
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadcrawl.control.grf_qp.backends import solve_function
from quadcrawl.control.grf_qp.problem import INSCRIBED_FACE, TORQUE_ROWS_PER_LEG, contact_frames, wrench_matrix
from quadcrawl.control.grf_qp.workspace import Coupling, Workspace
from quadcrawl.errors import ConfigError

__all__ = ["GrfQp", "GrfSolution"]

_LOG = logging.getLogger(__package__)

_WARN_PERIOD = 1.0  # [s] at most one warning of each kind per period (control-loop rate limit)


@dataclass(frozen=True, slots=True)
class GrfSolution:
    """Result of one :meth:`GrfQp.solve` call.

    Attributes:
        forces: (k, 3) ground reaction forces on the robot, world frame [N].
        wrench: (6,) achieved wrench ``A f`` about the CoM, world frame [N; N m].
        wrench_error: (6,) ``A f - W_d`` [N; N m].
        status: ``"optimal"``, ``"no_contacts"``, ``"infeasible"``, ``"invalid_input"`` or
            ``"solver_error"``; only ``"optimal"`` means ``forces`` solve the QP.
        solver: name of the solver used.
        iterations: solver iterations (0 when no solver ran).
        cost: QP cost ``e^T S e + alpha f^T f`` of ``forces`` (``nan`` when not computed).
        relaxed_torque_rows: torque-limit rows whose bound was relaxed to keep the QP feasible (the smallest
            support force of that leg already broke them), or all of them when the solver still found the QP
            infeasible and it was solved without them; 0 without torque limits.
    """

    forces: NDArray[np.float64]
    wrench: NDArray[np.float64]
    wrench_error: NDArray[np.float64]
    status: str
    solver: str
    iterations: int = 0
    cost: float = float("nan")
    relaxed_torque_rows: int = 0

    @property
    def ok(self) -> bool:
        """True when the QP was solved."""
        return self.status == "optimal"


_TorqueInputs = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]
"""``(J (k_t, 3, 3), g (k_t, 3), tau_max (k_t, 3))`` of the torque-limit rows."""


PerContact = list[float]
"""A per-contact value inside :class:`GrfQp`: plain floats, cheaper than numpy for the k <= 8 contacts."""


class GrfQp:
    """Distributes a desired CoM wrench over the stance contacts by the friction-constrained QP.

    ``mu`` is the Coulomb coefficient of each contact's friction cone ``|f_t| <= mu n.f``; the QP imposes the
    four-face pyramid inscribed in that cone (faces at ``mu / sqrt 2``, see
    :mod:`~quadcrawl.control.grf_qp.problem`), so every force it returns is inside the cone. Given the legs'
    Jacobians, it also keeps the feed-forward torques ``g_i - J_i^T f_i`` within limits.

    Stateful only through preallocated workspaces, the cached constraint matrix and bounds (rebuilt when the
    normals, mu or the force bounds change) and the previous solution, used as fallback when a QP is
    infeasible. Per-contact values are handled as plain floats, cheaper than numpy for k <= 8 contacts.

    Args:
        solver: one of :data:`~quadcrawl.control.grf_qp.backends.SOLVERS`.

    Raises:
        ConfigError: unknown solver name, or the solver's Python package is not installed.
    """

    def __init__(self, solver: str = "quadprog") -> None:
        self._solve_qp = solve_function(solver)
        self.solver = solver
        self._workspaces: dict[tuple[int, int], Workspace] = {}  # by (contacts, legs with torque rows)
        self._last_forces: NDArray[np.float64] | None = None
        self._last_warn: dict[str, float] = {}
        self._default_weights = np.ones(6)
        self._checked_weights = b""  # bytes of the last weights that passed validation
        self._checked_torque_max = b""  # bytes of the last torque limits that passed validation

    def reset(self) -> None:
        """Forget the previous solution and the cached constraint matrices."""
        self._workspaces.clear()
        self._last_forces = None
        self._last_warn.clear()

    # -- public ---------------------------------------------------------------------------------------

    def solve(
        self,
        wrench_des: ArrayLike,
        contacts_rel_com: ArrayLike,
        normals: ArrayLike,
        mu: ArrayLike = 0.8,
        f_min: ArrayLike = 0.0,
        f_max: ArrayLike = np.inf,
        weights: ArrayLike | None = None,
        alpha: float = 1e-3,
        jacobians: ArrayLike | None = None,
        gravity_torques: ArrayLike | None = None,
        torque_max: ArrayLike | None = None,
        coupled_jacobians: ArrayLike | None = None,
        coupled_contacts: Sequence[int] = (),
        coupled_legs: Sequence[int] = (),
    ) -> GrfSolution:
        """Ground reaction forces that best realise ``wrench_des`` within the friction cones.

        Args:
            wrench_des: (6,) desired wrench ``W_d = [F; tau]`` about the CoM, world frame [N; N m].
            contacts_rel_com: (k, 3) contact positions minus CoM position ``p_i - c``, world frame [m];
                k = 0 is allowed.
            normals: (k, 3), or (3,) shared by all contacts, contact normals, world frame (normalised here).
            mu: (k,) or scalar friction-cone coefficients [-], >= 0: ``|f_t| <= mu n.f``, imposed as the
                inscribed pyramid (``|t_j.f| <= mu / sqrt 2 n.f``).
            f_min: (k,) or scalar lower bound of each normal force [N].
            f_max: (k,) or scalar upper bound of each normal force [N]; ``<= 0`` unloads the leg
                (zero force), ``inf`` for no bound.
            weights: (6,) diagonal of S, >= 0 (default ones) [1/N^2, 1/(N m)^2].
            alpha: regularisation weight on ``f^T f``, > 0 [1/N^2].
            jacobians: (k_t, 3, 3), k_t <= k, ``J_i = d p_i / d q_leg`` of the first k_t contacts (feet, each at
                the end of a leg of three joints), world frame [m/rad]; None: no torque limits.
            gravity_torques: (k_t, 3) the legs' gravity torques ``g_i`` [N m] (default zeros).
            torque_max: (k_t, 3), (3,) or scalar limits [N m], >= 0, of the legs' feed-forward torques:
                ``|g_i - J_i^T f_i| <= torque_max_i`` (relaxed where the smallest support force breaks them,
                see :mod:`~quadcrawl.control.grf_qp.problem`); needed with ``jacobians``.
            coupled_jacobians: (k_c, 3, 3) ``J_c = d p_c / d q_leg`` of contacts that act on the joints of a
                leg with torque rows (a stance leg's shin touching an edge, Section V-D), world frame [m/rad]:
                contact ``coupled_contacts[j]`` (an index >= k_t, whose f_min must be <= 0) on the leg of
                contact ``coupled_legs[j]`` (< k_t). That leg's rows then bound its whole feed-forward,
                ``|g_i - J_i^T f_i - J_c^T f_c| <= torque_max_i``.

        Returns:
            The solution. On an infeasible QP (e.g. ``f_min > f_max``), non-finite input or solver failure
            the status says so and ``forces`` is the previous solution clipped into each contact's pyramid
            with ``0 <= n.f <= f_max`` (zero when there is no previous solution for the same k).

        Raises:
            ValueError: arrays of the wrong shape (a programming error).
            ConfigError: ``alpha <= 0``, negative weights, negative mu or negative torque limits.
        """
        w_d = np.asarray(wrench_des, dtype=float)
        r = np.asarray(contacts_rel_com, dtype=float)
        if w_d.shape != (6,):
            raise ValueError(f"wrench_des must have shape (6,), got {w_d.shape}")
        if r.ndim != 2 or r.shape[1] != 3:
            raise ValueError(f"contacts_rel_com must have shape (k, 3), got {r.shape}")
        k = r.shape[0]
        nrm = np.asarray(normals, dtype=float)
        if nrm.shape != (3,) and nrm.shape != (k, 3):
            raise ValueError(f"normals must have shape ({k}, 3) or (3,), got {nrm.shape}")
        mu_v = _per_contact(mu, k, "mu")
        fmin_v = _per_contact(f_min, k, "f_min")
        fmax_v = _per_contact(f_max, k, "f_max")
        s = self._default_weights if weights is None else np.asarray(weights, dtype=float)
        if s.shape != (6,):
            raise ValueError(f"weights must have shape (6,), got {s.shape}")
        if not alpha > 0.0:
            raise ConfigError(f"alpha must be > 0 (it makes the QP strictly convex), got {alpha}")
        s_bytes = s.tobytes()
        if s_bytes != self._checked_weights:
            if not s.min() >= 0.0:
                raise ConfigError(f"weights must be >= 0, got {s}")
            self._checked_weights = s_bytes

        torque = None if jacobians is None else self._torque_inputs(jacobians, gravity_torques, torque_max, k)
        coupled = None
        if coupled_jacobians is not None:
            coupled = self._coupling(coupled_jacobians, coupled_contacts, coupled_legs, torque, fmin_v, k)

        if k == 0:
            self._last_forces = None
            return GrfSolution(
                forces=_frozen(np.zeros((0, 3))),
                wrench=np.zeros(6),
                wrench_error=-w_d,
                status="no_contacts",
                solver=self.solver,
                cost=float(w_d @ (s * w_d)),
            )

        if not all(map(operator.le, fmin_v, fmax_v)):  # also catches NaN bounds
            nan_bound = any(math.isnan(lo + hi) for lo, hi in zip(fmin_v, fmax_v, strict=True))
            status = "invalid_input" if nan_bound else "infeasible"
            self._warn(status, f"GRF QP: f_min > f_max or NaN bound on a contact ({status}); using fallback")
            return self._fallback(w_d, r, nrm, mu_v, fmax_v, status)

        # Legs with f_max <= 0 (hence f_min <= 0) are unloaded: exactly zero force, out of the QP.
        relaxed = 0
        if min(fmax_v) > 0.0:  # no NaN here (caught above)
            x, wrench, status, iters, relaxed = self._solve_active(
                w_d, r, nrm, mu_v, fmin_v, fmax_v, s, s_bytes, alpha, torque, coupled
            )
        else:
            act = [i for i, hi in enumerate(fmax_v) if hi > 0.0]
            if act:
                act_t = [i for i in act if torque is not None and i < torque[0].shape[0]]  # first in act
                x_act, wrench, status, iters, relaxed = self._solve_active(
                    w_d,
                    r[act],
                    nrm if nrm.ndim == 1 else nrm[act],
                    [mu_v[i] for i in act],
                    [fmin_v[i] for i in act],
                    [fmax_v[i] for i in act],
                    s,
                    s_bytes,
                    alpha,
                    None if torque is None else tuple(v[act_t] for v in torque),
                    _coupling_among(coupled, act),
                )
                x = np.zeros((k, 3))
                if x_act is not None:
                    x[act] = x_act.reshape(-1, 3)
                x = x.reshape(-1)
            else:
                x, status, iters = np.zeros(3 * k), "optimal", 0
                wrench = np.zeros(6) if np.isfinite(w_d).all() else np.full(6, np.nan)

        if x is None or status != "optimal":
            self._warn(status, f"GRF QP ({self.solver}): {status}; using fallback forces")
            return self._fallback(w_d, r, nrm, mu_v, fmax_v, status, iters)
        err = wrench - w_d
        cost = float(err.dot(s * err) + alpha * x.dot(x))
        if not math.isfinite(cost):
            self._warn("invalid_input", f"GRF QP ({self.solver}): invalid_input; using fallback forces")
            return self._fallback(w_d, r, nrm, mu_v, fmax_v, "invalid_input", iters)
        f = x.reshape(k, 3)
        f.flags.writeable = False
        self._last_forces = f
        return GrfSolution(f, wrench, err, status, self.solver, iters, cost, relaxed)

    # -- internals ------------------------------------------------------------------------------------

    def _solve_active(
        self,
        w_d: NDArray[np.float64],
        r: NDArray[np.float64],
        nrm: NDArray[np.float64],
        mu: PerContact,
        f_min: PerContact,
        f_max: PerContact,
        s: NDArray[np.float64],
        s_bytes: bytes,
        alpha: float,
        torque: _TorqueInputs | None = None,
        coupled: Coupling | None = None,
    ) -> tuple[NDArray[np.float64] | None, NDArray[np.float64], str, int, int]:
        """Build and solve the QP of loaded contacts: forces f (3k,) (None on failure), A f (6,), status,
        iterations and the relaxed torque rows."""
        k = r.shape[0]
        k_t = 0 if torque is None else torque[0].shape[0]
        ws = self._workspaces.get((k, k_t))
        if ws is None:
            ws = self._workspaces[(k, k_t)] = Workspace(k, k_t)
        # NaN/inf in a normal, mu, r, S, alpha, W_d or the torque rows (NaN bounds were caught before; -inf
        # f_min is harmless)
        if not ws.fill(w_d, r, nrm, mu, f_min, f_max, s, s_bytes, alpha, torque, coupled):
            return None, np.zeros(6), "invalid_input", 0, 0
        x, _, status, iters = self._solve_qp(ws)
        relaxed = 0
        if x is None and status == "infeasible" and k_t:
            # A leg's smallest support force breaks its torque rows: relax those rows to it (feasible again).
            relaxed = ws.relax_torque_rows()
            if relaxed:
                self._warn("torque_relaxed", f"GRF QP: {relaxed} torque row(s) relaxed to keep the QP feasible")
                x, _, status, iters = self._solve_qp(ws)
            if x is None and status == "infeasible":  # feasible in exact arithmetic: numerical trouble
                self._warn("torque_rows", f"GRF QP ({self.solver}): infeasible with torque limits; solved without")
                x, wrench, status, iters, _ = self._solve_active(w_d, r, nrm, mu, f_min, f_max, s, s_bytes, alpha)
                return x, wrench, status, iters, TORQUE_ROWS_PER_LEG * k_t
        if x is None:
            return None, np.zeros(6), status, iters, 0
        return x, ws.A.dot(x), status, iters, relaxed  # W = A f

    def _torque_inputs(
        self, jacobians: ArrayLike, gravity: ArrayLike | None, tau_max: ArrayLike | None, k: int
    ) -> _TorqueInputs:
        """The torque rows' inputs as float arrays of their full shapes (k_t <= k legs)."""
        J = np.asarray(jacobians, dtype=float)
        if J.ndim != 3 or J.shape[1:] != (3, 3) or J.shape[0] > k:
            raise ValueError(f"jacobians must have shape (k_t, 3, 3) with k_t <= {k}, got {J.shape}")
        k_t = J.shape[0]
        g = np.zeros((k_t, 3)) if gravity is None else np.asarray(gravity, dtype=float)
        if g.shape != (k_t, 3):
            raise ValueError(f"gravity_torques must have shape ({k_t}, 3), got {g.shape}")
        if tau_max is None:
            raise ValueError("torque_max is needed with jacobians")
        t = np.asarray(tau_max, dtype=float)
        if t.shape != (k_t, 3):
            try:
                t = np.broadcast_to(t, (k_t, 3))
            except ValueError:
                raise ValueError(
                    f"torque_max must be a scalar or have shape (3,) or ({k_t}, 3), got {t.shape}"
                ) from None
        t_bytes = t.tobytes()
        if t_bytes != self._checked_torque_max:
            if k_t and t.min() < 0.0:  # NaN passes here: the workspace reports invalid_input
                raise ConfigError(f"torque_max must be >= 0, got {t.min():g}")
            self._checked_torque_max = t_bytes
        return J, g, t

    @staticmethod
    def _coupling(
        jacobians: ArrayLike,
        contacts: Sequence[int],
        legs: Sequence[int],
        torque: _TorqueInputs | None,
        f_min: PerContact,
        k: int,
    ) -> Coupling | None:
        """The coupled contacts' inputs checked (indices in range, f_min <= 0), or None when there are none."""
        J = np.asarray(jacobians, dtype=float)
        contacts, legs = [int(c) for c in contacts], [int(i) for i in legs]
        if J.ndim != 3 or J.shape[1:] != (3, 3) or not (J.shape[0] == len(contacts) == len(legs)):
            raise ValueError(
                f"coupled_jacobians must have shape (k_c, 3, 3) with k_c = len(coupled_contacts) = "
                f"len(coupled_legs), got {J.shape}, {len(contacts)}, {len(legs)}"
            )
        if not contacts:
            return None
        k_t = 0 if torque is None else torque[0].shape[0]
        for c, i in zip(contacts, legs, strict=True):
            if not (k_t <= c < k and 0 <= i < k_t):
                raise ValueError(f"coupled contact {c} on leg {i}: needs k_t <= contact < k and leg < k_t ({k_t}, {k})")
            if f_min[c] > 0.0:  # relax_torque_rows takes the coupled forces' smallest value as zero
                raise ValueError(f"coupled contact {c} must be able to carry nothing (f_min <= 0), got {f_min[c]}")
        return legs, contacts, J

    def _fallback(
        self,
        w_d: NDArray[np.float64],
        r: NDArray[np.float64],
        nrm: NDArray[np.float64],
        mu: PerContact,
        f_max: PerContact,
        status: str,
        iterations: int = 0,
    ) -> GrfSolution:
        """Previous forces clipped into each contact's pyramid with ``0 <= n.f <= f_max`` (or zeros)."""
        k = r.shape[0]
        prev = self._last_forces
        f = np.zeros((k, 3))
        if prev is not None and prev.shape == (k, 3) and np.isfinite(nrm).all():
            try:
                frames = contact_frames(np.broadcast_to(nrm, (k, 3)))
            except ValueError:
                frames = None
            if frames is not None:
                local = np.einsum("kji,kj->ki", frames, prev)  # [t1.f, t2.f, n.f]
                fn = np.clip(local[:, 2], 0.0, np.maximum(np.nan_to_num(f_max, nan=0.0), 0.0))
                face = np.nan_to_num(mu, nan=0.0).clip(min=0.0) * INSCRIBED_FACE  # the pyramid's faces
                bound = face * fn
                local[:, 0] = np.clip(local[:, 0], -bound, bound)
                local[:, 1] = np.clip(local[:, 1], -bound, bound)
                local[:, 2] = fn
                f = np.einsum("kij,kj->ki", frames, local)
        wrench = wrench_matrix(np.nan_to_num(r)) @ f.ravel()  # W = A f
        self._last_forces = _frozen(f)
        return GrfSolution(f, wrench, wrench - w_d, status, self.solver, iterations)

    def _warn(self, kind: str, message: str) -> None:
        now = time.monotonic()
        if now - self._last_warn.get(kind, -np.inf) >= _WARN_PERIOD:
            self._last_warn[kind] = now
            _LOG.warning(message)


def _coupling_among(coupled: Coupling | None, act: list[int]) -> Coupling | None:
    """``coupled`` for the QP of the active contacts ``act`` (indices into the full list): its pairs whose leg
    and contact are both active, renumbered (the legs with torque rows are the first of ``act``)."""
    if coupled is None:
        return None
    pos = {c: j for j, c in enumerate(act)}
    keep = [j for j, (i, c) in enumerate(zip(coupled[0], coupled[1], strict=True)) if i in pos and c in pos]
    if not keep:
        return None
    return [pos[coupled[0][j]] for j in keep], [pos[coupled[1][j]] for j in keep], coupled[2][keep]


def _per_contact(value: ArrayLike, k: int, name: str) -> PerContact:
    """``value`` (a scalar shared by all contacts, or (k,)) as a list of k floats."""
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (k,):
        return value.tolist()  # the common case, first
    if isinstance(value, float | int):
        return [float(value)] * k
    v = np.asarray(value, dtype=float)
    if v.ndim == 0:
        return [float(v)] * k
    if v.shape != (k,):
        raise ValueError(f"{name} must be a scalar or have shape ({k},), got {v.shape}")
    return v.tolist()


def _frozen(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """``a`` made read-only (arrays handed to other components are not shared writable)."""
    a.flags.writeable = False
    return a
