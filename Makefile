# LSVLS: `make run` installs everything and runs the simulated system with its report;
# `make test` installs everything and runs lint + the whole test suite (benchmarks: `make bench`);
# `make scenarios` runs the scenario suite without ROS and writes docs/scenarios.md (+ .json).
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
SRC_PATHS := $(subst $(eval) ,:,$(wildcard $(CURDIR)/src/*))
export PYTHONPATH := $(SRC_PATHS)$(if $(PYTHONPATH),:$(PYTHONPATH))
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
LAPS ?= 2
OUT ?= out

.PHONY: install run test lint bench bench-graph scenarios colcon clean

install: $(VENV)/.installed

$(VENV)/.installed: requirements.txt
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.txt
	@touch $@

run: install
	$(PY) -m lsvls_bringup.main --laps $(LAPS) --out $(OUT)

lint: install
	$(VENV)/bin/ruff check src test scripts

test: install lint
	$(PY) -m pytest test --ignore=test/benchmarks

scenarios: install
	$(PY) -m lsvls_bringup.scenarios --workers 2 --md docs/scenarios.md --json docs/scenarios.json

bench: install
	$(PY) -m pytest test/benchmarks --benchmark-enable --benchmark-only -p no:cacheprovider

bench-graph: install
	$(PY) scripts/bench_graph.py --ref $(or $(REF),HEAD~1)

colcon: install
	$(VENV)/bin/colcon build --base-paths src --build-base build --install-base install

clean:
	rm -rf build install log out .pytest_cache
