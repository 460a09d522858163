# The two commands of the README: `make demo` and `make test`. Each sets itself up.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.crawler_ros-installed

.PHONY: demo test bench clean-venv

# System packages are installed only as root; anyone else is told the exact command to run.
# $(call apt,PACKAGES,WHY) -- exits non-zero if they are still missing afterwards
define apt
if [ "$$(id -u)" = 0 ]; then \
  echo "$(2); installing $(1)"; apt-get update -qq && apt-get install -y -qq $(1); \
else \
  echo "$(2). Run this, then make again:" >&2; echo "    sudo apt-get install -y $(1)" >&2; false; \
fi
endef

# the compiled solver: its binding and the plain-C sources (setup.py lists the same files)
KERNEL := $(wildcard crawler_ros/model/_kernel*.[ch] crawler_ros/model/csrc/*.[ch])
# the standard interface packages PyPI lacks, built into the venv by crawler-ros build-interfaces
INTERFACES := crawler_ros/interfaces/build.py $(wildcard crawler_ros/interfaces/cmake/*.cmake) \
              $(wildcard crawler_ros/interfaces/definitions/*/*.* crawler_ros/interfaces/definitions/*/*/*)

$(STAMP): setup.py setup.cfg package.xml crawler_ros/requirements.py $(KERNEL) $(INTERFACES)
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "need Python >= 3.11, found " + sys.version.split()[0])'
	@test -x $(PY) || $(PYTHON) -m venv $(VENV) || { \
	  $(call apt,python3-venv,$(PYTHON) -m venv failed: python3-venv is missing) && \
	  $(PYTHON) -m venv $(VENV); }
	@{ command -v cc >/dev/null && $(PYTHON) -c 'import os, sys, sysconfig; sys.exit(not os.path.exists(os.path.join(sysconfig.get_paths()["include"], "Python.h")))'; } || { \
	  $(call apt,gcc python3-dev,the solver is compiled C: no C compiler or Python headers); }
	@{ command -v cmake && command -v c++; } >/dev/null || { \
	  $(call apt,cmake g++,the standard interfaces are built with cmake and a C++ compiler: one is missing); }
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[ros,plot,test,interfaces]"
	$(VENV)/bin/crawler-ros build-interfaces
	@touch $@

# DDS stays on this machine; crawler-ros demo picks a free ROS_DOMAIN_ID unless one is set
ROS_ENV := ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST AMENT_PREFIX_PATH=$(abspath $(VENV))

demo: $(STAMP)
	$(ROS_ENV) $(VENV)/bin/crawler-ros demo

# the tests of the built interfaces fail here, rather than skip, if they are missing
test: export CRAWLER_ROS_REQUIRE_INTERFACES = 1
test: $(STAMP)
	$(VENV)/bin/ruff check crawler_ros test bench
	$(VENV)/bin/mypy
	$(ROS_ENV) $(PY) -m pytest -q -n 4 --dist worksteal --durations=10 test

# the benchmarks are modules of the package bench/ (python -m bench.NAME, from here)
bench: $(STAMP)
	$(PY) -m bench.solver
	$(ROS_ENV) $(PY) -m bench.node
	$(ROS_ENV) $(PY) -m bench.recorder
	$(PY) -m bench.gaits
	$(PY) -m bench.sweep

clean-venv:
	rm -rf $(VENV)
