"""Code generation: time of `python -m codegen`, and what `sympy.simplify` does to the C.

Emits M and h (the `mass_matrix_and_bias` function) twice with the SymPy emitter, once from
the raw expressions (what `make codegen` does) and once after `sympy.simplify`, compiles both
with the same flags into one C timing harness, and reports ns per call (median of 15 runs of
200000 calls each) and the time simplify takes. Run from the repository root.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import sympy as sp

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from _report import C_CLOCK, machine, write_result  # noqa: E402

from codegen import sympy_emitter  # noqa: E402
from models.functions import all_functions  # noqa: E402

HARNESS = (
    C_CLOCK
    + r"""int main(void) {
  double q[6] = {0.1, -0.2, 0.4, 0.3, -0.6, 0.2}, v[6] = {0.3, 0.1, -0.2, 1.0, -0.5, 0.7};
  double p[64] = {8.0, 9.81, 0.075, 0.001, 0.002, 0.0, 0.0967, 0.003, 0.0, 0.0, 0.1417};
  double M[36], h[6], sink = 0.0;
  for (int r = 0; r < 15; r++) {
    double t0 = now();
    for (int k = 0; k < 200000; k++) {
      q[3] += 1e-9;
      wair_sympy_mass_matrix_and_bias(q, v, p, M, h);
      sink += M[35] + h[5];
    }
    printf("%.3f\n", (now() - t0) / 200000 * 1e9);
  }
  fprintf(stderr, "%g\n", sink);
  return 0;
}
"""
)


def _time_variant(fn, folder: Path) -> float:
    files, _ = sympy_emitter.emit((fn,), "benchmark")
    for rel, text in files.items():
        (folder / rel).parent.mkdir(parents=True, exist_ok=True)
        (folder / rel).write_text(text)
    (folder / "main.c").write_text(HARNESS)
    exe = folder / "bench"
    subprocess.run(
        [
            "gcc",
            "-O3",
            "-fno-math-errno",
            "-std=c99",
            "-I",
            str(folder),
            str(folder / "main.c"),
            str(folder / "sympy/wair_sympy.c"),
            "-lm",
            "-o",
            str(exe),
        ],
        check=True,
    )
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split()
    times = sorted(float(t) for t in out)
    return times[len(times) // 2]


def main() -> None:
    t0 = time.perf_counter()
    env = dict(os.environ, PYTHONHASHSEED="0")
    with tempfile.TemporaryDirectory() as out:
        subprocess.run(
            [sys.executable, "-m", "codegen", "--out", out],
            cwd=ROOT,
            env=env,
            check=True,
            capture_output=True,
        )
    codegen_s = time.perf_counter() - t0

    fn = next(f for f in all_functions() if f.name == "mass_matrix_and_bias")
    t0 = time.perf_counter()
    simplified = replace(
        fn, outputs=tuple(replace(o, exprs=tuple(sp.simplify(e) for e in o.exprs)) for o in fn.outputs)
    )
    simplify_s = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as a, tempfile.TemporaryDirectory() as b:
        raw_ns = _time_variant(fn, Path(a))
        simp_ns = _time_variant(simplified, Path(b))
    lines = [
        f"Machine: {machine(sp)}.",
        "",
        "| step | result |",
        "| --- | --- |",
        f"| `python -m codegen` from clean (all functions, both emitters) | {codegen_s:.1f} s |",
        f"| bare C M+h, raw expressions + CSE (what `make codegen` emits) | {raw_ns:.0f} ns/call |",
        f"| bare C M+h, after `sympy.simplify` + CSE | {simp_ns:.0f} ns/call ({simp_ns / raw_ns:.2f}x) |",
        f"| time spent in `sympy.simplify` on M and h | {simplify_s:.1f} s |",
    ]
    write_result("codegen.md", "\n".join(lines))


if __name__ == "__main__":
    main()
