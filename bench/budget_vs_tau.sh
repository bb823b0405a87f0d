#!/usr/bin/env bash
# Budgeted global allocation (btfz compress --budget-latents N) against fixed-tau splits of the
# same file size, issue 8 "Budgets, not taus". For each material and budget it writes
#   budget, weights log-RGB (default) | budget, weights 1,1,1 | fixed tau at the default ratio
#   885:64:64 | fixed tau equal for Y, U, V
# where each fixed split takes the largest tau whose file fits the same budget, and reports the
# file size, the normalised-space SNR compress reports and linear-RGB / log PSNR from btfz compare.
# Usage: bench/budget_vs_tau.sh [BUILD_DIR] [ENSEMBLE.btfz] [OUT_DIR]
#   without an ensemble, one is trained (K = 4 on three presets at other seeds, about a minute).
# Environment: MATERIALS (default "leather fabric"), SIZE (40), SAMPLING (rings:4),
#   BUDGETS ("8 16 32"), PAIRS (compare --pairs, default 300), LINK (1: the material names the
#   ensemble file and the budget counts the material alone; 0: dictionaries embedded).
set -euo pipefail
BUILD=${1:-build}
B=$BUILD/tools/btfz
OUT=${3:-/tmp/btfz_budget_bench}
mkdir -p "$OUT"
SIZE=${SIZE:-40}
SAMPLING=${SAMPLING:-rings:4}
MATERIALS=${MATERIALS:-leather fabric}
BUDGETS=${BUDGETS:-8 16 32}
PAIRS=${PAIRS:-300}
LINK=${LINK:-1}
ENS=${2:-}
if [ -z "$ENS" ]; then
  ENS=$OUT/ens4.btfz
  [ -f "$ENS" ] || $B train --input synth:fabric,size=$SIZE,sampling=$SAMPLING,seed=11 \
      --input synth:stone,size=$SIZE,sampling=$SAMPLING,seed=12 --input synth:leather,size=$SIZE,sampling=$SAMPLING,seed=13 \
      --dicts 4 --tau 200,48,48 --epsilon 1e-5 --max-points 48 --max-iterations 2 --max-rounds 14 --out "$ENS" >/dev/null 2>&1
fi
# Material files name the ensemble by file name and are resolved from their own folder.
if [ "$(cd "$(dirname "$ENS")" && pwd)" != "$(cd "$OUT" && pwd)" ]; then cp "$ENS" "$OUT/"; ENS=$OUT/$(basename "$ENS"); fi
LINKARG=""
[ "$LINK" = 1 ] && LINKARG="--link-ensemble"
J() { python3 -c "import json,sys; d=json.load(open('$1')); print($2)"; }

printf "| material | latents | method | file bytes | latents/texel | Y,U,V coefficients per patch | SNR normalised (dB) | PSNR linear RGB (dB) | PSNR log (dB) |\n"
printf "|---|---|---|---|---|---|---|---|---|\n"
for mat in $MATERIALS; do
  SRC="synth:$mat,size=$SIZE,sampling=$SAMPLING"
  texels=$(( SIZE * SIZE ))
  for n in $BUDGETS; do
    budget=$(( n * 2 * texels ))
    run_compare() {  # $1 file, $2 label, $3 compress json
      $B compare "$SRC" "$1" --pairs "$PAIRS" --json --quiet > "$1.cmp.json"
      printf "| %s | %s | %s | %s | %s | %s | %s | %s | %s |\n" "$mat" "$n" "$2" \
        "$(J "$3" 'd["bytes"]')" "$(J "$3" '"%.2f" % d["latents_per_texel"]')" \
        "$(J "$3" '",".join("%.0f" % c["coefficients_per_patch"] for c in d["channels"])')" \
        "$(J "$3" '"%.2f" % d["snr_db"]')" "$(J "$1.cmp.json" '"%.2f" % d["psnr_rgb"]')" \
        "$(J "$1.cmp.json" '"%.2f" % d["psnr_log"]')"
    }
    f=$OUT/${mat}_${n}_budget.btfz
    $B compress "$SRC" --ensemble "$ENS" $LINKARG --budget-latents "$n" --json --quiet --out "$f" > "$f.json"
    run_compare "$f" "budget, weights log-RGB" "$f.json"
    f=$OUT/${mat}_${n}_budget111.btfz
    $B compress "$SRC" --ensemble "$ENS" $LINKARG --budget-latents "$n" --budget-weights 1,1,1 --json --quiet --out "$f" > "$f.json"
    run_compare "$f" "budget, weights 1,1,1" "$f.json"
    for split in ratio equal; do
      # Largest t with tau = (t * 885/64, t, t) (ratio) or (t, t, t) (equal) whose file fits.
      # Start from twice the formula's t (5 bytes a coefficient, 100-texel patches).
      if [ $split = ratio ]; then per=$(( 885 + 128 )); else per=192; fi
      lo=0; hi=$(( 2 * budget * 64 / (5 * (texels / 100) * per) + 2 ))
      while [ $((hi - lo)) -gt 1 ]; do
        mid=$(( (lo + hi) / 2 ))
        if [ $split = ratio ]; then ty=$(( mid * 885 / 64 )); else ty=$mid; fi
        f=$OUT/${mat}_${n}_${split}_try.btfz
        if $B compress "$SRC" --ensemble "$ENS" $LINKARG --tau $ty,$mid,$mid --json --quiet --out "$f" > "$f.json" 2>/dev/null &&
           [ "$(J "$f.json" 'd["bytes"]')" -le $budget ]; then lo=$mid; else hi=$mid; fi
      done
      [ $lo -ge 1 ] || { echo "| $mat | $n | fixed $split | no tau fits |"; continue; }
      if [ $split = ratio ]; then ty=$(( lo * 885 / 64 )); else ty=$lo; fi
      f=$OUT/${mat}_${n}_${split}.btfz
      $B compress "$SRC" --ensemble "$ENS" $LINKARG --tau $ty,$lo,$lo --json --quiet --out "$f" > "$f.json"
      run_compare "$f" "fixed tau $ty,$lo,$lo" "$f.json"
    done
  done
done
