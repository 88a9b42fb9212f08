#!/usr/bin/env python3
"""Numbers of docs/validation.md for one preset's bulk chute (Debian's python3-h5py, numpy).

Usage: validation.py BULK.h5 PROFILE.h5 OUTDIR PRESET
Writes OUTDIR/validation.md (the numbers) and OUTDIR/profiles.txt (columns for gnuplot).
"""
import math
import sys

import h5py
import numpy as np

bulk, prof, outdir, preset = sys.argv[1:5]
with h5py.File(bulk, "r") as f:
    t = f["frames/time"][:]
    ke = f["frames/kinetic"][:]
    hf = f["frames/flow_height"][:]
    steady = float(f["markers"].attrs["steady_time"])
    free = f["particles/fixed"][:] == 0
    n_free = int(free.sum())
with h5py.File(prof, "r") as f:
    z = f["axes/z"][:]
    fld = {k: f["fields"][k][:] for k in f["fields"]}
    att = dict(f["attributes"].attrs)
th = float(att["theta"])
gz = math.cos(th)
h = float(att["flow_height"])
rho_p = float(att["rho_p"])
dz = z[1] - z[0]
rho = fld["rho"]
above = gz * np.cumsum(rho[::-1])[::-1] * dz
bulk_z = (z > 0.2 * h) & (z < 0.8 * h)   # the bulk: away from the base layering and the surface
nu_b = float(np.mean(fld["nu"][bulk_z]))
I_b = float(np.mean(fld["I"][bulk_z]))
mu_b = float(np.sum(fld["sigma_xz"][bulk_z]) / np.sum(fld["sigma_zz"][bulk_z]))
w_ratio = fld["sigma_zz"][bulk_z] / above[bulk_z]
# Bagnold: v_x(z) = A (h^1.5 - (h - z)^1.5) for 0 < z < h; least squares for A on the bulk,
# and the worst deviation over the bulk relative to the surface velocity.
zz = z[bulk_z]
basis = h ** 1.5 - (h - zz) ** 1.5
vx = fld["vx"][bulk_z]
A = float(np.dot(basis, vx) / np.dot(basis, basis))
dev = float(np.max(np.abs(vx - A * basis)) / (A * h ** 1.5))
inside = (z >= 0) & (z < h)
prof_cols = np.column_stack([z[inside], fld["nu"][inside], fld["vx"][inside], A * (h ** 1.5 - np.clip(h - z[inside], 0, None) ** 1.5),
                             fld["sigma_zz"][inside], above[inside], fld["sigma_xz"][inside], fld["friction"][inside], fld["I"][inside]])
np.savetxt(outdir + "/profiles.txt", prof_cols,
           header="z [d]  nu [1]  v_x [d/t]  Bagnold fit [d/t]  sigma_zz [m/(d t^2)]  weight above [m/(d t^2)]  sigma_xz [m/(d t^2)]  "
                  "sigma_xz/sigma_zz [1]  I [1]   (t = (d/g)^(1/2), m = bulk particle mass; preset " + preset + ")")
np.savetxt(outdir + "/energy.txt", np.column_stack([t, ke / n_free, hf]), header="time [t]  kinetic energy per particle [m d^2/t^2]  flow height [d]")
with open(outdir + "/validation.md", "w") as o:
    o.write(f"# Bulk chute of preset `{preset}`\n\n")
    o.write(f"Written by pipelines/validation.py from {bulk} and {prof} (cg-fields, bulk species, "
            f"w = {att.get('w', 1)}, window t = {att.get('t_min')} .. {att.get('t_max')}).\n\n")
    o.write("| quantity | ours | paper / theory |\n| --- | --- | --- |\n")
    if math.isfinite(steady):
        o.write(f"| steady from (kinetic energy within +-10 % of its late mean) | t = {steady:.0f} | |\n")
    else:
        o.write(f"| steady from (kinetic energy within +-10 % of its late mean) | not steady by that rule at t = {t[-1]:.0f} "
                f"(kinetic energy per particle {ke[-1] / n_free:.3f}, {ke[len(ke) // 2] / n_free:.3f} at t = {t[len(t) // 2]:.0f}) | |\n")
    o.write(f"| flow height h (nu = half its bulk value) | {h:.2f} | 32 +- 0.5 (paper preset) |\n")
    o.write(f"| bulk solid fraction nu (0.2 h < z < 0.8 h) | {nu_b:.3f} | 0.577 |\n")
    o.write(f"| bulk inertial number I | {I_b:.3f} | 0.050 at 22 deg |\n")
    o.write(f"| sigma_xz / sigma_zz in the bulk | {mu_b:.4f} | tan theta = {math.tan(th):.4f} |\n")
    o.write(f"| sigma_zz / weight above, bulk range | {w_ratio.min():.3f} .. {w_ratio.max():.3f} | 1 |\n")
    o.write(f"| Bagnold v_x = A (h^1.5 - (h - z)^1.5): A, worst deviation / surface velocity | {A:.4f}, {dev:.3f} | |\n")
print(open(outdir + "/validation.md").read())
