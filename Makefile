# Two commands for a new user: `make demo` (the main job) and `make test` (the test suite).
# Both create .venv with the project installed when it is missing; the stamp file makes the
# set-up a no-op when pyproject.toml has not changed.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-fast lint setup clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	@command -v dot >/dev/null 2>&1 || echo "note: no Graphviz (dot): diagram pictures are written as .dot files only (README.md, Quick start)"
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	@touch $(STAMP)

demo: $(STAMP)
	$(BIN)/fmil-drake demo --out runs/demo

# Two pytest workers, each test file on one (module fixtures such as the default run are
# built once) but the notebooks, one by one; the heaviest files start first, in this order
# (tests/conftest.py).
# `ruff check` and `ruff format --check` first (pyproject.toml, [tool.ruff]): a lint or
# format error stops before the tests.
test: lint
	$(BIN)/python -m pytest -q -n 2 --dist loadgroup --no-loadscope-reorder

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

# The edit-test loop: the tests not marked slow (tests/conftest.py, SLOW_FILES).
test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 --dist loadgroup --no-loadscope-reorder -m "not slow"

clean:
	rm -rf $(VENV) runs build *.egg-info
