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
	  CH6_DESIGNS="one_rule one_optimize one_compensated two_rule three_rule" \
	  CH5_MEASURED_RECORDS= CH5_MEASURED_FIGURE= CH6M_DESIGNS= CH6_CAUSES=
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

# the measured beam's FRF test, identification and figure (chapters-smoke: the model alone)
CH5_MEASURED_RECORDS ?= measured_frf.h5 measured_id.h5
CH5_MEASURED_FIGURE ?= measured_id.png
CH5_FILES := $(addprefix $(CH5)/,beam.h5 frf.h5 id.h5 clamp.h5 clamp_frf.h5 frf.png id.png \
  measured.h5 $(CH5_MEASURED_RECORDS) $(CH5_MEASURED_FIGURE))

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
# the thesis's measured beam, as `ppftool update` fitted it (chapter 6 runs it too)
$(CH5)/measured.h5: $(STAMP) examples/thesis_measured.toml
	mkdir -p $(@D)
	$(PPF) model --config examples/thesis_measured.toml -o $@
$(CH5)/measured_frf.h5: $(CH5)/measured.h5
	$(PPF) measure $< --quiet $(CH_MEASURE) -o $@
$(CH5)/measured_id.h5: $(CH5)/measured_frf.h5
	$(PPF) identify $< -o $@
$(CH5)/%.png: $(CH5)/%.h5
	$(PPF) plot $< -o $@
$(CH5)/README.md: $(CH5_FILES) ppftool/chapters/chapter5.py $(CH_CODE)
	$(CHX) build 5 $(CH5) $(CH_BUILD)

# ---------------------------------------------------------------------------------------------
# chapter 6: the one-, two- and three-filter controllers, on the analytic beam ($(CH6)) and on the
# thesis's measured beam ($(CH6M), examples/thesis_measured.toml), and the causes tried for the
# findings that come out reversed (issue 18), each a folder of the measured beam's rule designs
# run another way: in-place (PPF_T8.C's state update), delay1 (one sample of computational
# delay), smooth (a smoothing low-pass between DAC and patch: its own beam and identification)

CH6_DESIGNS ?= one_rule one_optimize one_compensated two_rule two_optimize two_compensated \
  three_rule three_optimize three_compensated three_ppftool
CH6_MODES_one ?= 2 3
CH6_MODES_two ?= 2 3 4
CH6_MODES_three ?= 2 3 4
# the rule designs' tests again at the thesis's literal frequencies (empty: not)
CH6_LITERAL ?= yes
# the measured beam's designs, the causes tried (empty: none) and the smoothing corner tried
# (the thesis states none)
CH6M_DESIGNS ?= $(CH6_DESIGNS)
CH6_CAUSES ?= in-place delay1 smooth
CH6_SMOOTH_HZ ?= 1000
CH6M := $(CH6)/measured
CH6_MEASURED_MODEL := --config examples/thesis_measured.toml
ch6_case = $(firstword $(subst _, ,$(1)))

chapter6: $(CH6)/README.md

# one beam in folder $(1): `ppftool model $(2)`, measured and identified
define CH6_CHAIN
$(1)/beam.h5: $(STAMP) $(if $(2),examples/thesis_measured.toml)
	mkdir -p $$(@D)
	$$(PPF) model $(2) -o $$@
$(1)/frf.h5: $(1)/beam.h5
	$$(PPF) measure $$< --quiet $$(CH_MEASURE) -o $$@
$(1)/id.h5: $(1)/frf.h5
	$$(PPF) identify $$< -o $$@
endef

# the designs on folder $(1)'s id.h5 (extra design options $(2)), each sampled at the thesis's
# 2500 Hz, and the three-filter random run
define CH6_BEAM
$(1)/%_rule.h5: $(1)/id.h5 $$(CH_OPTS)
	$$(PPF) design $$< $$$$($$(CHX) options design $$* $$<) --min-gain-margin $$(CH_THESIS_MARGIN) \
	  $(2) -o $$@
$(1)/%_optimize.h5: $(1)/id.h5 $$(CH_OPTS)
	$$(PPF) design $$< $$$$($$(CHX) options design $$* $$<) --method optimize \
	  --min-gain-margin $$(CH_THESIS_MARGIN) $(2) -o $$@
$(1)/%_compensated.h5: $(1)/id.h5 $$(CH_OPTS)
	$$(PPF) design $$< $$$$($$(CHX) options compensated $$* $$<) \
	  --min-gain-margin $$(CH_THESIS_MARGIN) $(2) -o $$@
$(1)/three_ppftool.h5: $(1)/id.h5 $$(CH_OPTS)
	$$(PPF) design $$< $$$$($$(CHX) options targets three $$<) $$(CH_RECOMMENDED) $(2) -o $$@
$(1)/%_z.h5: $(1)/%.h5
	$$(PPF) discretize $$< --fs 2500 -o $$@
$(1)/three_rule_random.h5: $(1)/three_rule_z.h5
	$$(PPF) run $$< --disturbance $$(CH_RANDOM_DIST) $$(CH_RANDOM) -o $$@ $$(CH_RUN_OK)
endef

# one sine test in folder $(1) of design $(2) and thesis mode $(3) (at the beam's mode frequency,
# or at the thesis's literal frequency when $(4) is thesis), added to the folder's runs
define CH6_SINE
$(1)/$(2)_$(4)$(3).h5: $(1)/$(2)_z.h5 $$(CH_OPTS)
	$$(PPF) run $$< $$(CH_RUN) \
	  $$$$($$(CHX) options sine $(call ch6_case,$(2)) $(3) $$< $(if $(filter thesis,$(4)),--thesis-frequency)) \
	  -o $$@ $$(CH_RUN_OK)
CH6_RUNS_$(1) += $(1)/$(2)_$(4)$(3).h5
endef

# every design's sine test of each thesis mode in folder $(1), designs $(2); with $(3) the rule
# designs' tests again at the thesis's literal frequencies
ch6_sines = $(foreach d,$(2),$(foreach m,$(CH6_MODES_$(call ch6_case,$(d))),\
  $(eval $(call CH6_SINE,$(1),$(d),$(m),mode))))\
  $(if $(3),$(foreach d,$(filter %_rule,$(2)),\
  $(foreach m,$(CH6_MODES_$(call ch6_case,$(d))),$(eval $(call CH6_SINE,$(1),$(d),$(m),thesis)))))
# a folder's stage files: designs $(2), their sampled loops and runs, the random run with three_rule
ch6_files = $(addprefix $(1)/,beam.h5 frf.h5 id.h5) $(foreach d,$(2),$(1)/$(d).h5 $(1)/$(d)_z.h5) \
  $(CH6_RUNS_$(1)) $(if $(filter three_rule,$(2)),$(1)/three_rule_random.h5)

$(eval $(call CH6_CHAIN,$(CH6),))
$(eval $(call CH6_BEAM,$(CH6),))
# the measured beam's model, FRF and identification are chapter 5's (the same commands)
$(CH6M)/beam.h5: $(CH5)/measured.h5
	mkdir -p $(@D) && cp $< $@
$(CH6M)/frf.h5: $(CH5)/measured_frf.h5 | $(CH6M)/beam.h5
	cp $< $@
$(CH6M)/id.h5: $(CH5)/measured_id.h5 | $(CH6M)/beam.h5
	cp $< $@
$(eval $(call CH6_BEAM,$(CH6M),))
$(call ch6_sines,$(CH6),$(CH6_DESIGNS),$(CH6_LITERAL))
$(call ch6_sines,$(CH6M),$(CH6M_DESIGNS),$(CH6_LITERAL))
$(CH6)/%.png: $(CH6)/%.h5
	$(PPF) plot $< -o $@

# the causes: the measured beam's rule designs sampled another way, or (smooth) its own chain
CH6_CAUSE_DESIGNS := one_rule two_rule three_rule
CH6C := $(CH6M)/causes
$(CH6C)/in-place/%_z.h5: $(CH6M)/%.h5
	mkdir -p $(@D)
	$(PPF) discretize $< --fs 2500 --state-update in-place --allow-unstable -o $@
$(CH6C)/delay1/%_z.h5: $(CH6M)/%.h5
	mkdir -p $(@D)
	$(PPF) discretize $< --fs 2500 --delay 1 --allow-unstable -o $@
# the smoothing filter makes the identified plant non-negative-imaginary near 1 kHz
$(eval $(call CH6_CHAIN,$(CH6C)/smooth,$(CH6_MEASURED_MODEL) --smoothing-hz $(CH6_SMOOTH_HZ)))
$(eval $(call CH6_BEAM,$(CH6C)/smooth,--allow-non-ni))
$(foreach c,$(CH6_CAUSES),$(call ch6_sines,$(CH6C)/$(c),$(CH6_CAUSE_DESIGNS),))
$(CH6C)/%/three_rule_random.h5: $(CH6C)/%/three_rule_z.h5
	$(PPF) run $< --disturbance $(CH_RANDOM_DIST) $(CH_RANDOM) -o $@ $(CH_RUN_OK)
CH6_CAUSE_FILES := $(foreach c,$(CH6_CAUSES),$(CH6_RUNS_$(CH6C)/$(c)) \
  $(CH6C)/$(c)/three_rule_random.h5 $(CH6C)/$(c)/two_rule_z.h5)

CH6_FILES := $(call ch6_files,$(CH6),$(CH6_DESIGNS)) \
  $(if $(CH6M_DESIGNS),$(call ch6_files,$(CH6M),$(CH6M_DESIGNS))) \
  $(addprefix $(CH6)/,one_rule.png two_rule.png three_rule.png) $(CH6_CAUSE_FILES)

$(CH6)/README.md: $(CH6_FILES) $(wildcard ppftool/chapters/chapter6*.py) $(CH_CODE)
	$(CHX) build 6 $(CH6) $(CH_BUILD)
