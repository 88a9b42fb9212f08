#!/usr/bin/env bash
# The smoke pipeline end to end: make figure4 PRESET=smoke (every tool: dem-run bulk + forks,
# voro-nu, cg-fields, forces-decompose, fit-saffman, gnuplot), then the produced tables.
source "$(dirname "$0")/lib.sh"
O="$TMP/out"
MK=(make -C "$ROOT" --no-print-directory PRESET=smoke OUT="$O")

check "make figure4 PRESET=smoke runs end to end" "${MK[@]}" figure4

# The table checks (numbers read with h5py, parameters from data/smoke.mk).
sizes=$(sed -n 's/^SIZES *?= *//p' "$ROOT/data/smoke.mk")
zi=$(sed -n 's/^Z_I *?= *//p' "$ROOT/data/smoke.mk")
cat > "$TMP/check.py" <<'EOF'
import glob, math, os, sys
import h5py, numpy as np
out, sizes, zi = sys.argv[1], [float(s) for s in sys.argv[2].split()], sorted(float(z) for z in sys.argv[3].split())
fails = []
def need(cond, what):
    print(("ok " if cond else "not ok ") + what)
runs = sorted(glob.glob(os.path.join(out, "runs", "*")))
# main sweep (mu_bi 0.5) for every size plus the mu_bi = 0 run of S_ALT
need(len(runs) == len(sizes) + 1, f"one run directory per sweep point ({len(runs)})")
for d in runs:
    name = os.path.basename(d)
    S = float(name.split("_")[0][1:])
    with h5py.File(os.path.join(d, "run.h5")) as r:
        k = r["particles/spring_k"][:]
        rows_on_spring = np.flatnonzero(k != 0)
        t = r["frames/time"][:]
    with h5py.File(os.path.join(d, "dec.h5")) as f:
        need(f.attrs["kind"] == b"forces-decompose" or f.attrs["kind"] == "forces-decompose", f"{name}: decomposition table kind")
        c = {key: f["columns"][key][:] for key in f["columns"]}
    need(len(c["particle"]) == len(zi) == len(rows_on_spring), f"{name}: one row per intruder ({len(c['particle'])})")
    need(sorted(c["particle"].astype(int)) == sorted(rows_on_spring), f"{name}: the rows are the particles on springs")
    need(np.allclose(sorted(c["z_anchor"]), zi), f"{name}: anchors at Z_I")
    # d_b = 1 and the diameters are S d_b exactly (inserted as S): 1e-12 is rounding only
    need(np.allclose(c["S"], S, rtol=1e-12, atol=0), f"{name}: S of every row = {S}")
    for col in ["Fb_over_Fgz", "FL_over_Fgz", "Fc_over_Fgz", "lambda_x", "nu_i", "F_L_ci95", "Fb_over_Fgz_ci95"]:
        need(np.all(np.isfinite(c[col])), f"{name}: {col} finite")
    # a local solid fraction is a fraction; the buoyancy ratio nu/nu_i of a bulk-size or larger
    # sphere must be positive and at most ~1/nu_random-loose: (0, 2) only rejects garbage
    need(np.all((c["nu_i"] > 0) & (c["nu_i"] < 1)), f"{name}: 0 < nu_i < 1")
    need(np.all((c["Fb_over_Fgz"] > 0) & (c["Fb_over_Fgz"] < 2)), f"{name}: 0 < F_b/F_gz < 2")
    # F_L = F_c - F_b, exactly as defined (relative rounding 1e-12)
    need(np.allclose(c["F_L"], c["F_c"] - c["F_b"], rtol=1e-12, atol=1e-12 * c["F_gz"].max()), f"{name}: F_L = F_c - F_b")
    # the two F_c estimates differ by the mean inertial force only, which a steady state makes
    # vanish: within twice their difference's 95 % interval (a short run's interval can be a
    # lower bound, hence the factor 2)
    need(np.all(np.abs(c["Fc_diff"]) <= 2 * c["Fc_diff_ci95"]), f"{name}: contact and spring F_c agree")
    # a bulk-size intruder fills its Voronoi cell like the bulk: nu_i = nu, so the generalized
    # buoyancy carries its weight (issue 8). Within its interval only where the bulk fraction is
    # uniform on the CG width: quick gives 1.005 +- 0.021 and 0.999 +- 0.034 (docs/validation.md).
    # This 5.8-high smoke flow holds its S = 1 intruders 2 and 3.8 d above the base, where the
    # fraction changes on the scale of w = 1, so the CG nu there and the cell's own fraction
    # differ systematically (measured 0.951 +- 0.044 and 0.907 +- 0.118): the interval plus a
    # 10 % allowance for that gradient, which still fails a wrong volume or weight (S^3 errors).
    if S == 1.0:
        need(np.all(np.abs(c["Fb_over_Fgz"] - 1) <= c["Fb_over_Fgz_ci95"] + 0.10), f"{name}: S = 1: F_b = F_gz within its "
             f"interval + 0.10 ({c['Fb_over_Fgz']} +- {c['Fb_over_Fgz_ci95']})")
    # the fork continues the bulk in time: the run starts at the bulk's end
    need(t[0] > 0, f"{name}: run forked from the bulk (starts at t = {t[0]:g})")
with h5py.File(os.path.join(out, "fit", "fit.h5")) as f:
    v = f["columns"]["value"][:]
    need(len(v) == 8 and np.all(np.isfinite(v)), "fit: 8 finite parameters")
for n, rows in [("figure4a", len(sizes) * len(zi)), ("figure4b", len(sizes)), ("figure4c", 2)]:
    data = np.loadtxt(os.path.join(out, "figure4", n + ".txt"), ndmin=2)
    need(data.shape[0] == rows and np.all(np.isfinite(data[:, :3])), f"{n}.txt: {rows} rows")
png = open(os.path.join(out, "figure4", "figure4.png"), "rb").read(8)
need(png == b"\x89PNG\r\n\x1a\n", "figure4.png is a PNG")
s = open(os.path.join(out, "summary.md")).read()
need(all(f"| {p} |" in s for p in ["a", "b", "c", "nu", "I"]) and "nu_i rises with S:" in s and "resolved" in s,
     "summary.md: parameters and the computed checks")
EOF
"$PY" "$TMP/check.py" "$O" "$sizes" "$zi" > "$TMP/py.out" 2>&1 || echo "not ok check.py crashed"
cat "$TMP/py.out"
n_fail=$((n_fail + $(grep -c '^not ok' "$TMP/py.out")))

# Stamps: a second pass runs nothing; a longer RUN_TIME re-runs the forks but not the bulk.
# (Run for real: make -n cannot see that a stamp keeps its time.)
"${MK[@]}" figure4 > "$TMP/n1.out" 2>&1
if grep -q 'dem-run\|bin/[a-z-]* -q\|figdata\.py\|gnuplot' "$TMP/n1.out"; then
  not_ok "second pass is a no-op"; head -5 "$TMP/n1.out"; else ok "second pass is a no-op"; fi
"${MK[@]}" figure4 RUN_TIME=11 > "$TMP/n2.out" 2>&1
forks=$(grep -c '^+ exec bin/dem-run .*/runs/' "$TMP/n2.out"); bulks=$(grep -c '^+ exec bin/dem-run .*--scenario chute' "$TMP/n2.out")
[ "$forks" -eq $(( $(wc -w <<< "$sizes") + 1 )) ] && [ "$bulks" -eq 0 ] && grep -q 'figure4.gp' "$TMP/n2.out" \
  && ok "RUN_TIME change re-runs the forks and the figure, not the bulk" \
  || not_ok "RUN_TIME change re-runs the forks and the figure, not the bulk (forks $forks, bulks $bulks)"
# ... and a later end only extends the finished forks (pipelines/dem.sh), checked bitwise below.
[ "$(grep -c '^+ exec bin/dem-run -q --resume .*/runs/.*--t-end' "$TMP/n2.out")" -eq "$forks" ] \
  && ok "a later end extends the finished forks instead of redoing them" \
  || { not_ok "a later end extends the finished forks instead of redoing them"; grep '^+ exec' "$TMP/n2.out" | head -3; }
"${MK[@]}" -n figure4 THETA=25 > "$TMP/n3.out" 2>&1
grep -q 'dem.sh .*/bulk/th25.h5' "$TMP/n3.out" && ok "another angle gets its own bulk" || not_ok "another angle gets its own bulk"

# LAUNCH: every simulation goes through the launcher (a recording wrapper here).
printf '#!/bin/sh\necho "$@" >> %s/launch.log\nexec "$@"\n' "$TMP" > "$TMP/launch.sh"; chmod +x "$TMP/launch.sh"
"${MK[@]}" OUT="$TMP/out2" LAUNCH="$TMP/launch.sh" RUN_TIME=11 "$TMP/out2/runs/S1_mb0.5_k5_th24_r0/run.h5" > "$TMP/l.out" 2>&1
[ "$(grep -c '^bin/dem-run' "$TMP/launch.log" 2>/dev/null)" -eq 2 ] && ok "LAUNCH wraps the bulk and the fork" \
  || { not_ok "LAUNCH wraps the bulk and the fork"; tail -5 "$TMP/l.out"; }
# That fork ran to RUN_TIME=11 at once; the one above was made to 10 and extended to 11.
check "an extended fork is bitwise the fork run at once to the same end" \
  h5diff -q "$O/runs/S1_mb0.5_k5_th24_r0/run.h5" "$TMP/out2/runs/S1_mb0.5_k5_th24_r0/run.h5" /frames /frames

# An unknown preset is refused before anything runs.
if make -C "$ROOT" --no-print-directory PRESET=nosuch OUT="$TMP/out3" figure4 > "$TMP/e.out" 2>&1; then
  not_ok "unknown preset refused"; else grep -q 'PRESET=nosuch' "$TMP/e.out" && [ ! -e "$TMP/out3" ] \
  && ok "unknown preset refused" || not_ok "unknown preset refused"; fi

# The presets are dem-run config files dem-run accepts (a zero-length run of each start).
for p in quick paper smoke; do
  check "dem-run accepts data/$p.cfg" "$BIN/dem-run" -q --config "$ROOT/data/$p.cfg" --scenario chute --init-only -o "$TMP/$p.h5"
done
finish
