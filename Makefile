# wair: model -> codegen -> generated C -> compiled runtime -> controller -> simulation.
# Every target sets up what it needs in .venv from the repo's own files.

PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(VENV)/bin/pip
BUILD_INPUTS := pyproject.toml setup.py $(wildcard src/wair/kernels/*.c src/wair/kernels/*.h) \
  $(wildcard src/wair/control/compiled/*) $(wildcard src/wair/sim/compiled/*) \
  $(wildcard generated/*.h generated/*/*.c generated/*/*.h)

.PHONY: all sim test bench codegen lint format clean

all: test

$(VENV)/created:
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --upgrade pip
	touch $@

# The runtime: compiles generated/ into wair.kernels._ext and the MPC step into wair.control._mpc (a C/C++
# compiler; NumPy, ProxSuite and Eigen headers come from their wheels in the isolated build).
$(VENV)/runtime: $(VENV)/created $(BUILD_INPUTS)
	$(PIP) install --quiet -e .
	touch $@

# Test, codegen and benchmark tools (SymPy, CasADi, Pinocchio, pytest, ruff, other QP solvers).
$(VENV)/dev: $(VENV)/runtime
	$(PIP) install --quiet -e '.[bench]'
	touch $@

# Offscreen rendering of the MuJoCo plant: EGL with Mesa's software rasteriser, from Debian's
# packages when they are missing and this is root; without them runs still work and say so.
EGL_PACKAGES := libegl1 libegl-mesa0 libgl1-mesa-dri
$(VENV)/render: $(VENV)/created
	@if ! ldconfig -p 2>/dev/null | grep -q libEGL_mesa; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    apt-get install -y -qq --no-install-recommends $(EGL_PACKAGES) >/dev/null 2>&1 || \
	    { apt-get update -qq >/dev/null 2>&1 && apt-get install -y -qq --no-install-recommends $(EGL_PACKAGES) >/dev/null 2>&1; } || \
	    echo "wair: could not install $(EGL_PACKAGES): MuJoCo runs will draw their animation from the log"; \
	  else echo "wair: no EGL here and no root to install $(EGL_PACKAGES): MuJoCo runs will draw from the log"; fi; \
	fi
	touch $@

sim: $(VENV)/runtime $(VENV)/render
	$(VENV)/bin/wair simulate --out out/sim

test: $(VENV)/dev $(VENV)/render
	$(VENV)/bin/pytest -q

bench: $(VENV)/dev $(VENV)/render
	$(PY) benchmarks/bench_codegen.py
	$(PY) benchmarks/bench_dynamics.py
	$(PY) benchmarks/bench_mpc.py
	$(PY) benchmarks/bench_hrom.py
	$(PY) benchmarks/bench_linearise.py
	$(PY) benchmarks/bench_hrom_mpc.py
	$(PY) benchmarks/bench_mujoco.py
	$(PY) benchmarks/bench_montecarlo.py

# Regenerate generated/ from models/ (deterministic), then rebuild the extension.
codegen: $(VENV)/dev
	PYTHONHASHSEED=0 $(PY) -m codegen
	$(PIP) install --quiet -e .
	touch $(VENV)/runtime $(VENV)/dev

lint: $(VENV)/dev
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

format: $(VENV)/dev
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

clean:
	rm -rf build src/*.egg-info src/wair/*.so out
