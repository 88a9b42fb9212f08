#!/usr/bin/env bash
# dem.sh OUT STAMP THREADS DEM-RUN-OPTIONS...: one simulation of the pipeline, started through
# the launcher $LAUNCH (e.g. 'srun -n1 -c2'; empty: here).
# - An interrupted run (OUT.partial newer than its parameter stamp) is resumed.
# - A finished run whose stamp changed only in a later t_end, while no other prerequisite is
#   newer than it (GS_NEWER: make's $?, the prerequisites newer than the target), is extended
#   with --resume: the result is bitwise the run made at once to the new end (dem-run's tests).
# - Otherwise any old output is removed and the run starts afresh.
set -eu
out=$1 stamp=$2 threads=$3; shift 3
read -r -a launch <<< "${LAUNCH:-}"
if [ -f "$out.partial" ] && [ "$out.partial" -nt "$stamp" ]; then
  set -x
  exec "${launch[@]}" bin/dem-run -q --resume "$out" --threads "$threads"  # dem-run finds OUT.partial itself
fi
t_end=
prev=
for a in "$@"; do
  [ "$prev" = --t-end ] && t_end=$a
  prev=$a
done
if [ -f "$out" ] && [ -f "$stamp.prev" ] && [ -n "$t_end" ] && [ "${GS_NEWER:-}" = "$stamp" ] &&
   cmp -s <(grep -v '^t_end=' "$stamp") <(grep -v '^t_end=' "$stamp.prev") &&
   awk -v a="$(sed -n 's/^t_end=//p' "$stamp.prev")" -v b="$t_end" 'BEGIN { exit !(b > a) }'; then
  set -x
  exec "${launch[@]}" bin/dem-run -q --resume "$out" --t-end "$t_end" --threads "$threads"
fi
rm -f "$out" "$out.partial"
set -x
exec "${launch[@]}" bin/dem-run -q "$@" --threads "$threads" -o "$out"
