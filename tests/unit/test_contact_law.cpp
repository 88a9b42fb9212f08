// Analytic tests of the contact law's scalar kernel (lib/contact_law.hpp, docs/physics.md):
// the pair coefficients from (t_c, r_c), the normal spring-dashpot, the Cundall-Strack spring
// (stick, slip, projection onto the tangent plane) and the energy terms.
//
// Tolerances: the library and this file are compiled with -O3 -march=native, under which GCC
// fuses a * b + c into one fused multiply-add where it likes (-ffp-contract=fast), so the kernel
// and the reference expressions here may round one step differently even when written alike.
// Where a value is a short sum of products, the tolerance is a few units in the last place
// (eps = 2.2e-16) of the largest term of the sum, which bounds those roundings; the cases
// where the result is exact (products with exact zeros, the same products in the same order)
// are checked for equality and say why.
#include "contact_law.hpp"
#include "materials.hpp"
#include "units.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

using namespace gs;

namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();

struct V {
  double x = 0, y = 0, z = 0;
};
double dotv(const V& a, const V& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
double normv(const V& a) { return std::sqrt(dotv(a, a)); }

// One kernel evaluation on vectors; xi is updated in place like the engine's spring.
ContactResult eval(const PairCoefficients& c, double delta, const V& n, const V& vdisp, const V& vnow, double dt,
                   V& xi) {
  return contact_kernel(c, delta, n.x, n.y, n.z, vdisp.x, vdisp.y, vdisp.z, vnow.x, vnow.y, vnow.z, dt, xi.x, xi.y,
                        xi.z);
}

V ft_of(const ContactResult& r) { return {r.ftx, r.fty, r.ftz}; }
V fn_of(const ContactResult& r) { return {r.fnx, r.fny, r.fnz}; }

// Two unit bulk spheres (m_r = 1/2) with the paper's defaults but a longer t_c and a larger
// r_c, so that the numbers are of moderate size.
PairParams params() {
  PairParams p;
  p.tc = 0.02;
  p.rc = 0.5;
  p.mu = 0.4;
  p.kt_over_kn = 2.0 / 7.0;
  p.gt_over_gn = 1.0;
  return p;
}
constexpr double kMr = 0.5;
constexpr double kDt = 1e-4;

PairCoefficients coeffs(const PairParams& p = params()) { return pair_coefficients(PairConstants::from(p), kMr); }

}  // namespace

TEST(ContactLaw, CoefficientsFromCollisionTimeAndRestitution) {
  const PairParams p = params();
  const PairCoefficients c = coeffs(p);
  const double lnr = std::log(p.rc);
  const double kn = kMr * (kPi * kPi + lnr * lnr) / (p.tc * p.tc);
  const double gn = -2.0 * kMr * lnr / p.tc;
  // Same operations as PairConstants::from and the multiplication by m_r, associated
  // differently (m_r first here, last there): each of the ~4 roundings is half an ulp.
  EXPECT_NEAR(c.kn, kn, 4 * kEps * kn);
  EXPECT_NEAR(c.gn, gn, 4 * kEps * gn);
  // k_t and gamma_t are one more multiplication each: one more half ulp.
  EXPECT_NEAR(c.kt, p.kt_over_kn * kn, 6 * kEps * c.kt);
  EXPECT_NEAR(c.gt, p.gt_over_gn * gn, 6 * kEps * c.gt);
  // mu is copied.
  EXPECT_EQ(c.mu, p.mu);
  EXPECT_GT(c.gn, 0.0);  // r_c < 1: damped
}

TEST(ContactLaw, HeadOnNormalForceIsSpringPlusDashpot) {
  const PairCoefficients c = coeffs();
  const V n{0, 0, 1};
  const double delta = 1e-3, v = 0.7;
  const V vrel{0, 0, -v};  // i approaches j (n points from j to i): v_n = -v
  V xi;
  const ContactResult r = eval(c, delta, n, vrel, vrel, kDt, xi);
  const double expect = c.kn * delta - c.gn * -v;
  // Two products and a subtraction, possibly fused: 2 ulps of the larger term.
  EXPECT_NEAR(r.fn_mag, expect, 2 * kEps * std::fmax(c.kn * delta, c.gn * v));
  EXPECT_GT(r.fn_mag, c.kn * delta);  // approach: the dashpot pushes apart too
  // The force is fn_mag n, and along an axis the products with 0 and 1 are exact.
  EXPECT_EQ(r.fnx, 0.0);
  EXPECT_EQ(r.fny, 0.0);
  EXPECT_EQ(r.fnz, r.fn_mag);
  // Same products in the same order as the kernel (gn v_n v_n; v_n = -v exactly here):
  // no addition to fuse, so bitwise equal.
  EXPECT_EQ(r.dissipation_power, c.gn * -v * -v);
  // Elastic energy with no spring: k_n delta^2 / 2, same products in the same order + 0.
  EXPECT_EQ(r.elastic, 0.5 * c.kn * delta * delta);
}

TEST(ContactLaw, PurelyNormalMotionHasNoTangentialForce) {
  const PairCoefficients c = coeffs();
  const double delta = 2e-3;
  {
    // Along an axis: every tangential quantity is a sum of products with exact zeros.
    const V n{0, 0, 1};
    const V vrel{0, 0, -0.3};
    V xi;
    const ContactResult r = eval(c, delta, n, vrel, vrel, kDt, xi);
    EXPECT_EQ(r.ftx, 0.0);
    EXPECT_EQ(r.fty, 0.0);
    EXPECT_EQ(r.ftz, 0.0);
    EXPECT_EQ(xi.x, 0.0);
    EXPECT_EQ(xi.y, 0.0);
    EXPECT_EQ(xi.z, 0.0);
    EXPECT_EQ(r.tangential_loss, 0.0);
    EXPECT_FALSE(r.sliding);
  }
  {
    // An oblique normal (exact components 1/3, 2/3, 2/3 rounded): v - (v.n) n cancels to
    // round-off of the normal velocity, a few ulps of |v|; the force to gt times that.
    const V n{1.0 / 3.0, 2.0 / 3.0, 2.0 / 3.0};
    const double v = 0.3;
    const V vrel{-v * n.x, -v * n.y, -v * n.z};
    V xi;
    const ContactResult r = eval(c, delta, n, vrel, vrel, kDt, xi);
    EXPECT_LE(normv(ft_of(r)), 8 * kEps * (c.gt * v + c.kt * v * kDt));
    EXPECT_LE(normv(xi), 8 * kEps * v * kDt);
    EXPECT_FALSE(r.sliding);
    // The normal force is along n: |f_n| = |fn_mag| to the rounding of n's length (~1 ulp).
    EXPECT_NEAR(normv(fn_of(r)), std::fabs(r.fn_mag), 4 * kEps * std::fabs(r.fn_mag));
  }
}

TEST(ContactLaw, StuckContactSpringGrowsByTheStepDisplacement) {
  const PairCoefficients c = coeffs();
  const V n{0, 0, 1};
  const double delta = 1e-3;
  // The spring moves with the displacement velocity, the dashpot sees the "now" velocity:
  // make them differ to check that each is used where it belongs.
  const V vdisp{0.02, -0.01, 0};
  const V vnow{0.025, -0.012, 0};
  const V xi0{1e-5, 2e-6, 0};
  V xi = xi0;
  const ContactResult r = eval(c, delta, n, vdisp, vnow, kDt, xi);
  ASSERT_FALSE(r.sliding);  // |f_t| ~ 0.9 << mu f_n ~ 5.2 (the numbers are chosen so)
  // xi = xi0 + vt dt: one multiply-add (possibly fused) per component: 1 ulp of the terms.
  EXPECT_NEAR(xi.x, xi0.x + vdisp.x * kDt, 2 * kEps * (std::fabs(xi0.x) + std::fabs(vdisp.x * kDt)));
  EXPECT_NEAR(xi.y, xi0.y + vdisp.y * kDt, 2 * kEps * (std::fabs(xi0.y) + std::fabs(vdisp.y * kDt)));
  EXPECT_EQ(xi.z, 0.0);  // products with n's zero components: exact
  // f_t = -k_t xi - gamma_t v_t with the kernel's new xi: two products and a subtraction
  // each, possibly fused: 2 ulps of the larger term.
  const double tx = 2 * kEps * (c.kt * std::fabs(xi.x) + c.gt * std::fabs(vnow.x));
  const double ty = 2 * kEps * (c.kt * std::fabs(xi.y) + c.gt * std::fabs(vnow.y));
  EXPECT_NEAR(r.ftx, -c.kt * xi.x - c.gt * vnow.x, tx);
  EXPECT_NEAR(r.fty, -c.kt * xi.y - c.gt * vnow.y, ty);
  EXPECT_EQ(r.ftz, 0.0);
  // Stored energy: k_n delta^2/2 + k_t |xi|^2/2; a short sum of positive terms: 4 ulps.
  const double el = 0.5 * c.kn * delta * delta + 0.5 * c.kt * dotv(xi, xi);
  EXPECT_NEAR(r.elastic, el, 4 * kEps * el);
}

TEST(ContactLaw, SlidingForceIsAtTheCoulombLimitAndSpringIsReset) {
  const PairCoefficients c = coeffs();
  // An oblique normal, and a fast tangential slip with a spring already near the limit.
  const double s = 0.6, co = 0.8;  // n = (0, 0.6, 0.8): unit to an ulp
  const V n{0, s, co};
  const V t1{1, 0, 0}, t2{0, co, -s};  // tangent plane
  const double delta = 1e-3;
  const V vnow{0.5 * t1.x + 0.3 * t2.x - 0.1 * n.x, 0.5 * t1.y + 0.3 * t2.y - 0.1 * n.y,
               0.5 * t1.z + 0.3 * t2.z - 0.1 * n.z};
  const V vdisp = vnow;
  V xi{2e-3, 0, 0};  // k_t xi ~ 7.4 > mu f_n ~ 6.6: sliding whatever the slip
  const ContactResult r = eval(c, delta, n, vdisp, vnow, kDt, xi);
  ASSERT_TRUE(r.sliding);
  const V ft = ft_of(r);
  const double limit = c.mu * std::fabs(r.fn_mag);
  // |f_t| = mu |f_n|: the truncation scales by limit / sqrt(|f_t|^2) (a division, a square
  // root, a product per component), and |f_t| is recomputed here (another sum and sqrt):
  // together a few ulps.
  EXPECT_NEAR(normv(ft), limit, 6 * kEps * limit);
  // The reset spring reproduces the truncated force: -k_t xi - gamma_t v_t = f_t, with v_t
  // the tangential part of vnow.  Rebuilding f_t from xi cancels the dashpot term against the
  // spring term, so the error is some ulps of the larger of them, not of f_t.
  const double vn = dotv(vnow, n);
  const V vt{vnow.x - vn * n.x, vnow.y - vn * n.y, vnow.z - vn * n.z};
  const double scale = c.kt * normv(xi) + c.gt * normv(vt) + normv(ft);
  EXPECT_NEAR(-c.kt * xi.x - c.gt * vt.x, ft.x, 8 * kEps * scale);
  EXPECT_NEAR(-c.kt * xi.y - c.gt * vt.y, ft.y, 8 * kEps * scale);
  EXPECT_NEAR(-c.kt * xi.z - c.gt * vt.z, ft.z, 8 * kEps * scale);
  // The reset spring stays in the tangent plane (f_t and v_t are in it): round-off of |xi|.
  EXPECT_NEAR(dotv(xi, n), 0.0, 8 * kEps * normv(xi));
}

TEST(ContactLaw, OldSpringIsProjectedOntoTheNewTangentPlane) {
  const PairCoefficients c = coeffs();
  const double delta = 1e-3;
  const V zero;
  {
    // Along an axis the projection is exact: the normal component is removed, the rest kept.
    const V n{0, 0, 1};
    V xi{3e-4, -1e-4, 5e-4};
    const ContactResult r = eval(c, delta, n, zero, zero, kDt, xi);
    ASSERT_FALSE(r.sliding);
    EXPECT_EQ(xi.x, 3e-4);
    EXPECT_EQ(xi.y, -1e-4);
    EXPECT_EQ(xi.z, 0.0);
    // Without motion the force is the projected spring's alone: -k_t xi, a product each.
    EXPECT_EQ(r.ftx, xi.x * -c.kt);
    EXPECT_EQ(r.fty, xi.y * -c.kt);
    EXPECT_EQ(r.ftz, 0.0);
    // Without motion nothing is lost: the work is 0 and the stored tangential energy is that
    // of the projected spring before and after.  Not bitwise 0: the kernel's two energy sums
    // are written alike but GCC fuses them differently (measured 3e-21 here), so a few ulps
    // of the stored energy.
    const double e_t = 0.5 * c.kt * dotv(xi, xi);
    EXPECT_NEAR(r.tangential_loss, 0.0, 4 * kEps * e_t);
  }
  {
    // Oblique: the old spring is a tangential part plus a normal part along the new n.
    const V n{1.0 / 3.0, 2.0 / 3.0, 2.0 / 3.0};
    const V tang{2.0 / 3.0, 1.0 / 3.0, -2.0 / 3.0};  // orthogonal to n
    const double a = 4e-4, b = 3e-4;
    V xi{a * tang.x + b * n.x, a * tang.y + b * n.y, a * tang.z + b * n.z};
    const ContactResult r = eval(c, delta, n, zero, zero, kDt, xi);
    ASSERT_FALSE(r.sliding);
    // The normal part is gone and the tangential part kept, to round-off of |xi| (~ a few
    // ulps: n and tang are rounded thirds, and the projection is a dot and three products).
    const double tol = 8 * kEps * (a + b);
    EXPECT_NEAR(dotv(xi, n), 0.0, tol);
    EXPECT_NEAR(xi.x, a * tang.x, tol);
    EXPECT_NEAR(xi.y, a * tang.y, tol);
    EXPECT_NEAR(xi.z, a * tang.z, tol);
    // The spring force is tangential as well.
    EXPECT_NEAR(dotv(ft_of(r), n), 0.0, c.kt * tol);
  }
}

TEST(ContactLaw, TangentialLossIsWorkLessStoredEnergy) {
  const PairCoefficients c = coeffs();
  const V n{0, 0, 1};
  const double delta = 1e-3;
  {
    // Stuck, v_disp = v_now = v_t along x, old spring xi0 along x: f_t = -k_t xi - g_t v_t with
    // xi = xi0 + v_t dt, so  -f_t v_t dt - (E_t_new - E_t_old) = g_t v_t^2 dt + k_t v_t^2 dt^2 / 2.
    const double vt = 0.01, x0 = 5e-5;
    const V vrel{vt, 0, 0};
    V xi{x0, 0, 0};
    const double e_old = 0.5 * c.kt * x0 * x0;
    const ContactResult r = eval(c, delta, n, vrel, vrel, kDt, xi);
    ASSERT_FALSE(r.sliding);
    const double e_new = 0.5 * c.kt * xi.x * xi.x;
    const double work = -r.ftx * vt * kDt;
    // The definition, term by term: the terms are large against their difference, so a few
    // ulps of the largest term.
    const double tol = 8 * kEps * (std::fabs(work) + e_old + e_new);
    EXPECT_NEAR(r.tangential_loss, work - (e_new - e_old), tol);
    // The analytic value (xi0 cancels), to the same tolerance.
    EXPECT_NEAR(r.tangential_loss, c.gt * vt * vt * kDt + 0.5 * c.kt * vt * vt * kDt * kDt, tol);
    EXPECT_GT(r.tangential_loss, 0.0);  // the analytic value (3.5e-7) is far above the tolerance (~2e-20)
  }
  {
    // Sliding while the spring is stretched further: the truncation relaxes the spring
    // (E_t_new < E_t_old) while the force works against the slip, so the step dissipates.
    const double vt = 0.05, x0 = 2e-3;
    const V vrel{vt, 0, 0};
    V xi{x0, 0, 0};
    const double e_old = 0.5 * c.kt * x0 * x0;
    const ContactResult r = eval(c, delta, n, vrel, vrel, kDt, xi);
    ASSERT_TRUE(r.sliding);
    const double e_new = 0.5 * c.kt * xi.x * xi.x;
    EXPECT_LT(e_new, e_old);
    const double work = -r.ftx * vt * kDt;
    const double tol = 8 * kEps * (std::fabs(work) + e_old + e_new);
    EXPECT_NEAR(r.tangential_loss, work - (e_new - e_old), tol);
    EXPECT_GE(r.tangential_loss, 0.0);
    EXPECT_GT(r.tangential_loss, work);  // the spring's released energy is lost too
  }
}

TEST(ContactLaw, AttractiveEndOfADampedContactIsKept) {
  const PairCoefficients c = coeffs();
  const V n{0, 0, 1};
  const double delta = 1e-5, v = 1.0;  // almost no overlap, separating fast: v_n = +v
  const V vrel{0, 0, v};
  V xi;
  const ContactResult r = eval(c, delta, n, vrel, vrel, kDt, xi);
  const double expect = c.kn * delta - c.gn * v;
  ASSERT_LT(expect, 0.0);  // the dashpot outweighs the spring
  // Kept, not clipped at 0: 2 ulps of the larger term as for the head-on case.
  EXPECT_NEAR(r.fn_mag, expect, 2 * kEps * std::fmax(c.kn * delta, c.gn * v));
  EXPECT_LT(r.fnz, 0.0);  // the force on i points towards j
  EXPECT_EQ(r.fnz, r.fn_mag);
  // The Coulomb limit uses |f_n|: a spring within mu |f_n| sticks.
  V xi2{0.5 * c.mu * std::fabs(expect) / c.kt, 0, 0};
  const ContactResult r2 = eval(c, delta, n, vrel, vrel, kDt, xi2);
  EXPECT_FALSE(r2.sliding);
}

TEST(ContactLaw, ZeroTangentialStiffnessLeavesTheSpringFinite) {
  // k_t = 0: the kernel computes -1/k_t = -inf for every lane and must not let it reach the
  // spring (the reset is selected away), so xi stays as advanced.
  PairParams p = params();
  p.kt_over_kn = 0;
  const PairCoefficients c = coeffs(p);
  ASSERT_EQ(c.kt, 0.0);
  const V n{0, 0, 1};
  const V vrel{5.0, 0, -0.1};  // the dashpot alone exceeds mu f_n: sliding
  V xi;
  const ContactResult r = eval(c, 1e-3, n, vrel, vrel, kDt, xi);
  ASSERT_TRUE(r.sliding);
  EXPECT_TRUE(std::isfinite(xi.x) && std::isfinite(xi.y) && std::isfinite(xi.z));
  EXPECT_TRUE(std::isfinite(r.tangential_loss));
  EXPECT_NEAR(normv(ft_of(r)), c.mu * std::fabs(r.fn_mag), 6 * kEps * c.mu * std::fabs(r.fn_mag));
}
