#!/usr/bin/env bash
# The CPU benchmarks of docs/BENCHMARKS.md, on this machine: the orbit (voxcast bench), the run time
# against error sweep, and the side-by-side peer run against VTK's fixed-point CPU ray caster.
# Writes JSON and PNG plots into OUT_DIR (default build/bench). Needs a built tree (scripts/build.sh)
# and the real torso CT from ../shared/data. Takes a while on 2 cores: the converged references
# (float64, step/16) are computed once and cached in OUT_DIR/cache.
# Usage: scripts/bench-cpu.sh [OUT_DIR]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-$root/build/bench}
mkdir -p "$out"
"$root/scripts/unpack-test-data.sh" "$root/../shared/data" "$root/build/testdata"
torso="$root/build/testdata/ct_torso_pancreas_dicom/dicom"
[ -d "$torso" ] || { echo "bench-cpu: the torso CT is missing (../shared/data)" >&2; exit 1; }
bin="$root/build/bin"
echo "== orbit: 512², 24 views, Bones and Internal, shaded and not" >&2
"$bin/voxcast" bench "$torso" --size 512x512 --views 24 --tf bones --tf internal --both-shading \
  --json "$out/orbit_cpu.json"
echo "== sweep: run time against error, 256², 2 views" >&2
"$bin/voxcast" bench "$torso" --size 256x256 --views 1 --tf bones --tf internal --both-shading --sweep \
  --sweep-size 256x256 --sweep-views 2 --cache "$out/cache" --json "$out/sweep_cpu.json"
/usr/bin/python3 "$root/scripts/plot_bench.py" sweep "$out/sweep_cpu.json" "$out/sweep_cpu.png"
echo "== peer: ours against VTK's fixed-point mapper, 512², 8 views (error on 2)" >&2
"$root/scripts/with-xvfb.sh" "$bin/vx_cpu_peer_bench" "$torso" "$out/peer_cpu.json" --size 512 --views 8 \
  --error-views 2 --cache "$out/cache"
/usr/bin/python3 "$root/scripts/plot_bench.py" peer "$out/peer_cpu.json" "$out/peer_cpu.png"
echo "bench-cpu: results in $out" >&2
