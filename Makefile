# Two commands on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DEV_STAMP := $(VENV)/.installed-dev
BENCH_STAMP := $(VENV)/.installed-bench
RAY_STAMP := $(VENV)/.installed-ray

.PHONY: demo demo-quick lint test test-fast bench docs clean install-ray reproduce

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e .
	touch $@

$(DEV_STAMP): pyproject.toml $(STAMP)
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $@

$(BENCH_STAMP): pyproject.toml $(STAMP)
	$(BIN)/pip install --quiet -e '.[bench]'
	touch $@

# the optional Ray backend of the study runner (CI installs it so its test runs)
$(RAY_STAMP): pyproject.toml $(STAMP)
	$(BIN)/pip install --quiet -e '.[ray]'
	touch $@

install-ray: $(RAY_STAMP)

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
	$(BIN)/mindmeld-lfd report $(REPRODUCE)/study --out $(REPRODUCE)/report && \
	echo "make reproduce: $$(( $$(date +%s) - start )) s; report in $(REPRODUCE)/report/report.md"

demo-quick: $(STAMP)
	$(BIN)/mindmeld-lfd demo --quick --out runs/demo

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
	$(BIN)/mindmeld-lfd scene render calibration_2 --out docs/scene.png

clean:
	rm -rf $(VENV) runs .pytest_cache
