# Every target sets itself up: system packages (apt-get), .venv, pip install. Safe to re-run.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
# The application installs from this lock (every package at an exact version, with hashes); pyproject.toml
# keeps the library's ranges. `make lock` regenerates it; `make test-latest` tries the newest allowed releases.
LOCK := requirements.lock
UV := .venv-lock/bin/uv
UV_VERSION := 0.13.15
export PYOPENGL_PLATFORM ?= osmesa

.PHONY: setup system-deps browser-deps blender-deps test-blender test test-latest lock demo bench bench-iga bench-serve fuzz-serve docs clean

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

# A venv made from another lock is rebuilt whole, so it holds exactly the lock's packages (nothing left over).
$(STAMP): pyproject.toml $(LOCK)
	@$(MAKE) --no-print-directory system-deps
	@if [ -d $(VENV) ] && ! cmp -s $(LOCK) $(VENV)/installed.lock; then \
	  echo "gazeiga: $(LOCK) changed: rebuilding $(VENV) from it"; rm -rf $(VENV); fi
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@echo "gazeiga: installing the locked packages and the project into $(VENV)"
	@$(PY) -m pip install -q --disable-pip-version-check --require-hashes --no-deps -r $(LOCK)
	@$(PY) -m pip install -q --disable-pip-version-check --no-deps -e .
	@$(PY) -m pip check -q >/dev/null || { $(PY) -m pip check; exit 1; }
	@cp $(LOCK) $(VENV)/installed.lock
	@touch $(STAMP)

# Regenerate the lock from pyproject.toml's ranges (runtime + the farm and test extras), newest allowed releases.
lock:
	@test -x $(UV) || { $(PYTHON) -m venv .venv-lock && .venv-lock/bin/pip install -q --disable-pip-version-check uv==$(UV_VERSION); }
	$(UV) pip compile pyproject.toml --extra test --extra farm --python-version 3.11 --generate-hashes --custom-compile-command "make lock" \
	  --quiet -o $(LOCK)
	@echo "gazeiga: $(LOCK) regenerated; run 'make test' (it rebuilds $(VENV) from the new lock) and commit the lock"

# The warning light, not a gate (CI does not run it): the suite on the newest releases pyproject allows, in its
# own venv, so a new release that breaks us is seen before `make lock` takes it in.
test-latest: browser-deps
	@$(MAKE) --no-print-directory system-deps
	rm -rf .venv-latest && $(PYTHON) -m venv .venv-latest
	.venv-latest/bin/pip install -q --disable-pip-version-check --upgrade -e '.[test,farm]'
	.venv-latest/bin/pip freeze --exclude-editable | grep -i -E '^(pyopengl|pyrender2|numpy|trimesh)=='
	.venv-latest/bin/python -m pytest -q -n $(TEST_WORKERS) --dist loadfile -p no:cacheprovider

# Both cores: each test file runs whole in one of TEST_WORKERS processes (0 = in this one).
TEST_WORKERS ?= 2
test: $(STAMP) browser-deps
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile

# The exports (BVH onto a take's skeleton, GLB of a character) read back by Debian's Blender (its own target:
# Blender is 180 packages; its glTF importer needs Debian's python3-numpy).
blender-deps:
	@if [ -x /usr/bin/blender ] && dpkg -s python3-numpy >/dev/null 2>&1; then :; else \
	  echo "gazeiga: installing the system packages blender python3-numpy for the BVH and glTF round trips (apt-get)"; \
	  if [ "$$(id -u)" = 0 ]; then SUDO=; else SUDO=sudo; fi; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq blender python3-numpy >/dev/null; fi

test-blender: $(STAMP) blender-deps
	$(PY) -m pytest -q -n 0 -m blender tests/blender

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
	$(PY) benchmarks/bench_motion.py
	$(PY) benchmarks/bench_gltf.py
	$(PY) benchmarks/bench_framing.py --takes

# The held-out cases: the first 20 ideals (40 cases a rater and error rate; 31 minutes for one gaze shift on a busy
# 2-core machine); BENCH_IGA_ARGS= for all 120.
BENCH_IGA_ARGS ?= --ideals 20
bench-iga: $(STAMP)
	$(PY) benchmarks/bench_iga.py --readme $(BENCH_IGA_ARGS)

# The served review under load: 50 raters voting at once on a real `gazeiga serve` (127.0.0.1) while a round renders.
bench-serve: $(STAMP)
	$(PY) benchmarks/bench_serve.py

# The served review fuzzed longer than `make test` does: 10,000 random requests against a real `gazeiga serve`
# (127.0.0.1), each followed by a valid vote; it prints the statuses seen (about 15 minutes on 2 busy cores).
FUZZ_EXAMPLES ?= 10000
fuzz-serve: $(STAMP)
	GAZEIGA_FUZZ_EXAMPLES=$(FUZZ_EXAMPLES) $(PY) -m pytest -q -n 0 -s -p no:cacheprovider tests/serve/test_serve_fuzz.py

# README.md's command list and docs/commands.md, from the --help texts (a test fails when they drift).
docs: $(STAMP)
	$(PY) -m gazeiga.cli.reference

clean:
	rm -rf $(VENV) .venv-latest .venv-lock build *.egg-info .pytest_cache .hypothesis
