#!/usr/bin/env bash
# Runs every unit-test binary in $1 and every tests/tools/*.sh script, then prints one line
# "N passed, N failed" counting individual GoogleTest cases and script checks.
set -u
bindir=${1:?usage: run_all.sh BUILD/tests}
root=$(cd "$(dirname "$0")/.." && pwd)
passed=0 failed=0 failures=()
log=$(mktemp -d)
for t in "$bindir"/test_*; do
  [ -x "$t" ] && [ -f "$t" ] || continue
  case "$t" in *.o|*.d) continue ;; esac
  name=$(basename "$t")
  # A time limit: a broken wait between the engine's two threads hangs rather than fails
  # (every unit binary takes well under a minute here).
  timeout 600 "$t" --gtest_brief=1 --gtest_output="xml:$log/$name.xml" > "$log/$name.out" 2>&1
  rc=$?
  [ "$rc" -eq 124 ] && echo "$name: timed out after 600 s" >> "$log/$name.out"
  p=$(grep -o 'tests="[0-9]*"' "$log/$name.xml" 2>/dev/null | head -1 | tr -dc 0-9)
  f=$(grep -o 'failures="[0-9]*"' "$log/$name.xml" 2>/dev/null | head -1 | tr -dc 0-9)
  e=$(grep -o 'errors="[0-9]*"' "$log/$name.xml" 2>/dev/null | head -1 | tr -dc 0-9)
  d=$(grep -o 'disabled="[0-9]*"' "$log/$name.xml" 2>/dev/null | head -1 | tr -dc 0-9)
  p=${p:-0}; f=${f:-0}; e=${e:-0}; d=${d:-0}
  if [ "$rc" -ne 0 ] && [ "$f" -eq 0 ] && [ "$e" -eq 0 ]; then f=1; fi   # crashed
  passed=$((passed + p - f - e - d)); failed=$((failed + f + e))
  if [ "$rc" -ne 0 ]; then failures+=("$name"); echo "---- $name"; tail -40 "$log/$name.out"; fi
  echo "unit  $name: rc=$rc"
done
export GSAFF_ROOT=$root
export GSAFF_FIXTURES=${GSAFF_FIXTURES:-}
for s in "$root"/tests/tools/*.sh; do
  [ -f "$s" ] || continue
  [ "$(basename "$s")" = lib.sh ] && continue
  name=$(basename "$s" .sh)
  (cd "$root" && bash "$s") > "$log/$name.out" 2>&1
  rc=$?
  p=$(grep -c '^ok ' "$log/$name.out"); f=$(grep -c '^not ok ' "$log/$name.out")
  if [ "$rc" -ne 0 ] && [ "$f" -eq 0 ]; then f=1; fi
  passed=$((passed + p)); failed=$((failed + f))
  if [ "$rc" -ne 0 ] || [ "$f" -ne 0 ]; then failures+=("$name"); echo "---- $name"; grep -v '^ok ' "$log/$name.out" | tail -40; fi
  echo "tool  $name: $p ok, $f not ok"
done
rm -rf "$log"
[ ${#failures[@]} -eq 0 ] || echo "failing: ${failures[*]}"
echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
