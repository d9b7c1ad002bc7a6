"""Height reflex (Section V-B): while the searching foot nears the limit of its leg's workspace, the trunk is
lowered (the swing's extension redistributed onto the stance legs), so the foot can reach lower ground
(stepping down from a platform) without the leg losing its mobility.

Ours, the paper gives no numbers: the reflex starts ``margin_m`` before the workspace limit, lowers the trunk
at the searching speed, by at most ``max_m``, and ends at the next body-motion start, whose targets come from
the actual (lowered) CoM back to the nominal height above the new terrain plane.
"""

from __future__ import annotations

import logging

from quadcrawl.config import HeightReflexParams

__all__ = ["HeightReflex"]

log = logging.getLogger(__name__)


class HeightReflex:
    """The trunk's lowering ``offset`` [m] (<= 0) while the reflex is ``active``; ``count`` activations."""

    def __init__(self, params: HeightReflexParams, search_speed_mps: float) -> None:
        self.params = params
        self.search_speed_mps = search_speed_mps  # [m/s] the lowering rate
        self.count = 0
        self.end()

    def reset(self) -> None:
        """Not active, no lowering, none counted."""
        self.count = 0
        self.end()

    def end(self) -> None:
        """The body motion starts: no lowering any more."""
        self.offset = 0.0
        self.active = False

    def update(self, t: float, dt: float, leg: int, margin_to_limit_m: float) -> None:
        """The searching foot of ``leg`` is ``margin_to_limit_m`` [m] from its workspace limit, ``dt`` [s] after
        the last update."""
        p = self.params
        if not p.enabled or margin_to_limit_m >= p.margin_m:
            return
        if not self.active:
            self.active = True
            self.count += 1
            log.debug("height reflex for leg %d at t=%.2f", leg, t)
        self.offset = max(self.offset - self.search_speed_mps * dt, -p.max_m)
