# Every target sets itself up: system packages (apt-get), .venv, pip install. Safe to re-run.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
export PYOPENGL_PLATFORM ?= osmesa

.PHONY: setup system-deps browser-deps test demo bench bench-iga clean

setup: $(STAMP)

# OSMesa is the default GL backend; EGL (libegl1 + Mesa's EGL driver) is the second one.
system-deps:
	@if ldconfig -p | grep -q 'libOSMesa.so' && ldconfig -p | grep -q 'libEGL_mesa.so'; then :; else \
	  echo "gazeiga: installing system packages libosmesa6 libegl1 libegl-mesa0 libgl1-mesa-dri (apt-get)"; \
	  if [ "$$(id -u)" = 0 ]; then SUDO=; else SUDO=sudo; fi; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq \
	    libosmesa6 libegl1 libegl-mesa0 libgl1-mesa-dri >/dev/null; fi

# The review page's tests drive Debian's Chromium (with the Python playwright package: no browser download).
browser-deps:
	@if [ -x /usr/bin/chromium ]; then :; else \
	  echo "gazeiga: installing the system package chromium for the review page's tests (apt-get)"; \
	  if [ "$$(id -u)" = 0 ]; then SUDO=; else SUDO=sudo; fi; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq chromium >/dev/null; fi

$(STAMP): pyproject.toml
	@$(MAKE) --no-print-directory system-deps
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@echo "gazeiga: installing the project into $(VENV)"
	@$(PY) -m pip install -q --disable-pip-version-check -e '.[test,farm]'
	@touch $(STAMP)

# Both cores: each test file runs whole in one of TEST_WORKERS processes (0 = in this one).
TEST_WORKERS ?= 2
test: $(STAMP) browser-deps
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile

# The main job: a real run in renders/demo with round 1 rendered (kept if it exists already).
demo: $(STAMP)
	@if [ -d renders/demo ]; then \
	  echo "renders/demo exists: showing its status (remove it to start over)"; \
	  $(VENV)/bin/gazeiga status renders/demo; \
	else \
	  $(VENV)/bin/gazeiga new renders/demo --scene scenes/crossing.toml --seed 7; \
	fi
	@echo "(the commands above are in $(VENV)/bin: run '. $(VENV)/bin/activate' first, or prefix them)"

bench: $(STAMP)
	$(PY) benchmarks/bench_render.py
	$(PY) benchmarks/bench_farm.py

bench-iga: $(STAMP)
	$(PY) benchmarks/bench_iga.py --readme $(BENCH_IGA_ARGS)

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .hypothesis
