"""``python -m codegen [--out DIR]``: write every generated file from ``models/``.

Deterministic: the same models give the same bytes (run with PYTHONHASHSEED=0, as
``make codegen`` does). ``--out`` writes elsewhere, which the staleness test uses.
"""

from __future__ import annotations

import argparse
import hashlib
import sys
import tempfile
from pathlib import Path

from models.functions import all_functions
from models.parameters import Params, layout

from . import casadi_emitter, registry, sympy_emitter

ROOT = Path(__file__).resolve().parent.parent


def source_hash() -> str:
    """SHA-256 of the model and emitter sources and of the parameter layout (not its values)."""
    digest = hashlib.sha256()
    for folder in ("models", "codegen"):
        for path in sorted((ROOT / folder).glob("*.py")):
            digest.update(path.relative_to(ROOT).as_posix().encode())
            digest.update(path.read_bytes())
    for entry in layout():
        digest.update(f"{entry.name}{entry.shape}".encode())
    return digest.hexdigest()[:16]


def generate() -> dict[str, str]:
    """All generated files, as ``{relative path: text}``."""
    sys.setrecursionlimit(100_000)
    functions = all_functions()
    digest = source_hash()
    files, ops = {}, {}
    sym_files, ops["sympy"] = sympy_emitter.emit(functions, digest)
    files.update(sym_files)
    with tempfile.TemporaryDirectory() as work:
        cas_files, ops["casadi"] = casadi_emitter.emit(functions, digest, work)
    files.update(cas_files)
    files["wair_registry.h"] = registry.registry_header(functions, digest)
    files[".gitattributes"] = "* linguist-generated=true\n"
    files["manifest.json"] = registry.manifest(functions, digest, ops, Params().vector.rows)
    return files


def write(files: dict[str, str], out: Path) -> None:
    """Write ``files`` under ``out``, removing stale ones generated before."""
    out.mkdir(parents=True, exist_ok=True)
    for old in out.rglob("*"):
        if old.is_file() and old.relative_to(out).as_posix() not in files:
            old.unlink()
    for rel, text in sorted(files.items()):
        path = out / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        if not path.exists() or path.read_text() != text:
            path.write_text(text)


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m codegen", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out", type=Path, default=ROOT / "generated", help="output folder (default: generated/)"
    )
    args = parser.parse_args()
    files = generate()
    write(files, args.out)
    print(f"wrote {len(files)} files to {args.out}")


if __name__ == "__main__":
    main()
