"""First-principles NumPy reference of the Husky reduced-order model (paper eqs. 3-9), with fans.

This is the numeric model the derived one (``wair.Hrom``, generated C) is benchmarked and
tested against. It shares no code with ``models/`` or the generated C: no SymPy, no CasADi,
only NumPy and the parameters of ``wair.HuskyParams``. The two meet only in the tests.

Conventions (the same as ``wair.Hrom``):

- ``q = [p_B (m, world), roll, pitch, yaw (rad)]``, ``R_B = Rz(yaw) Ry(pitch) Rx(roll)``
  maps body to world; ``v = qdot`` (Euler angle rates, not the body angular velocity).
- Body angular velocity, body frame: ``omega = E(Phi) Phidot`` with
  ``E = [[1, 0, -sp], [0, cr, sr cp], [0, -sr, cr cp]]`` (eq. 6).
- Legs FR, HR, FL, HL (0-3); ``q_L,i = [phi_i, gamma_i (rad), l_i (m)]``,
  ``q_d = [q (6), q_L (12)]``. Forces are in the world frame.

How each quantity is obtained:

- ``M = blockdiag(m I_3, E' I_B E)``: the kinetic energy 1/2 m |pdot|^2 + 1/2 omega' I_B omega
  written in v (eq. 5).
- ``h`` from Newton-Euler: the translational part is ``m g e_z`` (gravity along -z world);
  the body-frame Euler equation ``I_B omegadot + omega x I_B omega = tau_B`` with
  ``omegadot = E Phiddot + Edot Phidot``, projected by ``E'`` (power: ``tau_B . omega =
  (E' tau_B) . Phidot``), gives ``E' I_B E Phiddot + E' (I_B Edot Phidot + omega x I_B omega)``.
  The second term is the angular part of h; there is no gravity moment (origin at the COM).
- Fans: frames R_a,i by Rodrigues' formula (``numeric_rotations.fan_frames``), the fan wrench
  as Newton-Euler sums of R_B R_a,i t_i at the thrusters, its generalised force through the wrench
  map; the body on footholds (``foothold_state_derivative``) with every force as a COM wrench.
- Foot and thruster Jacobians: central finite differences of the position functions (eqs.
  3-4), step ``fd_step`` (default 1e-5, absolute, in m for positions and rad for angles). The
  error per entry is about ``fd_step**2 / 6 * |d^3 p| + eps * |p| / fd_step``, i.e. ~1e-11
  truncation (third derivatives are below ~1 m for the Husky geometry) plus ~2e-11 * |p| (m)
  rounding: about 1e-10 for positions of order 1 m.
- The fans' Jacobians and ``linearise`` (c = f - A x - B u): central differences of the same step
  of the functions above, ~1e-9 relative; ``discretise`` is ``wair.dynamics.vlip.discretise_affine``
  of that (the one block exponential, not a model). Everything else is exact to rounding.

Every method takes one state, shape ``(n,)``, or a batch, shape ``(N, n)``, evaluated by
vectorised NumPy. In a call with several arguments a single state broadcasts against a batch;
batched arguments must have the same N. Bad input raises ``ValueError`` naming the method and
the argument, as ``wair.Hrom`` does: arrays that are not real numbers (booleans, complex, extended
precision, masked arrays), NaN or inf, states outside the domain of ``wair.dynamics.domain``
(pitch at +-pi/2 where M is inverted, a foot at its hip), and results that are not finite.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..params import LEGS, HuskyParams
from .domain import check_legs, check_pitch
from .numeric_out import written
from .numeric_rotations import (
    body_rotation,
    euler_rate_matrix,
    euler_rate_matrix_dot,
    fan_frames,
    rot_x,
    rot_y,
)
from .vlip import discretise_affine

#: Default central-difference step of the Jacobians (m and rad), see the module docstring.
FD_STEP = 1e-5


# ----------------------------------------------------------------------------- input checks


def _leg_index(leg: int | str) -> int:
    """0-3 or one of "FR", "HR", "FL", "HL"."""
    if isinstance(leg, str) and leg in LEGS:
        return LEGS.index(leg)
    if isinstance(leg, int | np.integer) and not isinstance(leg, bool | np.bool_) and 0 <= leg < 4:
        return int(leg)
    raise ValueError(f"leg: expected an index 0-3 or one of {LEGS}, got {leg!r}")


@dataclass(frozen=True)
class _Call:
    """One call of a public method: its name for messages, and whether it was batched."""

    method: str
    batched: bool

    def state(self, a: np.ndarray) -> np.ndarray:
        """An (N, n) argument as the caller shaped it: (n,) for one state."""
        return a if self.batched else a[0]

    def __call__(self, value: np.ndarray) -> np.ndarray:
        """The result as the caller shaped it; a result that is not finite is refused."""
        finite = np.isfinite(value).reshape(value.shape[0], int(np.prod(value.shape[1:]))).all(axis=1)
        if not finite.all():
            where = f" (state {int(np.flatnonzero(~finite)[0])} of the batch)" if self.batched else ""
            raise ValueError(
                f"{self.method}: the result is not finite (NaN or inf) although every input is finite"
                f"{where}: the inputs lie outside the model's domain or the result overflows float64"
            )
        return self.state(value)


def _states(method: str, **args: tuple[object, int]) -> tuple[list[np.ndarray], _Call]:
    """Check and stack the arguments ``name=(value, n)`` of ``method``.

    Returns the arguments as float arrays of shape (N, n), singles broadcast to the batch
    size (N = 1 if nothing is batched), and the ``_Call`` that shapes and checks the result.
    """
    arrays, batch, batch_name = [], None, None
    for name, (value, n) in args.items():
        expected = f"shape ({n},) or (N, {n})"
        if np.ma.isMaskedArray(value):
            raise ValueError(
                f"{method}: argument '{name}' is a masked array, whose masked entries have no value"
            )
        try:
            a = np.asarray(value)
        except (TypeError, ValueError) as err:  # ragged sequences
            raise ValueError(f"{method}: argument '{name}' must be real numbers, {expected}") from err
        if a.dtype.kind not in "iuf" or a.dtype.itemsize > 8:  # no bools, no rounding of longdouble
            raise ValueError(
                f"{method}: argument '{name}' must be real numbers, {expected}, got dtype {a.dtype}"
            )
        if not (a.ndim == 1 and a.shape[0] == n) and not (a.ndim == 2 and a.shape[1] == n):
            raise ValueError(f"{method}: argument '{name}' must have {expected}, got {a.shape}")
        a = np.array(a, dtype=float, order="C")  # every layout rounds as the native copy does
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{method}: argument '{name}' contains NaN or inf")
        if a.ndim == 2:
            if batch is not None and a.shape[0] != batch:
                other = f"'{batch_name}' has {batch}"
                raise ValueError(f"{method}: argument '{name}' has a batch of {a.shape[0]} states, {other}")
            batch, batch_name = a.shape[0], name
        arrays.append(a)
    size = 1 if batch is None else batch
    return [np.broadcast_to(a, (size, a.shape[-1])) for a in arrays], _Call(method, batch is not None)


def _central_difference(fun, x: np.ndarray, step: float) -> np.ndarray:
    """d fun / dx by central differences, x (N, n) -> (N, *out, n) for fun: (K, n) -> (K, *out).

    The step actually taken, (x + step) - (x - step), is used as the divisor, so that the
    rounding of x + step does not bias the result.
    """
    n_states, n = x.shape
    eye = np.eye(n)
    plus = (x[:, None, :] + step * eye).reshape(-1, n)
    minus = (x[:, None, :] - step * eye).reshape(-1, n)
    width = (plus - minus).reshape(n_states, n, n)[:, np.arange(n), np.arange(n)]  # (N, n)
    f_plus, f_minus = fun(plus), fun(minus)
    out_shape = f_plus.shape[1:]
    size = int(np.prod(out_shape, dtype=int))
    diff = (f_plus - f_minus).reshape(n_states, n, size) / width[:, :, None]  # (N, n, prod(out))
    return np.moveaxis(diff, 1, -1).reshape(n_states, *out_shape, n)


# ------------------------------------------------------------------------------------ model


class _Kernels:
    """The numeric HROM on checked (N, n) float arrays: the physics of ``NumericHrom``, no checks.

    ``fd_step`` (m and rad) is the central-difference step of the foot and thruster Jacobians.
    ``params`` are read once, here, as ``wair.Hrom`` does: build a new model after changing them.
    """

    def __init__(self, params: HuskyParams | None = None, fd_step: float = FD_STEP) -> None:
        if params is None:
            params = HuskyParams()
        if not isinstance(params, HuskyParams):
            raise ValueError(f"params: expected a wair.HuskyParams or None, got {type(params).__name__}")
        if not (isinstance(fd_step, int | float) and np.isfinite(fd_step) and 0 < fd_step < 1):
            raise ValueError(f"fd_step: expected a step in (0, 1) (m and rad), got {fd_step!r}")
        self.params = params
        self.fd_step = float(fd_step)
        self._m = params.mass
        self._g = params.gravity
        self._inertia = np.array(params.inertia, dtype=float)
        self._hips = np.array(params.hip_offsets, dtype=float)
        self._thrusters = np.array(params.thruster_offsets, dtype=float)
        self._fans = fan_frames(params.thruster_axes)  # (4, 3, 3), fan frame to body

    def _mass(self, q: np.ndarray) -> np.ndarray:
        e = euler_rate_matrix(q[:, 3:6])
        m = np.zeros((q.shape[0], 6, 6))
        m[:, 0:3, 0:3] = self._m * np.eye(3)
        m[:, 3:6, 3:6] = np.swapaxes(e, 1, 2) @ self._inertia @ e
        return m

    def _coriolis(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        euler, rates = q[:, 3:6], v[:, 3:6, None]
        e = euler_rate_matrix(euler)
        omega = (e @ rates)[..., 0]  # body frame, rad/s
        momentum = omega @ self._inertia.T  # I_B omega, body frame
        gyro = (
            np.cross(omega, momentum)
            + (self._inertia @ euler_rate_matrix_dot(euler, v[:, 3:6]) @ rates)[..., 0]
        )
        c = np.zeros((q.shape[0], 6))
        c[:, 3:6] = (np.swapaxes(e, 1, 2) @ gyro[..., None])[..., 0]
        return c

    def _gravity(self, q: np.ndarray) -> np.ndarray:
        g = np.zeros((q.shape[0], 6))
        g[:, 2] = self._m * self._g
        return g

    def _foot_positions(self, q_d: np.ndarray) -> np.ndarray:
        rot = body_rotation(q_d[:, 3:6])  # (N, 3, 3)
        legs = q_d[:, 6:18].reshape(-1, 4, 3)
        phi, gamma, length = legs[..., 0], legs[..., 1], legs[..., 2]
        down = np.stack([np.zeros_like(length), np.zeros_like(length), -length], axis=-1)[..., None]
        in_hip = (rot_y(phi) @ rot_x(gamma) @ down)[..., 0]  # (N, 4, 3), body frame
        body = self._hips + in_hip
        return q_d[:, None, 0:3] + body @ np.swapaxes(rot, 1, 2)

    def _thruster_positions(self, q: np.ndarray) -> np.ndarray:
        rot = body_rotation(q[:, 3:6])
        return q[:, None, 0:3] + self._thrusters @ np.swapaxes(rot, 1, 2)

    def _foot_jacobians(self, q_d: np.ndarray) -> np.ndarray:
        return _central_difference(self._foot_positions, q_d, self.fd_step)  # (N, 4, 3, 18)

    def _thruster_map(self, q: np.ndarray) -> np.ndarray:
        jac = _central_difference(self._thruster_positions, q, self.fd_step)  # (N, 4, 3, 6)
        return jac.transpose(0, 3, 1, 2).reshape(-1, 6, 12)  # B_t[j, 3 i + k] = d p_t,i[k] / d q_j

    def _wrench_map(self, q: np.ndarray) -> np.ndarray:
        """[[I, 0], [0, (R_B E)']]: omega_world = R_B E Phidot, so tau enters as (R_B E)' tau."""
        euler = q[:, 3:6]
        out = np.zeros((q.shape[0], 6, 6))
        out[:, 0:3, 0:3] = np.eye(3)
        out[:, 3:6, 3:6] = np.swapaxes(body_rotation(euler) @ euler_rate_matrix(euler), 1, 2)
        return out

    def _forward_dynamics(self, q, v, u_e, q_l, lam) -> np.ndarray:
        jac = self._foot_jacobians(np.concatenate([q, q_l], axis=1))[..., 0:6]  # (N, 4, 3, 6)
        legs = np.einsum("nlij,nli->nj", jac, lam.reshape(-1, 4, 3))
        rhs = u_e + legs - self._coriolis(q, v) - self._gravity(q)
        return np.linalg.solve(self._mass(q), rhs[..., None])[..., 0]

    def _leg_states(self, q: np.ndarray, feet: np.ndarray) -> np.ndarray:
        """Eq. 3 inverted: d = R_B' (p_f - p_B) - l_h = l [-c(gamma) s(phi), s(gamma), -c(gamma) c(phi)]."""
        rot = body_rotation(q[:, 3:6])
        d = (feet.reshape(-1, 4, 3) - q[:, None, 0:3]) @ rot - self._hips  # (N, 4, 3), body frame
        length = np.linalg.norm(d, axis=-1)
        legs = np.stack([np.arctan2(-d[..., 0], -d[..., 2]), np.arcsin(d[..., 1] / length), length], axis=-1)
        return legs.reshape(-1, 12)

    def _foothold_dynamics(self, q, v, f_t, feet, lam) -> np.ndarray:
        """Newton-Euler on footholds, without the leg kinematics: each foot force lambda_i at the
        world point p_f,i is the COM wrench [lambda_i, (p_f,i - p_B) x lambda_i]."""
        lam = lam.reshape(-1, 4, 3)
        arms = feet.reshape(-1, 4, 3) - q[:, None, 0:3]
        wrench = np.concatenate([lam.sum(axis=1), np.cross(arms, lam).sum(axis=1)], axis=1)
        u_e = np.einsum("nij,nj->ni", self._thruster_map(q), f_t)
        rhs = (
            u_e
            + np.einsum("nij,nj->ni", self._wrench_map(q), wrench)
            - self._coriolis(q, v)
            - self._gravity(q)
        )
        return np.linalg.solve(self._mass(q), rhs[..., None])[..., 0]

    def _fan_rotations(self, q: np.ndarray) -> np.ndarray:
        """R_B R_a,i (N, 4, 3, 3), fan frame to world."""
        return body_rotation(q[:, 3:6])[:, None] @ self._fans

    def _fan_wrench(self, q: np.ndarray, t_fan: np.ndarray) -> np.ndarray:
        """[sum_i f_i, sum_i (p_t,i - p_B) x f_i] (N, 6, world) of the fan forces f_i = R_B R_a,i t_i."""
        forces = (self._fan_rotations(q) @ t_fan.reshape(-1, 4, 3, 1))[..., 0]  # (N, 4, 3), world
        arms = self._thruster_positions(q) - q[:, None, 0:3]
        return np.concatenate([forces.sum(axis=1), np.cross(arms, forces).sum(axis=1)], axis=1)

    def _fan_force(self, q: np.ndarray, t_fan: np.ndarray) -> np.ndarray:
        return np.einsum("nij,nj->ni", self._wrench_map(q), self._fan_wrench(q, t_fan))

    def _foothold_xdot(self, x: np.ndarray, u: np.ndarray, feet: np.ndarray) -> np.ndarray:
        """[v, vdot] (N, 12), Newton-Euler with the foot forces u[:, :12] at the footholds and the fan
        thrusts u[:, 12:] (fan frames) at the fans, both as COM wrenches."""
        q, v, lam = x[:, 0:6], x[:, 6:12], u[:, 0:12].reshape(-1, 4, 3)
        arms = feet.reshape(-1, 4, 3) - q[:, None, 0:3]
        wrench = np.concatenate([lam.sum(axis=1), np.cross(arms, lam).sum(axis=1)], axis=1)
        wrench += self._fan_wrench(q, u[:, 12:24])
        rhs = np.einsum("nij,nj->ni", self._wrench_map(q), wrench) - self._coriolis(q, v) - self._gravity(q)
        return np.concatenate([v, np.linalg.solve(self._mass(q), rhs[..., None])[..., 0]], axis=1)

    def _partial(self, fun, args: list[np.ndarray], index: int) -> np.ndarray:
        """d fun(*args) / d args[index] (N, *out, n) by central differences, step ``fd_step``."""
        n = args[index].shape[1]

        def moved(z: np.ndarray) -> np.ndarray:
            shifted = [np.repeat(a, n, axis=0) for a in args]
            shifted[index] = z
            return fun(*shifted)

        return np.ascontiguousarray(_central_difference(moved, args[index], self.fd_step))

    def _linearisation(self, method: str, x, u, feet) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, c) of ``_foothold_xdot`` by central differences, c = f - A x - B u."""
        args, out = _states(method, x=(x, 12), u=(u, 24), feet=(feet, 12))
        check_pitch(out.state(args[0]), out.method, "x")
        a, b = self._partial(self._foothold_xdot, args, 0), self._partial(self._foothold_xdot, args, 1)
        c = (
            self._foothold_xdot(*args)
            - np.einsum("nij,nj->ni", a, args[0])
            - np.einsum("nij,nj->ni", b, args[1])
        )
        return out(a), out(b), out(c)


class NumericHrom(_Kernels):
    """The HROM of one robot (``params``), in NumPy from first principles.

    Same methods, signatures and checks as ``wair.Hrom``; ``fd_step`` (m and rad) is the
    central-difference step of the foot and thruster Jacobians (see the module docstring).
    """

    def mass_matrix(self, q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """M(q) = blockdiag(m I_3, E' I_B E), 6x6: kg on the position block, kg m^2 on the angles.
        ``out`` as ``wair.Hrom``'s (``numeric_out.written``), here and in the next four."""
        (q_,), shaped = _states(method := "NumericHrom.mass_matrix", q=(q, 6))
        return written(method, (shaped(self._mass(q_)),), out, (q,))

    def coriolis(self, q: np.ndarray, v: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Coriolis and centrifugal vector [0, E' (I_B Edot Phidot + omega x I_B omega)], N and N m."""
        (q_, v_), shaped = _states(method := "NumericHrom.coriolis", q=(q, 6), v=(v, 6))
        return written(method, (shaped(self._coriolis(q_, v_)),), out, (q, v))

    def gravity(self, q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Gravity vector [0, 0, m g, 0, 0, 0], N and N m."""
        (q_,), shaped = _states(method := "NumericHrom.gravity", q=(q, 6))
        return written(method, (shaped(self._gravity(q_)),), out, (q,))

    def bias(self, q: np.ndarray, v: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """h(q, v) = Coriolis + gravity (eq. 8), N and N m."""
        (q_, v_), shaped = _states(method := "NumericHrom.bias", q=(q, 6), v=(v, 6))
        return written(method, (shaped(self._coriolis(q_, v_) + self._gravity(q_)),), out, (q, v))

    def mass_matrix_and_bias(
        self, q: np.ndarray, v: np.ndarray, out: tuple[np.ndarray, np.ndarray] | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """(M(q), h(q, v)) in one call."""
        (q_, v_), shaped = _states(method := "NumericHrom.mass_matrix_and_bias", q=(q, 6), v=(v, 6))
        results = (shaped(self._mass(q_)), shaped(self._coriolis(q_, v_) + self._gravity(q_)))
        return written(method, results, out, (q, v))

    def foot_positions(self, q_d: np.ndarray) -> np.ndarray:
        """All four foot positions p_f,i (eq. 3), shape (4, 3) (batch: (N, 4, 3)), m, world."""
        (q_d,), out = _states("NumericHrom.foot_positions", q_d=(q_d, 18))
        return out(self._foot_positions(q_d))

    def foot_position(self, q_d: np.ndarray, leg: int | str) -> np.ndarray:
        """Foot position p_f,i of ``leg`` (eq. 3), shape (3,) (batch: (N, 3)), m, world."""
        i = _leg_index(leg)
        return self.foot_positions(q_d)[..., i, :]

    def foot_jacobian(self, q_d: np.ndarray, leg: int | str) -> np.ndarray:
        """J_i = d p_f,i / d q_d by central differences, shape (3, 18) (batch: (N, 3, 18))."""
        i = _leg_index(leg)
        return self.foot_jacobians(q_d)[..., i, :, :]

    def foot_jacobians(self, q_d: np.ndarray) -> np.ndarray:
        """All four J_i by central differences, shape (4, 3, 18) (batch: (N, 4, 3, 18))."""
        (q_d,), out = _states("NumericHrom.foot_jacobians", q_d=(q_d, 18))
        return out(self._foot_jacobians(q_d))

    def thruster_positions(self, q: np.ndarray) -> np.ndarray:
        """Thruster positions p_t,i = p_B + R_B l_t,i (eq. 4), shape (4, 3), m, world."""
        (q,), out = _states("NumericHrom.thruster_positions", q=(q, 6))
        return out(self._thruster_positions(q))

    def thruster_map(self, q: np.ndarray) -> np.ndarray:
        """B_t(q) = [(d p_t,i / dq)' ...] by central differences, 6x12, forces N world."""
        (q,), out = _states("NumericHrom.thruster_map", q=(q, 6))
        return out(self._thruster_map(q))

    def thrust_generalized_force(self, q: np.ndarray, f_t: np.ndarray) -> np.ndarray:
        """u_e = B_t f_t for the thruster forces ``f_t`` (12, N, world, FR, HR, FL, HL)."""
        (q, f_t), out = _states("NumericHrom.thrust_generalized_force", q=(q, 6), f_t=(f_t, 12))
        return out((self._thruster_map(q) @ f_t[..., None])[..., 0])

    def wrench_generalized_force(self, q: np.ndarray, w: np.ndarray) -> np.ndarray:
        """u_e = [F, (R_B E)' tau] for a COM wrench ``w`` = [F (N), tau (N m)], world frame."""
        (q, w), out = _states("NumericHrom.wrench_generalized_force", q=(q, 6), w=(w, 6))
        return out((self._wrench_map(q) @ w[..., None])[..., 0])

    def forward_dynamics(
        self, q: np.ndarray, v: np.ndarray, u_e: np.ndarray, q_L: np.ndarray, lam: np.ndarray
    ) -> np.ndarray:
        """vdot = M^-1 (u_e + sum_i J_i[:, :6]' lambda_i - h) (eq. 8), m/s^2 and rad/s^2.

        ``u_e`` (6, N and N m) is the generalised thrust force, ``q_L`` (12) the leg states,
        ``lam`` (12) the foot forces in N, world frame, legs FR, HR, FL, HL.
        """
        args, out = _states(
            "NumericHrom.forward_dynamics", q=(q, 6), v=(v, 6), u_e=(u_e, 6), q_L=(q_L, 12), lam=(lam, 12)
        )
        check_pitch(out.state(args[0]), out.method, "q")
        return out(self._forward_dynamics(*args))

    def leg_states_from_footholds(self, q: np.ndarray, feet: np.ndarray) -> np.ndarray:
        """q_L (12) that puts the feet at ``feet`` (12, m, world, FR, HR, FL, HL): eq. 3 inverted."""
        (q, feet), out = _states("NumericHrom.leg_states_from_footholds", q=(q, 6), feet=(feet, 12))
        legs = self._leg_states(q, feet)
        check_legs(out.state(legs), out.method)
        return out(legs)

    def foothold_dynamics(
        self, q: np.ndarray, v: np.ndarray, f_t: np.ndarray, feet: np.ndarray, lam: np.ndarray
    ) -> np.ndarray:
        """vdot of the body on footholds ``feet`` (12, m, world) with foot forces ``lam`` and
        thruster forces ``f_t`` (12 each, N, world), from Newton-Euler with the foot forces as
        COM wrenches (no leg kinematics)."""
        args, out = _states(
            "NumericHrom.foothold_dynamics", q=(q, 6), v=(v, 6), f_t=(f_t, 12), feet=(feet, 12), lam=(lam, 12)
        )
        check_pitch(out.state(args[0]), out.method, "q")
        return out(self._foothold_dynamics(*args))

    def state_derivative(self, x: np.ndarray, u: np.ndarray, lam: np.ndarray) -> np.ndarray:
        """xdot = [v, qdot_L, vdot, u_L] (eq. 9), x = [q, q_L, v, qdot_L] (36), u = [u_e, u_L] (18).

        The massless legs are kinematic: u_L (12) are their joint accelerations.
        """
        (x, u, lam), out = _states("NumericHrom.state_derivative", x=(x, 36), u=(u, 18), lam=(lam, 12))
        check_pitch(out.state(x), out.method, "x")
        q, q_l, v, qdot_l = x[:, 0:6], x[:, 6:18], x[:, 18:24], x[:, 24:36]
        vdot = self._forward_dynamics(q, v, u[:, 0:6], q_l, lam)
        return out(np.concatenate([v, qdot_l, vdot, u[:, 6:18]], axis=1))

    def fan_rotations(self, q: np.ndarray) -> np.ndarray:
        """R_B R_a,i (4, 3, 3), fan frame to world; R_a,i by Rodrigues (``numeric_rotations.fan_frames``)."""
        (q,), out = _states("NumericHrom.fan_rotations", q=(q, 6))
        return out(self._fan_rotations(q))

    def fan_wrench(self, q: np.ndarray, t_fan: np.ndarray) -> np.ndarray:
        """[F (N), tau (N m, about the COM)], world, of ``t_fan`` (12, N, fan frames): Newton-Euler."""
        (q, t_fan), out = _states("NumericHrom.fan_wrench", q=(q, 6), t_fan=(t_fan, 12))
        return out(self._fan_wrench(q, t_fan))

    def fan_wrench_jacobians(self, q: np.ndarray, t_fan: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(d w / dq (6, 6), d w / d t_fan (6, 12)) of ``fan_wrench`` by central differences."""
        args, out = _states("NumericHrom.fan_wrench_jacobians", q=(q, 6), t_fan=(t_fan, 12))
        return out(self._partial(self._fan_wrench, args, 0)), out(self._partial(self._fan_wrench, args, 1))

    def fan_generalized_force(self, q: np.ndarray, t_fan: np.ndarray) -> np.ndarray:
        """u_e = [F, (R_B E)' tau] (6, N and N m) of the fan wrench of ``t_fan`` (12, N, fan frames)."""
        (q, t_fan), out = _states("NumericHrom.fan_generalized_force", q=(q, 6), t_fan=(t_fan, 12))
        return out(self._fan_force(q, t_fan))

    def fan_generalized_force_jacobians(
        self, q: np.ndarray, t_fan: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(d u_e / dq (6, 6), d u_e / d t_fan (6, 12)) of ``fan_generalized_force``, central differences."""
        args, out = _states("NumericHrom.fan_generalized_force_jacobians", q=(q, 6), t_fan=(t_fan, 12))
        return out(self._partial(self._fan_force, args, 0)), out(self._partial(self._fan_force, args, 1))

    def foothold_state_derivative(self, x: np.ndarray, u: np.ndarray, feet: np.ndarray) -> np.ndarray:
        """[v, vdot] (12) of x = [q, v] under u = [lam (12, N, world), t_fan (12, N, fan frames)] on
        footholds ``feet`` (12, m, world), Newton-Euler with every force as a COM wrench."""
        args, out = _states("NumericHrom.foothold_state_derivative", x=(x, 12), u=(u, 24), feet=(feet, 12))
        check_pitch(out.state(args[0]), out.method, "x")
        return out(self._foothold_xdot(*args))

    def linearise(
        self, x: np.ndarray, u: np.ndarray, feet: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A (12, 12), B (12, 24), c (12)) of ``foothold_state_derivative`` by central differences."""
        return self._linearisation("NumericHrom.linearise", x, u, feet)

    def discretise(
        self, dt: float, method: str = "euler", *, x: np.ndarray, u: np.ndarray, feet: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(F, G, g) of ``linearise(x, u, feet)`` over ``dt`` (s) by ``method`` (``discretise_affine``)."""
        a, b, c = self._linearisation("NumericHrom.discretise", x, u, feet)
        if a.ndim != 2:
            raise ValueError(
                "NumericHrom.discretise: expected one linearisation point (x, u, feet), got a batch"
            )
        return discretise_affine(a, b, c, dt, method)
