#!/bin/bash
# Overlapping patches in the representation ceiling (issue 14): for each preset (held-out seed 7,
# 100 x 100 texels, rings:4, linear space), 10 x 10 patches without overlap (with the PCA baseline),
# 10 x 10 with overlap 2, and 12 x 12 with overlap 2, at 16, 32 and 64 latents.
# Writes bench/out/overlap_<preset>_m<side>_o<overlap>.json; bench/overlap.md is made from them.
# Usage: bench/overlap.sh [PRESET ...]   (default: brushed_metal stone; about 10 min each on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."
BTFZ=${BTFZ:-build/tools/btfz}
presets=${*:-brushed_metal stone}
mkdir -p bench/out
for p in $presets; do
  src="synth:$p,size=100,sampling=rings:4,seed=7"
  for cfg in "10 0" "10 2" "12 2"; do
    set -- $cfg
    extra="--no-pca"; [ "$2" = 0 ] && extra=""
    "$BTFZ" bench ceiling "$src" --space linear --latents 16,32,64 --no-dictionaries --patch "$1x$1" \
      --overlap "$2" $extra --json > "bench/out/overlap_${p}_m$1_o$2.json"
  done
done
