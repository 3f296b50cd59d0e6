"""Monte Carlo robustness studies on Dask distributed (``wair montecarlo``): throughput and a study.

1. Runs per second of the default spec (the paper's 10 s climb on the HROM plant, modest
   uncertainties: ``wair.sim.uncertainty.DEFAULT_SPEC``), ``SCALING_RUNS`` runs a pass, median
   of ``PASSES`` passes: here (one worker, no cluster), a local Dask cluster of 1 worker and one
   of 2, taking turns pass by pass (so another user of the cores weighs on each alike); the
   scaling efficiency of 2 workers against 1 (rate ratio / 2). Per-run wall times (median,
   p99) from the runs made here.
2. A 1,000-run study of the default spec through the command (``wair montecarlo --runs 1000``,
   a local cluster of every core): wall time, runs per second, the success rate with its Wilson
   95 % interval, the failures by constraint and the success rate by bins of some factors; its
   plot is kept as ``benchmarks/results/montecarlo_success_by_factor.png``.

Run with the wair environment (``make bench``). Writes ``benchmarks/results/montecarlo.md``. The
machine is shared and noisy: a second user of a core halves what a second worker can add.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import tempfile
import time
from pathlib import Path

import dask
import distributed
import numpy as np
import pyarrow
from _report import RESULTS, machine, write_result

from wair.cli import command as cli
from wair.sim import montecarlo, uncertainty
from wair.sim.engine import Engine

PASSES = 3
SCALING_RUNS = 24
STUDY_RUNS = 1000


def _rate(study, engine: Engine, first: int) -> float:
    """Runs per second of runs ``first`` .. ``first + SCALING_RUNS - 1`` on ``engine``."""
    rows = []
    t0 = time.perf_counter()
    arguments = [(study, 0, i) for i in range(first, first + SCALING_RUNS)]
    for _, row in engine.results(montecarlo.run_sample, arguments):
        rows.append(row)
    return len(rows) / (time.perf_counter() - t0)


def _load() -> float:
    """The load average over the last minute (the other users of the cores), NaN if unknown."""
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")


class _Here:
    """The runs made here, one after the other: the rate of a pass, and every run's wall time."""

    def __init__(self, study) -> None:
        self.study, self.walls = study, []
        montecarlo.run_sample(study, 0, 10**6)  # warm imports and caches

    def rate(self, first: int) -> float:
        t0 = time.perf_counter()
        for i in range(first, first + SCALING_RUNS):
            t1 = time.perf_counter()
            montecarlo.run_sample(self.study, 0, i)
            self.walls.append(time.perf_counter() - t1)
        return SCALING_RUNS / (time.perf_counter() - t0)


def _passes(study) -> tuple[dict[str, list[float]], dict[str, float], list[float], dict[str, float]]:
    """(rates of the passes per place, cluster start-up times (s), the wall times of the runs made
    here, the load average after each place's passes). The places take turns, pass by pass, so
    that another user of the cores weighs on each alike."""
    here = _Here(study)
    t0 = time.perf_counter()
    with _OneWorker() as one:
        t1 = time.perf_counter()
        with Engine(workers=2) as two:
            starts = {"one": t1 - t0, "two": time.perf_counter() - t1}
            for engine, n in ((one, 1), (two, 2)):  # warm every worker
                list(engine.results(montecarlo.run_sample, [(study, 0, 10**6 + i) for i in range(2 * n)]))
            rates, loads = {"here": [], "one": [], "two": []}, {}
            for k in range(PASSES):
                first = k * SCALING_RUNS
                rates["here"].append(here.rate(first))
                loads["here"] = _load()
                rates["one"].append(_rate(study, one, first))
                loads["one"] = _load()
                rates["two"].append(_rate(study, two, first))
                loads["two"] = _load()
    return rates, starts, here.walls, loads


class _OneWorker:
    """A local Dask cluster of one worker, given to the engine by its address (the same code path
    as any cluster's): ``Engine(workers=1)`` would run here instead."""

    def __enter__(self) -> Engine:
        self.cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=":0",
                                                silence_logs=logging.ERROR)  # fmt: skip
        self.engine = Engine(scheduler=self.cluster.scheduler_address).__enter__()
        return self.engine

    def __exit__(self, *exc) -> None:
        self.engine.__exit__(*exc)
        self.cluster.close()


def _study_1000() -> tuple[dict, float]:
    """The summary of the 1000-run default study through the command, and its wall time (s)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "mc"
        t0 = time.perf_counter()
        status = cli.main(["montecarlo", "--runs", str(STUDY_RUNS), "--out", str(out)])
        wall = time.perf_counter() - t0
        if status != 0:
            raise SystemExit(f"wair montecarlo exited with {status}")
        RESULTS.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(out / "success_by_factor.png", RESULTS / "montecarlo_success_by_factor.png")
        return json.loads((out / "summary.json").read_text()), wall


def _row(where: str, rates: list[float], start: float | None, load: float) -> str:
    passes = ", ".join(f"{r:.2f}" for r in rates)
    start_s = "" if start is None else f"{start:.1f}"
    return f"| {where} | {np.median(rates):.2f} | {passes} | {start_s} | {load:.2f} |"


def _bins(summary: dict, names: tuple[str, ...]) -> list[str]:
    """Table rows of ``summary``'s success by bins of the factors ``names``."""
    rows = []
    for name in names:
        for c in summary["success_by_factor"].get(name, []):
            lo, hi = c["interval_95"]
            rows.append(f"| {name} | {c['low']:.4g} to {c['high']:.4g} | {c['runs']} | {c['rate']:.1%} | "
                        f"{lo:.1%} to {hi:.1%} |")  # fmt: skip
    return rows


def main() -> None:
    study = uncertainty.study(uncertainty.read_spec(None))
    load_start = _load()
    rates, starts, walls, loads = _passes(study)
    r_here, r_one, r_two = (float(np.median(rates[k])) for k in ("here", "one", "two"))
    print(f"runs/s: here {r_here:.2f}, 1 Dask worker {r_one:.2f}, 2 Dask workers {r_two:.2f}", flush=True)
    summary, wall = _study_1000()
    s = summary["success"]
    lo, hi = s["interval_95"]
    failures = ", ".join(f"{k} {v}" for k, v in summary["failures_by_constraint"].items()) or "none"
    load = _load()
    lines = [
        "# Monte Carlo robustness on Dask distributed",
        "",
        f"Machine: {machine(np, dask, distributed, pyarrow)}. Load average (1 min) at the start "
        f"{load_start:.2f}, at the end {load:.2f}: above 1, another process shares the cores.",
        "`python benchmarks/bench_montecarlo.py`; the default spec (`wair.sim.uncertainty.DEFAULT_SPEC`):",
        "the paper's 10 s climb (40 deg, mu 0.5) on the HROM plant, its controller designed for the",
        "nominal robot.",
        "",
        f"## Runs per second ({SCALING_RUNS} runs a pass, median of {PASSES} passes taken in turn)",
        "",
        "| where | runs/s | passes (runs/s) | cluster start (s) | load average after its last pass |",
        "| --- | --- | --- | --- | --- |",
        _row("here (`--workers 1`, no cluster)", rates["here"], None, loads["here"]),
        _row("local Dask cluster, 1 worker", rates["one"], starts["one"], loads["one"]),
        _row("local Dask cluster, 2 workers", rates["two"], starts["two"], loads["two"]),
        "",
        f"Scaling efficiency of 2 workers: {r_two / (2 * r_one):.0%} against 1 Dask worker, "
        f"{r_two / (2 * r_here):.0%} against the runs made here (ideal: 100 %).",
        f"Rate on one Dask worker over the rate here: {r_one / r_here:.2f} (1: Dask costs a run nothing).",
        f"Wall time of a run here: median {np.median(walls):.3f} s, p99 {np.percentile(walls, 99):.3f} s "
        f"({len(walls)} runs).",
        "",
        f"## A {STUDY_RUNS}-run study of the default spec (`wair montecarlo --runs {STUDY_RUNS}`)",
        "",
        f"- where: {summary['timing']['where']}; wall time {wall:.0f} s (the runs: "
        f"{summary['timing']['wall_time_s']:.0f} s), {summary['timing']['runs_per_s']:.2f} runs/s",
        f"- success rate {s['rate']:.1%}, Wilson 95 % interval {lo:.1%} to {hi:.1%} "
        f"({s['successes']} of {s['runs']})",
        f"- failures by constraint: {failures}",
        f"- failure times: median {summary['failure_time_s']['median']} s",
        "",
        'Success rate by bins of a factor\'s samples (`summary.json["success_by_factor"]`):',
        "",
        "| factor | samples | runs | success rate | Wilson 95 % |",
        "| --- | --- | --- | --- | --- |",
        *_bins(summary, ("mu", "mass", "thrust_limit", "push_size", "delay_steps")),
    ]
    write_result("montecarlo.md", "\n".join(lines))


if __name__ == "__main__":
    main()
