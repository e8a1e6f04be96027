#!/usr/bin/env bash
# The first of two calls on one warm machine, for work whose carry would pass 64 MiB in one call:
# inflates what this call carried of .device/torso.nrrd.xz and .device/baseline_lib.so.xz into
# /tmp/vxstash, where the next call's run.sh finds them (unpack_bundle.sh takes the torso from
# there when .device/torso.nrrd.xz does not travel; the phase "baseline" takes the library). The
# machine goes back 30 s after a call, so the second call must follow at once. From the root:
#   run(command="bash scripts/device/stash.sh", carry=[".device/torso.nrrd.xz", ".device/baseline_lib.so.xz"])
#   run(command="PHASES='tests baseline' bash scripts/device/run.sh", carry=[".device/bundle.tar.xz", ".device/cameras.json"])
# .device/baseline_lib.so.xz: an earlier build's CUDA library, `strip --strip-unneeded` then
# `xz -9e` (≈ 12 MB), e.g. the build of the commit before the change being measured.
set -euo pipefail
mkdir -p /tmp/vxstash/baseline
if [ -f .device/torso.nrrd.xz ]; then xz -dc -T0 .device/torso.nrrd.xz > /tmp/vxstash/torso.nrrd; fi
if [ -f .device/baseline_lib.so.xz ]; then
  xz -dc -T0 .device/baseline_lib.so.xz > /tmp/vxstash/baseline/libvx_kernels_cuda.so
fi
ls -la /tmp/vxstash /tmp/vxstash/baseline
