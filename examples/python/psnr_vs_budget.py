#!/usr/bin/env python3
"""PSNR against file budget for a synthetic material, through the btfz Python module.

Reads a preset synthetic BTF into memory (btfz.read_source), compresses the array at several
budgets (fp16 latents per texel: a file of at most 2 N W H bytes) with the shipped default
ensemble linked rather than embedded (the budget is then the material's own bytes; the ensemble
file is shared by many materials), decodes every sampled pair and measures psnr_rgb as
`btfz compare` defines it (peak: the 99.9th percentile of the source, both clipped to [0, peak]).

Writes into --out-dir:
  psnr_vs_budget.png   the curve (needs matplotlib; skipped with a message without it)
  original_vs_decoded.png   one (light, view) pair: the original, then the decoded image at each
                       budget, tone-mapped to sRGB (written with the standard library only)

Run from a build (PYTHONPATH names the folder that holds the module):
  PYTHONPATH=build/python python3 examples/python/psnr_vs_budget.py [--preset leather] [--size 40]
"""
import argparse
import os
import shutil
import struct
import sys
import time
import zlib

import numpy as np

import btfz

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_ENSEMBLE = os.path.join(HERE, "..", "..", "data", "ensembles", "rings4_K8_linear.btfz")


def psnr_rgb(source, decoded):
    """btfz compare's psnr_rgb (engine/include/btfz/engine/compare.hpp)."""
    s = np.asarray(source, np.float64).ravel()
    d = np.nan_to_num(np.asarray(decoded, np.float64).ravel(), nan=0.0, posinf=0.0, neginf=0.0)
    peak = np.sort(s)[int(np.ceil(0.999 * s.size)) - 1]
    mse = np.mean((np.clip(s, 0, peak) - np.clip(d, 0, peak)) ** 2)
    return float(10 * np.log10(peak ** 2 / mse))


def to_srgb8(img, exposure):
    """Linear RGB times exposure, clipped, sRGB-encoded, 8 bits (as `btfz render --out X.png`)."""
    x = np.clip(np.nan_to_num(img * exposure), 0, 1)
    x = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return (x * 255 + 0.5).astype(np.uint8)


def write_png(path, rgb8):
    """An 8-bit RGB PNG with zlib alone (no imaging library needed)."""
    h, w, _ = rgb8.shape
    raw = b"".join(b"\x00" + rgb8[y].tobytes() for y in range(h))

    def chunk(kind, data):
        c = kind + data
        return struct.pack(">I", len(data)) + c + struct.pack(">I", zlib.crc32(c) & 0xFFFFFFFF)

    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)) +
                chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--preset", default="leather", help="leather, fabric, stone or brushed_metal")
    ap.add_argument("--size", type=int, default=40, help="texels per side (default 40)")
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--budgets", default="8,16,32", help="fp16 latents per texel, comma-separated")
    ap.add_argument("--ensemble", default=DEFAULT_ENSEMBLE, help="ensemble .btfz for sampling=rings:4")
    ap.add_argument("--pair", default="5,20", help="light,view of the image comparison")
    ap.add_argument("--scale", type=int, default=4, help="pixels per texel in the image comparison")
    ap.add_argument("--out-dir", default="psnr_vs_budget_out")
    ap.add_argument("--pca", action="store_true", help="also the PCA baseline at the same budgets")
    ap.add_argument("--check", action="store_true", help="check compare's psnr_rgb against numpy on decode_all")
    a = ap.parse_args()

    budgets = [float(b) for b in a.budgets.split(",")]
    os.makedirs(a.out_dir, exist_ok=True)
    # A linked ensemble is looked up in the material's folder: put a copy there.
    ens = os.path.join(a.out_dir, os.path.basename(a.ensemble))
    if not os.path.exists(ens) or not os.path.samefile(ens, a.ensemble):
        shutil.copyfile(a.ensemble, ens)

    spec = "synth:%s,size=%d,sampling=rings:4,seed=%d" % (a.preset, a.size, a.seed)
    t = time.time()
    data, lights, views = btfz.read_source(spec)
    print("%s: %d views x %d lights x %d x %d texels read in %.1f s" % ((spec,) + data.shape[:4] + (time.time() - t,)))

    rows, decoded_images = [], []
    light, view = (int(v) for v in a.pair.split(","))
    for b in budgets:
        out = os.path.join(a.out_dir, "%s_%g.btfz" % (a.preset, b))
        t = time.time()
        r = btfz.compress(data, out, lights=lights, views=views, budget_latents=b, ensemble=ens, link_ensemble=True)
        tc = time.time() - t
        t = time.time()
        # btfz compare's figures (the same library as the command line), checked against numpy.
        c = btfz.compare(spec, out)
        td = time.time() - t
        with btfz.open(out) as m:
            decoded_images.append(m.image(light, view))
            if a.check:
                assert abs(psnr_rgb(data, m.decode_all()) - c["psnr_rgb"]) < 1e-3
        rows.append((b, r["bytes"], r["bytes"] / (2.0 * a.size * a.size), c["psnr_rgb"], tc, td))
        print("budget %5g latents: %8d bytes (%.2f latents per texel), psnr_rgb %.2f dB; compress %.1f s, compare %.1f s"
              % rows[-1])
    pca = []
    if a.pca:
        # The per-channel PCA baseline at the same budgets, from one analysis (btfz compare --baseline pca).
        t = time.time()
        c = btfz.compare(spec, out, baseline="pca", baseline_latents=budgets)
        pca = [(p["budget"] / (2.0 * a.size * a.size), p["psnr_rgb"]) for p in c["baseline_sweep"]]
        print("PCA baseline (%.1f s): %s" % (time.time() - t, ", ".join("%.2f dB at %g latents" % (p, l) for l, p in pca)))

    # Original | decoded at each budget, one exposure for all (99.5th percentile of the original).
    orig = data[view, light]
    exposure = 1.0 / max(np.percentile(orig, 99.5), 1e-12)
    gap = np.full((orig.shape[0] * a.scale, 2, 3), 255, np.uint8)
    tiles = []
    for img in [orig] + decoded_images:
        tiles += [np.kron(to_srgb8(img, exposure), np.ones((a.scale, a.scale, 1), np.uint8)), gap]
    strip = os.path.join(a.out_dir, "original_vs_decoded.png")
    write_png(strip, np.concatenate(tiles[:-1], axis=1))
    print("%s: light %d, view %d: original, then %s latents per texel" % (strip, light, view, ", ".join("%g" % b for b in budgets)))

    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: the PSNR plot is skipped (Debian: python3-matplotlib)")
        return 0
    fig, ax = plt.subplots(1, 2, figsize=(11, 4), gridspec_kw={"width_ratios": [1, 1.6]})
    ax[0].plot([r[2] for r in rows], [r[3] for r in rows], "o-", label="btfz (ensemble linked)")
    if pca:
        ax[0].plot([p[0] for p in pca], [p[1] for p in pca], "s--", label="per-channel PCA, same bytes (its basis counted)")
    ax[0].legend()
    ax[0].set_xscale("log", base=2)
    ax[0].set_xlabel("fp16 latents per texel (file bytes / 2 W H)")
    ax[0].set_ylabel("psnr_rgb (dB)")
    ax[0].set_title("%s %d x %d, rings:4" % (a.preset, a.size, a.size))
    ax[0].grid(True, alpha=0.3)
    ax[1].imshow(plt.imread(strip))
    ax[1].set_axis_off()
    ax[1].set_title("original | decoded at " + ", ".join("%g" % b for b in budgets))
    fig.tight_layout()
    plot = os.path.join(a.out_dir, "psnr_vs_budget.png")
    fig.savefig(plot, dpi=110)
    print(plot)
    return 0


if __name__ == "__main__":
    sys.exit(main())
