"""btfz.train: the command line's training pipeline from Python."""
import os
import shutil
import sys
import signal
import subprocess
import threading

import numpy as np
import pytest

import btfz

pytestmark = pytest.mark.skipif(not btfz.has_pipeline, reason="module built without btfz_pipeline")

INPUTS = ["synth:fabric,size=16,sampling=small", "synth:stone,size=16,sampling=small"]
SMALL = dict(dicts=2, tau=16, max_points=8, max_iterations=2, max_rounds=2)


def dict_checksums(path):
    return [c["checksum"] for c in btfz.info(path)["chunks"] if c["type"] == "DICT"]


def test_train_then_compress(tmp_path):
    seen = []
    ens = tmp_path / "ens.btfz"
    r = btfz.train(INPUTS, ens, progress=seen.append, **SMALL)
    assert r["finished"] and r["points"] == 8 and [c["name"] for c in r["channels"]] == ["Y", "U", "V"]
    assert seen and {p["channel"] for p in seen} == {"Y", "U", "V"}
    info = btfz.info(str(ens))
    assert info["kind"] == "ensemble" and info["K"] == 2
    assert not os.path.exists(str(ens) + ".ckpt")  # removed after success
    out = tmp_path / "m.btfz"
    btfz.compress("synth:leather,size=16,sampling=small", out, ensemble=ens, tau=16)
    m = btfz.open(str(out))
    assert m.info["K"] == 2 and m.channels[0]["tau"] == 16


def test_same_dictionaries_as_the_command_line(tool, tmp_path):
    a, b = tmp_path / "py.btfz", tmp_path / "cli.btfz"
    btfz.train(INPUTS, a, **SMALL)
    cmd = [tool, "train", "--dicts", "2", "--tau", "16", "--max-points", "8", "--max-iterations", "2",
           "--max-rounds", "2", "--quiet", "--out", str(b)]
    for i in INPUTS:
        cmd += ["--input", i]
    subprocess.run(cmd, check=True, capture_output=True)
    assert dict_checksums(str(a)) == dict_checksums(str(b)) and len(dict_checksums(str(a))) == 3


def test_ctrl_c_stops_after_the_iteration_and_resumes(tmp_path):
    ens = tmp_path / "ens.btfz"
    long = dict(SMALL, max_points=16, max_iterations=4, max_rounds=3, dict_tol=0, binary_tol=0)

    def interrupt(p):
        if p["channel"] == "Y" and p["iteration"] == 2:
            os.kill(os.getpid(), signal.SIGINT)  # as Ctrl-C: lands in this callback as KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt, match="checkpoint") as e:
        btfz.train(INPUTS, ens, progress=interrupt, **long)
    ckpt = str(ens) + ".ckpt"
    assert ckpt in str(e.value) and os.path.exists(ckpt) and not ens.exists()
    r = btfz.train(INPUTS, ens, resume=ckpt, **long)
    assert r["finished"] and ens.exists()
    # The resumed run gives the dictionaries of an uninterrupted one.
    whole = tmp_path / "whole.btfz"
    btfz.train(INPUTS, whole, **long)
    assert dict_checksums(str(ens)) == dict_checksums(str(whole))


def test_bad_parameters(tmp_path):
    out = tmp_path / "e.btfz"
    with pytest.raises(TypeError, match="tau="):
        btfz.train(INPUTS, out, dicts=2)
    with pytest.raises(btfz.ParamError) as e:
        btfz.train(INPUTS, out, dicts=0, tau=16)
    assert e.value.param == "dicts"
    with pytest.raises(btfz.ParamError, match="error_scale"):
        btfz.train(INPUTS, out, tau=16, error_scale="huge")
    with pytest.raises(TypeError, match="unexpected keyword argument 'iterations'"):
        btfz.train(INPUTS, out, tau=16, iterations=3)
    with pytest.raises(btfz.Error, match="no such file"):
        btfz.train(["/nonexistent/a.btf"], out, tau=16)
    assert not out.exists()


def test_arrays_train_as_their_synthetic_sources(tmp_path):
    # The same materials as numpy arrays (read_source: the decode_all layout) train to the same
    # dictionaries as their synth: strings.
    arrays = [btfz.read_source(i) for i in INPUTS]
    lights, views = arrays[0][1], arrays[0][2]
    a, b = tmp_path / "strings.btfz", tmp_path / "arrays.btfz"
    btfz.train(INPUTS, a, **SMALL)
    r = btfz.train([x[0] for x in arrays], b, lights=lights, views=views, **SMALL)
    assert r["finished"] and r["points"] == 8
    assert dict_checksums(str(a)) == dict_checksums(str(b))
    with pytest.raises(TypeError):
        btfz.train(INPUTS, tmp_path / "c.btfz", lights=lights, views=views, **SMALL)


@pytest.mark.skipif(not getattr(btfz, "has_mpi", False) or shutil.which("mpirun") is None,
                    reason="module built without MPI, or no mpirun")
def test_train_under_mpirun_gives_the_single_process_dictionaries(tmp_path):
    # btfz.train under `mpirun -np 2 python3 ...` splits the points over the ranks (rank 0 notes it)
    # and writes the same dictionaries as one process (the fixed block order, README "Many machines").
    one = tmp_path / "one.btfz"
    btfz.train(INPUTS, one, **SMALL)
    two = tmp_path / "two.btfz"
    script = tmp_path / "train.py"
    script.write_text(
        "import sys, btfz\n"
        f"btfz.train({INPUTS!r}, {str(two)!r}, note=lambda s: print(s, flush=True), **{SMALL!r})\n")
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", BTFZ_THREADS="1",
               PYTHONPATH=os.path.dirname(os.path.abspath(btfz.__file__)) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run(["mpirun", "--oversubscribe", "-np", "2", sys.executable, str(script)], env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "MPI: 2 ranks" in r.stdout
    assert dict_checksums(str(two)) == dict_checksums(str(one))


def test_joint_rank_per_channel(tmp_path):
    """joint_rank= takes an int for every channel or a list, one per channel (0: separable; spec 6.9)."""
    ens = tmp_path / "mixed.btfz"
    btfz.train(INPUTS, ens, joint_rank=[4, 0, 0], **SMALL)
    info = btfz.info(str(ens))
    assert info["dictionary_kind"] == "mixed" and info["joint_rank"] == 4
    assert [(c["name"], c["dictionary_kind"], c["joint_rank"]) for c in info["channels"]] == [
        ("Y", "joint", 4), ("U", "separable", 0), ("V", "separable", 0)]
    assert [c["type"] for c in info["chunks"] if c["type"] in ("DICT", "DICJ")] == ["DICJ", "DICT", "DICT"]
    out = tmp_path / "m.btfz"
    btfz.compress("synth:leather,size=16,sampling=small", out, ensemble=ens, tau=16)
    m = btfz.open(str(out))
    assert m.joint_rank == [4, 0, 0] and m.dictionary_kind == "mixed"
    same = tmp_path / "same.btfz"
    btfz.train(INPUTS, same, joint_rank=4, **SMALL)
    assert btfz.info(str(same))["dictionary_kind"] == "joint"
    with pytest.raises(btfz.ParamError, match="joint_rank"):
        btfz.train(INPUTS, tmp_path / "x.btfz", joint_rank=[4, 0], **SMALL)
