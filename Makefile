# The two commands of the README: `make workflow` (the main job) and `make test` (the test suite).
# Both create the virtual environment .venv from requirements.txt on first use.

PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.lpvkit-installed
CORES ?= 2

.PHONY: setup workflow test test-fast benchmarks clean-results

$(STAMP): requirements.txt pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r requirements.txt
	$(BIN)/python -m pip install --quiet --no-deps -e .
	touch $(STAMP)

setup: $(STAMP)

workflow: $(STAMP)
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/snakemake --cores $(CORES)

# worksteal: a worker that runs out of tests takes the other's last ones, so both end together (tests/conftest.py
# starts the shared smoke run at collection and puts the tests that read it last).
test: $(STAMP)
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/python -m pytest -n $(CORES) --dist worksteal --durations=10

# The unit tests alone: no Snakemake run, no shared smoke run, no slow numerical check (markers in pyproject.toml).
test-fast: $(STAMP)
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/python -m pytest -n $(CORES) --dist worksteal -m "not workflow and not slow" --durations=5

benchmarks: $(STAMP)
	for script in benchmarks/*.py; do echo "== $$script"; $(BIN)/python $$script || exit 1; done
	echo "== benchmarks/control.py --cost"; $(BIN)/python benchmarks/control.py --cost
	echo "== benchmarks/regions.py --cloud cube --dims 3 5"; $(BIN)/python benchmarks/regions.py --cloud cube --dims 3 5

clean-results:
	rm -rf results .snakemake
