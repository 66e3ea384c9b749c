#!/usr/bin/env bash
# From a measured FRF in a CSV file to the real-time loop's C header, with no model of the
# structure: import the FRF, identify its modes, design one PPF filter for the second mode, sample
# it at 2500 Hz, write the C header, and run the sampled loop on the identified plant.
#
#   examples/frf_csv_to_c_header.sh                        # into build/examples/frf_csv_to_c_header
#   FRF_CSV=analyzer.csv TARGET=58 examples/frf_csv_to_c_header.sh   # your own FRF and mode
#   PPF=.venv/bin/ppftool PYTHON=.venv/bin/python OUT=/tmp/frf examples/frf_csv_to_c_header.sh
#
# FRF_CSV: a header line naming the columns freq_hz,H_re,H_im[,coherence] (or freq_hz,H_db,
# H_deg[,coherence]; other names through 'import frf --columns'), H = sensor volts per actuator
# volt. Without FRF_CSV the script writes one first.
set -euo pipefail
PPF=${PPF:-ppftool}
PYTHON=${PYTHON:-python3}
OUT=${OUT:-build/examples/frf_csv_to_c_header}
TARGET=${TARGET:-58.9}
mkdir -p "$OUT"

if [ -z "${FRF_CSV:-}" ]; then
  FRF_CSV="$OUT/analyzer_frf.csv"
  # STAND-IN FOR AN ANALYZER'S EXPORT, not made by ppftool: a collocated three-mode structure,
  # H(s) = 0.02 + sum g w^2 / (s^2 + 2 zeta w s + w^2) on 0.1 Hz lines up to 400 Hz.
  "$PYTHON" - "$FRF_CSV" <<'EOF'
import sys

import numpy as np

modes = [(21.4, 0.012, 0.8), (58.9, 0.009, 0.35), (121.0, 0.015, 0.2)]  # Hz, zeta, static gain
f = 0.1 * np.arange(1, 4001)
s = 2j * np.pi * f
H = 0.02 + sum(g * (2 * np.pi * fn) ** 2 / (s**2 + 4 * np.pi * z * fn * s + (2 * np.pi * fn) ** 2)
               for fn, z, g in modes)
np.savetxt(sys.argv[1], np.column_stack([f, H.real, H.imag]), fmt="%.17g", delimiter=",",
           header="freq_hz,H_re,H_im", comments="")
EOF
fi

$PPF import frf "$FRF_CSV" -o "$OUT/frf.h5"
$PPF identify "$OUT/frf.h5" -o "$OUT/id.h5"
$PPF show "$OUT/id.h5" | sed -n '/^identify/,/^$/p'
$PPF design "$OUT/id.h5" --target "$TARGET" \
  | $PPF discretize --fs 2500 --emit-c "$OUT/ppf_filters.h" -o "$OUT/z.h5"
# the sampled loop on the identified plant: a sine at the target, control on at 1 s
$PPF run "$OUT/z.h5" --plant identified --disturbance "sine:$TARGET:0.1" --t-on 1 \
  ${RUN_OPTS:-} -o "$OUT/run.h5"
echo "C header: $OUT/ppf_filters.h"
grep '^#define' "$OUT/ppf_filters.h"
