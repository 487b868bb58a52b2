# Two commands do all the set-up on a fresh machine:
#   make demo   creates .venv, installs apf-mj, runs the main job (the paper's scenarios)
#   make test   creates .venv, installs apf-mj with its test tools, runs the test suite
#   make test-fast   the same set-up, then the fast tier only (no `slow` system tests)
#   make docs        the documentation (Sphinx, furo), warnings as errors: docs/_build/html
#   make docs-figures   the docs' tables from docs/data/ (MEASURE=1: measure them again;
#                    RESULTS="DIR ..." stores sweep results folders' summaries first;
#                    SCRIPTS="NAME ..." runs benchmark scripts; SUITE=1 stores make test's)
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# pytest-xdist workers for the fast tier (`make test-fast WORKERS=4`)
WORKERS ?= 2
PYTEST := MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m pytest -q

.PHONY: demo test test-fast lint typecheck bench docs docs-figures clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev,plot,dm,ray,plan,robots,mbm,docs]"
	touch $(STAMP)

demo: $(STAMP)
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/apf-mj demo

# Everything: mypy, the fast tier on $(WORKERS) workers, then the `slow` system tests on
# $(WORKERS) workers too. --dist loadgroup keeps each xdist_group on one worker: the Ray tests
# ("ray": one two-node cluster for tests/test_ray_cluster.py, never two Ray instances at once)
# run one after another; tests/conftest.py collects the million-row folder (the longest test)
# first, so that it starts at once beside the rest. All three steps run; the target fails if
# any does. Each tier's JUnit report goes to build/ (`python docs/figures.py --suite
# build/junit-*.xml` stores their counts and times for docs/development.md).
test: $(STAMP)
	mkdir -p build
	$(BIN)/mypy; rc=$$?; \
	$(PYTEST) -m "not slow" -n $(WORKERS) --junitxml=build/junit-fast.xml || rc=1; \
	$(PYTEST) -m slow -n $(WORKERS) --dist loadgroup --junitxml=build/junit-slow.xml || rc=1; \
	exit $$rc

test-fast: $(STAMP)
	$(PYTEST) -m "not slow" -n $(WORKERS)

lint: $(STAMP)
	$(BIN)/ruff check .

# mypy on the package ([tool.mypy] in pyproject.toml); `make test` runs it too
typecheck: $(STAMP)
	$(BIN)/mypy

# The documentation: the generated tables (from the stored data, seconds), then Sphinx with
# warnings as errors. The API pages are generated into docs/_autosummary (git-ignored).
docs: $(STAMP)
	$(BIN)/python docs/figures.py
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/sphinx-build -W --keep-going -b html docs docs/_build/html

# The docs' figures. Without options: the tables again from docs/data/*.json. MEASURE=1 runs
# apf-mj bench --json and benchmarks/paper_experiments.py again and renders the picture
# (a few minutes; GL needed); RESULTS="results/g results/robots" stores those results folders'
# summaries (docs/data/sweeps/); SCRIPTS="servo joint_limits" runs those benchmark scripts
# (docs/figures.py's SCRIPTS, each with its default arguments; docs/data/scripts/); SUITE=1
# stores the last `make test`'s JUnit reports (docs/data/suite.json). Commit docs/data/ and
# docs/_static/ afterwards.
DOCS_FIGURES_ARGS := $(if $(MEASURE),--measure --picture) $(if $(RESULTS),--results $(RESULTS)) \
	$(foreach s,$(SCRIPTS),--script $(s)) $(if $(SUITE),--suite build/junit-fast.xml build/junit-slow.xml)
docs-figures: $(STAMP)
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python docs/figures.py $(DOCS_FIGURES_ARGS)

clean:
	rm -rf $(VENV) .pytest_cache docs/_build docs/_autosummary docs/_generated
