#!/bin/bash
# The representation ceiling of issue 13 on the four presets (seed 7, not a training seed):
# runs `btfz bench ceiling` on each and writes bench/ceiling.json (all runs) and the tables of
# bench/ceiling.md (between the markers, the prose around them is kept).
#   bench/ceiling.sh [BTFZ] [SIZE] [SAMPLING]      defaults: build/tools/btfz 100 rings:4
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
btfz=${1:-$here/../build/tools/btfz}
size=${2:-100}
sampling=${3:-rings:4}
out=$(mktemp -d)
for m in leather fabric stone brushed_metal; do
    echo "ceiling: $m" >&2
    "$btfz" bench ceiling "synth:$m,size=$size,sampling=$sampling,seed=7" --json > "$out/$m.json"
done
python3 "$here/ceiling_tables.py" "$out" "$here/ceiling.json" "$here/ceiling.md" \
    "bench/ceiling.sh $btfz $size $sampling"
rm -rf "$out"
