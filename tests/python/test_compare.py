"""btfz.compare: the command line's quality measurement from Python."""
import json
import subprocess

import numpy as np
import pytest

import btfz

pytestmark = pytest.mark.skipif(not btfz.has_pipeline, reason="module built without btfz_pipeline")

SYNTH = "synth:leather,size=20,sampling=rings:4"


@pytest.fixture(scope="module")
def material(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("cmp") / "leather.btfz")
    btfz.compress(SYNTH, out)
    return out


def test_figures_equal_numpy_on_decode_all(material):
    r = btfz.compare(SYNTH, material, heatmap=True)
    data, _, _ = btfz.read_source(SYNTH)
    dec = btfz.open(material).decode_all()
    s, d = data.astype(np.float64), dec.astype(np.float64)
    flat = np.sort(s.ravel())
    peak = flat[int(np.ceil(0.999 * flat.size)) - 1]  # nearest rank
    assert r["peak"] == pytest.approx(peak, rel=1e-6)
    cs, cd = np.clip(s, 0, peak), np.clip(d, 0, peak)
    assert r["psnr_rgb"] == pytest.approx(10 * np.log10(peak ** 2 / np.mean((cs - cd) ** 2)), abs=1e-4)
    assert r["pairs"] == 37 * 37 and r["bytes"] > 0
    # heatmap: per texel, the mean |clip(D) - clip(S)| over pairs and R, G, B.
    assert r["heatmap"].shape == (20, 20)
    assert np.allclose(r["heatmap"], np.abs(cs - cd).mean(axis=(0, 1, 4)), rtol=1e-4, atol=1e-7)


def test_same_report_as_the_command_line(tool, material):
    r = btfz.compare(SYNTH, material, pairs=100, seed=3)
    out = subprocess.run([tool, "compare", SYNTH, material, "--pairs", "100", "--seed", "3", "--json"],
                         check=True, capture_output=True, text=True).stdout
    c = json.loads(out)
    for k in ("psnr_rgb", "psnr_log", "mre", "peak", "bytes", "pairs", "seam_score", "colour_error"):
        assert r[k] == pytest.approx(c[k], rel=1e-5, abs=1e-4), k


def test_baseline(material):
    r = btfz.compare(SYNTH, material, baseline="pca", pairs=200, baseline_latents=[8, 16], pca_transform="rgb")
    assert r["baseline"]["method"] == "pca" and r["baseline"]["transform"] == "rgb"
    assert [p["budget"] for p in r["baseline_sweep"]] == [8 * 2 * 400, 16 * 2 * 400]
    assert r["baseline_sweep"][0]["psnr_rgb"] < r["baseline_sweep"][1]["psnr_rgb"]


def test_bad_parameters(material):
    with pytest.raises(btfz.ParamError):
        btfz.compare(SYNTH, material, pairs=0)
    with pytest.raises(btfz.ParamError, match="baseline"):
        btfz.compare(SYNTH, material, baseline_latents=[8])
    with pytest.raises(btfz.ParamError, match="unknown transform"):
        btfz.compare(SYNTH, material, baseline="pca", pca_transform="xyz")
    with pytest.raises(TypeError, match="needs lights="):  # an array source without its direction tables
        btfz.compare(np.zeros((1, 1, 1, 1, 3), np.float32), material)
    with pytest.raises(btfz.Error):
        btfz.compare(SYNTH, "/nonexistent.btfz")
    with pytest.raises(ValueError, match="16 x 16 texels, the .btfz 20 x 20"):
        btfz.compare("synth:leather,size=16,sampling=rings:4", material)  # another size


def test_array_source_gives_the_same_figures(material):
    data, lights, views = btfz.read_source(SYNTH)
    a = btfz.compare(SYNTH, material, pairs=50, seed=2)
    b = btfz.compare(data, material, lights=lights, views=views, pairs=50, seed=2)
    for k in ("psnr_rgb", "psnr_log", "mre", "peak", "bytes", "seam_score", "colour_error"):
        assert b[k] == pytest.approx(a[k], rel=1e-6, abs=1e-7), k
    with pytest.raises(TypeError):
        btfz.compare(SYNTH, material, lights=lights, views=views)
