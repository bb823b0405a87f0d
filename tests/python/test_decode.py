"""btfz.open and the decode side: values equal the C API's and the conformance vectors, info
equals `btfz info --json`, corrupt files raise btfz.Error with their issue id."""
import json
import math
import os
import re
import subprocess

import numpy as np
import pytest

import btfz
from conftest import CONFORMANCE, conformance_file, error_cases, valid_materials


def read_vectors(name):
    tol, sampled, direction, channel = None, [], [], []
    with open(os.path.join(CONFORMANCE, "decoded", name + ".txt")) as f:
        for line in f:
            w = line.split()
            if not w or w[0].startswith("#"):
                continue
            if w[0] == "tolerance":
                tol = (float(w[1]), float(w[2]))
            elif w[0] == "sampled":
                sampled.append(([int(t) for t in w[1:5]], [float(t) for t in w[5:8]]))
            elif w[0] == "direction":
                direction.append(([int(t) for t in w[1:3]], [float(t) for t in w[3:7]], [float(t) for t in w[7:10]]))
            elif w[0] == "channel":
                channel.append(([int(t) for t in w[1:6]], float(w[6])))
    return tol, sampled, direction, channel


@pytest.mark.parametrize("name", valid_materials())
def test_conformance_vectors(name):
    tol, sampled, direction, channel = read_vectors(name)
    assert tol and sampled and direction and channel
    m = btfz.open(conformance_file(name))
    idx = np.array([q for q, _ in sampled])
    want = np.array([r for _, r in sampled])
    got = m.eval(idx[:, 0], idx[:, 1], idx[:, 2], idx[:, 3])
    assert got.shape == want.shape and got.dtype == np.float32
    assert np.all(np.abs(got - want) <= tol[0] * np.abs(want) + tol[1])
    xy = np.array([q for q, _, _ in direction])
    ang = np.array([a for _, a, _ in direction], dtype=np.float32)
    want = np.array([r for _, _, r in direction])
    got = m.eval_angles(xy[:, 0], xy[:, 1], ang[:, 0], ang[:, 1], ang[:, 2], ang[:, 3])
    assert np.all(np.abs(got - want) <= tol[0] * np.abs(want) + tol[1])
    for (c, x, y, l, v), want in channel:
        got = float(m.eval_channel(c, x, y, l, v))
        assert abs(got - want) <= tol[0] * abs(want) + tol[1]


def query_grid(m, n=200, seed=7):
    rng = np.random.default_rng(seed)
    return (rng.integers(0, m.width, n), rng.integers(0, m.height, n),
            rng.integers(0, m.light_count, n), rng.integers(0, m.view_count, n))


@pytest.mark.parametrize("name", valid_materials() + ["tool"])
def test_values_equal_c_api(name, capi, request):
    path = request.getfixturevalue("tool_material") if name == "tool" else conformance_file(name)
    m = btfz.open(path)
    rc, h = capi.open(path)
    assert rc == 0
    try:
        x, y, l, v = query_grid(m)
        got = m.eval(x, y, l, v)
        want = np.array([capi.sampled(h, *map(int, q)) for q in zip(x, y, l, v)])
        assert np.array_equal(got, want)  # bit for bit: the same evaluator, the same floats
        for c in range(len(m.channels)):
            got = m.eval_channel(c, x, y, l, v)
            assert got.shape == x.shape
            assert np.array_equal(got, [capi.channel(h, c, *map(int, q)) for q in zip(x, y, l, v)])
        # Directions: the stored angles, and vectors as the module converts them.
        Ls, Vs = m.directions(spherical=True)
        for i in range(m.light_count):
            assert capi.get_direction(h, 0, i) == (Ls[i, 0], Ls[i, 1])
        for i in range(m.view_count):
            assert capi.get_direction(h, 1, i) == (Vs[i, 0], Vs[i, 1])
        rng = np.random.default_rng(3)
        wi = rng.normal(size=(len(x), 3))
        wo = rng.normal(size=(len(x), 3))
        wi[:, 2], wo[:, 2] = np.abs(wi[:, 2]), np.abs(wo[:, 2])
        got = m.eval_dirs(x, y, wi, wo)
        ang = lambda w: (np.float32(math.atan2(math.hypot(w[0], w[1]), w[2])), np.float32(math.atan2(w[1], w[0])))
        want = np.array([capi.direction(h, int(x[i]), int(y[i]), *ang(wi[i]), *ang(wo[i])) for i in range(len(x))])
        assert np.array_equal(got, want)
        got = m.eval_angles(x, y, *(np.array([ang(w)[k] for w in ww]) for ww in (wi, wo) for k in (0, 1)))
        assert np.array_equal(got, want)
        # Images and decode_all are the same evaluations, laid out H x W x 3 and V x L x H x W x 3.
        img = m.image(m.light_count - 1, 0)
        assert img.shape == (m.height, m.width, 3) and img.dtype == np.float32
        for (yy, xx) in [(0, 0), (m.height - 1, m.width - 1), (m.height // 2, m.width // 3)]:
            assert np.array_equal(img[yy, xx], capi.sampled(h, xx, yy, m.light_count - 1, 0))
        allv = m.decode_all()
        assert allv.shape == (m.view_count, m.light_count, m.height, m.width, 3)
        assert np.array_equal(allv[0, m.light_count - 1], img)
        assert np.array_equal(allv[v, l, y, x], m.eval(x, y, l, v))
    finally:
        capi.lib.btfz_close(h)


def test_directions_at_table_entries_equal_sampled():
    m = btfz.open(conformance_file("valid_tiled_zstd"))
    L, V = m.directions()
    assert L.shape == (m.light_count, 3) and V.shape == (m.view_count, 3)
    assert np.allclose(np.linalg.norm(L, axis=1), 1, atol=1e-6)
    Ls, _ = m.directions(spherical=True)
    assert np.allclose(L[:, 2], np.cos(Ls[:, 0]), atol=1e-6)
    # At a table entry the nearest-two weights are (1, 0): Eq. 1 gives the sampled value.
    for l in range(m.light_count):
        for v in range(m.view_count):
            got = m.eval_dirs(np.arange(m.width), 5, L[l], V[v])
            want = m.eval(np.arange(m.width), 5, l, v)
            assert np.allclose(got, want, rtol=1e-5, atol=1e-6)


def test_broadcasting_and_scalars():
    m = btfz.open(conformance_file("valid_rgb_unnormalised"))
    assert m.eval(0, 0, 0, 0).shape == (3,)
    g = m.eval(np.arange(m.width)[None, :], np.arange(m.height)[:, None], 0, 0)
    assert g.shape == (m.height, m.width, 3)
    assert np.array_equal(g, m.image(0, 0))
    L, V = m.directions()
    assert m.eval_dirs(0, 0, L, V[0]).shape == (m.light_count, 3)


def test_info_equals_tool_json(tool, tool_material):
    m = btfz.open(tool_material)
    out = subprocess.run([tool, "info", tool_material, "--json"], check=True, capture_output=True, text=True).stdout
    assert m.info == json.loads(out) == btfz.info(tool_material)
    assert m.info["width"] == m.width == 16 and m.info["kind"] == "material"
    assert [c["name"] for c in m.channels] == [c["name"] for c in m.info["channels"]] == ["Y", "U", "V"]


@pytest.mark.parametrize("name", [n for n in valid_materials() if n != "valid_tiny"] + ["valid_ensemble"])
def test_info_equals_golden(name):
    golden = os.path.join(CONFORMANCE, "golden", name + ".info.json")
    if not os.path.exists(golden):
        pytest.skip("no golden")
    with open(golden) as f:
        want = json.load(f)
    assert btfz.info(conformance_file(name)) == want
    if name != "valid_ensemble":
        assert btfz.open(conformance_file(name)).info == want


@pytest.mark.parametrize("name", error_cases())
def test_corrupt_file_raises_error_with_issue_id(name):
    expected = int(re.match(r"error_(\d+)_", name).group(1))
    path = conformance_file(name)
    with pytest.raises(btfz.Error) as exc:
        btfz.open(path)
    e = exc.value
    assert isinstance(e, RuntimeError)
    assert e.code < 0 and e.code_name.startswith("BTFZ_ERROR_")
    assert isinstance(e.issue, int), str(e)
    assert "issue %d" % e.issue in str(e) and path in str(e)
    # Every case reports its own id, as `btfz validate` does.
    assert e.issue == expected, str(e)
    assert expected in [m["id"] for m in btfz.validate(path)]


def test_missing_file():
    with pytest.raises(btfz.Error) as exc:
        btfz.open("/nonexistent/dir/x.btfz")
    e = exc.value
    assert e.issue is None and e.code_name == "BTFZ_ERROR_IO" and e.code == -8
    assert "/nonexistent/dir/x.btfz" in str(e)


def test_ensemble_file_is_not_a_material():
    with pytest.raises(btfz.Error) as exc:
        btfz.open(conformance_file("valid_ensemble"))
    assert "ensemble" in str(exc.value)


def test_decode_all_refusal():
    m = btfz.open(conformance_file("valid_tiled_zstd"))
    size = m.view_count * m.light_count * m.height * m.width * 3 * 4
    assert size == 62208
    with pytest.raises(ValueError) as exc:
        m.decode_all(max_bytes=size - 1)
    assert "62208 bytes" in str(exc.value) and str(size - 1) in str(exc.value)
    assert m.decode_all(max_bytes=size).nbytes == size


def test_decode_all_default_limit_is_one_gib():
    m = btfz.open(conformance_file("valid_tiled_zstd"))
    assert "max_bytes: int = 1073741824" in type(m).decode_all.__doc__


def test_bad_arguments():
    m = btfz.open(conformance_file("valid_tiled_zstd"))
    with pytest.raises(TypeError):
        m.eval(0.5, 0, 0, 0)
    with pytest.raises(IndexError, match="x = 24 out of range"):
        m.eval(24, 0, 0, 0)
    with pytest.raises(IndexError, match="l = -1"):
        m.eval(0, 0, -1, 0)
    with pytest.raises(IndexError, match="v = 3"):
        m.image(0, 3)
    with pytest.raises(ValueError, match="not a finite non-zero vector"):
        m.eval_dirs(0, 0, [0, 0, 0], [0, 0, 1])
    with pytest.raises(ValueError, match="shape"):
        m.eval_dirs(0, 0, [0, 1], [0, 0, 1])
    with pytest.raises(ValueError, match="not finite"):
        m.eval_angles(0, 0, float("nan"), 0, 0, 0)
    with pytest.raises(ValueError):
        np.broadcast_shapes((2,), (3,))
        m.eval([0, 1], [0, 1, 2], 0, 0)
    m.close()
    with pytest.raises(ValueError, match="closed"):
        m.eval(0, 0, 0, 0)


def test_context_manager_and_repr():
    with btfz.open(conformance_file("valid_tiled_zstd")) as m:
        assert "24 x 24 texels" in repr(m)
    assert "closed" in repr(m)


def test_paths_may_be_pathlike():
    import pathlib
    p = pathlib.Path(conformance_file("valid_tiled_zstd"))
    assert btfz.open(p).width == 24 and btfz.info(p)["width"] == 24 and btfz.validate(p) == []
    with pytest.raises(TypeError, match="expected a path"):
        btfz.open(3)


def test_threads_share_a_material():
    """The C API's evaluation is const and thread-safe; the module releases the GIL around it."""
    from concurrent.futures import ThreadPoolExecutor
    m = btfz.open(conformance_file("valid_layered_zstd"))
    want = [m.image(l, v) for v in range(m.view_count) for l in range(m.light_count)]
    with ThreadPoolExecutor(4) as pool:
        got = list(pool.map(lambda j: m.image(j % m.light_count, j // m.light_count, threads=1), range(len(want))))
    assert all(np.array_equal(a, b) for a, b in zip(got, want))


def test_streaming_tiles():
    path = conformance_file("valid_tiled_zstd")
    whole = btfz.open(path)
    s = btfz.open(path, streaming=True)
    assert s.streaming and not whole.streaming and s.tile_count == 4 and s.tile_of(23, 23) == 3
    assert s.residency(0) is None and s.resident_bytes == 0 and whole.residency(0) == "all"
    with pytest.raises(btfz.Error, match="not loaded") as e:
        s.eval(0, 0, 0, 0)
    assert e.value.code_name == "BTFZ_ERROR_NOT_RESIDENT"
    for t in range(s.tile_count):
        s.load_tile(t)
    assert np.array_equal(s.decode_all(), whole.decode_all())
    assert s.resident_bytes == 36 * 3 + 288 * 5  # spec 6.7: 3 bytes per patch, 5 per coefficient
    # A prefix of each patch's coefficients: a coarser image, the error falling as the prefix grows.
    ref = whole.image(1, 1)
    errors = []
    for n in (1, 2, 4, 8):
        s.load_tile(0, max_coefficients=n)
        assert s.residency(0) == n
        errors.append(np.abs(s.image(1, 1)[:12, :12] - ref[:12, :12]).mean())
    assert errors[0] > errors[1] > errors[2] >= errors[3] == 0
    s.drop_tile(0)
    assert s.residency(0) is None
    with pytest.raises(ValueError, match="streaming handle"):
        whole.load_tile(0)
    with pytest.raises(IndexError):
        s.load_tile(4)


@pytest.mark.parametrize("name", [n for n in error_cases() if n.startswith(("error_4", "error_8")) and n != "error_8001_no_vals"])
def test_streaming_tile_defects_raise_with_issue_id(name):
    expected = int(re.match(r"error_(\d+)_", name).group(1))
    m = btfz.open(conformance_file(name), streaming=True)
    issues = []
    for t in range(m.tile_count):
        try:
            m.load_tile(t)
        except btfz.Error as e:
            issues.append(e.issue)
    assert issues == [expected]


@pytest.mark.parametrize("name", valid_materials())
def test_dictionary_kind(name):
    """joint_rank / dictionary_kind: the C API's btfz_get_joint_rank (spec 6.9)."""
    m = btfz.open(conformance_file(name))
    ranks = m.joint_rank  # one per channel
    assert len(ranks) == len(m.channels)
    if name == "valid_joint_mixed":  # Y joint, U and V separable
        assert m.dictionary_kind == "mixed"
        assert 1 <= ranks[0] <= m.light_count * m.view_count and ranks[1:] == [0, 0]
    elif name.startswith("valid_joint"):
        assert m.dictionary_kind == "joint"
        assert all(1 <= r <= m.light_count * m.view_count for r in ranks)
    else:
        assert m.dictionary_kind == "separable"
        assert ranks == [0] * len(ranks)
