"""Ground-reaction-force distribution QP of the trunk controller (Focchi et al.).

The trunk controller's desired wrench about the CoM is shared over the stance contacts by a strictly convex
QP: the wrench error weighted by S plus ``alpha |f|^2``, subject to unilateral normal-force bounds and, per
contact, the four-face friction pyramid inscribed in the Coulomb cone ``|f_t| <= mu n.f``. ``mu`` is always
the cone's coefficient; the pyramid's faces (``mu / sqrt 2``) are this package's business.

Modules, as qpsolvers splits its backends:

- :mod:`.problem`: the maths, with the equations: wrench map A, contact frames, the friction rows ``C f >= b``;
- :mod:`.workspace`: the preallocated dense QP ``min 1/2 f^T H f - a^T f  s.t.  C f >= b`` for one number of
  contacts, and what it caches between control ticks;
- :mod:`.backends`: one module per solver (``quadprog``, the runtime dependency; ``daqp`` and ``proxsuite``,
  optional and imported lazily), each a ``solve(workspace)`` of one signature, looked up by name;
- :mod:`.solver`: :class:`GrfQp`, which ties them together, and its :class:`GrfSolution`.
"""

from quadcrawl.control.grf_qp.backends import SOLVERS
from quadcrawl.control.grf_qp.problem import contact_frame, contact_frames, friction_constraints, wrench_matrix
from quadcrawl.control.grf_qp.solver import GrfQp, GrfSolution

__all__ = [
    "SOLVERS",
    "GrfQp",
    "GrfSolution",
    "contact_frame",
    "contact_frames",
    "friction_constraints",
    "wrench_matrix",
]
