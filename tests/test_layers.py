"""The runtime's house: its rooms stand on floors, each importing only from its floor or below.

Floors, bottom to top (README, the pipeline table): ``params`` < ``kernels`` < ``geometry`` <
``dynamics`` < ``statics`` < ``control`` < ``sim`` < ``report`` < ``cli``; the package ``__init__`` re-exports
and may import anything. Imports inside functions count: a lazy import up the floors is still a
dependency on a higher floor. The sub-packages' ``__init__.py`` files stay empty.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "wair"
FLOORS = ("params", "kernels", "geometry", "dynamics", "statics", "control", "sim", "report", "cli")
LIMITS = {"file": 500, "class": 200, "function": 80}


def _room(module: str) -> str:
    """The floor name of ``wair.<room>[.<module>]``."""
    return module.split(".")[1]


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _imports(module: str, path: Path) -> set[str]:
    """The ``wair`` modules that ``module`` imports, at any depth of its code."""
    here = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("wair")}
        elif isinstance(node, ast.ImportFrom):
            base = here
            for _ in range(max(node.level - 1, 0)):
                base = base.rpartition(".")[0]
            target = (base + "." + node.module if node.module else base) if node.level else node.module
            if target and target.startswith("wair"):
                found |= {f"{target}.{a.name}" for a in node.names} | {target}
    return found


def test_no_import_runs_up_the_floors() -> None:
    modules = _modules()
    upward = []
    for module, path in modules.items():
        if module == "wair" or module.endswith("__main__"):
            continue
        floor = FLOORS.index(_room(module))
        for target in _imports(module, path):
            if target == "wair" or target.count(".") == 0:
                upward.append(f"{module} imports the package itself ({target})")
                continue
            room = _room(target)
            if room in FLOORS and FLOORS.index(room) > floor:
                upward.append(f"{module} -> {target}")
    assert upward == []


def test_every_room_has_a_floor_and_subpackage_inits_are_empty() -> None:
    modules = _modules()
    assert {_room(m) for m in modules if m != "wair"} <= set(FLOORS)
    for module, path in modules.items():
        if path.name == "__init__.py" and module not in ("wair", "wair.kernels"):
            assert path.read_text().strip() == "", f"{path} should be empty"


def test_rooms_classes_and_functions_are_small() -> None:
    too_big = []
    for path in PACKAGE.rglob("*.py"):
        source = path.read_text()
        if len(source.splitlines()) > LIMITS["file"]:
            too_big.append(f"{path.name}: {len(source.splitlines())} lines")
        for node in ast.walk(ast.parse(source)):
            kind = (
                "class"
                if isinstance(node, ast.ClassDef)
                else "function"
                if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
                else None
            )
            if kind and node.end_lineno - node.lineno + 1 > LIMITS[kind]:
                too_big.append(f"{path.name}: {kind} {node.name} {node.end_lineno - node.lineno + 1} lines")
    assert too_big == []
