#!/usr/bin/env bash
# The test suite on a fresh Debian 12 machine: install, build, run every test through CTest.
# Tests that need ../shared/data skip with a message where it is absent; GPU tests skip without a GPU.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/setup.sh"
"$root/scripts/build.sh"
ctest --preset release "$@"
