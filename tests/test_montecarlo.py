"""Monte Carlo robustness studies: the spec and its refusals, the seeds (the same table whatever
computes it), the sensor and model hooks of the HROM loops, resuming a killed study, the outputs
and the command's exit codes (``wair.sim.uncertainty``, ``wair.sim.sensor``, ``wair.sim.engine``,
``wair.sim.montecarlo``, ``wair.report.montecarlo``, ``wair montecarlo``)."""

from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from wair.cli import command as cli
from wair.control.hrom import HromSettings
from wair.report.montecarlo import wilson_interval
from wair.sim import montecarlo, uncertainty
from wair.sim.engine import Engine
from wair.sim.hrom_loop import HromLoop, drive
from wair.sim.hrom_mpc import MpcLoop
from wair.sim.scenario import Scenario
from wair.sim.sensor import Sensor

#: A small study: short climbs, every kind of factor, two runs a chunk.
SPEC = """\
[scenario]
duration = 0.3
[study]
chunk_runs = 2
[factors]
mass = { dist = "normal", mean = 8.0, std = 0.3, low = 7.5, high = 8.5 }
mu = { dist = "uniform", low = 0.5, high = 0.6 }
inertia_scale = 1.1
noise_position = 0.001
delay_steps = { dist = "uniform", low = 0, high = 2 }
push_time = { dist = "uniform", low = 0.05, high = 0.2 }
push_size = { dist = "uniform", low = 0.0, high = 30.0 }
push_direction = { dist = "uniform", low = -180.0, high = 180.0 }
"""


def _spec(tmp_path: Path, text: str = SPEC, name: str = "mc.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _study(text: str = SPEC, plant: str = "hrom", controller: str = "vlip") -> uncertainty.Study:
    import tomllib

    return uncertainty.study(tomllib.loads(text), plant, controller)


def _files(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


# ---------------------------------------------------------------------------------- the spec
def test_the_default_spec_is_the_papers_climb_with_modest_uncertainties() -> None:
    s = uncertainty.study(uncertainty.read_spec(None))
    assert (s.scenario.slope_deg, s.scenario.mu, s.scenario.duration) == (40.0, 0.5, 10.0)
    assert s.plant == "hrom" and s.controller_model == "nominal"
    assert s.distributions["mass"].to_dict() == {
        "dist": "normal",
        "mean": 8.0,
        "std": 0.2,
        "low": 7.4,
        "high": 8.6,
    }
    vlip = uncertainty.study(uncertainty.read_spec(None, "vlip"), "vlip")
    assert list(vlip.distributions) == ["mass", "mu", "thrust_limit"] and vlip.controller_model == "sampled"
    mujoco = uncertainty.study(uncertainty.read_spec(None, "mujoco"), "mujoco")
    assert "fan_time_constant" in mujoco.distributions


F = "[factors]\n"
S = "[study]\n"


def test_the_readme_gives_the_default_spec_as_it_is() -> None:
    import re

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    block = re.search(r"```toml\n(.*?)```", text[text.index("## Monte Carlo robustness") :], re.S)
    assert block.group(1) == uncertainty.DEFAULT_SPEC


@pytest.mark.parametrize(
    ("text", "plant", "needle"),
    [("[factorz]\n", "hrom", "unknown table [factorz]"),
     (F + "mas = 8.0", "hrom", "factors.mas: unknown factor"),
     (F + "mass = { dist = 'normal', mean = 8.0, sdt = 0.1 }", "hrom", "factors.mass: unknown key 'sdt'"),
     (F + "mass = { dist = 'normal', mean = 8.0 }", "hrom", "factors.mass.std: missing"),
     (F + "mass = { dist = 'normal', mean = 8.0, std = -1 }", "hrom", "factors.mass.std: expected"),
     (F + "mass = { dist = 'gamma', low = 1 }", "hrom", "factors.mass.dist: expected one of"),
     (F + "mu = { dist = 'uniform', low = 0.6, high = 0.4 }", "hrom", "factors.mu.high: expected a value >="),
     (F + "mass = -3.0", "hrom", "factors.mass: expected a number in [1, 100] kg, got -3.0"),
     (F + "mass = { dist = 'normal', mean = 9.0, std = 1, high = 8.5 }", "hrom", "factors.mass.mean"),
     (F + "delay_steps = 1.5", "hrom", "factors.delay_steps: expected a whole number"),
     (F + "mass = 'heavy'", "hrom", "factors.mass: expected a number"),
     (F + "fan_time_constant = 0.05", "hrom", "factors.fan_time_constant: --plant hrom has no fan lag"),
     (F + "noise_position = 0.01", "vlip", "factors.noise_position: --plant vlip has no state estimate"),
     (F + "delay_steps = 1", "vlip", "factors.delay_steps: --plant vlip has no state estimate"),
     (F + "inertia_scale = 1.1", "vlip", "factors.inertia_scale: --plant vlip has no body"),
     (S + "controller_model = 'nominal'", "vlip", "study.controller_model: the VLIP plant's one model"),
     (S + "controller_model = 'oracle'", "hrom", "study.controller_model: expected 'nominal' or"),
     (S + "chunk_runs = 0", "hrom", "study.chunk_runs: expected an integer"),
     (S + "chunks = 3", "hrom", "study.chunks: unknown key"),
     ("[scenario]\nslope = 30.0", "hrom", "scenario.slope: unknown Scenario field"),
     ("[scenario]\nslope_deg = 95.0", "hrom", "scenario.slope_deg: expected a value <= 90"),
     (F + "delay_steps = 1\ndelay_s = 0.01", "hrom", "factors.delay_s: give the delay once"),
     (F + "push_direction = 90.0", "hrom", "factors.push_direction: a push's direction needs its size"),
     ("[scenario]\nparams = { leg_mass = 0.3 }\n" + F + "mass = { dist = 'uniform', low = 1.0, high = 8.0 }",
      "hrom", "factors.mass: at 1 the scenario is refused: HuskyParams.leg_mass")],
)  # fmt: skip
def test_a_bad_spec_is_refused_naming_the_file_and_the_key(text: str, plant: str, needle: str) -> None:
    import tomllib

    with pytest.raises(ValueError) as err:
        uncertainty.study(tomllib.loads(text), plant, where="mc.toml")
    assert str(err.value).startswith("mc.toml: ") and needle in str(err.value), str(err.value)


def test_a_spec_that_is_not_toml_is_refused_naming_the_file(tmp_path) -> None:
    with pytest.raises(ValueError, match=r"bad\.toml: expected a readable TOML spec"):
        uncertainty.read_spec(_spec(tmp_path, "mass = = 3", "bad.toml"))


def test_each_factor_draws_from_its_own_child_of_the_runs_seed() -> None:
    """Run i, factor j: SeedSequence(seed).spawn(..)[i].spawn(..)[j] (numpy's own spawn, an
    independent reference), so a factor's samples do not move when another factor changes."""
    s = _study()
    j = list(uncertainty.FACTORS).index("mass")
    for i in (0, 5):
        child = np.random.SeedSequence(11).spawn(i + 1)[i].spawn(j + 1)[j]
        expected = min(max(8.0 + 0.3 * np.random.default_rng(child).standard_normal(), 7.5), 8.5)
        assert s.draw(11, i)["mass"] == expected
    other = _study(SPEC.replace("low = 0.5, high = 0.6", "low = 0.3, high = 0.4"))
    assert [other.draw(11, i)["mass"] for i in range(4)] == [s.draw(11, i)["mass"] for i in range(4)]
    assert s.draw(11, 0) != s.draw(12, 0) and s.draw(11, 0) != s.draw(11, 1)


def test_a_sample_is_the_world_the_run_has() -> None:
    s = _study()
    values, world = s.sample(0, 1)
    p = world.scenario.husky_params()
    assert p.mass == values["mass"] and world.scenario.mu == values["mu"]
    np.testing.assert_allclose(p.inertia, 1.1 * Scenario().husky_params().inertia, rtol=1e-15)
    az = np.radians(values["push_direction"])
    np.testing.assert_allclose(
        world.scenario.push_force, values["push_size"] * np.array([np.cos(az), np.sin(az), 0.0])
    )
    assert world.model == s.scenario  # the controller's: the nominal climb
    assert world.sensor.delay_steps == values["delay_steps"] and world.sensor.position_std == 0.001
    offset = _study("[factors]\ncom_offset_x = 0.01\n").world({"com_offset_x": 0.01}).scenario.husky_params()
    np.testing.assert_allclose(offset.hip_offsets[:, 0], Scenario().husky_params().hip_offsets[:, 0] - 0.01)


def test_wilson_interval_against_published_values() -> None:
    """Wilson (1927) 95 % intervals, as tabulated by Newcombe (1998): 0/10, 5/10, 50/100."""
    np.testing.assert_allclose(wilson_interval(0, 10), (0.0, 0.2775), atol=5e-5)
    np.testing.assert_allclose(wilson_interval(5, 10), (0.2366, 0.7634), atol=5e-5)
    np.testing.assert_allclose(wilson_interval(50, 100), (0.4038, 0.5962), atol=5e-5)
    with pytest.raises(ValueError, match="successes, runs"):
        wilson_interval(3, 0)


# ---------------------------------------------------------------------------------- the sensor hook
def test_a_sensor_reads_the_state_of_delay_steps_ago_plus_its_seeded_noise() -> None:
    states = [np.full(12, float(k)) for k in range(6)]
    late = Sensor(delay_steps=2).readings()
    assert [late.observe(x)[0] for x in states] == [0.0, 0.0, 0.0, 1.0, 2.0, 3.0]
    assert late.restart(states[5])[0] == 5.0 and late.observe(states[0])[0] == 5.0
    noisy = Sensor(position_std=0.1, rate_std=0.2, seed=4)
    draws = np.array([noisy.readings().observe(np.zeros(12)) for _ in range(2)])
    assert np.array_equal(draws[0], draws[1])  # the same seed, the same noise
    one = noisy.readings()
    noise = np.array([one.observe(np.zeros(12)) for _ in range(4000)])
    np.testing.assert_allclose(noise.std(axis=0), np.repeat([0.1, 0.0, 0.0, 0.2], 3), rtol=0.05)
    for bad, needle in (({"delay_steps": -1}, "delay_steps"), ({"rate_std": float("nan")}, "rate_std")):
        with pytest.raises(ValueError, match=needle):
            Sensor(**bad)


def _recorded(loop: HromLoop) -> tuple[list, list]:
    """Wrap ``loop.decide``: (the state it is given, the plant's state then) per step."""
    seen, true, decide = [], [], loop.decide

    def recording(k, xv, x):
        seen.append(x)
        true.append(loop.x)
        return decide(k, xv, x)

    loop.decide = recording
    return seen, true


@pytest.mark.parametrize("loop_class", [HromLoop, MpcLoop])
def test_the_controller_sees_the_delayed_state_and_the_plant_keeps_its_own(loop_class) -> None:
    """With a delay of 3 steps the controller decides from the plant's state of 3 steps before,
    while the plant integrates on from its own state: every step starts from where the last ended."""
    s = Scenario(duration=0.2)
    loop = loop_class(s, HromSettings(controller="hrom-mpc" if loop_class is MpcLoop else "vlip"), None,
                      Sensor(delay_steps=3))  # fmt: skip
    seen, true = _recorded(loop)
    starts, ends, integrate = [], [], loop.plant.integrate

    def integrating(x, *args):
        starts.append(x)
        ends.append(integrate(x, *args))
        return ends[-1]

    loop.plant.integrate = integrating
    drive(loop)
    for k in range(4, s.steps):
        assert seen[k] is true[k - 3]
    assert all(start is end for start, end in zip(starts[1:], ends[:-1], strict=True))
    assert not np.array_equal(seen[10], true[10])


def test_noise_changes_what_the_controller_sees_not_the_plants_chain() -> None:
    s, settings = Scenario(duration=0.5), HromSettings()
    sensor = Sensor(position_std=1e-3, attitude_std=2e-3, velocity_std=3e-3, rate_std=4e-3, seed=9)
    loop = HromLoop(s, settings, None, sensor)
    seen, true = _recorded(loop)
    result = drive(loop)
    error = np.array([a - b for a, b in zip(seen[1:], true[1:], strict=True)])
    np.testing.assert_allclose(
        error.reshape(len(error), 4, 3).std(axis=(0, 2)), [1e-3, 2e-3, 3e-3, 4e-3], rtol=0.2
    )
    again = drive(HromLoop(s, settings, None, sensor))
    assert np.array_equal(result.log["x"], again.log["x"])  # seeded: the same run
    plain = drive(HromLoop(s, settings)).log
    assert not np.array_equal(result.log["x"], plain["x"])


def test_a_model_equal_to_the_world_changes_nothing_and_a_perfect_sensor_passes_the_state() -> None:
    """A controller's model equal to the world gives the run without one, to the bit; a sensor of
    no delay and no noise hands the controller the plant's very state objects."""
    s, settings = Scenario(duration=0.3), HromSettings()
    plain = drive(HromLoop(s, settings)).log
    log = drive(HromLoop(s, settings, s)).log
    for name, column in plain.items():
        if column.dtype == object:
            assert column.tolist() == log[name].tolist(), name
        elif not name.endswith("_us"):
            assert np.array_equal(log[name], column, equal_nan=True), name
    loop = HromLoop(Scenario(duration=0.1), settings, None, Sensor())
    seen, true = _recorded(loop)
    drive(loop)
    assert all(a is b for a, b in zip(seen[1:], true[1:], strict=True)) and len(seen) == 10


def test_the_world_not_as_modelled_weaker_fans_and_a_slipperier_ground() -> None:
    """Fans of 15 N under a controller designed for 30 N give at most 15 N (it asks for more);
    ground of mu 0.225 under a controller designed for 0.25 (whose feet then push on the edge of
    their friction cones) fails on friction, where a controller that knows it does not."""
    nominal, settings = Scenario(duration=0.3), HromSettings()
    weak = nominal.replace(params={"thruster_max_thrust": 15.0})
    norms = [f"thrust_{leg}_norm" for leg in ("FR", "HR", "FL", "HL")]
    asked = drive(HromLoop(nominal, settings)).log
    got = drive(HromLoop(weak, settings, nominal)).log
    assert max(asked[n].max() for n in norms) > 17.0 and max(got[n].max() for n in norms) <= 15.0 * (1 + 1e-9)
    designed = nominal.replace(mu=0.25)
    slippery = nominal.replace(mu=0.225)
    loop = drive(HromLoop(slippery, settings, designed))
    from wair.sim.summary import hrom_summary

    fooled = hrom_summary(slippery, settings, loop, slippery.husky_params())
    knows = hrom_summary(slippery, settings, drive(HromLoop(slippery, settings)), slippery.husky_params())
    assert fooled["failure"]["constraint"] == "friction" and fooled["failure"]["time_s"] < 0.1
    assert knows["checks"]["friction"]["violation_steps"] == 0


def test_the_mujoco_loops_take_the_sensor_too() -> None:
    from wair.sim.mujoco_loop import MujocoLoop

    loop = MujocoLoop(Scenario(duration=0.1), HromSettings(), None, Sensor(delay_steps=2))
    seen, true = _recorded(loop)
    drive(loop)
    assert all(seen[k] is true[k - 2] for k in range(3, len(seen)))


# ---------------------------------------------------------------------------------- the engine and seeds
def _same_table(a: list[dict], b: list[dict]) -> None:
    """Equal rows, every value to the bit (NaN-free: a missing value is None)."""
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert x == y, {k: (x[k], y[k]) for k in x if x[k] != y[k]}


def test_the_same_seed_gives_the_same_table_on_one_or_two_workers_or_a_cluster(tmp_path) -> None:
    """Here (1 worker), a local cluster of 2, and an existing cluster given by its address."""
    from distributed import LocalCluster

    spec = _spec(tmp_path)
    tables = []
    for workers in ("1", "2"):
        out = tmp_path / f"w{workers}"
        args = ["montecarlo", "--runs", "5", "--spec", str(spec), "--seed", "3", "--workers", workers]
        assert cli.main([*args, "--out", str(out)]) == 0
        tables.append(pq.read_table(out / "runs.parquet"))
    assert tables[0].schema.equals(tables[1].schema) and tables[0].num_rows == 5
    _same_table(tables[0].to_pylist(), tables[1].to_pylist())
    rows = []
    with LocalCluster(
        n_workers=1, threads_per_worker=1, dashboard_address=":0", silence_logs=logging.ERROR
    ) as cluster:
        with Engine(scheduler=cluster.scheduler_address) as engine:
            assert montecarlo.run_study(_study(), 5, 3, lambda k, r: rows.extend(r), engine=engine) == 5
    _same_table(sorted(rows, key=lambda r: r["run"]), tables[0].to_pylist())
    other = []
    montecarlo.run_study(_study(), 2, 4, lambda k, r: other.extend(r))
    assert other != tables[0].to_pylist()[:2]


def test_a_run_whose_world_is_refused_is_a_failure_of_its_own_not_the_end_of_the_study(monkeypatch) -> None:
    study, closed_loop = _study(), montecarlo.closed_loop_summary

    def refuse_run_1(s, seed, index):
        if index == 1:
            raise ValueError("params: a world no one can build")
        return closed_loop(s, seed, index)

    monkeypatch.setattr(montecarlo, "closed_loop_summary", refuse_run_1)
    rows = []
    montecarlo.run_study(study, 2, 0, lambda k, r: rows.extend(r))
    assert rows[0]["success"] is True or rows[0]["failure_constraint"] != montecarlo.ERROR
    bad = rows[1]
    assert (
        bad["failure_constraint"] == "error" and bad["failure_reason"] == "params: a world no one can build"
    )
    assert (
        bad["success"] is False
        and bad["mass"] == study.draw(0, 1)["mass"]
        and bad["thrust_mean_total_N"] is None
    )
    assert list(bad) == list(montecarlo.columns(study))


def test_the_engine_refuses_both_a_cluster_and_workers_and_an_unreachable_scheduler(monkeypatch) -> None:
    from wair.sim import engine

    with pytest.raises(ValueError, match="workers: a cluster at a scheduler's address has its own workers"):
        Engine(workers=2, scheduler="tcp://127.0.0.1:8786")
    with pytest.raises(ValueError, match="workers: expected an integer >= 1"):
        Engine(workers=0)
    monkeypatch.setattr(engine, "CONNECT_TIMEOUT_S", 1.0)
    with pytest.raises(OSError, match="cannot reach the scheduler at tcp://127.0.0.1:9"):
        with Engine(scheduler="tcp://127.0.0.1:9"):
            pass


# ---------------------------------------------------------------------------------- resume and outputs
def _chunks(out: Path) -> list[Path]:
    return sorted((out.parent / f".{out.name}.wair-runs").glob("chunk-*.parquet"))


def test_a_killed_study_resumes_without_computing_its_finished_chunks_again(
    tmp_path, monkeypatch, capsys
) -> None:
    spec = _spec(
        tmp_path, SPEC.replace("duration = 0.3", "duration = 1.0").replace("chunk_runs = 2", "chunk_runs = 1")
    )
    out = tmp_path / "mc"
    args = ["montecarlo", "--runs", "12", "--spec", str(spec), "--workers", "1", "--out", str(out)]
    p = subprocess.Popen([sys.executable, "-m", "wair.cli", *args], stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while len(_chunks(out)) < 3 and time.monotonic() < deadline:
            assert p.poll() is None, "the study ended before it could be killed"
            time.sleep(0.02)
        p.send_signal(signal.SIGKILL)
        p.wait()
    finally:
        if p.poll() is None:
            p.kill()
    kept = {c.name: c.stat().st_mtime_ns for c in _chunks(out)}
    assert len(kept) >= 3 and not (out / "runs.parquet").exists()
    computed = []
    run_sample = montecarlo.run_sample
    monkeypatch.setattr(montecarlo, "run_sample", lambda *a: computed.append(a[2]) or run_sample(*a))
    written = []
    from wair.report.chunks import ChunkStore

    original_write = ChunkStore.write
    monkeypatch.setattr(
        ChunkStore, "write", lambda self, k, rows: written.append(k) or original_write(self, k, rows)
    )
    capsys.readouterr()
    assert cli.main(args) == 0
    assert sorted(computed) == list(range(len(kept), 12))  # the finished runs were not run again
    assert sorted(written) == list(range(len(kept), 12))
    assert (
        f"resumed: {len(kept)} runs were done before; {12 - len(kept)} computed now"
        in capsys.readouterr().out
    )
    resumed = pq.read_table(out / "runs.parquet")
    clean = []
    monkeypatch.setattr(montecarlo, "run_sample", run_sample)
    montecarlo.run_study(_study(spec.read_text()), 12, 0, lambda k, r: clean.extend(r))
    _same_table(resumed.to_pylist(), clean)
    assert _files(tmp_path) == ["mc", "mc.toml"]  # the chunks, lock and staging folder are gone
    summary = json.loads((out / "summary.json").read_text())
    assert summary["timing"]["runs_resumed"] == len(kept) and summary["timing"]["runs_computed"] == 12 - len(
        kept
    )


def test_an_interrupted_study_keeps_its_chunks_and_another_study_discards_them(tmp_path, monkeypatch, capsys):
    from wair.report.chunks import ChunkStore

    spec, out = _spec(tmp_path), tmp_path / "mc"
    args = ["montecarlo", "--runs", "6", "--spec", str(spec), "--workers", "1", "--out", str(out)]
    original = ChunkStore.write

    def interrupt_after_two(self, k, rows):
        if k == 2:
            raise KeyboardInterrupt
        return original(self, k, rows)

    monkeypatch.setattr(ChunkStore, "write", interrupt_after_two)
    assert cli.main(args) == 130
    assert len(_chunks(out)) == 2 and not out.exists()
    monkeypatch.setattr(ChunkStore, "write", original)
    capsys.readouterr()
    assert cli.main([*args, "--seed", "1"]) == 0
    captured = capsys.readouterr()
    assert "discarding 2 finished chunks of another study" in captured.err
    assert "resumed" not in captured.out
    assert json.loads((out / "summary.json").read_text())["study"]["seed"] == 1


def test_the_outputs_of_a_study(tmp_path, capsys) -> None:
    out = tmp_path / "mc"
    assert cli.main(["montecarlo", "--runs", "6", "--spec", str(_spec(tmp_path)), "--out", str(out)]) == 0
    assert _files(out) == [".wair-output", "runs.parquet", "success_by_factor.png", "summary.json"]
    table = pq.read_table(out / "runs.parquet")
    names = table.column_names
    assert names[:2] == ["run", "mass"] and {
        "delay_steps",
        "push_size",
        "success",
        "failure_constraint",
    } <= set(names)
    assert str(table.schema.field("delay_steps").type) == "int64" and table.column("run").to_pylist() == list(
        range(6)
    )
    rows = table.to_pylist()
    summary = json.loads((out / "summary.json").read_text())
    successes = sum(r["success"] for r in rows)
    assert summary["success"]["successes"] == successes and summary["success"]["runs"] == 6
    assert summary["success"]["interval_95"] == pytest.approx(list(wilson_interval(successes, 6)))
    failed = [r["failure_constraint"] for r in rows if not r["success"]]
    assert summary["failures_by_constraint"] == {c: failed.count(c) for c in set(failed)}
    assert all((r["failure_time_s"] is None) == r["success"] for r in rows)
    cells = summary["success_by_factor"]["mass"]
    assert sum(c["runs"] for c in cells) == 6 and sum(c["successes"] for c in cells) == successes
    assert "inertia_scale" not in summary["success_by_factor"]  # fixed: not a factor that varies
    assert all(r["thrust_mean_total_N"] > 40.0 for r in rows)  # the fans carry the weight's share
    assert summary["study"]["seed"] == 0 and summary["spec"]["factors"]["inertia_scale"] == {
        "dist": "fixed",
        "value": 1.1,
    }
    assert summary["provenance"]["wair_version"] and "mass" in summary["study"]["factors_varied"]
    assert "runs succeeded" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("extra", "needle"),
    [(["--spec", "{bad}"], "--spec {bad}: factors.mass.std: expected"),
     (["--spec", "missing.toml"], "missing.toml: expected a readable TOML spec"),
     (["--plant", "vlip", "--spec", "{noise}"], "factors.noise_position: --plant vlip has no state estimate"),
     (["--plant", "vlip", "--controller", "hrom-mpc"], "--controller: expected vlip with --plant vlip"),
     (["--workers", "2", "--scheduler", "tcp://127.0.0.1:8786"], "workers: a cluster at a scheduler's"),
     (["--seed", "-1"], "--seed"),
     (["--runs", "0"], "--runs"),
     (["--runs", "2", "--warp"], "unrecognized arguments: --warp")],
)  # fmt: skip
def test_bad_input_exits_2_with_one_line_and_writes_nothing(
    tmp_path, monkeypatch, capsys, extra, needle
) -> None:
    monkeypatch.chdir(tmp_path)
    bad = _spec(tmp_path, "[factors]\nmass = { dist = 'normal', mean = 8.0, std = -1 }\n", "bad.toml")
    noise = _spec(tmp_path, "[factors]\nnoise_position = 0.01\n", "noise.toml")
    extra = [e.format(bad=bad, noise=noise) for e in extra]
    needle = needle.format(bad=bad)
    args = [
        "montecarlo",
        *([] if "--runs" in extra else ["--runs", "2"]),
        *extra,
        "--out",
        str(tmp_path / "o"),
    ]
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("wair montecarlo: error: ") and needle in err, err
    assert "Traceback" not in err and _files(tmp_path) == ["bad.toml", "noise.toml"]


def test_an_unreachable_scheduler_exits_2_with_one_line_for_either_command(
    tmp_path, monkeypatch, capsys
) -> None:
    from wair.sim import engine

    monkeypatch.setattr(engine, "CONNECT_TIMEOUT_S", 1.0)
    out = tmp_path / "o"
    for command in (["montecarlo", "--runs", "2"], ["sweep", "--slopes", "0", "--duration", "0.1"]):
        assert cli.main([*command, "--scheduler", "tcp://127.0.0.1:9", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--scheduler tcp://127.0.0.1:9: cannot reach the scheduler" in err
        assert os.listdir(tmp_path) == []


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX process groups")
def test_the_readme_recipe_dask_scheduler_and_dask_worker_then_scheduler_address(tmp_path) -> None:
    """``dask scheduler``, ``dask worker ADDRESS`` (separate processes, as on other machines),
    then ``wair montecarlo --scheduler ADDRESS``: the study runs there, the same table as here."""
    dask, file = str(Path(sys.executable).parent / "dask"), tmp_path / "scheduler.json"
    quiet = {"stderr": subprocess.DEVNULL, "start_new_session": True}
    scheduler = [dask, "scheduler", "--port", "0", "--no-dashboard", "--scheduler-file", str(file)]
    procs = [subprocess.Popen(scheduler, **quiet)]
    try:
        deadline = time.monotonic() + 60
        while not file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(file.read_text())["address"]
        worker = [dask, "worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard"]
        procs.append(subprocess.Popen(worker, **quiet))
        spec, there, here = _spec(tmp_path), tmp_path / "there", tmp_path / "here"
        args = ["montecarlo", "--runs", "3", "--spec", str(spec)]
        assert cli.main([*args, "--scheduler", address, "--out", str(there)]) == 0
        assert (
            json.loads((there / "summary.json").read_text())["timing"]["where"] == f"the cluster at {address}"
        )
    finally:
        for p in procs:
            os.killpg(p.pid, signal.SIGTERM)
            p.wait(30)
    assert cli.main([*args, "--workers", "1", "--out", str(here)]) == 0
    _same_table(
        pq.read_table(there / "runs.parquet").to_pylist(), pq.read_table(here / "runs.parquet").to_pylist()
    )
