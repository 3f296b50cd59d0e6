"""The plants a scenario runs on, by name: the one table that ``--plant NAME`` reads.

Each entry maps a name to a ``Plant``: the function that runs a ``Scenario`` on that plant,
``run(scenario, progress=None, controller=...)`` with a ``progress(done, total)`` callback and a
controller of the plant's ``controllers`` (the first is the default), returning the finished run
(``.scenario``, ``.log``, ``.summary``; the summary's ``"plant"`` is the name and its
``"controller"`` the controller). Adding a plant is one entry here (README, "How to add a
plant"); ``wair.report.outputs.WRITERS`` holds what each plant's run writes.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

from ..control.hrom import CONTROLLERS, HromSettings
from .hrom import run_hrom
from .scenario import Scenario
from .vlip import simulate


class Plant(NamedTuple):
    """A plant's run function and the controllers it takes (the first is the default)."""

    run: Callable
    controllers: tuple[str, ...]


def _vlip(scenario: Scenario, progress: Callable[[int, int], None] | None = None, controller: str = "vlip"):
    if controller != "vlip":
        raise ValueError(f"controller: the VLIP plant runs the 'vlip' controller only, got {controller!r}")
    return simulate(scenario, progress=progress)


def controller_settings(scenario: Scenario, controller: str) -> HromSettings:
    """The HROM controller's settings of a run by name: its HROM MPC solves with the scenario's QP
    solver, as its VLIP MPC does (``Scenario.mpc``)."""
    return HromSettings(controller=controller, mpc={"qp_solver": scenario.qp_solver})


def _hrom(scenario: Scenario, progress: Callable[[int, int], None] | None = None, controller: str = "vlip"):
    return run_hrom(scenario, controller_settings(scenario, controller), progress=progress)


def _mujoco(scenario: Scenario, progress: Callable[[int, int], None] | None = None, controller: str = "vlip"):
    from .mujoco_loop import run_mujoco  # MuJoCo is loaded only when a run asks for it

    return run_mujoco(scenario, controller_settings(scenario, controller), progress=progress)


#: name -> Plant(run, controllers) of every plant.
PLANTS: dict[str, Plant] = {
    "vlip": Plant(_vlip, ("vlip",)),
    "hrom": Plant(_hrom, CONTROLLERS),
    "mujoco": Plant(_mujoco, CONTROLLERS),
}
