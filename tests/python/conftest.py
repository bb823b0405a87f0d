"""Shared fixtures of the btfz module tests. Environment (set by ctest, python/CMakeLists.txt):
PYTHONPATH holds build/python; BTFZ_SOURCE_DIR the repository; BTFZ_TOOL the btfz program and
BTFZ_C_LIBRARY libbtfz_format.so (the C API) when they were built."""
import ctypes
import os
import subprocess

import numpy as np
import pytest

import btfz

SOURCE_DIR = os.environ.get("BTFZ_SOURCE_DIR") or os.path.abspath(
    os.path.join(os.path.dirname(__file__), "..", ".."))
CONFORMANCE = os.path.join(SOURCE_DIR, "spec", "conformance")
FILES = os.path.join(CONFORMANCE, "files")


def conformance_file(name):
    return os.path.join(FILES, name + ".btfz")


def valid_materials():
    """The valid material cases with decoded vectors (valid_ensemble is an ensemble file)."""
    return sorted(f[:-4] for f in os.listdir(os.path.join(CONFORMANCE, "decoded"))
                  if f.endswith(".txt") and os.path.exists(conformance_file(f[:-4])))


def error_cases():
    return sorted(f[:-5] for f in os.listdir(FILES) if f.startswith("error_") and f.endswith(".btfz"))


class BtfzQuery(ctypes.Structure):
    _fields_ = [("x", ctypes.c_uint32), ("y", ctypes.c_uint32), ("light", ctypes.c_uint32), ("view", ctypes.c_uint32)]


class CApi:
    """The C API of btfz.h through ctypes: the reference the module's values must equal."""

    def __init__(self, path):
        lib = ctypes.CDLL(path)
        lib.btfz_open_file.argtypes = [ctypes.c_char_p, ctypes.c_void_p, ctypes.POINTER(ctypes.c_void_p)]
        lib.btfz_close.argtypes = [ctypes.c_void_p]
        lib.btfz_eval_sampled.argtypes = [ctypes.c_void_p] + [ctypes.c_uint32] * 4 + [ctypes.POINTER(ctypes.c_float)]
        lib.btfz_eval_direction.argtypes = ([ctypes.c_void_p] + [ctypes.c_uint32] * 2 + [ctypes.c_float] * 4 +
                                            [ctypes.POINTER(ctypes.c_float)])
        lib.btfz_get_direction.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_uint32,
                                           ctypes.POINTER(ctypes.c_float), ctypes.POINTER(ctypes.c_float)]
        lib.btfz_eval_channel.argtypes = [ctypes.c_void_p] + [ctypes.c_uint32] * 5 + [ctypes.POINTER(ctypes.c_float)]
        lib.btfz_error_message.restype = ctypes.c_char_p
        self.lib = lib

    def open(self, path):
        h = ctypes.c_void_p()
        rc = self.lib.btfz_open_file(path.encode(), None, ctypes.byref(h))
        return rc, h

    def sampled(self, h, x, y, l, v):
        out = (ctypes.c_float * 3)()
        rc = self.lib.btfz_eval_sampled(h, x, y, l, v, out)
        assert rc == 0, self.lib.btfz_error_message()
        return np.array(out[:], dtype=np.float32)

    def direction(self, h, x, y, lt, lp, vt, vp):
        out = (ctypes.c_float * 3)()
        rc = self.lib.btfz_eval_direction(h, x, y, lt, lp, vt, vp, out)
        assert rc == 0, self.lib.btfz_error_message()
        return np.array(out[:], dtype=np.float32)

    def channel(self, h, c, x, y, l, v):
        out = ctypes.c_float()
        rc = self.lib.btfz_eval_channel(h, c, x, y, l, v, ctypes.byref(out))
        assert rc == 0, self.lib.btfz_error_message()
        return np.float32(out.value)

    def get_direction(self, h, table, i):
        t, p = ctypes.c_float(), ctypes.c_float()
        assert self.lib.btfz_get_direction(h, table, i, ctypes.byref(t), ctypes.byref(p)) == 0
        return t.value, p.value


@pytest.fixture(scope="session")
def capi():
    path = os.environ.get("BTFZ_C_LIBRARY")
    if not path or not os.path.exists(path):
        pytest.skip("BTFZ_C_LIBRARY (libbtfz_format.so, BTFZ_SHARED) not given")
    return CApi(path)


@pytest.fixture(scope="session")
def tool():
    path = os.environ.get("BTFZ_TOOL")
    if not path or not os.path.exists(path):
        pytest.skip("BTFZ_TOOL (the btfz program) not given")
    return path


@pytest.fixture(scope="session")
def tool_material(tool, tmp_path_factory):
    """A small material written by the command line: synth:leather 16 x 16, sampling=small."""
    out = str(tmp_path_factory.mktemp("tool") / "leather16.btfz")
    subprocess.run([tool, "compress", "synth:leather,size=16,sampling=small", "--quiet", "--out", out],
                   check=True, capture_output=True)
    return out


def psnr(reference, decoded):
    """10 log10(peak^2 / MSE) with the reference's largest value as the peak."""
    reference = np.asarray(reference, dtype=np.float64)
    mse = np.mean((np.asarray(decoded, dtype=np.float64) - reference) ** 2)
    return float(10 * np.log10(reference.max() ** 2 / mse))
