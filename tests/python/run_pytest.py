"""ctest driver: runs pytest on tests/python (or, with --script FILE ARGS, a script such as an
example); exits 77 (ctest: skipped) when pytest or numpy
cannot be imported by this interpreter, or when the btfz module was not built."""
import os
import sys


def main():
    missing = []
    for name in ("pytest", "numpy"):
        try:
            __import__(name)
        except ImportError:
            missing.append(name)
    if missing:
        print("skipped: %s cannot import %s (Debian: python3-pytest python3-numpy)"
              % (sys.executable, ", ".join(missing)))
        return 77
    if len(sys.argv) > 2 and sys.argv[1] == "--script":
        # Runs a script (an example) with this interpreter under the same skip rule.
        import runpy
        sys.argv = sys.argv[2:]
        try:
            runpy.run_path(sys.argv[0], run_name="__main__")
        except SystemExit as e:
            return e.code or 0
        return 0
    import pytest

    folder = sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.abspath(__file__))
    args = [folder, "-q", "-p", "no:cacheprovider"]
    tmp = os.environ.get("BTFZ_PYTEST_TMP")
    if tmp:
        args += ["--basetemp", tmp]
    return pytest.main(args + sys.argv[2:])


if __name__ == "__main__":
    sys.exit(main())
