# mjquad — thin aliases. Two commands on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
# Off-screen rendering on Mesa's EGL (headless); must be set before mujoco is imported.
export MUJOCO_GL ?= egl

.PHONY: demo test bench install clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

install: $(STAMP)

# The main job: fly the demo flight and write its video, plots and metrics.
demo: $(STAMP)
	$(BIN)/mjquad run formation --controller mpc --out runs/demo --overwrite

# The linter (configuration in pyproject.toml), then the whole test suite, headless (rendering included),
# on every core (pytest-xdist; a test file's tests stay on one worker, so its module fixtures fly once,
# except the files tests/conftest.py lets spread, the README's examples), with the 15 slowest tests.
test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q -n auto --dist loadgroup --durations=15

# Speed, measured (never asserted in tests); writes BENCHMARKS.md.
bench: $(STAMP)
	$(BIN)/python bench/run_all.py

clean:
	rm -rf runs .pytest_cache
