# embevo: two commands on a fresh machine.
#   make run   -> virtual environment, install, Experiment 3 with its defaults
#   make test  -> virtual environment, install with test extras, Debian's chromium,
#                 mosquitto and the AVR toolchain if missing (apt), ruff, pytest on two
#                 workers (pytest-xdist, a test module to a worker)
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

SUDO   := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
SYSTEM := chromium mosquitto
# Debian packages the tests drive: Chromium for the dashboard's browser tests, mosquitto
# (an MQTT broker) for the radio between robot processes
TOOLCHAIN := gcc make pkg-config gcc-avr avr-libc binutils-avr simavr libsimavr-dev libelf-dev
# and for the firmware export: gcc for the host, avr-gcc and avr-libc for the ATmega328P,
# simavr and its library (the tests talk to the simulated chip over its UART)

.PHONY: run test lint bench clean system

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/pip install --quiet -e '.[test]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/embevo run exp3 --out results/exp3 --force

system:
	@missing=""; for p in $(SYSTEM); do command -v $$p >/dev/null 2>&1 || [ -x /usr/sbin/$$p ] || missing="$$missing $$p"; done; \
	for p in $(TOOLCHAIN); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then echo "installing$$missing with apt"; \
	  $(SUDO) apt-get update -qq && $(SUDO) apt-get install -y -qq $$missing >/dev/null; fi

test: $(STAMP) system
	$(BIN)/ruff check src tests benchmarks studies
	$(BIN)/python -m pytest -q -n 2 --dist loadfile

bench: $(STAMP) system
	$(BIN)/python benchmarks/core.py
	$(BIN)/python benchmarks/sim_throughput.py
	$(BIN)/python benchmarks/cold_compile.py
	$(BIN)/python benchmarks/experiment.py
	$(BIN)/python benchmarks/sweep.py
	$(BIN)/python benchmarks/firmware.py

clean:
	rm -rf $(VENV) results .pytest_cache
