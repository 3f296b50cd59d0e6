"""The functions that ``codegen`` emits: names, argument layouts, units, and their equations.

Every emitter emits each function with the same name and the same flat C signature,
``void <prefix>_<name>(const double *in_1, ..., double *out_1, ...)``, arguments in the order
listed here. Matrices are flattened row-major.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import sympy as sp

from .fans import FanEquations
from .hrom import HromEquations
from .linearisation import HromLinearisation
from .parameters import Params
from .vlip import VlipEquations


@dataclass(frozen=True)
class Argument:
    """A flat input array: its symbols in memory order, and a line of documentation."""

    name: str
    symbols: tuple[sp.Symbol, ...]
    doc: str

    @property
    def size(self) -> int:
        return len(self.symbols)


@dataclass(frozen=True)
class Output:
    """A flat output array of the given shape, row-major, and a line of documentation."""

    name: str
    shape: tuple[int, ...]
    exprs: tuple[sp.Expr, ...]
    doc: str

    @property
    def size(self) -> int:
        return len(self.exprs)


@dataclass(frozen=True)
class Function:
    """One generated function."""

    name: str
    doc: str
    inputs: tuple[Argument, ...]
    outputs: tuple[Output, ...]


def _arg(name: str, symbols: sp.Matrix | list, doc: str) -> Argument:
    return Argument(name, tuple(symbols), doc)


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


@cache
def all_functions() -> tuple[Function, ...]:
    """Every function of the HROM and the VLIP, in the order they are emitted."""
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
    return (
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
