#!/usr/bin/env bash
# dem-run: resume after SIGKILL is bitwise identical, SIGTERM writes a final frame, golden
# file, refusals of bad input.
source "$(dirname "$0")/lib.sh"
DR=$BIN/dem-run
small=(--scenario chute --lx 10 --ly 7 --lz 30 --n-bulk 1200 --tc 0.02 --frame-interval 0.1 --intruder 2,4,20 --seed 3)

# --- Resume: an uninterrupted run versus runs killed at random moments and resumed.
t0=$(date +%s%N)
$DR "${small[@]}" --t-end 3 -o "$TMP/full.h5" -q || not_ok "uninterrupted run"
ms=$(( ($(date +%s%N) - t0) / 1000000 ))   # the kills fall at random fractions of this
same_frames() {  # the frame log and the series must be identical, bit for bit
  h5diff -q "$1" "$2" /frames /frames && h5diff -q "$1" "$2" /series /series
}
for k in 1 2 3; do
  rm -f "$TMP/cut.h5" "$TMP/cut.h5.partial"
  $DR "${small[@]}" --t-end 3 -o "$TMP/cut.h5" -q &
  pid=$!
  sleep "$(awk -v ms=$ms -v r=$RANDOM 'BEGIN { printf "%.3f", ms * (0.15 + 0.7 * r / 32768) / 1000 }')"
  kill -9 $pid 2>/dev/null; wait $pid 2>/dev/null
  if [ -f "$TMP/cut.h5" ]; then ok "kill $k came after the end (nothing to resume)"; continue; fi
  [ -f "$TMP/cut.h5.partial" ] || { not_ok "killed run $k left no partial file"; continue; }
  [ ! -f "$TMP/cut.h5" ] && ok "killed run $k left no finished-looking output"
  # The file as the kill left it, described if its resume fails (seen once, "cannot flush":
  # docs/schema.md), so that the log says what state HDF5 found.
  cp "$TMP/cut.h5.partial" "$TMP/killed.h5"
  describe() { echo "#   the killed file: $(stat -c %s "$TMP/killed.h5") bytes"; h5stat -F "$TMP/killed.h5" 2>&1 | head -8 | sed 's/^/#   /'
               h5ls -r "$TMP/killed.h5" 2>&1 | grep -E "time|contacts/i " | sed 's/^/#   /'; }
  if [ $k -eq 3 ]; then
    # Named by the file the kill left (pipelines/dem.sh did so): the same run, finished under
    # its own name, not under RUN.h5.partial.
    $DR --resume "$TMP/cut.h5.partial" -q || { not_ok "resume $k by its partial file"; describe; }
    check "resume by the partial file's name finishes RUN.h5" test -f "$TMP/cut.h5" -a ! -e "$TMP/cut.h5.partial"
  else
    $DR --resume "$TMP/cut.h5" -q || { not_ok "resume $k"; describe; }
  fi
  check "resume after SIGKILL $k is bitwise identical" same_frames "$TMP/full.h5" "$TMP/cut.h5"
done

# --- SIGTERM: a final frame, exit code 6, resumable.
rm -f "$TMP/term.h5"*
$DR "${small[@]}" --t-end 3 -o "$TMP/term.h5" -q &
pid=$!; sleep "$(awk -v ms=$ms 'BEGIN { printf "%.3f", ms * 0.5 / 1000 }')"; kill -TERM $pid; wait $pid; rc=$?
if [ $rc -eq 6 ] && [ -f "$TMP/term.h5.partial" ]; then ok "SIGTERM exits 6 leaving a partial stream"
elif [ $rc -eq 0 ]; then ok "SIGTERM came after the end"; else not_ok "SIGTERM rc=$rc"; fi
if [ -f "$TMP/term.h5.partial" ]; then
  $DR --resume "$TMP/term.h5" -q
  check "resume after SIGTERM reaches the same end state" \
    $PY -c "import h5py,sys; a=h5py.File('$TMP/full.h5','r'); b=h5py.File('$TMP/term.h5','r'); import numpy as np; sys.exit(0 if np.array_equal(a['frames/position'][-1], b['frames/position'][-1]) else 1)"
fi

# --- Extending a finished run to a later end time equals running there at once.
cp "$TMP/full.h5" "$TMP/ext.h5"
$DR "${small[@]}" --t-end 3.5 -o "$TMP/long.h5" -q
$DR --resume "$TMP/ext.h5" --t-end 3.5 -q
check "extending a finished run is bitwise identical" same_frames "$TMP/long.h5" "$TMP/ext.h5"

# --- Same inputs, same thread count: bitwise identical; 2 threads: bitwise identical to itself.
$DR "${small[@]}" --t-end 0.5 --threads 2 -o "$TMP/t2a.h5" -q
$DR "${small[@]}" --t-end 0.5 --threads 2 -o "$TMP/t2b.h5" -q
check "two runs with 2 threads are bitwise identical" same_frames "$TMP/t2a.h5" "$TMP/t2b.h5"

# --- Time tiles: with no spring series (the runs above have an intruder and its series, so
# they step one step at a time) the step loop advances 8 steps per tile, slab by slab.  A run
# killed and resumed, and a finished run extended, are bitwise identical to one straight
# through, at 1 and 2 threads (2 threads: two wavefronts meeting at a slab boundary).
tiled=(--scenario chute --lx 10 --ly 7 --lz 30 --n-bulk 1200 --tc 0.02 --frame-interval 0.1 --seed 3 --sample-interval 0)
for th in 1 2; do
  t0=$(date +%s%N)
  $DR "${tiled[@]}" --t-end 3 --threads $th -o "$TMP/tfull$th.h5" -q --timing 2> "$TMP/tfull$th.log" || not_ok "tiled run, $th threads"
  tms=$(( ($(date +%s%N) - t0) / 1000000 ))
  check "the run without a series ran in tiles of 8 steps, swept in z ($th threads)" grep -Eq "tile_steps=8 tiles=[1-9][0-9]* slabs=[0-9]+ sweep=z .*late_rebuilds=0" "$TMP/tfull$th.log"
  rm -f "$TMP/tcut$th.h5"*
  $DR "${tiled[@]}" --t-end 3 --threads $th -o "$TMP/tcut$th.h5" -q &
  pid=$!
  sleep "$(awk -v ms=$tms -v r=$RANDOM 'BEGIN { printf "%.3f", ms * (0.3 + 0.5 * r / 32768) / 1000 }')"
  kill -9 $pid 2>/dev/null; wait $pid 2>/dev/null
  if [ -f "$TMP/tcut$th.h5" ]; then
    ok "kill of the tiled run came after its end ($th threads)"
  elif [ -f "$TMP/tcut$th.h5.partial" ]; then
    $DR --resume "$TMP/tcut$th.h5" -q || not_ok "resume of the tiled run ($th threads)"
    check "tiled run killed and resumed is bitwise identical ($th threads)" h5diff -q "$TMP/tfull$th.h5" "$TMP/tcut$th.h5" /frames /frames
  else
    not_ok "killed tiled run left no partial file ($th threads)"
  fi
  $DR "${tiled[@]}" --t-end 1.5 --threads $th -o "$TMP/tshort$th.h5" -q
  $DR --resume "$TMP/tshort$th.h5" --t-end 3 -q
  check "tiled run extended is bitwise identical ($th threads)" h5diff -q "$TMP/tfull$th.h5" "$TMP/tshort$th.h5" /frames /frames
done
# A chute more than twice as long as its bed is high: slabs swept along x folded at the seam.
long=(--scenario chute --lx 40 --ly 7 --lz 30 --n-bulk 1200 --tc 0.02 --frame-interval 0.1 --seed 3 --sample-interval 0)
for th in 1 2; do
  $DR "${long[@]}" --t-end 3 --threads $th -o "$TMP/lfull$th.h5" -q --timing 2> "$TMP/lfull$th.log" || not_ok "long chute, $th threads"
  check "the long chute ran in tiles swept in x, folded at the seam ($th threads)" grep -Eq "tiles=[1-9][0-9]* slabs=[0-9]+ sweep=x-folded .*late_rebuilds=0" "$TMP/lfull$th.log"
  $DR "${long[@]}" --t-end 1.5 --threads $th -o "$TMP/lshort$th.h5" -q
  $DR --resume "$TMP/lshort$th.h5" --t-end 3 -q
  check "the long chute extended is bitwise identical ($th threads)" h5diff -q "$TMP/lfull$th.h5" "$TMP/lshort$th.h5" /frames /frames
done
$DR "${tiled[@]}" --t-end 3 --tile-steps 1 -o "$TMP/tuntiled.h5" -q --timing 2> "$TMP/tuntiled.log"
check "--tile-steps 1 runs no tiles" grep -q "tile_steps=1 tiles=0 " "$TMP/tuntiled.log"
# Tiles rebuild the list up to a tile earlier, which changes the order of some sums: the
# two flows part by rounding that chaos amplifies (kinetic energies 1e-9..1e-8 apart at t = 3..4).
check "tiles and single steps give the same flow (kinetic energy within 1e-6 at t = 3)" \
  $PY -c "import h5py,sys; a=h5py.File('$TMP/tfull1.h5','r')['frames/kinetic'][-1]; b=h5py.File('$TMP/tuntiled.h5','r')['frames/kinetic'][-1]; sys.exit(0 if abs(a/b-1) < 1e-6 else 1)"
check "one and two threads give the same flow (kinetic energy within 1e-6 at t = 3)" \
  $PY -c "import h5py,sys; a=h5py.File('$TMP/tfull1.h5','r')['frames/kinetic'][-1]; b=h5py.File('$TMP/tfull2.h5','r')['frames/kinetic'][-1]; sys.exit(0 if abs(a/b-1) < 1e-6 else 1)"

# --- Golden file: 30 free particles on a rough base, starting as a touching lattice (gap 0)
# so that contacts form at once; 4000 steps (settling onto the base), frames every 1000 steps.
golden=$ROOT/tests/golden/dem-run/small.h5
$DR --scenario chute --lx 4 --ly 4 --lz 8 --n-bulk 30 --seed 5 --lattice-gap 0 --v-random 0.05 --tc 0.02 --frame-interval 0.4 --t-end 1.6 -o "$TMP/small.h5" -q
if [ "${GSAFF_REGOLD:-0}" = 1 ]; then cp "$TMP/small.h5" "$golden"; fi
# Tolerance: another compiler, CPU or a harmless code change may round differently (fused
# multiply-adds); 4000 steps of settling spheres amplify a 1e-16 difference to at most ~1e-11
# (measured: 3e-13 between two builds), so states and forces must agree to 1e-8 relative plus
# 1e-10 absolute; a change of the physics moves them by far more.
check "golden file: states and forces after 0..4000 steps" $PY - "$golden" "$TMP/small.h5" <<'PY'
import sys, h5py, numpy as np
a, b = h5py.File(sys.argv[1], 'r'), h5py.File(sys.argv[2], 'r')
for name in ['position', 'velocity', 'omega', 'force', 'torque', 'time', 'kinetic', 'elastic']:
    x, y = a['frames/' + name][...], b['frames/' + name][...]
    assert x.shape == y.shape, name
    assert np.allclose(x, y, rtol=1e-8, atol=1e-10), (name, np.max(np.abs(x - y)))
for name in ['i', 'j']:
    assert np.array_equal(a['frames/contacts/' + name][...], b['frames/contacts/' + name][...]), name
for name in ['force_normal', 'force_tangential', 'spring']:
    assert np.allclose(a['frames/contacts/' + name][...], b['frames/contacts/' + name][...], rtol=1e-8, atol=1e-10), name
assert a['frames/contact_count'][2] > 10 and a['frames/contact_count'][-1] > 10
PY

# --- Bad input: one line on stderr, documented code, nothing left behind.
refuses "unknown option" 2 $DR --scenario chute --bogus 1 -o "$TMP/x.h5" --t-end 1
refuses "t_c <= 0" 2 $DR "${small[@]}" --tc 0 --t-end 1 -o "$TMP/x.h5"
refuses "r_c outside (0,1]" 2 $DR "${small[@]}" --rc 1.5 --t-end 1 -o "$TMP/x.h5"
refuses "missing input" 3 $DR --input "$TMP/none.h5" --t-end 1 -o "$TMP/x.h5"
refuses "fewer OpenMP threads than --threads (tiles)" 2 env OMP_THREAD_LIMIT=1 $DR "${tiled[@]}" --threads 2 --t-end 0.2 -o "$TMP/x.h5" -q
refuses "fewer OpenMP threads than --threads (no tiles)" 2 env OMP_THREAD_LIMIT=1 $DR "${tiled[@]}" --threads 2 --tile-steps 1 --t-end 0.2 -o "$TMP/x.h5" -q
refuses "no source" 2 $DR --t-end 1 -o "$TMP/x.h5"
edit() {  # edit(src, dst, python statement on frame arrays p, v) - a hand-made bad snapshot
  cp "$1" "$2"; $PY -c "
import h5py, numpy as np
f = h5py.File('$2', 'r+'); p = f['frames/position']; v = f['frames/velocity']
$3
f.close()"
}
edit "$TMP/small.h5" "$TMP/overlap.h5" "q = p[-1]; q[-1] = q[-2] + np.array([0.3, 0, 0]); p[-1] = q"
refuses "overlapping particles in a hand-made snapshot" 4 $DR --input "$TMP/overlap.h5" --t-end 100 -o "$TMP/x.h5"
edit "$TMP/small.h5" "$TMP/outside.h5" "q = p[-1]; q[-1, 2] = 100.0; p[-1] = q"
refuses "a particle outside the box" 4 $DR --input "$TMP/outside.h5" --t-end 100 -o "$TMP/x.h5"
edit "$TMP/small.h5" "$TMP/nan.h5" "q = v[-1]; q[-1, 0] = np.nan; v[-1] = q"
refuses "NaN velocity" 4 $DR --input "$TMP/nan.h5" --t-end 100 -o "$TMP/x.h5"
[ ! -e "$TMP/x.h5" ] && [ ! -e "$TMP/x.h5.partial" ] && ok "no output left by refused runs" || not_ok "output left by refused runs"
finish
