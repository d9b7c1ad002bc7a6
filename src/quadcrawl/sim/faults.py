"""Sensor faults injected into the readings the controller gets (the scenario's ``faults`` array).

Each fault hits one signal for t in [t, t + duration_s) (the readings' time stamps): ``nan`` makes its
readings NaN, ``freeze`` repeats the last reading the controller got before ``t`` (a stale driver; a fault at
the very first reading repeats that one). Both act on the full :class:`~quadcrawl.interface.Sensors` of the
trunk ticks and, for ``joint_positions`` and ``joint_velocities``, on the encoder readings
(:class:`~quadcrawl.interface.JointReadings`) of the ticks between them too. On the ``height_map``: nan gives
a map whose cells are all NaN, freeze repeats the last map (with its old scan time ``t``, by which the
controller sees that it is stale).

The closed loop wraps its reads with a :class:`FaultInjector` only when the scenario has faults: a run
without any pays nothing. ``counts`` says how many readings each fault changed (for tests and logs).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from quadcrawl.interface import JointReadings, Sensors
from quadcrawl.perception.heightmap import HeightMap
from quadcrawl.sim.scenario import FreezeFault, SensorFault

__all__ = ["SIGNAL_FIELDS", "FaultInjector"]

# The Sensors fields of each signal (the first ones also in JointReadings for the joint signals).
SIGNAL_FIELDS: dict[str, tuple[str, ...]] = {
    "base_pose": ("base_pos_in_world", "base_quat_xyzw"),
    "base_twist": ("base_linvel_in_base", "base_angvel_in_base"),
    "imu": ("imu_quat_xyzw", "imu_angvel_in_base"),
    "joint_positions": ("joint_pos",),
    "joint_velocities": ("joint_vel",),
    "joint_torques": ("joint_torque",),
    "foot_forces": ("foot_force_in_world",),
    "height_map": ("height_map",),  # nan: every cell NaN (the scan time kept); freeze: the last map repeats
}
_JOINT_SIGNALS = ("joint_positions", "joint_velocities")
_EPS = 1e-9  # [s]


class FaultInjector:
    """Applies ``faults`` (scenario :data:`~quadcrawl.sim.scenario.SensorFault` values) to readings: call
    :meth:`sensors` on every full reading and :meth:`joints` on every encoder reading, in time order."""

    def __init__(self, faults: Sequence[SensorFault]) -> None:
        self.faults = tuple(faults)
        self.counts = [0] * len(self.faults)  # readings each fault changed
        # the last reading of each field a freeze needs, taken before its fault starts
        self._frozen_fields = {
            f for fault in self.faults if isinstance(fault, FreezeFault) for f in SIGNAL_FIELDS[fault.signal]
        }
        self._last: dict[str, np.ndarray] = {}
        self._joint_faults = [i for i, fault in enumerate(self.faults) if fault.signal in _JOINT_SIGNALS]

    def _active(self, t: float, indices) -> list[int]:
        faults = self.faults
        # a nanosecond's slack: the simulator's clock is a sum of 1 ms steps, exact only to rounding
        return [i for i in indices if faults[i].t - _EPS <= t < faults[i].t + faults[i].duration_s - _EPS]

    def _values(self, i: int, fields: tuple[str, ...], reading) -> dict[str, np.ndarray]:
        fault = self.faults[i]
        out = {}
        for name in fields:
            value = getattr(reading, name)
            if value is None:
                continue
            if isinstance(fault, FreezeFault):
                out[name] = self._last.setdefault(name, value)  # none before: the first reading repeats
            elif isinstance(value, HeightMap):
                out[name] = value.with_heights(np.full(value.shape, np.nan))
            else:
                out[name] = np.full(np.shape(value), np.nan)
        return out

    def _remember(self, reading, changed: dict[str, np.ndarray]) -> None:
        """Keep the last reading of the fields a freeze will need (those not faulted now)."""
        for name in self._frozen_fields:
            if name not in changed and hasattr(reading, name):
                value = getattr(reading, name)
                if value is not None:
                    self._last[name] = value

    def sensors(self, s: Sensors) -> Sensors:
        """One trunk tick's readings with the active faults applied."""
        changes: dict[str, np.ndarray] = {}
        for i in self._active(s.t, range(len(self.faults))):
            values = self._values(i, SIGNAL_FIELDS[self.faults[i].signal], s)
            if values:
                self.counts[i] += 1
                changes.update(values)
        self._remember(s, changes)
        return replace(s, **changes) if changes else s

    def joints(self, r: JointReadings) -> JointReadings:
        """One impedance tick's encoder readings with the active joint faults applied."""
        changes: dict[str, np.ndarray] = {}
        for i in self._active(r.t, self._joint_faults):
            self.counts[i] += 1
            changes.update(self._values(i, SIGNAL_FIELDS[self.faults[i].signal], r))
        self._remember(r, changes)
        return replace(r, **changes) if changes else r
