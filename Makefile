# Two commands on a fresh machine:
#   make paper   - runs the main job: the paper scenario's comparison (out/paper/)
#   make test    - runs the test suite
# Each creates .venv from the lock (requirements.lock: exact versions with hashes) and installs the project
# into it first.

PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
LOCK := requirements.lock
# a throwaway venv with the newest releases the ranges in pyproject.toml allow (make test-latest)
LATEST ?= $(shell mktemp -d -u /tmp/mobman-latest.XXXXXX)
TOOLS := .venv-tools
# test processes (pytest-xdist); the kernels are compiled once per session into a fresh numba cache, which each
# process copies into its own fresh cache before its first test (tests/conftest.py)
WORKERS ?= 2

.PHONY: paper test test-fast test-latest test-next lock lint check bench baseline readme docs docs-serve clean

$(STAMP): pyproject.toml $(LOCK)
	rm -rf $(VENV)
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet --require-hashes -r $(LOCK)
	$(BIN)/pip install --quiet --no-deps -e .
# the checkout's bytecode, written once here: where PYTHONDONTWRITEBYTECODE is set, every start would compile
# each of the project's modules again (0.3-0.4 s a process)
	$(BIN)/python -m compileall -q mobman_mj controllers >/dev/null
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
	$(BIN)/ruff format --check .
	$(BIN)/pytest -q -n $(WORKERS) --dist loadgroup

test-fast: $(STAMP)
	$(BIN)/pytest -q -n $(WORKERS) --dist loadgroup -m 'not slow'

# The wheel, installed with the newest allowed releases into a fresh venv: the fast suite against that install,
# then the commands a user runs, from a folder outside the checkout (scripts/check_install.sh).
test-latest:
	bash scripts/check_install.sh latest $(LATEST)

# The same with every upper bound in pyproject.toml lifted: the newest releases on the registry. Not in CI (a new
# upstream release must not turn every submission red): run it before each lock refresh; green is how a cap goes.
test-next:
	bash scripts/check_install.sh next $(LATEST)

# Refresh the lock: the newest releases within pyproject.toml's ranges; then say which packages have newer
# releases outside the ranges (a lock compiled with the upper bounds lifted, compared with this one).
lock:
	test -x $(TOOLS)/bin/python || $(PY) -m venv $(TOOLS)
	$(TOOLS)/bin/python -c 'import packaging' 2>/dev/null && test -x $(TOOLS)/bin/uv \
		|| $(TOOLS)/bin/pip install --quiet uv packaging
	$(TOOLS)/bin/uv pip compile pyproject.toml --extra dev --extra robots --extra docs --extra gym --universal \
		--generate-hashes --upgrade --quiet -o $(LOCK)
	$(TOOLS)/bin/python scripts/ranges.py lifted > $(TOOLS)/lifted.in
	$(TOOLS)/bin/uv pip compile $(TOOLS)/lifted.in --universal --upgrade --quiet -o $(TOOLS)/lifted.lock
	$(TOOLS)/bin/python scripts/ranges.py beyond $(LOCK) $(TOOLS)/lifted.lock

# The documentation site (mkdocs.yml; pages under docs/, the reference pages generated from the code at build time by
# docs/hooks.py). Strict: a broken link, a missing page or a page left out of the nav fails. mkdocs comes from the
# lock once it holds the docs extra (the stamp installs it); until then DOCS_DEPS installs it here if it is missing.
DOCS_DEPS := 'mkdocs>=1.6,<2' 'mkdocs-material>=9.5,<10'
DOCS_ENV := NO_MKDOCS_2_WARNING=1

$(VENV)/.docs: $(STAMP)
	$(BIN)/python -c 'import mkdocs, material' 2>/dev/null || $(BIN)/pip install --quiet $(DOCS_DEPS)
	touch $@

docs: $(VENV)/.docs
	$(DOCS_ENV) $(BIN)/mkdocs build --strict

docs-serve: $(VENV)/.docs
	$(DOCS_ENV) $(BIN)/mkdocs serve

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

check: $(STAMP)
	$(BIN)/mobman check

clean:
	rm -rf $(VENV) $(TOOLS) out site build dist *.egg-info .pytest_cache .ruff_cache
	find . -path ./.git -prune -o \( -name __pycache__ -o -name '*.nbi' -o -name '*.nbc' \) -print0 | xargs -0 rm -rf
