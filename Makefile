# The two commands of the README: `make demo` and `make test`. Each sets itself up.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.crawler_ros-installed

.PHONY: demo test lint bench clean-venv

$(STAMP): setup.py setup.cfg package.xml
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "need Python >= 3.11, found " + sys.version.split()[0])'
	@test -x $(PY) || $(PYTHON) -m venv $(VENV) || { \
	  echo "python3 -m venv failed; installing python3-venv"; \
	  apt-get update -qq && apt-get install -y -qq python3-venv && $(PYTHON) -m venv $(VENV); }
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[ros,plot,test]"
	@touch $@

demo: $(STAMP)
	$(VENV)/bin/crawler-ros simulate config/demo_schedule.yaml

test: $(STAMP)
	$(VENV)/bin/ruff check crawler_ros test bench
	$(PY) -m pytest -q test

bench: $(STAMP)
	$(PY) bench/solver.py
	$(PY) bench/node.py

clean-venv:
	rm -rf $(VENV)
