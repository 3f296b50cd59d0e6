"""Husky parameters: defaults from ``data/husky.toml``, the vector the generated C reads."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field, fields
from importlib import resources

import numpy as np

LEGS = ("FR", "HR", "FL", "HL")


def _defaults() -> tuple[dict, dict]:
    with resources.files("wair").joinpath("data/husky.toml").open("rb") as f:
        data = tomllib.load(f)
    return data["model"], data["limits"]


_MODEL, _LIMITS = _defaults()
#: Names of the entries of the generated functions' parameter vector, in order.
MODEL_FIELDS = tuple(_MODEL)


def _default(name: str):
    value = _MODEL[name] if name in _MODEL else _LIMITS[name]
    return field(
        default_factory=lambda: np.array(value, dtype=float) if isinstance(value, list) else float(value)
    )


@dataclass(frozen=True)
class HuskyParams:
    """Physical parameters of Husky, SI units, body frame x forward, y left, z up.

    ``HuskyParams()`` gives the defaults of ``data/husky.toml`` (the file says where each value
    comes from); keywords override them. Rows of the 4x3 arrays are legs FR, HR, FL, HL.
    Immutable (arrays read-only), since models copy the values when built: change a robot with
    ``dataclasses.replace(params, mass=9.0)`` and build a new model.
    """

    mass: float = _default("mass")  # kg
    gravity: float = _default("gravity")  # m/s^2, magnitude; gravity points along -z (world)
    inertia: np.ndarray = _default("inertia")  # 3x3, kg m^2, about the COM, body frame
    hip_offsets: np.ndarray = _default("hip_offsets")  # 4x3, m, body frame
    thruster_offsets: np.ndarray = _default("thruster_offsets")  # 4x3, m, body frame
    vlip_height: float = _default("vlip_height")  # y0, m, COM height above the slope
    thruster_max_thrust: float = _default("thruster_max_thrust")  # N per thruster
    leg_length_min: float = _default("leg_length_min")  # m
    leg_length_max: float = _default("leg_length_max")  # m
    hip_angle_max: float = _default("hip_angle_max")  # rad, |phi_i|, |gamma_i|

    def __post_init__(self) -> None:
        for f in fields(self):
            expected = np.shape(_MODEL.get(f.name, _LIMITS.get(f.name)))
            raw = np.asarray(getattr(self, f.name))
            if raw.dtype.kind not in "iuf":
                raise ValueError(
                    f"HuskyParams.{f.name}: expected real numbers of shape {expected}, got {raw.dtype}"
                )
            value = raw.astype(float)
            if value.shape != expected:
                raise ValueError(f"HuskyParams.{f.name}: expected shape {expected}, got {value.shape}")
            if not np.all(np.isfinite(value)):
                raise ValueError(f"HuskyParams.{f.name}: contains NaN or inf")
            value.flags.writeable = False
            object.__setattr__(self, f.name, float(value) if value.shape == () else value)
        for name in (
            "mass",
            "gravity",
            "vlip_height",
            "thruster_max_thrust",
            "leg_length_min",
            "hip_angle_max",
        ):
            if getattr(self, name) <= 0:
                raise ValueError(f"HuskyParams.{name}: expected a positive value, got {getattr(self, name)}")
        if self.leg_length_max <= self.leg_length_min:
            raise ValueError("HuskyParams.leg_length_max: expected a value above leg_length_min")
        if not np.allclose(self.inertia, self.inertia.T, rtol=0, atol=1e-12):
            raise ValueError("HuskyParams.inertia: expected a symmetric 3x3 matrix")
        if np.linalg.eigvalsh(self.inertia).min() <= 0:
            raise ValueError("HuskyParams.inertia: expected a positive definite matrix")

    def vector(self) -> np.ndarray:
        """The parameter vector ``p`` of the generated functions (layout in ``generated/*.h``)."""
        return np.concatenate([np.ravel(getattr(self, name)) for name in MODEL_FIELDS]).astype(float)
