"""Builds the extension ``wair.kernels._ext`` from the committed C in ``generated/``.

Only a C compiler and NumPy's headers are needed: SymPy and CasADi are not used at build time.
"""

import numpy
from setuptools import Extension, setup

GENERATED = [
    "generated/sympy/wair_sympy.c",
    "generated/casadi/wair_casadi.c",
    "generated/casadi/wair_casadi_impl.c",
]

setup(
    ext_modules=[
        Extension(
            "wair.kernels._ext",
            sources=["src/wair/kernels/_ext.c", "src/wair/kernels/zoh.c", *GENERATED],
            include_dirs=["generated", "src/wair/kernels", numpy.get_include()],
            extra_compile_args=["-O3", "-fno-math-errno", "-std=c99"],
        )
    ]
)
