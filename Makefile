# Two commands: `make demo` and `make test`. Both create .venv when it is missing.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test test-python test-firmware firmware lint venv clean

venv: $(STAMP)

$(STAMP): pyproject.toml hatch_build.py src/ironcal/csv_native.c
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,igrf,logs,live,fleet]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/ironcal demo --output-dir out/demo --force

test: test-python test-firmware

# Firmware: the board image (firmware/build/ironcal-f411.elf and .bin, flash/RAM use printed), and its checks.
firmware:
	bash firmware/check.sh --image

test-firmware: $(STAMP)
	bash firmware/check.sh

test-python: $(STAMP) lint
	$(PY) -m pytest -n auto

# Lint, format check (ruff) and type check (mypy), configured in pyproject.toml.
lint: $(STAMP)
	$(VENV)/bin/ruff check src tests bench firmware/tests hatch_build.py
	$(VENV)/bin/ruff format --check src tests bench firmware/tests hatch_build.py
	$(VENV)/bin/mypy

clean:
	rm -rf $(VENV) out .pytest_cache .hypothesis
