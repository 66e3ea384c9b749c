# ppftool: every target works from a fresh clone on a machine with only python3.
# The virtualenv .venv is created when missing and re-installed when pyproject.toml changes.

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
PPF := $(BIN)/ppftool
SMOKE := build/smoke
DEMO := build/demo

.PHONY: test smoke demo lint bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

test: $(STAMP)
	$(BIN)/python -m pytest -q -n 2

lint: $(STAMP)
	$(BIN)/ruff check ppftool tests bench
	$(BIN)/ruff format --check ppftool tests bench

bench: $(STAMP)
	$(BIN)/python bench/run_all.py

# A short pipeline through every stage that exists, through files and through stdin/stdout.
smoke: $(STAMP)
	mkdir -p $(SMOKE)
	$(PPF) model --modes 12 -o $(SMOKE)/beam.h5
	$(PPF) show $(SMOKE)/beam.h5
	$(PPF) model --modes 12 | $(PPF) show - --json > $(SMOKE)/beam.json
	$(PPF) plot $(SMOKE)/beam.h5 -o $(SMOKE)/beam.png
	@echo "smoke: OK ($(SMOKE))"

# The main job on the thesis beam; more stages join as they land.
demo: $(STAMP)
	mkdir -p $(DEMO)
	$(PPF) model -o $(DEMO)/beam.h5
	$(PPF) show $(DEMO)/beam.h5
	$(PPF) plot $(DEMO)/beam.h5 -o $(DEMO)/beam.png
	@echo "demo: figures in $(DEMO)/"

clean:
	rm -rf build .pytest_cache .ruff_cache *.egg-info
