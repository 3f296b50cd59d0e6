"""``wair.kernels.export``: the generated C exported as a CMake project, built with CMake, linked
into a C++ program through ``find_package(wair)`` (from the install prefix and from the build
folder), whose numbers are compared with those of ``wair.kernels`` (the same C, compiled by
setup.py with the same floating-point flags: bit for bit)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path, PurePosixPath

import numpy as np
import pytest

import wair
from wair.kernels import EMITTERS, Compiled, _ext
from wair.kernels.export import export_files

REPO = Path(__file__).resolve().parents[1]
#: CMake: the test extra's (``cmake`` from PyPI, beside this Python), else the machine's.
CMAKE = shutil.which(
    "cmake", path=os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")])
)

#: Reads records "name n mode" then each input but p for n states and p, from stdin; prints the
#: status and every output at full precision. mode "registry": through wair_registry.h (the batch
#: form for n > 1 where there is one); "direct": the emitter's own function (mass_matrix_and_bias).
#: "list": the registry's table.
PROGRAM = r"""
#include <cstdio>
#include <cstring>
#include <iostream>
#include <string>
#include <vector>
#include <wair/wair_registry.h>

#define CAT3(a, b, c) a##b##c
#define FN(emitter, name) CAT3(wair_, emitter, name)

static void print(const std::vector<double> &v) {
  for (double x : v) std::printf("%.17g\n", x);
}

int main() {
  std::string name, mode;
  long n;
  while (std::cin >> name) {
    if (name == "list") {
      for (int i = 0; i < WAIR_N_FUNCTIONS; i++) {
        const wair_function_info &f = WAIR_FUNCTIONS[i];
        std::printf("%s %d %d %d", f.name, f.n_in, f.n_out, f.batch != nullptr);
        for (int j = 0; j < f.n_in; j++)
          std::printf(" %s:%d:%s", f.in_names[j], f.in_sizes[j], f.in_kinds[j]);
        for (int j = 0; j < f.n_out; j++)
          std::printf(" %s:%d:%d", f.out_names[j], f.out_sizes[j], f.out_ndim[j]);
        std::printf("\n");
      }
      continue;
    }
    std::cin >> n >> mode;
    const wair_function_info *f = wair_find_function(name.c_str());
    if (f == nullptr) return 2;
    std::vector<std::vector<double>> in(f->n_in), out(f->n_out);
    std::vector<const double *> in_p(f->n_in);
    std::vector<double *> out_p(f->n_out);
    std::vector<long> stride(f->n_in);
    for (int i = 0; i < f->n_in; i++) {
      const bool shared = i == f->n_in - 1;
      in[i].resize((shared ? 1 : n) * f->in_sizes[i]);
      for (double &x : in[i]) std::cin >> x;
      in_p[i] = in[i].data();
      stride[i] = shared ? 0 : f->in_sizes[i];
    }
    for (int j = 0; j < f->n_out; j++) {
      out[j].resize(n * f->out_sizes[j]);
      out_p[j] = out[j].data();
    }
    long status = 0;
    if (mode == "direct") {
      FN(WAIR_EMITTER_TOKEN, _mass_matrix_and_bias)(in_p[0], in_p[1], in_p[2], out_p[0], out_p[1]);
    } else if (n > 1 && f->batch != nullptr) {
      status = f->batch(n, in_p.data(), stride.data(), out_p.data());
    } else {
      for (long k = 0; k < n; k++) {
        std::vector<const double *> ik(f->n_in);
        std::vector<double *> ok(f->n_out);
        for (int i = 0; i < f->n_in; i++) ik[i] = in_p[i] + k * stride[i];
        for (int j = 0; j < f->n_out; j++) ok[j] = out_p[j] + k * f->out_sizes[j];
        status = f->kernel(ik.data(), ok.data());
        if (status != 0) break;
      }
    }
    std::printf("status %ld\n", status);
    for (const auto &o : out) print(o);
  }
  return 0;
}
"""

CONSUMER = """cmake_minimum_required(VERSION 3.16...3.31)
project(consumer CXX)
find_package(wair 0.1 REQUIRED)
add_executable(consumer consumer.cpp)
target_compile_features(consumer PRIVATE cxx_std_11)
target_compile_definitions(consumer PRIVATE WAIR_EMITTER_TOKEN=${wair_EMITTER})
target_link_libraries(consumer PRIVATE wair::wair)
"""


def _cmake(*args: str | Path, cwd: Path | None = None) -> None:
    done = subprocess.run([CMAKE, *map(str, args)], cwd=cwd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, f"cmake {' '.join(map(str, args))}:\n{done.stdout}\n{done.stderr}"


def _write(folder: Path, files: dict[str, bytes]) -> None:
    for relative, data in files.items():
        (folder / relative).parent.mkdir(parents=True, exist_ok=True)
        (folder / relative).write_bytes(data)


def _consumer(root: Path, prefix: Path) -> Path:
    """The C++ program built against the wair package found on CMAKE_PREFIX_PATH ``prefix``."""
    source = root / "src"
    source.mkdir(parents=True)
    (source / "CMakeLists.txt").write_text(CONSUMER)
    (source / "consumer.cpp").write_text(PROGRAM)
    _cmake("-S", source, "-B", root / "build", f"-DCMAKE_PREFIX_PATH={prefix}", "-DCMAKE_BUILD_TYPE=Release")
    _cmake("--build", root / "build", "-j", "1")
    return root / "build" / "consumer"


@pytest.fixture(scope="module", params=EMITTERS)
def programs(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> tuple[str, Path, Path]:
    """An emitter, and the C++ program linked to its export found at the install prefix and at
    the build folder."""
    assert CMAKE is not None, "cmake: expected the test extra's (pip install -e '.[test]')"
    emitter = request.param
    root = tmp_path_factory.mktemp(f"export_{emitter}")
    _write(root / "export", export_files(emitter))
    _cmake("-S", root / "export", "-B", root / "export-build")
    _cmake("--build", root / "export-build", "-j", "1")
    _cmake("--install", root / "export-build", "--prefix", root / "prefix")
    return (
        emitter,
        _consumer(root / "installed", root / "prefix"),
        _consumer(root / "tree", root / "export-build"),
    )


#: (half-range, size) of the inputs of the HROM's M and h (q: m and rad; v: m/s and rad/s) and of
#: the VLIP's functions (x: m, m/s; u: N; x_cop: m).
HROM = ((0.3, 6), (1.0, 6))
VLIP = ((0.5, 2), (30.0, 2), (0.1, 1))


def _states(rng: np.random.Generator, n: int, ranges: tuple[tuple[float, int], ...]) -> list[np.ndarray]:
    return [rng.uniform(-r, r, (n, size)) for r, size in ranges]


def _cases() -> list[tuple[str, str, list[np.ndarray]]]:
    """(function, mode, inputs but p, each (n, size)): one state and batches of the HROM and the
    VLIP, and the RK4 plants; the HROM's near Husky's stance (hips 0.25 m above the footholds)."""
    rng = np.random.default_rng(13)
    params = wair.HuskyParams()
    feet = (params.hip_offsets + [0.0, 0.0, -0.25]).reshape(1, 12)
    x = np.c_[rng.uniform(-0.05, 0.05, (1, 6)), rng.uniform(-0.2, 0.2, (1, 6))]
    weight = np.tile([0.0, 0.0, params.mass * params.gravity / 4], (1, 4))
    u = np.c_[weight + rng.uniform(-2, 2, (1, 12)), rng.uniform(0, 5, (1, 12))]
    push = np.array([[1.0, 0.0, -2.0]])
    step = [np.array([[1e-3]]), np.array([[20.0]])]
    return [
        ("mass_matrix_and_bias", "direct", _states(rng, 1, HROM)),
        ("mass_matrix_and_bias", "registry", _states(rng, 1, HROM)),
        ("mass_matrix_and_bias", "registry", _states(rng, 37, HROM)),  # two blocks of 16 and a remainder
        ("vlip_com_accel", "registry", _states(rng, 21, VLIP)),
        ("vlip_linearise", "registry", _states(rng, 1, VLIP)),
        ("vlip_linearise", "registry", _states(rng, 5, VLIP)),
        ("vlip_com_accel_rk4", "registry", _states(rng, 1, VLIP) + step),
        ("foothold_state_derivative_rk4", "registry", [x, u, feet, push, *step]),
    ]


def _run(program: Path, cases: list[tuple[str, str, list[np.ndarray]]], p: np.ndarray) -> list[list[float]]:
    """Each case's status and outputs (flattened, in order) from the C++ program."""
    request = []
    for name, mode, inputs in cases:
        request.append(f"{name} {len(inputs[0])} {mode}")
        request += [" ".join(repr(float(v)) for v in a.ravel()) for a in [*inputs, p]]
    done = subprocess.run([program], input="\n".join(request), capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    results = []
    for line in done.stdout.splitlines():
        if line.startswith("status"):
            results.append([float(line.split()[1])])
        else:
            results[-1].append(float(line))
    return results


def _python(emitter: str, cases: list[tuple[str, str, list[np.ndarray]]]) -> list[np.ndarray]:
    """Each case's status and outputs from wair.kernels (one state as (size,) arrays)."""
    model = Compiled(None, emitter)
    results = []
    for name, _, inputs in cases:
        kernel = model.kernel(name)
        out = kernel(*[a[0] if len(a) == 1 else a for a in inputs], model.parameter_vector)
        outs = out if isinstance(out, tuple) else (out,)
        status = -1.0 if len(inputs[0]) > 1 and kernel.vectorised else 0.0  # a batch's "all finite"
        results.append(np.concatenate([[status], *(np.ravel(o) for o in outs)]))
    return results


def test_cpp_program_linked_by_find_package_gives_pythons_numbers(programs: tuple[str, Path, Path]) -> None:
    emitter, installed, tree = programs
    p = Compiled(None, emitter).parameter_vector
    cases = _cases()
    expected = _python(emitter, cases)
    for program in (installed, tree):
        got = _run(program, cases, p)
        assert len(got) == len(cases)
        for (name, mode, inputs), c_out, py_out in zip(cases, got, expected):
            where = f"{program.parent.parent.name}: {name} ({mode}, n={len(inputs[0])})"
            assert len(c_out) == len(py_out), where
            np.testing.assert_allclose(c_out, py_out, rtol=1e-13, atol=1e-300, err_msg=where)
            # The same C with the same flags (ISO C99, no FMA contraction): the same bits.
            assert np.array_equal(np.asarray(c_out), py_out), where


def test_exported_registry_lists_the_manifests_functions(programs: tuple[str, Path, Path]) -> None:
    emitter, installed, _ = programs
    done = subprocess.run([installed], input="list\n", capture_output=True, text=True, timeout=60, check=True)
    manifest = json.loads((Path(wair.get_include()) / "manifest.json").read_text())
    expected = []
    for fn in manifest["functions"]:
        ins = [f"{a['name']}:{a['size']}:{a['kind']}" for a in fn["inputs"]]
        outs = [f"{o['name']}:{int(np.prod(o['shape']))}:{len(o['shape'])}" for o in fn["outputs"]]
        head = f"{fn['name']} {len(ins)} {len(outs)} {int(fn.get('vectorised', False))}"
        expected.append(" ".join([head, *ins, *outs]))
    assert done.stdout.splitlines() == expected
    assert sorted(fn["name"] for fn in manifest["functions"]) == sorted(_ext.names())


@pytest.mark.parametrize("emitter", EMITTERS)
def test_export_is_deterministic_and_copies_the_generated_c(emitter: str) -> None:
    files = export_files(emitter)
    assert files == export_files(emitter)
    assert list(files) == sorted(files)
    generated = {f.name: f.read_bytes() for f in (REPO / "generated" / emitter).iterdir()}
    copied = {PurePosixPath(path).name: data for path, data in files.items()}
    assert {name: copied[name] for name in generated} == generated  # every file, byte for byte
    assert f"include/wair/wair_{emitter}.h" in files
    other = next(e for e in EMITTERS if e != emitter)
    assert not any(other.encode() in path.encode() for path in files)
    assert b"@" not in files["CMakeLists.txt"] and b"@" not in files["cmake/wairConfig.cmake"]


@pytest.mark.parametrize("emitter", ["", "SymPy", "numpy", None, 1])
def test_bad_emitter_is_refused_naming_the_choices(emitter: object) -> None:
    with pytest.raises(ValueError, match=r"emitter: expected one of \('sympy', 'casadi'\)"):
        export_files(emitter)  # type: ignore[arg-type]


def test_get_include_holds_the_generated_headers() -> None:
    include = Path(wair.get_include())
    assert include == REPO / "generated"  # a checkout: the repository's generated C
    for header in ("wair_registry.h", "sympy/wair_sympy.h", "casadi/wair_casadi.h"):
        assert (include / header).is_file(), header
    assert "get_include" in dir(wair)


def test_an_export_builds_under_a_strict_robot_build_and_refuses_a_shared_prefix(tmp_path: Path) -> None:
    """-Wall -Wextra -Werror over the whole tree builds; installing over another emitter's export
    fails naming both (its registry and package files would name the wrong library)."""
    _write(tmp_path / "export", export_files("casadi"))
    build, prefix = tmp_path / "build", tmp_path / "prefix"
    _cmake(
        "-S",
        tmp_path / "export",
        "-B",
        build,
        "-DCMAKE_C_FLAGS=-Wall -Wextra -Werror",
        "-DCMAKE_INSTALL_LIBDIR=lib",
    )
    _cmake("--build", build, "-j", "1")
    config = prefix / "lib" / "cmake" / "wair" / "wairConfig.cmake"
    config.parent.mkdir(parents=True)
    config.write_text('set(wair_EMITTER "sympy")\n')  # what the sympy export installs there
    done = subprocess.run([CMAKE, "--install", build, "--prefix", prefix], capture_output=True, text=True)
    assert done.returncode != 0 and "holds another emitter's export" in done.stderr, done.stderr
    assert not (prefix / "include").exists()
    config.unlink()
    _cmake("--install", build, "--prefix", prefix)
    assert (prefix / "include" / "wair" / "wair_casadi.h").is_file()
