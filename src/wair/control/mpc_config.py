"""The settings of the VLIP MPC: defaults and ``MpcConfig``, a frozen dataclass validated once, here;
and the checks of the arguments of ``Mpc.solve`` (``solve_arguments``).

What each setting does (cost, constraints, linearisation rule, solver, failures) is in the
docstring of ``wair.control.mpc``, next to the controller that uses them. SI units.
"""

from __future__ import annotations

import math
import types
from collections.abc import Mapping
from dataclasses import dataclass, fields

import numpy as np

from ..dynamics.vlip import DISCRETISATIONS
from .qp import QpSettings

QP_FORMS = ("dense", "sparse")
ENGINES = ("compiled", "python")  # the step in C++ (the dense form's default), or the Python reference
QP_SOLVERS = ("proxsuite", "daqp")  # the compiled step's QP solver: ProxSuite (the default) or DAQP in C


def resolve_engine(engine: str | None, qp_form: str, qp_solver: str) -> str:
    """The engine of an MPC's settings (the VLIP's and the HROM's): ``engine``, or for None the
    compiled step for the dense form and the Python reference for the sparse; ValueError for an
    unknown engine or solver, a compiled sparse form, or DAQP outside the compiled step."""
    resolved = ("compiled" if qp_form == "dense" else "python") if engine is None else engine
    if resolved not in ENGINES:
        raise ValueError(f"engine: expected one of {ENGINES} or None, got {engine!r}")
    if resolved == "compiled" and qp_form != "dense":
        raise ValueError("engine: 'compiled' steps the dense form; qp_form='sparse' needs 'python'")
    if qp_solver not in QP_SOLVERS:
        raise ValueError(f"qp_solver: expected one of {QP_SOLVERS}, got {qp_solver!r}")
    if qp_solver == "daqp" and resolved != "compiled":
        raise ValueError("qp_solver: 'daqp' is the compiled engine's; engine='python' solves with ProxSuite")
    return resolved


LINEARISE_ABOUT = ("cop", "state")
# Up to this horizon ProxSuite gets the one-step settings (_PROXIMAL); beyond, its defaults.
SMALL_HORIZON = 10
MAX_HORIZON = 1000  # steps; the condensed QP's dense matrices grow with its square

# Defaults (SI units); the docstring of wair.control.mpc says why.
LAMBDA_MIN = 5.0  # N, minimum normal force (eq. 18)
LAMBDA_X_MAX = 200.0  # N, |lambda_x| bound
LAMBDA_Y_MAX = 200.0  # N, lambda_y upper bound
Q_POSITION = 1e6  # 1/m^2
Q_VELOCITY = 3e4  # 1/(m/s)^2
R_LAMBDA_X = 1.0  # 1/N^2
R_LAMBDA_Y = 0.1  # 1/N^2
RELINEARISE_DLAMBDA = 5.0  # N, drift of the applied normal force that triggers re-linearising
RELINEARISE_DX = 0.05  # m, drift of the COM that triggers it (linearise_about="state" only)
LAMBDA_GRID = 1.0  # N, spacing of the normal forces the "cop" model is linearised about

# The Hessian is positive definite (R > 0): a tiny primal proximal weight and small penalties
# let one warm-started Newton step land on the solution. Measured on longer horizons,
# ProxSuite's defaults converge more reliably, so they are kept there.
_PROXIMAL = {
    "default_rho": 1e-9, "refactor_rho_threshold": 1e-10, "default_mu_in": 1e-6, "mu_min_in": 1e-9,
    "default_mu_eq": 1e-6, "mu_min_eq": 1e-9,
}  # fmt: skip


@dataclass(frozen=True)
class MpcConfig:
    """Every setting of an :class:`Mpc`, validated once here (ValueError naming the field).

    SI units: ``dt`` s; forces N; ``q_*`` 1/m^2 and 1/(m/s)^2, ``r_*`` 1/N^2; ``relinearise_dx``
    m. See the docstring of ``wair.control.mpc`` for what each does. ``lambda_min >
    lambda_y_max`` is accepted on purpose (``infeasible``). ``max_iter`` and
    ``solver_settings`` concern ProxSuite; ``active_set_rescue`` the exact rescue of its
    failures; ``eps_abs`` both solvers' tolerance. ``engine``: "compiled" (the step in C++,
    the dense form only) or "python" (the reference); None is "compiled" for the dense form and
    "python" for the sparse one. ``qp_solver`` (compiled engine): "proxsuite", or "daqp" (DAQP in
    C, exact, warm-started from the last step's working set; ``eps_abs`` its primal tolerance;
    no rescue, ``active_set_rescue`` concerns ProxSuite). Fields are normalised (int, float, a
    read-only mapping, the engine's name) and ``keywords()`` gives them back for
    ``Mpc(vlip, **keywords)``.
    """

    horizon: int = 5
    dt: float = 0.01
    mu: float = 0.5
    discretisation: str = "euler"
    lambda_min: float = LAMBDA_MIN
    lambda_x_max: float = LAMBDA_X_MAX
    lambda_y_max: float = LAMBDA_Y_MAX
    q_position: float = Q_POSITION
    q_velocity: float = Q_VELOCITY
    r_lambda_x: float = R_LAMBDA_X
    r_lambda_y: float = R_LAMBDA_Y
    linearise_about: str = "cop"
    relinearise_dlambda: float = RELINEARISE_DLAMBDA
    relinearise_dx: float = RELINEARISE_DX
    lambda_grid: float = LAMBDA_GRID
    qp_form: str = "dense"
    eps_abs: float = 1e-9
    max_iter: int = 50
    check_tol: float = 1e-6
    solver_settings: Mapping[str, object] | None = None
    active_set_rescue: bool = True
    engine: str | None = None
    qp_solver: str = "proxsuite"

    def __post_init__(self) -> None:
        _check_int(self, "horizon", 1, MAX_HORIZON)
        _check_int(self, "max_iter", 1, None)
        for name, allowed in (("discretisation", DISCRETISATIONS), ("linearise_about", LINEARISE_ABOUT),
                              ("qp_form", QP_FORMS)):  # fmt: skip
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name}: expected one of {allowed}, got {getattr(self, name)!r}")
        for name in ("dt", "mu", "q_position", "q_velocity", "r_lambda_x", "r_lambda_y", "eps_abs",
                     "check_tol", "lambda_grid"):  # fmt: skip
            _check_real(self, name, positive=True)
        for name in ("lambda_min", "lambda_x_max", "lambda_y_max"):
            _check_real(self, name, positive=False)
        for name in ("relinearise_dx", "relinearise_dlambda"):
            _check_real(self, name, positive=False, allow_inf=True)
        if not isinstance(self.active_set_rescue, bool):
            raise ValueError(f"active_set_rescue: expected True or False, got {self.active_set_rescue!r}")
        settings = {} if self.solver_settings is None else self.solver_settings
        if not isinstance(settings, Mapping):
            raise ValueError(f"solver_settings: expected a dict of ProxSuite settings, got {settings!r}")
        object.__setattr__(self, "solver_settings", types.MappingProxyType(dict(settings)))
        qp_settings = self.qp_settings()  # checks the ProxSuite setting names
        engine = resolve_engine(self.engine, self.qp_form, self.qp_solver)
        object.__setattr__(self, "engine", engine)
        if engine == "compiled":
            qp_settings.compiled()  # checks the values the compiled solver's settings take

    @property
    def infeasible(self) -> bool:
        """Contradicting normal-force bounds: the only way this QP is infeasible (module docstring)."""
        return self.lambda_min > self.lambda_y_max

    def qp_settings(self) -> QpSettings:
        """The ProxSuite settings of this MPC's QP (``wair.control.qp``)."""
        proximal = _PROXIMAL if self.horizon <= SMALL_HORIZON else {}
        return QpSettings(
            eps_abs=self.eps_abs, max_iter=self.max_iter, max_iter_in=self.max_iter, duality_gap_rel=1e-12,
            rescue=False, extra=proximal | dict(self.solver_settings),  # the Mpc rescues: mpc._rescue
        )  # fmt: skip

    def compiled(self) -> tuple:
        """The fields of the compiled step's ``wair_mpc_config`` (``compiled/wair_mpc.h``), in order,
        then its ProxSuite settings as (name, number) pairs (``QpSettings.compiled``)."""
        *policy, settings = self.qp_settings().compiled()
        about = LINEARISE_ABOUT.index(self.linearise_about)  # wair_linearise_about: "cop" 0, "state" 1
        return (
            self.horizon, self.mu, self.lambda_min, self.lambda_x_max, self.lambda_y_max, self.check_tol,
            about, self.relinearise_dlambda, self.relinearise_dx, self.lambda_grid, self.active_set_rescue,
            *policy, QP_SOLVERS.index(self.qp_solver), self.eps_abs, settings,
        )  # fmt: skip

    def __hash__(self) -> int:
        values = (getattr(self, f.name) for f in fields(self))
        return hash(tuple(tuple(sorted(v.items())) if isinstance(v, Mapping) else v for v in values))

    def keywords(self) -> dict:
        """The fields as keywords of ``Mpc(vlip, **keywords)``."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


def _check_int(config: MpcConfig, name: str, low: int, high: int | None) -> None:
    value = getattr(config, name)
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
        raise ValueError(f"{name}: expected an integer >= {low}, got {value!r}")
    if high is not None and value > high:
        raise ValueError(f"{name}: expected at most {high}, got {value!r}")
    object.__setattr__(config, name, int(value))


def _check_real(config: MpcConfig, name: str, positive: bool, allow_inf: bool = False) -> None:
    value = getattr(config, name)
    ok = isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)
    ok = ok and not math.isnan(value) and (allow_inf or math.isfinite(value))
    ok = ok and (value > 0 if positive else value >= 0)
    if not ok:
        kind = ("positive" if positive else "non-negative") + ("" if allow_inf else " finite")
        raise ValueError(f"{name}: expected a {kind} number, got {value!r}")
    object.__setattr__(config, name, float(value))


def solve_arguments(x0, x_ref, x_cop, shape: tuple) -> tuple[np.ndarray, np.ndarray, float]:
    """``Mpc.solve``'s arguments checked (ValueError naming the bad one): ``x0`` a real array of
    shape (2,), ``x_ref`` one of ``shape``, ``x_cop`` a real number (returned as a float). Float
    arrays of the right shapes and a float pass as they are (the fast path: the hot path's)."""
    if not (type(x0) is np.ndarray and x0.dtype.kind == "f" and x0.shape == (2,)):
        x0 = real_array("x0", x0, (2,), "[x_com, xdot_com] (m, m/s)")
    if not (type(x_ref) is np.ndarray and x_ref.dtype.kind == "f" and x_ref.shape == shape):
        x_ref = real_array("x_ref", x_ref, shape, "a state [x_com, xdot_com] per step")
    return x0, x_ref, x_cop if type(x_cop) is float else real_number("x_cop", x_cop, "the COP (m)")


def real_array(name: str, value, shape: tuple, what: str) -> np.ndarray:
    """``value`` as an array of real numbers (integer or floating dtype, not bool) of ``shape``."""
    try:
        a = np.asarray(value)
    except (ValueError, TypeError) as e:
        raise ValueError(
            f"{name}: expected real numbers of shape {shape}, {what}; got {value!r} ({e})"
        ) from None
    if a.dtype.kind not in "fiu":
        raise ValueError(f"{name}: expected real numbers of shape {shape}, {what}; got dtype {a.dtype}")
    if a.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, {what}; got {a.shape}")
    return a


def real_number(name: str, value, what: str) -> float:
    """``value`` as a float: a Python or NumPy real number or a 0-d real array, not bool."""
    ok = isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)
    if not ok and isinstance(value, np.ndarray) and value.shape == () and value.dtype.kind in "fiu":
        ok = True
    if not ok:
        raise ValueError(f"{name}: expected a real number, {what}; got {value!r} ({type(value).__name__})")
    return float(value)
