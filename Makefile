# Two commands do all the set-up on a fresh machine:
#   make demo   creates .venv, installs apf-mj, runs the main job (the paper's scenarios)
#   make test   creates .venv, installs apf-mj with its test tools, runs the test suite
#   make test-fast   the same set-up, then the fast tier only (no `slow` system tests)
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# pytest-xdist workers for the fast tier (`make test-fast WORKERS=4`)
WORKERS ?= 2
PYTEST := MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m pytest -q

.PHONY: demo test test-fast lint typecheck bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev,plot,dm,ray,plan,robots,mbm]"
	touch $(STAMP)

demo: $(STAMP)
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/apf-mj demo

# Everything: mypy, the fast tier on $(WORKERS) workers, then the `slow` system tests on
# $(WORKERS) workers too. --dist loadgroup keeps each xdist_group on one worker: the Ray tests
# ("ray": one two-node cluster for tests/test_ray_cluster.py, never two Ray instances at once)
# run one after another; tests/conftest.py collects the million-row folder (the longest test)
# first, so that it starts at once beside the rest. All three steps run; the target fails if
# any does.
test: $(STAMP)
	$(BIN)/mypy; rc=$$?; \
	$(PYTEST) -m "not slow" -n $(WORKERS) || rc=1; \
	$(PYTEST) -m slow -n $(WORKERS) --dist loadgroup || rc=1; \
	exit $$rc

test-fast: $(STAMP)
	$(PYTEST) -m "not slow" -n $(WORKERS)

lint: $(STAMP)
	$(BIN)/ruff check .

# mypy on the package ([tool.mypy] in pyproject.toml); `make test` runs it too
typecheck: $(STAMP)
	$(BIN)/mypy

clean:
	rm -rf $(VENV) .pytest_cache
