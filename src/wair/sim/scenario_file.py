"""A climb as a file: ``Scenario.from_toml`` and ``to_toml`` (TOML), and a reference profile as a
CSV of (t, x, xdot) (``read_reference_csv``).

Schema: the keys are the fields of ``wair.sim.scenario.Scenario`` (of the subclass read, for a
subclass), in its units, every key optional: a key left out keeps its default. ``params`` is a
table of ``HuskyParams`` overrides by field name (numbers, matrices as nested lists; a whole
robot file is ``--params``' business, ``HuskyParams.from_toml``). ``xdot0`` left out: the
reference's velocity at t = 0. The reference is the step (``v_initial``, ``v_final``, ``t_step``)
unless one profile is given: ``reference_knots``, (t s, v m/s) knots; ``reference_table``,
(t s, x m, xdot m/s) rows; or, in a file only, ``reference_csv``, a CSV whose header is the line
``t,x,xdot`` (cells stripped of spaces) and whose rows become ``reference_table`` (its path
relative to the TOML file's folder). The same keys make the ``[scenario]`` table of a Monte
Carlo spec (``wair.sim.uncertainty``). An example::

    slope_deg = 45.0
    mu = 0.6
    duration = 8.0
    reference_knots = [[0, 0.2], [5, 0.2], [6, 0.4]]  # 0.2 m/s, then up to 0.4 m/s over a second
    # reference_csv = "profile.csv"                   # or a table: t,x,xdot rows from t = 0

    [params]
    mass = 9.0

An unknown key or table, a bad value (the checks of ``Scenario``) or a bad CSV (header, a row
that is not three finite numbers, times not strictly increasing from 0) is refused with a
ValueError naming the file, the key and, in a CSV, the line. ``to_toml`` writes every field but
an unset ``xdot0`` (floats with ``repr``, exact on reading): the file the run can be remade from.
The run's own record is ``summary.json``'s provenance block, which holds the profile's values,
not the CSV's path (``wair.report.provenance``).
"""

from __future__ import annotations

import csv
import io
import json
import tomllib
from dataclasses import fields
from os import PathLike
from pathlib import Path
from typing import TypeVar

import numpy as np

from .reference import TABLE_COLUMNS, check_profile

#: ``wair.sim.scenario.Scenario`` or a subclass (passed in: this module does not import it).
S = TypeVar("S")
#: The key of a file that names a CSV table instead of giving ``reference_table`` inline.
CSV_KEY = "reference_csv"
_PROFILES = ("reference_knots", "reference_table", CSV_KEY)


def read_scenario(cls: type[S], path: str | PathLike) -> S:
    """The ``cls`` (``Scenario`` or a subclass) of the TOML file ``path``; ValueError naming the
    file and the key."""
    path = Path(path)
    try:
        with path.open("rb") as f:
            data = tomllib.load(f)
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise ValueError(f"{path}: expected a readable TOML scenario file ({e})") from None
    try:
        return scenario_from_dict(cls, data, path.parent)
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None


def scenario_from_dict(cls: type[S], data: dict, base: str | PathLike = ".") -> S:
    """The ``cls`` of the keys of a scenario file, read (``tomllib``) into ``data``, with a
    ``reference_csv`` path relative to the folder ``base``; ValueError naming the key."""
    names = [f.name for f in fields(cls)]
    for key, value in data.items():
        if key not in names and key != CSV_KEY:
            what = f"table [{key}]" if isinstance(value, dict) else f"key {key!r}"
            raise ValueError(f"unknown {what}; expected the fields of {cls.__name__}: {', '.join(names)}")
    given = [key for key in _PROFILES if data.get(key)]  # an empty profile is none
    if len(given) > 1:
        raise ValueError(f"{given[1]}: expected one reference profile, got {given[0]} too")
    values = dict(data)
    if CSV_KEY in values:
        csv_path = values.pop(CSV_KEY)
        if not isinstance(csv_path, str):
            raise ValueError(f"{CSV_KEY}: expected the path of a CSV file (a string), got {csv_path!r}")
        try:
            values["reference_table"] = read_reference_csv(Path(base) / csv_path)
        except ValueError as e:
            raise ValueError(f"{CSV_KEY}: {e}") from None
    if isinstance(values.get("params"), dict):
        values["params"] = {k: _robot_value(k, v) for k, v in values["params"].items()}
    try:
        return cls(**values)
    except ValueError as e:
        if CSV_KEY in data and str(e).startswith("reference_table"):
            raise ValueError(f"{CSV_KEY} {data[CSV_KEY]!r}: {e}") from None
        raise


def read_reference_csv(path: str | PathLike) -> tuple[tuple[float, float, float], ...]:
    """The rows (t s, x m, xdot m/s) of a CSV reference table (header ``t,x,xdot``; blank lines
    skipped), checked as ``Scenario.reference_table`` is; ValueError naming the file and the line."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"{path}: expected a readable CSV of {','.join(TABLE_COLUMNS)} ({e})") from None
    reader = csv.reader(io.StringIO(text))
    rows, labels = [], []
    try:
        header = next(reader, [])
        if [cell.strip() for cell in header] != list(TABLE_COLUMNS):
            raise ValueError(f"{path}: line 1: expected the header t,x,xdot, got {','.join(header)!r}")
        for cells in reader:
            if not any(cell.strip() for cell in cells):
                continue
            line = f"line {reader.line_num}"
            try:
                rows.append(tuple(float(cell) for cell in cells))
            except ValueError:
                raise ValueError(
                    f"{path}: {line}: expected three numbers t,x,xdot, got {','.join(cells)!r}"
                ) from None
            labels.append(line)
    except csv.Error as e:
        raise ValueError(f"{path}: line {reader.line_num}: expected CSV ({e})") from None
    if not rows:
        raise ValueError(f"{path}: expected rows t,x,xdot after the header, got none")
    return check_profile(str(path), rows, TABLE_COLUMNS, labels)


def write_scenario(scenario: S, path: str | PathLike) -> None:
    """Write ``scenario`` to the TOML file ``path`` (``toml_text``)."""
    Path(path).write_text(toml_text(scenario), encoding="utf-8")


def toml_text(scenario: S) -> str:
    """The TOML of ``scenario``: every field but an unset ``xdot0``, dict fields (``params``) as
    tables after the keys; ``scenario_from_dict(type(scenario), tomllib.loads(text))`` gives it back."""
    name = type(scenario).__name__
    lines = [f"# A climb ({name}) written by wair ({name}.to_toml); the keys are its fields."]
    tables = []
    for f in fields(scenario):
        value = getattr(scenario, f.name)
        if isinstance(value, dict):
            tables.append((f.name, value))
        elif value is not None:
            lines.append(f"{f.name} = {_toml(f.name, value)}")
    for table, entries in tables:
        lines.append(f"\n[{table}]")
        lines += [f"{key} = {_toml(f'{table}.{key}', value)}" for key, value in entries.items()]
    return "\n".join(lines) + "\n"


def _toml(name: str, value) -> str:
    """TOML text of a number, string or (nested) sequence of them, exact on reading (``repr``);
    a sequence of sequences one element a line."""
    if isinstance(value, bool | np.bool_):
        return "true" if value else "false"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        return repr(float(value))
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(value, list | tuple | np.ndarray):
        items = [_toml(name, v) for v in value]
        if any(isinstance(v, list | tuple | np.ndarray) for v in value):
            return "[\n" + "".join(f"    {item},\n" for item in items) + "]"
        return "[" + ", ".join(items) + "]"
    raise ValueError(f"{name}: expected a number, a string or a list of them to write, got {value!r}")


def _robot_value(key: str, value) -> float | list:
    """A ``[params]`` entry as a float or nested lists of floats: a number or a rectangular matrix
    of numbers, else a ValueError naming it."""
    bad = ValueError(f"[params] {key}: expected a number or a matrix of numbers, got {value!r}")
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in _leaves(value)):
        raise bad
    try:
        return np.array(value, dtype=float).tolist()
    except ValueError:  # a ragged list
        raise bad from None


def _leaves(value) -> list:
    """The entries of nested lists, flattened."""
    return [x for v in value for x in _leaves(v)] if isinstance(value, list) else [value]
