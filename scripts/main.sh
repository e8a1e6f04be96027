#!/usr/bin/env bash
# The main job on a fresh Debian 12 machine: install, build, and show the volume Voxcast would serve.
# With ../shared/data present it reads the real torso CT; otherwise it generates the CT phantom.
# Usage: scripts/main.sh [VOLUME_PATH]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/setup.sh"
"$root/scripts/build.sh"
bin="$root/build/bin/voxcast"
target=${1:-}
if [ -z "$target" ]; then
  shared="$root/../shared/data"
  if [ -d "$shared/ct_torso_pancreas_dicom" ]; then
    "$root/scripts/unpack-test-data.sh" "$shared" "$root/build/testdata"
    target="$root/build/testdata/ct_torso_pancreas_dicom/dicom"
  else
    target="$root/build/phantom.nrrd"
    [ -f "$target" ] || "$bin" phantom --out "$target"
  fi
fi
"$bin" info "$target"
