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

.PHONY: demo test test-fast bench lint clean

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

demo: $(STAMP)
	$(BIN)/navprobe demo --force

test: $(STAMP)
	$(BIN)/python -m pytest -n auto

test-fast: $(STAMP)
	$(BIN)/python -m pytest -n auto -m "not slow" -x

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_render.py

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks

clean:
	rm -rf $(VENV) runs build *.egg-info src/*.egg-info
