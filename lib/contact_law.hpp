#pragma once
/// @file contact_law.hpp
/// The contact force law as a small stateless kernel: linear spring-dashpot normal force and
/// a Cundall-Strack tangential spring with Coulomb truncation.  Stiffness and damping are set
/// per pair from the species pair's (t_c, r_c) and the pair's reduced mass, so that every pair
/// collides in t_c with restitution r_c (docs/physics.md).
#include "materials.hpp"
#include "units.hpp"

#include <cmath>
#include <vector>

namespace gs {

/// Per species pair constants from which a pair's coefficients follow by one multiplication
/// with its reduced mass: k_n = m_r (pi^2 + ln^2 r_c) / t_c^2, gamma_n = -2 m_r ln(r_c) / t_c.
struct PairConstants {
  double kn_per_mass = 0;
  double gn_per_mass = 0;
  double kt_over_kn = 0;
  double gt_over_gn = 0;
  double mu = 0;

  static PairConstants from(const PairParams& p) {
    const double lnr = std::log(p.rc);
    PairConstants c;
    c.kn_per_mass = (kPi * kPi + lnr * lnr) / (p.tc * p.tc);
    c.gn_per_mass = -2.0 * lnr / p.tc;
    c.kt_over_kn = p.kt_over_kn;
    c.gt_over_gn = p.gt_over_gn;
    c.mu = p.mu;
    return c;
  }
};

/// The table of PairConstants for all species pairs.
struct ContactTable {
  int n = 0;
  std::vector<PairConstants> c;
  explicit ContactTable(const Materials& m = {}) : n(m.size()) {
    c.reserve(m.pair.size());
    for (const PairParams& p : m.pair) c.push_back(PairConstants::from(p));
  }
  const PairConstants& of(int a, int b) const { return c[static_cast<size_t>(a) * n + b]; }
};

/// Reduced mass from inverse masses (0 for a fixed particle, which counts as infinite mass).
inline double reduced_mass(double inv_mi, double inv_mj) { return 1.0 / (inv_mi + inv_mj); }

/// A pair's coefficients: the PairConstants times its reduced mass.
struct PairCoefficients {
  double kn;  ///< normal stiffness k_n
  double gn;  ///< normal damping gamma_n
  double kt;  ///< tangential stiffness k_t
  double gt;  ///< tangential damping gamma_t
  double mu;  ///< Coulomb friction coefficient
};

/// The coefficients of a pair of reduced mass m_r from the PairConstants fields, passed one
/// by one so that the vectorized contact loop (engine.cpp) can load them from a flat table.
[[gnu::always_inline]] inline PairCoefficients pair_coefficients(double kn_per_mass, double gn_per_mass,
                                                                 double kt_over_kn, double gt_over_gn,
                                                                 double mu, double m_r) {
  PairCoefficients c;
  c.kn = kn_per_mass * m_r;
  c.gn = gn_per_mass * m_r;
  c.kt = kt_over_kn * c.kn;
  c.gt = gt_over_gn * c.gn;
  c.mu = mu;
  return c;
}

/// The coefficients of a pair of reduced mass m_r.
inline PairCoefficients pair_coefficients(const PairConstants& pc, double m_r) {
  return pair_coefficients(pc.kn_per_mass, pc.gn_per_mass, pc.kt_over_kn, pc.gt_over_gn, pc.mu, m_r);
}

/// Result of one contact evaluation, in scalars (the kernel runs inside a loop vectorized
/// across contacts, where every value is one lane of a vector register).
struct ContactResult {
  double fnx, fny, fnz;      ///< normal force on i, fn_mag n
  double ftx, fty, ftz;      ///< tangential force on i
  double fn_mag;             ///< signed normal force magnitude along n (negative: attractive end of a damped contact)
  double elastic;            ///< stored energy k_n delta^2/2 + k_t |xi|^2/2
  double dissipation_power;  ///< rate of energy loss in the normal dashpot, g_n v_n^2
  double tangential_loss;    ///< energy lost this step by the tangential dashpot and sliding
  bool sliding;              ///< the tangential force was truncated at mu |f_n|
};

/// Linear spring-dashpot with Cundall-Strack friction: the one definition of the contact law.
///
/// n = (nx, ny, nz) is the unit normal from j to i; delta > 0 is the overlap.  `vd` is the
/// relative velocity of the contact points that moves the tangential spring over this step
/// (the half-step velocity, exact for the step's displacement); `vw` is the relative velocity
/// at the time of the positions, used by the dashpots (see docs/physics.md, "consistent
/// velocity Verlet").  The spring xi = (xix, xiy, xiz) is updated in place: first projected
/// onto the current tangent plane (the contact rotates by a tiny angle per step, so the length
/// lost is of second order in it; LAMMPS and MercuryDPM do the same), then advanced by the
/// step's tangential displacement, then truncated at the Coulomb limit mu |f_n|.
/// The attractive part at the end of a damped contact is kept (the contact ends when the
/// overlap returns to zero), so the analytic t_c and r_c hold exactly.
///
/// Written in scalars and without branches (selects only) so that Engine::compute_forces's
/// contact_block, which calls it inside `#pragma omp simd`, vectorizes across contacts; it must
/// be inlined there (always_inline) for that.  The order of the floating-point operations is
/// part of the results (bitwise reproducibility against the golden files): reordering any
/// expression here changes the simulations by round-off.
[[gnu::always_inline]] inline ContactResult contact_kernel(const PairCoefficients& c, double delta, double nx,
                                                           double ny, double nz, double vdx, double vdy, double vdz,
                                                           double vwx, double vwy, double vwz, double dt,
                                                           double& xix, double& xiy, double& xiz) {
  ContactResult out;
  const double kn = c.kn, gn = c.gn, kt = c.kt, gt = c.gt;
  // Normal and tangential parts of the dashpots' velocity and of the spring's displacement velocity.
  const double vn = vwx * nx + vwy * ny + vwz * nz;
  const double vtx = vwx - nx * vn, vty = vwy - ny * vn, vtz = vwz - nz * vn;
  const double vdn = vdx * nx + vdy * ny + vdz * nz;
  const double vtdx = vdx - nx * vdn, vtdy = vdy - ny * vdn, vtdz = vdz - nz * vdn;
  // Keep the spring in the tangent plane as the contact rotates.
  double hx = xix, hy = xiy, hz = xiz;
  const double hn = hx * nx + hy * ny + hz * nz;
  hx -= nx * hn; hy -= ny * hn; hz -= nz * hn;
  const double e_t_old = 0.5 * kt * (hx * hx + hy * hy + hz * hz);
  hx += vtdx * dt; hy += vtdy * dt; hz += vtdz * dt;

  out.fn_mag = kn * delta - gn * vn;
  out.fnx = nx * out.fn_mag; out.fny = ny * out.fn_mag; out.fnz = nz * out.fn_mag;
  double ftx = hx * -kt - vtx * gt, fty = hy * -kt - vty * gt, ftz = hz * -kt - vtz * gt;
  const double ft2 = ftx * ftx + fty * fty + ftz * ftz;
  const double limit = c.mu * std::fabs(out.fn_mag);
  out.sliding = ft2 > limit * limit;
  // Computed for every lane and selected: a stuck lane's (possibly infinite) sc is discarded.
  const double sc = limit / std::sqrt(ft2);
  ftx = out.sliding ? ftx * sc : ftx;
  fty = out.sliding ? fty * sc : fty;
  ftz = out.sliding ? ftz * sc : ftz;
  // The spring holds what the truncated force needs beyond the dashpot part.
  const bool reset = out.sliding && kt > 0;
  const double m1kt = -1.0 / kt;
  hx = reset ? (ftx + vtx * gt) * m1kt : hx;
  hy = reset ? (fty + vty * gt) * m1kt : hy;
  hz = reset ? (ftz + vtz * gt) * m1kt : hz;
  out.ftx = ftx; out.fty = fty; out.ftz = ftz;
  out.dissipation_power = gn * vn * vn;
  // Work of the tangential force on the step's tangential displacement, less what the spring
  // stored: the tangential dashpot's and the sliding's share of the step.
  const double e_t_new = 0.5 * kt * (hx * hx + hy * hy + hz * hz);
  out.tangential_loss = -(ftx * vtdx + fty * vtdy + ftz * vtdz) * dt - (e_t_new - e_t_old);
  out.elastic = 0.5 * kn * delta * delta + e_t_new;
  xix = hx; xiy = hy; xiz = hz;
  return out;
}

}  // namespace gs
