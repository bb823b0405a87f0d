#!/usr/bin/env bash
# Runs the whole test suite (unit, GPU-vs-reference on lavapipe or a GPU, conformance) under ctest.
# Tests that need ../shared skip cleanly without it. Builds first if needed.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -f build/build.ninja ]; then scripts/setup.sh --no-demo; fi
cmake --build build -j"$(nproc)"
export BTFZ_VALIDATION=1
ctest --test-dir build --output-on-failure -j"$(nproc)" --timeout 600
