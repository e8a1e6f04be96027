#!/usr/bin/env bash
# Records the TR-workload sessions of data/sessions/ (docs/REPLAY.md): starts a voxcast serve with
# --log-commands on a ≈512³ series (the torso CT resampled along z), plays vx_record_session against
# it — one ≈5-minute session and three 60-second ones with the same phases in the same proportions,
# each mixing the stand-in presets (../shared/presets) and the product's (data/presets) differently,
# all at once — and copies each connection's log to data/sessions/NAME.vxlog. Real time: ≈5 minutes.
# Usage: scripts/record_sessions.sh [BUILD_DIR] [TORSO.nrrd]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$root/build}
torso=${2:-$root/.device/torso.nrrd}
work=$(mktemp -d)
trap 'kill "$server_pid" 2>/dev/null || true; wait 2>/dev/null || true; rm -rf "$work"' EXIT
mkdir -p "$work/data" "$work/logs"
"$build/bin/voxcast" convert "$torso" "$work/data/torso512.nrrd" --resample 512 512 512 >&2
# The recording server's renders are not what is recorded: keep them out of everyone's way.
nice -n 19 "$build/bin/voxcast" serve --listen tcp://127.0.0.1:0 --data "$work/data" --devices cpu \
  --log-commands "$work/logs" --session-timeout 600 >"$work/endpoint" 2>"$work/serve.log" &
server_pid=$!
for _ in $(seq 100); do [ -s "$work/endpoint" ] && break; sleep 0.5; done
server=$(head -1 "$work/endpoint")
# The series is loaded once before recording, so that each session's open finds it resident.
series=$("$build/bin/voxcast" info --server "$server" | python3 -c 'import json,sys; print(json.load(sys.stdin)["series"][0]["id"])')
"$build/bin/voxcast" info --server "$server" --series "$series" >/dev/null
shared="$root/../shared/presets" product="$root/data/presets"
record() {  # NAME DURATION SEED TF...
  local name=$1 duration=$2 seed=$3; shift 3
  local tfs=(); for t in "$@"; do tfs+=(--tf "$t"); done
  "$build/bin/vx_record_session" --server "$server" --series "$series" --duration "$duration" --seed "$seed" \
    --name "$name" "${tfs[@]}" 2>"$work/$name.log"
}
record tr-5min 300 1 "$shared/internal.json" "$shared/muscle.json" "$shared/bones.json" "$shared/native.json" &
sleep 1; record tr-60s-a 60 2 "$shared/internal.json" "$shared/muscle.json" "$shared/bones.json" "$shared/native.json" &
sleep 1; record tr-60s-b 60 3 "$shared/native.json" "$shared/bones.json" "$product/ct-soft-tissue.json" "$shared/muscle.json" &
sleep 1; record tr-60s-c 60 4 "$product/ct-bone.json" "$shared/internal.json" "$shared/native.json" "$shared/bones.json" &
wait %2 %3 %4 %5
sleep 1
# Each connection's log file is named in the server's log; the session's Hello names the recording.
mkdir -p "$root/data/sessions"
for name in tr-5min tr-60s-a tr-60s-b tr-60s-c; do
  # The frontend logs the session's start, then the file its first request (that Hello) opened.
  file=$(grep -A4 "started by '$name'" "$work/serve.log" | grep -m1 "command log: connection" | sed -E 's/.*→ //')
  cp "$file" "$root/data/sessions/$name.vxlog"
  echo "record_sessions: $name ($(tail -1 "$work/$name.log")) → data/sessions/$name.vxlog" >&2
done
