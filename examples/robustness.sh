#!/usr/bin/env bash
# A robustness check: design the two-filter controller on the identified model of the nominal
# beam, then run that same controller (same filter frequencies, damping and gains) on perturbed
# truth plants, support stiffness and damping varied, and report the spread of the reduction.
#
#   PPF=.venv/bin/ppftool OUT=/tmp/robust STIFFNESS="0 20" ZETAS="thesis 0.005" examples/robustness.sh
#
# ZETAS: `thesis` is the model's default damping (Table 6.1's modes 2-6); a number sets every mode.
# The controller is carried to each plant with `ppftool design --plant model --gain ...`, its
# ratios recomputed so that the filter frequencies stay those of the nominal design.
set -euo pipefail
PPF=${PPF:-ppftool}
PYTHON=${PYTHON:-python3}
OUT=${OUT:-build/examples/robustness}
STIFFNESS=${STIFFNESS:-0 5 20}
ZETAS=${ZETAS:-thesis 0.005 0.02}
mkdir -p "$OUT"
: > "$OUT/reductions.tsv"

# the nominal design, on the identified model of the nominal beam
$PPF model -o "$OUT/beam.h5"
$PPF measure "$OUT/beam.h5" --quiet ${MEASURE_OPTS:-} | $PPF identify - -o "$OUT/id.h5"
$PPF design "$OUT/id.h5" --target 33 --target 75 --ratio 1.2 --zeta-f 0.1 -o "$OUT/design.h5"
$PPF show "$OUT/design.h5" --json > "$OUT/design.json"

# the options that put the nominal filters on another plant: each target at that plant's nearest
# mode, the ratio that keeps the nominal filter frequency, the nominal damping and gain
carry() {
  $PPF show "$1" --json | $PYTHON -c '
import json, sys
plant = json.load(sys.stdin)["model"]["modes"]
design = json.load(open(sys.argv[1]))["design"]["filters"]
words = []
for f in design:
    mode = min(plant, key=lambda m: abs(m["freq_hz"] - f["target_hz"]))["freq_hz"]
    words += ["--target", "%.9g" % mode, "--ratio", "%.9g" % (f["freq_hz"] / mode),
              "--zeta-f", "%.9g" % f["zeta"], "--gain", "%.9g" % f["gain"]]
print(" ".join(words))' "$OUT/design.json"
}

printf '%10s  %-8s  %8s  %10s  %10s\n' "K N m/rad" "zeta" "margin" "mode 2 dB" "mode 3 dB"
for k in $STIFFNESS; do
  for zeta in $ZETAS; do
    name="k${k}_z${zeta}"
    zopt=""
    [ "$zeta" = thesis ] || zopt="--zeta $zeta"
    $PPF model --support-stiffness "$k" $zopt -o "$OUT/$name.h5"
    # shellcheck disable=SC2046  # the options are words
    $PPF design "$OUT/$name.h5" --plant model $(carry "$OUT/$name.h5") --allow-unstable \
      | $PPF discretize --fs 2500 --allow-unstable -o "$OUT/${name}_z.h5"
    row="$k $zeta"
    for mode in 2 3; do
      f=$($PPF show "$OUT/$name.h5" --json | $PYTHON -c \
        "import json,sys; print(json.load(sys.stdin)['model']['modes'][$mode - 1]['freq_hz'])")
      status=0
      $PPF run "$OUT/${name}_z.h5" --disturbance "sine:$f:0.3" ${RUN_OPTS:-} \
        -o "$OUT/${name}_mode$mode.h5" 2> "$OUT/${name}_mode$mode.log" || status=$?
      [ "$status" -eq 0 ] || [ "$status" -eq 4 ] || { cat "$OUT/${name}_mode$mode.log"; exit 1; }
    done
    $PYTHON - "$OUT" "$name" "$k" "$zeta" <<'PY'
import json, subprocess, sys, os
out, name, k, zeta = sys.argv[1:]
ppf = os.environ.get("PPF", "ppftool").split()
def show(path):
    return json.loads(subprocess.run(ppf + ["show", path, "--json"], check=True,
                                     capture_output=True).stdout)
z = show(f"{out}/{name}_z.h5")["discretize"]  # the model plant: top-level keys
red = []
for mode in (2, 3):
    r = show(f"{out}/{name}_mode{mode}.h5")["run"]
    red.append(r["reduction_db"] if r["stable"] else None)
with open(f"{out}/reductions.tsv", "a") as f:
    f.write("\t".join([k, zeta, str(z["gain_margin"])] + [str(x) for x in red]) + "\n")
cells = ["%10s" % ("unstable" if x is None else "%.2f" % x) for x in red]
print("%10s  %-8s  %8.3f  %s" % (k, zeta, z["gain_margin"], "  ".join(cells)))
PY
  done
done
$PYTHON - "$OUT/reductions.tsv" <<'PY'
import sys
rows = [line.split("\t") for line in open(sys.argv[1]).read().splitlines()]
for j, mode in ((3, 2), (4, 3)):
    values = [float(r[j]) for r in rows if r[j] != "None"]
    unstable = sum(r[j] == "None" for r in rows)
    if values:
        print("mode %d: reduction %.2f to %.2f dB (spread %.2f dB, mean %.2f) over %d plants%s"
              % (mode, min(values), max(values), max(values) - min(values),
                 sum(values) / len(values), len(values),
                 "; %d unstable" % unstable if unstable else ""))
PY
