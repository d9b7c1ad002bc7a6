"""Solver backends of the GRF QP, one module per solver, all behind one function signature (as qpsolvers).

Each backend module ``<name>_`` defines ``solve(ws)``: it solves the dense QP held by a
:class:`~quadcrawl.control.grf_qp.workspace.Workspace`,

    min_x  1/2 x^T H x - a^T x     s.t.  C x >= b,

and returns ``(x, z, status, iterations)``: the solution x (n,), the multipliers z (m,) of ``C x >= b`` in
the convention ``H x - a = C^T z, z >= 0``, the status (``"optimal"``, ``"infeasible"`` or
``"solver_error"``) and the solver's iteration count. When the status is not ``"optimal"``, x and z are None.
A backend never raises on numerical trouble.

:func:`solve_function` maps a name of :data:`SOLVERS` to its ``solve``, importing the backend (and the
solver's package) on first use: only quadprog is a runtime dependency; daqp and proxsuite are optional.
The trailing underscore of the module names keeps them apart from the solvers' own packages.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from quadcrawl.errors import ConfigError

if TYPE_CHECKING:
    from quadcrawl.control.grf_qp.workspace import Workspace

__all__ = ["INF_ROW", "SOLVERS", "BackendResult", "SolveFunction", "solve_function"]

SOLVERS: tuple[str, ...] = ("quadprog", "daqp", "proxsuite")
"""Names accepted by :class:`~quadcrawl.control.grf_qp.GrfQp`, each also the name of the solver's package."""

INF_ROW = 1e20  # upper bound of the one-sided rows C x >= b for the two-sided interfaces (daqp, proxsuite)

BackendResult = tuple[NDArray[np.float64] | None, NDArray[np.float64] | None, str, int]
"""``(x, z, status, iterations)`` of one backend call."""

SolveFunction = Callable[["Workspace"], BackendResult]
"""The signature every backend's ``solve`` has."""

_SOLVE_FUNCTIONS: dict[str, SolveFunction] = {}  # name -> solve, filled as the backends are imported


def solve_function(name: str) -> SolveFunction:
    """The ``solve`` of backend ``name``, imported on first use.

    Raises:
        ConfigError: ``name`` is not one of :data:`SOLVERS`, or the solver's package is not installed.
    """
    if name not in SOLVERS:
        raise ConfigError(f"solver must be one of {SOLVERS}, got {name!r}")
    try:
        importlib.import_module(name)  # checked on every call: the backend module may be cached, the package gone
        fn = _SOLVE_FUNCTIONS.get(name)
        if fn is None:
            fn = _SOLVE_FUNCTIONS[name] = importlib.import_module(f"{__name__}.{name}_").solve
    except ImportError as exc:
        raise ConfigError(
            f"solver {name!r} needs the Python package {name!r}, which is not installed "
            f"(pip install {name}); quadprog is always available"
        ) from exc
    return fn
