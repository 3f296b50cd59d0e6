"""The climb across slopes (and friction coefficients): parallel runs, a table and a plot.

Each scenario runs in its own process (``concurrent.futures`` with the "spawn" start method,
so no solver state is shared); its summary becomes one row of the table. Solve times measured
with several runs in parallel compete for the cores: compare them across rows, not with a run
on an idle machine.

The VLIP's ground reaction forces, tracking and solve times do not depend on the slope (eq. 12:
the thrusters cancel gravity along and normal to the slope), so across slopes only the thrust
changes for ``--plant vlip``; the HROM plant (``wair.hrom_sim``) is where the slope shows.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path

from .vlip import Scenario, simulate

#: Columns of ``sweep.csv``, in order (units in the names).
TABLE_COLUMNS = (
    "slope_deg", "mu", "thrust_max_along_N", "thrust_max_normal_N", "thrust_max_total_N",
    "thrust_capacity_N", "steps_over_capacity", "position_rmse_m", "velocity_rmse_mps",
    "cone_max_ratio", "cone_mean_ratio", "cone_min_margin_N", "cone_violations", "min_normal_force_N",
    "qp_failures", "solve_median_us", "solve_p99_us", "iterations_max", "wall_time_s",
)  # fmt: skip


def parse_slopes(text: str) -> list[float]:
    """Slopes in degrees from "start:stop:step" (stop included) or "a,b,c"; ValueError if bad."""
    text = text.strip()
    try:
        if ":" in text:
            parts = [float(p) for p in text.split(":")]
            if len(parts) != 3:
                raise ValueError
            start, stop, step = parts
            if not (math.isfinite(start) and math.isfinite(stop) and math.isfinite(step)) or step <= 0:
                raise ValueError
            if stop < start:
                raise ValueError
            count = int(math.floor((stop - start) / step + 1e-9)) + 1
            if count > 10000:
                raise ValueError
            slopes = [round(start + i * step, 12) for i in range(count)]
        else:
            slopes = [float(p) for p in text.split(",") if p.strip()]
            if not slopes:
                raise ValueError
    except ValueError:
        raise ValueError(
            f"--slopes: expected START:STOP:STEP (degrees, STEP > 0, STOP >= START) or a,b,c, got {text!r}"
        ) from None
    for s in slopes:
        if not (math.isfinite(s) and 0.0 <= s <= 90.0):
            raise ValueError(f"--slopes: every slope must lie in [0, 90] degrees, got {s:g}")
    return slopes


def _run_one(fields: dict) -> dict:
    return simulate(Scenario(**fields)).summary


def run_vlip(
    scenarios: Sequence[Scenario], jobs: int | None = None, progress: Callable[[int, int], None] | None = None
) -> list[dict]:
    """Summaries of ``scenarios`` (in their order), run in up to ``jobs`` processes."""
    from dataclasses import asdict

    for s in scenarios:
        s.validate()
    if jobs == 1 or len(scenarios) == 1:
        out = []
        for i, s in enumerate(scenarios):
            out.append(simulate(s).summary)
            if progress is not None:
                progress(i + 1, len(scenarios))
        return out
    results: list[dict | None] = [None] * len(scenarios)
    with ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("spawn")) as pool:
        futures = {pool.submit(_run_one, asdict(s)): i for i, s in enumerate(scenarios)}
        for done, fut in enumerate(as_completed(futures), 1):
            results[futures[fut]] = fut.result()
            if progress is not None:
                progress(done, len(scenarios))
    return results  # type: ignore[return-value]


def row(summary: dict) -> dict:
    """One row of the table from a run's summary."""
    inputs = summary["inputs"]
    return {
        "slope_deg": inputs["slope_deg"],
        "mu": inputs["mu"],
        "thrust_max_along_N": summary["thrust_N"]["max_along"],
        "thrust_max_normal_N": summary["thrust_N"]["max_normal"],
        "thrust_max_total_N": summary["thrust_N"]["max_total"],
        "thrust_capacity_N": summary["thrust_N"].get("capacity"),
        "steps_over_capacity": summary["thrust_N"].get("steps_over_capacity"),
        "position_rmse_m": summary["tracking"]["position_rmse_m"],
        "velocity_rmse_mps": summary["tracking"]["velocity_rmse_mps"],
        "cone_max_ratio": summary["friction_cone"]["max_ratio"],
        "cone_mean_ratio": summary["friction_cone"].get("mean_ratio"),
        "cone_min_margin_N": summary["friction_cone"].get("min_margin_N"),
        "cone_violations": summary["friction_cone"]["violations"],
        "min_normal_force_N": summary["min_normal_force_N"],
        "qp_failures": summary["qp_failures"],
        "solve_median_us": summary["solve_time_us"]["median"],
        "solve_p99_us": summary["solve_time_us"]["p99"],
        "iterations_max": summary["iterations"]["max"],
        "wall_time_s": summary["wall_time_s"],
    }


def write_table(rows: list[dict], path: str | Path) -> Path:
    path = Path(path)
    with path.open("w", encoding="utf-8", newline="") as f:
        w = csv.DictWriter(f, fieldnames=TABLE_COLUMNS, extrasaction="ignore", lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in TABLE_COLUMNS})
    return path


def format_table(rows: list[dict]) -> str:
    """A short fixed-width view of the table for the terminal."""
    cols = [
        ("slope", "slope_deg", "{:5.0f}"), ("mu", "mu", "{:5.2f}"),
        ("|F|max N", "thrust_max_total_N", "{:8.1f}"), ("Fx max", "thrust_max_along_N", "{:7.1f}"),
        ("|Fy|max", "thrust_max_normal_N", "{:7.1f}"), ("pos rmse mm", "position_rmse_m", "{:11.2f}"),
        ("cone ratio", "cone_max_ratio", "{:10.3f}"), ("fails", "qp_failures", "{:5d}"),
        ("med us", "solve_median_us", "{:6.1f}"), ("p99 us", "solve_p99_us", "{:6.1f}"),
    ]  # fmt: skip
    lines = ["  ".join(h.rjust(len(fmt.format(0))) for h, _, fmt in cols)]
    for r in rows:
        cells = []
        for _, key, fmt in cols:
            v = r[key] * (1e3 if key == "position_rmse_m" else 1)
            cells.append(fmt.format(int(v) if "d" in fmt else float(v)))
        lines.append("  ".join(cells))
    return "\n".join(lines)
