"""Builds the extensions: ``wair.kernels._ext`` from the committed C in ``generated/``, and the
compiled MPC step ``wair.control._mpc`` from ``src/wair/control/compiled/`` (its C API,
``wair_mpc.h``, and sources ship in the package for C programs to build with).

Only a C/C++ compiler, NumPy's headers and the headers of the wheels ``proxsuite`` (the QP solver)
and ``cmeel-eigen`` (Eigen) are needed, all build requirements in pyproject.toml: SymPy and
CasADi are not used at build time.
"""

import os
import sys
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
    """build_ext that builds the extensions in parallel (ProxSuite's translation unit takes most of it)."""

    def finalize_options(self) -> None:
        super().finalize_options()
        if self.parallel is None:
            self.parallel = os.cpu_count() or 1


setup(
    cmdclass={"build_ext": BuildExt},
    ext_modules=[
        Extension(
            "wair.kernels._ext",
            sources=["src/wair/kernels/_ext.c", "src/wair/kernels/zoh.c", *GENERATED],
            include_dirs=["generated", "src/wair/kernels", numpy.get_include()],
            extra_compile_args=["-O3", "-fno-math-errno", "-std=c99"],
        ),
        Extension(
            "wair.control._mpc",
            sources=[MPC_CORE, f"{COMPILED}/_mpc.cpp"],
            depends=[f"{COMPILED}/wair_mpc.h"],
            include_dirs=[
                COMPILED,
                numpy.get_include(),
                _cmeel_include("", "proxsuite/proxqp/dense/dense.hpp"),
                _cmeel_include("eigen3", "Eigen/Core"),
            ],
            # -g0: no debug information (Python's flags have -g; it makes ProxSuite's build 20% slower).
            extra_compile_args=["-O3", "-std=c++17", "-g0"],
            language="c++",
        ),
    ],
)
