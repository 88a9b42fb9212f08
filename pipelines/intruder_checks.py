#!/usr/bin/env python3
"""The intruder checks of docs/validation.md from forces-decompose tables (standard library only).

    intruder_checks.py OUT.md DEC.txt...

For every intruder row of every table:
- height: <z_i> - z_I and its 95 % interval (block-averaged, so it includes the time correlation;
  the plateau flag says whether the block-size curve levelled off). S > 1 must sit above its
  anchor (interval above 0); S = 1 at it (interval containing 0).
- downslope balance: a steady intruder does not accelerate along x, so <F_cx> + m g_x = 0 within
  the interval of <F_cx>.
- vertical identity: <F_nz + F_tz> = F_gz - <F_sp> (the two estimates of F_c) within the
  interval of their difference.
"""
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from figdata import RUN_RE, read_table  # noqa: E402


def verdict(ok):
    return "yes" if ok else "**no**"


def main():
    if len(sys.argv) < 3:
        sys.exit("usage: intruder_checks.py OUT.md DEC.txt...")
    out, decs = sys.argv[1], sys.argv[2:]
    lines = ["| run | S | z_I | window | <z_i> - z_I (95 %) | plateau | expected | met | "
             "(<F_cx> + m g_x) / F_gx, interval of F_cx / F_gx | met | "
             "((F_gz - F_sp) - <F_nz + F_tz>) / F_gz (95 %) | met | |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for d in decs:
        rows, _, attrs = read_table(d)
        run = os.path.basename(os.path.dirname(os.path.abspath(d)))
        m = RUN_RE.match(run)  # a sweep run names its mu_bi; the checks run does not
        mu_bi = f", mu_bi = {m['mb']}" if m else ""
        window = float(attrs.get("t_max", "nan")) - float(attrs.get("t_min", "nan"))
        for r in rows:
            S, zI = r["S"], r["z_anchor"]
            dz, ci = r["mean_z"] - zI, r["mean_z_ci95"]
            if not math.isfinite(r["spring_k"]):
                exp, ok = "held", True
            elif S > 1:
                exp, ok = "above", dz - ci > 0
            elif S == 1:
                exp, ok = "at", abs(dz) <= ci
            else:
                exp, ok = "below", dz + ci < 0
            bal, bci = r["Fcx_plus_Fgx"] / r["F_gx"], r["F_cx_ci95"] / r["F_gx"]
            diff, dci = r["Fc_diff"] / r["F_gz"], r["Fc_diff_ci95"] / r["F_gz"]
            lines.append(f"| {run} | {S:g} | {zI:g} | {window:.0f} | {dz:+.3f} +- {ci:.3f} | "
                         f"{'yes' if r['mean_z_plateau'] else 'no'} | {exp} | {verdict(ok)} | "
                         f"{bal:+.4f} +- {bci:.4f} | {verdict(abs(bal) <= bci)} | {diff:+.4f} +- {dci:.4f} | {verdict(abs(diff) <= dci)} | "
                         f"k = {r['spring_k']:g}{mu_bi} |")
    text = "\n".join(lines) + "\n"
    tmp = out + ".partial"
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, out)
    print(text, end="")


if __name__ == "__main__":
    main()
