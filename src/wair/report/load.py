"""A run read back from its folder: ``wair.load(out_dir)``.

The folder is what ``wair simulate`` (or ``wair.report.outputs``' writers) wrote: ``log.csv``,
``summary.json`` with its "provenance" block (``wair.report.provenance``) and, for the HROM and
MuJoCo plants, ``vlip_log.csv``. The scenario, the robot's parameters and the controller's
settings are rebuilt as objects from the block, so ``wair.simulate(loaded.scenario)`` (or
``loaded.rerun()`` for any plant) reproduces the run bit for bit on the same versions. A summary
that does not rebuild (a key missing, a bad value, an unknown field) is refused with a ValueError
naming the file; a results folder never makes wair import a module (``load``).
"""

from __future__ import annotations

import dataclasses
import json
import sys
import typing
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from ..control.hrom import HromSettings
from ..control.hrom_mpc_config import HromMpcSettings
from ..params import HuskyParams
from ..sim.scenario import Scenario
from ..sim.schema import LOG_COLUMNS
from .files import read_log
from .provenance import SCHEMA
from .terminal import one_line

#: The plants a run can come from (``wair.sim.plants.PLANTS``' names).
PLANTS = ("vlip", "hrom", "mujoco")


@dataclass
class LoadedRun:
    """A run read back: its ``log`` (a DataFrame, one row per MPC step, the columns of
    ``wair.sim.schema``), ``summary`` (the dict of ``summary.json``, its "provenance" block
    included), the ``scenario``, ``params`` and ``settings`` (HROM and MuJoCo plants; None for
    the VLIP plant) as objects, the ``plant``'s name and, for the HROM and MuJoCo plants, the
    VLIP run it was compared with (``vlip_log``, or None)."""

    folder: Path
    log: pd.DataFrame
    summary: dict
    scenario: Scenario
    params: HuskyParams
    settings: HromSettings | None
    plant: str
    vlip_log: pd.DataFrame | None = None

    def rerun(self):
        """The same run again, from the rebuilt inputs: the plant's run (``wair.simulate``'s
        ``Run``, ``wair.sim.hrom.run_hrom``'s or ``wair.sim.mujoco_loop.run_mujoco``'s)."""
        if self.plant == "hrom":
            from ..sim.hrom import run_hrom

            return run_hrom(self.scenario, self.settings)
        if self.plant == "mujoco":
            from ..sim.mujoco_loop import run_mujoco  # MuJoCo is loaded only when a run asks for it

            return run_mujoco(self.scenario, self.settings)
        from ..sim.vlip import simulate

        return simulate(self.scenario)


def load(out_dir: str | Path, scenario_class: type[Scenario] | None = None) -> LoadedRun:
    """The run written to ``out_dir``; ValueError naming the file and what is missing or wrong.

    A run of a ``Scenario`` subclass is rebuilt as that class when it is loaded in this process
    (its module imported) or given as ``scenario_class`` (of the same name): a results folder
    never makes wair import a module."""
    folder = Path(out_dir)
    summary_path = folder / "summary.json"
    if not summary_path.is_file():
        raise ValueError(f"{folder}: expected a run folder with a summary.json (what `wair simulate` writes)")
    try:
        summary = json.loads(summary_path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise ValueError(f"{summary_path}: expected the JSON a run writes ({e})") from None
    if isinstance(summary, dict) and {"spec", "study"} <= set(summary):
        raise ValueError(f"{folder}: a Monte Carlo study's folder, not a run's: its runs are in runs.parquet")
    block = summary.get("provenance") if isinstance(summary, dict) else None
    if not isinstance(block, dict) or block.get("schema") != SCHEMA:
        raise ValueError(
            f"{summary_path}: expected a run's 'provenance' block of schema {SCHEMA} (written by wair "
            "0.1.0 and later); this summary has none, so its inputs cannot be rebuilt"
        )
    log_path = folder / "log.csv"
    if not log_path.is_file():
        raise ValueError(f"{folder}: expected the run's log.csv beside its summary.json")
    try:
        inputs = _inputs(summary, block, scenario_class)
    except (KeyError, TypeError, AttributeError, ValueError) as e:
        why = (
            f"missing key {e}"
            if isinstance(e, KeyError)
            else str(e)
            if isinstance(e, ValueError)
            else one_line(e)
        )
        raise ValueError(f"{summary_path}: the recorded inputs do not rebuild: {why}") from None
    vlip_path = folder / "vlip_log.csv"
    return LoadedRun(
        folder, _log(log_path), summary, *inputs, _log(vlip_path) if vlip_path.is_file() else None
    )


def _inputs(summary: dict, block: dict, cls: type[Scenario] | None) -> tuple:
    """(scenario, params, settings, plant) of a run's summary and its provenance ``block``."""
    plant = summary.get("plant", "vlip")
    if plant not in PLANTS:
        raise ValueError(f"plant: expected one of {PLANTS}, got {plant!r}")
    for key, kind in (("scenario", dict), ("params", dict), ("settings", dict | None)):
        if not isinstance(block.get(key), kind):
            raise ValueError(f"provenance.{key}: expected a JSON object, got {block.get(key)!r:.60}")
    params = HuskyParams(**{k: v for table in block["params"].values() for k, v in _numbers(table).items()})
    if block.get("settings") is None and plant != "vlip":
        raise ValueError(f"provenance.settings: expected the controller's settings of a {plant} run")
    settings = None if block.get("settings") is None else _settings(block["settings"])
    return _scenario(block, cls), params, settings, plant


def _log(path: Path) -> pd.DataFrame:
    """A log (``read_log``) with at least the columns of every plant's; ValueError naming the file."""
    try:
        log = pd.DataFrame(read_log(path))
    except (OSError, ValueError, IndexError) as e:
        raise ValueError(f"{path}: expected a log wair wrote ({one_line(e)})") from None
    missing = [c for c in LOG_COLUMNS if c not in log.columns]
    if missing:
        raise ValueError(f"{path}: expected a log wair wrote; it lacks the columns {missing}")
    return log


def _scenario(block: dict, given: type[Scenario] | None) -> Scenario:
    """The scenario of ``block``, of its recorded class (module docstring, ``load``)."""
    recorded = str(block.get("scenario_type", f"{Scenario.__module__}.Scenario"))
    module, _, name = recorded.rpartition(".")
    if given is not None:
        if not (isinstance(given, type) and issubclass(given, Scenario) and given.__qualname__ == name):
            raise ValueError(f"scenario_class: expected the run's class {recorded}, got {given!r}")
        cls = given
    else:
        cls = getattr(sys.modules.get(module), name, None)  # loaded here already, or not at all
        if not (isinstance(cls, type) and issubclass(cls, Scenario)):
            raise ValueError(
                f"the run's scenario is a {recorded}, not loaded here: import it and pass "
                f"it, wair.load(folder, scenario_class={name})"
            )
    values = _numbers(block["scenario"])
    unknown = sorted(set(values) - {f.name for f in dataclasses.fields(cls)})
    if unknown:
        raise ValueError(f"provenance.scenario: unknown fields {unknown} of {recorded}")
    return _dataclass(cls, values)


def _settings(d: dict) -> HromSettings:
    mpc = _dataclass(HromMpcSettings, _numbers(d["mpc"]))
    return _dataclass(HromSettings, _numbers(d) | {"mpc": mpc})


def _dataclass(cls, values: dict):
    """``cls(**values)`` with lists given back as the tuples the fields are declared as."""
    hints = typing.get_type_hints(cls)
    out = {}
    for f in dataclasses.fields(cls):
        if f.name in values:
            v = values[f.name]
            out[f.name] = tuple(v) if isinstance(v, list) and "tuple" in str(hints[f.name]) else v
    return cls(**out)


def _numbers(value):
    """``value`` with the strings "inf", "-inf", "nan" of the provenance block as floats."""
    if isinstance(value, dict):
        return {k: _numbers(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_numbers(v) for v in value]
    if value in ("inf", "-inf", "nan"):
        return float(value)
    return value
