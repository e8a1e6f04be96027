#!/usr/bin/env bash
# The main job on a fresh Debian 12 machine: install, build, show the volume Voxcast would serve, and
# open it in the viewer. With ../shared/data present it uses the real torso CT; otherwise it generates
# the CT phantom. With a display ($DISPLAY set) it starts voxcast-viewer in local mode on that data;
# without one (CI, a server shell) it renders a PNG instead and says where it is.
# Usage: scripts/main.sh [VOLUME_PATH]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/setup.sh"
"$root/scripts/build.sh"
bin="$root/build/bin/voxcast"
viewer="$root/build/bin/voxcast-viewer"
target=${1:-}
if [ -z "$target" ]; then
  shared="$root/../shared/data"
  if [ -d "$shared/ct_torso_pancreas_dicom" ]; then
    "$root/scripts/unpack-test-data.sh" "$shared" "$root/build/testdata"
    target="$root/build/testdata/ct_torso_pancreas_dicom/dicom"
  else
    # The phantom in a folder of its own: the viewer's local server serves a whole folder.
    target="$root/build/phantom/phantom.nrrd"
    mkdir -p "$(dirname "$target")"
    [ -f "$target" ] || "$bin" phantom --out "$target"
  fi
fi
"$bin" info "$target"
# The viewer serves a folder: the series folder itself, or the folder that holds the file.
if [ -d "$target" ]; then data_dir=$target; else data_dir=$(dirname "$target"); fi
if [ -n "${DISPLAY:-}" ] && [ -x "$viewer" ]; then
  echo "main: starting voxcast-viewer --local $data_dir (close the window to stop)" >&2
  exec "$viewer" --local "$data_dir" --open "*"
fi
png="$root/build/main.png"
"$bin" render "$target" --out "$png" --size 384x384 --view 30,20
echo "main: no display (\$DISPLAY is not set): rendered $png instead of opening the viewer" >&2
