"""A Monte Carlo robustness study: ``runs`` closed loops of a ``Study`` (``wair.sim.uncertainty``),
each in a world drawn from its spec, to their verdicts, on an ``Engine`` (``wair.sim.engine``:
here, a local Dask cluster or an existing one), a chunk at a time.

Run ``i`` (``run_sample``) draws its world from the study's seed and its index alone, runs the
plant's closed loop with what its controller knows (``wair.sim.hrom_loop``'s ``model`` and
``sensor``) and returns one row (``row``): its index, its samples, its verdict (``success``,
``completed``, the failing constraint, its time and reason: ``wair.sim.summary``) and its thrust
(the summary's ``thrust`` block), the same whatever computed it. Chunk ``k`` is runs
``k * chunk_runs`` to ``(k + 1) * chunk_runs - 1``; ``run_study`` skips the chunks already done
and hands each finished one to ``store`` (the report floor writes it to Parquet), so a killed
study resumes where it stopped.
"""

from __future__ import annotations

from collections.abc import Callable, Collection

from .hrom_loop import HromLoop, drive
from .hrom_mpc import MpcLoop
from .plants import PLANTS, controller_settings
from .summary import hrom_summary
from .uncertainty import FACTORS, Study

#: The result columns of a row after its samples: name -> type ("bool", "str", "float"; str and
#: float columns may be None).
RESULT_COLUMNS = {
    "success": "bool",
    "completed": "bool",
    "failure_constraint": "str",
    "failure_time_s": "float",
    "failure_reason": "str",
    "thrust_mean_total_N": "float",
    "thrust_max_total_N": "float",
    "thrust_max_per_fan_N": "float",
    "tracking_rmse_m": "float",
}
#: The failing constraint of a run whose world was refused (``run_sample``).
ERROR = "error"
#: The largest number of runs of a study.
RUNS_MAX = 100_000_000


def columns(study: Study) -> dict[str, str]:
    """The columns of a study's rows and their types ("int", "float", "bool", "str"): the run's
    index, its samples (in ``FACTORS``' order), then ``RESULT_COLUMNS``."""
    samples = {n: "int" if FACTORS[n].integer else "float" for n in FACTORS if n in study.distributions}
    return {"run": "int"} | samples | RESULT_COLUMNS


def closed_loop_summary(study: Study, seed: int, index: int) -> tuple[dict, dict]:
    """(the samples, the summary) of run ``index``: its world's closed loop to its verdict."""
    values, world = study.sample(seed, index)
    scenario = world.scenario
    if study.plant == "vlip":
        return values, PLANTS["vlip"].run(scenario).summary
    settings = controller_settings(scenario, study.controller)
    if study.plant == "mujoco":
        from .mujoco_loop import mujoco_loop, mujoco_summary

        loop = mujoco_loop(scenario, settings, None, world.model, world.sensor)
        return values, mujoco_summary(scenario, settings, loop)
    loop_class = MpcLoop if study.controller == "hrom-mpc" else HromLoop
    loop = drive(loop_class(scenario, settings, world.model, world.sensor))
    return values, hrom_summary(scenario, settings, loop, scenario.husky_params())


def row(index: int, values: dict, summary: dict) -> dict:
    """The table row of run ``index`` (``columns``) from its samples and summary."""
    failure, thrust = summary["failure"] or {}, summary["thrust"]
    return {"run": index} | values | {
        "success": bool(summary["success"]),
        "completed": bool(summary["completed"]),
        "failure_constraint": failure.get("constraint"),
        "failure_time_s": failure.get("time_s"),
        "failure_reason": failure.get("reason"),
        "thrust_mean_total_N": thrust["mean_total_N"],
        "thrust_max_total_N": thrust["max_total_N"],
        "thrust_max_per_fan_N": thrust["max_per_fan_N"],
        "tracking_rmse_m": summary["tracking"]["position_rmse_m"],
    }  # fmt: skip


def run_sample(study: Study, seed: int, index: int) -> dict:
    """Run ``index`` of the study of ``seed``: its row (module docstring). A world that the plant
    or the controller refuses (a ValueError: a combination of samples no factor's range alone
    rules out) is a failure on ``ERROR``, its reason the message, so one run cannot stop a study."""
    try:
        return row(index, *closed_loop_summary(study, seed, index))
    except ValueError as e:
        failed = dict.fromkeys(RESULT_COLUMNS) | {"success": False, "completed": False}
        return {"run": index} | study.draw(seed, index) | failed | {"failure_constraint": ERROR,
                                                                     "failure_reason": str(e)}  # fmt: skip


def chunks(runs: int, chunk_runs: int) -> list[range]:
    """The chunks of a study of ``runs`` runs: ranges of run indices, ``chunk_runs`` each (the
    last may hold fewer)."""
    return [range(start, min(start + chunk_runs, runs)) for start in range(0, runs, chunk_runs)]


def run_study(
    study: Study,
    runs: int,
    seed: int,
    store: Callable[[int, list[dict]], None],
    done: Collection[int] = (),
    engine=None,
    progress: Callable[[int, int], None] | None = None,
) -> int:
    """Compute the chunks of the study (``chunks``) that are not ``done`` (chunk numbers) on
    ``engine`` (an entered ``wair.sim.engine.Engine``; None: here) and give each finished chunk,
    its rows in run order, to ``store(k, rows)``; ``progress(done, total)`` in runs, those done
    before included. Returns the number of runs computed. ValueError for ``runs`` not in [1,
    ``RUNS_MAX``] or ``seed`` not an integer >= 0."""
    if isinstance(runs, bool) or not isinstance(runs, int) or not 1 <= runs <= RUNS_MAX:
        raise ValueError(f"runs: expected an integer in [1, {RUNS_MAX}], got {runs!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed: expected an integer >= 0, got {seed!r}")
    if engine is None:
        from .engine import Engine

        with Engine(workers=1) as here:
            return run_study(study, runs, seed, store, done, here, progress)
    todo = [(k, c) for k, c in enumerate(chunks(runs, study.chunk_runs)) if k not in done]
    finished = runs - sum(len(c) for _, c in todo)
    if progress is not None:
        progress(finished, runs)
    arguments = [(study, seed, i) for _, c in todo for i in c]
    owner = {i: k for k, c in todo for i in c}
    sizes = {k: len(c) for k, c in todo}
    rows: dict[int, list[dict]] = {k: [] for k, _ in todo}
    for count, (j, result) in enumerate(engine.results(run_sample, arguments), 1):
        k = owner[arguments[j][2]]
        rows[k].append(result)
        if len(rows[k]) == sizes[k]:
            store(k, sorted(rows.pop(k), key=lambda r: r["run"]))
        if progress is not None:
            progress(finished + count, runs)
    return len(arguments)
