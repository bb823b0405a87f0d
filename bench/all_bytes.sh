#!/usr/bin/env bash
# All bytes counted at a full material's size (issue 13): a held-out material of N x N texels
# (default 400, UBO2014's size), compressed with a class ensemble EMBEDDED in the file and counted in
# the budget, measured against PCA at the same bytes (`btfz compare --baseline pca`).
#
# usage: bench/all_bytes.sh PRESET ENSEMBLE.btfz|own:R,R,R [--size N] [--latents L] [--pairs N]
#                           [--sampling S] [--scale X] [--no-baseline] [--extra "compress options"]
# own:R,R,R: the material's own joint HOSVD dictionaries (`btfz compress --joint-rank R,R,R --no-log`),
# embedded and counted the same way, e.g. own:256,64,64; --extra "--chroma ratio" for ratio chroma.
# --scale X: the synthetic pattern X times the preset's size (synth:...,scale=X; fabric's weave period
# is then 8X texels). --no-baseline: no PCA sweep (compare takes a few minutes instead of 10-14; the
# row's PCA cells are then '-').
# The own dictionaries are not normalised per pair by default (README, "The per-pair normalisation");
# --extra "--normalize on" gives the normalised working space.
# Writes bench/out/all_bytes_PRESET_L.{btfz,log,json} and prints one table row.
# Cost on the 2-core CI machine at 400 x 400, rings:4, 32 latents: compress 3-9 min (0.5 GB), compare
# with the baseline over 100 pairs 10-14 min (3 GB; the source is kept in memory, --cache-mb 4000).
set -euo pipefail
cd "$(dirname "$0")/.."
BTFZ=${BTFZ:-build/tools/btfz}
[ $# -ge 2 ] || { sed -n '2,17p' "$0"; exit 1; }
preset=$1; ens=$2; shift 2
size=400; latents=32; pairs=100; sampling=rings:4; extra=""; scale=""; baseline=(--baseline pca)
while [ $# -gt 0 ]; do
  case "$1" in
    --size) size=$2; shift 2 ;;
    --latents) latents=$2; shift 2 ;;
    --pairs) pairs=$2; shift 2 ;;
    --sampling) sampling=$2; shift 2 ;;
    --extra) extra=$2; shift 2 ;;
    --scale) scale=$2; shift 2 ;;
    --no-baseline) baseline=(); shift ;;
    *) echo "bench/all_bytes.sh: unknown option $1" >&2; exit 1 ;;
  esac
done
out=bench/out; mkdir -p "$out"
src="synth:$preset,size=$size,sampling=$sampling,seed=7${scale:+,scale=$scale}"
f="$out/all_bytes_${preset}_${latents}"
case "$ens" in
  own:*) dicts=(--joint-rank "${ens#own:}" --no-log) ;;
  *) dicts=(--ensemble "$ens") ;;
esac
# shellcheck disable=SC2086  # --extra is a list of options
"$BTFZ" compress "$src" "${dicts[@]}" $extra --budget-latents "$latents" --out "$f.btfz" > "$f.log"
"$BTFZ" compare "$src" "$f.btfz" --pairs "$pairs" "${baseline[@]}" --cache-mb 4000 --json --quiet > "$f.json"
python3 - "$f.json" "$preset" "$ens" "$latents" <<'PY'
import json, sys
d = json.load(open(sys.argv[1])); b = d.get("baseline")
pca = f"{b['psnr_rgb']:.2f} | {d['psnr_rgb'] - b['psnr_rgb']:+.2f}" if b else "- | -"
print(f"| {sys.argv[2]} | {sys.argv[3].split('/')[-1]} | {sys.argv[4]} | {d['bytes']} | {d['psnr_rgb']:.2f} | {pca} | "
      f"{d.get('seam_score', 0):.3f} | {d.get('colour_error_weighted', 0):.4f} / "
      f"{format(b.get('colour_error_weighted', 0), '.4f') if b else '-'} |")
PY
