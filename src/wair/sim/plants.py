"""The plants a scenario runs on, by name: the one table that ``--plant NAME`` reads.

Each entry maps a name to the function that runs a ``Scenario`` on that plant with a
``progress(done, total)`` callback and returns the finished run (``.scenario``, ``.log``,
``.summary``; the summary's ``"plant"`` is the name). Adding a plant is one entry here (README,
"How to add a plant"); ``wair.report.outputs.WRITERS`` holds what each plant's run writes.
"""

from __future__ import annotations

from collections.abc import Callable

from .hrom import run_hrom
from .scenario import Scenario
from .vlip import simulate


def _vlip(scenario: Scenario, progress: Callable[[int, int], None] | None = None):
    return simulate(scenario, progress=progress)


def _hrom(scenario: Scenario, progress: Callable[[int, int], None] | None = None):
    return run_hrom(scenario, progress=progress)


#: name -> run(scenario, progress) of every plant.
PLANTS: dict[str, Callable] = {"vlip": _vlip, "hrom": _hrom}
