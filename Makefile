# Two commands on a fresh machine:
#   make paper   - runs the main job (the paper scenario)
#   make test    - runs the test suite
# Each creates .venv and installs the project into it first.

PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: paper test test-fast lint check bench clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $(STAMP)

paper: $(STAMP)
	$(BIN)/mobman check
	$(BIN)/python scripts/paper_table.py

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q

test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -m 'not slow'

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

check: $(STAMP)
	$(BIN)/mobman check

clean:
	rm -rf $(VENV) out
