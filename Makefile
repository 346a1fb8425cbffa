# Two entry points: `make paper` (set up, then the paper's terrain study) and `make test`
# (the default suite); `make test-slow` runs the long end-to-end tests besides.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup paper test test-slow bench

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $(STAMP)

setup: $(STAMP)

paper: $(STAMP)
	$(BIN)/towcable equilibrium
	$(BIN)/towcable study terrain

# The tests start many Python processes (the CLI, figure processes, Dask workers): the
# sources' bytecode is compiled once here rather than in each of them.
BYTECODE := $(BIN)/python -m compileall -q towcable optimizer fmi fmu_build model tests

# The default suite runs on every core, a test file to a worker (its module fixtures built once).
test: $(STAMP)
	$(BYTECODE)
	$(BIN)/python -m pytest -q -n auto --dist loadfile

test-slow: $(STAMP)
	$(BYTECODE)
	$(BIN)/python -m pytest -q -m slow

bench: $(STAMP)
	$(BIN)/python benchmarks/fmu_calls.py
	$(BIN)/python benchmarks/solve.py
	$(BIN)/python benchmarks/guidance.py
