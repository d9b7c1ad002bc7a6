"""Robustness of the blind crawl on random courses of the template's kinds (Fig. 2): the course generator of
the sweep ``sweeps/template_variants.toml``.

Each variant draws its own ramp angles, step heights, stone field (count, diameter range, length) and bricks
from the variant's seed and builds the scenario as a TOML-equivalent table; the sweep validates it like a
user's file and runs it headless, one row per variant in ``runs.parquet``, the success rate in
``summary.md``::

    quadcrawl sweep sweeps/template_variants.toml [--workers N] [--ray local] [--out DIR]
    python benchmarks/template_variants.py [--workers N] [--out DIR]   # the same

A generator rather than per-key draws in the sweep file: the course's geometry depends on its draws (where the
step down, the ramp down, the bricks, the goal and the duration lie follows the stone field's drawn length and
the drawn speed), which independent draws of scenario keys cannot say without an expression language.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

SWEEP = Path(__file__).resolve().parents[1] / "sweeps" / "template_variants.toml"


def variant(seed: int) -> dict:
    """A course of the template's kinds with randomised sizes (a plain scenario dict): ramps of 5-18 deg up and
    down, steps of 5-12 cm up and down, a field of 40-80 movable stones of 3-12 cm, 6-16 movable bricks, a
    set-point of 0.06-0.12 m/s and a start offset of +-2 cm, +-2 deg."""
    rng = np.random.default_rng(seed)
    up = float(rng.uniform(5.0, 18.0))  # [deg]
    down = -float(rng.uniform(5.0, 18.0))
    step_up = float(rng.uniform(0.05, 0.12))  # [m]
    step_down = -float(rng.uniform(0.05, 0.12))
    d_max = float(rng.uniform(0.08, 0.12))  # [m] largest stone diameter
    d_min = float(rng.uniform(0.03, 0.05))
    stones_len = float(rng.uniform(1.8, 2.6))
    count = int(rng.integers(40, 80))
    bricks = int(rng.integers(6, 16))
    vx = round(float(rng.uniform(0.06, 0.12)), 3)
    start = [round(float(v), 3) for v in rng.uniform(-0.02, 0.02, 2)]
    yaw = round(float(rng.uniform(-2.0, 2.0)), 1)
    x_stones = 4.4
    x_step_down = x_stones + stones_len + 0.6
    x_ramp_down = x_step_down + 0.8
    goal = x_ramp_down + 3.5
    return {
        "name": f"template-variant-{seed}",
        "duration_s": round(60.0 + goal / vx, 1),
        "seed": seed,
        "command": {"vx": vx, "vy": 0.0, "yaw_rate": 0.0},
        "start": {"position": start, "yaw_deg": yaw},
        "goal": {"x_m": goal},
        "terrain": [
            {"type": "ramp", "x": 1.0, "length": 2.0, "width": 2.0, "angle_deg": up},
            {"type": "step", "x": 3.6, "height": step_up},
            {
                "type": "stones",
                "x": x_stones,
                "length": stones_len,
                "width": 1.4,
                "count": count,
                "diameter": [d_min, d_max],
                "movable": True,
            },
            {"type": "step", "x": x_step_down, "height": step_down},
            {"type": "ramp", "x": x_ramp_down, "length": 2.5, "width": 2.0, "angle_deg": down},
            {"type": "bricks", "x": x_ramp_down + 0.3, "length": 1.9, "width": 1.2, "count": bricks, "movable": True},
        ],
    }


def main() -> int:
    """Run ``sweeps/template_variants.toml``; the arguments are ``quadcrawl sweep``'s (--workers, --ray, --out)."""
    from quadcrawl.cli import main as cli

    return cli(["sweep", str(SWEEP), *sys.argv[1:]])


if __name__ == "__main__":
    sys.exit(main())
