"""The VLIP MPC closing the loop on the generated 3D HROM: does the VLIP's thrust transfer?

The paper designs forces on the VLIP (eqs. 10-18) and claims they "can be seamlessly
transferred to the full dynamics". Here the full dynamics are the plant: the HROM rigid body
of eq. 7 through the generated C (``HromPlant``: mass matrix, Coriolis, gravity, foot
Jacobians, thruster map), driven by the VLIP MPC's forces and thrust on the paper's scenario
(``wair.sim.scenario.Scenario``), with every limit the VLIP does not see checked and reported.

Frames and units: SI, radians (degrees only in the summary's ``*_deg`` fields). World W (z up,
gravity -z), slope S = W rotated by the slope angle about the world y axis (x up the slope,
z its normal, the VLIP's y), body B. See ``wair.geometry``.

The pieces: the plant (``wair.sim.plant.HromPlant``), the gait (``wair.sim.gait.DiagonalGait``:
diagonal pairs on fixed footholds, stepping with the scenario's COP rule), and the controller
(``wair.control.hrom.HromController``): every MPC step,

1. the VLIP MPC (``Scenario.mpc``) on the HROM's COM along the slope gives (lambda_x,
   lambda_y) and the COP;
2. the force-distribution QP splits the ground force between the two stance feet with their
   COP at the planned one, each inside its friction pyramid, exact when feasible;
3. the thrusters' wrench: eq. 10's force (with the realised foot forces) plus a PD that holds
   the COM at the VLIP's height and on its plane; the moment cancelling the feet's moment about
   the COM plus an attitude PD to a posture target;
4. the allocation to the four fans (``ThrustAllocator``): body-fixed fans, each thrust within
   ``thruster_deflection`` of its axis and at most ``thruster_max_thrust``, held in the fan's
   own frame over the MPC period (it turns with the body); free-direction fans (deflection pi,
   the model before fans had axes) as world forces of at most ``thruster_max_thrust``, held in
   the world (``HromPlant``).

The feet do not slip and do not react: their forces are the controller's (as in the paper's
HROM, where "the no-slippage condition is ensured" by the controller). Slipping is therefore
detected (each foot's force against its exact cone) rather than simulated; and a body that the
thrust cannot hold is not caught by the ground either: it sinks or falls while the massless
legs follow kinematically, which shows as height and leg-length violations.

Checks, every MPC step (``wair.sim.summary.HROM_CHECKS``): "mpc", "friction" (a foot outside
its exact cone by more than 1e-6 N, or the distribution unable to realise the MPC's force and
COP), "thrust" (the desired wrench beyond the fans), "fan_cone" (a fan's thrust more than
``FAN_ANGLE_TOL`` outside its cone or beyond its limit: never, by construction of the
allocation; checked), "leg_length" and "hip_angle" (any of
the four legs, stance on its foothold, swing on its path), "attitude" (the attitude error to
the posture target above ``HromSettings.attitude_bound``), "tracking" (the COM beyond
``Scenario.tracking_bound`` from the reference along the slope, or ``offset_bound`` off the
VLIP's height or plane) and "divergence": a body that is lost (attitude error above
``divergence_attitude``, COM ``divergence_offset`` off the plane, the COM state outside
``Scenario.diverged``'s region, a non-finite state) stops the run. The verdict is reported, not
raised (``wair.sim.summary``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..control.hrom import HromSettings
from .hrom_loop import HromLoop, drive
from .hrom_mpc import MpcLoop
from .scenario import Scenario
from .schema import LoopResult
from .summary import hrom_summary
from .vlip import Run, simulate


def closed_loop(
    scenario: Scenario,
    settings: HromSettings | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> LoopResult:
    """The paper's scenario (``Scenario``) on the HROM.

    The same MPC, reference and COP rule as the VLIP run (``wair.simulate``): the MPC sees the
    HROM's COM along the slope and the reference at the next ``horizon`` samples; each COP step
    is a gait step (``DiagonalGait``). Under the MPC, ``HromController`` turns its force into
    foot forces and thruster forces, held over the ``scenario.substeps`` RK4 steps of
    ``HromPlant`` of one MPC period. The COM starts on the reference (``x0``, ``xdot0``) at
    height y0 over the slope, the body at rest in its posture target. ``progress(done,
    total)`` is called about a hundred times, in MPC steps.
    """
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario: expected a wair.Scenario, got {type(scenario).__name__}")
    settings = HromSettings() if settings is None else settings
    loop = (MpcLoop if settings.controller == "hrom-mpc" else HromLoop)(scenario, settings)
    return drive(loop, progress)


@dataclass
class HromRun:
    """A finished HROM run: the scenario, the settings, the log (column -> array), the summary
    (JSON-ready), the loop's result and the VLIP run of the same scenario (``wair.simulate``)."""

    scenario: Scenario
    settings: HromSettings
    log: dict[str, np.ndarray]
    summary: dict
    loop: LoopResult
    vlip: Run | None = None


def run_hrom(
    scenario: Scenario | None = None,
    settings: HromSettings | None = None,
    progress: Callable[[int, int], None] | None = None,
    compare_vlip: bool = True,
) -> HromRun:
    """Run ``scenario`` (default the paper's) on the HROM; an ``HromRun``.

    Raises ValueError on invalid inputs before doing anything; never on a run that fails
    physically: the summary's verdict says what failed first (``wair.sim.summary``). With
    ``compare_vlip`` the VLIP run of the same scenario is made too, for the comparison (unpushed:
    the VLIP has no body to push).
    """
    scenario = Scenario() if scenario is None else scenario
    settings = HromSettings() if settings is None else settings
    loop = closed_loop(scenario, settings, progress)
    vlip_run = simulate(scenario.replace(push_force=(0.0, 0.0, 0.0))) if compare_vlip else None
    params = scenario.husky_params()
    summary = hrom_summary(scenario, settings, loop, params, vlip_run.log if vlip_run else None)
    return HromRun(scenario, settings, loop.log, summary, loop, vlip_run)
