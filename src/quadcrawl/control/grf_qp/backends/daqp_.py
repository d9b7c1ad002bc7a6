"""daqp backend (primal active set, optional): see :mod:`..backends`."""

from __future__ import annotations

from typing import TYPE_CHECKING

import daqp
import numpy as np

from quadcrawl.control.grf_qp.backends import INF_ROW

if TYPE_CHECKING:
    from quadcrawl.control.grf_qp.backends import BackendResult
    from quadcrawl.control.grf_qp.workspace import Workspace

__all__ = ["solve"]


def solve(ws: Workspace) -> BackendResult:
    """Solve the workspace's QP with daqp; ``ws.backend_state`` holds the upper bounds and the linear term."""
    # daqp: min 1/2 x^T H x + g^T x  s.t.  blower <= A x <= bupper;  H x + g + A^T lam = 0 (lam <= 0 on blower)
    if ws.backend_state is None:
        ws.backend_state = (np.full(ws.m, INF_ROW), np.empty(ws.n))
    upper, g = ws.backend_state
    np.negative(ws.a, out=g)
    x, _, exitflag, info = daqp.solve(ws.H, g, ws.C, upper, ws.b)
    if exitflag < 1:  # 1 optimal, 2 soft optimal; -1 infeasible; others: cycling, iteration limit, ...
        return None, None, "infeasible" if exitflag == -1 else "solver_error", 0
    return np.asarray(x), -info["lam"], "optimal", int(info["iterations"])
