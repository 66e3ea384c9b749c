#!/usr/bin/env bash
# One-mode control (thesis ch. 6.1): measure and identify the beam, design one PPF filter on the
# identified model for mode 2, sample it at 2500 Hz and run the thesis's sine tests on the truth
# plant, control on at 2 s. Prints each run's reduction.
#
#   examples/one_mode.sh                     # into build/examples/one_mode
#   PPF=.venv/bin/ppftool OUT=/tmp/one examples/one_mode.sh
#   MEASURE_OPTS="--duration 120 --nperseg 32768" RUN_OPTS="--duration 4" examples/one_mode.sh
set -euo pipefail
PPF=${PPF:-ppftool}
OUT=${OUT:-build/examples/one_mode}
mkdir -p "$OUT"

$PPF model -o "$OUT/beam.h5"
$PPF measure "$OUT/beam.h5" --quiet ${MEASURE_OPTS:-} | $PPF identify - -o "$OUT/id.h5"
# the thesis's filter: 1.45 x the mode, damping 0.15, gain at the root-locus coalescence
$PPF design "$OUT/id.h5" --target 33 --ratio 1.45 --zeta-f 0.15 \
  | $PPF discretize --fs 2500 --emit-c "$OUT/ppf_filters.h" -o "$OUT/z.h5"
$PPF show "$OUT/z.h5" | sed -n '/^design/,/^$/p'
# the controlled mode (32 Hz in the thesis, 33.2 Hz here) and the next one (spillover)
for sine in sine:33.2:0.3 sine:74.7:0.4; do
  $PPF run "$OUT/z.h5" --disturbance "$sine" ${RUN_OPTS:-} -o "$OUT/run_${sine//:/_}.h5"
done
