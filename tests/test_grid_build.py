"""The VLIP MPC's grid of prediction models, built at construction in one batch (one call of the
generated linearisation, ``discretise_stack``, one condensation: ``PredictionModels.build_grid``),
is bit for bit the models of its points built one at a time (``PredictionModels.at``), and
``discretise_stack`` is ``zoh`` and ``discretise_affine`` model by model, refusals included."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import wair
from wair.control.condensing import Condensing, Model, PredictionModels
from wair.control.mpc import MpcConfig
from wair.dynamics.vlip import discretise_affine, discretise_stack, zoh
from wair.sim.scenario import Scenario

# MpcConfig keywords beyond the scenario's controller; "mass": the robot's mass (kg).
CASES = {
    "the paper's scenario": {},
    "horizon 1": {"horizon": 1},
    "horizon 10, zoh, dt 0.05 s": {"horizon": 10, "discretisation": "zoh", "dt": 0.05},
    "horizon 10, euler, dt 0.05 s, grid 2.5 N": {"horizon": 10, "dt": 0.05, "lambda_grid": 2.5},
    "zoh, grid 2.5 N": {"discretisation": "zoh", "lambda_grid": 2.5},
    "zoh, 12 kg": {"discretisation": "zoh", "mass": 12.0},
    "euler, 12 kg, horizon 10": {"horizon": 10, "mass": 12.0},
    "sparse form, zoh": {"qp_form": "sparse", "engine": "python", "discretisation": "zoh"},
    "casadi": {"emitter": "casadi", "discretisation": "zoh"},
    # Up to 1e7 N at dt 0.05 s: the condensed QPs of the fast pendulums overflow (finite False).
    "overflowing grid models": {
        "horizon": 10,
        "dt": 0.05,
        "discretisation": "zoh",
        "lambda_y_max": 1e7,
        "lambda_grid": 25000.0,
    },  # fmt: skip
}


def _grid(case: dict) -> tuple[PredictionModels, range]:
    """Empty prediction models of ``case`` as ``wair.control.mpc.Mpc`` makes them, and the keys of
    the grid it builds at construction."""
    case = dict(case)
    emitter, mass = case.pop("emitter", "sympy"), case.pop("mass", None)
    sc = Scenario()
    params = sc.husky_params() if mass is None else dataclasses.replace(sc.husky_params(), mass=mass)
    vlip = wair.Vlip(params, emitter)
    c = dataclasses.replace(sc.mpc(vlip).config, **case)
    assert isinstance(c, MpcConfig)
    q, r = (c.q_position, c.q_velocity), (c.r_lambda_x, c.r_lambda_y)
    condensing = Condensing(c.horizon, c.dt, q, r, c.lambda_min / params.vlip_height)
    models = PredictionModels(vlip, condensing, c.discretisation, c.dt, c.qp_form == "dense", c.lambda_grid)
    top = min(c.lambda_y_max, c.lambda_min + 400 * c.lambda_grid)
    return models, range(models.key(c.lambda_min), models.key(top) + 1)


def _same(x: np.ndarray | None, y: np.ndarray | None) -> bool:
    if x is None or y is None:
        return x is y
    return x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes()


def _differences(built: Model, single: Model) -> list[str]:
    out = [f"fggd[{i}]" for i in range(3) if not _same(built.fggd[i], single.fggd[i])]
    out += [
        name
        for name in ("hess", "m", "a", "b", "mb")
        if not _same(getattr(built, name), getattr(single, name))
    ]
    if built.a_csc is not None or single.a_csc is not None:
        parts = ("data", "indices", "indptr")
        if not all(_same(getattr(built.a_csc, p), getattr(single.a_csc, p)) for p in parts):
            out.append("a_csc")
    point = (built.xi, built.ly, built.finite)
    if point != (single.xi, single.ly, single.finite) or [type(v) for v in point] != [float, float, bool]:
        out.append(f"point {point} vs {(single.xi, single.ly, single.finite)}")
    return out


@pytest.mark.parametrize("name", CASES)
def test_the_batched_grid_is_each_point_built_alone_to_the_bit(name: str) -> None:
    models, keys = _grid(CASES[name])
    models.build_grid(keys)
    grid = models.grid_models
    assert sorted(grid) == list(keys)
    wrong = {}
    for key, built in grid.items():
        single = models.at(0.0, key * models.grid)
        assert type(built.fggd) is tuple and len(built.fggd) == 3
        if diff := _differences(built, single):
            wrong[key] = diff
    assert wrong == {}
    overflowing = sum(not m.finite for m in grid.values())
    assert (overflowing > 0) == (name == "overflowing grid models")


def test_a_grid_point_whose_step_overflows_is_refused_as_alone() -> None:
    case = {"horizon": 2, "dt": 0.05, "discretisation": "zoh", "lambda_y_max": 1e12, "lambda_grid": 2.5e9}
    models, keys = _grid(case)
    with pytest.raises(
        ValueError, match="dt: the zoh discretisation over dt = 0.05 s is not finite"
    ) as batch:
        models.build_grid(keys)
    assert models.grid_models == {}
    refused = [key for key in keys if _refusal(lambda key=key: models.at(0.0, key * models.grid))]
    assert refused and _refusal(lambda: models.at(0.0, refused[0] * models.grid)) == str(batch.value)


def _refusal(build) -> str:
    try:
        build()
    except ValueError as e:
        return str(e)
    return ""


def _random_models(rng: np.random.Generator, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """k models of rates from 1e-3 to 1e4 1/s, some entries zero, some signed zeros."""
    a = rng.standard_normal((k, 2, 2)) * 10.0 ** rng.uniform(-3, 4) * (rng.random((k, 2, 2)) > 0.3)
    a[rng.random(k) < 0.2] *= -0.0
    b = rng.standard_normal((k, 2, 2)) * (rng.random((k, 2, 2)) > 0.3)
    c = rng.standard_normal((k, 2)) * (rng.random((k, 2)) > 0.5) * rng.choice([-1.0, 1.0], (k, 2))
    return a, b, c


def _one_by_one(a, b, c, dt: float, method: str) -> list:
    """Each model's (F, G, g) by ``zoh`` or ``discretise_affine``, or its refusal's message."""
    step = zoh if method == "zoh" else (lambda *m: discretise_affine(*m, "euler"))
    with np.errstate(over="ignore", invalid="ignore"):
        return [
            _refusal(lambda i=i: step(a[i], b[i], c[i], dt)) or step(a[i], b[i], c[i], dt)
            for i in range(len(a))
        ]


@pytest.mark.parametrize("method", wair.dynamics.vlip.DISCRETISATIONS)
def test_discretise_stack_is_each_model_alone_to_the_bit(method: str) -> None:
    rng = np.random.default_rng(7)
    cases = [
        (*_random_models(rng, int(rng.integers(1, 40))), float(10.0 ** rng.uniform(-3, 0.5)))
        for _ in range(60)
    ]
    a = np.zeros((4, 2, 2))
    a[:, 0, 1], a[:, 1, 0] = 1.0, [1.0, 1e6, 1e300, 1e307]  # the last three overflow over long steps
    cases += [(a, np.ones((4, 2, 2)), np.ones((4, 2)), dt) for dt in (0.01, 1.0, 100.0)]
    refusals = 0
    for a, b, c, dt in cases:
        alone = _one_by_one(a, b, c, dt, method)
        first = next((r for r in alone if isinstance(r, str)), None)
        if first is not None:
            refusals += 1
            assert _refusal(lambda a=a, b=b, c=c, dt=dt: discretise_stack(a, b, c, dt, method)) == first
            continue
        stacked = discretise_stack(a, b, c, dt, method)
        assert all(_same(x, y[i]) for i, model in enumerate(alone) for x, y in zip(model, stacked))
    assert refusals > 0
