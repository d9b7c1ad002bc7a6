"""The ground-reaction-force distribution problem of the trunk controller (Focchi et al.), as matrices.

The trunk controller asks for a wrench ``W_d = [F; tau]`` (6,) [N, N m] about the CoM, world frame, to be
shared by the k stance contacts as ground reaction forces ``f = [f_1; ...; f_k]`` (3k,) [N] (the forces the
ground exerts on the robot, world frame). With the contact wrench map (paper: ``W = A f``)

    A = [[I_3,          ..., I_3         ],
         [[p_1 - c]x,   ..., [p_k - c]x  ]]                                   (6, 3k)

the forces solve the strictly convex QP

    min_f  (A f - W_d)^T S (A f - W_d) + alpha f^T f
    s.t.   f_min_i <= n_i^T f_i <= f_max_i                (unilateral contact, load/unload ramp)
           |t_ji^T f_i| <= (mu_i / sqrt 2) n_i^T f_i,   j = 1, 2

``mu_i`` is the Coulomb coefficient of the friction cone ``|f_t| <= mu f_n`` at contact i, and the last two
rows are the four-face pyramid inscribed in that cone: the pyramid with faces ``|t_j^T f| <= m n^T f`` has its
edges (the diagonals t1 +- t2) at ``|f_t| = sqrt(2) m n^T f``, so ``m = mu / sqrt 2`` puts them on the cone.
Every force the QP admits is inside the true cone; a force along a tangent axis is limited at
``mu / sqrt 2`` (the pyramid's faces), one along a diagonal at ``mu`` (``mu / sqrt 2`` per axis). ``n_i`` is
the unit contact normal and ``t1_i, t2_i`` are the tangents of :func:`contact_frames`.

As the backends see it, the QP is the dense problem

    min_f  1/2 f^T H f - a^T f     s.t.  C f >= b                             (H (3k, 3k), C (6k, 3k))
    H = A^T S A + alpha I,   a = A^T S W_d                                     (the cost halved, less a constant)

and ``C f >= b`` holds six rows per contact, block diagonal (:func:`friction_constraints`):

    n.f >= f_min,   -n.f >= -f_max,   (m n - t1).f >= 0,   (m n + t1).f >= 0,
                                      (m n - t2).f >= 0,   (m n + t2).f >= 0,   m = mu / sqrt 2.

Optionally, for the first k_t <= k contacts (the stance feet, each the end of one leg of three joints),
the feed-forward torques of the trunk controller ``tau_i = g_i - J_i^T f_i`` are kept within the actuators'
limits (the standard remedy for a GRF QP that knows no torque limits):

    |g_i - J_i^T f_i| <= tau_max_i      (per joint, elementwise)                       (3,) per leg

with ``J_i`` (3, 3) the foot's world-frame Jacobian with respect to its leg's joints [m/rad] and ``g_i`` (3,)
the leg's gravity torques [N m]. They are six more rows per leg, below the 6k friction rows, block diagonal in
f_i like them (:func:`torque_constraints`, :func:`fill_torque_rows`):

    J_i^T f_i >= g_i - tau_max_i,     -J_i^T f_i >= -g_i - tau_max_i.

A contact that acts on a leg's joints without being its foot (a stance leg's shin on an edge, Section V-D)
adds its force to that leg's rows, ``|g_i - J_i^T f_i - J_c^T f_c| <= tau_max_i``, an off-diagonal block
(``Workspace.fill_coupled``); such a contact may carry nothing (f_min <= 0), so with it at zero force the
rows are the leg's own again.

Every constraint is block diagonal but for those couplings, so the QP is feasible iff each leg's own rows
are, with its coupled contacts unloaded. The force
``f0_i = max(f_min_i, 0) n_i`` satisfies the leg's normal bounds and its pyramid; where the solver finds the QP
infeasible, the torque rows that f0_i breaks (the smallest support force already asks for more than the
limit, e.g. near a singular leg) are relaxed to their value at f0_i (``b <- min(b, C_row f0_i)``,
:func:`relax_torque_rows`) and the QP solved again: it is then feasible, the torque as close to the limit as
the support allows, and the relaxed rows are counted. (Checking f0 on every tick instead would cost more than
the rows themselves; infeasibility is rare.)

The per-contact maths is written once, on plain floats (:func:`unit_frames`, :func:`pyramid_block_values`):
for the k <= 8 contacts of a legged robot float arithmetic beats numpy calls on tiny arrays (the constraint
matrix is rebuilt whenever a normal or mu changes), and the numpy-facing functions (:func:`contact_frames`,
:func:`friction_constraints`) are built on it rather than beside it, as is the controller's in-place
workspace (:mod:`~quadcrawl.control.grf_qp.workspace`): one formula, no float "twin" of a numpy function.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadcrawl.errors import ConfigError

__all__ = [
    "BIG_FORCE",
    "INSCRIBED_FACE",
    "ROWS_PER_CONTACT",
    "TORQUE_ROWS_PER_LEG",
    "block_indices",
    "contact_frame",
    "contact_frames",
    "force_rows",
    "friction_constraints",
    "normal_force_rhs",
    "pyramid_block_values",
    "fill_torque_rows",
    "relax_torque_rows",
    "skew_map",
    "torque_blocks",
    "torque_constraints",
    "unit_frames",
    "wrench_matrix",
]

INSCRIBED_FACE = 1.0 / math.sqrt(2.0)
"""Face coefficient of the inscribed four-face pyramid per unit cone coefficient: ``m = mu * INSCRIBED_FACE``
[-]."""

ROWS_PER_CONTACT = 6
"""Rows of ``C f >= b`` per contact: n.f >= f_min, -n.f >= -f_max and the four pyramid faces."""

TORQUE_ROWS_PER_LEG = 6
"""Rows of ``C f >= b`` per leg with torque limits: ``J^T f >= g - tau_max`` and ``-J^T f >= -g - tau_max``."""

BIG_FORCE = 1e9  # [N] stands for an infinite upper normal-force bound inside the solvers


# ---------------------------------------------------------------------------------------------------------
# Contact frames
# ---------------------------------------------------------------------------------------------------------


def unit_frames(normals: list[list[float]]) -> list[tuple[float, ...]]:
    """Frames of k contact normals as plain floats: per contact ``(nx, ny, nz, t1x, t1y, t1z, t2x, t2y, t2z)``,
    with n normalised here and ``t1 x t2 = n``.

    The branch-free construction of Duff et al. (2017, "Building an orthonormal basis, revisited"),
    accurate for every unit vector, including ``n = -z`` and normals in the xy plane.

    Raises:
        ValueError: a zero or non-finite normal.
    """
    out = []
    for x, y, z in normals:
        norm = math.sqrt(x * x + y * y + z * z)
        if not (norm > 1e-12 and math.isfinite(norm)):
            raise ValueError(f"contact normals must be finite and non-zero, got {[x, y, z]}")
        x, y, z = x / norm, y / norm, z / norm
        sign = math.copysign(1.0, z)
        a = -1.0 / (sign + z)
        b = x * y * a
        out.append((x, y, z, 1.0 + sign * x * x * a, sign * b, -sign * x, b, sign + y * y * a, -y))
    return out


def contact_frames(normals: ArrayLike) -> NDArray[np.float64]:
    """Right-handed orthonormal frames ``[t1, t2, n]`` (as columns) for k contact normals.

    Args:
        normals: (k, 3) contact normals in the world frame; normalised here (need not be unit).

    Returns:
        (k, 3, 3) array R with ``R[i] = [t1_i, t2_i, n_i]`` as columns, ``det R[i] = +1``: the frames of the
        QP's friction pyramids (:func:`unit_frames`).

    Raises:
        ValueError: the wrong shape, or a zero or non-finite normal.
    """
    n = np.asarray(normals, dtype=float)
    if n.ndim != 2 or n.shape[1] != 3:
        raise ValueError(f"normals must have shape (k, 3), got {n.shape}")
    rows = np.array(unit_frames(n.tolist()), dtype=float).reshape(-1, 3, 3)  # rows n, t1, t2
    return rows[:, [1, 2, 0]].transpose(0, 2, 1).copy()


def contact_frame(n: ArrayLike) -> NDArray[np.float64]:
    """Right-handed orthonormal frame ``[t1, t2, n]`` (as columns) for one contact normal.

    Args:
        n: (3,) contact normal in the world frame; normalised here.

    Returns:
        (3, 3) rotation whose columns are the tangents t1, t2 and the unit normal n (t1 x t2 = n).
    """
    v = np.asarray(n, dtype=float)
    if v.shape != (3,):
        raise ValueError(f"normal must have shape (3,), got {v.shape}")
    return contact_frames(v[None, :])[0]


# ---------------------------------------------------------------------------------------------------------
# Wrench map A
# ---------------------------------------------------------------------------------------------------------


_SKEW_MAP_CACHE: dict[int, NDArray[np.float64]] = {}

# [r]x = [[0, -z, y], [z, 0, -x], [-y, x, 0]]: (row, column, component of r, sign) of its non-zero entries
_SKEW_PATTERN = ((0, 1, 2, -1.0), (0, 2, 1, 1.0), (1, 0, 2, 1.0), (1, 2, 0, -1.0), (2, 0, 1, -1.0), (2, 1, 0, 1.0))


def skew_map(k: int) -> NDArray[np.float64]:
    """Matrix M (9k, 3k) of the skew blocks of A: ``A[3:].ravel() = M @ r.ravel()`` for r (k, 3), A (6, 3k).

    Each row of M holds one ``+-1`` (or none), so ``M @ r`` copies (and signs) entries of r exactly; one
    matrix-vector product is cheaper than a fancy-indexed scatter for the small k of the control loop.
    Cached per k, read-only.
    """
    M = _SKEW_MAP_CACHE.get(k)
    if M is None:
        M = np.zeros((9 * k, 3 * k))
        for i in range(k):
            for row, col, comp, sign in _SKEW_PATTERN:
                M[row * 3 * k + 3 * i + col, 3 * i + comp] = sign
        M.flags.writeable = False
        _SKEW_MAP_CACHE[k] = M
    return M


def force_rows(k: int) -> NDArray[np.float64]:
    """Top rows of A, ``[I3, ..., I3]`` (3, 3k): the total force of the k contact forces."""
    return np.tile(np.eye(3), k)


def wrench_matrix(contacts_rel_com: ArrayLike) -> NDArray[np.float64]:
    """Contact wrench map A of ``W = A f`` (Focchi et al., trunk controller).

    Args:
        contacts_rel_com: (k, 3) contact positions relative to the CoM, ``p_i - c``, world frame [m].

    Returns:
        (6, 3k) matrix ``[[I3, ..., I3], [[p_1 - c]x, ..., [p_k - c]x]]`` mapping stacked forces [N] to the
        wrench [N; N m] about the CoM.
    """
    r = np.asarray(contacts_rel_com, dtype=float)
    if r.ndim != 2 or r.shape[1] != 3:
        raise ValueError(f"contacts_rel_com must have shape (k, 3), got {r.shape}")
    k = r.shape[0]
    A = np.empty((6, 3 * k))
    A[:3] = force_rows(k)
    skew_map(k).dot(r.reshape(-1), out=A[3:].reshape(-1))
    return A


# ---------------------------------------------------------------------------------------------------------
# Friction pyramid and normal-force bounds: C f >= b
# ---------------------------------------------------------------------------------------------------------


def pyramid_block_values(normals: list[list[float]], mu: list[float]) -> list[float]:
    """Entries of the diagonal blocks of C, contact by contact, row by row (6 rows x 3 per contact).

    Args:
        normals: k contact normals [x, y, z], world frame (normalised here).
        mu: k cone coefficients [-]; the pyramid's faces are at ``mu * INSCRIBED_FACE``.

    Raises:
        ValueError: a zero or non-finite normal, or a non-finite mu.
        ConfigError: a negative mu.
    """
    vals: list[float] = []
    add = vals.extend
    for (x, y, z, t1x, t1y, t1z, t2x, t2y, t2z), m in zip(unit_frames(normals), mu, strict=True):
        if not math.isfinite(m):
            raise ValueError(f"mu must be finite, got {m}")
        if m < 0.0:
            raise ConfigError(f"mu must be >= 0, got {m}")
        face = m * INSCRIBED_FACE
        mx, my, mz = face * x, face * y, face * z
        # fmt: off
        add((
            x, y, z,  # n.f >= f_min
            -x, -y, -z,  # -n.f >= -f_max
            mx - t1x, my - t1y, mz - t1z,  # (m n - t1).f >= 0
            mx + t1x, my + t1y, mz + t1z,  # (m n + t1).f >= 0
            mx - t2x, my - t2y, mz - t2z,  # (m n - t2).f >= 0
            mx + t2x, my + t2y, mz + t2z,  # (m n + t2).f >= 0
        ))
        # fmt: on
    return vals


_BLOCK_INDEX_CACHE: dict[int, NDArray[np.intp]] = {}


def block_indices(k: int) -> NDArray[np.intp]:
    """Flat indices into C (6k, 3k) of its diagonal blocks, in the order of :func:`pyramid_block_values`."""
    idx = _BLOCK_INDEX_CACHE.get(k)
    if idx is None:
        i, j, c = np.meshgrid(np.arange(k), np.arange(ROWS_PER_CONTACT), np.arange(3), indexing="ij")
        idx = ((ROWS_PER_CONTACT * i + j) * 3 * k + 3 * i + c).ravel()
        idx.flags.writeable = False
        _BLOCK_INDEX_CACHE[k] = idx
    return idx


def normal_force_rhs(b_rows: NDArray[np.float64], f_min: list[float], f_max: list[float]) -> None:
    """Write the normal-force bounds of ``b`` into ``b_rows`` (k, 6) (a view of b): ``f_min`` and
    ``-f_max`` (an infinite ``f_max`` as :data:`BIG_FORCE`); the pyramid rows are left as they are (zero)."""
    b_rows[:, 0] = f_min
    b_rows[:, 1] = [-min(hi, BIG_FORCE) for hi in f_max]  # NaN stays NaN, as in np.minimum


def friction_constraints(
    normals: ArrayLike, mu: ArrayLike, f_min: ArrayLike, f_max: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Unilateral, load-bound and inscribed friction-pyramid constraints as ``C f >= b``.

    Per contact i, with frame ``[t1, t2, n] = contact_frame(n_i)`` and ``m = mu_i / sqrt 2``, the six rows are
    ``n.f >= f_min``, ``-n.f >= -f_max``, ``(m n -+ t1).f >= 0``, ``(m n -+ t2).f >= 0``: the four-face pyramid
    inscribed in the cone ``|f_t| <= mu n.f``.

    Args:
        normals: (k, 3) contact normals, world frame (normalised here).
        mu: (k,) or scalar friction-cone coefficients [-], >= 0.
        f_min: (k,) or scalar lower bounds on the normal force [N].
        f_max: (k,) or scalar upper bounds on the normal force [N] (``inf`` allowed).

    Returns:
        C (6k, 3k) and b (6k,), rows ordered contact by contact.

    Raises:
        ValueError: the wrong shapes, a zero or non-finite normal, a non-finite mu.
        ConfigError: a negative mu.
    """
    n = np.asarray(normals, dtype=float)
    if n.ndim != 2 or n.shape[1] != 3:
        raise ValueError(f"normals must have shape (k, 3), got {n.shape}")
    k = n.shape[0]

    def per_contact(v: ArrayLike) -> list[float]:
        return np.broadcast_to(np.asarray(v, dtype=float), (k,)).tolist()

    C = np.zeros((ROWS_PER_CONTACT * k, 3 * k))
    C.ravel()[block_indices(k)] = pyramid_block_values(n.tolist(), per_contact(mu))
    b = np.zeros(ROWS_PER_CONTACT * k)
    normal_force_rhs(b.reshape(k, ROWS_PER_CONTACT), per_contact(f_min), per_contact(f_max))
    return C, b


# ---------------------------------------------------------------------------------------------------------
# Joint-torque limits of the feed-forward: |g_i - J_i^T f_i| <= tau_max_i, rows below the friction rows
# ---------------------------------------------------------------------------------------------------------

_SIGN_ROWS = np.array([1.0, -1.0]).reshape(1, 2, 1)  # the two sides of |.| <= tau_max
_SIGN_ROWS.flags.writeable = False


def torque_blocks(C: NDArray[np.float64], k: int, k_t: int) -> NDArray[np.float64]:
    """A writable (k_t, 2, 3, 3) view on the torque blocks of C (6k + 6k_t, 3k), C-contiguous.

    Entry ``[i, s, j, c]`` is ``C[6k + 6i + 3s + j, 3i + c]``: leg i's rows (side s = 0: ``+J^T``, s = 1:
    ``-J^T``, joint j) over its force's columns; the blocks are a strided view, so writing them writes C with
    no index arrays.
    """
    if k_t > k:
        raise ValueError(f"torque rows for {k_t} legs need as many contacts, got {k}")
    shape = (ROWS_PER_CONTACT * k + TORQUE_ROWS_PER_LEG * k_t, 3 * k)
    if C.shape != shape or not C.flags.c_contiguous:
        raise ValueError(f"C must be C-contiguous with shape {shape}, got {C.shape}")
    item = C.itemsize
    row = 3 * k * item  # one row of C
    return np.lib.stride_tricks.as_strided(
        C[ROWS_PER_CONTACT * k :],
        shape=(k_t, 2, 3, 3),
        strides=(TORQUE_ROWS_PER_LEG * row + 3 * item, 3 * row, row, item),
        writeable=True,
    )


def fill_torque_rows(
    blocks: NDArray[np.float64],
    b_legs: NDArray[np.float64],
    jacobians: NDArray[np.float64],
    gravity_torques: NDArray[np.float64],
    torque_max: NDArray[np.float64],
) -> bool:
    """Write the torque rows of k_t legs into C (through ``blocks``, :func:`torque_blocks`) and b (``b_legs``,
    a (k_t, 2, 3) view of b's torque part): three numpy operations, the whole cost per control tick.

    Args:
        blocks: (k_t, 2, 3, 3) view of C's torque blocks.
        b_legs: (k_t, 2, 3) view of b's torque rows.
        jacobians: (k_t, 3, 3) ``J_i = d p_foot_W / d q_leg`` [m/rad].
        gravity_torques: (k_t, 3) ``g_i`` [N m], the torques at zero contact force.
        torque_max: (k_t, 3) limits of ``|g_i - J_i^T f_i|`` [N m], >= 0.

    Returns:
        False when an input is not finite (NaN or inf in J, g or tau_max: the rows must not be solved).
    """
    np.multiply(jacobians.transpose(0, 2, 1)[:, None], _SIGN_ROWS[..., None], out=blocks)  # +J^T, -J^T
    np.multiply(gravity_torques[:, None], _SIGN_ROWS, out=b_legs)  # +g, -g
    b_legs -= torque_max[:, None]  # J^T f >= g - tau_max,  -J^T f >= -g - tau_max
    b_flat, j_flat = b_legs.reshape(-1), jacobians.reshape(-1)
    return math.isfinite(b_flat.dot(b_flat) + j_flat.dot(j_flat))  # NaN or inf anywhere (dot: cheaper than sum)


def relax_torque_rows(b_legs: NDArray[np.float64], jacobians: NDArray[np.float64], f0: NDArray[np.float64]) -> int:
    """Relax the torque rows that each leg's smallest support force ``f0`` breaks: ``b <- min(b, C_row f0)``.

    Every constraint of the QP is block diagonal but for coupled contacts (a stance leg's shin in its leg's
    torque rows, :meth:`~quadcrawl.control.grf_qp.workspace.Workspace.fill_coupled`), whose f_min is <= 0, so
    their smallest force is zero; ``f0_i = max(f_min_i, 0) n_i`` meets leg i's normal bounds and pyramid, so
    after this the QP is feasible (``f0`` with zero coupled forces is a feasible point); rows ``f0`` meets
    keep their bounds.

    Args:
        b_legs: (k_t, 2, 3) view of b's torque rows, as :func:`fill_torque_rows` wrote them.
        jacobians: (k_t, 3, 3) the legs' Jacobians [m/rad].
        f0: (k_t, 3) the legs' smallest support forces [N].

    Returns:
        The number of rows relaxed.
    """
    at_f0 = np.matmul(f0[:, None], jacobians) * _SIGN_ROWS  # (k_t, 2, 3): the rows' values +-J^T f0
    broken = b_legs > at_f0
    np.minimum(b_legs, at_f0, out=b_legs)
    return int(broken.sum())


def torque_constraints(
    jacobians: ArrayLike,
    gravity_torques: ArrayLike,
    torque_max: ArrayLike,
    normals: ArrayLike,
    f_min: ArrayLike = 0.0,
    k: int | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], int]:
    """Torque-limit rows ``|g_i - J_i^T f_i| <= tau_max_i`` of the first k_t contacts as ``C_t f >= b_t``.

    Args:
        jacobians: (k_t, 3, 3) foot Jacobians with respect to each leg's joints, world frame [m/rad].
        gravity_torques: (k_t, 3) the legs' gravity torques [N m].
        torque_max: (k_t, 3), (3,) or scalar torque limits [N m], >= 0.
        normals: (k_t, 3) contact normals (normalised here), for the relaxation.
        f_min: (k_t,) or scalar lower normal-force bounds [N].
        k: number of contacts (columns ``3k``), default k_t.

    Returns:
        C_t (6 k_t, 3k), b_t (6 k_t,) (leg by leg: ``+J^T`` rows, then ``-J^T`` rows) and the number of rows
        relaxed so that ``max(f_min, 0) n`` satisfies them.
    """
    J = np.asarray(jacobians, dtype=float)
    if J.ndim != 3 or J.shape[1:] != (3, 3):
        raise ValueError(f"jacobians must have shape (k, 3, 3), got {J.shape}")
    k_t = J.shape[0]
    k = k_t if k is None else k
    n = np.asarray(normals, dtype=float)
    if n.shape != (k_t, 3):
        raise ValueError(f"normals must have shape ({k_t}, 3), got {n.shape}")
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    g = np.broadcast_to(np.asarray(gravity_torques, dtype=float), (k_t, 3))
    tau_max = np.broadcast_to(np.asarray(torque_max, dtype=float), (k_t, 3))
    f_lo = np.broadcast_to(np.asarray(f_min, dtype=float), (k_t,))
    C = np.zeros((ROWS_PER_CONTACT * k + TORQUE_ROWS_PER_LEG * k_t, 3 * k))
    b = np.zeros(C.shape[0])
    b_legs = b[ROWS_PER_CONTACT * k :].reshape(k_t, 2, 3)
    if not fill_torque_rows(torque_blocks(C, k, k_t), b_legs, J, g, tau_max):
        raise ValueError("jacobians, gravity_torques and torque_max must be finite")
    relaxed = relax_torque_rows(b_legs, J, n * np.maximum(f_lo, 0.0)[:, None])
    return C[ROWS_PER_CONTACT * k :].copy(), b[ROWS_PER_CONTACT * k :].copy(), relaxed
