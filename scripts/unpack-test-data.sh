#!/usr/bin/env bash
# Unpacks the DICOM archives of the shared test data into a build tree (never into shared/ itself).
# Usage: scripts/unpack-test-data.sh SHARED_DATA_DIR DEST_DIR
# Idempotent: an archive is unpacked again only when it is newer than its stamp.
# Prints a note and succeeds where SHARED_DATA_DIR is absent (a user's clone without shared/).
set -euo pipefail
src=${1:?usage: unpack-test-data.sh SHARED_DATA_DIR DEST_DIR}
dest=${2:?usage: unpack-test-data.sh SHARED_DATA_DIR DEST_DIR}
if [ ! -d "$src" ]; then
  echo "unpack-test-data: $src is absent; tests that need the real CT data will skip" >&2
  exit 0
fi
mkdir -p "$dest"
for archive in "$src"/*/dicom.tar.zst; do
  [ -e "$archive" ] || continue
  set_name=$(basename "$(dirname "$archive")")
  out="$dest/$set_name"
  stamp="$out/.unpacked"
  if [ -f "$stamp" ] && [ "$stamp" -nt "$archive" ]; then continue; fi
  rm -rf "$out.tmp" && mkdir -p "$out.tmp"
  tar --zstd -xf "$archive" -C "$out.tmp"
  rm -rf "$out" && mv "$out.tmp" "$out" && touch "$stamp"
  echo "unpack-test-data: $set_name -> $out" >&2
done
