"""The climb across slopes (and friction coefficients, fan models, controllers) on either plant:
one parallel runner.

The runs go to the engine of every batch of runs (``wair.sim.engine.Engine``, Dask
distributed): a local cluster of ``jobs`` worker processes (so no solver state is shared), an
existing cluster at ``scheduler``, or this process with ``jobs=1``; each run's summary
(``wair.sim.summary``) is what comes back. The local workers die with the process that started
them (killed, even by SIGKILL), so no worker outlives a sweep. Solve times measured with several
runs in parallel compete for the cores: compare them across rows, not with a run on an idle
machine.

The VLIP's ground reaction forces, tracking and solve times do not depend on the slope (eq. 12:
the thrusters cancel gravity along and normal to the slope), so across slopes only the thrust
changes for ``plant="vlip"``; the HROM plant (``wair.sim.hrom``) is where the slope shows. On
the HROM each run has its controller (``HromSettings.controller``: the VLIP stack or the HROM
MPC), one for every run or one per run, so that one pool runs both controllers side by side.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence

from ..control.hrom import HromSettings
from .engine import Engine
from .plants import PLANTS, controller_settings
from .scenario import Scenario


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


def static_minimum(scenario: Scenario) -> dict:
    """The least thrust a climb of ``scenario`` needs at all (``wair.statics.ClimbStatics``): its
    slope, mu and robot (the fans' axes, deflection and T_max), on the closed loop's stance (the
    diagonal pair FR+HL), each foot pressing with at least half the MPC's ``lambda_min``, the
    posture's pitch searched within the leg limits (roll held at 0, as the posture law does).
    JSON-ready: N, deg; null where no thrust holds the robot."""
    from ..statics import ClimbStatics, StaticsSettings

    statics = ClimbStatics(
        scenario.husky_params(), settings=StaticsSettings(lambda_min=scenario.lambda_min / 2)
    )
    r = statics.solve(scenario.slope, scenario.mu, "pair")
    pitch = None if r.posture_pitch is None else math.degrees(r.posture_pitch)
    return {
        "stance": "pair",
        "min_total_thrust_N": r.min_total_thrust_N if math.isfinite(r.min_total_thrust_N) else None,
        "min_max_fan_thrust_N": r.min_max_fan_thrust_N if math.isfinite(r.min_max_fan_thrust_N) else None,
        "feasible": r.feasible,
        "posture_pitch_deg": pitch,
    }


def grid(
    base: Scenario,
    plant: str,
    slopes: Sequence[float],
    mus: Sequence[float],
    deflections: Sequence[float] | None = None,
    controllers: Sequence[str] = ("vlip",),
) -> tuple[list[Scenario], list[HromSettings] | None]:
    """The runs of a sweep, for ``run_sweep``: ``base`` at every slope (deg), mu, fan model (the
    fans' deflection half-angle, deg; None: the base's fans) and controller, outermost first in
    the order controller, fan model, mu, slope; with their ``HromSettings`` on the HROM (None on
    the VLIP plant). ValueError (naming the field) for a value the scenario refuses."""
    for d in deflections or []:
        if not (isinstance(d, int | float) and 0 <= d <= 180):  # NaN fails too
            raise ValueError(f"deflection: expected fan deflections in [0, 180] degrees, got {d!r}")
    runs = [(c, d, mu, s) for c in controllers for d in deflections or [None] for mu in mus for s in slopes]
    scenarios = []
    for _, d, mu, s in runs:
        params = base.params if d is None else base.params | {"thruster_deflection": math.radians(d)}
        scenarios.append(base.replace(slope_deg=s, mu=mu, params=params))
    if plant == "vlip":
        return scenarios, None
    return scenarios, [controller_settings(s, c) for s, (c, *_) in zip(scenarios, runs, strict=True)]


def run_one(plant: str, scenario: Scenario, settings: HromSettings | None = None) -> dict:
    """The summary of ``scenario`` on ``plant`` ("vlip", or "hrom" and "mujoco" with the run's
    ``settings``, its controller among them); on a plant with a body with its ``static_minimum``
    in ``summary["hrom"]["static_minimum"]``."""
    if plant in ("hrom", "mujoco"):
        if plant == "hrom":
            from .hrom import run_hrom

            summary = run_hrom(scenario, settings, compare_vlip=False).summary
        else:
            from .mujoco_loop import run_mujoco

            summary = run_mujoco(scenario, settings).summary
        summary["hrom"]["static_minimum"] = static_minimum(scenario)
        return summary
    return PLANTS[plant].run(scenario, None, "vlip" if settings is None else settings.controller).summary


def _settings(plant: str, settings, n: int) -> list[HromSettings | None]:
    """One ``HromSettings`` (or None: the plant's default) per run; ValueError if ``settings`` is
    neither None, one ``HromSettings`` nor ``n`` of them, or names a controller ``plant`` lacks."""
    one = settings is None or isinstance(settings, HromSettings)
    out = [settings] * n if one else list(settings)
    if len(out) != n or not all(s is None or isinstance(s, HromSettings) for s in out):
        raise ValueError(f"settings: expected None, an HromSettings or {n} of them (one per scenario)")
    for s in out:
        if s is not None and s.controller not in PLANTS[plant].controllers:
            allowed = PLANTS[plant].controllers
            raise ValueError(
                f"settings: the {plant} plant takes the controllers {allowed}, got {s.controller!r}"
            )
    return [HromSettings() if plant != "vlip" and s is None else s for s in out]


def run_sweep(
    scenarios: Sequence[Scenario],
    plant: str = "vlip",
    jobs: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    settings: HromSettings | Sequence[HromSettings] | None = None,
    scheduler: str | None = None,
) -> list[dict]:
    """Summaries of ``scenarios`` on ``plant`` (in their order), on a local cluster of up to
    ``jobs`` processes (default: one per core; ``jobs=1`` runs them here, one after the other)
    or on the cluster of the Dask ``scheduler`` at that address. ``progress(done, total)``
    after each run; ``settings``: the HROM controller's (default ``HromSettings()``), for every
    run or one per scenario (``HromSettings.controller``: which controller runs it)."""
    if plant not in PLANTS:
        raise ValueError(f"plant: expected one of {tuple(PLANTS)}, got {plant!r}")
    scenarios = list(scenarios)
    for s in scenarios:
        if not isinstance(s, Scenario):
            raise ValueError(f"scenarios: expected wair.Scenario items, got {type(s).__name__}")
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise ValueError(f"jobs: expected an integer >= 1 or None, got {jobs!r}")
    if jobs is not None and scheduler is not None:
        raise ValueError("jobs: a cluster at a scheduler's address has its own workers; give one of the two")
    per_run = _settings(plant, settings, len(scenarios))
    workers = None if scheduler is not None else min(jobs or os.cpu_count() or 1, max(len(scenarios), 1))
    results: list[dict | None] = [None] * len(scenarios)
    with Engine(workers, scheduler) as engine:
        runs = [(plant, s, run_settings) for s, run_settings in zip(scenarios, per_run, strict=True)]
        for done, (i, summary) in enumerate(engine.results(run_one, runs), 1):
            results[i] = summary
            if progress is not None:
                progress(done, len(scenarios))
    return results  # type: ignore[return-value]
