"""What made a run, recorded in its ``summary.json`` under ``"provenance"``: wair's version, the
git commit of the checkout it ran from, the platform, and the inputs in full (the scenario, the
robot's parameters, the controller's settings, the seed of any randomness), so that
``wair.load`` can rebuild them and a rerun reproduces the run. A reference profile is recorded
as its values (``Scenario.reference_knots`` or ``reference_table``: a CSV's rows, not its path)."""

from __future__ import annotations

import dataclasses
import math
import platform
import subprocess
import sys
from functools import cache
from importlib import metadata
from pathlib import Path

import numpy as np

#: Version of the schema of the block: a reader refuses blocks of a version it does not know.
SCHEMA = 1


def version() -> str:
    """wair's version, as installed (``importlib.metadata``; ``wair.__version__``)."""
    try:
        return metadata.version("wair")
    except metadata.PackageNotFoundError:  # a source tree that was never installed
        return "unknown"


@cache
def git_commit() -> str | None:
    """The commit of the git checkout the package is imported from, with "-dirty" if its tracked
    files differ from it; None when it is not imported from a checkout (an installed wheel)."""
    here = Path(__file__).resolve().parent
    if not any((p / ".git").exists() for p in here.parents):
        return None
    try:
        out = subprocess.run(
            ["git", "-C", str(here), "describe", "--always", "--dirty", "--abbrev=40"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def machine() -> dict:
    """The platform and the versions of what computed the numbers."""
    versions = {}
    for name in ("numpy", "scipy", "proxsuite", "daqp", "mujoco"):
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {
        "platform": platform.platform(),
        "machine": platform.machine(),
        "python": sys.version.split()[0],
        "packages": versions,
    }


def provenance(run, seed: int | None = None) -> dict:
    """The block of ``run`` (a ``wair.sim`` run: ``scenario``, and ``settings`` for the HROM and
    MuJoCo plants): JSON-ready; ``seed`` the seed of any randomness (None: the run has none)."""
    scenario = run.scenario
    settings = getattr(run, "settings", None)
    return {
        "schema": SCHEMA,
        "wair_version": version(),
        "git_commit": git_commit(),
        **machine(),
        "scenario_type": f"{type(scenario).__module__}.{type(scenario).__qualname__}",
        "scenario": json_ready(dataclasses.asdict(scenario)),
        "params": scenario.husky_params().to_dict(),
        "settings": None if settings is None else json_ready(dataclasses.asdict(settings)),
        "seed": seed,
    }


def json_ready(value):
    """``value`` with tuples as lists, NumPy values as Python ones and non-finite floats as the
    strings "inf", "-inf", "nan" (JSON has no such numbers; ``wair.load`` reads them back)."""
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(v) for v in value]
    if isinstance(value, np.ndarray | np.generic):
        return json_ready(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)
    return value
