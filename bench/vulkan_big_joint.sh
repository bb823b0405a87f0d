#!/usr/bin/env bash
# Vulkan training with a joint basis larger than one storage binding (issue 13): one iteration of
# SparseBTF Algorithm 1 at UBO2014's 151 x 151 directions, K dictionaries of joint rank R (default
# K = 8, R = 256: the K bases J together are 8 x 22801 x 256 floats, 187 MB, over lavapipe's 128 MiB
# maxStorageBufferRange, so each dictionary's J has its own buffer and product dispatch), on the
# native backend and on a Vulkan device, from the same start. Prints both objectives, beta and the
# membership masses, and their largest relative difference. Writes bench/out/vulkan_big_joint_*.
#
# usage: bench/vulkan_big_joint.sh [--device 0] [--dicts 8] [--rank 256]
# Cost on the 2-core machine: native 1.5-2 min, lavapipe (Mesa 22.3) 5-6 min, 4 GB of memory.
set -euo pipefail
cd "$(dirname "$0")/.."
BTFZ=${BTFZ:-build/tools/btfz}
device=0; dicts=8; rank=256
while [ $# -gt 0 ]; do
  case "$1" in
    --device) device=$2; shift 2 ;;
    --dicts) dicts=$2; shift 2 ;;
    --rank) rank=$2; shift 2 ;;
    -h|--help) sed -n '2,10p' "$0"; exit 0 ;;
    *) echo "bench/vulkan_big_joint.sh: unknown option $1" >&2; exit 1 ;;
  esac
done
out=bench/out; mkdir -p "$out"
for d in native "$device"; do
  f="$out/vulkan_big_joint_$d"
  t0=$(date +%s)
  "$BTFZ" train --input synth:leather,size=20,sampling=ubo2014,seed=1 --channels Y --dicts "$dicts" --tau 64 \
    --joint-rank "$rank" --max-iterations 1 --max-rounds 1 --batch 4 --quiet --out "$f.btfz" > /dev/null
  echo "device $d: $(( $(date +%s) - t0 )) s" >&2
  "$BTFZ" info "$f.btfz" --json > "$f.json"
done
python3 - "$out/vulkan_big_joint_native.json" "$out/vulkan_big_joint_$device.json" <<'PY'
import json, sys
def training(path):
    t = json.load(open(path))["training_json"]
    t = json.loads(t) if isinstance(t, str) else t
    return t["device"], t["channels"][0]["training"]
(da, a), (db, b) = training(sys.argv[1]), training(sys.argv[2])
ra, rb = a["per_round"][0], b["per_round"][0]
rows = [("objective", ra["objective"][-1], rb["objective"][-1]), ("beta", a["final_beta"], b["final_beta"])]
rows += [(f"mass[{k}]", x, y) for k, (x, y) in enumerate(zip(a["membership_mass"], b["membership_mass"]))]
print(f"| value | {da} | {db} | relative difference |\n|---|---|---|---|")
worst = 0.0
for name, x, y in rows:
    rel = abs(x - y) / max(abs(x), 1e-30)
    worst = max(worst, rel)
    print(f"| {name} | {x:.9g} | {y:.9g} | {rel:.1e} |")
print(f"largest relative difference {worst:.1e}")
sys.exit(0 if worst < 1e-4 else 1)
PY
