#!/usr/bin/env bash
# Fuzzes the .btfz reader for a bounded time: scripts/fuzz.sh [SECONDS=60] [JOBS=1]
# Builds build-fuzz/ with clang (libFuzzer + ASan + UBSan), seeds the corpus with the conformance
# files, and exits non-zero when the fuzzer finds a crash (reproducer in build-fuzz/crash-*).
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_TO_RUN="${1:-60}"
JOBS="${2:-1}"
command -v clang++ >/dev/null || { echo "fuzz.sh: clang++ not found" >&2; exit 2; }
cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_C_COMPILER=clang \
      -DCMAKE_CXX_COMPILER=clang++ -DBTFZ_VULKAN=OFF -DBTFZ_TESTS=OFF -DBTFZ_FUZZ=ON >/dev/null
cmake --build build-fuzz --target btfz_fuzz_reader -j"${JOBS}"
mkdir -p build-fuzz/corpus
cp -n spec/conformance/files/*.btfz build-fuzz/corpus/ 2>/dev/null || true
cd build-fuzz
# -rss_limit_mb bounds memory per input: the reader must never allocate what the file merely claims.
PARALLEL=()
if [ "${JOBS}" -gt 1 ]; then PARALLEL=(-fork="${JOBS}"); fi
# The fuzz build ignores checksums (BTFZ_FUZZING_IGNORE_CHECKSUMS) so mutations get past them.
./format/btfz_fuzz_reader corpus -max_total_time="${SECONDS_TO_RUN}" -rss_limit_mb=1024 -timeout=10 \
    -max_len=65536 -print_final_stats=1 "${PARALLEL[@]}"
