#!/usr/bin/env bash
# Configures and builds Voxcast into build/ (CMake preset "release"): Ninja, Release, CUDA where
# nvcc is found, warnings as errors. Extra arguments go to cmake's configure step.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
# nvcc lives outside PATH on a stock CUDA install.
if ! command -v nvcc >/dev/null && [ -x /usr/local/cuda/bin/nvcc ]; then export PATH=/usr/local/cuda/bin:$PATH; fi
cmake --preset release "$@" >/dev/null
cmake --build --preset release
