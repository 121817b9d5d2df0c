# Both entry points create .venv and install what they need, so they work on a fresh machine.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
WHEELS := $(VENV)/wheels
# The package is installed from a wheel built from these, as a user installs it, with its
# solvers compiled by the build (setup.py): an edit to any of them builds it again.
SOURCES := pyproject.toml setup.py $(shell find src -name '*.py')

.PHONY: demo test bench clean

$(STAMP): $(SOURCES)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	rm -rf $(WHEELS)
	@echo "building vlcpose and compiling its solvers (about 4 minutes on 2 cores)"
	$(BIN)/pip wheel --quiet --no-deps --wheel-dir $(WHEELS) .
	$(BIN)/pip install --quiet --force-reinstall --no-deps $(WHEELS)/vlcpose-*.whl
	$(BIN)/pip install --quiet "$$(ls $(WHEELS)/vlcpose-*.whl)[test]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/vlcpose demo

# The wheel test installs the wheel built above in a fresh venv (tests/test_precompile.py). The
# tests run on every core; the slow ones (compiling, installing) wait in subprocesses, so
# work-stealing keeps both cores busy.
test: $(STAMP)
	VLCPOSE_WHEEL="$$(ls $(WHEELS)/vlcpose-*.whl)" $(BIN)/python -m pytest -q -n auto --dist worksteal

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
