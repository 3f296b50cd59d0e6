"""``wair export-c DIR [--emitter sympy|casadi]``: the generated C of one emitter as a CMake project.

Writes into DIR (locked, replaced atomically, the user's other files kept: ``wair.report.folder``)
the files of ``wair.kernels.export.export_files``: the emitter's ``.c``/``.h``, its registry, a
``CMakeLists.txt`` with the library target and a ``wairConfig.cmake`` for ``find_package(wair)``.
"""

from __future__ import annotations

import argparse
import time

from ..report.folder import OutputDir
from . import options


def add_parser(sub) -> None:
    p = sub.add_parser("export-c", help="write the generated C of one emitter as a CMake project")
    p.add_argument("dir", metavar="DIR", help="output folder")
    p.add_argument("--emitter", choices=("sympy", "casadi"), default="sympy", help="whose C")


def run(args: argparse.Namespace) -> int:
    from ..kernels.export import export_files

    files = options.checked(export_files, args.emitter)
    out = OutputDir(args.dir, "DIR")
    t0 = time.perf_counter()
    with out as tmp:
        for name, data in sorted(files.items()):
            path = tmp / name
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
        print(f"{len(files)} files of the {args.emitter} emitter")
        out.commit()
    return options.report(out.path, time.perf_counter() - t0)
