# tasched_ros: the two commands are `make night` and `make test`; both set everything up first.
#
#   make setup        venv + pinned wheels + tasched_interfaces (rosidl) + tasched_ros (editable)
#   make test         the whole pytest suite (style, contract over DDS, core)
#   make night        one simulated 24 h night, 20 sites, 1000 fields (make night-small: 2 sites)
#   make lint         ruff over the tree
#   make interfaces   rebuild tasched_interfaces (done automatically when msg_defs/ changes)
#   make clean        remove build products (never the venv); `make distclean` also the venv
#
# PYTHON=python3.12 make setup   builds the venv with another CPython (3.10-3.13 have wheels).
# Every step is guarded by a stamp file in $(VENV)/.stamps, so re-running is cheap.

SHELL := /bin/bash
.SHELLFLAGS := -euo pipefail -c
.DEFAULT_GOAL := help

PYTHON ?= python3
VENV ?= .venv
VPY := $(VENV)/bin/python
STAMPS := $(VENV)/.stamps
IFACE_BUILD := $(VENV)/.build/tasched_interfaces
JOBS ?= 2

# Network rule: DDS discovery stays on this machine unless the caller says otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export PYTHONDONTWRITEBYTECODE := 1
# Started from inside another ROS-wheels Python process? Its bootstrap guard would stop this
# venv's interpreter from setting its own library path, so drop the guard and that path.
ifneq ($(_ROS_WHEELS_BOOTSTRAP_COMPLETE),)
unexport _ROS_WHEELS_BOOTSTRAP_COMPLETE
unexport LD_LIBRARY_PATH
endif

MSG_SOURCES := $(shell find msg_defs -type f -not -name '*~' | sort)
PKG_SOURCES := setup.py setup.cfg package.xml resource/tasched_ros tools/ros_venv.py

.PHONY: help setup test night night-small lint interfaces clean distclean

help:
	@sed -n '2,11p' Makefile | sed 's/^# \{0,1\}//'

setup: $(STAMPS)/package

$(STAMPS)/venv: requirements.txt constraints.txt
	@test -x $(VPY) || { echo "creating $(VENV) with $$($(PYTHON) --version)"; $(PYTHON) -m venv $(VENV); }
	$(VPY) -m pip install --disable-pip-version-check -q pip==26.3
	$(VPY) -m pip install --disable-pip-version-check -q -r requirements.txt -c constraints.txt
	@mkdir -p $(STAMPS) && touch $@

$(STAMPS)/cmake-fixed: $(STAMPS)/venv
	$(VPY) tools/ros_venv.py fix-cmake
	@touch $@

$(STAMPS)/interfaces: $(STAMPS)/cmake-fixed $(MSG_SOURCES)
	@echo "building tasched_interfaces into $(VENV) (C/C++/Python typesupport, ~1 min)"
	@mkdir -p $(VENV)/.build; start=$$(date +%s); \
	prefix=$$(cd $(VENV) && pwd); \
	CMAKE_PREFIX_PATH=$$prefix AMENT_PREFIX_PATH=$$prefix PATH=$$prefix/bin:$$PATH \
	  cmake -S msg_defs -B $(IFACE_BUILD) -DCMAKE_INSTALL_PREFIX=$$prefix \
	    -DPython3_EXECUTABLE=$$prefix/bin/python -DBUILD_TESTING=OFF \
	    -DCMAKE_BUILD_TYPE=Release > $(VENV)/.build/interfaces-configure.log 2>&1 \
	  || { tail -n 40 $(VENV)/.build/interfaces-configure.log; exit 1; }; \
	PATH=$$prefix/bin:$$PATH cmake --build $(IFACE_BUILD) -j$(JOBS) \
	  > $(VENV)/.build/interfaces-build.log 2>&1 \
	  || { tail -n 40 $(VENV)/.build/interfaces-build.log; exit 1; }; \
	cmake --install $(IFACE_BUILD) > $(VENV)/.build/interfaces-install.log 2>&1; \
	echo "tasched_interfaces built and installed in $$(( $$(date +%s) - start )) s"
	$(VPY) -c "from tasched_interfaces.msg import SitePlan; from tasched_interfaces.action import ExecuteObservation"
	@touch $@

$(STAMPS)/package: $(STAMPS)/interfaces $(PKG_SOURCES)
	$(VPY) -m pip install --disable-pip-version-check -q --no-deps \
	  --build-constraint build-constraints.txt -e .
	$(VPY) tools/ros_venv.py install-share
	@touch $@

interfaces: $(STAMPS)/interfaces

test: setup
	TASCHED_REQUIRE_ROS=1 $(VPY) -m pytest test --durations=15

# NIGHT_ARGS passes options on: make night NIGHT_ARGS="--single-process --days 2"
NIGHT_ARGS ?=
night: setup
	$(VENV)/bin/tasched-night $(NIGHT_ARGS)

night-small: setup
	$(VENV)/bin/tasched-night --set inputs.site_set=n2 --set inputs.fields=100 --speed 4000 \
	  $(NIGHT_ARGS)

lint: setup
	$(VENV)/bin/ruff check .

clean:
	rm -rf $(VENV)/.build $(STAMPS)/interfaces $(STAMPS)/package build install log .pytest_cache .ruff_cache

distclean: clean
	rm -rf $(VENV)
