# Two commands on a fresh machine:
#   make paper   - runs the main job: the paper scenario's comparison (out/paper/)
#   make test    - runs the test suite
# Each creates .venv and installs the project into it first.

PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: paper test test-fast lint check bench baseline readme clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $(STAMP)

paper: $(STAMP)
	$(BIN)/mobman compare paper --out out/paper

readme: paper
	$(BIN)/python scripts/update_readme.py --out out/paper

baseline: $(STAMP)
	$(BIN)/mobman baseline --update

bench: $(STAMP)
	$(BIN)/mobman bench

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
