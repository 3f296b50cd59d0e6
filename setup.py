"""Builds the extensions: ``wair.kernels._ext`` from the committed C in ``generated/``, and the
compiled MPC steps ``wair.control._mpc`` from ``src/wair/control/compiled/`` (their C APIs,
``wair_mpc.h`` and ``wair_hrom_mpc.h``, and sources ship in the package for C programs to build
with); the HROM MPC's step links the exact discretisation (``src/wair/kernels/zoh.c``) too,
compiled with the C flags of ``wair.kernels._ext`` (the generated linearisation it calls is
``_ext``'s own, handed over as a capsule), and both steps DAQP's C sources
(``third_party/daqp``, vendored: the optional ``qp_solver="daqp"``); and the compiled closed loop
``wair.sim._loop`` from ``src/wair/sim/compiled/`` (C: it steps ``_mpc``'s MPC through the
capsule of its API and calls ``_ext``'s generated functions through theirs).

Only a C/C++ compiler, NumPy's headers and the headers of the wheels ``proxsuite`` (the QP solver)
and ``cmeel-eigen`` (Eigen) are needed, all build requirements in pyproject.toml: SymPy and
CasADi are not used at build time.
"""

import os
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy
from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

GENERATED = [
    "generated/sympy/wair_sympy.c",
    "generated/sympy/wair_sympy_batch.c",
    "generated/casadi/wair_casadi.c",
    "generated/casadi/wair_casadi_batch.c",
    "generated/casadi/wair_casadi_impl.c",
]
COMPILED = "src/wair/control/compiled"
MPC_CORE = f"{COMPILED}/wair_mpc.cpp"  # the one translation unit that includes ProxSuite
MPC = "wair.control._mpc"
LOOP = "src/wair/sim/compiled"  # the closed loops (wair.sim._loop): _mpc steps through its API capsule
# The exact ZOH of the HROM MPC's step (its linearisation: wair.kernels._ext's, by a capsule).
HROM_C = ["src/wair/kernels/zoh.c"]
# DAQP (third_party/daqp, the compiled steps' qp_solver "daqp"): its C sources, with its wheel's flags.
DAQP = "third_party/daqp"
DAQP_C = sorted(str(p) for p in Path(DAQP, "src").glob("*.c"))
DAQP_FLAGS = ["-O3", "-fassociative-math", "-fno-signed-zeros", "-fno-trapping-math"]
C_FLAGS = ["-O3", "-fno-math-errno", "-std=c99"]
CXX_FLAGS = ["-O3", "-std=c++17", "-g0"]  # -g0: no debug information (Python's flags have -g; 20% slower)


def _cmeel_include(folder: str, header: str) -> str:
    """The folder ``cmeel.prefix/include/<folder>`` on ``sys.path`` that holds ``header``: where the
    wheels ``proxsuite`` and ``cmeel-eigen`` install their headers."""
    for entry in sys.path:
        include = Path(entry or ".") / "cmeel.prefix" / "include" / folder
        if (include / header).is_file():
            return str(include)
    sys.exit(
        f"setup.py: no cmeel.prefix/include/{folder}/{header} on sys.path: pip install proxsuite cmeel-eigen"
    )


class BuildExt(build_ext):
    """build_ext that compiles every source of every extension in parallel (the ProxSuite
    translation unit, the longest, first), the C sources of the MPC steps with ``C_FLAGS`` (the same
    bits as ``_ext``'s) and DAQP's with ``DAQP_FLAGS``, each extension into objects of its own."""

    def finalize_options(self) -> None:
        super().finalize_options()
        if self.parallel is None:
            self.parallel = os.cpu_count() or 1

    def build_extension(self, ext: Extension) -> None:
        jobs = [(source, ext.include_dirs, ext.extra_compile_args) for source in ext.sources]
        if ext.name == MPC:
            jobs += [(source, ["src/wair/kernels"], C_FLAGS) for source in HROM_C]
            jobs += [(source, [f"{DAQP}/include"], DAQP_FLAGS) for source in DAQP_C]
        out = os.path.join(self.build_temp, ext.name)

        def compile_one(job: tuple[str, list[str], list[str]]) -> list[str]:
            source, include_dirs, flags = job
            return self.compiler.compile(
                [source], out, macros=ext.define_macros, include_dirs=include_dirs,
                debug=self.debug, extra_postargs=flags, depends=ext.depends,
            )  # fmt: skip

        with ThreadPoolExecutor(self.parallel) as pool:
            ext.extra_objects = [obj for objects in pool.map(compile_one, jobs) for obj in objects]
        ext.depends = [*ext.depends, *(job[0] for job in jobs)]  # link when any source is newer
        ext.sources = []  # compiled above: what is left is the link
        super().build_extension(ext)


setup(
    cmdclass={"build_ext": BuildExt},
    ext_modules=[
        Extension(
            "wair.kernels._ext",
            sources=["src/wair/kernels/_ext.c", "src/wair/kernels/zoh.c", *GENERATED],
            include_dirs=["generated", "src/wair/kernels", numpy.get_include()],
            extra_compile_args=C_FLAGS,
        ),
        Extension(
            MPC,
            sources=[
                MPC_CORE,
                *(
                    f"{COMPILED}/{f}"
                    for f in ("_mpc.cpp", "wair_hrom_mpc.cpp", "wair_dare.cpp", "wair_daqp.cpp")
                ),
                f"{COMPILED}/_hrom_step.cpp",
                f"{COMPILED}/_daqp_qp.cpp",
            ],
            depends=[f"{COMPILED}/wair_mpc.h", f"{COMPILED}/wair_hrom_mpc.h", *HROM_C, *DAQP_C],
            include_dirs=[
                COMPILED,
                f"{DAQP}/include",
                "generated",
                "src/wair/kernels",
                numpy.get_include(),
                _cmeel_include("", "proxsuite/proxqp/dense/dense.hpp"),
                _cmeel_include("eigen3", "Eigen/Core"),
            ],
            extra_compile_args=CXX_FLAGS,
            language="c++",
        ),
        Extension(
            "wair.sim._loop",
            sources=[f"{LOOP}/_loop.c", f"{LOOP}/vlip_loop.c"],
            depends=[f"{LOOP}/vlip_loop.h", f"{COMPILED}/wair_mpc.h"],
            include_dirs=[LOOP, COMPILED, numpy.get_include()],
            extra_compile_args=C_FLAGS,
        ),
    ],
)
