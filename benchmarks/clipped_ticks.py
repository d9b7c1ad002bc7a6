"""Which 1 kHz ticks ask for more torque than an actuator gives, and why: one run of a built-in scenario (or a
TOML file), every clipped joint split into the QP's feed-forward and the joint impedance's feedback, with the
leg's phase and whether its shin touches something. Prints a JSON summary.

    python benchmarks/clipped_ticks.py template --seed 3
"""

from __future__ import annotations

import argparse
import collections
import json

import numpy as np

from quadcrawl.controller import STAND_STILL, Controller
from quadcrawl.sim.runner import RunOptions, run_scenario
from quadcrawl.sim.scenario import apply_overrides, load_scenario


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    clipped: list[dict] = []
    step = Controller.step

    def recording_step(self: Controller, s, command=STAND_STILL):  # the controller's own step, then a look
        tau = step(self, s, command)
        over = np.flatnonzero(np.abs(self.tau_demand) > self.impedance.limits)
        for j in over.tolist():
            leg = j // 3
            shins = self.state.shin_points
            clipped.append(
                {
                    "leg": leg,
                    "joint": j % 3,
                    "feedforward_over": bool(abs(self.tau_ff[j]) > self.impedance.limits[j]),
                    "stance": bool(self.plan.stance[leg]),
                    "shin": bool(shins is not None and not np.isnan(shins[leg, 0])),
                }
            )
        return tau

    Controller.step = recording_step
    try:
        m = run_scenario(apply_overrides(load_scenario(args.scenario), seed=args.seed), RunOptions(write_log=False))
    finally:
        Controller.step = step
    metrics = m.metrics
    by = collections.Counter((c["leg"], c["joint"], c["stance"]) for c in clipped)
    print(
        json.dumps(
            {
                "success": metrics["success"],
                "max_torque_ratio": metrics["max_torque_ratio"],
                "clipped_joint_ticks": len(clipped),
                "feedforward_over_limit": sum(c["feedforward_over"] for c in clipped),
                "feedforward_over_with_shin": sum(c["feedforward_over"] and c["shin"] for c in clipped),
                "by_leg_joint_stance": {
                    f"{leg},{joint},{'stance' if st else 'swing'}": n for (leg, joint, st), n in by.items()
                },
            }
        )
    )


if __name__ == "__main__":
    main()
