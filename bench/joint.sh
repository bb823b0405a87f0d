#!/usr/bin/env bash
# Joint angular against separable dictionaries at equal coefficient counts (issue 13, spec 6.9).
#
# Two ensembles are trained with the same command on the same patches (the presets at seed 1,
# 40 x 40 texels, rings:4 sampling: 37 x 37 directions): separable (K 4D dictionaries) and joint
# (K dictionaries of U1, U2 and an (nL nV) x R basis J, --joint-rank R). Held-out materials (seed 7,
# --size texels) are compressed with each at the same fixed tau per channel and --no-early-stop, so
# both keep exactly tau coefficients per patch and channel; the third row is the material's own
# K = 1 joint HOSVD (btfz compress --joint-rank R, no ensemble). Reported: the error per element in
# the normalised space (what Algorithm 2 minimises; the compress report's figure) and its SNR, per
# channel and over Y, U, V. Writes bench/out/joint.md.
#
# usage: bench/joint.sh [--size 100] [--dicts 4] [--rank 128] [--taus "64 256"] [--presets "brushed_metal leather"]
#                       [--train-presets "brushed_metal leather fabric stone"]
# Cost on the 2-core machine (native backend): each training a few minutes; each compress seconds.
set -euo pipefail
cd "$(dirname "$0")/.."
BTFZ=${BTFZ:-build/tools/btfz}
size=100; dicts=4; rank=128; taus="64 256"; presets="brushed_metal leather"
train_presets="brushed_metal leather fabric stone"
while [ $# -gt 0 ]; do
  case "$1" in
    --size) size=$2; shift 2 ;;
    --dicts) dicts=$2; shift 2 ;;
    --rank) rank=$2; shift 2 ;;
    --taus) taus=$2; shift 2 ;;
    --presets) presets=$2; shift 2 ;;
    --train-presets) train_presets=$2; shift 2 ;;
    -h|--help) sed -n '2,16p' "$0"; exit 0 ;;
    *) echo "bench/joint.sh: unknown option $1" >&2; exit 1 ;;
  esac
done
out=bench/out; mkdir -p "$out"
inputs=(); for p in $train_presets; do inputs+=(--input "synth:$p,size=40,sampling=rings:4,seed=1"); done
train() {  # $1 = output, rest = extra options; the separable and the joint run differ only there
  local f=$1; shift
  if [ ! -f "$f" ]; then
    echo "training $f ..." >&2
    local t0; t0=$(date +%s)
    "$BTFZ" train "${inputs[@]}" --dicts "$dicts" --tau 560,48,48 --max-iterations 4 --max-rounds 8 --quiet "$@" --out "$f" >&2
    echo "  $(( $(date +%s) - t0 )) s" >&2
  fi
}
sep="$out/joint_sep_K${dicts}.btfz"; jnt="$out/joint_joint_K${dicts}_R${rank}.btfz"
train "$sep"
train "$jnt" --joint-rank "$rank"
# "Y error snr, U error snr, V error snr, total snr" from a compress --json report.
figures() {
  python3 -c '
import json, sys
r = json.load(sys.stdin)
cells = ["%.4g (%.2f dB)" % (c["error"], c["snr_db"]) for c in r["channels"]]
print(" | ".join(cells) + " | %.2f dB | %d" % (r["snr_db"], r["bytes"]))'
}
md="$out/joint.md"
{
  echo "| material | tau Y,U,V | dictionaries | Y error (SNR) | U error (SNR) | V error (SNR) | SNR all | file bytes |"
  echo "|---|---|---|---|---|---|---|---|"
} > "$md"
for p in $presets; do
  src="synth:$p,size=$size,sampling=rings:4,seed=7"
  for t in $taus; do
    tu=$(( t / 4 > 0 ? t / 4 : 1 ))
    tau="$t,$tu,$tu"
    for kind in separable joint hosvd; do
      case $kind in
        separable) opts=(--ensemble "$sep"); label="separable K=$dicts (trained)" ;;
        joint) opts=(--ensemble "$jnt"); label="joint K=$dicts R=$rank (trained)" ;;
        hosvd) opts=(--joint-rank "$rank"); label="joint K=1 R=$rank (own HOSVD)" ;;
      esac
      row=$("$BTFZ" compress "$src" "${opts[@]}" --tau "$tau" --no-early-stop --json --quiet --out "$out/joint_${p}_${kind}_${t}.btfz" | figures)
      echo "| $p | $tau | $label | $row |" | tee -a "$md"
    done
  done
done
echo "wrote $md" >&2
