"""Preallocated matrices of the GRF QP for one problem size, and what is cached between control ticks.

The dense QP a backend solves (see :mod:`quadcrawl.control.grf_qp.problem`):

    min_f  1/2 f^T H f - a^T f     s.t.  C f >= b,     H = A^T S A + alpha I,  a = A^T S W_d

Per tick only the contact positions and the desired wrench change; the constraint matrix C (normals and mu),
its right-hand side b (the normal-force bounds) and the S and alpha blocks change at gait events and during
load ramps, so they are rebuilt only when their inputs differ from the cached ones. The torque-limit rows of
the first k_t contacts (``|g_i - J_i^T f_i| <= tau_max_i``, below the friction rows) follow the leg
Jacobians, which change every tick: they are written every call, through a strided view on their blocks of C
(:func:`~quadcrawl.control.grf_qp.problem.torque_blocks`), three small numpy operations; only when a solver
finds the QP infeasible are the rows relaxed (:meth:`Workspace.relax_torque_rows`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quadcrawl.control.grf_qp.problem import (
    ROWS_PER_CONTACT,
    TORQUE_ROWS_PER_LEG,
    block_indices,
    fill_torque_rows,
    force_rows,
    normal_force_rhs,
    pyramid_block_values,
    relax_torque_rows,
    skew_map,
    torque_blocks,
)

__all__ = ["Coupling", "Workspace"]

Coupling = tuple[list[int], list[int], NDArray[np.float64]]
"""``(legs, contacts, J_c (k_c, 3, 3))``: contact ``contacts[j]`` acts on the joints of the leg with torque rows
``legs[j]`` through ``J_c[j] = d p_c / d q_leg`` (world frame) [m/rad]."""


class Workspace:
    """The matrices of the QP with k contacts (the first k_t of them with torque-limit rows), filled in place,
    and the keys of what they were built for.

    What the backends read: ``H`` (n, n), ``a`` (n,), ``C`` (m, n), ``Ct`` (its (n, m) transpose, a view),
    ``b`` (m,), ``n = 3k``, ``m = 6k + 6k_t``, and ``backend_state``, where a backend keeps what it reuses between
    calls (its own arrays, a solver object); a workspace belongs to one :class:`~.GrfQp`, hence one backend.

    ``A`` and ``SA`` (= S A) are the top rows of ``AA = [A; alpha I]`` and ``SAA = [S A; I]``, so that one
    product ``AA^T SAA = A^T S A + alpha I`` gives the Hessian. Their constant blocks are rewritten only when
    S or alpha change; the skew blocks (the contact positions) are filled on every call.
    """

    __slots__ = (
        "A",
        "AA",
        "SA",
        "SAA",
        "A_bot",
        "SA_bot",
        "M",
        "MS",
        "H",
        "a",
        "Ha",
        "Ha_ones",
        "b",
        "b_rows",
        "C",
        "Ct",
        "c_idx",
        "key",
        "b_key",
        "s_key",
        "alpha",
        "alpha_diag",
        "n",
        "m",
        "k_t",
        "t_blocks",
        "b_legs",
        "unit_normals",
        "f_min_t",
        "f0",
        "f0_stale",
        "jacobians",
        "coupled_blocks",
        "backend_state",
    )

    def __init__(self, k: int, k_t: int = 0) -> None:
        self.n = 3 * k
        self.k_t = k_t
        self.m = ROWS_PER_CONTACT * k + TORQUE_ROWS_PER_LEG * k_t
        self.AA = np.zeros((6 + self.n, self.n))
        self.A = self.AA[:6]  # (6, n) views
        self.A[:3, :] = force_rows(k)
        self.SAA = np.zeros((6 + self.n, self.n))
        self.alpha_diag = self.AA[6:].reshape(-1)[:: self.n + 1]  # view on the diagonal of the alpha I block
        self.SAA[6:] = np.eye(self.n)
        self.SA = self.SAA[:6]
        self.A_bot = self.AA[3:6].reshape(-1)  # flat views on the skew blocks
        self.SA_bot = self.SAA[3:6].reshape(-1)
        self.M = skew_map(k)  # A_bot = M @ r.ravel()
        self.MS = np.empty_like(self.M)  # SA_bot = MS @ r.ravel() (M with the torque weights)
        self.Ha = np.empty(self.n * self.n + self.n)  # H and a in one buffer: one sum checks both are finite
        self.Ha_ones = np.ones(self.Ha.size)
        self.H = self.Ha[: self.n * self.n].reshape(self.n, self.n)  # contiguous views
        self.a = self.Ha[self.n * self.n :]
        self.b = np.zeros(self.m)  # pyramid rows stay 0
        self.b_rows = self.b[: ROWS_PER_CONTACT * k].reshape(k, ROWS_PER_CONTACT)
        self.C = np.zeros((self.m, self.n))  # off-diagonal blocks stay 0
        self.c_idx = block_indices(k)
        self.Ct = self.C.T  # (n, m) view, what quadprog expects
        self.key: tuple[bytes, list[float]] | None = None  # normals and mu the cached C was built for
        self.b_key: tuple[list[float], list[float]] | None = None  # f_min, f_max the cached b was built for
        self.s_key: bytes | None = None  # weights the S blocks were built for
        self.alpha: float | None = None  # alpha the alpha I block was built for
        # torque rows: views on their blocks of C and rows of b, the unit normals (C's n.f >= f_min rows)
        self.t_blocks = torque_blocks(self.C, k, k_t)
        self.b_legs = self.b[ROWS_PER_CONTACT * k :].reshape(k_t, 2, 3)
        self.unit_normals = np.lib.stride_tricks.as_strided(
            self.C,
            shape=(k_t, 3),
            strides=((ROWS_PER_CONTACT * self.n + 3) * self.C.itemsize, self.C.itemsize),
            writeable=False,
        )  # read-only view: row 6i of C holds n_i in columns 3i..3i+2
        self.f_min_t = np.zeros(k_t)  # f_min of the k_t legs, as an array (refreshed with b_key)
        self.f0 = np.zeros((k_t, 3))  # the legs' smallest support forces max(f_min, 0) n [N]
        self.f0_stale = True  # f0 follows the normals (key) and f_min (b_key)
        self.jacobians: NDArray[np.float64] | None = None  # J of the last fill, for relax_torque_rows
        self.coupled_blocks: list[tuple[int, int]] = []  # (leg, contact) blocks of C the last fill coupled
        self.backend_state: Any = None

    def fill(
        self,
        w_d: NDArray[np.float64],
        r: NDArray[np.float64],
        normals: NDArray[np.float64],
        mu: list[float],
        f_min: list[float],
        f_max: list[float],
        s: NDArray[np.float64],
        s_bytes: bytes,
        alpha: float,
        torque: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | None = None,
        coupled: Coupling | None = None,
    ) -> bool:
        """Write the QP for these inputs into H, a, C and b; C, b and the S and alpha blocks only where their
        inputs changed since the last call, the torque rows every call.

        Args:
            w_d: (6,) desired wrench [N; N m].
            r: (k, 3) contact positions relative to the CoM [m].
            normals: (k, 3), or (3,) shared, contact normals (normalised here).
            mu: k friction-cone coefficients [-] (the pyramid's faces at ``mu / sqrt 2``).
            f_min, f_max: k bounds of the normal forces [N] (``inf`` allowed for f_max).
            s: (6,) diagonal of S; ``s_bytes`` is ``s.tobytes()``, the cache key of its blocks.
            alpha: regularisation weight, > 0.
            torque: with k_t > 0, ``(J (k_t, 3, 3) [m/rad], g (k_t, 3) [N m], tau_max (k_t, 3) [N m])`` of
                the first k_t contacts' legs: the rows ``|g_i - J_i^T f_i| <= tau_max_i``.
            coupled: ``(legs, contacts, J_c (k_c, 3, 3))``: contact ``contacts[j]`` (>= k_t, e.g. a shin) acts
                on leg ``legs[j]``'s joints (< k_t) through J_c[j], so that leg's rows become
                ``|g_i - J_i^T f_i - J_c^T f_c| <= tau_max_i`` (see :meth:`fill_coupled`).

        Returns:
            False when the problem is not finite: a zero or non-finite normal, a non-finite mu, or NaN or inf
            in r, s, alpha, w_d or the torque rows' inputs (the workspace must then not be solved).

        Raises:
            ConfigError: a negative mu.
        """
        # C (6k, 3k): normals and mu
        key = (normals.tobytes(), mu)
        if key != self.key:
            rows = normals.tolist() if normals.ndim == 2 else [normals.tolist()] * (self.n // 3)
            self.key = None
            try:
                self.C.ravel()[self.c_idx] = pyramid_block_values(rows, mu)
            except ValueError:
                return False
            self.key = key
            self.f0_stale = True
        # b: f_min <= n.f <= f_max, the pyramid rows are 0
        b_key = (f_min, f_max)
        if b_key != self.b_key:
            normal_force_rhs(self.b_rows, f_min, f_max)
            self.f_min_t[:] = f_min[: self.k_t]
            self.b_key = b_key
            self.f0_stale = True
        # the S and alpha blocks
        if s_bytes != self.s_key:
            self.SA[:3, :] = self.A[:3, :] * s[:3, None]  # S_F [I3 ... I3]
            np.multiply(self.M, np.repeat(s[3:], self.n)[:, None], out=self.MS)  # row 3 n + j: weight s[3 + j]
            self.s_key = s_bytes
        if alpha != self.alpha:
            self.alpha_diag[:] = alpha
            self.alpha = alpha
        # W = A f; H = A^T S A + alpha I = [A; alpha I]^T [S A; I]; linear term a = A^T S W_d.
        r_flat = r.reshape(-1)
        self.M.dot(r_flat, out=self.A_bot)  # skew blocks [p_i - c]x
        self.MS.dot(r_flat, out=self.SA_bot)  # their rows scaled by the torque weights
        self.AA.T.dot(self.SAA, out=self.H)
        w_d.dot(self.SA, out=self.a)
        if self.k_t:
            if torque is None:
                raise ValueError(f"a workspace with torque rows for {self.k_t} legs needs (J, g, tau_max)")
            if not fill_torque_rows(self.t_blocks, self.b_legs, *torque):  # NaN or inf in J, g or tau_max
                return False
            self.jacobians = torque[0]
        if (coupled is not None or self.coupled_blocks) and not self.fill_coupled(coupled):
            return False
        return math.isfinite(self.Ha.dot(self.Ha_ones))  # NaN or inf in any entry of H or a

    def fill_coupled(self, coupled: Coupling | None) -> bool:
        """Write the off-diagonal torque blocks of contacts that act on another contact's leg (a stance leg's
        shin, Section V-D): ``+J_c^T`` and ``-J_c^T`` in leg i's torque rows over the contact's columns, so that
        its force counts in that leg's feed-forward ``g_i - J_i^T f_i - J_c^T f_c``. The blocks of the last
        call are zeroed first (the workspace is shared by ticks with other couplings). False when a J_c is
        not finite."""
        base = ROWS_PER_CONTACT * (self.n // 3)
        C = self.C
        for leg, c in self.coupled_blocks:
            r0 = base + TORQUE_ROWS_PER_LEG * leg
            C[r0 : r0 + TORQUE_ROWS_PER_LEG, 3 * c : 3 * c + 3] = 0.0
        self.coupled_blocks = []
        if coupled is None:
            return True
        legs, contacts, J_c = coupled
        if not math.isfinite(J_c.reshape(-1).dot(J_c.reshape(-1))):
            return False
        for leg, c, J in zip(legs, contacts, J_c, strict=True):
            r0 = base + TORQUE_ROWS_PER_LEG * leg
            C[r0 : r0 + 3, 3 * c : 3 * c + 3] = J.T  # J^T f >= g - tau_max: the coupled force adds J_c^T f_c
            C[r0 + 3 : r0 + 6, 3 * c : 3 * c + 3] = -J.T
            self.coupled_blocks.append((leg, c))
        return True

    def relax_torque_rows(self) -> int:
        """Relax the torque rows that each leg's smallest support force ``max(f_min, 0) n`` breaks (after a
        fill, when the QP was found infeasible); returns how many (0: the torque rows were not the cause)."""
        if not self.k_t or self.jacobians is None:
            return 0
        if self.f0_stale:
            np.multiply(self.unit_normals, np.maximum(self.f_min_t, 0.0)[:, None], out=self.f0)
            self.f0_stale = False
        return relax_torque_rows(self.b_legs, self.jacobians, self.f0)
