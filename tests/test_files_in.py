"""A user's robot as a file: ``HuskyParams.from_toml`` / ``to_toml`` in ``husky.toml``'s schema."""

from __future__ import annotations

import dataclasses
import tomllib
from importlib import resources

import numpy as np
import pytest

from wair.params import TABLES, HuskyParams


def _same(a: HuskyParams, b: HuskyParams) -> bool:
    return all(np.array_equal(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a))


def test_the_shipped_file_reads_as_the_defaults() -> None:
    path = resources.files("wair").joinpath("data/husky.toml")
    assert _same(HuskyParams.from_toml(str(path)), HuskyParams())


def test_to_toml_and_back_is_exact(tmp_path) -> None:
    p = dataclasses.replace(
        HuskyParams(), mass=9.123456789012345, thruster_deflection=0.1 + 0.2, leg_mass=1e-4
    )
    p.to_toml(tmp_path / "robot.toml")
    q = HuskyParams.from_toml(tmp_path / "robot.toml")
    assert _same(p, q)
    assert q.mass == 9.123456789012345 and q.thruster_deflection == 0.1 + 0.2
    with open(tmp_path / "robot.toml", "rb") as f:
        assert set(tomllib.load(f)) == set(TABLES)


def test_a_partial_file_overrides_only_what_it_names(tmp_path) -> None:
    (tmp_path / "r.toml").write_text("[model]\nmass = 7.5\n[limits]\nthruster_max_thrust = 25\n")
    p = HuskyParams.from_toml(tmp_path / "r.toml")
    assert p.mass == 7.5 and p.thruster_max_thrust == 25.0
    assert _same(dataclasses.replace(p, mass=8.0, thruster_max_thrust=30.0), HuskyParams())


@pytest.mark.parametrize(
    ("text", "named"),
    [
        ("[model]\nmas = 7.5\n", "unknown key 'mas' in [model]"),
        ("[modl]\nmass = 1\n", "unknown table [modl]"),
        ("mass = 3\n", "'mass' is not in a table"),
        ("[model]\nmass = 'heavy'\n", "[model] mass: expected a number"),
        ("[model]\nmass = true\n", "[model] mass: expected a number"),
        ("[model]\nmass = -1\n", "HuskyParams.mass: expected a positive value"),
        ("[model]\ninertia = [[1, 2], [3]]\n", "[model] inertia: expected a number or a matrix"),
        ("[model]\nhip_offsets = [1, 2, 3]\n", "HuskyParams.hip_offsets: expected shape (4, 3)"),
        ("[limits]\nleg_length_max = 0.1\n", "leg_length_max"),
        ("[model\n", "expected a readable TOML robot file"),
    ],
)
def test_bad_files_are_refused_naming_the_file_and_the_key(tmp_path, text: str, named: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError) as e:
        HuskyParams.from_toml(path)
    assert str(path) in str(e.value) and named in str(e.value)


def test_a_missing_file_is_refused(tmp_path) -> None:
    with pytest.raises(ValueError, match="expected a readable TOML robot file"):
        HuskyParams.from_toml(tmp_path / "none.toml")


def test_to_dict_is_the_files_tables() -> None:
    d = HuskyParams().to_dict()
    assert {k: tuple(v) for k, v in d.items()} == TABLES
    assert d["model"]["inertia"][1][1] == HuskyParams().inertia[1, 1]


def _wair(*args: str):
    import subprocess
    import sys

    code = "import sys; from wair.cli.command import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True)


def test_the_command_line_takes_a_robot_file_and_says_its_version(tmp_path) -> None:
    import json

    import wair

    (tmp_path / "r.toml").write_text("[model]\nmass = 8.4\n")
    out = tmp_path / "out"
    done = _wair(
        "simulate",
        "--duration",
        "0.1",
        "--no-figures",
        "--params",
        str(tmp_path / "r.toml"),
        "--out",
        str(out),
    )
    assert done.returncode == 0, done.stderr
    block = json.loads((out / "summary.json").read_text())["provenance"]
    assert block["params"]["model"]["mass"] == 8.4
    version = _wair("--version")
    assert version.returncode == 0 and version.stdout.strip() == f"wair {wair.__version__}"


def test_a_bad_robot_file_or_figure_option_exits_2_naming_it(tmp_path) -> None:
    (tmp_path / "r.toml").write_text("[model]\nmas = 8.4\n")
    bad = _wair(
        "simulate", "--duration", "0.1", "--params", str(tmp_path / "r.toml"), "--out", str(tmp_path / "o")
    )
    assert (
        bad.returncode == 2 and "unknown key 'mas' in [model]" in bad.stderr and "Traceback" not in bad.stderr
    )
    dpi = _wair("simulate", "--duration", "0.1", "--dpi", "0", "--out", str(tmp_path / "o"))
    assert dpi.returncode == 2 and "--dpi" in dpi.stderr and not (tmp_path / "o").exists()


def test_figures_in_another_format(tmp_path) -> None:
    done = _wair(
        "simulate", "--duration", "0.2", "--format", "svg", "--dpi", "50", "--out", str(tmp_path / "o")
    )
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "o" / "fig4_world_tracking.svg").read_text()[:100].lstrip().startswith("<?xml")
