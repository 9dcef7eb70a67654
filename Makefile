# Two commands on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DEV_STAMP := $(VENV)/.installed-dev
BENCH_STAMP := $(VENV)/.installed-bench
RAY_STAMP := $(VENV)/.installed-ray
POSTGRES_STAMP := $(VENV)/.installed-postgres

.PHONY: demo demo-quick lint test test-fast bench docs clean install-ray install-postgres reproduce lock

# Every install into .venv takes the versions in constraints.txt (the lock), so tests, benchmarks and studies
# run on the same numerical libraries everywhere: a release of numpy or torch moves a fit's float rounding.
# `make lock` refreshes it from a fresh install of the newest releases that pyproject.toml admits.
LOCK := constraints.txt
PIP_INSTALL = $(BIN)/pip install --quiet -c $(LOCK)

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

$(STAMP): pyproject.toml $(LOCK) | $(BIN)/python
	$(PIP_INSTALL) -e .
	touch $@

$(DEV_STAMP): pyproject.toml $(LOCK) $(STAMP)
	$(PIP_INSTALL) -e '.[dev]'
	touch $@

$(BENCH_STAMP): pyproject.toml $(LOCK) $(STAMP)
	$(PIP_INSTALL) -e '.[bench]'
	touch $@

# the optional Ray backend of the study runner (CI installs it so its test runs)
$(RAY_STAMP): pyproject.toml $(LOCK) $(STAMP)
	$(PIP_INSTALL) -e '.[ray]'
	touch $@

# a fresh venv with every extra, unconstrained, frozen into the lock (torch's local "+cpu" tag dropped, so the
# pin reads as pyproject's; run it where pip takes the CPU build, as here: a CUDA build would pin nvidia-* too);
# then `make test` and the benchmarks on it before committing the new lock
LOCK_VENV := .venv-lock
lock:
	rm -rf $(LOCK_VENV)
	$(PYTHON) -m venv $(LOCK_VENV)
	$(LOCK_VENV)/bin/pip install --quiet --upgrade pip
	$(LOCK_VENV)/bin/pip install --quiet -e '.[dev,bench,ray,postgres]'
	{ echo "# The lock: the versions make installs into .venv (pip install -c $(LOCK)). Regenerate with make lock."; \
	  echo "# Written $$(date -u +%Y-%m-%d) from Python $$($(LOCK_VENV)/bin/python -c 'import platform; print(platform.python_version())')."; \
	  $(LOCK_VENV)/bin/pip freeze --exclude-editable | sed 's/+cpu$$//'; } > $(LOCK)
	rm -rf $(LOCK_VENV)

# psycopg, for a PostgreSQL study store (CI installs it and runs the store's PostgreSQL tests on .ci/postgres)
$(POSTGRES_STAMP): pyproject.toml $(LOCK) $(STAMP)
	$(PIP_INSTALL) -e '.[postgres]'
	touch $@

install-ray: $(RAY_STAMP)

install-postgres: $(POSTGRES_STAMP)

demo: $(STAMP)
	$(BIN)/mindmeld-lfd demo --out runs/demo

# The simulated MIND MELD study at paper scale (76 + 42 participants, 12 iterations, test_1, seed 0) and its
# report; resumable (rerun continues a cut-off run); prints the time. docs/study.md has what it costs.
REPRODUCE ?= runs/reproduce
# the paper's study (3 conditions x 12 iterations); REPRODUCE_OPTIONS= adds oracle-DAgger, the upper bound (~20 % more)
REPRODUCE_OPTIONS ?= --no-oracle-dagger
WORKERS ?= 2
reproduce: $(STAMP)
	@start=$$(date +%s); \
	$(BIN)/mindmeld-lfd simulate mindmeld-study --out $(REPRODUCE)/study --participants 76,42 --iterations 12 \
		--scene test_1 --seed 0 --workers $(WORKERS) $(REPRODUCE_OPTIONS) && \
	$(BIN)/mindmeld-lfd study summary $(REPRODUCE)/study && \
	$(BIN)/mindmeld-lfd report $(REPRODUCE)/study --out $(REPRODUCE)/report --overwrite && \
	echo "make reproduce: $$(( $$(date +%s) - start )) s; report in $(REPRODUCE)/report/report.md"

demo-quick: $(STAMP)
	$(BIN)/mindmeld-lfd demo --quick --out runs/demo-quick

lint: $(DEV_STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

# pytest in TEST_WORKERS processes (pytest-xdist); the tests that use a folder's session fixtures stay on one
# worker, so each fixture is built once (tests/conftest.py). TEST_WORKERS=0 runs everything in this process.
TEST_WORKERS ?= 2
test: lint
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadgroup

test-fast: $(DEV_STAMP)
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadgroup -m 'not slow'

bench: $(BENCH_STAMP)
	$(BIN)/python -m bench.all

docs: $(STAMP)
	$(BIN)/mindmeld-lfd scene render calibration_2 --out docs/scene.png --overwrite

clean:
	rm -rf $(VENV) runs .pytest_cache
