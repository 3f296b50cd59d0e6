"""What a Monte Carlo study samples (``Study``): a spec of factors and their distributions, read
from TOML (``read_spec``) or the default (``DEFAULT_SPEC``), and the world of each run drawn from it.

A spec has three tables, each optional:

- ``[scenario]``: the nominal climb, the keys of a scenario file (``wair.sim.scenario_file``:
  ``params`` a table of ``HuskyParams`` overrides, the robot as designed; a ``reference_csv``
  relative to the spec's folder). Default: the paper's climb.
- ``[study]``: ``controller_model`` "nominal" (default: the controller is designed for the
  nominal scenario, the plant is the sampled world) or "sampled" (it knows the sampled robot
  and mu, not the push, the noise or the delay); ``chunk_runs`` (runs per Parquet chunk, 50).
- ``[factors]``: ``NAME = {dist = "normal", mean = M, std = S, low = L, high = H}`` (``low``,
  ``high`` optional: the draw is clipped to them, and always to the factor's range),
  ``{dist = "uniform", low = L, high = H}`` (integers: each of low..high alike), ``{dist =
  "fixed", value = V}`` or just ``NAME = V``. A factor not named keeps its nominal value.

The factors (``FACTORS``: unit, range, what it sets): ``mass`` (kg), ``inertia_scale`` (a factor
on the inertia), ``com_offset_x/y/z`` (m, body frame: the true COM sits there from the model's,
so the hips and fans sit that much the other way), ``mu``, ``thrust_limit`` (N, each fan's
``thruster_max_thrust``), ``fan_time_constant`` (s, the MuJoCo plant's fan lag), the state
estimate's noise ``noise_position`` (m), ``noise_attitude`` (rad), ``noise_velocity`` (m/s),
``noise_rate`` (rad/s) and delay ``delay_steps`` (control steps) or ``delay_s`` (s, rounded to
whole control steps) (``wair.sim.sensor.Sensor``), and a push ``push_time`` (s),
``push_duration`` (s), ``push_size`` (N) in the direction ``push_direction`` (deg in the slope's
plane from up the slope towards its +y) raised by ``push_elevation`` (deg towards the slope's
normal, away from it). The VLIP plant has no body, no fan lag and no sensor hook: it takes
``mass``, ``mu`` and ``thrust_limit`` only, and, its one model being its controller's too,
``controller_model = "sampled"``; only the MuJoCo plant takes ``fan_time_constant``.

Seeds: run ``i`` of a study of seed ``S`` draws factor ``j`` (its row in ``FACTORS``) from
``SeedSequence(S).spawn(i + 1)[i].spawn(j + 1)[j]``, and its sensor's noise from child
``len(FACTORS)``: a run's world depends on the seed, its index and its own factors' specs only,
not on the number of runs, the workers or the other factors. Bad specs are refused with a
ValueError naming the file and the key.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, fields
from os import PathLike
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .scenario import Scenario
from .scenario_file import CSV_KEY, scenario_from_dict
from .sensor import Sensor


class Factor(NamedTuple):
    """A sampled quantity: its unit, range [low, high], whether it is whole, and the plants that take it."""

    unit: str
    low: float
    high: float
    doc: str
    integer: bool = False
    plants: tuple[str, ...] = ("hrom", "mujoco")


_ALL = ("vlip", "hrom", "mujoco")
#: name -> Factor, in the order of their seeds (module docstring); new factors go at the end.
FACTORS: dict[str, Factor] = {
    "mass": Factor("kg", 1.0, 100.0, "the robot's mass", plants=_ALL),
    "inertia_scale": Factor("", 0.1, 10.0, "a factor on the body's inertia"),
    "com_offset_x": Factor("m", -0.1, 0.1, "the COM's offset from the model's, body x"),
    "com_offset_y": Factor("m", -0.1, 0.1, "the COM's offset from the model's, body y"),
    "com_offset_z": Factor("m", -0.1, 0.1, "the COM's offset from the model's, body z"),
    "mu": Factor("", 0.01, 10.0, "the feet's friction coefficient", plants=_ALL),
    "thrust_limit": Factor("N", 0.1, 1000.0, "each fan's largest thrust", plants=_ALL),
    "fan_time_constant": Factor("s", 0.0, 1.0, "each fan's spin-up lag", plants=("mujoco",)),
    "noise_position": Factor("m", 0.0, 1.0, "state estimate noise, std of each position"),
    "noise_attitude": Factor("rad", 0.0, 1.0, "state estimate noise, std of each attitude angle"),
    "noise_velocity": Factor("m/s", 0.0, 10.0, "state estimate noise, std of each velocity"),
    "noise_rate": Factor("rad/s", 0.0, 10.0, "state estimate noise, std of each angle rate"),
    "delay_steps": Factor("steps", 0, 1000, "the state estimate's delay", integer=True),
    "delay_s": Factor("s", 0.0, 10.0, "the state estimate's delay"),
    "push_time": Factor("s", 0.0, 1e4, "when the push starts"),
    "push_duration": Factor("s", 0.0, 1e4, "how long it lasts"),
    "push_size": Factor("N", 0.0, 1e4, "the push's force"),
    "push_direction": Factor("deg", -180.0, 180.0, "its direction in the slope's plane, from up the slope"),
    "push_elevation": Factor("deg", -90.0, 90.0, "its elevation towards the slope's normal"),
}
_DISTRIBUTIONS = {"normal": ("mean", "std", "low", "high"), "uniform": ("low", "high"), "fixed": ("value",)}
_STUDY_KEYS = ("controller_model", "chunk_runs")
CHUNK_RUNS_MAX = 100_000

#: The default spec: modest uncertainties around the paper's climb (40 deg, mu 0.5, 10 s) on the
#: HROM plant, its controller designed for the nominal robot (README, "Monte Carlo robustness").
#: On another plant (``default_spec``) the factors it does not take are left out, the VLIP's
#: controller knows the samples, and the MuJoCo plant's fans also lag by ``MUJOCO_FAN_LAG``.
DEFAULT_SPEC = """\
[scenario]  # the paper's climb
slope_deg = 40.0
mu = 0.5
duration = 10.0

[study]
controller_model = "nominal"  # the controller is designed for the nominal robot and mu

[factors]
mass = { dist = "normal", mean = 8.0, std = 0.2, low = 7.4, high = 8.6 }  # kg
inertia_scale = { dist = "normal", mean = 1.0, std = 0.1, low = 0.7, high = 1.3 }
com_offset_x = { dist = "normal", mean = 0.0, std = 0.005, low = -0.015, high = 0.015 }  # m
com_offset_y = { dist = "normal", mean = 0.0, std = 0.005, low = -0.015, high = 0.015 }  # m
com_offset_z = { dist = "normal", mean = 0.0, std = 0.005, low = -0.015, high = 0.015 }  # m
mu = { dist = "normal", mean = 0.5, std = 0.02, low = 0.45, high = 0.55 }
thrust_limit = { dist = "normal", mean = 30.0, std = 1.0, low = 27.0, high = 33.0 }  # N
noise_position = 0.001  # m
noise_attitude = 0.005  # rad
noise_velocity = 0.005  # m/s
noise_rate = 0.01  # rad/s
delay_steps = { dist = "uniform", low = 0, high = 1 }  # control steps of 10 ms
push_time = { dist = "uniform", low = 1.0, high = 9.0 }  # s
push_duration = 0.1  # s
push_size = { dist = "uniform", low = 0.0, high = 20.0 }  # N
push_direction = { dist = "uniform", low = -180.0, high = 180.0 }  # deg
"""


@dataclass(frozen=True)
class Distribution:
    """One factor's distribution: "normal" (mean, std, clipped to [low, high]), "uniform" (low,
    high; integers: each of low..high alike) or "fixed" (value = low = high = mean)."""

    dist: str
    low: float
    high: float
    mean: float = math.nan
    std: float = 0.0

    def draw(self, rng: np.random.Generator, integer: bool) -> float | int:
        """One sample."""
        if self.dist == "fixed":
            value = self.low
        elif self.dist == "uniform":
            low, high = self.low, self.high
            value = rng.integers(int(low), int(high), endpoint=True) if integer else rng.uniform(low, high)
        else:
            value = min(max(self.mean + self.std * rng.standard_normal(), self.low), self.high)
        return int(round(value)) if integer else float(value)

    def to_dict(self) -> dict:
        if self.dist == "fixed":
            return {"dist": "fixed", "value": self.low}
        if self.dist == "uniform":
            return {"dist": "uniform", "low": self.low, "high": self.high}
        return {"dist": "normal", "mean": self.mean, "std": self.std, "low": self.low, "high": self.high}


def _number(where: str, value, factor: Factor) -> float:
    """A spec's number for ``factor``: finite, within its range, whole for an integer factor."""
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if ok and factor.integer and value != int(value):
        ok = False
    if not ok or not factor.low <= value <= factor.high:
        unit = f" {factor.unit}" if factor.unit else ""
        kind = "a whole number" if factor.integer else "a number"
        raise ValueError(
            f"{where}: expected {kind} in [{factor.low:g}, {factor.high:g}]{unit}, got {value!r}"
        )
    return float(value)


def distribution(where: str, value, factor: Factor) -> Distribution:
    """The ``Distribution`` of a spec's entry for ``factor`` (a number, or a table with ``dist``)."""
    if not isinstance(value, dict):
        v = _number(where, value, factor)
        return Distribution("fixed", v, v, v)
    kind = value.get("dist")
    if kind not in _DISTRIBUTIONS:
        raise ValueError(f"{where}.dist: expected one of {tuple(_DISTRIBUTIONS)}, got {kind!r}")
    keys = _DISTRIBUTIONS[kind]
    for key in value:
        if key != "dist" and key not in keys:
            raise ValueError(f"{where}: unknown key {key!r} of a {kind} distribution; expected {keys}")
    for key in keys:
        if key not in value and not (kind == "normal" and key in ("low", "high")):
            raise ValueError(f"{where}.{key}: missing (a {kind} distribution needs {keys})")
    if kind == "fixed":
        v = _number(f"{where}.value", value["value"], factor)
        return Distribution("fixed", v, v, v)
    low = _number(f"{where}.low", value.get("low", factor.low), factor)
    high = _number(f"{where}.high", value.get("high", factor.high), factor)
    if high < low:
        raise ValueError(f"{where}.high: expected a value >= low = {low:g}, got {high:g}")
    if kind == "uniform":
        return Distribution("uniform", low, high, 0.5 * (low + high))
    mean = _number(f"{where}.mean", value["mean"], Factor(factor.unit, low, high, factor.doc))
    std = value["std"]
    if isinstance(std, bool) or not isinstance(std, int | float) or not 0 <= std < math.inf:
        raise ValueError(f"{where}.std: expected a finite number >= 0, got {std!r}")
    return Distribution("normal", low, high, mean, float(std))


class Sample(NamedTuple):
    """The world of one run: the scenario it runs (the plant's), the one its controller is
    designed for (None: the same) and its sensor (None: the true state)."""

    scenario: Scenario
    model: Scenario | None
    sensor: Sensor | None


@dataclass(frozen=True)
class Study:
    """A Monte Carlo study: the nominal ``scenario``, the factors' ``distributions`` (name ->
    ``Distribution``), the ``plant`` and ``controller`` of every run, ``controller_model`` and
    ``chunk_runs`` (module docstring). Made by ``study``; checked there."""

    scenario: Scenario
    distributions: dict
    plant: str = "hrom"
    controller: str = "vlip"
    controller_model: str = "nominal"
    chunk_runs: int = 50

    def draw(self, seed: int, index: int) -> dict[str, float | int]:
        """Run ``index``'s sample of every factor of the study (module docstring, seeds)."""
        out = {}
        for j, name in enumerate(FACTORS):
            if (d := self.distributions.get(name)) is not None:
                rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index, j)))
                out[name] = d.draw(rng, FACTORS[name].integer)
        return out

    def sample(self, seed: int, index: int) -> tuple[dict[str, float | int], Sample]:
        """(the factors' values, the world) of run ``index``."""
        values = self.draw(seed, index)
        noise_seed = np.random.SeedSequence(seed, spawn_key=(index, len(FACTORS)))
        return values, self.world(values, int(noise_seed.generate_state(1, np.uint64)[0] >> 1))

    def world(self, values: dict[str, float | int], noise_seed: int = 0) -> Sample:
        """The ``Sample`` of the factors' ``values`` (any subset; the rest nominal). ValueError
        (from ``Scenario``) for a world it refuses."""
        s = self.scenario
        p = s.husky_params()
        params = dict(s.params)
        for name, field in (("mass", "mass"), ("thrust_limit", "thruster_max_thrust")):
            if name in values:
                params[field] = values[name]
        if "fan_time_constant" in values:
            params["fan_time_constant"] = values["fan_time_constant"]
        if "inertia_scale" in values:
            params["inertia"] = np.asarray(p.inertia) * values["inertia_scale"]
        offset = np.array([values.get(f"com_offset_{a}", 0.0) for a in "xyz"])
        if offset.any():
            params["hip_offsets"] = np.asarray(p.hip_offsets) - offset
            params["thruster_offsets"] = np.asarray(p.thruster_offsets) - offset
        world = {"params": params, "mu": values.get("mu", s.mu)}
        world |= {k: values[k] for k in ("push_time", "push_duration") if k in values}
        if "push_size" in values:
            az, el = (math.radians(values.get(k, 0.0)) for k in ("push_direction", "push_elevation"))
            size = values["push_size"]
            world["push_force"] = (size * math.cos(el) * math.cos(az), size * math.cos(el) * math.sin(az),
                                   size * math.sin(el))  # fmt: skip
        model = None if self.controller_model == "sampled" or self.plant == "vlip" else s
        return Sample(s.replace(**world), model, self._sensor(values, noise_seed))

    def _sensor(self, values: dict, seed: int) -> Sensor | None:
        delay = values.get("delay_steps", 0)
        if "delay_s" in values:
            delay = int(round(values["delay_s"] / self.scenario.dt))
        stds = [values.get(f"noise_{k}", 0.0) for k in ("position", "attitude", "velocity", "rate")]
        if not delay and not any(stds):
            return None
        return Sensor(delay, *stds, seed=seed)

    def to_dict(self) -> dict:
        """The spec, resolved (every default filled in), JSON-ready."""
        return {
            "scenario": self.scenario.to_dict(),
            "study": {"controller_model": self.controller_model, "chunk_runs": self.chunk_runs},
            "factors": {name: d.to_dict() for name, d in self.distributions.items()},
        }


#: The fans' lag the default spec adds on the MuJoCo plant (s; husky.toml's 0.03 s, +-30 %).
MUJOCO_FAN_LAG = {"dist": "normal", "mean": 0.03, "std": 0.005, "low": 0.021, "high": 0.039}


def default_spec(plant: str = "hrom") -> dict:
    """The tables of ``DEFAULT_SPEC`` for ``plant`` (its comment above)."""
    spec = tomllib.loads(DEFAULT_SPEC)
    spec["factors"] = {k: v for k, v in spec["factors"].items() if plant in FACTORS[k].plants}
    if plant == "vlip":
        spec["study"]["controller_model"] = "sampled"
    if plant == "mujoco":
        spec["factors"]["fan_time_constant"] = dict(MUJOCO_FAN_LAG)
    return spec


def read_spec(path: str | PathLike | None, plant: str = "hrom") -> dict:
    """The tables of the spec file at ``path`` (None: ``default_spec(plant)``); ValueError naming
    the file for one that cannot be read or is not TOML."""
    if path is None:
        return default_spec(plant)
    try:
        with Path(path).open("rb") as f:
            return tomllib.load(f)
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise ValueError(f"{path}: expected a readable TOML spec ({e})") from None


def study(
    spec: dict,
    plant: str = "hrom",
    controller: str = "vlip",
    where: str = "spec",
    folder: str | PathLike = ".",
) -> Study:
    """The ``Study`` of the spec's tables ``spec`` (``read_spec``) on ``plant`` under ``controller``,
    checked: ValueError starting with ``where`` (the file) and naming the key for an unknown
    table or key, a bad value, a factor the plant does not take, or a world (at the ends of
    every factor's range) the scenario refuses; a ``reference_csv`` of ``[scenario]`` is relative
    to ``folder`` (the spec file's)."""
    unknown = sorted(set(spec) - {"scenario", "study", "factors"})
    if unknown:
        what = (
            f"table [{unknown[0]}]" if isinstance(spec[unknown[0]], dict) else f"top-level key {unknown[0]!r}"
        )
        raise ValueError(f"{where}: unknown {what}; expected the tables [scenario], [study], [factors]")
    try:
        return _study(spec, plant, controller, folder)
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None


def _study(spec: dict, plant: str, controller: str, folder: str | PathLike) -> Study:
    tables = {name: spec.get(name, {}) for name in ("scenario", "study", "factors")}
    for name, table in tables.items():
        if not isinstance(table, dict):
            raise ValueError(f"{name}: expected a table, got {table!r}")
    names = {f.name for f in fields(Scenario)} | {CSV_KEY}
    for key in tables["scenario"]:
        if key not in names:
            raise ValueError(f"scenario.{key}: unknown Scenario field")
    try:
        scenario = scenario_from_dict(Scenario, tables["scenario"], folder)
    except (TypeError, ValueError) as e:
        raise ValueError(f"scenario.{e}") from None
    options = tables["study"]
    for key in options:
        if key not in _STUDY_KEYS:
            raise ValueError(f"study.{key}: unknown key; expected one of {_STUDY_KEYS}")
    model = options.get("controller_model", "sampled" if plant == "vlip" else "nominal")
    if model not in ("nominal", "sampled"):
        raise ValueError(f"study.controller_model: expected 'nominal' or 'sampled', got {model!r}")
    if plant == "vlip" and any(scenario.push_force):
        raise ValueError("scenario.push_force: --plant vlip has no body to push")
    if plant == "vlip" and model != "sampled":
        raise ValueError(
            "study.controller_model: the VLIP plant's one model is its controller's too: expected 'sampled'"
        )
    chunk = options.get("chunk_runs", 50)
    if isinstance(chunk, bool) or not isinstance(chunk, int) or not 1 <= chunk <= CHUNK_RUNS_MAX:
        raise ValueError(f"study.chunk_runs: expected an integer in [1, {CHUNK_RUNS_MAX}], got {chunk!r}")
    dists = {}
    for name, value in tables["factors"].items():
        if name not in FACTORS:
            raise ValueError(f"factors.{name}: unknown factor; expected one of {tuple(FACTORS)}")
        if plant not in FACTORS[name].plants:
            raise ValueError(f"factors.{name}: {_not_on(name, plant)}")
        dists[name] = distribution(f"factors.{name}", value, FACTORS[name])
    _check_pairs(dists)
    out = Study(scenario, {n: dists[n] for n in FACTORS if n in dists}, plant, controller, model, chunk)
    _check_ends(out)
    return out


def _not_on(name: str, plant: str) -> str:
    """Why ``plant`` does not take the factor ``name``."""
    if name.startswith(("noise_", "delay_")):
        return f"--plant {plant} has no state estimate to make noisy or late (--plant hrom and mujoco have)"
    if name == "fan_time_constant":
        return f"--plant {plant} has no fan lag (its fans give their thrust at once; --plant mujoco has)"
    return f"--plant {plant} has no body to give it (it applies on --plant hrom or mujoco)"


def _check_pairs(dists: dict) -> None:
    if "delay_steps" in dists and "delay_s" in dists:
        raise ValueError("factors.delay_s: give the delay once, as delay_steps or delay_s")
    for name in ("push_direction", "push_elevation"):
        if name in dists and "push_size" not in dists:
            raise ValueError(f"factors.{name}: a push's direction needs its size: add factors.push_size")


def _check_ends(s: Study) -> None:
    """Every factor at each end of its range, the others nominal, makes a world the scenario takes."""
    for name, d in s.distributions.items():
        for value in (d.low, d.high):
            v = int(round(value)) if FACTORS[name].integer else value
            try:
                s.world({name: v})
            except ValueError as e:
                raise ValueError(f"factors.{name}: at {value:g} the scenario is refused: {e}") from None
