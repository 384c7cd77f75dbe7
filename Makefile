# embevo: two commands on a fresh machine.
#   make run   -> virtual environment, install, Experiment 3 with its defaults
#   make test  -> virtual environment, install with test extras, ruff, pytest
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: run test lint bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/pip install --quiet -e '.[test]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/embevo run exp3 --out results/exp3 --force

test: $(STAMP)
	$(BIN)/ruff check src tests benchmarks studies
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python benchmarks/core.py
	$(BIN)/python benchmarks/sim_throughput.py
	$(BIN)/python benchmarks/experiment.py
	$(BIN)/python benchmarks/sweep.py

clean:
	rm -rf $(VENV) results .pytest_cache
