#!/usr/bin/env python3
# Tables of bench/ceiling.md from the `btfz bench ceiling --json` outputs of the four presets.
#   ceiling_tables.py DIR_WITH_MATERIAL_JSONS OUT.json OUT.md COMMAND
import json
import os
import sys

src_dir, out_json, out_md, command = sys.argv[1:5]
names = [("leather", "leather (plastic, bumps)"), ("fabric", "fabric (woven)"), ("stone", "stone"),
         ("brushed_metal", "brushed metal")]
runs = {}
for key, _ in names:
    with open(os.path.join(src_dir, key + ".json")) as f:
        runs[key] = json.load(f)
with open(out_json, "w") as f:
    json.dump({"command": command, "runs": runs}, f, indent=1)
    f.write("\n")


def series(run, rep, space):
    for s in run["series"]:
        if s["representation"] == rep and s["space"] == space:
            return s
    return None


cols = [("separable", "log", "A-log"), ("separable", "linear", "A-lin"), ("joint", "log", "B-log"),
        ("joint", "linear", "B-lin")]
first = runs[names[0][0]]
lines = []
lines.append("Made by `%s` on %s." % (command, first["machine"]))
lines.append("")
lines.append("Sources: `synth:PRESET,size=%d,sampling=...,seed=7`, %u x %u texels, %u x %u directions, %ux%u patches (%u); "
             "weighting `%s`." % (first["width"], first["width"], first["height"], first["nL"], first["nV"],
                                  first["m1"], first["m2"], first["patches"], first["weighting"]))
lines.append("")
latents = [p["latents"] for p in first["pca"]]
for i, L in enumerate(latents):
    budget = first["pca"][i]["budget"]
    lines.append("**%d latents per texel (%d bytes)**: linear-RGB PSNR in dB; in parentheses with all bytes counted "
                 "(each basis truncated to the columns the kept coefficients use, fp16)." % (L, budget))
    lines.append("")
    lines.append("| material | PCA | " + " | ".join(c[2] for c in cols) + " | coefficients |")
    lines.append("|---|---|" + "---|" * len(cols) + "---|")
    for key, label in names:
        run = runs[key]
        best = max([run["pca"][i]["psnr_rgb"]] + [series(run, r, s)["points"][i]["psnr_rgb"] for r, s, _ in cols])
        pca = run["pca"][i]["psnr_rgb"]
        cells = [("**%.2f**" if pca == best else "%.2f") % pca]
        for r, s, _ in cols:
            ser = series(run, r, s)
            v = ser["points"][i]["psnr_rgb"]
            c = ser["counted_points"][i]["psnr_rgb"] if ser.get("counted_points") else None
            txt = "%.2f" % v
            if v == best:
                txt = "**" + txt + "**"
            if c is not None:
                txt += " (%.2f)" % c
            cells.append(txt)
        n = series(run, "separable", "log")["points"][i]["coefficients"]
        lines.append("| %s | %s | %d |" % (label, " | ".join(cells), n))
    lines.append("")

if "psnr_log" in first["pca"][0]:
    lines.append("**The log-domain PSNR** (compare's psnr_log: error of ln(clip(x) + 1e-3 peak)) of the same "
                 "selections, dictionaries not counted; PCA is the candidate that is best in linear RGB. "
                 "Latents " + " / ".join(str(L) for L in latents) + ":")
    lines.append("")
    lines.append("| material | PCA | " + " | ".join(c[2] for c in cols) + " |")
    lines.append("|---|---|" + "---|" * len(cols))
    for key, label in names:
        run = runs[key]
        cells = [" / ".join("%.1f" % q["psnr_log"] for q in run["pca"])]
        for r, s_, _ in cols:
            cells.append(" / ".join("%.1f" % q["psnr_log"] for q in series(run, r, s_)["points"]))
        lines.append("| %s | %s |" % (label, " | ".join(cells)))
    lines.append("")

lines.append("**Dictionary bytes** (fp16, three channels). Full bases: separable %d, joint %d. Truncated to the "
             "columns the kept coefficients use (uncounted selection; joint angular columns r per channel Y/U/V):" %
             (3 * series(first, "separable", "log")["dictionary_bytes_per_channel"],
              3 * series(first, "joint", "log")["dictionary_bytes_per_channel"]))
lines.append("")
lines.append("| material | space | " + " | ".join("%d latents" % L for L in latents) + " |")
lines.append("|---|---|" + "---|" * len(latents))
for key, label in names:
    run = runs[key]
    for space in ("log", "linear"):
        cells = []
        for i in range(len(latents)):
            pa = series(run, "separable", space)["points"][i]
            pb = series(run, "joint", space)["points"][i]
            r = "/".join(str(pb["used_columns"][c][2]) for c in range(3))
            cells.append("A %d, B %d (r %s)" % (pa["truncated_dictionary_bytes"], pb["truncated_dictionary_bytes"], r))
        lines.append("| %s | %s | %s |" % (label, space, " | ".join(cells)))
lines.append("")
lines.append("Run times (2 shared cores): " + ", ".join("%s %.0f s (PCA %.0f s)" % (k, runs[k]["seconds"],
                                                                                  runs[k]["pca_seconds"])
                                                     for k, _ in names) + ".")
table = "\n".join(lines)

begin, end = "<!-- ceiling tables: begin -->", "<!-- ceiling tables: end -->"
text = open(out_md).read() if os.path.exists(out_md) else "# Representation ceiling\n\n%s\n%s\n" % (begin, end)
a, b = text.index(begin) + len(begin), text.index(end)
text = text[:a] + "\n" + table + "\n" + text[b:]
with open(out_md, "w") as f:
    f.write(text)
