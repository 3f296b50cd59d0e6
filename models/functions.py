"""The functions that ``codegen`` emits: names, argument layouts, units, and their equations.

Every emitter emits each function with the same name and the same flat C signature,
``void <prefix>_<name>(const double *in_1, ..., double *out_1, ...)``, arguments in the order
listed here. Matrices are flattened row-major. The plants' integrators (``Rk4Step``) have the
same flat arguments and return an int status: C loops around the emitter's own derivative.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import sympy as sp

from .fans import FanEquations
from .hrom import HromEquations
from .linearisation import HromLinearisation
from .parameters import Params
from .vlip import VlipEquations

#: What an input holds, in the order of the C enumeration of the registry: finite numbers; a time
#: step, > 0 (s); a number of steps, a whole number from 1 to ``MAX_SUBSTEPS``.
KINDS = ("real", "step", "count")
#: Most RK4 steps one call of an ``Rk4Step`` takes (a whole second at 1 MHz).
MAX_SUBSTEPS = 1_000_000


@dataclass(frozen=True)
class Argument:
    """A flat input array: its symbols in memory order, a line of documentation, and its kind
    (``KINDS``), which the runtime checks before calling the C."""

    name: str
    symbols: tuple[sp.Symbol, ...]
    doc: str
    kind: str = "real"

    def __post_init__(self) -> None:
        assert self.kind in KINDS, self.kind

    @property
    def size(self) -> int:
        return len(self.symbols)


@dataclass(frozen=True)
class Output:
    """A flat output array of the given shape, row-major, and a line of documentation; ``exprs``
    are its entries, except for an ``Rk4Step``'s state, computed by a loop (``exprs`` empty)."""

    name: str
    shape: tuple[int, ...]
    exprs: tuple[sp.Expr, ...]
    doc: str

    @property
    def size(self) -> int:
        return math.prod(self.shape)


#: The functions whose batches are also emitted vectorised across states (``codegen.program``):
#: those evaluated over many states at once (the dynamics terms, the kinematics, the VLIP). The
#: batches of the others loop over the one-state function: vectorising them all would add ~30 s
#: of compilation to every build for batches that nothing makes.
VECTORISED = frozenset(
    {
        "mass_matrix", "coriolis", "gravity", "bias", "mass_matrix_and_bias", "foot_positions",
        "thruster_positions", "leg_states_from_footholds", "vlip_com_accel", "vlip_state_derivative",
        "vlip_thrust", "vlip_linearise",
    }
)  # fmt: skip


@dataclass(frozen=True)
class Function:
    """One generated function."""

    name: str
    doc: str
    inputs: tuple[Argument, ...]
    outputs: tuple[Output, ...]

    @property
    def vectorised(self) -> bool:
        """Whether its batch is also emitted vectorised across states (``VECTORISED``)."""
        return self.name in VECTORISED


@dataclass(frozen=True)
class Rk4Step:
    """A plant over one control period: ``n_steps`` classical RK4 steps of ``dt`` (s) of the ODE
    that the generated ``derivative`` gives, every other input held; C looping around the
    emitter's own ``derivative`` (so that the two emitters stay checked against each other).

    The state x (n) enters the derivative through its first arguments, named in ``state``
    (consecutive slices of x). First order: the derivative returns xdot (n). Second order, x =
    [q, v] in halves: it returns vdot, and qdot = v. With ``push`` (the offset of pddot_B in
    xdot), an input ``force`` (3, N, world, at the COM) adds force / ``mass`` to pddot_B at every
    stage (p_B is the COM and M's position block m I). The arithmetic is that of
    ``wair.sim.scenario.rk4_step`` (on [q, v]) and ``rk4_first_order``, operation for operation.

    Inputs: x, the derivative's held arguments but p (in its order), [force], dt, n_steps, p;
    output x_next (n). The C returns 0; or k >= 1 when a stage state, a stage derivative or the
    state after RK4 step k is not finite (x_next then holds no result); or -1 for a ``dt`` or
    ``n_steps`` out of range (``Argument.kind``).
    """

    name: str
    doc: str
    derivative: Function
    state: tuple[str, ...]
    state_doc: str
    second_order: bool
    push: int | None = None
    mass: sp.Symbol | None = None

    def __post_init__(self) -> None:
        names = [a.name for a in self.derivative.inputs]
        assert names[: len(self.state)] == list(self.state) and names[-1] == "p"
        (rate,) = self.derivative.outputs
        assert rate.size == (self.size // 2 if self.second_order else self.size)
        assert (self.push is None) == (self.mass is None)

    @property
    def size(self) -> int:
        """n, the number of states."""
        return sum(a.size for a in self.derivative.inputs[: len(self.state)])

    @property
    def held(self) -> tuple[Argument, ...]:
        """The derivative's arguments that are neither the state nor p, held over the call."""
        return self.derivative.inputs[len(self.state) : -1]

    @property
    def inputs(self) -> tuple[Argument, ...]:
        d = self.derivative.inputs
        x = Argument("x", tuple(s for a in d[: len(self.state)] for s in a.symbols), self.state_doc)
        force = (
            ()
            if self.push is None
            else (_arg("force", sp.symbols("F0:3"), "held force at the COM (N, world): a push"),)
        )
        dt = _arg("dt", [sp.Symbol("dt")], "RK4 step (s), > 0", "step")
        n_steps = _arg("n_steps", [sp.Symbol("n_steps")], f"RK4 steps, 1 to {MAX_SUBSTEPS}", "count")
        return (x, *self.held, *force, dt, n_steps, d[-1])

    @property
    def outputs(self) -> tuple[Output, ...]:
        return (Output("x_next", (self.size,), (), "the state after n_steps steps of dt, same layout"),)


def _arg(name: str, symbols: sp.Matrix | list, doc: str, kind: str = "real") -> Argument:
    return Argument(name, tuple(symbols), doc, kind)


def _out(name: str, value: sp.Matrix | sp.Expr, doc: str, shape: tuple[int, ...] | None = None) -> Output:
    if isinstance(value, sp.MatrixBase):
        exprs = tuple(value[i, j] for i in range(value.rows) for j in range(value.cols))
        shape = shape if shape is not None else (value.rows,) if value.cols == 1 else value.shape
    else:
        exprs, shape = (sp.sympify(value),), ()
    return Output(name, tuple(shape), exprs, doc)


def _fan_functions(h: HromEquations, q: Argument, p: Argument) -> tuple[Function, ...]:
    """The fans (``models.fans``) and the HROM on footholds with fan thrusts (``models.linearisation``)."""
    fans = FanEquations(h)
    lin = HromLinearisation(h, fans)
    t = _arg(
        "t_fan",
        fans.thrust,
        "fan thrusts t_i (N), each in its fan's frame (z along its axis), FR, HR, FL, HL",
    )
    feet = _arg("feet", h.feet, "foothold positions (m, world), FR, HR, FL, HL")
    x = _arg("x", lin.state, "[q (6), v (6)]: p_B (m, world), roll, pitch, yaw (rad), their rates")
    u = _arg("u", lin.input, "[lambda (12, N, world, FR, HR, FL, HL), t_fan (12, N, fan frames)]")
    wrench, u_e = fans.wrench, fans.generalized_force
    a, b, c = lin.linearisation
    return (
        Function(
            "fan_rotations",
            "Fan frames R_B R_a,i, fan to world (thruster_axes unit, as HuskyParams stores them).",
            (q, p),
            (
                _out(
                    "R_f",
                    fans.rotations,
                    "4x3x3, leg-major: columns of R_f[i] = fan i's x, y, axis (world)",
                    (4, 3, 3),
                ),
            ),
        ),
        Function(
            "fan_wrench",
            "Force and moment about the COM of the fan thrusts acting at the thrusters of eq. 4.",
            (q, t, p),
            (_out("w", wrench, "6, [force (N), moment about the COM (N m)], world"),),
        ),
        Function(
            "fan_wrench_jacobians",
            "Jacobians of fan_wrench with respect to q and t_fan.",
            (q, t, p),
            (
                _out("dw_dq", wrench.jacobian(h.q), "6x6, d w / d q (N and N m per m and rad)"),
                _out("dw_dt", wrench.jacobian(fans.thrust), "6x12, d w / d t_fan (N and N m per N)"),
            ),
        ),
        Function(
            "fan_generalized_force",
            "Generalised force u_e of eq. 7 of the fan thrusts.",
            (q, t, p),
            (_out("u_e", u_e, "6, N and N m"),),
        ),
        Function(
            "fan_generalized_force_jacobians",
            "Jacobians of fan_generalized_force with respect to q and t_fan.",
            (q, t, p),
            (
                _out("du_dq", u_e.jacobian(h.q), "6x6, d u_e / d q"),
                _out("du_dt", u_e.jacobian(fans.thrust), "6x12, d u_e / d t_fan"),
            ),
        ),
        Function(
            "foothold_state_derivative",
            "xdot = [v, vdot] on footholds, foot forces and fan thrusts, eq. 8.",
            (x, u, feet, p),
            (_out("xdot", lin.state_derivative, "12, [v, vdot]"),),
        ),
        Function(
            "foothold_linearise",
            "Linearisation xdot ~ A x + B u + c of foothold_state_derivative, exact at the point.",
            (x, u, feet, p),
            (
                _out("A", a, "12x12, d xdot / d x"),
                _out("B", b, "12x24, d xdot / d u"),
                _out("c", c, "12, xdot - A x - B u"),
            ),
        ),
    )


def _plant_steps(functions: tuple[Function, ...], P: Params) -> tuple[Rk4Step, ...]:
    """The plants over a control period, each around the derivative its Python loop called."""
    by_name = {f.name: f for f in functions}
    state = "[q (6), v (6)]: p_B (m, world), roll, pitch, yaw (rad), their rates"
    return (
        Rk4Step(
            "vlip_com_accel_rk4",
            "The VLIP plant: RK4 of eq. 12 (vlip_com_accel) with u and x_cop held.",
            by_name["vlip_com_accel"],
            ("x",),
            "[x_com (m), xdot_com (m/s)], slope frame",
            second_order=True,
        ),
        Rk4Step(
            "foothold_state_derivative_rk4",
            "The HROM plant with body-fixed fans: RK4 of foothold_state_derivative, u held, a push.",
            by_name["foothold_state_derivative"],
            ("x",),
            state,
            second_order=False,
            push=6,
            mass=P.mass,
        ),
        Rk4Step(
            "foothold_dynamics_rk4",
            "The HROM plant with world thruster forces: RK4 of foothold_dynamics, inputs held, a push.",
            by_name["foothold_dynamics"],
            ("q", "v"),
            state,
            second_order=True,
            push=6,
            mass=P.mass,
        ),
    )


@cache
def all_functions() -> tuple[Function | Rk4Step, ...]:
    """Every function of the HROM and the VLIP, then the plants' integrators, in the order they
    are emitted."""
    P = Params()
    h, v = HromEquations(P), VlipEquations(P)
    p = _arg("p", P.vector, "parameters, layout below")
    q = _arg("q", h.q, "[p_B (m, world), roll, pitch, yaw (rad)]")
    vel = _arg("v", h.v, "qdot: [pdot_B (m/s, world), Euler angle rates (rad/s)]")
    q_d = _arg(
        "q_d", h.q_d, "[q (6), q_L (12)], q_L = [phi_i, gamma_i (rad), l_i (m)] per leg FR, HR, FL, HL"
    )
    f_t = _arg("f_t", h.f_thrust, "thruster forces (N, world), FR, HR, FL, HL")
    feet = _arg("feet", h.feet, "foothold positions (m, world), FR, HR, FL, HL")
    jac = sp.Matrix.vstack(*h.foot_jacobians)
    a, b, c = v.linearisation
    xs = _arg("x", v.x, "[x_com (m), xdot_com (m/s)], slope frame")
    us = _arg("u", v.u, "[lambda_x, lambda_y] ground reaction force (N), slope frame, signs of eq. 10")
    cop = _arg("x_cop", [v.x_cop], "centre of pressure along the slope (m)")
    functions = (
        Function(
            "mass_matrix",
            "HROM mass matrix M(q), eqs. 7-8.",
            (q, p),
            (_out("M", h.mass_matrix, "6x6, kg (position block) and kg m^2 (angle block)"),),
        ),
        Function(
            "coriolis",
            "HROM Coriolis and centrifugal vector C(q, v) v, eq. 7.",
            (q, vel, p),
            (_out("c", h.coriolis, "6, N and N m"),),
        ),
        Function(
            "gravity", "HROM gravity vector dV/dq, eq. 7.", (q, p), (_out("g", h.gravity, "6, N and N m"),)
        ),
        Function(
            "bias",
            "HROM bias h(q, v) = Coriolis + gravity, eq. 8.",
            (q, vel, p),
            (_out("h", h.bias, "6, N and N m"),),
        ),
        Function(
            "mass_matrix_and_bias",
            "M(q) and h(q, v) in one call, eqs. 7-8.",
            (q, vel, p),
            (_out("M", h.mass_matrix, "6x6"), _out("h", h.bias, "6")),
        ),
        Function(
            "foot_positions",
            "Foot positions p_f,i, eq. 3.",
            (q_d, p),
            (_out("p_f", h.foot_positions, "4x3, m, world; rows FR, HR, FL, HL"),),
        ),
        Function(
            "foot_jacobians",
            "Foot Jacobians J_i = d p_f,i / d q_d, eq. 8.",
            (q_d, p),
            (_out("J", jac, "4x3x18, m/m and m/rad; leg-major", (4, 3, 18)),),
        ),
        Function(
            "thruster_positions",
            "Thruster positions p_t,i, eq. 4.",
            (q, p),
            (_out("p_t", h.thruster_positions, "4x3, m, world; rows FR, HR, FL, HL"),),
        ),
        Function(
            "thruster_map",
            "Map from thruster forces to the generalised force u_e.",
            (q, p),
            (_out("B_t", h.thruster_map, "6x12: u_e = B_t [f_FR, f_HR, f_FL, f_HL], forces N world"),),
        ),
        Function(
            "thrust_generalized_force",
            "Generalised force u_e of four thruster forces.",
            (q, f_t, p),
            (_out("u_e", h.thruster_map * h.f_thrust, "6, N and N m"),),
        ),
        Function(
            "wrench_generalized_force",
            "Generalised force of a wrench at the COM.",
            (q, _arg("w", h.wrench, "[force (N), moment about the COM (N m)], world frame"), p),
            (_out("u_e", h.wrench_map * h.wrench, "6, N and N m"),),
        ),
        Function(
            "forward_dynamics",
            "vdot = M^-1 (u_e + sum_i J_i' lambda_i - h), eq. 8.",
            (
                q,
                vel,
                _arg("u_e", h.u_e, "generalised thrust force (N, N m)"),
                _arg("q_L", h.q_leg, "leg states, 4x3 [phi, gamma (rad), l (m)], FR, HR, FL, HL"),
                _arg("lam", h.lam, "foot forces (N, world), FR, HR, FL, HL"),
                p,
            ),
            (_out("vdot", h.forward_dynamics, "6, m/s^2 and rad/s^2"),),
        ),
        Function(
            "leg_states_from_footholds",
            "Leg states q_L placing the feet at given footholds, eq. 3 inverted.",
            (q, feet, p),
            (_out("q_L", h.leg_states_from_footholds, "12, [phi, gamma (rad), l (m)], FR, HR, FL, HL"),),
        ),
        Function(
            "foothold_dynamics",
            "vdot on footholds: eq. 8 with q_L from the footholds and u_e = B_t f_t.",
            (q, vel, f_t, feet, _arg("lam", h.lam, "foot forces (N, world), FR, HR, FL, HL"), p),
            (_out("vdot", h.foothold_dynamics, "6, m/s^2 and rad/s^2"),),
        ),
        Function(
            "state_derivative",
            "xdot = f(x, u, lambda), eq. 9.",
            (
                _arg("x", h.state, "[q (6), q_L (12), v (6), qdot_L (12)]"),
                _arg("u", h.u_e.col_join(h.u_leg), "[u_e (6, N and N m), u_L (12, leg joint accelerations)]"),
                _arg("lam", h.lam, "foot forces (N, world), FR, HR, FL, HL"),
                p,
            ),
            (_out("xdot", h.state_derivative, "36"),),
        ),
        *_fan_functions(h, q, p),
        Function(
            "vlip_com_accel",
            "Nonlinear VLIP COM acceleration, eq. 12.",
            (xs, us, cop, p),
            (_out("xddot", v.com_accel, "m/s^2 along the slope"),),
        ),
        Function(
            "vlip_state_derivative",
            "Nonlinear VLIP xdot = [xdot_com, xddot_com], eq. 12.",
            (xs, us, cop, p),
            (_out("xdot", v.state_derivative, "2, m/s and m/s^2"),),
        ),
        Function(
            "vlip_thrust",
            "Thruster forces completing the VLIP motion, eq. 10 with yddot = 0.",
            (xs, us, cop, _arg("slope", [v.slope], "slope angle alpha (rad)"), p),
            (_out("F", v.thrust, "2, [F_x, F_y] (N), slope frame"),),
        ),
        Function(
            "vlip_linearise",
            "VLIP linearisation xdot ~ A x + B u + c, eq. 13 derived.",
            (
                _arg("x0", v.x, "linearisation state [x_com (m), xdot_com (m/s)]"),
                _arg("u0", v.u, "linearisation input [lambda_x, lambda_y] (N)"),
                cop,
                p,
            ),
            (_out("A", a, "2x2"), _out("B", b, "2x2"), _out("c", c, "2")),
        ),
    )
    return functions + _plant_steps(functions, P)
