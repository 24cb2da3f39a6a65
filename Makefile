# The two commands of the README: `make workflow` (the main job) and `make test` (the test suite).
# Both create the virtual environment .venv from requirements.txt on first use.

PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.lpvkit-installed
CORES ?= 2

.PHONY: setup workflow test test-fast ui-check benchmarks clean-results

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
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/python -m pytest -n $(CORES) --dist worksteal -m "not browser" --durations=10

# The unit tests alone: no Snakemake run, no shared smoke run, no slow numerical check (markers in pyproject.toml).
test-fast: $(STAMP)
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/python -m pytest -n $(CORES) --dist worksteal -m "not workflow and not slow" --durations=5

# The MLflow UI as a reviewer sees it, in headless Chromium (tests/test_mlflow_ui_review.py on the smoke run; about
# 3 min on 2 cores): a missing browser fails here instead of skipping. CI runs it after make test.
ui-check: $(STAMP)
	@command -v chromium > /dev/null || command -v chromium-browser > /dev/null || command -v google-chrome > /dev/null || \
		{ echo "make ui-check: no Chromium on PATH: apt-get install -y chromium"; exit 2; }
	PATH="$(CURDIR)/$(BIN):$$PATH" LPVKIT_REQUIRE_CHROMIUM=1 $(BIN)/python -m pytest -m browser --durations=3

benchmarks: $(STAMP)
	for script in benchmarks/*.py; do echo "== $$script"; $(BIN)/python $$script || exit 1; done
	echo "== benchmarks/control.py --cost"; $(BIN)/python benchmarks/control.py --cost
	echo "== benchmarks/regions.py --cloud cube --dims 3 5"; $(BIN)/python benchmarks/regions.py --cloud cube --dims 3 5

clean-results:
	rm -rf results .snakemake
