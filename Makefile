# gesturelink: every target sets itself up (a .venv made on first use, then reused).
#   make demo        the whole system on one machine: router, controller + simulated cell, edge runtime, display
#   make test        the test suite (what CI runs)
#   make benchmark   the models side by side, end to end too: runs/benchmark.json, .md and .png (under 5 minutes)
#   make soak        the whole pipeline for MINUTES (10) at real time: nothing lost, RSS bounded (runs/soak/)
#   make train       reproduce the shipped model from the SHREC'21 training set
#   make data        unpack ../shared/data/shrec21-training.tar.xz into data/ (git-ignored)

PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
SHARED_DATA ?= ../shared/data
ARCHIVE := $(SHARED_DATA)/shrec21-training.tar.xz

MINUTES ?= 10

.PHONY: demo test benchmark soak train data browser screenshots clean

# The edge install (numpy, onnxruntime, zenoh, pydantic, typer: what `pip install gesturelink` gives an edge box),
# then the extras on top of it: the simulated cell (pybullet) and pictures, training (torch), the display.
# Each pip call names every extra installed so far, so no target uninstalls another's.
$(VENV)/.edge: pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[dev]'
	@touch $@

$(VENV)/.cell: $(VENV)/.edge
	$(BIN)/python -m pip install -q -e '.[cell,plots,rig,dev]'
	@touch $@

$(VENV)/.train: $(VENV)/.cell
	$(BIN)/python -m pip install -q -e '.[cell,plots,rig,train,dev]'
	@touch $@

# The operator display's extra (starlette, uvicorn), for `make demo` and its tests.
$(VENV)/.display: $(VENV)/.cell
	$(BIN)/python -m pip install -q -e '.[cell,plots,rig,display,dev]'
	@touch $@

# The display's browser test drives Debian's chromium; installed from Debian's packages when missing and possible
# (root with apt-get), otherwise that test says why it skipped.
browser:
	@if [ -x /usr/bin/chromium ] && [ -x /usr/bin/chromedriver ]; then :; \
	elif command -v apt-get >/dev/null 2>&1 && [ "$$(id -u)" = 0 ]; then \
	  echo "browser: installing chromium and chromium-driver from Debian's packages"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver >/dev/null; \
	else \
	  echo "browser: no /usr/bin/chromium and no way to install it here; the display's browser test will skip"; \
	fi

data:
	@if [ -d data/training_set/sequences ]; then \
	  echo "data: data/training_set already unpacked"; \
	elif [ -f $(ARCHIVE) ]; then \
	  (cd $(SHARED_DATA) && sha256sum -c --quiet SHA256SUMS) && mkdir -p data && \
	  tar -xJf $(ARCHIVE) -C data && echo "data: unpacked $(ARCHIVE) into data/"; \
	else \
	  echo "data: no archive at $(ARCHIVE) (set SHARED_DATA=...); the tests that need it will say they skipped"; \
	fi

demo: $(VENV)/.display  # no data: the operator is synthetic
	$(BIN)/gesturelink demo

test: $(VENV)/.train $(VENV)/.display data browser
	$(BIN)/python -m pytest -q tests

# The README's display pictures: the browser test, saving its screenshots into docs/.
screenshots: $(VENV)/.display browser
	GESTURELINK_SCREENSHOTS=docs $(BIN)/python -m pytest -q tests/edge/display/test_browser.py

benchmark: $(VENV)/.cell  # the cell extra: the controller end to end, pillow for the pictures; torch rows with .train
	$(BIN)/gesturelink benchmark --out runs/benchmark.json

soak: $(VENV)/.cell  # not part of `make test`: it runs for MINUTES at real time; the cell extra: controller, soak.png
	$(BIN)/gesturelink soak --minutes $(MINUTES) --out runs/soak

train: $(VENV)/.train data
	$(BIN)/gesturelink train --out models

clean:
	rm -rf $(VENV) runs build *.egg-info
