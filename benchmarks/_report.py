"""What every benchmark shares: the machine line and where its results are written."""

from __future__ import annotations

import platform
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def cpu() -> str:
    """The processor's model name (Linux), else what ``platform`` knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine(*modules) -> str:
    """One line: platform, processor, cores, Python and the versions of ``modules``."""
    import os

    versions = ", ".join(f"{m.__name__} {m.__version__}" for m in modules)
    python = platform.python_version()
    return f"{platform.platform()}; {cpu()}; {os.cpu_count()} CPUs; Python {python}; {versions}"


#: The head of the C timing harnesses: includes and a monotonic clock in seconds.
C_CLOCK = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include "sympy/wair_sympy.h"
static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}
"""


def write_result(name: str, text: str) -> Path:
    """Print ``text`` and write it to ``benchmarks/results/<name>``."""
    print(text)
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / name
    path.write_text(text + "\n")
    return path
