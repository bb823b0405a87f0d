#!/usr/bin/env bash
# Installs the Debian 12 packages btfz needs, configures and builds it into build/, then runs the
# main job (scripts/demo.sh) on a built-in synthetic material. --no-demo skips the main job.
# Uses Debian's main suite only (see README: why not bookworm-backports).
set -euo pipefail
cd "$(dirname "$0")/.."
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
PKGS=(build-essential cmake ninja-build pkg-config
      mesa-vulkan-drivers libvulkan-dev vulkan-tools vulkan-validationlayers glslang-tools
      libglm-dev libopenexr-dev libzstd-dev catch2 python3-jsonschema
      libopenblas-dev libeigen3-dev libpng-dev
      python3-pybind11 python3-dev python3-numpy python3-pytest
      libopenmpi-dev openmpi-bin)
missing=()
for p in "${PKGS[@]}"; do dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p"); done
if [ ${#missing[@]} -gt 0 ]; then
  $SUDO apt-get update
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y --no-install-recommends "${missing[@]}"
fi
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build -j"$(nproc)"
if [ "${1:-}" != "--no-demo" ]; then scripts/demo.sh; fi
