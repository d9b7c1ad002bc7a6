"""quadprog backend (Goldfarb-Idnani dual active set; the runtime dependency): see :mod:`..backends`."""

from __future__ import annotations

from typing import TYPE_CHECKING

import quadprog

if TYPE_CHECKING:
    from quadcrawl.control.grf_qp.backends import BackendResult
    from quadcrawl.control.grf_qp.workspace import Workspace

__all__ = ["solve"]


def solve(ws: Workspace) -> BackendResult:
    """Solve the workspace's QP with quadprog."""
    # quadprog: min 1/2 x^T G x - a^T x  s.t.  C^T x >= b (its C is our C^T); G x - a = C lagr, lagr >= 0
    try:
        x, _, _, iterations, lagr, _ = quadprog.solve_qp(ws.H, ws.a, ws.Ct, ws.b, 0)
    except ValueError as exc:  # "constraints are inconsistent" or "matrix G is not positive definite"
        return None, None, "infeasible" if "inconsistent" in str(exc) else "solver_error", 0
    return x, lagr, "optimal", int(iterations[0])
