#!/usr/bin/env bash
# stamp.sh FILE WORDS...: writes WORDS (one a line) to FILE only if they differ from its content,
# so FILE's time changes exactly when the parameters it records change (make prerequisites).
# The replaced content is kept in FILE.prev (pipelines/dem.sh uses it to extend a finished run
# whose only change is a later end time).
set -eu
f=$1; shift
mkdir -p "$(dirname "$f")"
printf '%s\n' "$@" > "$f.tmp"
if cmp -s "$f.tmp" "$f"; then
  rm -f "$f.tmp"
else
  if [ -f "$f" ]; then cp "$f" "$f.prev"; else rm -f "$f.prev"; fi
  mv "$f.tmp" "$f"
fi
