#!/usr/bin/env bash
# Two-mode control (thesis ch. 6.2, Table 6.1): two filters designed top-down on the identified
# model (the 75 Hz filter first, 1.3 x and damping 0.18; then the 33 Hz one, 1.45 x and 0.15),
# the Table 6.1 prediction at 2500 Hz, and sine tests at the first three controllable modes.
# The thesis's ratios leave this model a gain margin of 1.44, below ppftool's default 1.5.
#
#   PPF=.venv/bin/ppftool OUT=/tmp/two examples/two_modes.sh
set -euo pipefail
PPF=${PPF:-ppftool}
OUT=${OUT:-build/examples/two_modes}
mkdir -p "$OUT"

$PPF model -o "$OUT/beam.h5"
$PPF measure "$OUT/beam.h5" --quiet ${MEASURE_OPTS:-} | $PPF identify - -o "$OUT/id.h5"
$PPF design "$OUT/id.h5" --target 33 --target 75 --ratio 1.45 --ratio 1.3 \
  --zeta-f 0.15 --zeta-f 0.18 --min-gain-margin 1.2 \
  | $PPF discretize --fs 2500 -o "$OUT/z.h5"
$PPF show "$OUT/z.h5" | sed -n '/^discretize/,/^truth/p'     # Table 6.1
for sine in sine:33.2:0.3 sine:74.7:0.5 sine:132.8:0.4; do
  $PPF run "$OUT/z.h5" --disturbance "$sine" ${RUN_OPTS:-} -o "$OUT/run_${sine//:/_}.h5"
done
