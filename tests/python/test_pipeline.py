"""btfz.compress (and read_source): the command line's pipeline from Python. A numpy array
round-trips through compress and decode; the module's file equals the command line's."""
import os
import subprocess

import numpy as np
import pytest

import btfz
from conftest import SOURCE_DIR

pytestmark = pytest.mark.skipif(not btfz.has_pipeline, reason="module built without btfz_pipeline")

SYNTH = "synth:leather,size=20,sampling=rings:4"  # the shipped default ensemble covers rings:4
# Measured (2-core Xeon): 27.09 dB psnr_rgb for this source at the default tau 885,64,64 with
# the default ensemble; btfz compare reports the same definition.
PSNR_MIN = 25.0


def psnr_rgb(source, decoded):
    """btfz compare's psnr_rgb: peak = 99.9th percentile of the source (nearest rank), both clipped."""
    s = np.asarray(source, np.float64).ravel()
    d = np.asarray(decoded, np.float64).ravel()
    peak = np.sort(s)[int(np.ceil(0.999 * s.size)) - 1]
    return float(10 * np.log10(peak ** 2 / np.mean((np.clip(s, 0, peak) - np.clip(d, 0, peak)) ** 2)))


@pytest.fixture(scope="module")
def source():
    return btfz.read_source(SYNTH)


def test_read_source_layout(source):
    data, lights, views = source
    assert data.shape == (37, 37, 20, 20, 3) and data.dtype == np.float32
    assert lights.shape == (37, 2) and views.shape == (37, 2)
    assert np.all(data >= 0) and np.isfinite(data).all()
    with pytest.raises(ValueError, match="exceeds max_bytes"):
        btfz.read_source(SYNTH, max_bytes=1000)


def test_array_round_trip(source, tmp_path):
    data, lights, views = source
    notes = []
    out = tmp_path / "array.btfz"
    r = btfz.compress(data, out, lights=lights, views=views, note=notes.append)
    assert any("default ensemble" in n for n in notes)
    assert r["width"] == 20 and r["bytes"] == os.path.getsize(out)
    m = btfz.open(str(out))
    decoded = m.decode_all()
    assert decoded.shape == data.shape
    p = psnr_rgb(data, decoded)
    assert p > PSNR_MIN, p
    # The array is the same source as the synth: string: the same file, value for value.
    out2 = tmp_path / "synth.btfz"
    btfz.compress(SYNTH, str(out2))
    assert np.array_equal(btfz.open(str(out2)).decode_all(), decoded)


def test_direction_vectors_give_the_same_file(source, tmp_path):
    data, lights, views = source
    vec = lambda t: np.stack([np.sin(t[:, 0]) * np.cos(t[:, 1]), np.sin(t[:, 0]) * np.sin(t[:, 1]), np.cos(t[:, 0])], 1)
    a, b = tmp_path / "a.btfz", tmp_path / "b.btfz"
    btfz.compress(data[:, :, :10, :10], a, lights=lights, views=views, tau=32)
    btfz.compress(data[:, :, :10, :10], b, lights=vec(lights.astype(np.float64)), views=vec(views.astype(np.float64)), tau=32)
    La, Va = btfz.open(str(a)).directions()
    Lb, Vb = btfz.open(str(b)).directions()
    assert np.allclose(La, Lb, atol=1e-6) and np.allclose(Va, Vb, atol=1e-6)
    assert np.allclose(btfz.open(str(a)).decode_all(), btfz.open(str(b)).decode_all(), rtol=1e-3, atol=1e-5)


def test_same_file_as_the_command_line(tool, tmp_path):
    py_out, cli_out = tmp_path / "py.btfz", tmp_path / "cli.btfz"
    args = dict(tau=(64, 16, 16), tile=(1, 1), stream_encoding="plain")
    btfz.compress(SYNTH, py_out, **args)
    subprocess.run([tool, "compress", SYNTH, "--tau", "64,16,16", "--tile", "1x1", "--stream-encoding", "plain",
                    "--quiet", "--out", str(cli_out)], check=True, capture_output=True)
    a, b = btfz.open(str(py_out)), btfz.open(str(cli_out))
    assert a.info["channels"] == b.info["channels"] and a.info["file_bytes"] == b.info["file_bytes"]
    assert np.array_equal(a.decode_all(), b.decode_all())


def test_budget(source, tmp_path):
    data, lights, views = source
    ens = os.path.join(SOURCE_DIR, "data", "ensembles", "rings4_K8_linear.btfz")
    out = tmp_path / "b.btfz"
    r = btfz.compress(SYNTH, out, budget_bytes=150000, ensemble=ens)
    assert r["bytes"] <= 150000 and os.path.getsize(out) == r["bytes"]


def test_progress_callback(tmp_path):
    seen = []
    btfz.compress(SYNTH, tmp_path / "p.btfz", tau=16, progress=seen.append)
    assert seen and seen[-1]["patches_done"] == seen[-1]["patch_count"] == 4


def test_callback_exception_propagates_and_writes_nothing(tmp_path):
    out = tmp_path / "x.btfz"

    def boom(p):
        raise KeyError("stop here")

    with pytest.raises(KeyError, match="stop here"):
        btfz.compress(SYNTH, out, tau=16, progress=boom)
    assert not out.exists()
    assert not [f for f in os.listdir(tmp_path) if f.startswith("x.btfz")]


def test_bad_parameters(source, tmp_path):
    out = str(tmp_path / "x.btfz")
    with pytest.raises(btfz.ParamError, match="tau 70000") as e:
        btfz.compress(SYNTH, out, tau=70000)
    assert e.value.param == "tau" and isinstance(e.value, ValueError)
    with pytest.raises(btfz.ParamError) as e:
        btfz.compress(SYNTH, out, tau=8, budget_latents=4)
    assert "tau" in str(e.value) and "budget_latents" in str(e.value) and "--" not in str(e.value)
    with pytest.raises(TypeError, match="unexpected keyword argument 'taus'"):
        btfz.compress(SYNTH, out, taus=8)
    with pytest.raises(TypeError, match="early_stop must be True or False"):
        btfz.compress(SYNTH, out, early_stop=1)
    with pytest.raises(btfz.ParamError, match="stream_encoding"):
        btfz.compress(SYNTH, out, stream_encoding="zip")
    with pytest.raises(btfz.ParamError, match="patch"):
        btfz.compress(SYNTH, out, patch=(10, 10, 10))
    with pytest.raises(btfz.Error, match="no such file"):
        btfz.compress("/nonexistent/x.btf", out)
    with pytest.raises(btfz.Error, match="folder /nonexistent/dir does not exist") as e:
        btfz.compress(SYNTH, "/nonexistent/dir/x.btfz")
    assert e.value.code_name == "BTFZ_ERROR_IO"
    with pytest.raises(btfz.Error, match="it is a folder"):
        btfz.compress(SYNTH, str(tmp_path))
    with pytest.raises(ValueError, match="names the source"):
        btfz.compress(out, out)
    data, lights, views = source
    with pytest.raises(TypeError, match="lights="):
        btfz.compress(data, out)
    with pytest.raises(ValueError, match="lights"):
        btfz.compress(data, out, lights=lights[:3], views=views)
    with pytest.raises(ValueError, match="shape"):
        btfz.compress(data[0], out, lights=lights, views=views)
    bad = data.copy()
    bad[0, 0, 0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        btfz.compress(bad, out, lights=lights, views=views)
    with pytest.raises(ValueError, match="hemisphere"):
        btfz.compress(data, out, lights=np.full((37, 2), 2.0), views=views)
    assert not os.path.exists(out)


def test_readme_python_block_runs_as_written(tmp_path, monkeypatch):
    with open(os.path.join(SOURCE_DIR, "README.md")) as f:
        readme = f.read()
    at = readme.index("## Python\n")
    b = readme.index("```python\n", at) + len("```python\n")
    block = readme[b:readme.index("```\n", b)]
    monkeypatch.chdir(tmp_path)
    scope = {}
    exec(compile(block, "README.md (Python section)", "exec"), scope)
    assert scope["allv"].shape == (37, 37, 24, 24, 3)
    assert scope["rgb"].shape == (4, 3) and scope["img"].shape == (24, 24, 3)
    assert btfz.open("fabric.btfz").info["channels"][1]["tau"] == 16
    assert scope["ens"]["finished"] and scope["q"]["pairs"] == 200


def test_budget_quantises_values_by_default_and_chroma_ratio(tmp_path):
    # A budget with layered streams stores quantised values (LAYQ, 1.3) and the f16 normalisation
    # table (NRMH, spec 6.12, a 1.4 file) unless told otherwise.
    # An explicit cap: at 400 latents on 4 patches every list is whole, and a derived cap would
    # grow twice (three encodings of K = 8 separable dictionaries) for what this test does not check.
    q = tmp_path / "q.btfz"
    btfz.compress(SYNTH, q, budget_latents=400, budget_tau_max=2000)  # above the embedded default ensemble
    assert open(q, "rb").read()[14] == 4 and b"NRMH" in open(q, "rb").read()
    t = tmp_path / "t.btfz"
    btfz.compress(SYNTH, t, budget_latents=400, budget_tau_max=2000, norm_table="f32")
    assert open(t, "rb").read()[14] == 3 and b"NRMH" not in open(t, "rb").read()
    f = tmp_path / "f.btfz"
    btfz.compress(SYNTH, f, budget_latents=400, budget_tau_max=2000, value_drop_bits=0, norm_table="f32")
    assert open(f, "rb").read()[14] < 3
    with pytest.raises(btfz.ParamError):
        btfz.compress(SYNTH, str(tmp_path / "x.btfz"), tau=8, norm_table="f64")
    r = tmp_path / "r.btfz"
    btfz.compress(SYNTH, r, tau=8, ratio_chroma=True, log=False)
    assert b"CHRM" in open(r, "rb").read()
    with pytest.raises(btfz.ParamError):
        btfz.compress(SYNTH, str(tmp_path / "x.btfz"), budget_latents=400, value_drop_bits=11)
    # The file's zstd level (19 unless told): reported, and checked like every other count.
    z = tmp_path / "z.btfz"
    assert btfz.compress(SYNTH, z, tau=8, zstd_level=3)["zstd_level"] == 3
    with pytest.raises(btfz.ParamError):
        btfz.compress(SYNTH, str(tmp_path / "x.btfz"), tau=8, zstd_level=23)


def test_chroma_offset(tmp_path):
    # Ratio chroma's offset e is the file's log_epsilon (spec 6.11); it needs ratio chroma.
    r = tmp_path / "e.btfz"
    btfz.compress(SYNTH, r, tau=8, ratio_chroma=True, log=False, chroma_offset=0.25)
    assert btfz.info(str(r))["preprocess"]["log_epsilon"] == 0.25
    with pytest.raises(btfz.ParamError, match="ratio_chroma on") as e:
        btfz.compress(SYNTH, str(tmp_path / "x.btfz"), tau=8, log=False, chroma_offset=0.25)
    assert e.value.param == "chroma_offset"
    with pytest.raises(btfz.ParamError, match="chroma_offset -1 must be a finite number > 0"):
        btfz.compress(SYNTH, str(tmp_path / "x.btfz"), tau=8, ratio_chroma=True, log=False, chroma_offset=-1)
    assert not (tmp_path / "x.btfz").exists()


def test_border_refit(tmp_path):
    # Issue 14's border-aware values through the module: recorded in the settings; refused without
    # a budget, naming the parameter (not the command line's flag).
    out = tmp_path / "b.btfz"
    r = btfz.compress(SYNTH, out, budget_latents=400, budget_tau_max=2000, border_refit=2)
    assert r["bytes"] <= r["budget_bytes"]
    assert btfz.open(str(out)).info["settings"]["border_refit"] == 2
    with pytest.raises(btfz.ParamError) as e:
        btfz.compress(SYNTH, str(tmp_path / "x.btfz"), tau=8, border_refit=2)
    assert e.value.param == "border_refit" and "budget_latents" in str(e.value) and "--" not in str(e.value)
    with pytest.raises(btfz.ParamError, match="border_refit -1 must be a finite number >= 0"):
        btfz.compress(SYNTH, str(tmp_path / "x.btfz"), budget_latents=400, border_refit=-1)


def test_border_refit_auto(tmp_path):
    # border_refit="auto": the report lists every weight tried with its seam score, the kept one is
    # recorded in the report and the settings; a target the plain file meets refits nothing.
    out = tmp_path / "a.btfz"
    r = btfz.compress("synth:brushed_metal,size=40,sampling=rings:2,seed=7", out, budget_latents=8,
                      log=False, border_refit="auto", seam_target=0.02, seam_pairs=30)
    trials = r["refit_trials"]
    assert trials[0]["border_refit"] == 0 and trials[0]["seam_score"] > 0.02
    assert [t["border_refit"] for t in trials[1:4]] == [1, 2, 4]
    assert r["border_refit"] in [t["border_refit"] for t in trials[1:]]
    settings = btfz.open(str(out)).info["settings"]
    assert settings["border_refit"] == r["border_refit"]
    assert settings["border_refit_auto"] == {"seam_target": 0.02, "seam_pairs": 30}
    r = btfz.compress("synth:brushed_metal,size=40,sampling=rings:2,seed=7", out, budget_latents=8,
                      log=False, border_refit="auto", seam_target=10, seam_pairs=30)
    assert len(r["refit_trials"]) == 1 and r["border_refit"] == 0
    with pytest.raises(btfz.ParamError, match="border_refit 'often': expected a number or 'auto'"):
        btfz.compress(SYNTH, str(tmp_path / "x.btfz"), budget_latents=400, border_refit="often")
    with pytest.raises(btfz.ParamError) as e:
        btfz.compress(SYNTH, str(tmp_path / "x.btfz"), budget_latents=400, seam_pairs=5)
    assert e.value.param == "seam_pairs" and "border_refit auto" in str(e.value)
    assert not (tmp_path / "x.btfz").exists()
