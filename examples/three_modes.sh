#!/usr/bin/env bash
# Three-mode control (thesis ch. 6.3): three filters designed top-down on the identified model
# with ppftool's defaults (no --ratio: the rule steps the ratio down from 1.45 until the gain
# margin reaches 1.5, here 1.2; the thesis's Table 6.2 ratios leave this model only about 1.2),
# sine tests at the three targeted modes, and a random run whose before/after FRFs are Fig. 6.7.
# Writes the C header and the figures.
#
#   PPF=.venv/bin/ppftool OUT=/tmp/three examples/three_modes.sh
#   RANDOM_OPTS="--t-on 10 --duration 20" ...   # a shorter random run
set -euo pipefail
PPF=${PPF:-ppftool}
OUT=${OUT:-build/examples/three_modes}
mkdir -p "$OUT"

$PPF model -o "$OUT/beam.h5"
$PPF measure "$OUT/beam.h5" --quiet ${MEASURE_OPTS:-} | $PPF identify - -o "$OUT/id.h5"
$PPF design "$OUT/id.h5" --target 33 --target 75 --target 133 -o "$OUT/design.h5"
$PPF discretize "$OUT/design.h5" --fs 2500 --emit-c "$OUT/ppf_filters.h" -o "$OUT/z.h5"
$PPF show "$OUT/design.h5" | sed -n '/^design/,/^$/p'
for sine in sine:33.2:0.3 sine:74.7:0.4 sine:132.8:0.4; do
  $PPF run "$OUT/z.h5" --disturbance "$sine" ${RUN_OPTS:-} -o "$OUT/run_${sine//:/_}.h5"
done
$PPF run "$OUT/z.h5" --disturbance random:0.3 ${RANDOM_OPTS:---t-on 60 --duration 120} \
  -o "$OUT/random.h5"
$PPF plot "$OUT/design.h5" -o "$OUT/design.png"
$PPF plot "$OUT/random.h5" -o "$OUT/random.png"
