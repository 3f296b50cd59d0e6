"""The compiled MPC step (engine "compiled", src/wair/control/compiled) against the Python reference
(engine "python"): the same u_0 (1e-9 N), plans, statuses, fallbacks and iterations on recorded and
hostile sequences, on the closed loop's log, and through the plain C API from a C program."""

from __future__ import annotations

import dataclasses
import hashlib
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import wair
from wair.control import mpc as mpc_module
from wair.control.mpc import Mpc, MpcConfig, replay_text
from wair.sim.scenario import Scenario

FORCE_TOL = 1e-9  # N: the two engines agree to rounding
COMPILED = Path(mpc_module.__file__).parent / "compiled"
DAQP = Path(__file__).resolve().parents[1] / "third_party" / "daqp"  # DAQP's C (wair_daqp.cpp's solver)
# As setup.py builds it (-fwrapv, Python's, changes what -fassociative-math vectorises: 1 ulp of u, measured)
DAQP_FLAGS = [
    "-O3",
    "-fwrapv",
    "-fPIC",
    "-DNDEBUG",
    "-fassociative-math",
    "-fno-signed-zeros",
    "-fno-trapping-math",
]


@pytest.fixture(scope="module")
def vlip():
    return wair.Vlip()


@pytest.fixture(scope="module")
def recorded():
    """The inputs of every MPC step of the paper's 10 s run."""
    run = wair.simulate()
    sc, log = run.scenario, run.log
    return [
        (np.array([log["x"][k], log["xdot"][k]]), sc.reference_window(k), float(log["x_cop"][k]))
        for k in range(len(log["t"]))
    ]


def _ref(x0: float, v: float, n: int, dt: float = 0.01) -> np.ndarray:
    t = dt * np.arange(1, n + 1)
    return np.column_stack([x0 + v * t, np.full(n, v)])


def _hostile(n: int, seed: int = 0, count: int = 120) -> list:
    """Steps of horizon ``n`` that a controller must survive: a quiet climb broken by NaN and inf
    data, states 1e200 m away (overflow) and 1e15 m away (beyond double precision), jumps between
    unrelated states (warm starts from far away) and a normal force that swings the model's point."""
    rng = np.random.default_rng(seed)
    steps, x = [], np.array([0.0, 0.2])
    for k in range(count):
        x_ref, x_cop = _ref(x[0], 0.2 if k < count // 2 else 0.5, n), 0.1 * (k // 20)
        kind = k % 12
        if kind == 3:
            x_ref = x_ref.copy()
            x_ref[-1, 0] = np.nan
        elif kind == 5:
            steps.append((np.array([np.inf, 0.2]), x_ref, x_cop))
            continue
        elif kind == 6:
            steps.append((x, x_ref, math.nan))
            continue
        elif kind == 7:
            steps.append((np.array([1e200, 0.0]), x_ref, x_cop))
            continue
        elif k == 8:  # (ProxSuite spends its whole budget on it: once)
            steps.append((np.array([1e15, 0.2]), x_ref, x_cop))
            continue
        elif kind in (9, 10):
            y = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-1.0, 1.0)])
            steps.append(
                (y, _ref(y[0] + rng.normal(0, 0.2), rng.uniform(-0.5, 0.8), n), rng.uniform(-0.3, 0.3))
            )
            continue
        steps.append((x.copy(), x_ref, x_cop))
        x = x + 0.01 * np.array([x[1], rng.normal(0.0, 2.0)])
    return steps


def _compare(a, b, where: str, tol: float = FORCE_TOL) -> None:
    """Outcome, u_0 to ``tol`` and the plan to 100 ``tol``: ProxSuite's answers are exact to its
    tolerance (1e-9 on the residuals) and the plan's later inputs are less determined than u_0 (H's
    smallest eigenvalue is 0.1), 1.2e-8 N apart measured where two warm starts stop an iteration apart."""
    assert (a.status, a.fallback, a.relinearised) == (b.status, b.fallback, b.relinearised), where
    np.testing.assert_allclose(a.u0, b.u0, rtol=0, atol=tol, err_msg=where)
    np.testing.assert_array_equal(np.isnan(a.plan), np.isnan(b.plan), err_msg=where)
    np.testing.assert_allclose(a.plan, b.plan, rtol=0, atol=100 * tol, equal_nan=True, err_msg=where)


def _both(vlip, steps, tol: float = FORCE_TOL, **kwargs) -> tuple[list, list, Mpc]:
    """The results of ``steps`` through both engines (fresh controllers of the same settings),
    compared step by step; and the share of steps with the same iteration count."""
    python, compiled = Mpc(vlip, engine="python", **kwargs), Mpc(vlip, engine="compiled", **kwargs)
    a, b = [python.solve(*s) for s in steps], [compiled.solve(*s) for s in steps]
    for k, (ra, rb) in enumerate(zip(a, b, strict=True)):
        _compare(ra, rb, f"step {k} of {kwargs}", tol)
    return a, b, compiled


def _same_iterations(a: list, b: list) -> float:
    return float(np.mean([ra.iterations == rb.iterations for ra, rb in zip(a, b, strict=True)]))


# ---------------------------------------------------------------------------------- sequences
def test_the_recorded_run_is_the_same_through_both_engines(vlip, recorded):
    a, b, compiled = _both(vlip, recorded)
    assert _same_iterations(a, b) == 1.0
    assert {r.status for r in a} == {"solved"} and sum(r.relinearised for r in a) > 1
    assert compiled.config.engine == "compiled" and Mpc(vlip).config.engine == "compiled"  # the default
    # and the QP of the last step, and the model's prediction
    python = Mpc(vlip, engine="python")
    for s in recorded:
        python.solve(*s)
    qa, qb = python.qp(), compiled.qp()
    for name in ("H", "g", "C", "l", "u", "lb", "ub"):
        np.testing.assert_allclose(getattr(qb, name), getattr(qa, name), rtol=1e-13, atol=1e-12)
    x0, _, x_cop = recorded[-1]
    np.testing.assert_array_equal(
        compiled.predict(x0, b[-1].plan, x_cop), python.predict(x0, b[-1].plan, x_cop)
    )


HOSTILE = [
    {},
    {"horizon": 12, "max_iter": 1},  # ProxSuite held to one iteration: the rescue on most steps
    {"horizon": 12, "max_iter": 1, "active_set_rescue": False},  # no rescue: plan and hold
    {"lambda_min": 10.0, "lambda_y_max": 5.0},  # no admissible force: infeasible_bounds, hold
    {"linearise_about": "state", "discretisation": "zoh", "relinearise_dx": 0.02},
    {"relinearise_dlambda": math.inf, "mu": 0.1},
    {"lambda_x_max": 0.0, "check_tol": 1e-8},
    {"solver_settings": {"default_rho": 1e-7, "max_iter_in": 20, "check_duality_gap": True}},
]


@pytest.mark.parametrize("kwargs", HOSTILE, ids=lambda k: ",".join(k) or "defaults")
def test_hostile_sequences_are_the_same_through_both_engines(vlip, kwargs):
    """Statuses, fallbacks and forces. Not the iteration counts: the engines' data differ by
    rounding (M w in NumPy's BLAS and in Eigen), and after jumps between unrelated states a warm
    start can amplify that to 1e-10 N (both within ProxSuite's tolerance), from which the next warm
    starts stop iterations apart (measured with linearise_about="state": 2 and 9 on one step);
    given the same data, the two builds of ProxSuite iterate alike (the recorded run)."""
    _both(vlip, _hostile(kwargs.get("horizon", 5)), **kwargs)


def test_the_hostile_cases_reach_every_outcome(vlip):
    """The sequences above test what they claim: failures, both fallbacks, rescues and overflows."""
    seen = set()
    for kwargs in HOSTILE:
        python = Mpc(vlip, engine="python", **kwargs)
        seen |= {(r.status, r.fallback) for r in (python.solve(*s) for s in _hostile(python.horizon))}
    statuses, fallbacks = {s for s, _ in seen}, {f for _, f in seen}
    assert {"solved", "not_finite", "overflow", "infeasible_bounds", "unsolved"} <= statuses
    assert {"", "active_set", "plan", "hold"} <= fallbacks
    assert statuses - {"solved", "not_finite", "overflow", "infeasible_bounds", "unsolved"}  # ProxSuite's own


def test_the_long_horizon_that_only_the_rescue_solves(vlip):
    """Horizon 100 at dt = 0.05 s: ProxSuite's tolerance is out of reach, DAQP rescues every step.
    There |g| is 1.5e8 (an ulp is 3e-8: the two engines' M w differ by a few) and the Hessian's
    condition 1e9, so u_0 is defined to about 1e-8 N and the plan to 1e-7 N only: the engines agree
    to that (measured: u_0 to 5e-9 N, the plan to 3e-8 N)."""
    x, steps = np.array([0.0, 0.2]), []
    for k in range(3):
        steps.append((x, _ref(x[0], 0.2 if k < 2 else 0.4, 100, 0.05), 0.1))
        x = x + 0.05 * np.array([x[1], 0.1])
    a, b, _ = _both(vlip, steps, tol=1e-8, horizon=100, dt=0.05)
    assert {r.fallback for r in a} == {"active_set"}
    assert _same_iterations(a, b) == 1.0


def test_a_reset_forgets_alike(vlip, recorded):
    """``reset(last_force)``: the model's point and the hold fallback start from that force."""
    for engine in ("python", "compiled"):
        mpc = Mpc(vlip, engine=engine, lambda_min=10.0, lambda_y_max=5.0)
        mpc.solve(*recorded[0])
        mpc.reset(last_force=(1.5, 7.0))
        assert mpc.model is None
        res = mpc.solve(*recorded[1])
        assert res.fallback == "hold" and res.u0.tolist() == [1.5, 10.0]  # projected: lambda_min first
    _both(vlip, recorded[:50], linearise_about="state")
    with pytest.raises(ValueError, match="last_force"):
        Mpc(vlip).reset(last_force=(0.0, np.nan))


# ---------------------------------------------------------------------------------- closed loop
@pytest.fixture
def engine_of_scenarios(monkeypatch):
    """Makes ``Scenario.mpc`` build its controller with the given engine."""
    original = Scenario.mpc

    def use(engine: str) -> None:
        def mpc(self, vlip):
            return Mpc.from_config(vlip, dataclasses.replace(original(self, vlip).config, engine=engine))

        monkeypatch.setattr(Scenario, "mpc", mpc)

    return use


def test_the_closed_loop_log_is_the_same_with_either_engine(engine_of_scenarios):
    logs = {}
    for engine in ("python", "compiled"):
        engine_of_scenarios(engine)
        logs[engine] = wair.simulate(duration=4.0, t_step=2.0).log
    a, b = logs["python"], logs["compiled"]
    assert a.keys() == b.keys()
    for name in a:
        if name == "solve_us":
            continue
        if a[name].dtype.kind in "fc":
            np.testing.assert_allclose(b[name], a[name], rtol=0, atol=1e-9, err_msg=name)
        else:
            np.testing.assert_array_equal(b[name], a[name], err_msg=name)


# ---------------------------------------------------------------------------------- settings
def test_engine_settings_are_checked(vlip):
    assert MpcConfig(qp_form="sparse").engine == "python" and MpcConfig().engine == "compiled"
    assert MpcConfig(engine="python").engine == "python"
    for kwargs, needle in (
        ({"engine": "fortran"}, "engine"),
        ({"engine": "compiled", "qp_form": "sparse"}, "engine"),
        ({"solver_settings": {"max_iter_in": 2.5}}, "solver_settings"),
        ({"solver_settings": {"verbose": "yes"}}, "solver_settings"),
        ({"solver_settings": {"no_such_setting": 1.0}}, "solver_settings"),
    ):
        with pytest.raises(ValueError, match=needle):
            Mpc(vlip, **kwargs)


def test_arguments_in_any_real_form_step_alike(vlip, recorded):
    """Arrays of another dtype or layout and NumPy scalars take the checked path: same answers."""
    fast, strided, listed = Mpc(vlip), Mpc(vlip), Mpc(vlip)
    for x0, x_ref, x_cop in recorded[:40]:
        want = fast.solve(x0, x_ref, x_cop)
        _compare(
            strided.solve(np.stack([x0, x0], axis=1)[:, 0], np.asfortranarray(x_ref), np.float64(x_cop)),
            want,
            "strided",
        )
        _compare(listed.solve(x0.tolist(), x_ref.tolist(), np.array(x_cop)), want, "lists")
    with pytest.raises(ValueError, match="x_ref"):
        listed.solve(recorded[0][0], recorded[0][1].astype(complex), 0.0)


# ---------------------------------------------------------------------------------- C API
def _cmeel_include(folder: str, header: str) -> str:
    for entry in sys.path:
        include = Path(entry or ".") / "cmeel.prefix" / "include" / folder
        if (include / header).is_file():
            return str(include)
    pytest.fail(f"no cmeel.prefix/include/{folder}/{header}: expected the test extra's cmeel-eigen")


@pytest.fixture(scope="session")
def replay(request) -> Path:
    """compiled/wair_mpc_replay.c compiled as C99 (strict) and linked with the objects of wair_mpc.cpp,
    wair_daqp.cpp and DAQP's C, cached by the hash of the sources (the ProxSuite translation unit takes
    ~20-40 s to build)."""
    cc, cxx = shutil.which("gcc") or shutil.which("cc"), shutil.which("g++") or shutil.which("c++")
    if not (cc and cxx):
        pytest.skip("no C and C++ compiler")
    includes = [
        _cmeel_include("", "proxsuite/proxqp/dense/dense.hpp"),
        _cmeel_include("eigen3", "Eigen/Core"),
    ]
    daqp = sorted((DAQP / "src").glob("*.c"))
    sources = [COMPILED / f for f in ("wair_mpc.h", "wair_mpc.cpp", "wair_daqp.cpp", "wair_mpc_replay.c")]
    text = b"".join(p.read_bytes() for p in [*sources, *daqp]) + repr((includes, DAQP_FLAGS)).encode()
    key = hashlib.sha256(text).hexdigest()
    folder = request.config.cache.mkdir(f"wair_mpc_{key[:16]}")
    exe = folder / "wair_mpc_replay"
    if not exe.exists():
        inc = [f"-I{COMPILED}", f"-I{DAQP / 'include'}", *(f"-I{i}" for i in includes)]
        objects = []
        for source in (COMPILED / "wair_mpc.cpp", COMPILED / "wair_daqp.cpp", *daqp):
            objects.append(str(folder / f"{source.stem}.o"))
            flags = ["-std=c++17", "-O3", "-DNDEBUG"] if source.suffix == ".cpp" else DAQP_FLAGS
            subprocess.run([cxx if source.suffix == ".cpp" else cc, *flags, *inc, "-c", str(source), "-o",
                            objects[-1]], check=True)  # fmt: skip
        c_flags = ["-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-Werror", f"-I{COMPILED}"]
        main = str(COMPILED / "wair_mpc_replay.c")
        out = str(exe) + ".partial"
        subprocess.run([cc, *c_flags, main, *objects, "-lstdc++", "-lm", "-o", out], check=True)
        Path(out).rename(exe)
    return exe


def _replayed(replay: Path, tmp_path: Path, mpc: Mpc, steps: list) -> list[list[str]]:
    path = tmp_path / "sequence.txt"
    path.write_text(replay_text(mpc, steps))
    out = subprocess.run([str(replay), str(path)], capture_output=True, text=True, check=True).stdout
    return [line.split() for line in out.splitlines() if not line.startswith("time_ns")]


@pytest.mark.parametrize(
    ("kwargs", "hostile"),
    [({}, False), ({"active_set_rescue": False}, True),
     ({"horizon": 12, "max_iter": 1, "active_set_rescue": False}, True)],
)  # fmt: skip
def test_a_c_program_replays_the_sequence_as_python(vlip, recorded, replay, tmp_path, kwargs, hostile):
    """A C99 program that includes only wair_mpc.h (rescue off: no exact solver in C) gives what
    the compiled step gives through Python, exactly, and the Python reference's statuses,
    fallbacks and forces (1e-9 N)."""
    steps = _hostile(kwargs.get("horizon", 5)) if hostile else recorded
    compiled, reference = Mpc(vlip, **kwargs), Mpc(vlip, engine="python", **kwargs)
    got = [compiled.solve(*s) for s in steps]  # (and the models the sequence needs, given on the way)
    want = [reference.solve(*s) for s in steps]
    rows = _replayed(replay, tmp_path, compiled, steps)
    assert len(rows) == len(steps)
    for k, (row, res, ref) in enumerate(zip(rows, got, want, strict=True)):
        fallback = "" if row[1] == "-" else row[1]
        outcome = (row[0], fallback, int(row[2]), bool(int(row[3])))
        assert outcome == (res.status, res.fallback, res.iterations, res.relinearised), k
        u0, plan = [float(v) for v in row[4:6]], np.array([float(v) for v in row[6:]]).reshape(res.plan.shape)
        np.testing.assert_array_equal(u0, res.u0, err_msg=str(k))
        np.testing.assert_array_equal(plan, res.plan, err_msg=str(k))
        _compare(res, ref, f"step {k}")
