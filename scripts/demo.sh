#!/usr/bin/env bash
# The main job on a built-in synthetic material: train a small ensemble, compress a held-out
# material with it, inspect and validate the file, and write renders: EXR, and PNG pictures to look
# at (original | decoded | error side by side, a contact sheet of light/view pairs).
# Outputs go to demo/ (ignored by git). About 30 s on 2 cores (native CPU backend, no GPU needed).
set -euo pipefail
cd "$(dirname "$0")/.."
B=build/tools/btfz
mkdir -p demo
SRC="synth:leather,size=40,sampling=small,seed=7"
$B devices
if $B train --help >/dev/null 2>&1; then
  $B train --input synth:fabric,size=40,sampling=small --input synth:stone,size=40,sampling=small \
     --dicts 4 --tau 64 --epsilon 1e-5 --channels Y,U,V --max-points 48 --max-iterations 3 --max-rounds 20 \
     --out demo/ensemble.btfz
  $B compress "$SRC" --ensemble demo/ensemble.btfz --tau 128,32,32 --out demo/leather.btfz
else
  $B compress "$SRC" --dicts 4 --tau 128,32,32 --out demo/leather.btfz
fi
$B info demo/leather.btfz
$B validate demo/leather.btfz
$B render demo/leather.btfz --compare "$SRC" --light 0 --view 0 --out demo/leather_l0_v0.exr
$B render demo/leather.btfz --light-dir 45,30 --view-dir 20,200 --out demo/leather_interp.exr
$B render demo/leather.btfz --compare "$SRC" --light 0 --view 0 --side-by-side --out demo/leather_side_by_side.png
$B export demo/leather.btfz --contact-sheet --grid 5 --out demo/leather_sheet.png
# The figures over every texel and sampled pair: PSNR, seam score, colour error (btfz compare).
$B compare "$SRC" demo/leather.btfz
echo "demo: outputs in demo/"
