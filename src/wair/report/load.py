"""A run read back from its folder: ``wair.load(out_dir)``.

The folder is what ``wair simulate`` (or ``wair.report.outputs``' writers) wrote: ``log.csv``,
``summary.json`` with its "provenance" block (``wair.report.provenance``) and, for the HROM and
MuJoCo plants, ``vlip_log.csv``. The scenario, the robot's parameters and the controller's
settings are rebuilt as objects from the block, so ``wair.simulate(loaded.scenario)`` (or
``loaded.rerun()`` for any plant) reproduces the run bit for bit on the same versions.
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import typing
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from ..control.hrom import HromSettings
from ..control.hrom_mpc_config import HromMpcSettings
from ..params import HuskyParams
from ..sim.scenario import Scenario
from .files import read_log
from .provenance import SCHEMA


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


def load(out_dir: str | Path) -> LoadedRun:
    """The run written to ``out_dir``; ValueError naming the file and what is missing or wrong."""
    folder = Path(out_dir)
    summary_path = folder / "summary.json"
    if not summary_path.is_file():
        raise ValueError(f"{folder}: expected a run folder with a summary.json (what `wair simulate` writes)")
    try:
        summary = json.loads(summary_path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise ValueError(f"{summary_path}: expected the JSON a run writes ({e})") from None
    block = summary.get("provenance") if isinstance(summary, dict) else None
    if not isinstance(block, dict) or block.get("schema") != SCHEMA:
        raise ValueError(
            f"{summary_path}: expected a 'provenance' block of schema {SCHEMA} (written by wair 0.1.0 "
            "and later); this summary has none, so its inputs cannot be rebuilt"
        )
    log_path = folder / "log.csv"
    if not log_path.is_file():
        raise ValueError(f"{folder}: expected the run's log.csv beside its summary.json")
    scenario = _scenario(block, summary_path)
    vlip_path = folder / "vlip_log.csv"
    return LoadedRun(
        folder,
        pd.DataFrame(read_log(log_path)),
        summary,
        scenario,
        HuskyParams(**{k: v for table in block["params"].values() for k, v in _numbers(table).items()}),
        None if block["settings"] is None else _settings(block["settings"]),
        str(summary.get("plant", "vlip")),
        pd.DataFrame(read_log(vlip_path)) if vlip_path.is_file() else None,
    )


def _scenario(block: dict, where: Path) -> Scenario:
    """The scenario of ``block``, of its recorded class when that is importable and a
    ``Scenario``, else a ``Scenario``."""
    cls = Scenario
    module, _, name = str(block.get("scenario_type", "")).rpartition(".")
    try:
        found = getattr(importlib.import_module(module), name) if module else Scenario
    except (ImportError, AttributeError):
        found = Scenario
    if isinstance(found, type) and issubclass(found, Scenario):
        cls = found
    try:
        return _dataclass(cls, _numbers(block["scenario"]))
    except (TypeError, ValueError) as e:
        raise ValueError(f"{where}: the recorded scenario does not rebuild ({e})") from None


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
