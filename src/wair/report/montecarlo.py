"""The results of a Monte Carlo study (``wair.sim.montecarlo``) in its output folder.

- ``runs.parquet``: one row per run (``wair.sim.montecarlo.columns``): ``run`` (its index), the
  value of every factor it sampled (units of ``wair.sim.uncertainty.FACTORS``), ``success``,
  ``completed``, ``failure_constraint``, ``failure_time_s`` and ``failure_reason`` (null for a
  success), the fans' ``thrust_mean_total_N``, ``thrust_max_total_N``, ``thrust_max_per_fan_N``
  and ``tracking_rmse_m`` (the COM along the slope).
- ``summary.json``: ``success`` (runs, successes, ``rate`` and its Wilson 95 % interval
  ``interval_95``), ``failures_by_constraint`` (most frequent first) with the failures'
  ``failure_time_s`` statistics, ``success_by_factor`` (the plot's numbers), the thrust over
  the runs, ``study`` (runs, seed, plant, controller, what the controller knows, chunk size),
  the resolved ``spec``, ``timing`` (this invocation: where it ran, runs computed and resumed,
  wall time, runs per second) and ``provenance`` (wair's version, git commit, platform:
  ``wair.report.provenance``).
- ``success_by_factor.png``: the success rate (with its Wilson 95 % interval) against each
  factor the spec varies, in bins of its samples (one per value of a whole-number factor with
  few values, else up to ten of equal width), the overall rate dashed.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..sim.uncertainty import FACTORS, Study
from .chunks import write_parquet
from .figures import PNG, FigureFormat, figure
from .files import write_json
from .provenance import git_commit, json_ready, machine, version

#: The normal quantile of a two-sided 95 % interval.
Z_95 = 1.959963984540054
#: Most bins of a factor's panel.
BINS = 10


def wilson_interval(successes: int, runs: int, z: float = Z_95) -> tuple[float, float]:
    """The Wilson score interval of a success rate (``successes`` of ``runs`` >= 1): the rates p
    with |p_hat - p| <= z sqrt(p (1 - p) / n)."""
    if runs < 1 or not 0 <= successes <= runs:
        raise ValueError(
            f"successes, runs: expected 0 <= successes <= runs, runs >= 1, got {successes}, {runs}"
        )
    p, n, z2 = successes / runs, runs, z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return max(0.0, min(centre - half, p)), min(1.0, max(centre + half, p))  # rounding: p inside


def _stats(values: np.ndarray) -> dict:
    values = values[np.isfinite(values)]
    if values.size == 0:
        return dict.fromkeys(("mean", "median", "min", "max"))
    return {"mean": float(values.mean()), "median": float(np.median(values)), "min": float(values.min()),
            "max": float(values.max())}  # fmt: skip


def study_summary(table, study: Study, seed: int, timing: dict) -> dict:
    """The ``summary.json`` of a study's rows (an Arrow table, module docstring)."""
    data = table.to_pydict()
    success = np.array(data["success"], dtype=bool)
    n, k = len(success), int(success.sum())
    lo, hi = wilson_interval(k, n)
    failures: dict[str, int] = {}
    for name in data["failure_constraint"]:
        if name is not None:
            failures[name] = failures.get(name, 0) + 1
    failed_at = np.array([t for t in data["failure_time_s"] if t is not None], dtype=float)
    thrust = {c: _stats(np.array([np.nan if v is None else v for v in data[c]], dtype=float))
              for c in ("thrust_mean_total_N", "thrust_max_total_N", "thrust_max_per_fan_N")}  # fmt: skip
    return {
        "success": {"runs": n, "successes": k, "rate": k / n, "interval_95": [lo, hi], "interval": "Wilson"},
        "failures_by_constraint": dict(sorted(failures.items(), key=lambda kv: (-kv[1], kv[0]))),
        "success_by_factor": success_by_factor(table, study),
        "failure_time_s": _stats(failed_at),
        "thrust_over_runs": thrust,
        "study": {
            "runs": n,
            "seed": seed,
            "plant": study.plant,
            "controller": study.controller,
            "controller_model": study.controller_model,
            "chunk_runs": study.chunk_runs,
            "factors_varied": varied(study),
        },  # fmt: skip
        "spec": json_ready(study.to_dict()),
        "timing": timing,
        "provenance": {"wair_version": version(), "git_commit": git_commit(), **machine(), "seed": seed},
    }


def varied(study: Study) -> list[str]:
    """The factors whose distribution is not a fixed value."""
    return [name for name, d in study.distributions.items() if d.dist != "fixed" and d.high > d.low]


def bins(values: np.ndarray, integer: bool) -> list[np.ndarray]:
    """Masks of ``values`` per bin (module docstring), empty bins left out."""
    distinct = np.unique(values)
    if integer and distinct.size <= 2 * BINS:
        return [values == v for v in distinct]
    edges = np.linspace(values.min(), values.max(), BINS + 1)
    index = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, BINS - 1)
    return [m for m in (index == b for b in range(BINS)) if m.any()]


def success_by_factor(table, study: Study) -> dict[str, list[dict]]:
    """Per factor the spec varies, its bins (``bins``): the samples' ``low``, ``high`` and
    ``mean``, ``runs``, ``successes``, ``rate`` and its Wilson ``interval_95``."""
    data = table.to_pydict()
    success = np.array(data["success"], dtype=bool)
    out = {}
    for name in varied(study):
        values = np.array(data[name], dtype=float)
        out[name] = []
        for mask in bins(values, FACTORS[name].integer):
            k, n, v = int(success[mask].sum()), int(mask.sum()), values[mask]
            cell = {"low": float(v.min()), "high": float(v.max()), "mean": float(v.mean()), "runs": n}
            out[name].append(
                cell | {"successes": k, "rate": k / n, "interval_95": list(wilson_interval(k, n))}
            )
    return out


def plot_success(summary: dict, path: Path, style: FigureFormat = PNG) -> Path | None:
    """``success_by_factor.png`` (module docstring) of a study's ``summary`` at ``path`` in
    ``style``'s format; None (no file) if no factor varies."""
    by_factor, s = summary["success_by_factor"], summary["success"]
    if not by_factor:
        return None
    cols = min(3, len(by_factor))
    rows = math.ceil(len(by_factor) / cols)
    fig = figure(3.6 * cols, 2.6 * rows + 0.4)
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    for ax, (name, cells) in zip(axes, by_factor.items(), strict=False):
        unit = FACTORS[name].unit
        rate = np.array([c["rate"] for c in cells])
        lo, hi = (np.array([c["interval_95"][j] for c in cells]) for j in (0, 1))
        ax.errorbar([c["mean"] for c in cells], rate, yerr=[rate - lo, hi - rate], fmt="o-", ms=3, lw=1,
                    capsize=2, color="tab:blue")  # fmt: skip
        ax.axhline(s["rate"], color="0.5", ls="--", lw=0.8)
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel(f"{name} ({unit})" if unit else name)
        ax.set_ylabel("success rate")
        ax.grid(alpha=0.3)
    for ax in axes[len(by_factor) :]:
        ax.set_axis_off()
    title = f"Success rate against each factor: {s['runs']} runs, {s['rate']:.1%} overall (dashed)"
    fig.suptitle(title + "; 95 % Wilson bars")
    return style.save(fig, path)


def write_study(table, study: Study, seed: int, timing: dict, out: Path, style: FigureFormat = PNG) -> dict:
    """Write ``runs.parquet``, ``summary.json`` and ``success_by_factor.png`` (if a factor varies,
    in ``style``'s format) into ``out``; the summary."""
    write_parquet(out / "runs.parquet", table)
    summary = study_summary(table, study, seed, timing)
    write_json(out / "summary.json", summary)
    plot_success(summary, out / "success_by_factor.png", style)
    return summary


def format_summary(summary: dict) -> str:
    """One paragraph: the success rate with its interval and the failures by constraint."""
    s = summary["success"]
    lo, hi = s["interval_95"]
    text = f"{s['successes']} of {s['runs']} runs succeeded: {s['rate']:.1%}"
    text += f" (95 % interval {lo:.1%} to {hi:.1%})"
    failures = summary["failures_by_constraint"]
    if failures:
        text += "; failures: " + ", ".join(f"{name} {count}" for name, count in failures.items())
    return text
