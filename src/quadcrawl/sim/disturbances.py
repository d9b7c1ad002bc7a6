"""External disturbances on the trunk: constant wrenches, random force steps and pushes.

Each item of a scenario's ``disturbance`` list acts at a point fixed in the trunk (``point_in_base`` [m])
with a force [N] and torque [N m] given in the world frame. :meth:`Disturbances.wrench_at` sums the active
items into one world force and one world torque about the trunk's base origin; :meth:`Disturbances.apply`
writes that wrench into MuJoCo's ``xfrc_applied`` (which acts at the body's centre of mass) and keeps the
applied truth for the metrics. Carts and pulleys are bodies in the world, not forces
(:mod:`quadcrawl.sim.bodies`): this class skips them; :meth:`World.external_wrench_truth
<quadcrawl.sim.world.World.external_wrench_truth>` sums both kinds.
"""

from __future__ import annotations

import bisect
import math

import mujoco
import numpy as np
from numpy.typing import NDArray

from quadcrawl.sim.scenario import Cart, Disturbance, Pulley, Push, RandomSteps, Wrench

__all__ = ["Disturbances", "RandomStepsForce"]

_NOISE_CHUNK = 4096  # noise samples drawn at a time [-]


def _cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """a x b for (3,) vectors (np.cross is slow for single vectors inside the 1 kHz loop)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


class RandomStepsForce:
    """The scalar force magnitude [N] of a :class:`RandomSteps` item as a function of time.

    Levels: a magnitude uniform in ``magnitude_n`` held for a time uniform in ``hold_s``, one after the other
    from t = 0. Noise: white, ``noise_std_n`` [N], one sample per period ``dt`` [s] (held over the period).
    Levels and noise come from two generators seeded from ``rng`` at construction, so values depend only on
    t, never on the order of the queries.
    """

    def __init__(self, item: RandomSteps, rng: np.random.Generator, dt: float) -> None:
        self.item = item
        self.dt = dt
        self._seeds = (int(rng.integers(2**63)), int(rng.integers(2**63)))
        self.reset()

    def reset(self) -> None:
        """Forget the drawn levels and noise; the same values are drawn again."""
        self._level_rng = np.random.default_rng(self._seeds[0])
        self._noise_rng = np.random.default_rng(self._seeds[1])
        self.level_starts: list[float] = []  # start time of each level [s]
        self.level_magnitudes: list[float] = []  # magnitude of each level [N]
        self._next_start = 0.0
        self._noise = np.zeros(0)

    def _extend_levels(self, t: float) -> None:
        lo, hi = self.item.magnitude_n
        hold_lo, hold_hi = self.item.hold_s
        while self._next_start <= t:
            self.level_starts.append(self._next_start)
            self.level_magnitudes.append(float(self._level_rng.uniform(lo, hi)))
            self._next_start += float(self._level_rng.uniform(hold_lo, hold_hi))

    def level_at(self, t: float) -> float:
        """Magnitude of the level held at time t [s], without noise [N]."""
        self._extend_levels(t)
        k = bisect.bisect_right(self.level_starts, t) - 1
        return self.level_magnitudes[max(k, 0)]

    def noise_at(self, t: float) -> float:
        """White noise sample [N] of the period that holds time t [s]."""
        if self.item.noise_std_n == 0.0:
            return 0.0
        n = max(int(math.floor(t / self.dt + 1e-9)), 0)
        while n >= self._noise.size:
            chunk = self._noise_rng.normal(0.0, self.item.noise_std_n, _NOISE_CHUNK)
            self._noise = np.concatenate((self._noise, chunk))
        return float(self._noise[n])

    def magnitude_at(self, t: float) -> float:
        """Level plus noise at time t [s] [N]."""
        return self.level_at(t) + self.noise_at(t)


class Disturbances:
    """The disturbances of a scenario, summed into one trunk wrench per time step.

    ``items``: the scenario's ``disturbance`` tuple; ``rng``: the generator for random items; ``dt``: the
    sampling period of random noise [s] (the simulation step). Carts and pulleys in ``items`` are skipped
    (they are bodies: :mod:`quadcrawl.sim.bodies`).
    """

    def __init__(self, items: tuple[Disturbance, ...], rng: np.random.Generator, dt: float) -> None:
        if not dt > 0.0:
            raise ValueError(f"dt must be > 0, got {dt}")
        items = tuple(item for item in items if not isinstance(item, Cart | Pulley))
        self.items = items
        self.dt = dt
        # Per item, as arrays once: (point_in_base (3,) [m], force (3,) [N] or unit direction,
        # torque (3,) [N m]).
        self._arrays = []
        for item in self.items:
            if isinstance(item, Wrench):
                self._arrays.append((np.array(item.point_in_base), np.array(item.force), np.array(item.torque)))
            elif isinstance(item, Push):
                self._arrays.append((np.array(item.point_in_base), np.array(item.force), np.zeros(3)))
            else:
                direction = np.array(item.direction) / np.linalg.norm(item.direction)
                self._arrays.append((np.array(item.point_in_base), direction, np.zeros(3)))
        self._random: dict[int, RandomStepsForce] = {
            i: RandomStepsForce(item, rng, dt) for i, item in enumerate(items) if isinstance(item, RandomSteps)
        }
        self.reset()

    def reset(self) -> None:
        """Start again from t = 0: the same random values are drawn, nothing has been applied."""
        for random_force in self._random.values():
            random_force.reset()
        self.last_force_in_world = np.zeros(3)
        self.last_torque_about_com_in_world = np.zeros(3)

    @property
    def random_steps(self) -> list[RandomStepsForce]:
        """The force profiles (levels, noise) of the ``random_steps`` items, in the order of the items."""
        return [self._random[i] for i in sorted(self._random)]

    def _active_forces(self, t: float) -> list[tuple[NDArray[np.float64], NDArray[np.float64], NDArray]]:
        """(point_in_base [m], force [N], torque [N m]) of each item active at t [s]; world-frame vectors."""
        active = []
        for i, item in enumerate(self.items):
            point, vector, torque = self._arrays[i]
            if isinstance(item, Wrench):
                active.append((point, vector, torque))
            elif isinstance(item, Push):
                # Half a tick of slack: the simulator's time is a sum of dt steps and drifts by rounding
                # (2000 steps of 1 ms read 1.9999999999998905 s), which must not delay a push by a tick.
                eps = 0.5 * self.dt
                if item.t - eps <= t < item.t + item.duration_s - eps:
                    active.append((point, vector, torque))
            elif isinstance(item, RandomSteps):
                active.append((point, self._random[i].magnitude_at(t) * vector, torque))
        return active

    def wrench_at(
        self, t: float, R_WB: NDArray[np.float64], p_WB: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Total disturbance at time t [s] on a trunk at pose (``R_WB`` (3, 3), ``p_WB`` (3,) [m]).

        Returns ``(force_in_world (3,) [N], torque_in_world (3,) [N m] about the base origin p_WB,
        point_in_world (3,) [m])``: the point is where the force acts when one force-bearing item is active,
        the base origin otherwise (the torque already holds every lever arm).
        """
        R_WB = np.asarray(R_WB, dtype=float).reshape(3, 3)
        p_WB = np.asarray(p_WB, dtype=float).reshape(3)
        force = np.zeros(3)
        torque = np.zeros(3)
        points = []
        for point_in_base, f, tau in self._active_forces(t):
            lever_in_world = R_WB @ point_in_base
            force += f
            torque += _cross(lever_in_world, f) + tau
            if np.any(f != 0.0):
                points.append(p_WB + lever_in_world)
        point = points[0] if len(points) == 1 else p_WB.copy()
        return force, torque, point

    def apply(self, model: mujoco.MjModel, data: mujoco.MjData, trunk_body_id: int, t: float) -> None:
        """Write the disturbance at time t [s] into ``data.xfrc_applied[trunk_body_id]`` (overwriting it).

        Reads the trunk pose from ``data.xpos``/``data.xmat`` (valid after ``mj_forward``/``mj_step``) and
        shifts the torque from the base origin to the body's centre of mass ``data.xipos``, where MuJoCo
        applies it.
        """
        del model  # the pose comes from data; the signature matches the other sim components
        if not self.items:
            return  # nothing to apply; xfrc_applied stays zero and so do the last_* records
        R_WB = data.xmat[trunk_body_id].reshape(3, 3)
        p_WB = data.xpos[trunk_body_id].copy()
        force, torque_about_base, _ = self.wrench_at(t, R_WB, p_WB)
        p_WC = data.xipos[trunk_body_id]
        torque_about_com = torque_about_base + _cross(p_WB - p_WC, force)
        data.xfrc_applied[trunk_body_id, :3] = force
        data.xfrc_applied[trunk_body_id, 3:] = torque_about_com
        self.last_force_in_world = force.copy()
        self.last_torque_about_com_in_world = torque_about_com.copy()
