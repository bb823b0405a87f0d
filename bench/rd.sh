#!/usr/bin/env bash
# Rate-distortion benchmark: btfz against the per-channel PCA baseline at equal bytes.
#
# For each preset, a held-out material (seed 7; the ensemble is trained on the presets at seed 1,
# 40 x 40 texels) is compressed at 8, 16, 32 and 64 fp16 latents per texel (btfz compress
# --budget-latents, dictionaries embedded and counted) and measured with `btfz compare SRC FILE
# --json` (linear-RGB PSNR, peak = 99.9th percentile, both clipped); the PCA baseline comes from one
# analysis per preset at exactly each file's bytes (`--baseline pca --baseline-bytes`). Writes bench/out/rd.json, a markdown table
# bench/out/rd.md and a plot bench/out/rd.svg (PSNR against bytes per texel).
#
# usage: bench/rd.sh [--sampling rings:4|ubo2014] [--size N] [--dicts K] [--ensemble E.btfz]
#                    [--space log|linear] [--latents "8 16 32 64"] [--presets "leather fabric ..."]
#                    [--joint-rank R] [--link] [--name NAME] [--pairs N] [--extra "OPTIONS"]
#   --joint-rank R  train a joint angular ensemble (spec 6.9) of rank R instead of a separable one
#   --link          compress with --link-ensemble: the ensemble is shared and not counted, so the
#                   bytes (and PCA's) are the material's alone
#   --name NAME     write bench/out/NAME.{json,md,svg} (default rd)
#   --pairs N       measure on N random (light, view) pairs (compare --pairs N, seed 1) instead of
#                   all; the PCA baseline is still fitted on every pair and priced for all of them
#   --extra "OPT"   more btfz compress options, e.g. "--value-drop-bits 8" or "--chroma auto"
# Cost on the 2-core CI machine (native backend): training the K = 4 ensemble about 2 min; the
# default sweep (4 presets x 4 budgets at 100 x 100) about 35 min, mostly compare and PCA.
set -euo pipefail
cd "$(dirname "$0")/.."
BTFZ=${BTFZ:-build/tools/btfz}
sampling=rings:4; size=100; dicts=4; ensemble=""; space=log
latents="8 16 32 64"; presets="leather fabric brushed_metal stone"
joint=0; link=""; name=rd; pairs=all; extra=""
while [ $# -gt 0 ]; do
  case "$1" in
    --sampling) sampling=$2; shift 2 ;;
    --size) size=$2; shift 2 ;;
    --dicts) dicts=$2; shift 2 ;;
    --ensemble) ensemble=$2; shift 2 ;;
    --space) space=$2; shift 2 ;;
    --latents) latents=$2; shift 2 ;;
    --presets) presets=$2; shift 2 ;;
    --joint-rank) joint=$2; shift 2 ;;
    --link) link="--link-ensemble"; shift ;;
    --name) name=$2; shift 2 ;;
    --pairs) pairs=$2; shift 2 ;;
    --extra) extra=$2; shift 2 ;;
    -h|--help) sed -n '2,25p' "$0"; exit 0 ;;
    *) echo "bench/rd.sh: unknown option $1" >&2; exit 1 ;;
  esac
done
case "$space" in log) pre="" ;; linear) pre="--no-log" ;; *) echo "bench/rd.sh: --space log|linear" >&2; exit 1 ;; esac
out=bench/out; mkdir -p "$out"
opt=",size=$size,sampling=$sampling"
if [ -z "$ensemble" ]; then
  kind=""; jopt=""
  if [ "$joint" != 0 ]; then kind="_J$joint"; jopt="--joint-rank $joint"; fi
  ensemble="$out/rd_ensemble_${space}_K${dicts}${kind}.btfz"
  if [ ! -f "$ensemble" ]; then
    inputs=(); for p in $presets; do inputs+=(--input "synth:$p$opt,seed=1"); done
    echo "training $ensemble on ${presets} (seed 1) ..." >&2
    "$BTFZ" train "${inputs[@]//size=$size/size=40}" $pre --dicts "$dicts" --tau 560,48,48 --max-iterations 4 --max-rounds 16 $jopt \
      --out "$ensemble" >&2
  fi
fi
rows="$out/${name}_rows.jsonl"; : > "$rows"
for p in $presets; do
  src="synth:$p$opt,seed=7"
  sizes=""; last=""
  for n in $latents; do
    f="$out/${name}_${p}_${n}.btfz"
    t0=$(date +%s.%N)
    "$BTFZ" compress "$src" $pre --ensemble "$ensemble" --budget-latents "$n" $link $extra --quiet --out "$f" >/dev/null
    t1=$(date +%s.%N)
    echo "$t0 $t1" > "$out/${name}_${p}_${n}.time"
    sizes="$sizes${sizes:+,}$(stat -c %s "$f")"; last=$f
  done
  # One PCA analysis per preset, at exactly the bytes of each btfz file (dictionaries counted).
  "$BTFZ" compare "$src" "$last" --baseline pca --baseline-bytes "$sizes" --pairs "$pairs" --json --quiet > "$out/${name}_${p}_pca.json"
  for n in $latents; do
    f="$out/${name}_${p}_${n}.btfz"
    "$BTFZ" compare "$src" "$f" --pairs "$pairs" --json --quiet > "$out/${name}_${p}_${n}.json"
    python3 - "$p" "$n" "$out/${name}_${p}_${n}.json" "$out/${name}_${p}_pca.json" $(cat "$out/${name}_${p}_${n}.time") >> "$rows" <<'PY'
import json, sys
p, n, path, pca_path = sys.argv[1], float(sys.argv[2]), sys.argv[3], sys.argv[4]
secs = float(sys.argv[6]) - float(sys.argv[5])
d = json.load(open(path)); sweep = json.load(open(pca_path))["baseline_sweep"]
# A linked file (spec 6.4) is priced alone: compare's "bytes" adds the external dictionaries.
nb = d["file_bytes"] if d.get("external_dictionary_bytes") else d["bytes"]
b = min(sweep, key=lambda s: abs(s["budget"] - nb))
print(json.dumps({"preset": p, "latents": n, "bytes": nb, "bytes_per_texel": nb / (d["width"] * d["height"]),
                  "dictionary_bytes": d.get("external_dictionary_bytes", 0),
                  "psnr_rgb": d["psnr_rgb"], "psnr_log": d["psnr_log"], "seam_score": d.get("seam_score"),
                  "colour_error": d.get("colour_error"), "colour_error_weighted": d.get("colour_error_weighted"),
                  "delta_e00": d.get("delta_e00"), "delta_e00_chroma": d.get("delta_e00_chroma"),
                  "pca_colour_error_weighted": b.get("colour_error_weighted"), "pca_delta_e00": b.get("delta_e00"),
                  "pca_psnr_rgb": b["psnr_rgb"],
                  "pca_psnr_log": b["psnr_log"], "pca_bytes": b["budget"], "pca_transform": b["transform"],
                  "compress_seconds": secs}))
PY
  done
done
python3 - "$rows" "$out" "$sampling" "$size" "$dicts" "$space" "$ensemble" "$name" "$joint" "${link:+linked}" <<'PY'
import json, sys, math
rows = [json.loads(l) for l in open(sys.argv[1])]
out, sampling, size, dicts, space, ens, name, joint = sys.argv[2:10]
linked = len(sys.argv) > 10 and sys.argv[10] == "linked"
counted = "ensemble shared, not counted (material bytes only)" if linked else "dictionaries counted"
kind = f"joint angular, rank {joint}" if joint != "0" else "separable"
json.dump({"sampling": sampling, "size": int(size), "dicts": int(dicts), "space": space, "ensemble": ens,
           "joint_rank": int(joint), "linked": linked, "rows": rows}, open(out + f"/{name}.json", "w"), indent=1)
with open(out + f"/{name}.md", "w") as f:
    f.write(f"btfz vs PCA at equal bytes: {sampling}, {size}x{size} texels, ensemble {ens.split('/')[-1]} "
            f"(K = {dicts} unless the file says otherwise; {kind}), {space} space, held-out seed 7, {counted}\n\n")
    f.write("| preset | latents | bytes/texel | btfz PSNR | PCA PSNR | btfz - PCA | btfz log PSNR | PCA log PSNR "
            "| seam | u'v' | u'v' weighted | dE00 (colour part) |\n")
    f.write("|---|---|---|---|---|---|---|---|---|---|---|---|\n")
    g = lambda r, k, fmt: format(r[k], fmt) if r.get(k) is not None else "-"
    for r in rows:
        f.write(f"| {r['preset']} | {r['latents']:g} | {r['bytes_per_texel']:.1f} | {r['psnr_rgb']:.2f} | "
                f"{r['pca_psnr_rgb']:.2f} | {r['psnr_rgb'] - r['pca_psnr_rgb']:+.2f} | {r['psnr_log']:.2f} | "
                f"{r['pca_psnr_log']:.2f} | {g(r, 'seam_score', '.3f')} | {g(r, 'colour_error', '.4f')} | "
                f"{g(r, 'colour_error_weighted', '.4f')} | {g(r, 'delta_e00', '.2f')} ({g(r, 'delta_e00_chroma', '.2f')}) |\n")
# SVG plot: PSNR against bytes per texel, one colour per preset, solid btfz, dashed PCA.
W, H, m = 640, 420, 56
xs = [r["bytes_per_texel"] for r in rows]; ys = [v for r in rows for v in (r["psnr_rgb"], r["pca_psnr_rgb"])]
x0, x1 = math.log2(min(xs)) - 0.2, math.log2(max(xs)) + 0.2
y0, y1 = math.floor(min(ys)) - 1, math.ceil(max(ys)) + 1
X = lambda v: m + (math.log2(v) - x0) / (x1 - x0) * (W - 2 * m)
Y = lambda v: H - m - (v - y0) / (y1 - y0) * (H - 2 * m)
cols = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e"]
s = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif" font-size="12">',
     f'<rect width="{W}" height="{H}" fill="white"/>',
     f'<line x1="{m}" y1="{H-m}" x2="{W-m}" y2="{H-m}" stroke="black"/><line x1="{m}" y1="{m}" x2="{m}" y2="{H-m}" stroke="black"/>',
     f'<text x="{W/2}" y="{H-16}" text-anchor="middle">bytes per texel (log scale)</text>',
     f'<text x="16" y="{H/2}" transform="rotate(-90 16 {H/2})" text-anchor="middle">linear-RGB PSNR (dB)</text>',
     f'<text x="{W/2}" y="20" text-anchor="middle">btfz (solid) vs PCA (dashed), {sampling}, {space} space</text>']
for y in range(int(y0), int(y1) + 1, 2):
    s.append(f'<text x="{m-6}" y="{Y(y)+4}" text-anchor="end">{y}</text><line x1="{m}" y1="{Y(y)}" x2="{W-m}" y2="{Y(y)}" stroke="#ddd"/>')
for v in sorted(set(round(x) for x in xs)):
    s.append(f'<text x="{X(v)}" y="{H-m+16}" text-anchor="middle">{v}</text>')
for i, p in enumerate(dict.fromkeys(r["preset"] for r in rows)):
    pr = [r for r in rows if r["preset"] == p]; c = cols[i % len(cols)]
    for key, dash in (("psnr_rgb", ""), ("pca_psnr_rgb", ' stroke-dasharray="5,4"')):
        pts = " ".join(f"{X(r['bytes_per_texel']):.1f},{Y(r[key]):.1f}" for r in pr)
        s.append(f'<polyline points="{pts}" fill="none" stroke="{c}" stroke-width="2"{dash}/>')
    s.append(f'<text x="{W-m+4}" y="{Y(pr[-1]["psnr_rgb"])+4}" fill="{c}">{p}</text>')
s.append("</svg>")
open(out + f"/{name}.svg", "w").write("\n".join(s))
print(open(out + f"/{name}.md").read())
PY
