# ppftool: every target works from a fresh clone on a machine with only python3.
# The virtualenv .venv is created when missing and re-installed when pyproject.toml changes.

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
PPF := $(BIN)/ppftool
SMOKE := build/smoke
DEMO := build/demo

.PHONY: test test-fast smoke demo lint bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	# an editable install leaves ppftool's own modules uncompiled (pip compiles only what it
	# copies), and with PYTHONDONTWRITEBYTECODE set every command would compile them again
	$(BIN)/python -m compileall -q ppftool
	touch $(STAMP)

# --dist loadgroup: the tests that share an expensive fixture (xdist_group) run on one worker.
# One BLAS thread per worker: two workers on two cores, each with OpenBLAS's two spinning
# threads, made the linear-algebra tests 10-15 % slower (and one of them, at its worst, 100x).
TEST_ENV := OPENBLAS_NUM_THREADS=1
test: $(STAMP)
	$(TEST_ENV) $(BIN)/python -m pytest -q -n 2 --dist loadgroup

# everything but the tests marked slow (the example scripts, the chapter builds): CI runs all
test-fast: $(STAMP)
	$(TEST_ENV) $(BIN)/python -m pytest -q -n 2 --dist loadgroup -m "not slow"

lint: $(STAMP)
	$(BIN)/ruff check ppftool tests bench
	$(BIN)/ruff format --check ppftool tests bench

# The bench's own baselines (sdypy-EMA): installed once; a failed install leaves their rows skipped.
BENCH_STAMP := $(VENV)/.bench-installed
$(BENCH_STAMP): bench/requirements.txt $(STAMP)
	$(BIN)/python -m pip install --quiet -r bench/requirements.txt && touch $@ \
	  || echo "bench: could not install bench/requirements.txt; those baselines are skipped"

# Every benchmark's table (about 10 minutes; BENCH_QUICK=1 for a short check, BENCH_ONLY=startup,run
# for some scripts): see bench/README.md.
bench: $(STAMP) $(BENCH_STAMP)
	$(BIN)/python bench/run_all.py

# A short pipeline through every stage, through files and through stdin/stdout (under a minute).
smoke: $(STAMP)
	mkdir -p $(SMOKE)
	$(PPF) model --modes 12 -o $(SMOKE)/beam.h5
	$(PPF) measure $(SMOKE)/beam.h5 --duration 120 --nperseg 32768 --quiet \
	  | $(PPF) identify - \
	  | $(PPF) design --target 33 \
	  | $(PPF) discretize --fs 2500 --emit-c $(SMOKE)/ppf_filters.h --emit-mat $(SMOKE)/ppf_filters.mat \
	  | $(PPF) run --disturbance sine:33.2:0.3 --duration 4 -o $(SMOKE)/run.h5
	$(PPF) show $(SMOKE)/run.h5
	$(PPF) show $(SMOKE)/run.h5 --json > $(SMOKE)/run.json
	$(PPF) plot $(SMOKE)/beam.h5 -o $(SMOKE)/beam.png
	$(PPF) plot $(SMOKE)/run.h5 -o $(SMOKE)/run.png
	@echo "smoke: OK ($(SMOKE))"

# The main job on the thesis beam: the three-filter controller end to end with the defaults
# (the rule steps the ratio down from the thesis's 1.45 until the gain margin reaches 1.5: see
# docs/CLI.md), the Table 6.1 summary and the sine reductions; figures in build/demo/.
DEMO_TARGETS := --target 33 --target 75 --target 133

$(DEMO)/beam.h5: $(STAMP)
	mkdir -p $(DEMO)
	$(PPF) model -o $@
$(DEMO)/frf.h5: $(DEMO)/beam.h5
	$(PPF) measure $< --quiet -o $@
$(DEMO)/id.h5: $(DEMO)/frf.h5
	$(PPF) identify $< -o $@
$(DEMO)/design.h5: $(DEMO)/id.h5
	$(PPF) design $< $(DEMO_TARGETS) -o $@
$(DEMO)/z.h5: $(DEMO)/design.h5
	$(PPF) discretize $< --fs 2500 --emit-c $(DEMO)/ppf_filters.h -o $@
$(DEMO)/run_%.h5: $(DEMO)/z.h5
	$(PPF) run $< --disturbance sine:$(subst _,:,$*) -o $@ 2> $@.log || (cat $@.log; false)

# the three targeted modes, and mode 1 below every filter, which PPF lifts
DEMO_RUNS := $(DEMO)/run_33.2_0.3.h5 $(DEMO)/run_74.7_0.4.h5 $(DEMO)/run_132.8_0.4.h5 \
  $(DEMO)/run_8.3_0.3.h5

demo: $(DEMO)/z.h5 $(DEMO_RUNS)
	$(PPF) show $(DEMO)/id.h5 | sed -n '/^identify/,$$p'
	$(PPF) show $(DEMO)/z.h5 | sed -n '/^design/,$$p'
	@for r in $(DEMO_RUNS); do cat $$r.log; done
	for f in beam frf id design z; do $(PPF) plot $(DEMO)/$$f.h5 -o $(DEMO)/$$f.png; done
	for r in $(DEMO_RUNS); do $(PPF) plot $$r -o $${r%.h5}.png; done
	@echo "demo: figures and stage files in $(DEMO)/"

# Chapter reproductions (make chapter3 ... chapter6, make chapters) live in chapters.mk.
-include chapters.mk

clean:
	rm -rf build .pytest_cache .ruff_cache *.egg-info
