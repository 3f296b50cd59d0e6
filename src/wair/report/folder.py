"""The output folder of a run (``--out OUT``): locked, checked before the run, replaced atomically.

A run writes its files into a staging folder beside OUT (same parent, so same filesystem) and
the commit swaps the two folders in one ``renameat2(RENAME_EXCHANGE)`` call: at every instant
OUT is either the previous complete results or the new complete ones. With NAME = OUT's name,
wair keeps beside OUT, and only while a run is on:

- ``.NAME.wair-lock``: held with ``fcntl.flock`` from before the run to after the commit (the
  kernel releases it when the process dies, however it dies; the file holds the pid). A second
  run into OUT is refused with one line, before it starts.
- ``.NAME.wair-tmp``: the staging folder; after the swap, the previous folder, retired at once.
- ``.NAME.wair-old``: the previous folder, only where the system cannot swap (fallback below).

``OUT/.wair-output`` (``MARKER``) is the manifest: JSON naming the entries of OUT that wair wrote.
Every other entry is the user's: it is carried into each new folder and never deleted. OUT must
be missing, empty, or a folder with a manifest; anything else is refused before the run. The
manifest names top-level entries: a folder wair wrote is wair's as a whole, and so is a file the
user put at a name wair wrote (an edited ``log.csv`` is replaced by the next run's).

The commit, and what a kill of the process after each step leaves (N: the step number of the
test hook below):

1. Fsync the staged files and write the staging folder's manifest (a temporary file renamed
   into place). Killed before the rename: OUT untouched; the staging folder has no manifest.
   After it: OUT untouched; the staging folder's manifest lists all it holds.
2. If OUT does not exist (or is an empty folder), rename the staging folder onto it: atomic,
   and the commit is done. Otherwise, if OUT has no manifest (it was empty when the run began),
   give it an empty one: OUT still holds the previous results (none), and the previous folder
   will have a manifest when step 5 needs one.
3. Swap the staging folder and OUT in one call: before it, OUT is the previous results; after
   it, the new ones, and ``.NAME.wair-tmp`` is the previous folder with its manifest.
4. (Nothing to do after a swap.)
5. Move the previous folder's entries that its manifest does not list (the user's) into OUT; a
   name the new results also use is kept as ``NAME.~N~``. Killed midway: OUT holds the new
   results; the user's entries not yet moved are in the previous folder, whose manifest still
   tells them from wair's.
6. Delete the entries the previous folder's manifest lists, then the manifest, then the folder.
   Killed midway: OUT holds the new results; the rest is wair's.

Recovery runs under the lock before every run and after a failed or interrupted one: if
``.NAME.wair-old`` exists and OUT does not, rename it back to OUT; then retire
``.NAME.wair-old`` and ``.NAME.wair-tmp`` where they exist. Retiring a folder without a
manifest (a staging folder killed before step 1's rename) deletes it whole: all of it is
wair's. Retiring one with a manifest is steps 5 and 6, safe to repeat from any point. So after
any kill OUT holds complete results, the previous or the new ones, and the next run into OUT
restores every user entry and leaves nothing beside OUT. An exception or a signal inside the
commit is a kill followed by this recovery.

Fallback where ``renameat2`` or ``RENAME_EXCHANGE`` is missing (not Linux, or a filesystem
without it): step 3 renames OUT to ``.NAME.wair-old`` and step 4 the staging folder to OUT. A
kill between the two leaves OUT missing, with the previous results complete in
``.NAME.wair-old`` for the next run to rename back: the one window where OUT is absent.

Symlinks are followed, on purpose: an OUT that is a symlink (to a folder, or dangling) writes
into its target, created if missing, and the link stays. A mount point is refused (it cannot be
renamed); so are a parent that cannot be written and a sticky parent that forbids the swap.
Staged files and folders are fsync'ed before the swap, so a power cut after it does not leave
OUT naming files whose data never reached the disk.

Test hook: with ``WAIR_COMMIT_PAUSE_S`` set to a number of seconds in the environment, the
commit prints ``wair: commit step N`` on stderr and sleeps that long before each step N (1-6),
so that a test can kill it at each (``tests/test_cli_faults.py``). Unset, it has no effect.
"""

from __future__ import annotations

import ctypes
import errno
import fcntl
import functools
import json
import os
import shutil
import stat
import sys
import time
from collections.abc import Callable
from pathlib import Path

#: The manifest in every output folder: which of its entries wair wrote.
MARKER = ".wair-output"
_MANIFEST_NOTE = "wair wrote the files listed here; a later run with this --out replaces them, no others"
_SUFFIXES = (".wair-lock", ".wair-tmp", ".wair-old")
_PAUSE_ENV = "WAIR_COMMIT_PAUSE_S"


class OutputFolderError(ValueError):
    """An output folder that cannot be used (bad path, not wair's, locked): exit status 2."""


# ---------------------------------------------------------------------------------- manifest
def _valid_name(name: object) -> bool:
    return (
        isinstance(name, str) and name not in ("", ".", "..", MARKER) and "/" not in name and "\0" not in name
    )


def read_manifest(folder: Path) -> list[str] | None:
    """The entries ``folder``'s manifest lists; None if it has no valid manifest."""
    try:
        data = json.loads((folder / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    files = data.get("files") if isinstance(data, dict) and data.get("written_by") == "wair" else None
    if not isinstance(files, list) or not all(_valid_name(f) for f in files):
        return None
    return files


def _write_manifest(folder: Path, files: list[str]) -> None:
    part = folder / (MARKER + ".part")
    text = json.dumps({"written_by": "wair", "note": _MANIFEST_NOTE, "files": sorted(files)}, indent=1)
    part.write_text(text + "\n", encoding="utf-8")
    _fsync(part)
    os.replace(part, folder / MARKER)


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _free_name(folder: Path, name: str) -> str:
    """``name`` if free in ``folder``, else the first free ``name.~N~`` (GNU numbered-backup style)."""
    candidate, n = name, 0
    while os.path.lexists(folder / candidate):
        n += 1
        candidate = f"{name}.~{n}~"
    return candidate


def retire(folder: Path, out: Path, pause: Callable[[int], None] = lambda step: None) -> None:
    """Empty and remove ``folder``, a previous or staging folder beside ``out``: the user's entries
    (those its manifest does not list) move into ``out``; wair's are deleted. Safe to repeat."""
    files = read_manifest(folder)
    if files is None:
        if os.path.lexists(folder / MARKER):
            raise OutputFolderError(f"{folder}: its {MARKER} is not wair's manifest; move that folder away")
        shutil.rmtree(folder)  # a staging folder killed before its manifest: all of it is wair's
        return
    pause(5)
    listed = set(files) | {MARKER, MARKER + ".part"}
    for entry in sorted(os.listdir(folder)):
        if entry in listed:
            continue
        if not out.is_dir():
            raise OutputFolderError(f"{folder} holds your {entry!r} but {out} is missing; move it yourself")
        name = _free_name(out, entry)
        os.rename(folder / entry, out / name)
        if name != entry:
            print(
                f"wair: kept your {out / entry} as {name}: the new results have a file of that name",
                file=sys.stderr,
            )
    pause(6)
    for entry in files:
        p = folder / entry
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p)
        elif os.path.lexists(p):
            p.unlink()
    for entry in (MARKER + ".part", MARKER):
        (folder / entry).unlink(missing_ok=True)
    folder.rmdir()


# ---------------------------------------------------------------------------------- system calls
@functools.cache
def _renameat2() -> Callable[..., int] | None:
    """libc's renameat2(2), through ctypes (the standard library has no binding); None if absent."""
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (AttributeError, OSError):
        return None
    fn.argtypes = (ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint)
    fn.restype = ctypes.c_int
    return fn


def exchange(a: Path, b: Path) -> bool:
    """Swap the folders ``a`` and ``b`` in one atomic step; False where the system cannot."""
    fn = _renameat2()
    if fn is None:
        return False
    at_fdcwd, rename_exchange = -100, 2  # <fcntl.h>, <linux/fs.h>
    if fn(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(a), None, str(b))


def _lock(path: Path) -> int:
    """An fd holding ``flock(LOCK_EX)`` on ``path`` (created if missing); OutputFolderError if taken.

    The lock file is removed when the run ends, so after locking, check that ``path`` is still
    the file locked (a run that ended in between removed it) and retry otherwise."""
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 32).decode(errors="replace").strip() or "?"
            os.close(fd)
            raise OutputFolderError(
                f"another wair run (pid {holder}) is writing it; wait for it to end"
            ) from None
        try:
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
            return fd
        os.close(fd)


def _commit_pause() -> Callable[[int], None]:
    """The test hook of the module docstring (``WAIR_COMMIT_PAUSE_S``)."""
    text = os.environ.get(_PAUSE_ENV)
    if not text:
        return lambda step: None
    seconds = float(text)

    def pause(step: int) -> None:
        print(f"wair: commit step {step}", file=sys.stderr, flush=True)
        time.sleep(seconds)

    return pause


# ---------------------------------------------------------------------------------- the folder
def _resolve(given: str | Path) -> tuple[Path, Path]:
    """(the absolute path as given, the real folder it names with symlinks followed); ValueError."""
    text = os.fspath(given)
    if not text.strip() or "\0" in text:
        raise ValueError("expected a folder name")
    try:
        path = Path(text).expanduser().absolute()
    except RuntimeError:  # ~user that does not exist, or no home folder
        raise ValueError(
            f"cannot expand {text.split('/', 1)[0]!r}: no such user (or no home folder)"
        ) from None
    target = Path(os.path.realpath(path))
    if os.path.islink(target):
        raise ValueError("a loop of symlinks")
    if target == target.parent:
        raise ValueError("the root folder cannot be replaced")
    return path, target


class OutputDir:
    """The output folder of one run: validate on construction (creating nothing), lock and stage
    on ``with ... as tmp`` (write the results into ``tmp``), :meth:`commit` to replace the
    folder's previous results atomically. See the module docstring for the protocol.

    ``path`` is the folder as given (absolute); ``target`` the real folder it names. An
    exception or signal inside the ``with`` leaves the previous results and adds a note saying
    so. Bad folders raise :class:`OutputFolderError` naming ``option``.
    """

    def __init__(self, path: str | Path, option: str = "--out") -> None:
        self.option, self.given = option, os.fspath(path)
        try:
            self.path, self.target = _resolve(path)
            self._check()
        except (OSError, ValueError) as err:
            reason = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
            raise OutputFolderError(self._say(reason)) from None
        parent, name = self.target.parent, self.target.name
        self._tmp, self._old, self._lockfile = (
            parent / f".{name}{s}" for s in (_SUFFIXES[1], _SUFFIXES[2], _SUFFIXES[0])
        )
        self.tmp: Path | None = None
        self._staged: int | None = None  # the staging folder's inode: OUT's once committed
        self._fd: int | None = None
        self._created: list[Path] = []

    def _say(self, reason: str) -> str:
        return f"{self.option} {self.given}: {reason}"

    def _check(self) -> None:
        """Everything the commit will need, checked before the run (raises ValueError, OSError)."""
        target, parent = self.target, self.target.parent
        ancestor = parent
        while not os.path.lexists(ancestor):
            ancestor = ancestor.parent
        if not ancestor.is_dir():
            raise ValueError(f"{ancestor} is not a folder")
        try:
            name_max = os.pathconf(ancestor, "PC_NAME_MAX")
        except (OSError, ValueError):
            name_max = 255
        longest = max(len(s) for s in _SUFFIXES) + 1
        if len(os.fsencode(target.name)) + longest > name_max:
            raise ValueError(f"the folder's name is too long (at most {name_max - longest} bytes)")
        if not os.access(ancestor, os.W_OK | os.X_OK):
            raise ValueError(f"cannot write in {ancestor}")
        if not os.path.lexists(target):
            return
        st = os.lstat(target)
        if not stat.S_ISDIR(st.st_mode):
            raise ValueError("exists and is not a folder")
        if os.path.ismount(target):
            raise ValueError(
                f"is a mount point, which cannot be replaced; use a folder inside it, e.g. {target}/sim"
            )
        if not os.access(target, os.W_OK | os.X_OK):
            raise ValueError("cannot write in it")
        pst = os.stat(parent)
        if pst.st_mode & stat.S_ISVTX and os.geteuid() not in (0, pst.st_uid, st.st_uid):
            raise ValueError(f"{parent} is sticky and the folder is another user's: it cannot be replaced")
        if os.listdir(target) and read_manifest(target) is None:
            raise ValueError(
                f"exists, is not empty and has no list of the files wair wrote ({MARKER} missing or from "
                "an older wair), so wair cannot tell them from yours; choose a new or empty folder"
            )

    def __enter__(self) -> Path:
        try:
            missing = []
            p = self.target.parent
            while not os.path.lexists(p):
                missing.append(p)
                p = p.parent
            for p in reversed(missing):
                try:
                    p.mkdir()
                except FileExistsError:  # another run made it meanwhile
                    continue
                self._created.append(p)
            self._fd = _lock(self._lockfile)
            self.recover()
            self._tmp.mkdir()
            self._staged = os.stat(self._tmp).st_ino
            if self.target.is_dir():
                os.chmod(self._tmp, stat.S_IMODE(os.stat(self.target).st_mode))
        except BaseException as err:
            self._release()
            if isinstance(err, OutputFolderError):
                raise OutputFolderError(self._say(str(err))) from None
            if isinstance(err, OSError):
                raise OutputFolderError(self._say(f"cannot write there ({err.strerror or err})")) from None
            raise
        self.tmp = self._tmp
        return self._tmp

    def recover(self) -> None:
        """Undo what a killed run left beside the folder (see the module docstring); needs the lock."""
        if os.path.lexists(self._old):
            if not os.path.lexists(self.target):
                os.rename(self._old, self.target)
            else:
                retire(self._old, self.target)
        if os.path.lexists(self._tmp):
            retire(self._tmp, self.target)

    def commit(self) -> None:
        """Replace the folder's previous results by those written into ``tmp`` (the module's steps)."""
        if self.tmp is None:
            raise RuntimeError("commit() outside 'with OutputDir(...) as tmp'")
        pause, tmp, target = _commit_pause(), self.tmp, self.target
        pause(1)
        entries = [e for e in os.listdir(tmp) if _valid_name(e)]
        for e in entries:
            _fsync(tmp / e)
        _write_manifest(tmp, entries)
        _fsync(tmp)
        pause(2)
        try:
            os.rename(tmp, target)  # atomic where the folder is missing (or empty): done
            previous = None
        except OSError as err:
            if err.errno not in (errno.EEXIST, errno.ENOTEMPTY):
                raise
            previous = self._swap(pause)
        self.tmp = None
        _fsync(target.parent)
        if previous is not None:
            try:
                retire(previous, target, pause)
            except (OSError, OutputFolderError) as err:  # the results are in place: say so, go on
                print(f"wair: {self.option} {self.given}: {err}", file=sys.stderr)

    def _swap(self, pause: Callable[[int], None]) -> Path:
        """Steps 2 (the folder's manifest) to 4 of the commit; returns where the previous folder is."""
        if read_manifest(self.target) is None:
            _write_manifest(self.target, [])
        pause(3)
        if exchange(self._tmp, self.target):
            pause(4)
            return self._tmp
        os.rename(self.target, self._old)  # the fallback: two renames
        pause(4)
        os.rename(self._tmp, self.target)
        return self._old

    def _release(self) -> None:
        """Recover (discarding uncommitted files), unlock, remove parents made for nothing."""
        if self._fd is not None:
            try:
                self.recover()
            finally:
                self._lockfile.unlink(missing_ok=True)
                os.close(self._fd)
                self._fd = None
        self.tmp = None
        for p in reversed(self._created):  # only those left empty: not after a commit
            try:
                p.rmdir()
            except OSError:
                pass
        self._created = []

    @property
    def committed(self) -> bool:
        """Whether the folder now holds this run's results (decided by the swap, not by a flag)."""
        try:
            return self._staged is not None and os.stat(self.target).st_ino == self._staged
        except OSError:
            return False

    def __exit__(self, kind, value, tb) -> None:
        try:
            self._release()
        finally:
            if value is not None:
                state = "holds the new results" if self.committed else "keeps its previous results"
                value.add_note(f"{self.option} {self.given} {state}")
