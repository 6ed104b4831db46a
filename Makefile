# Two commands for a new user: `make demo` (the main job) and `make test` (the test suite).
# Both create .venv with the project installed when it is missing; the stamp file makes the
# set-up a no-op when pyproject.toml has not changed.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-fast setup clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	@command -v dot >/dev/null 2>&1 || { (apt-get update -qq && apt-get install -y -qq graphviz) \
	  >/dev/null 2>&1 || echo "note: could not install Graphviz (dot); fmil-drake export-diagrams will write .dot files only"; }
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	@touch $(STAMP)

demo: $(STAMP)
	$(BIN)/fmil-drake demo --out runs/demo

# Two pytest workers, each test file on one (module fixtures such as the default run are
# built once) but the notebooks, one by one; the heaviest files start first, in this order
# (tests/conftest.py).
test: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 --dist loadgroup --no-loadscope-reorder

# The edit-test loop: the tests not marked slow (tests/conftest.py, SLOW_FILES).
test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 --dist loadgroup --no-loadscope-reorder -m "not slow"

clean:
	rm -rf $(VENV) runs build *.egg-info
