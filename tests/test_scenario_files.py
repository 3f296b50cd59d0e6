"""A climb as a file and a reference profile: ``Scenario.from_toml`` / ``to_toml``
(``wair.sim.scenario_file``), ``reference_knots`` and ``reference_table`` (a CSV's rows), a
reloaded profile run rerun bit for bit, and a ``Scenario`` subclass kept through ``simulate``."""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad

import wair
from wair.control.hrom import HromSettings
from wair.report.outputs import write_run
from wair.sim.hrom import run_hrom
from wair.sim.hrom_mpc import MpcLoop
from wair.sim.scenario import Scenario
from wair.sim.scenario_file import read_reference_csv, scenario_from_dict, toml_text
from wair.sim.sweep import grid

KNOTS = ((0.0, 0.2), (0.1, 0.2), (0.2, 0.4))  # 0.2 m/s, then up to 0.4 m/s at 2 m/s^2


def _bits(s: Scenario) -> list:
    """Every number of ``s``, as the bytes of its float (so -0.0 != 0.0 and NaN == NaN)."""
    leaves = json.loads(json.dumps(dataclasses.asdict(s), default=list, allow_nan=True))

    def flat(v):
        if isinstance(v, dict):
            return [(k, x) for k in sorted(v) for x in flat(v[k])]
        if isinstance(v, list):
            return [x for e in v for x in flat(e)]
        return [np.float64(v).tobytes() if isinstance(v, float) else v]

    return flat(leaves)


def test_to_toml_and_back_is_exact(tmp_path: Path) -> None:
    s = Scenario(
        mu=0.1 + 0.2, xdot0=0.123456789012345, relinearise_dlambda=math.inf, horizon=7,
        push_force=(1e-3, 0.1 + 0.2, -5.0), reference_knots=((0, 0.2), (1 / 3, 0.25), (2.5, -0.1)),
        params={"mass": 9.123456789012345, "inertia": (np.diag([0.11, 0.12, 0.13]) + 1e-17).tolist()},
        linearise_about="state", qp_form="sparse",
    )  # fmt: skip
    s.to_toml(tmp_path / "s.toml")
    back = Scenario.from_toml(tmp_path / "s.toml")
    assert back == s and _bits(back) == _bits(s)
    assert back.relinearise_dlambda == math.inf and back.horizon == 7 and isinstance(back.horizon, int)
    table = Scenario(reference_table=((0.0, 0.0, 0.2), (0.7, 0.1 + 0.2, 1 / 7)), duration=1.0)
    table.to_toml(tmp_path / "t.toml")
    assert Scenario.from_toml(tmp_path / "t.toml") == table
    assert Scenario.from_toml(_write(tmp_path, toml_text(Scenario()), "d.toml")) == Scenario()


def _write(folder: Path, text: str, name: str = "s.toml") -> Path:
    path = folder / name
    path.write_text(text)
    return path


def test_a_partial_file_overrides_only_what_it_names(tmp_path: Path) -> None:
    path = _write(
        tmp_path, "mu = 0.7\nduration = 2\nreference_knots = [[0, 0.2], [1, 0.3]]\n[params]\nmass = 9\n"
    )
    s = Scenario.from_toml(path)
    assert s == Scenario(mu=0.7, duration=2.0, reference_knots=((0.0, 0.2), (1.0, 0.3)), params={"mass": 9.0})
    assert s.replace(mu=0.5, duration=10.0, reference_knots=(), params={}) == Scenario()
    assert s.xdot0 is None and s.initial_speed == 0.2


def test_the_text_and_dict_forms_agree_with_the_file(tmp_path: Path) -> None:
    s = Scenario(slope_deg=33.0, reference_knots=KNOTS)
    assert scenario_from_dict(Scenario, tomllib.loads(toml_text(s))) == s


@pytest.mark.parametrize(
    ("text", "named"),
    [
        ("slope = 40\n", "unknown key 'slope'"),
        ("[reference]\nknots = [[0, 0.2]]\n", "unknown table [reference]"),
        ("mu = 'high'\n", "mu: expected a finite number"),
        ("mu = true\n", "mu: expected a finite number"),
        ("horizon = 5.5\n", "horizon: expected an integer"),
        ("mu = -1\n", "mu: expected a value > 0"),
        ("slope_deg = 91\n", "slope_deg: expected a value <= 90"),
        ("discretisation = 'rk'\n", "discretisation: expected one of"),
        ("push_force = [1, 2]\n", "push_force: expected three forces"),
        ("[params]\nmas = 9\n", "params: unknown HuskyParams field(s) ['mas']"),
        ("[params]\nmass = true\n", "[params] mass: expected a number or a matrix"),
        ("[params]\ninertia = [[1, 2], [3]]\n", "[params] inertia: expected a number or a matrix"),
        ("[params]\nmass = -9\n", "HuskyParams.mass: expected a positive value"),
        ("reference_knots = [[1, 0.2]]\n", "reference_knots: row 1: expected the profile to start at t = 0"),
        ("reference_knots = [[0, 0.2], [0, 0.3]]\n", "reference_knots: row 2: t = 0.0 s is not after"),
        ("reference_knots = [[0, 0.2], [2, 0.3], [1, 0.3]]\n", "reference_knots: row 3: t = 1.0 s"),
        ("reference_knots = [[0, 0.2, 1]]\n", "reference_knots: row 1: expected 2 numbers (t, v)"),
        ("reference_knots = [[0, nan]]\n", "reference_knots: row 1: expected finite numbers"),
        ("reference_knots = [[0, 0.2], [1, 20]]\n", "reference_knots: row 2: v = 20.0 m/s beyond 10"),
        ("reference_knots = [[0, 0.2], [5e-324, 0.4]]\n", "reference_knots: times too close"),
        ("reference_knots = 0.2\n", "reference_knots: expected a list of (t, v) rows"),
        (
            "reference_knots = [[0, 0.2]]\nv_final = 0.5\n",
            "v_final: the step is not used",
        ),
        ("reference_knots = [[0, 0.2]]\nreference_table = [[0, 0, 0.2]]\n", "expected one reference profile"),
        ("reference_table = [[0, 0.5, 0.2]]\n", "reference_table: row 1: x = 0.5 m, expected the initial"),
        ("reference_table = [[0, 0, 0.2], [1, 0.2, inf]]\n", "reference_table: row 2: expected finite"),
        ("reference_csv = 3\n", "reference_csv: expected the path of a CSV file"),
        ("reference_csv = 'p.csv'\nreference_knots = [[0, 0.2]]\n", "expected one reference profile"),
        ("reference_csv = 'none.csv'\n", "none.csv: expected a readable CSV of t,x,xdot"),
        ("mu = \n", "expected a readable TOML scenario file"),
    ],
)
def test_bad_files_are_refused_naming_the_file_and_the_key(tmp_path: Path, text: str, named: str) -> None:
    path = _write(tmp_path, text, "bad.toml")
    with pytest.raises(ValueError) as e:
        Scenario.from_toml(path)
    assert str(path) in str(e.value) and named in str(e.value), str(e.value)


@pytest.mark.parametrize(
    ("rows", "named"),
    [
        ("t,x,v\n0,0,0.2\n", "line 1: expected the header t,x,xdot, got 't,x,v'"),
        ("", "line 1: expected the header t,x,xdot"),
        ("t,x,xdot\n", "expected rows t,x,xdot after the header"),
        (
            "t,x,xdot\n0,0,0.2\n1,0.2,0.2\n0.5,0.3,0.2\n",
            "line 4: t = 0.5 s is not after the previous row's 1.0",
        ),
        ("t,x,xdot\n0,0,0.2\nnan,0.2,0.2\n", "line 3: expected finite numbers"),
        ("t,x,xdot\n0,0,0.2\n1,0.2,NaN\n", "line 3: expected finite numbers"),
        ("t,x,xdot\n0,0,0.2\n1,a,0.2\n", "line 3: expected three numbers t,x,xdot, got '1,a,0.2'"),
        ("t,x,xdot\n0,0,0.2\n\n1,0.2\n", "line 4: expected 3 numbers (t, x, xdot)"),
        ("t,x,xdot\n0.1,0,0.2\n", "line 2: expected the profile to start at t = 0"),
        ("t,x,xdot\n0,0.3,0.2\n", "reference_table: row 1: x = 0.3 m, expected the initial COM position"),
    ],
)
def test_bad_csv_tables_are_refused_naming_the_files_and_the_line(
    tmp_path: Path, rows: str, named: str
) -> None:
    (tmp_path / "p.csv").write_text(rows)
    path = _write(tmp_path, "reference_csv = 'p.csv'\n")
    with pytest.raises(ValueError) as e:
        Scenario.from_toml(path)
    message = str(e.value)
    assert str(path) in message and "reference_csv" in message and "p.csv" in message and named in message


def test_a_csv_is_read_beside_its_toml_and_recorded_as_values(tmp_path: Path, monkeypatch) -> None:
    folder = tmp_path / "climb"
    folder.mkdir()
    (folder / "p.csv").write_text("\ufeff t , x , xdot \n0,0,0.2\n0.25,0.05,0.2\n\n0.5,0.125,0.4\n")
    path = _write(folder, "duration = 0.3\nreference_csv = 'p.csv'\n")
    monkeypatch.chdir(tmp_path)  # the CSV's path is the TOML file's folder's, not the working folder's
    s = Scenario.from_toml(path)
    table = ((0.0, 0.0, 0.2), (0.25, 0.05, 0.2), (0.5, 0.125, 0.4))
    assert s.reference_table == read_reference_csv(folder / "p.csv") == table
    assert "reference_table = [" in toml_text(s) and "p.csv" not in toml_text(s)


def _knots_by_hand(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``KNOTS`` integrated by hand, x (m): 0.2 t; 0.02 + 0.2 u + u^2 (u = t - 0.1); 0.05 + 0.4 (t - 0.2)."""
    u = t - 0.1
    x = np.select([t <= 0.1, t <= 0.2], [0.2 * t, 0.02 + 0.2 * u + u**2], 0.05 + 0.4 * (t - 0.2))
    v = np.select([t <= 0.1, t <= 0.2], [0.2 + 0 * t, 0.2 + 2.0 * u], 0.4 + 0 * t)
    return x, v


def test_a_knot_profile_is_the_integral_of_its_velocity() -> None:
    t = np.linspace(0.0, 3.0, 301)
    x, v = Scenario(reference_knots=KNOTS, x0=1.5).reference(t)
    hx, hv = _knots_by_hand(t)
    np.testing.assert_allclose(x, 1.5 + hx, rtol=0, atol=1e-14)
    np.testing.assert_allclose(v, hv, rtol=0, atol=1e-14)
    rng = np.random.default_rng(3)
    knots = np.column_stack(
        [np.concatenate([[0], np.cumsum(rng.uniform(0.05, 1, 9))]), rng.uniform(-1, 1, 10)]
    )
    s = Scenario(reference_knots=knots, x0=-0.25)
    for when in rng.uniform(0, knots[-1, 0] + 1, 20):  # an independent integral of the velocity
        x, v = s.reference(when)
        speed = lambda u: np.interp(u, knots[:, 0], knots[:, 1])  # noqa: E731
        assert abs(x - (-0.25 + quad(speed, 0, when, points=knots[:, 0], limit=200)[0])) < 1e-12
        assert abs(v - speed(when)) < 1e-14


def test_a_vlip_run_follows_the_knots_and_the_table(tmp_path: Path) -> None:
    run = wair.simulate(Scenario(reference_knots=KNOTS, duration=0.4))
    hx, hv = _knots_by_hand(run.log["t"])
    np.testing.assert_allclose(run.log["x_ref"], hx, rtol=0, atol=1e-14)
    np.testing.assert_allclose(run.log["xdot_ref"], hv, rtol=0, atol=1e-14)
    assert run.log["xdot"][0] == 0.2 and run.summary["success"]
    table = ((0.0, 0.0, 0.2), (0.15, 0.03, 0.2), (0.2, 0.045, 0.4))
    run = wair.simulate(Scenario(reference_table=table, duration=0.3))
    t = run.log["t"]
    tk, xk, vk = np.array(table).T
    after = np.where(t > 0.2, 0.4 * (t - 0.2), 0.0)  # past the last row: its velocity held
    np.testing.assert_array_equal(run.log["x_ref"], np.interp(t, tk, xk) + after)
    np.testing.assert_array_equal(run.log["xdot_ref"], np.interp(t, tk, vk))


def test_the_hrom_loops_and_the_hrom_mpc_use_the_profile() -> None:
    s = Scenario(reference_knots=KNOTS, duration=0.15)
    hx, hv = _knots_by_hand(s.dt * np.arange(s.steps + s.horizon + 1))
    run = run_hrom(s, compare_vlip=False)
    np.testing.assert_allclose(run.log["x_ref"], hx[: s.steps], rtol=0, atol=1e-14)
    loop = MpcLoop(s, HromSettings(controller="hrom-mpc"))
    along = loop.r_ws[:, 0]  # the slope's x axis in the world
    np.testing.assert_allclose(loop.refs[:, 0:3] @ along, hx, rtol=0, atol=1e-14)
    np.testing.assert_allclose(loop.refs[:, 6:9] @ along, hv, rtol=0, atol=1e-14)


def _same_log(a: dict, b: dict) -> bool:
    """Equal logs bit for bit, but for the wall-clock columns."""
    return a.keys() == b.keys() and all(
        np.array_equal(a[c], b[c]) if a[c].dtype == object else np.array_equal(a[c], b[c], equal_nan=True)
        for c in a
        if not c.endswith("_us")
    )


@pytest.mark.parametrize("profile", ["knots", "csv"])
def test_a_profile_run_reloads_and_reruns_bit_for_bit(tmp_path: Path, profile: str) -> None:
    (tmp_path / "p.csv").write_text("t,x,xdot\n0,0,0.2\n0.1,0.02,0.3\n0.2,0.05,0.1\n")
    key = (
        "reference_knots = [[0, 0.2], [0.1, 0.2], [0.2, 0.4]]"
        if profile == "knots"
        else "reference_csv = 'p.csv'"
    )
    scenario = Scenario.from_toml(_write(tmp_path, f"duration = 0.3\nmu = 0.6\n{key}\n"))
    run = wair.simulate(scenario)
    out = tmp_path / "out"
    out.mkdir()
    write_run(run, out, figures=False)
    (tmp_path / "p.csv").unlink()  # the record holds the values, not the file
    loaded = wair.load(out)
    assert loaded.scenario == scenario and _bits(loaded.scenario) == _bits(scenario)
    assert _same_log(wair.simulate(loaded.scenario).log, run.log)


class _Ramp(Scenario):
    """A user's reference: a ramp of the speed from 0.25 m/s at 0.5 m/s^2."""

    def reference(self, t):
        t = np.asarray(t, dtype=float)
        return self.x0 + 0.25 * t + 0.25 * t**2, 0.25 + 0.5 * t


@dataclasses.dataclass(frozen=True)
class _Labelled(Scenario):
    """A user's subclass with a field of its own."""

    label: str = "nominal"


def test_a_subclass_is_kept_and_its_reference_used(tmp_path: Path) -> None:
    run = wair.simulate(_Ramp(), duration=0.2, mu=0.6)
    assert type(run.scenario) is _Ramp and run.scenario.mu == 0.6
    t = run.log["t"]
    np.testing.assert_array_equal(run.log["x_ref"], 0.25 * t + 0.25 * t**2)
    np.testing.assert_array_equal(run.log["xdot_ref"], 0.25 + 0.5 * t)
    assert run.log["xdot"][0] == 0.25  # it starts on its reference
    scenarios, _ = grid(_Ramp(duration=0.1), "vlip", [30.0, 40.0], [0.5])
    assert [type(s) for s in scenarios] == [_Ramp, _Ramp]
    with pytest.raises(ValueError, match=r"unknown scenario field\(s\) \['label'\]"):
        _Ramp().replace(label="x")
    s = _Labelled(label='steep "one"\n', slope_deg=50.0)
    s.to_toml(tmp_path / "l.toml")
    assert _Labelled.from_toml(tmp_path / "l.toml") == s and s.replace(mu=0.4).label == s.label
    with pytest.raises(ValueError, match="unknown key 'label'"):
        Scenario.from_toml(tmp_path / "l.toml")


def test_a_table_far_from_any_slope_is_refused():
    from wair.sim.reference import POSITION_MAX

    with pytest.raises(ValueError, match=r"reference_table: row 2: x = 1e\+300 m beyond"):
        Scenario(reference_table=((0.0, 0.0, 0.2), (1.0, 1e300, 0.2)))
    Scenario(reference_table=((0.0, 0.0, 0.2), (1.0, POSITION_MAX, 0.2)))  # at the bound: taken


def test_a_subclass_keeps_its_own_field_types():
    import dataclasses

    @dataclasses.dataclass(frozen=True)
    class Flagged(Scenario):
        flag: bool = False
        n: int = 3

    s = Flagged(flag=True)
    assert s.flag is True and type(s.n) is int and type(s.horizon) is int and type(s.mu) is float
