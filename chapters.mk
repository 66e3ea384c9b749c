# The chapter reproductions: make chapter3 ... chapter6, make chapters (all four), and
# make chapters-smoke (every chapter on reduced settings, for CI: shorter records, fewer rates,
# one sine test per controller, the optimiser on one controller only, into
# build/chapters-smoke/).
#
# Each chapter builds into $(CHAPTERS_OUT)/chapterN/: its stage files (real targets: make -j2
# works and nothing is rebuilt needlessly), PNG figures and a README.md written by
# `python -m ppftool.chapters build N DIR` from those files. The thesis's numbers (ratios,
# damping, sine frequencies and amplitudes, the six-mode beam's top mode, the clamped beam's
# first mode) come from ppftool/data/thesis.json through `python -m ppftool.chapters options`,
# so no thesis number is typed here; the settings below are ppftool's own choices.

CHAPTERS_OUT ?= build
CH3 := $(CHAPTERS_OUT)/chapter3
CH4 := $(CHAPTERS_OUT)/chapter4
CH5 := $(CHAPTERS_OUT)/chapter5
CH6 := $(CHAPTERS_OUT)/chapter6
CHX := $(BIN)/python -m ppftool.chapters

# Settings (chapters-smoke overrides them). CH_MEASURE, CH_RUN: extra `ppftool measure` and
# sine-test `ppftool run` options (their defaults: 800 s at 131072-sample segments, 8 s runs).
# CH_RANDOM, CH_RANDOM_DIST: the random run of Fig. 6.7, 100 s each side of switch-on, at a level
# the thesis does not state. CH_SWEEP, CH_SWEEP_LOW: chapter 3's sampling-rate
# sweep, LO:HI:N, in two spans so that the low rates are finely spaced too; CH_SWEEP's rates
# include the thesis's z-map rates (3000 and 17000 Hz), so the chapter's z-maps are at rates the
# sweep used. CH_SMOOTHING_HZ:
# the smoothing filter's corner (the thesis gives none). CH_THESIS_MARGIN: --min-gain-margin of
# the designs at the thesis's ratios (their margins are below the default 1.5). CH_RECOMMENDED:
# options of the three-filter design with ppftool's defaults (none: the rule steps the ratio
# down until the margin is reached). CH_BUILD=--fast thins the pages' own computations.
CH_MEASURE ?=
CH_RUN ?=
CH_RANDOM ?= --t-on 100 --duration 200
CH_RANDOM_DIST ?= random:0.3
CH_SWEEP ?= 1000:17500:34
CH_SWEEP_LOW ?= 250:1000:16
CH_SMOOTHING_HZ ?= 5000
CH_THESIS_MARGIN ?= 1.1
CH_RECOMMENDED ?=
CH_BUILD ?=

# stage files whose options come from the thesis's numbers are remade when those change
CH_OPTS := ppftool/chapters/options.py ppftool/data/thesis.json
CH_CODE := ppftool/chapters/__init__.py ppftool/chapters/common.py ppftool/chapters/figures.py \
  ppftool/data/thesis.json
# `ppftool run` exits 4 when the loop is unstable but still writes the run: the page says so
CH_RUN_OK = 2> $@.log || [ $$? -eq 4 ] || (cat $@.log; false)

.PHONY: chapters chapter3 chapter4 chapter5 chapter6 chapters-smoke

# after the pages, one line per chapter: the page, its stage files and figures, the time taken
chapters: chapter3 chapter4 chapter5 chapter6
	@$(CHX) summary $(CHAPTERS_OUT)

chapters-smoke:
	$(MAKE) -j2 chapters CHAPTERS_OUT=build/chapters-smoke \
	  CH_MEASURE="--duration 120 --nperseg 32768" CH_RUN="--duration 4" \
	  CH_RANDOM="--t-on 10 --duration 20" CH_SWEEP="1000:17000:9" \
	  CH_SWEEP_LOW="250:1000:3" CH_BUILD=--fast \
	  CH6_MODES_one=2 CH6_MODES_two=2 CH6_MODES_three=2 CH6_LITERAL= \
	  CH6_DESIGNS="one_rule one_optimize one_compensated two_rule three_rule"
	@echo "chapters-smoke: OK (build/chapters-smoke)"

# ---------------------------------------------------------------------------------------------
# chapter 3: PPF theory, analog and digital

CH3_FILES := $(addprefix $(CH3)/,beam.h5 one.h5 two.h5 sweep.h5 sweep_low.h5 z2000.h5 beam6.h5 two6.h5 \
  z825.h5 smooth.h5 one.png sweep.png)

chapter3: $(CH3)/README.md

$(CH3)/beam.h5: $(STAMP)
	mkdir -p $(@D)
	$(PPF) model -o $@
$(CH3)/smooth.h5: $(STAMP)
	mkdir -p $(@D)
	$(PPF) model --smoothing-hz $(CH_SMOOTHING_HZ) -o $@
$(CH3)/one.h5: $(CH3)/beam.h5 $(CH_OPTS)
	$(PPF) design $< --plant model $$($(CHX) options design one $<) -o $@
$(CH3)/two.h5: $(CH3)/beam.h5 $(CH_OPTS)
	$(PPF) design $< --plant model $$($(CHX) options design two $<) \
	  --min-gain-margin $(CH_THESIS_MARGIN) -o $@
$(CH3)/sweep.h5: $(CH3)/two.h5
	$(PPF) discretize $< --fs 2500 --sweep-fs $(CH_SWEEP) -o $@
$(CH3)/sweep_low.h5: $(CH3)/two.h5
	$(PPF) discretize $< --fs 2500 --sweep-fs $(CH_SWEEP_LOW) -o $@
$(CH3)/z2000.h5: $(CH3)/two.h5
	$(PPF) discretize $< --fs 2000 -o $@
$(CH3)/beam6.h5: $(CH3)/beam.h5 $(CH_OPTS)
	$(PPF) model $$($(CHX) options six-mode-model $<) -o $@
$(CH3)/two6.h5: $(CH3)/beam6.h5 $(CH_OPTS)
	$(PPF) design $< --plant model $$($(CHX) options design two $<) \
	  --min-gain-margin $(CH_THESIS_MARGIN) -o $@
$(CH3)/z825.h5: $(CH3)/two6.h5
	$(PPF) discretize $< --fs 825 -o $@
$(CH3)/%.png: $(CH3)/%.h5
	$(PPF) plot $< -o $@
$(CH3)/sweep.png: $(CH3)/sweep.h5
	$(PPF) plot $< --kind sweep -o $@
$(CH3)/README.md: $(CH3_FILES) $(wildcard ppftool/chapters/chapter3*.py) $(CH_CODE)
	$(CHX) build 3 $(CH3) $(CH_BUILD)

# ---------------------------------------------------------------------------------------------
# chapter 4: the analytic model

chapter4: $(CH4)/README.md

$(CH4)/beam.h5: $(STAMP)
	mkdir -p $(@D)
	$(PPF) model -o $@
$(CH4)/%.png: $(CH4)/%.h5
	$(PPF) plot $< -o $@
$(CH4)/README.md: $(CH4)/beam.h5 $(CH4)/beam.png ppftool/chapters/chapter4.py $(CH_CODE)
	$(CHX) build 4 $(CH4) $(CH_BUILD)

# ---------------------------------------------------------------------------------------------
# chapter 5: measurement, identification, the model against an imperfectly clamped beam

CH5_FILES := $(addprefix $(CH5)/,beam.h5 frf.h5 id.h5 clamp.h5 clamp_frf.h5 frf.png id.png)

chapter5: $(CH5)/README.md

$(CH5)/beam.h5: $(STAMP)
	mkdir -p $(@D)
	$(PPF) model -o $@
$(CH5)/clamp.h5: $(CH5)/beam.h5 $(CH_OPTS)
	$(PPF) model $$($(CHX) options clamp-model $<) -o $@
$(CH5)/frf.h5: $(CH5)/beam.h5
	$(PPF) measure $< --quiet $(CH_MEASURE) -o $@
$(CH5)/clamp_frf.h5: $(CH5)/clamp.h5
	$(PPF) measure $< --quiet $(CH_MEASURE) -o $@
$(CH5)/id.h5: $(CH5)/frf.h5
	$(PPF) identify $< -o $@
$(CH5)/%.png: $(CH5)/%.h5
	$(PPF) plot $< -o $@
$(CH5)/README.md: $(CH5_FILES) ppftool/chapters/chapter5.py $(CH_CODE)
	$(CHX) build 5 $(CH5) $(CH_BUILD)

# ---------------------------------------------------------------------------------------------
# chapter 6: the one-, two- and three-filter controllers

CH6_DESIGNS ?= one_rule one_optimize one_compensated two_rule two_optimize two_compensated \
  three_rule three_optimize three_compensated three_ppftool
CH6_MODES_one ?= 2 3
CH6_MODES_two ?= 2 3 4
CH6_MODES_three ?= 2 3 4
# the rule designs' tests again at the thesis's literal frequencies (empty: not)
CH6_LITERAL ?= yes
ch6_case = $(firstword $(subst _, ,$(1)))

chapter6: $(CH6)/README.md

$(CH6)/beam.h5: $(STAMP)
	mkdir -p $(@D)
	$(PPF) model -o $@
$(CH6)/frf.h5: $(CH6)/beam.h5
	$(PPF) measure $< --quiet $(CH_MEASURE) -o $@
$(CH6)/id.h5: $(CH6)/frf.h5
	$(PPF) identify $< -o $@
$(CH6)/%_rule.h5: $(CH6)/id.h5 $(CH_OPTS)
	$(PPF) design $< $$($(CHX) options design $* $<) --min-gain-margin $(CH_THESIS_MARGIN) -o $@
$(CH6)/%_optimize.h5: $(CH6)/id.h5 $(CH_OPTS)
	$(PPF) design $< $$($(CHX) options design $* $<) --method optimize \
	  --min-gain-margin $(CH_THESIS_MARGIN) -o $@
$(CH6)/%_compensated.h5: $(CH6)/id.h5 $(CH_OPTS)
	$(PPF) design $< $$($(CHX) options design $* $<) --feedthrough-compensation plant \
	  --min-gain-margin $(CH_THESIS_MARGIN) -o $@
$(CH6)/three_ppftool.h5: $(CH6)/id.h5 $(CH_OPTS)
	$(PPF) design $< $$($(CHX) options targets three $<) $(CH_RECOMMENDED) -o $@
$(CH6)/%_z.h5: $(CH6)/%.h5
	$(PPF) discretize $< --fs 2500 -o $@
$(CH6)/%.png: $(CH6)/%.h5
	$(PPF) plot $< -o $@
$(CH6)/three_rule_random.h5: $(CH6)/three_rule_z.h5
	$(PPF) run $< --disturbance $(CH_RANDOM_DIST) $(CH_RANDOM) -o $@ $(CH_RUN_OK)

# one sine test per design and thesis mode (at ppftool's mode frequency), and the rule designs'
# tests again at the thesis's literal frequency
define CH6_SINE
$(CH6)/$(1)_$(3)$(2).h5: $(CH6)/$(1)_z.h5 $$(CH_OPTS)
	$$(PPF) run $$< $$(CH_RUN) \
	  $$$$($$(CHX) options sine $(call ch6_case,$(1)) $(2) $$< $(if $(filter thesis,$(3)),--thesis-frequency)) \
	  -o $$@ $$(CH_RUN_OK)
CH6_RUNS += $(CH6)/$(1)_$(3)$(2).h5
endef
$(foreach d,$(CH6_DESIGNS),$(foreach m,$(CH6_MODES_$(call ch6_case,$(d))),\
  $(eval $(call CH6_SINE,$(d),$(m),mode))))
$(if $(CH6_LITERAL),$(foreach d,$(filter %_rule,$(CH6_DESIGNS)),\
  $(foreach m,$(CH6_MODES_$(call ch6_case,$(d))),$(eval $(call CH6_SINE,$(d),$(m),thesis)))))

CH6_FILES := $(addprefix $(CH6)/,beam.h5 frf.h5 id.h5 three_rule_random.h5 one_rule.png \
  two_rule.png three_rule.png) $(foreach d,$(CH6_DESIGNS),$(CH6)/$(d).h5 $(CH6)/$(d)_z.h5) \
  $(CH6_RUNS)

$(CH6)/README.md: $(CH6_FILES) $(wildcard ppftool/chapters/chapter6*.py) $(CH_CODE)
	$(CHX) build 6 $(CH6) $(CH_BUILD)
