"""The one CSV and JSON writer and reader of every output.

CSV: a header row, then one row per entry; floats in full precision (``repr``, "nan" where a
value does not apply, e.g. a swing foot's cone margin), integers and booleans as integers,
text as is, None as an empty cell. JSON: indented, NaN and inf refused (a value that does not
apply is null).
"""

from __future__ import annotations

import csv
import json
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np

from ..sim.schema import INTEGER_COLUMNS, TEXT_COLUMNS


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, str):
        return v
    if isinstance(v, bool | np.bool_ | int | np.integer):
        return str(int(v))
    return repr(float(v))


def write_csv(path: str | Path, columns: Sequence[str], rows: Iterable[Sequence]) -> Path:
    """Write ``rows`` (each a sequence in the order of ``columns``) under a header of ``columns``."""
    path = Path(path)
    with path.open("w", encoding="utf-8", newline="\n") as f:
        f.write(",".join(columns) + "\n")
        for row in rows:
            f.write(",".join(_cell(v) for v in row) + "\n")
    return path


def write_log(path: str | Path, log: Mapping[str, np.ndarray], columns: Sequence[str] | None = None) -> Path:
    """Write the ``columns`` of a log (column name -> array; default: all, in order) as CSV."""
    columns = list(log) if columns is None else list(columns)
    return write_csv(path, columns, zip(*(log[c] for c in columns), strict=True))


def write_table(path: str | Path, columns: Sequence[str], rows: Iterable[Mapping]) -> Path:
    """Write table rows (dicts; a missing key is an empty cell) with the ``columns`` as CSV."""
    return write_csv(path, columns, ([r.get(c) for c in columns] for r in rows))


def read_log(path: str | Path) -> dict[str, np.ndarray]:
    """Read a log written by ``write_log`` back into column arrays (text, integer and float
    columns as ``wair.sim.schema`` says)."""
    with Path(path).open(encoding="utf-8", newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    out = {}
    for j, name in enumerate(header):
        values = [r[j] for r in body]
        if name in TEXT_COLUMNS:
            out[name] = np.array(values, dtype=object)
        elif name in INTEGER_COLUMNS:
            out[name] = np.array(values, dtype=int)
        else:
            out[name] = np.array(values, dtype=float)
    return out


def write_json(path: str | Path, data) -> Path:
    """Write ``data`` as indented JSON; NaN and inf are refused (ValueError)."""
    path = Path(path)
    path.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    return path
