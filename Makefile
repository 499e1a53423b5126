# Two commands do everything on a fresh machine:
#   make demo   -- replay a crash bag through the live node and print a summary
#   make test   -- lint + the whole test suite
# Both create/refresh the virtual environment .venv (Python 3.11) first.
SHELL := /bin/bash
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
# Every process that starts ROS here stays on loopback (ROS_NOTES.md); tests pick their own domain.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export NUMBA_CACHE_DIR := $(CURDIR)/.numba_cache
export MPLBACKEND := Agg

.PHONY: venv test demo lint bench validate clean

venv: $(STAMP)

$(STAMP): requirements.txt setup.py package.xml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.txt
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	@touch $(STAMP)

lint: venv
	$(VENV)/bin/ruff check cspine_ros test benchmarks tools

test: venv lint
	$(PY) -m pytest

demo: venv
	ROS_DOMAIN_ID=$${ROS_DOMAIN_ID:-42} $(VENV)/bin/cspine-demo

validate: venv
	$(VENV)/bin/cspine-validate -m full_cervical -o validation/full_cervical
	$(VENV)/bin/cspine-validate -m upper_cervical -o validation/upper_cervical
	$(VENV)/bin/cspine-validate -m upper_cervical_damped -o validation/upper_cervical_damped
	$(VENV)/bin/cspine-validate --mount vehicle -m upper_cervical -o validation/vehicle
	$(VENV)/bin/cspine-validate --mount vehicle -m full_cervical -o validation/vehicle_full_cervical

bench: venv
	$(PY) benchmarks/bench_engine.py
	$(PY) benchmarks/bench_criteria.py
	$(PY) benchmarks/bench_offline.py --repeats 3 --workers 2
	$(PY) benchmarks/bench_batch.py --runs 1000
	ROS_DOMAIN_ID=$${ROS_DOMAIN_ID:-57} $(PY) benchmarks/bench_node.py --model seed --sweep 1000,2000,3000,4000,5000,6000,8000,10000

clean:
	rm -rf $(VENV) .numba_cache build install log .pytest_cache
