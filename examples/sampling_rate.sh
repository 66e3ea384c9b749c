#!/usr/bin/env bash
# A sampling-rate study (thesis ch. 3.2.2): one two-filter design, sampled at several rates; at
# each the sampled loop's stability and the 33 Hz sine test. Then the whole sweep with the
# z-plane maps at 3000 and 17000 Hz (Figs. 3.7, 3.8) and the damping against fs.
#
#   PPF=.venv/bin/ppftool OUT=/tmp/rates RATES="500 2500 10000" examples/sampling_rate.sh
set -euo pipefail
PPF=${PPF:-ppftool}
PYTHON=${PYTHON:-python3}
OUT=${OUT:-build/examples/sampling_rate}
RATES=${RATES:-300 500 1000 2500 5000 17000}
mkdir -p "$OUT"

$PPF model -o "$OUT/beam.h5"
$PPF design "$OUT/beam.h5" --plant model --target 33 --target 75 --ratio 1.2 --zeta-f 0.1 \
  -o "$OUT/design.h5"
printf '%8s  %-8s  %10s  %12s  %s\n' "fs Hz" "stable" "max |z|" "gain margin" "33 Hz sine"
for fs in $RATES; do
  $PPF discretize "$OUT/design.h5" --fs "$fs" --allow-unstable -o "$OUT/z_$fs.h5"
  status=0
  $PPF run "$OUT/z_$fs.h5" --disturbance sine:33.2:0.3 ${RUN_OPTS:-} -o "$OUT/run_$fs.h5" \
    2> "$OUT/run_$fs.log" || status=$?
  [ "$status" -eq 0 ] || [ "$status" -eq 4 ] || { cat "$OUT/run_$fs.log"; exit "$status"; }
  $PPF show "$OUT/run_$fs.h5" --json | $PYTHON -c '
import json, sys
d = json.load(sys.stdin)
z, r = d["discretize"], d["run"]
red = "unstable" if not r["stable"] else "%.2f dB" % r["reduction_db"]
print("%8g  %-8s  %10.6f  %12.3f  %s" % (z["fs"], z["stable"], z["max_abs_z"], z["gain_margin"], red))'
done
$PPF discretize "$OUT/design.h5" --fs 2500 --sweep-fs ${SWEEP:-200:17500:40} -o "$OUT/sweep.h5"
$PPF plot "$OUT/sweep.h5" --kind sweep -o "$OUT/sweep.png"
echo "sampling_rate: figures and stage files in $OUT"
