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
