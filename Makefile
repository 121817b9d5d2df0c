# Both entry points create .venv and install what they need, so they work on a fresh machine.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
WHEELS := $(VENV)/wheels
# The package is installed from a wheel built from these, as a user installs it, with its
# solvers compiled by the build (setup.py): an edit to any of them builds it again.
SOURCES := pyproject.toml setup.py $(shell find src -name '*.py')

.PHONY: demo test test-all lint coverage mutation bench clean

# What the build and the tests need (pyproject.toml's build requirements, dependencies, and test
# and serve extras) goes into the venv first, so that the build runs in it: pip's isolated build
# environment would install NumPy and Numba once more.
REQUIREMENTS := import tomllib; p = tomllib.load(open("pyproject.toml", "rb")); \
	print("\n".join(p["build-system"]["requires"] + p["project"]["dependencies"] + p["project"]["optional-dependencies"]["test"] + p["project"]["optional-dependencies"]["serve"]))

$(STAMP): $(SOURCES)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/python -c '$(REQUIREMENTS)' > $(VENV)/requirements.txt
	$(BIN)/pip install --quiet -r $(VENV)/requirements.txt
	# setuptools' build/ keeps the files of earlier builds: a module moved or deleted since would
	# stay in the wheel.
	rm -rf $(WHEELS) build/lib.* build/bdist.*
	@echo "building vlcpose and compiling its solvers (about a minute on 2 cores)"
	$(BIN)/pip wheel --quiet --no-deps --no-build-isolation --wheel-dir $(WHEELS) .
	$(BIN)/pip install --quiet --force-reinstall --no-deps $(WHEELS)/vlcpose-*.whl
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/vlcpose demo

# The tests run on every core; the slow ones (compiling, installing) wait in subprocesses, so
# work-stealing keeps both cores busy. `make test` is the fast tier a developer runs after each
# change; `make test-all` (and .ci/run) adds the tests marked slow: long end-to-end runs, the
# wheel test, which installs the wheel built above in a fresh venv (tests/jit/test_precompile.py),
# and the service's page in headless Chromium (installed by tests/service/chromium.sh when
# missing) with its load test.
PYTEST := VLCPOSE_WHEEL="$$(ls $(WHEELS)/vlcpose-*.whl)" $(BIN)/python -m pytest -q -n auto --dist worksteal

test: $(STAMP)
	$(PYTEST) -m "not slow"

# Without the browser (and root to install it) the page's test skips, saying why; where
# VLCPOSE_REQUIRE_BROWSER is set (.ci/run) it fails instead.
BROWSER := import tomllib; print("\n".join(tomllib.load(open("pyproject.toml", "rb"))["project"]["optional-dependencies"]["browser"]))

test-all: $(STAMP)
	sh tests/service/chromium.sh || [ -z "$$VLCPOSE_REQUIRE_BROWSER" ]
	$(BIN)/python -c '$(BROWSER)' > $(VENV)/browser-requirements.txt
	$(BIN)/pip install --quiet -r $(VENV)/browser-requirements.txt
	$(PYTEST)

# The rules the tools keep (pyproject.toml's [tool.ruff] and [tool.mypy]): ruff's lint and its
# format, one line length, and mypy on the package; .ci/run runs it.
lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

# The suite's measures (docs/testing.md), with the dev extra's tools: line coverage of the
# pure-Python modules, and mutation testing of them (an hour or more on 2 cores).
DEV := $(VENV)/.dev-installed
DEV_REQUIREMENTS := import tomllib; print("\n".join(tomllib.load(open("pyproject.toml", "rb"))["project"]["optional-dependencies"]["dev"]))

$(DEV): $(STAMP) pyproject.toml
	$(BIN)/python -c '$(DEV_REQUIREMENTS)' > $(VENV)/dev-requirements.txt
	$(BIN)/pip install --quiet -r $(VENV)/dev-requirements.txt
	touch $(DEV)

coverage: $(DEV)
	$(BIN)/python tools/coverage.py

mutation: $(DEV)
	$(BIN)/python tools/mutation.py

bench: $(STAMP)
	$(BIN)/pip install --quiet "$$(ls $(WHEELS)/vlcpose-*.whl)[test,bench]"
	$(BIN)/python benchmarks/bench_solvers.py
	$(BIN)/python benchmarks/bench_accuracy.py
	$(BIN)/python benchmarks/bench_vlc.py
	$(BIN)/python benchmarks/bench_tracking.py

clean:
	rm -rf $(VENV) build src/*.egg-info .pytest_cache .hypothesis

# The transmitter firmware: make firmware, make firmware-test.
include firmware/firmware.mk
