# Quick start: `make demo` runs a demo episode on the built-in simulator, `make test`
# runs the test suite. Both create .venv and install the package on first use (a few
# minutes). `make test-fast` is the inner loop: the suite without its slowest end-to-end
# tests (marked `slow`), stopping at the first failure. Both use every core (pytest-xdist).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
# The environment server kit must run on old Pythons: tests run it under 3.8 from here.
PY38 ?= $(HOME)/.pyenv/versions/3.8.18/bin/python
# The Habitat server's tests (marked `habitat`) play habitat-sim 0.3.3 on the CPU from a
# wheel built for this machine (../shared/habitat, see docs/habitat.md): when the wheel
# is there, `make test` first builds .venv/habitat with it and habitat-lab; without it
# those tests are skipped.
HABITAT_WHEEL ?= $(firstword $(wildcard ../shared/habitat/habitat_sim-0.3.3-cp311-*.whl \
	/work/shared/habitat/habitat_sim-0.3.3-cp311-*.whl))
HABITAT_PYTHON ?= python3.11
HABITAT_LAB := habitat-lab==0.3.320260507
HABITAT_STAMP := $(VENV)/habitat/.installed-stamp

.PHONY: demo test test-fast bench lint clean habitat-venv

$(STAMP): pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 10) else "NavProbe needs Python >= 3.10; set PYTHON=python3.x")'
	@echo "First use: creating $(VENV) and installing NavProbe and its dependencies (numpy,"
	@echo "scipy, OpenCV, moderngl, Ray, ...): a few minutes, about 3 on a fast connection."
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade pip
	$(BIN)/python -m pip install -e '.[dev,ray]'
	@if [ -x "$(PY38)" ]; then \
		$(PY38) -m venv $(VENV)/py38 && $(VENV)/py38/bin/python -m pip install numpy 'msgpack>=1.0'; \
	else echo "no Python 3.8 at $(PY38): the cross-version tests will be skipped"; fi
	@echo "Installed. Next time this step is skipped."
	@touch $(STAMP)

$(HABITAT_STAMP): $(HABITAT_WHEEL)
	@echo "Building $(VENV)/habitat for the Habitat server tests: habitat-sim from"
	@echo "$(HABITAT_WHEEL), habitat-lab (about 1 GB, a few minutes)."
	$(HABITAT_PYTHON) -m venv $(VENV)/habitat
	$(VENV)/habitat/bin/python -m pip install --upgrade pip
	$(VENV)/habitat/bin/python -m pip install "$(HABITAT_WHEEL)" "numpy<2" "$(HABITAT_LAB)" \
		'msgpack>=1.0' fastdtw
	@touch $(HABITAT_STAMP)

habitat-venv: $(HABITAT_STAMP)

demo: $(STAMP)
	$(BIN)/navprobe demo --force

test: $(STAMP) $(if $(HABITAT_WHEEL),$(HABITAT_STAMP))
	$(BIN)/python -m pytest -n auto

test-fast: $(STAMP) $(if $(HABITAT_WHEEL),$(HABITAT_STAMP))
	$(BIN)/python -m pytest -n auto -m "not slow" -x

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_render.py

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks

clean:
	rm -rf $(VENV) runs build *.egg-info src/*.egg-info
