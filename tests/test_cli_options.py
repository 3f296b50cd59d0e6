"""The command line's shared options: every default in ``--help``, progress lines in a log, and the
robot file (``--params``) and figure format on ``design`` and ``montecarlo``."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

import pytest

from wair.cli import command as cli
from wair.cli.options import HelpFormatter


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = cli.build_parser()
    (sub,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices


@pytest.mark.parametrize("command", list(cli.COMMANDS))
def test_help_shows_every_default(command):
    parser = _subparsers()[command]
    formatter = HelpFormatter(command)
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction) or not action.option_strings or action.required:
            continue
        text = formatter._get_help_string(action)
        flag = isinstance(action, argparse._StoreTrueAction)
        assert flag or "default" in text, f"{command} {action.option_strings[0]}: {text!r}"
    shown = parser.format_help()
    assert "%" not in shown.replace("%%", "")  # every help string formats


def test_help_renders_the_values_it_defaults_to():
    text = _subparsers()["simulate"].format_help().replace("\n", " ")
    text = " ".join(text.split())
    for needle in ("(default 40)", "(default 0.5)", "(default 5)", "(default 0.01)", "(default euler)",
                   "(default 0,0,0)", "(default out/sim)", "(default png)", "(default 110)"):  # fmt: skip
        assert needle in text, needle
    design = " ".join(_subparsers()["design"].format_help().split())
    assert "(default 0.3 0.5 1)" in design and "(default 0:90:5)" in design


def test_progress_is_a_line_a_tenth_in_a_log(tmp_path):
    out = tmp_path / "sim"
    args = ["simulate", "--duration", "1", "--no-figures", "--out", str(out)]
    p = subprocess.run([sys.executable, "-m", "wair.cli", *args], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    lines = p.stderr.splitlines()
    assert [line.split(" (")[0] for line in lines] == [f"vlip simulate: {10 * k}%" for k in range(1, 11)]
    assert lines[-1].startswith("vlip simulate: 100% (100/100) ") and lines[-1].endswith(" s")


def test_design_takes_the_robot_file_and_the_figure_format(tmp_path, capsys):
    heavy = tmp_path / "heavy.toml"
    heavy.write_text("[model]\nmass = 10.0\n")
    runs = {}
    for name, extra in (("nominal", []), ("heavy", ["--params", str(heavy)])):
        out = tmp_path / name
        argv = ["design", "--slopes", "40", "--mu", "0.5", "--deflection", "20", *extra,
                "--format", "svg", "--dpi", "72", "--out", str(out)]  # fmt: skip
        assert cli.main(argv) == 0
        assert (out / "design.svg").read_text().lstrip().startswith("<?xml")
        runs[name] = json.loads((out / "design.json").read_text())
    weight = {name: run["weight_N"] for name, run in runs.items()}
    total = {name: run["rows"][0]["min_total_thrust_N"] for name, run in runs.items()}
    assert weight["heavy"] == pytest.approx(weight["nominal"] * 10.0 / 8.0, rel=1e-12)
    assert total["heavy"] > total["nominal"] * 1.1, total
    capsys.readouterr()


def test_a_bad_robot_file_on_design_and_montecarlo_is_bad_input(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[model]\nmas = 10.0\n")
    for argv in (["design", "--slopes", "40"], ["montecarlo", "--runs", "2", "--workers", "1"]):
        out = tmp_path / argv[0]
        assert cli.main([*argv, "--params", str(bad), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--params" in err and "mas" in err, err
        assert not out.exists()


def test_montecarlo_takes_the_robot_file_and_the_figure_format(tmp_path, capsys):
    light = tmp_path / "light.toml"
    light.write_text("[model]\nmass = 7.5\n")
    spec = tmp_path / "mc.toml"
    factors = 'mu = {dist = "uniform", low = 0.5, high = 0.6}'
    spec.write_text(f"[scenario]\nduration = 0.3\n[study]\nchunk_runs = 2\n[factors]\n{factors}\n")
    out = tmp_path / "mc"
    argv = ["montecarlo", "--runs", "2", "--workers", "1", "--spec", str(spec), "--params", str(light),
            "--format", "pdf", "--out", str(out)]  # fmt: skip
    assert cli.main(argv) == 0
    assert (out / "success_by_factor.pdf").read_bytes().startswith(b"%PDF")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["spec"]["scenario"]["params"]["mass"] == 7.5, summary["spec"]
    capsys.readouterr()


def test_export_c_writes_the_export_atomically_and_refuses_a_bad_emitter(tmp_path, capsys):
    from wair.kernels.export import export_files

    out = tmp_path / "wair_c"
    assert cli.main(["export-c", str(out), "--emitter", "casadi"]) == 0
    files = export_files("casadi")
    written = sorted(
        str(p.relative_to(out)) for p in out.rglob("*") if p.is_file() and p.name != ".wair-output"
    )
    assert written == sorted(files) and all((out / name).read_bytes() == data for name, data in files.items())
    (out / "build").mkdir()  # the user's build folder survives a new export
    (out / "build" / "CMakeCache.txt").write_text("mine")
    assert cli.main(["export-c", str(out)]) == 0
    assert (out / "build" / "CMakeCache.txt").read_text() == "mine"
    assert (out / "include" / "wair" / "wair_sympy.h").is_file()
    assert not (out / "include" / "wair" / "wair_casadi.h").exists()
    capsys.readouterr()
    assert cli.main(["export-c", str(tmp_path / "x"), "--emitter", "numba"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--emitter" in err and not (tmp_path / "x").exists()


def _args(*argv: str) -> argparse.Namespace:
    return cli.build_parser().parse_args(list(argv))


def test_the_command_line_wins_over_the_scenario_file_which_wins_over_the_defaults(tmp_path):
    from wair.cli.options import run_scenario
    from wair.sim.scenario import Scenario

    climb = tmp_path / "climb.toml"
    climb.write_text("slope_deg = 30.0\nmu = 0.7\nduration = 2.0\nreference_knots = [[0, 0.2], [1, 0.3]]\n"
                     "[params]\nmass = 9.0\n")  # fmt: skip
    robot = tmp_path / "robot.toml"
    robot.write_text("[model]\nmass = 7.0\n")
    from_file = run_scenario(_args("simulate", "--scenario", str(climb)))
    assert from_file == Scenario.from_toml(climb) and from_file.slope_deg == 30.0 and from_file.mu == 0.7
    given = run_scenario(_args("simulate", "--scenario", str(climb), "--slope", "40", "--horizon", "7"))
    assert (given.slope_deg, given.mu, given.horizon, given.duration) == (40.0, 0.7, 7, 2.0)
    assert given.reference_knots == ((0.0, 0.2), (1.0, 0.3))
    robot_over = run_scenario(_args("simulate", "--scenario", str(climb), "--params", str(robot)))
    assert robot_over.params["mass"] == 7.0 and robot_over.husky_params().mass == 7.0
    plain = run_scenario(_args("simulate", "--slope", "40"))  # no file: every option, as before
    assert plain == Scenario()


def test_a_scenario_file_runs_end_to_end_and_its_errors_are_bad_input(tmp_path, capsys):
    climb = tmp_path / "climb.toml"
    climb.write_text("slope_deg = 30.0\nduration = 0.3\nreference_knots = [[0, 0.2], [0.2, 0.3]]\n")
    out = tmp_path / "sim"
    assert cli.main(["simulate", "--scenario", str(climb), "--no-figures", "--out", str(out)]) == 0
    inputs = json.loads((out / "summary.json").read_text())["inputs"]
    assert inputs["slope_deg"] == 30.0 and inputs["reference_knots"] == [[0.0, 0.2], [0.2, 0.3]]
    capsys.readouterr()
    climb.write_text("slope_dg = 30.0\n")
    for argv in (["simulate"], ["sweep", "--slopes", "30"], ["design"], ["montecarlo", "--runs", "1"]):
        target = tmp_path / argv[0]
        assert cli.main([*argv, "--scenario", str(climb), "--out", str(target)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--scenario" in err and "slope_dg" in err, err
        assert not target.exists()


def test_sweep_design_and_montecarlo_take_the_scenario_file(tmp_path, capsys):
    from wair.cli import montecarlo

    climb = tmp_path / "climb.toml"
    climb.write_text("mu = 0.8\nduration = 0.3\n[params]\nthruster_max_thrust = 25.0\n")
    out = tmp_path / "sweep"
    assert (
        cli.main(["sweep", "--slopes", "10", "--jobs", "1", "--scenario", str(climb), "--out", str(out)]) == 0
    )
    (row,) = json.loads((out / "sweep.json").read_text())
    assert row["inputs"]["mu"] == 0.8 and row["inputs"]["params"]["thruster_max_thrust"] == 25.0
    out = tmp_path / "design"
    assert (
        cli.main(
            ["design", "--slopes", "40", "--deflection", "20", "--scenario", str(climb), "--out", str(out)]
        )
        == 0
    )
    (row,) = json.loads((out / "design.json").read_text())["rows"]
    assert row["mu"] == 0.8 and row["max_thrust_N"] == 25.0
    spec = tmp_path / "mc.toml"
    spec.write_text("[scenario]\nmu = 0.6\n")
    assert cli.main(["montecarlo", "--runs", "1", "--spec", str(spec), "--scenario", str(climb),
                     "--out", str(tmp_path / "mc")]) == 2  # fmt: skip
    assert "give the nominal climb once" in capsys.readouterr().err
    nominal = montecarlo._spec(_args("montecarlo", "--runs", "1", "--scenario", str(climb)))["scenario"]
    assert nominal["mu"] == 0.8 and nominal["params"]["thruster_max_thrust"] == 25.0


def test_the_robot_file_overrides_only_the_keys_it_sets(tmp_path):
    from wair.cli.options import run_scenario

    climb = tmp_path / "climb.toml"
    climb.write_text("duration = 0.2\n[params]\nvlip_height = 0.45\nthruster_max_thrust = 25.0\n")
    robot = tmp_path / "robot.toml"
    robot.write_text("[model]\nmass = 8.2\n")
    s = run_scenario(_args("simulate", "--scenario", str(climb), "--params", str(robot)))
    assert s.params == {"vlip_height": 0.45, "thruster_max_thrust": 25.0, "mass": 8.2}


def test_file_errors_the_commands_report_as_bad_input(tmp_path, capsys):
    binary = tmp_path / "bin.toml"
    binary.write_bytes(bytes(range(128, 256)))
    push = tmp_path / "push.toml"
    push.write_text("duration = 0.3\npush_force = [50.0, 0.0, 0.0]\npush_time = 0.1\n")
    spec = tmp_path / "spec.toml"
    spec.write_text("duration = 0.3\n")
    cases = [
        (
            ["simulate", "--scenario", str(binary)],
            "--scenario: " + str(binary) + ": expected a readable TOML",
        ),
        (["simulate", "--params", str(binary)], "--params: " + str(binary) + ": expected a readable TOML"),
        (["montecarlo", "--runs", "1", "--spec", str(binary)], str(binary) + ": expected a readable TOML"),
        (["montecarlo", "--runs", "1", "--spec", str(spec)], "unknown top-level key 'duration'"),
        (["simulate", "--scenario", str(push)], "push_force: expected --plant hrom or mujoco"),
        (["sweep", "--slopes", "30", "--scenario", str(push)], "push_force: expected --plant hrom or mujoco"),
        (
            ["montecarlo", "--runs", "1", "--plant", "vlip", "--scenario", str(push)],
            "--plant vlip has no body",
        ),
        (["sweep", "--slopes", "30", "--scheduler", "garbage"], "--scheduler garbage: "),
        (["simulate", "--dt", "20", "--duration", "40"], "error: plant_dt: "),  # no --plant-dt option
        (["simulate", "--dpi", "0"], "error: --dpi: "),
    ]
    for argv, needle in cases:
        out = tmp_path / "out"
        assert cli.main([*argv, "--out", str(out)]) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and needle in err and "Traceback" not in err, (argv, err)
        assert not out.exists()


def test_a_scenario_file_without_mu_leaves_design_its_default_mus(tmp_path, capsys):
    climb = tmp_path / "climb.toml"
    climb.write_text("[params]\nthruster_max_thrust = 25.0\n")
    out = tmp_path / "design"
    assert (
        cli.main(
            ["design", "--slopes", "40", "--deflection", "20", "--scenario", str(climb), "--out", str(out)]
        )
        == 0
    )
    rows = json.loads((out / "design.json").read_text())["rows"]
    assert [r["mu"] for r in rows] == [0.3, 0.5, 1.0] and {r["max_thrust_N"] for r in rows} == {25.0}
    capsys.readouterr()
