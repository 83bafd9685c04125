# Two commands set everything up: `make run` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp

.PHONY: run test test-stress bench chromium clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

## Start the simulator, the flight daemon and the console on http://127.0.0.1:8000
run: $(STAMP)
	$(VENV)/bin/helideck run

## Install everything, then run the whole suite
test: $(STAMP) chromium
	$(PY) -m pytest

## The whole suite twice beside two CPU-bound processes, then the realtime subset 10 times in a row (no reruns)
test-stress: $(STAMP) chromium
	$(PY) -m tests.stress

## Print the speed figures (driver, simulator, vision)
bench: $(STAMP)
	$(VENV)/bin/helideck bench all --json

# Browser tests drive the system's headless Chromium; install it when missing.
chromium:
	@command -v chromium >/dev/null 2>&1 || { \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && $$SUDO apt-get install -y -qq chromium >/dev/null; }

clean:
	rm -rf $(VENV) .pytest_cache .benchmarks build *.egg-info
