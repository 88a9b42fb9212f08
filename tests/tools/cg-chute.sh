#!/usr/bin/env bash
# cg-fields on a dem-run chute: in a steady flow the shear-to-normal stress ratio is tan(theta)
# (momentum balance of a uniform layer), and sigma_zz is the weight of the material above.
source "$(dirname "$0")/lib.sh"
$BIN/dem-run --scenario chute --lx 8 --ly 7 --lz 14 --height 6 --theta 24 --tc 0.02 --seed 3 \
  --t-end 100 --frame-interval 1 -q -o "$TMP/chute.h5" || not_ok "chute run"
# Kernel width 0.5 d (cut off at 1.5 d): at the window's lowest point, z = 2.5, the default
# 1 d (cut off at 3 d) reaches below the base, where the bulk's stress ends in boundary forces,
# and biased sigma_zz there low by ~5 % against ~2 % at z = 3.5 (measured in five runs with
# different list-build moments, 2026-12-17); at 0.5 d the profile of the ratio is flat.
$BIN/cg-fields "$TMP/chute.h5" --species 0 --t-min 30 --w 0.5 -q -o "$TMP/z.h5" || not_ok "cg-fields"
check "steady chute: sigma_xz/sigma_zz = tan(theta) and sigma_zz = weight above, in the bulk" $PY - "$TMP/z.h5" <<'PY'
import sys, math, h5py, numpy as np
f = h5py.File(sys.argv[1], 'r')
z = f['axes/z'][:]
F = lambda n: f['fields/' + n][:]
h = f['attributes'].attrs['flow_height']
th = f['attributes'].attrs['theta']
rho_p = f['attributes'].attrs['rho_p']
bulk = (z > 2.5) & (z < h - 2.0)          # away from the base layering and the free surface
mu = np.sum(F('sigma_xz')[bulk]) / np.sum(F('sigma_zz')[bulk])
print('h = %.2f, bulk friction %.4f, tan(theta) %.4f' % (h, mu, math.tan(th)))
# Tolerance: 70 time units of a 400-sphere flow leave about 1 % of noise in the stress ratio
# (measured: 0.3 % off after 120 units), and a flow still slowly accelerating shifts it by
# (dv/dt)/(g cos theta); 4 %.
assert abs(mu / math.tan(th) - 1) < 0.04, mu
# sigma_zz(z) = g_z * integral_z^inf rho dz': the weight of the material above (coarse-grained
# with the same kernel).
rho = F('rho'); gz = math.cos(th)
dz = z[1] - z[0]
above = gz * np.cumsum(rho[::-1])[::-1] * dz
ratio = F('sigma_zz')[bulk] / above[bulk]
err = F('sigma_zz_error')[bulk] / above[bulk]
print('sigma_zz / weight above: %.3f .. %.3f (95 %% intervals up to %.3f)' % (ratio.min(), ratio.max(), err.max()))
# Instantaneous contact forces include the flow's vertical breathing (total force = weight +
# M dV_z/dt), which averages out only slowly: within the block-averaged 95 % interval of
# sigma_zz, plus 1 % for the kernel's smoothing of the weight profile.
assert np.all(np.abs(ratio - 1) < err + 0.01), (ratio, err)
PY
finish
