"""Husky parameters: defaults from ``data/husky.toml``, a user's robot file in the same schema
(``HuskyParams.from_toml``, ``to_toml``), the vector the generated C reads."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields
from importlib import resources
from os import PathLike
from pathlib import Path

import numpy as np

LEGS = ("FR", "HR", "FL", "HL")
#: Largest friction coefficient any part of wair accepts: far beyond any real contact (the cone
#: no longer binds), and small enough that mu times the force bounds stays finite.
MU_MAX = 10.0
#: Largest force (N) accepted as a bound or limit anywhere (force bounds, T_max, lambda_min):
#: ten thousand times the robot's weight.
FORCE_MAX = 1e5
#: The scalar parameters that must be positive, and their largest values (SI units: kg, m/s^2, m,
#: N, m): beyond them the numbers describe no legged robot and only overflow the models.
POSITIVE_BOUNDS = {
    "mass": 1e3,
    "gravity": 100.0,
    "vlip_height": 10.0,
    "thruster_max_thrust": FORCE_MAX,
    "leg_length_min": 10.0,
    "hip_angle_max": math.inf,  # its own check: an angle in (0, pi]
}


def real_number(name: str, value, ok, expected: str) -> float:
    """``value`` as a float if it is a finite real number (not a bool) for which ``ok`` holds;
    else a ValueError naming ``name`` and what was ``expected``: the one check of a number input."""
    real = isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)
    if not (real and math.isfinite(value) and ok(value)):
        raise ValueError(f"{name}: expected {expected}, got {value!r}")
    return float(value)


def _defaults() -> tuple[dict, dict]:
    with resources.files("wair").joinpath("data/husky.toml").open("rb") as f:
        data = tomllib.load(f)
    return data["model"], data["limits"]


_MODEL, _LIMITS = _defaults()
#: The tables of a robot file and the keys each may hold (``data/husky.toml``'s).
TABLES = {"model": tuple(_MODEL), "limits": tuple(_LIMITS)}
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

    Checked when made (ValueError naming the field): finite real numbers of the default's shape;
    mass, gravity, vlip_height, thruster_max_thrust, leg_length_min positive; the inertia of a
    rigid body (symmetric, positive definite, principal moments obeying the triangle inequality);
    leg_length_min < leg_length_max; hip_angle_max in (0, pi]; vlip_height a height the legs reach
    (``_check_legs``); thruster_deflection in [0, pi]; every thruster axis of nonzero length, and
    normalised here: ``thruster_axes`` holds unit vectors, which the generated C assumes. Hip and
    thruster offsets may be any finite positions: nothing in the model needs them apart or bounded.
    """

    mass: float = _default("mass")  # kg
    gravity: float = _default("gravity")  # m/s^2, magnitude; gravity points along -z (world)
    inertia: np.ndarray = _default("inertia")  # 3x3, kg m^2, about the COM, body frame
    hip_offsets: np.ndarray = _default("hip_offsets")  # 4x3, m, body frame
    thruster_offsets: np.ndarray = _default("thruster_offsets")  # 4x3, m, body frame
    thruster_axes: np.ndarray = _default("thruster_axes")  # 4x3, unit thrust directions, body frame
    vlip_height: float = _default("vlip_height")  # y0, m, COM height above the slope
    thruster_max_thrust: float = _default("thruster_max_thrust")  # N per thruster, 0 <= T_i <= this
    thruster_deflection: float = _default("thruster_deflection")  # rad, cone half-angle about the axis
    leg_length_min: float = _default("leg_length_min")  # m
    leg_length_max: float = _default("leg_length_max")  # m
    hip_angle_max: float = _default("hip_angle_max")  # rad, |phi_i|, |gamma_i|
    # The MuJoCo plant only (``wair.sim.mujoco_plant``), checked by ``_check_plant``.
    leg_mass: float = _default("leg_mass")  # kg per leg
    fan_time_constant: float = _default("fan_time_constant")  # s, each fan's spin-up lag; 0: none
    hip_torque_max: float = _default("hip_torque_max")  # N m, |torque| of each hip joint
    leg_force_max: float = _default("leg_force_max")  # N, |force| of each leg's length actuator
    foot_radius: float = _default("foot_radius")  # m, spherical feet
    contact_time_constant: float = _default("contact_time_constant")  # s, the feet's contact
    contact_impedance: float = _default("contact_impedance")  # in (0, 1), near 1 stiff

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
        for name, high in POSITIVE_BOUNDS.items():
            value = getattr(self, name)
            if not 0 < value <= high:
                most = "" if high == math.inf else f" <= {high:g}"
                raise ValueError(f"HuskyParams.{name}: expected a positive value{most}, got {value}")
        self._check_inertia()
        self._check_legs()
        self._check_fans()
        self._check_plant()

    def _check_inertia(self) -> None:
        """A rigid body's inertia: symmetric, positive definite, and its principal moments obey the
        triangle inequality I_i + I_j >= I_k (I_i + I_j - I_k = 2 int x_k^2 dm; equal for a lamina)."""
        if not np.allclose(self.inertia, self.inertia.T, rtol=0, atol=1e-12):
            raise ValueError("HuskyParams.inertia: expected a symmetric 3x3 matrix")
        moments = np.linalg.eigvalsh(self.inertia)  # ascending
        shown = ", ".join(f"{m:.6g}" for m in moments)
        if moments[0] <= 0:
            raise ValueError(
                f"HuskyParams.inertia: expected a positive definite matrix, got principal moments "
                f"({shown}) kg m^2"
            )
        if moments[2] > (moments[0] + moments[1]) * (1 + 1e-12):
            raise ValueError(
                f"HuskyParams.inertia: principal moments ({shown}) kg m^2 are not those of a rigid body: "
                f"the largest, {moments[2]:.6g}, exceeds the sum of the other two (triangle inequality)"
            )

    def _check_legs(self) -> None:
        """Leg limits that a robot can have, and a VLIP height that its legs reach.

        The VLIP's COM height y0 is taken by the stance legs with the body parallel to the slope
        and the hips in the COM plane (Husky's geometry): the foot is l cos(phi) cos(gamma) below
        its hip, so y0 must lie in [l_min cos^2(a), l_max], a = min(hip_angle_max, pi/2). The
        hip offsets are not used: models in a rotated frame (the HROM plant's chart) move them.
        """
        if self.leg_length_max <= self.leg_length_min:
            raise ValueError("HuskyParams.leg_length_max: expected a value above leg_length_min")
        if self.hip_angle_max > math.pi:
            raise ValueError(
                f"HuskyParams.hip_angle_max: expected an angle in (0, pi] rad, got {self.hip_angle_max}"
            )
        lowest = self.leg_length_min * math.cos(min(self.hip_angle_max, math.pi / 2)) ** 2
        if not lowest <= self.vlip_height <= self.leg_length_max:
            raise ValueError(
                f"HuskyParams.vlip_height: expected a COM height the legs reach, in [leg_length_min "
                f"cos^2(hip_angle_max), leg_length_max] = [{lowest:.6g}, {self.leg_length_max:.6g}] m, "
                f"got {self.vlip_height}"
            )

    def _check_fans(self) -> None:
        """A deflection half-angle in [0, pi] rad, and axes that have a direction: each row of
        ``thruster_axes`` is scaled by its largest entry before it is normalised, so any nonzero
        finite row has one (even a subnormal one); an all-zero row is refused."""
        if not 0.0 <= self.thruster_deflection <= math.pi:
            raise ValueError(
                "HuskyParams.thruster_deflection: expected a cone half-angle in [0, pi] rad (0: a fixed "
                f"axis, pi: any direction), got {self.thruster_deflection}"
            )
        axes = np.array(self.thruster_axes, dtype=float)
        for i, axis in enumerate(axes):
            largest = np.abs(axis).max()
            if largest == 0.0:
                raise ValueError(
                    f"HuskyParams.thruster_axes: the axis of thruster {LEGS[i]} (row {i}) has zero length; "
                    "expected a direction in the body frame (any nonzero length, it is normalised)"
                )
            scaled = axis / largest
            axes[i] = scaled / np.sqrt(scaled @ scaled)
        axes.flags.writeable = False
        object.__setattr__(self, "thruster_axes", axes)

    def _check_plant(self) -> None:
        """The MuJoCo plant's values: leg_mass positive and the four legs lighter than the robot;
        hip_torque_max, leg_force_max, foot_radius and contact_time_constant positive, the foot
        smaller than the shortest leg; fan_time_constant >= 0; contact_impedance in (0, 1)."""
        if not 0.0 < 4.0 * self.leg_mass < self.mass:
            raise ValueError(
                f"HuskyParams.leg_mass: expected a positive mass, four legs lighter than mass = "
                f"{self.mass:g} kg, got {self.leg_mass}"
            )
        for name in ("hip_torque_max", "leg_force_max", "foot_radius", "contact_time_constant"):
            if getattr(self, name) <= 0:
                raise ValueError(f"HuskyParams.{name}: expected a positive value, got {getattr(self, name)}")
        if self.foot_radius >= self.leg_length_min:
            raise ValueError(
                f"HuskyParams.foot_radius: expected a foot smaller than leg_length_min = "
                f"{self.leg_length_min:g} m, got {self.foot_radius}"
            )
        if self.fan_time_constant < 0:
            raise ValueError(
                "HuskyParams.fan_time_constant: expected a time >= 0 s (0: no lag), got "
                f"{self.fan_time_constant}"
            )
        if not 0.0 < self.contact_impedance < 1.0:
            raise ValueError(
                f"HuskyParams.contact_impedance: expected a value in (0, 1), got {self.contact_impedance}"
            )

    @classmethod
    def from_toml(cls, path: str | PathLike) -> HuskyParams:
        """The robot of a TOML file in ``husky.toml``'s schema (tables ``[model]`` and ``[limits]``,
        SI units, the body frame of this class); keys the file leaves out keep their defaults.
        ValueError naming the file and the key on an unreadable file, an unknown table or key, or a
        bad value (the checks of the class)."""
        path = Path(path)
        values = _read_toml(path)
        try:
            return cls(**values)
        except ValueError as e:
            raise ValueError(f"{path}: {e}") from None

    @classmethod
    def toml_values(cls, path: str | PathLike) -> dict:
        """The fields a robot file sets, by name (only those: an override of some other robot's),
        checked as ``from_toml`` checks them."""
        path = Path(path)
        values = _read_toml(path)
        try:
            cls(**values)
        except ValueError as e:
            raise ValueError(f"{path}: {e}") from None
        return values

    def to_dict(self) -> dict[str, dict[str, float | list]]:
        """The parameters as ``husky.toml``'s tables: {"model": {...}, "limits": {...}}, arrays as
        nested lists (JSON- and TOML-ready)."""
        return {
            table: {k: np.asarray(getattr(self, k)).tolist() for k in keys} for table, keys in TABLES.items()
        }

    def to_toml(self, path: str | PathLike) -> None:
        """Write the parameters to ``path`` in ``husky.toml``'s schema; ``from_toml`` reads back the
        same values to the bit (floats are written with ``repr``)."""
        lines = ["# Husky parameters written by wair (HuskyParams.to_toml); schema of wair's husky.toml."]
        for table, entries in self.to_dict().items():
            lines.append(f"\n[{table}]")
            lines += [f"{key} = {_toml_text(value)}" for key, value in entries.items()]
        Path(path).write_text("\n".join(lines) + "\n")

    def vector(self) -> np.ndarray:
        """The parameter vector ``p`` of the generated functions (layout in ``generated/*.h``)."""
        return np.concatenate([np.ravel(getattr(self, name)) for name in MODEL_FIELDS]).astype(float)


def _read_toml(path: Path) -> dict:
    """The values a robot file sets, by field name (``HuskyParams.from_toml``)."""
    try:
        with path.open("rb") as f:
            data = tomllib.load(f)
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise ValueError(f"{path}: expected a readable TOML robot file ({e})") from None
    tables = ", ".join(f"[{t}]" for t in TABLES)
    values = {}
    for table, entries in data.items():
        if not isinstance(entries, dict):
            raise ValueError(f"{path}: {table!r} is not in a table; expected the keys inside {tables}")
        if table not in TABLES:
            raise ValueError(f"{path}: unknown table [{table}]; expected {tables}")
        for key, value in entries.items():
            if key not in TABLES[table]:
                raise ValueError(f"{path}: unknown key {key!r} in [{table}]; expected one of {TABLES[table]}")
            values[key] = _toml_value(path, f"[{table}] {key}", value)
    return values


def _toml_value(path: Path, where: str, value):
    """A robot file's number or matrix (nested lists of numbers), else a ValueError naming it."""
    flat = np.ravel(np.array(value, dtype=object)) if isinstance(value, list) else [value]
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in flat):
        raise ValueError(f"{path}: {where}: expected a number or a matrix of numbers, got {value!r}")
    return np.array(value, dtype=float) if isinstance(value, list) else float(value)


def _toml_text(value) -> str:
    """TOML text of a float or nested lists of floats, exact on reading (``repr``)."""
    if isinstance(value, list):
        return "[" + ", ".join(_toml_text(v) for v in value) + "]"
    return repr(float(value))
