"""proxsuite (ProxQP dense, augmented Lagrangian, optional) backend: see :mod:`..backends`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from proxsuite import proxqp

from quadcrawl.control.grf_qp.backends import INF_ROW

if TYPE_CHECKING:
    from quadcrawl.control.grf_qp.backends import BackendResult
    from quadcrawl.control.grf_qp.workspace import Workspace

__all__ = ["solve"]

_SOLVED = proxqp.QPSolverOutput.PROXQP_SOLVED
_PRIMAL_INFEASIBLE = proxqp.QPSolverOutput.PROXQP_PRIMAL_INFEASIBLE
EPS_ABS = 1e-9  # absolute tolerance on the primal and dual residuals [N, 1/N]


@dataclass(slots=True)
class _State:
    """What one workspace keeps between calls: the solver object and its bound arrays."""

    qp: Any  # proxqp.dense.QP
    upper: NDArray[np.float64]
    g: NDArray[np.float64]
    initialised: bool = False


def solve(ws: Workspace) -> BackendResult:
    """Solve the workspace's QP with ProxQP (dense); ``ws.backend_state`` keeps the solver for warm updates."""
    # proxsuite dense: min 1/2 x^T H x + g^T x  s.t.  l <= C x <= u;  H x + g + C^T z = 0 (z <= 0 on l)
    st = ws.backend_state
    if st is None:
        qp = proxqp.dense.QP(ws.n, 0, ws.m)
        qp.settings.eps_abs = EPS_ABS
        qp.settings.eps_rel = 0.0
        qp.settings.verbose = False
        st = ws.backend_state = _State(qp, np.full(ws.m, INF_ROW), np.empty(ws.n))
    np.negative(ws.a, out=st.g)
    if st.initialised:
        st.qp.update(ws.H, st.g, None, None, ws.C, ws.b, st.upper)
    else:
        st.qp.init(ws.H, st.g, None, None, ws.C, ws.b, st.upper)
        st.initialised = True
    st.qp.solve()
    results = st.qp.results
    info = results.info
    if info.status != _SOLVED:
        return None, None, "infeasible" if info.status == _PRIMAL_INFEASIBLE else "solver_error", int(info.iter)
    return np.array(results.x), -results.z, "optimal", int(info.iter)
