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

# Everything: mypy, the fast tier on $(WORKERS) workers, then the `slow` system tests one at a
# time (Ray clusters, kills and resumes, the install, the notebook: not run beside each other).
# Both tiers run; the target fails if either does.
test: $(STAMP)
	$(BIN)/mypy
	$(PYTEST) -m "not slow" -n $(WORKERS); rc=$$?; $(PYTEST) -m slow || rc=1; exit $$rc

test-fast: $(STAMP)
	$(PYTEST) -m "not slow" -n $(WORKERS)

lint: $(STAMP)
	$(BIN)/ruff check .

# mypy on the package ([tool.mypy] in pyproject.toml); `make test` runs it too
typecheck: $(STAMP)
	$(BIN)/mypy

clean:
	rm -rf $(VENV) .pytest_cache
