"""Controller parameters: one frozen dataclass with HyQ-practice defaults, overridable from a scenario's
``controller`` table (or ``--set controller.NAME=VALUE``) and checked when built."""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from quadcrawl.errors import ConfigError

__all__ = ["ControllerParams", "SIM_DT"]

SIM_DT = 0.001  # [s] simulator and joint-impedance period (1 kHz)

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class ControllerParams:
    """Every tunable of the controller. Units in the field comments; paper defaults where it gives them."""

    trunk_rate_hz: float = 250.0  # [Hz] planner and trunk controller rate (joint impedance runs at 1 kHz)
    kp_joint: float = 400.0  # [Nm/rad] joint impedance stiffness
    kd_joint: float = 6.0  # [Nms/rad] joint impedance damping
    kp_com: Vec3 = (2000.0, 2000.0, 2000.0)  # [N/m] virtual-model CoM stiffness (x, y, z, world)
    kd_com: Vec3 = (200.0, 200.0, 200.0)  # [Ns/m] virtual-model CoM damping
    kp_ori: Vec3 = (1000.0, 1000.0, 1000.0)  # [Nm/rad] virtual-model orientation stiffness
    kd_ori: Vec3 = (100.0, 100.0, 100.0)  # [Nms/rad] virtual-model orientation damping
    contact_threshold_n: float = 50.0  # [N] normal GRF above which a foot is in contact
    posture_front: Vec3 = (-0.2, 0.7, -1.4)  # [rad] (HAA, HFE, KFE) of the front legs, standing
    posture_hind: Vec3 = (-0.2, -0.7, 1.4)  # [rad] (HAA, HFE, KFE) of the hind legs, standing
    friction_mu: float = 0.8  # friction coefficient the trunk controller assumes
    f_min_n: float = 10.0  # [N] smallest normal force of a loaded stance foot
    f_max_n: float = 1500.0  # [N] largest normal force of a stance foot
    qp_solver: str = "quadprog"  # GRF QP solver: quadprog | daqp | proxsuite
    qp_alpha: float = 1e-4  # GRF regularisation weight (on f^T f)
    wrench_weights: tuple[float, float, float, float, float, float] = (1.0, 1.0, 1.0, 10.0, 10.0, 10.0)
    leg_gravity_compensation: bool = True  # add the legs' own gravity torques to the feed-forward

    def __post_init__(self) -> None:
        positive = (
            "trunk_rate_hz",
            "kp_joint",
            "contact_threshold_n",
            "friction_mu",
            "f_max_n",
            "qp_alpha",
        )
        for name in positive:
            if getattr(self, name) <= 0:
                raise ConfigError(f"controller.{name}: {getattr(self, name)!r} must be > 0")
        for name in ("kd_joint", "f_min_n"):
            if getattr(self, name) < 0:
                raise ConfigError(f"controller.{name}: {getattr(self, name)!r} must be >= 0")
        for name in ("kp_com", "kd_com", "kp_ori", "kd_ori", "wrench_weights"):
            if any(v < 0 for v in getattr(self, name)):
                raise ConfigError(f"controller.{name}: {list(getattr(self, name))} must be >= 0 everywhere")
        if self.f_min_n > self.f_max_n:
            raise ConfigError(f"controller.f_min_n: {self.f_min_n} must not exceed f_max_n ({self.f_max_n})")
        ratio = 1.0 / (SIM_DT * self.trunk_rate_hz)
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ConfigError(
                f"controller.trunk_rate_hz: {self.trunk_rate_hz} must divide the {1 / SIM_DT:.0f} Hz"
                " simulation rate (e.g. 1000, 500, 250, 200, 125, 100)"
            )
        if self.qp_solver not in ("quadprog", "daqp", "proxsuite"):
            raise ConfigError(
                f"controller.qp_solver: {self.qp_solver!r} is unknown (allowed: quadprog, daqp, proxsuite)"
            )

    @property
    def decimation(self) -> int:
        """Simulator ticks per trunk-controller tick."""
        return round(1.0 / (SIM_DT * self.trunk_rate_hz))

    @classmethod
    def from_table(cls, table: Mapping[str, Any] | None) -> ControllerParams:
        """Defaults overridden by ``table`` (a scenario's ``controller`` table); names and types checked.

        Integers are accepted for floats; a single number is accepted for a 3-vector (all axes the same).
        """
        if not table:
            return cls()
        fields = {f.name: f for f in dataclasses.fields(cls)}
        hints = typing.get_type_hints(cls)
        values: dict[str, Any] = {}
        for key, raw in table.items():
            if key not in fields:
                raise ConfigError(f"controller.{key}: unknown parameter (known: {', '.join(sorted(fields))})")
            values[key] = _coerce(f"controller.{key}", raw, hints[key])
        return cls(**values)

    def as_dict(self) -> dict[str, Any]:
        """Plain dict of all parameters (for logs and metrics)."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self).items()}


def _coerce(name: str, raw: Any, hint: Any) -> Any:
    origin = typing.get_origin(hint)
    if hint is bool:
        if not isinstance(raw, bool):
            raise ConfigError(f"{name}: {raw!r} must be true or false")
        return raw
    if hint is float:
        if isinstance(raw, bool) or not isinstance(raw, int | float):
            raise ConfigError(f"{name}: {raw!r} must be a number")
        return float(raw)
    if hint is str:
        if not isinstance(raw, str):
            raise ConfigError(f"{name}: {raw!r} must be a string")
        return raw
    if origin is tuple:
        n = len(typing.get_args(hint))
        if isinstance(raw, int | float) and not isinstance(raw, bool):
            return (float(raw),) * n
        if not isinstance(raw, list | tuple) or len(raw) != n:
            raise ConfigError(f"{name}: {raw!r} must be a number or a list of {n} numbers")
        return tuple(_coerce(name, v, float) for v in raw)
    if origin in (types.UnionType, typing.Union):
        if raw is None:
            return None
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        return _coerce(name, raw, args[0])
    raise ConfigError(f"{name}: unsupported parameter type {hint}")  # pragma: no cover
