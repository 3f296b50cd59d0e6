"""The output folder (wair.report.folder): checked before the run, locked, replaced atomically,
recovered after a kill at any step of the commit, user files never deleted."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from wair.report import folder
from wair.report.folder import MARKER, OutputDir, OutputFolderError, read_manifest


class Killed(BaseException):
    """Stands for SIGKILL in-process: raised by the commit's pause hook, never cleaned up after."""


def _write(out: Path, files: dict[str, str]) -> OutputDir:
    o = OutputDir(out)
    with o as tmp:
        for name, text in files.items():
            (tmp / name).write_text(text)
        o.commit()
    return o


def _state(out: Path) -> dict[str, str]:
    """Every regular file of ``out`` but the manifest: name -> text."""
    return {p.name: p.read_text() for p in sorted(out.iterdir()) if p.name != MARKER and p.is_file()}


def _beside(out: Path) -> list[str]:
    """wair's entries beside ``out`` (lock, staging, previous folder)."""
    return sorted(p.name for p in out.parent.iterdir() if p.name.startswith(f".{out.name}.wair-"))


OLD = {"log.csv": "old log", "summary.json": "old summary", "fig.png": "old figure"}
NEW = {"log.csv": "new log", "summary.json": "new summary"}


def test_a_new_folder_holds_the_files_and_a_manifest_of_them(tmp_path):
    out = tmp_path / "deep" / "sim"  # parents that do not exist yet
    o = _write(out, NEW)
    assert o.committed and _state(out) == NEW and read_manifest(out) == ["log.csv", "summary.json"]
    assert json.loads((out / MARKER).read_text())["written_by"] == "wair"
    assert _beside(out) == [] and sorted(os.listdir(tmp_path / "deep")) == ["sim"]
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o777 & ~umask


def test_a_rerun_replaces_wairs_files_and_keeps_the_users(tmp_path):
    out = tmp_path / "sim"
    _write(out, OLD)
    (out / "notes.txt").write_text("mine")
    (out / "mine").mkdir()
    (out / "mine" / "thesis.tex").write_text("x")
    _write(out, NEW)
    assert _state(out) == {**NEW, "notes.txt": "mine"}  # fig.png was wair's: gone
    assert (out / "mine" / "thesis.tex").read_text() == "x"
    assert read_manifest(out) == ["log.csv", "summary.json"] and _beside(out) == []
    _write(out, NEW)  # and again: the user's files are still not wair's
    assert (out / "notes.txt").read_text() == "mine"


def test_a_user_file_at_a_name_the_new_results_take_is_kept_aside(tmp_path, capsys):
    out = tmp_path / "sim"
    _write(out, {"log.csv": "old"})
    (out / "fig.png").write_text("my figure")  # a --no-figures folder, then a run with figures
    _write(out, {"log.csv": "new", "fig.png": "wair's figure"})
    assert _state(out) == {"log.csv": "new", "fig.png": "wair's figure", "fig.png.~1~": "my figure"}
    assert "fig.png.~1~" in capsys.readouterr().err


def test_an_exception_keeps_the_previous_results_and_says_so(tmp_path):
    out = tmp_path / "sim"
    _write(out, OLD)
    with pytest.raises(ZeroDivisionError) as err:
        with OutputDir(out) as tmp:
            (tmp / "log.csv").write_text("half")
            1 / 0  # noqa: B018
    assert _state(out) == OLD and _beside(out) == []
    assert err.value.__notes__ == [f"--out {out} keeps its previous results"]
    new = tmp_path / "a" / "b"
    with pytest.raises(ZeroDivisionError):
        with OutputDir(new):
            1 / 0  # noqa: B018
    assert os.listdir(tmp_path) == ["sim"]  # the parents it made are gone too


@pytest.mark.parametrize(
    ("make", "needle"),
    [
        (lambda p: p.write_text("x"), "not a folder"),
        (lambda p: (p.mkdir(), (p / "thesis.tex").write_text("x")), "no list of the files wair wrote"),
        (
            lambda p: (p.mkdir(), (p / MARKER).write_text("written by wair\n"), (p / "a").touch()),
            "older wair",
        ),
        (lambda p: p.symlink_to(p), "loop of symlinks"),
    ],
)
def test_folders_refused_before_the_run(tmp_path, make, needle):
    out = tmp_path / "sim"
    make(out)
    before = sorted(os.listdir(tmp_path))
    with pytest.raises(OutputFolderError, match=needle) as err:
        OutputDir(out)
    assert str(err.value).startswith(f"--out {out}:") and "\n" not in str(err.value)
    assert sorted(os.listdir(tmp_path)) == before


@pytest.mark.parametrize(
    ("path", "needle"),
    [("~nosuchuser-wair/x", "no such user"), ("a" * 300, "too long"), ("", "expected a folder name"),
     ("a\0b", "expected a folder name"), ("/", "root")],
)  # fmt: skip
def test_paths_refused_before_the_run(tmp_path, monkeypatch, path, needle):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(OutputFolderError, match=needle):
        OutputDir(path)
    assert os.listdir(tmp_path) == []


def test_an_empty_folder_and_one_under_a_file(tmp_path):
    (tmp_path / "empty").mkdir()
    _write(tmp_path / "empty", NEW)
    assert _state(tmp_path / "empty") == NEW
    (tmp_path / "f").write_text("x")
    for out in (tmp_path / "f" / "sim", tmp_path / "f" / "a" / "sim"):
        with pytest.raises(OutputFolderError, match="is not a folder"):
            OutputDir(out)


def test_a_mount_point_is_refused_before_the_run(tmp_path, monkeypatch):
    out = tmp_path / "mnt"
    out.mkdir()
    monkeypatch.setattr(folder.os.path, "ismount", lambda p: Path(p) == out)
    with pytest.raises(OutputFolderError, match="mount point"):
        OutputDir(out)


def test_symlinks_are_followed_and_stay(tmp_path):
    real = tmp_path / "real"
    link = tmp_path / "link"
    link.symlink_to(real)  # dangling: its target is created
    o = _write(link, OLD)
    assert link.is_symlink() and _state(real) == OLD and o.path == link and o.target == real
    _write(link, NEW)  # a link to a wair folder: the target is replaced, the link stays
    assert link.is_symlink() and os.readlink(link) == str(real) and _state(real) == NEW
    assert sorted(os.listdir(tmp_path)) == ["link", "real"]


def test_a_second_run_is_refused_while_the_first_holds_the_folder(tmp_path):
    out = tmp_path / "sim"
    _write(out, OLD)
    first = OutputDir(out)
    with first as tmp:
        (tmp / "log.csv").write_text("first")
        with pytest.raises(OutputFolderError, match=rf"another wair run \(pid {os.getpid()}\)"):
            with OutputDir(out):
                pass
        assert (tmp / "log.csv").read_text() == "first"  # the refused run touched nothing
        first.commit()
    assert _state(out) == {"log.csv": "first"} and _beside(out) == []
    _write(out, NEW)  # released


def _kill_at(out: Path, step: int, files: dict[str, str], monkeypatch) -> None:
    """A run into ``out`` killed before commit step ``step``: no cleanup, the lock dropped."""

    def pause(k: int) -> None:
        if k == step:
            raise Killed

    monkeypatch.setattr(folder, "_commit_pause", lambda: pause)
    o = OutputDir(out)
    tmp = o.__enter__()
    for name, text in files.items():
        (tmp / name).write_text(text)
    with pytest.raises(Killed):
        o.commit()
    os.close(o._fd)  # what the kernel does for a dead process
    monkeypatch.undo()


@pytest.mark.parametrize("swap", ["exchange", "two renames"])
@pytest.mark.parametrize("step", [1, 2, 3, 4, 5, 6])
def test_a_kill_at_any_commit_step_leaves_complete_results(tmp_path, monkeypatch, step, swap):
    if swap == "two renames":
        monkeypatch.setattr(folder, "exchange", lambda a, b: False)
    out = tmp_path / "sim"
    _write(out, OLD)
    (out / "notes.txt").write_text("mine")
    with monkeypatch.context() as m:
        _kill_at(out, step, NEW, m)
    old, new = {**OLD, "notes.txt": "mine"}, {**NEW, "notes.txt": "mine"}
    # before the swap: the previous results; after: the new ones (the user's file follows at step 5)
    expected = {1: old, 2: old, 3: old, 4: NEW, 5: NEW, 6: new}[step]
    if swap == "two renames" and step == 4:  # between the two renames: the one window without OUT
        assert not out.exists() and _state(tmp_path / ".sim.wair-old") == old
    else:
        assert _state(out) == expected
    _write(out, {"log.csv": "third"})  # the next run recovers, then commits
    assert _state(out) == {"log.csv": "third", "notes.txt": "mine"} and _beside(out) == []


def test_a_kill_during_the_run_is_cleaned_up_by_the_next(tmp_path):
    out = tmp_path / "sim"
    _write(out, OLD)
    o = OutputDir(out)
    (o.__enter__() / "log.csv").write_text("half")
    os.close(o._fd)  # killed: staging folder and lock file left
    assert _beside(out) == [".sim.wair-lock", ".sim.wair-tmp"] and _state(out) == OLD
    _write(out, NEW)
    assert _state(out) == NEW and _beside(out) == []


def test_a_leftover_that_is_not_wairs_is_refused_not_deleted(tmp_path):
    out = tmp_path / "sim"
    _write(out, OLD)
    odd = tmp_path / ".sim.wair-tmp"
    odd.mkdir()
    (odd / MARKER).write_text("not json")
    (odd / "data").write_text("keep")
    with pytest.raises(OutputFolderError, match="not wair's manifest"):
        with OutputDir(out):
            pass
    assert (odd / "data").read_text() == "keep" and _state(out) == OLD


def test_exchange_swaps_two_folders(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    (a / "x").touch()
    if not folder.exchange(a, b):
        pytest.skip("this system has no renameat2(RENAME_EXCHANGE)")
    assert os.listdir(b) == ["x"] and os.listdir(a) == []
    with pytest.raises(FileNotFoundError):
        folder.exchange(a, tmp_path / "missing")
