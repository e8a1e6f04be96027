#!/usr/bin/env bash
# Runs a command with its own Xvfb display (Debian's VTK renders through X11/GLX only). Xvfb picks a
# free display itself (-displayfd), so parallel CTest runs never collide; it is stopped afterwards.
# Usage: scripts/with-xvfb.sh COMMAND [ARGS...]
set -euo pipefail
if ! command -v Xvfb >/dev/null; then
  echo "with-xvfb: Xvfb is not installed (scripts/setup.sh installs xvfb)" >&2
  exit 1
fi
fifo=$(mktemp -u /tmp/voxcast-xvfb.XXXXXX)
mkfifo "$fifo"
Xvfb -displayfd 3 -screen 0 1280x1024x24 -nolisten tcp -noreset 3>"$fifo" >/dev/null 2>&1 &
xvfb=$!
trap 'kill $xvfb 2>/dev/null || true; wait $xvfb 2>/dev/null || true; rm -f "$fifo"' EXIT
if ! read -r -t 20 display <"$fifo"; then
  echo "with-xvfb: Xvfb did not start within 20 s" >&2
  exit 1
fi
export DISPLAY=":$display"
# llvmpipe: VTK's GPU mapper needs OpenGL 3.2, which Mesa's software renderer provides.
export LIBGL_ALWAYS_SOFTWARE=1
"$@"
