# Two entry points: `make paper` (set up, then the paper's terrain study) and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup paper test bench

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $(STAMP)

setup: $(STAMP)

paper: $(STAMP)
	$(BIN)/towcable equilibrium
	$(BIN)/towcable study terrain

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python benchmarks/fmu_calls.py
	$(BIN)/python benchmarks/solve.py
	$(BIN)/python benchmarks/guidance.py
