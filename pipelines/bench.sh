#!/usr/bin/env bash
# Throughput of dem-run and LAMMPS on the same state, interleaved so that both see the same
# machine load; medians over repetitions.  Usage: bench.sh OUTDIR REPS STEPS
set -euo pipefail
out=${1:-out/bench} reps=${2:-3} steps=${3:-20000}
root=$(cd "$(dirname "$0")/.." && pwd)
lmpdir=$(cd "$root/../shared/bench/lammps" 2>/dev/null && pwd || true)
[ -n "$lmpdir" ] && [ -f "$lmpdir/settled_30x8.9.data" ] || { echo "bench: ../shared/bench/lammps/settled_30x8.9.data not found" >&2; exit 3; }
mkdir -p "$out"
DR=$root/bin/dem-run
data=$lmpdir/settled_30x8.9.data
dt=1e-4
tend=$(awk -v s="$steps" -v dt=$dt 'BEGIN { printf "%.6f", s * dt }')
log=$out/runs.txt
: > "$log"

# The same starting state, read from the LAMMPS data file (not regenerated).
$DR --scenario lammps --lammps-data "$data" --init-only -o "$out/state.h5" -q
# Nothing else may run meanwhile: with the cores shared, every thread barrier (and every MPI
# exchange) waits for a descheduled thread, and the 2-thread figures collapse.
# Three S = 3.2 intruders on k = 20 springs inserted into it; and the chute 4x longer in x.
$DR --input "$out/state.h5" --insert 3.2,8,20 --insert 3.2,16,20 --insert 3.2,24,20 --init-only -o "$out/state_intruders.h5" -q
$DR --input "$out/state.h5" --replicate-x 4 --init-only -o "$out/state_x4.h5" -q

ours() {  # ours LABEL THREADS INPUT STEPS [FRAME_INTERVAL]: one frame at the end unless given
  local label=$1 th=$2 in=$3 n=$4
  local te; te=$(awk -v s="$n" -v dt=$dt 'BEGIN { printf "%.6f", s * dt }')
  local fi=${5:-$te}
  rm -f "$out/run.h5"
  local line
  # Placed as mpirun places LAMMPS's ranks (it binds rank r to core r: --report-bindings):
  # one thread on core 0, two threads one per core.  The two cores of this machine kind are not
  # equally fast (measured: core 1 ran dem-run 20-25 % slower than core 0), so a run left to
  # the scheduler is compared with LAMMPS on whichever core it lands on.
  local place=(taskset -c "${CORE:-0}")
  [ "$th" -gt 1 ] && place=(env OMP_PROC_BIND=close OMP_PLACES=cores)
  line=$("${place[@]}" $DR --input "$in" --t-end "$te" --threads "$th" --sample-interval 0 --frame-interval "$fi" --timing -q -o "$out/run.h5" 2>&1 | grep 'timing')
  echo "$label $line" >> "$log"
  rm -f "$out/run.h5" "$out/run.h5.xdmf"
}
have_lmp=0
command -v lmp >/dev/null && command -v mpirun >/dev/null && have_lmp=1
theirs() {  # theirs LABEL RANKS
  local label=$1 ranks=$2 w; w=$(mktemp -d)
  ( cd "$w" && /usr/bin/time -f "%M" -o rss.txt mpirun --allow-run-as-root -np "$ranks" lmp -in "$lmpdir/in.bench" \
      -var data "$data" -var setup "$lmpdir/chute_setup.lmp" -var nsteps "$steps" -var newt on -var skin 0.1 -log log.lammps -screen none )
  local loop cn rss
  loop=$(awk '/^Loop time of/ {print $4; exit}' "$w/log.lammps")
  # The thermo line after the header naming c_cnb (the untimed diagnostics of the final state).
  cn=$(awk '/^Step.*c_cnb/ { for (k = 1; k <= NF; ++k) if ($k == "c_cnb") col = k; getline; print $col; exit }' "$w/log.lammps")
  rss=$(cat "$w/rss.txt")
  echo "$label lammps ranks=$ranks loop_s=$loop particle_steps_per_s=$(awk -v l="$loop" -v s="$steps" 'BEGIN { printf "%.6g", 9400 * s / l }') contacts_per_particle=$cn peak_rss_mb=$(awk -v k="$rss" 'BEGIN { printf "%.1f", k / 1024 }')" >> "$log"
  rm -rf "$w"
}

for r in $(seq "$reps"); do
  echo "bench: repetition $r of $reps" >&2
  # Each comparison next to its reference run, and each ratio formed within a repetition:
  # the machine's speed drifts over minutes (and each core's on its own).
  [ $have_lmp = 1 ] && theirs lmp1 1
  ours ours1 1 "$out/state.h5" "$steps"
  ours ours2 2 "$out/state.h5" "$steps"
  [ $have_lmp = 1 ] && theirs lmp2 2
  # Core 1 alone: two threads can reach at most core 0 + core 1.
  CORE=1 ours core1 1 "$out/state.h5" "$steps"
  # The 4x chute against the chute over the same steps: the flow relaxes from the LAMMPS
  # state (its contacts per particle fall by ~2 % over the first 10 000 steps, and each step gets
  # cheaper with them), so only the same window of the same flow compares the cost per
  # particle-step.  The 4x chute is the chute replicated: its contacts per particle are the same.
  ours x4_1 1 "$out/state_x4.h5" $((steps / 4))
  ours base4 1 "$out/state.h5" $((steps / 4))
  ours base1 1 "$out/state.h5" "$steps"
  ours intr1 1 "$out/state_intruders.h5" "$steps"
  # The cost of a frame with contacts, from 50 frames against 1 in the same 500 steps: the
  # difference is ~1 % of a 10 000-step run, below the drift of the machine between two runs.
  ours outA 1 "$out/state.h5" 500
  ours outB 1 "$out/state.h5" 500 0.001
done

# Medians and the table.
/usr/bin/env python3 - "$log" "$out/table.md" <<'PY'
import sys, statistics as st, re
rows = {}
for line in open(sys.argv[1]):
    label, rest = line.split(' ', 1)
    kv = dict(re.findall(r'(\w+)=([^\s]+)', rest))
    rows.setdefault(label, []).append(kv)
def med(label, key):
    v = [float(r[key]) for r in rows.get(label, []) if key in r]
    return st.median(v) if v else float('nan')
def mad(label, key):
    v = [float(r[key]) for r in rows.get(label, []) if key in r]
    if not v: return float('nan')
    m = st.median(v); return st.median([abs(x - m) for x in v]) / m
def paired(a, b):
    """The median over repetitions of a's throughput over b's, both from the same repetition."""
    x = [float(p['particle_steps_per_s']) / float(q['particle_steps_per_s'])
         for p, q in zip(rows.get(a, []), rows.get(b, []))]
    return st.median(x) if x else float('nan')
steps4 = rows['x4_1'][0]['steps'] if 'x4_1' in rows else '?'
lines = ['| case | particle-steps/s | MAD | ratio | peak RSS MB | contacts/particle |', '|---|---|---|---|---|---|']
def row(name, label, ratio=''):
    lines.append(f"| {name} | {med(label, 'particle_steps_per_s'):.3g} | {100*mad(label, 'particle_steps_per_s'):.1f} % | {ratio} | {med(label, 'peak_rss_mb'):.0f} | {med(label, 'contacts_per_particle'):.3f} |")
row('LAMMPS, 1 rank', 'lmp1')
row('dem-run, 1 thread', 'ours1', f'{paired("ours1", "lmp1"):.2f}x LAMMPS')
row('LAMMPS, 2 ranks', 'lmp2')
row('dem-run, 2 threads', 'ours2', f'{paired("ours2", "lmp2"):.2f}x LAMMPS, {paired("ours2", "ours1"):.2f}x 1 thread')
def share_of_both():
    """The median over repetitions of the 2-thread run against the two cores' 1-thread runs added."""
    x = [float(b['particle_steps_per_s']) / (float(a['particle_steps_per_s']) + float(c['particle_steps_per_s']))
         for a, b, c in zip(rows.get('ours1', []), rows.get('ours2', []), rows.get('core1', []))]
    return st.median(x) if x else float('nan')
row('dem-run, 1 thread on core 1', 'core1',
    f'{paired("core1", "ours1"):.2f}x core 0: 2 threads can reach {1 + paired("core1", "ours1"):.2f}x 1 thread; '
    f'they reached {share_of_both():.2f} of core 0 + core 1')
row('dem-run, 1 thread (the base of the intruders)', 'base1')
row('dem-run, 1 thread, three S = 3.2 intruders', 'intr1', f'{paired("intr1", "base1"):.2f}x without')
row(f'dem-run, 1 thread, {steps4} steps (the base of the 4x chute)', 'base4')
row(f'dem-run, 1 thread, 4x longer (37,600 moving), {steps4} steps', 'x4_1', f'cost/particle-step {paired("base4", "x4_1"):.2f}x base')
# Per frame: (50 frames - 1 frame) / 49; at one frame per 0.5 time units (5000 steps of the
# 1-thread run's step time) that is this share of the run time.
per_frame = (med('outB', 'loop_s') - med('outA', 'loop_s')) / 49
step_s = med('ours1', 'loop_s') / float(rows['ours1'][0]['steps'])
row('dem-run, 1 thread, 50 frames with contacts in 500 steps', 'outB',
    f'{1e3 * per_frame:.1f} ms per frame: {100 * per_frame / (5000 * step_s):.2f} % of run time at one frame per 0.5')
text = '\n'.join(lines)
open(sys.argv[2], 'w').write(text + '\n')
print(text)
PY
