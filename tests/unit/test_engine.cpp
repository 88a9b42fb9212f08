// Analytic physics tests of the DEM engine (lib/engine.hpp): binary collisions, friction,
// energy and momentum, springs, and static friction at large size ratios.
#include "engine.hpp"
#include "errors.hpp"
#include "units.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <random>

using namespace gs;

namespace {

struct Scene {
  StaticData st;
  Frame f;
  int add(double r, Vec3 x, Vec3 v = {}, bool fixed = false, int species = 0, double k = 0, double anchor = 0) {
    const double m = kPaperDensity * sphere_volume(r);
    st.particles.add(static_cast<int64_t>(st.particles.size()), r, m, species, fixed, k, anchor);
    f.position.push_back(x);
    f.velocity.push_back(v);
    f.omega.push_back({});
    return static_cast<int>(st.particles.size()) - 1;
  }
};

Scene make_setup(double tc, double rc, double mu, Box box, Vec3 g, double dt) {
  Scene s;
  PairParams p;
  p.tc = tc;
  p.rc = rc;
  p.mu = mu;
  s.st.materials.add("bulk", kPaperDensity, p);
  s.st.setup.box = box;
  s.st.setup.gravity = g;
  s.st.setup.dt = dt;
  return s;
}

Box open_box(double half) {
  Box b;
  b.lo = {-half, -half, -half};
  b.hi = {half, half, half};
  b.periodic[0] = b.periodic[1] = b.periodic[2] = false;
  return b;
}

struct Collision {
  double duration;
  double restitution;
};

/// Head-on collision along x of particle 0 (moving at 1) with particle 1, starting `gap`
/// apart; the duration is found from the overlap's zero crossings, interpolated between steps.
Collision collide(double r0, double r1, bool fixed1, double rc, double dt_factor, double gap) {
  const double tc = 0.005;
  Scene s = make_setup(tc, rc, 0.0, open_box(20), {0, 0, 0}, tc / dt_factor);
  s.add(r0, {-(r0 + gap), 0, 0}, {1.0, 0, 0});
  s.add(r1, {r1, 0, 0}, {}, fixed1);
  EngineParams ep;
  Engine e(s.st, s.f, ep);
  const double dt = s.st.setup.dt;
  auto overlap = [&] { return r0 + r1 - norm(e.position()[1] - e.position()[0]); };
  auto vrel = [&] { return e.velocity()[0].x - e.velocity()[1].x; };
  const double v_in = vrel();
  double prev = overlap(), t_start = -1, t_end = -1;
  for (int step = 0; step < 100000 && t_end < 0; ++step) {
    e.run(1);
    const double now = overlap();
    const double t = e.time();
    if (t_start < 0 && prev <= 0 && now > 0) t_start = (t - dt) + dt * (-prev) / (now - prev);
    if (t_start >= 0 && prev > 0 && now <= 0) t_end = (t - dt) + dt * prev / (prev - now);
    prev = now;
  }
  // Velocities change only in contact, so after separation they are final.
  return {t_end - t_start, -vrel() / v_in};
}

}  // namespace

// The linear dashpot keeps its attractive end (the contact ends when the overlap returns to
// zero), so the force jumps from -gamma_n v_out to 0 when the contact opens.  A step resolves
// that instant only to within dt, which bounds the restitution error by the impulse of one
// step of that force: |dr/r| <= gamma_n dt / m_r = 2 |ln r_c| dt / t_c (9 % at r_c = 0.1,
// dt = t_c/50; 0.4 % at r_c = 0.9).  Where the step falls is a matter of phase, so each
// case is run for 16 initial gaps spread over one step and the worst and mean errors are
// checked; both must shrink in proportion to dt.  The duration is interpolated between steps
// and converges at second order.
TEST(BinaryCollision, DurationAndRestitutionConvergeForAllPairs) {
  struct Case { double r0, r1; bool fixed1; };
  const Case cases[] = {{0.5, 0.5, false}, {0.5, 1.6, false}, {0.5, 0.425, true}};
  const int phases = 16;
  for (double rc : {0.1, 0.9}) {
    for (const Case& c : cases) {
      double prev_mean_r = 1e9, prev_max_t = 1e9;
      for (double factor : {50.0, 100.0, 200.0}) {
        const double dt = 0.005 / factor;
        double max_t = 0, max_r = 0, mean_r = 0, mean_t = 0;
        for (int k = 0; k < phases; ++k) {
          const Collision col = collide(c.r0, c.r1, c.fixed1, rc, factor, 1e-3 + dt * (k + 0.5) / phases);
          const double et = std::fabs(col.duration / 0.005 - 1), er = std::fabs(col.restitution / rc - 1);
          max_t = std::max(max_t, et);
          max_r = std::max(max_r, er);
          mean_t += et / phases;
          mean_r += er / phases;
        }
        const double bound_r = 2 * std::fabs(std::log(rc)) * dt / 0.005;
        // Restitution: within the one-step bound plus the second-order part (pi dt/t_c)^2.
        EXPECT_LT(max_r, 1.05 * bound_r + std::pow(kPi / factor, 2)) << "rc=" << rc << " r1=" << c.r1 << " tc/" << factor;
        // Duration: second order, (pi dt / t_c)^2 ~ 0.4 % at t_c/50, with a factor 2 of slack.
        EXPECT_LT(max_t, 2 * std::pow(kPi / factor, 2)) << "rc=" << rc << " r1=" << c.r1 << " tc/" << factor;
        // Halving dt halves the mean restitution error (first order) and at least halves the
        // duration error; 0.7 leaves room for the phase sampling.
        EXPECT_LT(mean_r, 0.7 * prev_mean_r + 1e-6);
        EXPECT_LT(max_t, 0.7 * prev_max_t + 1e-7);
        prev_mean_r = mean_r;
        prev_max_t = max_t;
        std::printf("collision r_c=%.1f r=%.3g vs %.3g%s dt=t_c/%3.0f: duration err max %.1e mean %.1e; "
                    "restitution err max %.1e mean %.1e (bound %.1e)\n",
                    rc, c.r0, c.r1, c.fixed1 ? " fixed" : "", factor, max_t, mean_t, max_r, mean_r, bound_r);
      }
    }
  }
}

// A sphere launched without spin on a locally flat floor (the top of a fixed sphere of radius
// 10^4) slides with deceleration mu g until v = omega r, then rolls at 5/7 of its initial speed.
TEST(Friction, SlidingDeceleratesAtMuGAndRollsAtFiveSevenths) {
  const double mu = 0.5, R = 1e4, r = 0.5, v0 = 1.0;
  Box b = open_box(2 * R);
  Scene s = make_setup(0.005, 0.1, mu, b, {0, 0, -1}, 0.005 / 50);
  // Resting on the floor at its static overlap m g / k_n (so no bounce), moving along x.
  const double m = kPaperDensity * sphere_volume(r);
  const PairConstants pc = PairConstants::from(s.st.materials.of(0, 0));
  const double delta0 = m * 1.0 / (pc.kn_per_mass * m);
  s.add(r, {0, 0, r - delta0}, {v0, 0, 0});
  s.add(R, {0, 0, -R}, {}, true);
  Engine e(s.st, s.f, EngineParams{});
  const double dt = s.st.setup.dt;
  // Sample the velocity at t = 0.1 and 0.3 (well inside the sliding phase, t_slide = 2 v0/(7 mu g) = 0.571).
  double v_a = 0, v_b = 0, t_roll = -1, v_roll = 0;
  for (int step = 1; step <= 20000; ++step) {
    e.run(1);
    const double t = e.time();
    const double vx = e.velocity()[0].x, slip = vx - e.angular_velocity()[0].y * r;
    if (std::fabs(t - 0.1) < 0.5 * dt) v_a = vx;
    if (std::fabs(t - 0.3) < 0.5 * dt) v_b = vx;
    if (t_roll < 0 && slip < 1e-3 * v0) { t_roll = t; v_roll = vx; }
  }
  const double decel = (v_a - v_b) / 0.2;
  std::printf("sliding: deceleration %.6f (mu g = %.6f), rolling from t = %.4f (theory %.4f) at v = %.6f (5/7 v0 = %.6f)\n",
              decel, mu, t_roll, 2 * v0 / (7 * mu), v_roll, 5.0 / 7.0 * v0);
  // The floor is curved by x^2/(2R) ~ 1e-5 over the run and the normal force oscillates slightly
  // around m g as the contact settles: 0.5 % covers both.
  EXPECT_NEAR(decel, mu * 1.0, 0.005 * mu);
  // Rolling is detected when the slip falls below 1e-3 v0; the spring's elastic stage at the
  // transition shifts it by a few t_c.
  EXPECT_NEAR(v_roll, 5.0 / 7.0 * v0, 0.005 * v0);
  EXPECT_NEAR(t_roll, 2 * v0 / (7 * mu), 0.01);
  // Then it keeps rolling at that speed (no rolling resistance in this model).
  EXPECT_NEAR(e.velocity()[0].x, 5.0 / 7.0 * v0, 0.005 * v0);
}

// Oblique impact on a fixed flat floor with a large tangential speed: the contact slides
// throughout, so the tangential impulse is mu times the normal one:
// dv_t = mu (1 + r_c) v_n and d omega = (5/2) dv_t / r.
TEST(Friction, ObliqueSlidingImpactTakesMuTimesTheNormalImpulse) {
  const double mu = 0.3, rc = 0.9, r = 0.5, R = 1e4, vn = 1.0, vt = 5.0;
  Scene s = make_setup(0.005, rc, mu, open_box(2 * R), {0, 0, 0}, 0.005 / 200);
  s.add(r, {0, 0, r + 1e-4}, {vt, 0, -vn});
  s.add(R, {0, 0, -R}, {}, true);
  Engine e(s.st, s.f, EngineParams{});
  e.run(4000);  // 0.025 time units: the contact (t_c = 0.005) is long over
  const Vec3 v = e.velocity()[0], w = e.angular_velocity()[0];
  const double dvt = vt - v.x;
  std::printf("oblique: e_n = %.5f, dv_t = %.5f (mu (1+r) v_n = %.5f), omega_y r = %.5f (5/2 dv_t = %.5f)\n",
              v.z / vn, dvt, mu * (1 + rc) * vn, w.y * r, 2.5 * dvt);
  EXPECT_NEAR(v.z / vn, rc, 2e-3);  // restitution at dt = t_c/200, bound 2|ln r| dt/t_c = 1e-3
  // The Coulomb limit uses |f_n|, so the small attractive tail adds friction impulse too: it is
  // at most the one-step impulse bound above times mu, 1e-3 relative.
  EXPECT_NEAR(dvt, mu * (1 + rc) * vn, 3e-3 * mu * (1 + rc) * vn);
  // The lever arm is r - delta/2 (the contact point), so omega r falls short of 5/2 dv_t by
  // about delta_max / (2 r) ~ v_n t_c / (2 pi r) = 1.6e-3.
  EXPECT_NEAR(w.y * r, 2.5 * dvt, 2e-3 * 2.5 * dvt);
}

namespace {
Scene periodic_gas(int n, double rc, double mu, unsigned seed, double L) {
  Box b;
  b.lo = {0, 0, 0};
  b.hi = {L, L, L};
  b.periodic[0] = b.periodic[1] = b.periodic[2] = true;
  Scene s = make_setup(0.005, rc, mu, b, {0, 0, 0}, 0.005 / 50);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1), vel(-1, 1);
  int placed = 0;
  while (placed < n) {
    const double r = 0.4 + 0.2 * u(rng);
    const Vec3 x{L * u(rng), L * u(rng), L * u(rng)};
    bool ok = true;
    for (size_t k = 0; k < s.f.position.size(); ++k)
      if (norm(b.minimum_image(x - s.f.position[k])) < r + s.st.particles.radius[k] + 0.01) ok = false;
    if (!ok) continue;
    s.add(r, x, {vel(rng), vel(rng), vel(rng)});
    s.f.omega.back() = {vel(rng), vel(rng), vel(rng)};
    ++placed;
  }
  return s;
}
double total_energy(const Engine& e) {
  const Diagnostics d = e.diagnostics();
  return d.kinetic + d.rotational + d.elastic;
}
}  // namespace

// r_c = 1 and no friction: nothing dissipates.  Velocity Verlet is symplectic, so the energy
// oscillates during contacts by O((pi dt/t_c)^2) of the contact energy and does not drift.
TEST(Conservation, ElasticGasConservesEnergyOver1e5Steps) {
  Scene s = periodic_gas(30, 1.0, 0.0, 7, 6.0);
  Engine e(s.st, s.f, EngineParams{});
  e.run(1, true);
  const double e0 = total_energy(e);
  double worst = 0;
  for (int k = 0; k < 100; ++k) {
    e.run(1000, true);
    worst = std::max(worst, std::fabs(total_energy(e) / e0 - 1));
  }
  std::printf("elastic gas: worst relative energy error over 1e5 steps %.2e\n", worst);
  // (pi/50)^2 = 4e-3 of the energy in contacts, which is a small fraction of the total.
  EXPECT_LT(worst, 1e-3);
}

// Fully periodic, no gravity, frictional and damped: total momentum stays what it was, to
// rounding (each pair adds +F and -F; the sums round differently, ~1e-16 per term).
TEST(Conservation, MomentumIsConservedInAPeriodicBox) {
  Scene s = periodic_gas(30, 0.1, 0.5, 11, 6.0);
  Engine e(s.st, s.f, EngineParams{});
  const Vec3 p0 = e.diagnostics().momentum;
  e.run(20000);
  const Vec3 p1 = e.diagnostics().momentum;
  double scale = 0;
  for (size_t i = 0; i < e.size(); ++i) scale += s.st.particles.mass[i] * norm(s.f.velocity[i]);
  std::printf("momentum drift %.2e of sum |m v| = %.3f\n", norm(p1 - p0), scale);
  EXPECT_LT(norm(p1 - p0), 1e-12 * scale);
}

// Wrapping lands in [lo, hi) and leaves what it returns unchanged, also where lo + s rounds up
// to hi (lo = -0.3, x = -0.3000000000000001: s = L - 2 ulp, and -0.3 + s rounds to 0.7): a
// rebuild must not store a position that the next wrap moves a box length away.
TEST(Frames, WrappingLandsInsideTheBoxAndKeepsWhatItReturns) {
  for (const double lo : {-0.3, 0.3}) {
    Box b;
    b.lo = {lo, 0, 0};
    b.hi = {0.7, 1, 1};
    std::vector<double> xs = {0.7, 1.7, -1.3, 0.5, std::nextafter(0.7, 0.0)};
    double x = lo;
    for (int ulps = 1; ulps <= 4; ++ulps) xs.push_back(x = std::nextafter(x, -1.0));
    for (double xk : xs) {
      const Vec3 w = b.wrap({xk, 0.5, 0.5});
      EXPECT_GE(w.x, b.lo.x) << lo << " " << xk;
      EXPECT_LT(w.x, b.hi.x) << lo << " " << xk;
      EXPECT_EQ(b.wrap(w), w) << lo << " " << xk;
    }
    EXPECT_EQ(b.wrap({0.5, 0.5, 0.5}).x, 0.5) << "a coordinate inside is kept to the bit";
  }
}

// A frame taken between list builds (a wide skin: no build for the whole run) holds every
// position inside the periodic box, although particles crossed its faces since the last
// build; so it is a valid initial state again, which restarts at exactly those positions.
TEST(Frames, AFrameBetweenListBuildsIsInsideThePeriodicBoxAndRestarts) {
  Scene s = periodic_gas(30, 0.5, 0.5, 5, 6.0);
  EngineParams p;
  p.neighbor.skin = 3.0;
  Engine e(s.st, s.f, p);
  const size_t builds = e.neighbors().builds();
  e.run(3000);  // |v| ~ 1 for 0.3 time units: many of the 30 cross a face
  ASSERT_EQ(e.neighbors().builds(), builds) << "premise: no list build in the run";
  const Frame f = e.frame();
  const Box& b = s.st.setup.box;
  size_t crossed = 0;
  const std::vector<Vec3> raw = e.position();
  for (size_t i = 0; i < f.position.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      EXPECT_GE(f.position[i][k], b.lo[k]);
      EXPECT_LT(f.position[i][k], b.hi[k]);
    }
    crossed += raw[i] != f.position[i] ? 1 : 0;
    // the same point: moved by whole box lengths, which round by ~1 ulp of L = 6 (9e-16)
    EXPECT_LT(norm(b.minimum_image(raw[i] - f.position[i])), 1e-14);
  }
  EXPECT_GT(crossed, 0u) << "premise: some particle left the box since the last build";
  std::unique_ptr<Engine> again;
  ASSERT_NO_THROW(again = std::make_unique<Engine>(s.st, f, p));
  EXPECT_EQ(again->position(), f.position);
}

// Energy budget: kinetic + rotational + elastic + dissipated - work of external forces is
// constant.  The dissipation is integrated from the dashpot and sliding power
// (trapezoidal), so the budget closes to the integration error, not by construction.
TEST(Conservation, EnergyBudgetCloses) {
  Scene s = periodic_gas(30, 0.5, 0.5, 5, 6.0);
  s.st.setup.gravity = {0, 0, 0};
  Engine e(s.st, s.f, EngineParams{});
  e.run(1, true);
  auto budget = [&] {
    const Diagnostics d = e.diagnostics();
    return d.kinetic + d.rotational + d.elastic + d.dissipated - d.work_external;
  };
  const double b0 = budget(), e0 = total_energy(e);
  e.run(20000, true);
  const Diagnostics d = e.diagnostics();
  std::printf("energy budget: dissipated %.4f of %.4f, budget residual %.2e\n", d.dissipated, e0, budget() - b0);
  EXPECT_GT(d.dissipated, 0.1 * e0);
  // Sliding contacts are integrated to first order in dt: 2 % of the dissipated energy.
  EXPECT_LT(std::fabs(budget() - b0), 0.02 * d.dissipated);
}

// A free particle on a vertical spring under gravity oscillates about z_anchor - m g / k; its
// time average over many periods sits there.  With k = inf the height is held exactly and the
// constraint force carries the weight.
TEST(Springs, SettlesAtAnchorMinusWeightOverK) {
  Box b = open_box(10);
  Scene s = make_setup(0.005, 0.1, 0.5, b, {0, 0, -1}, 1e-4);
  const double k = 20;
  s.add(0.5, {0, 0, 1}, {0.3, 0, 0}, false, 0, k, 1.0);
  s.add(0.5, {3, 0, 2}, {0.3, 0, 0}, false, 0, std::numeric_limits<double>::infinity(), 2.0);
  Engine e(s.st, s.f, EngineParams{});
  const double m = s.st.particles.mass[0];
  double zsum = 0;
  const int n = 200000;  // 20 time units, 14 periods of 2 pi sqrt(m/k) = 1.40
  for (int i = 0; i < n; ++i) {
    e.run(1);
    zsum += e.position()[0].z;
  }
  const double zeq = 1.0 - m * 1.0 / k;
  // Amplitude m g / k = 0.05; a partial period in the average leaves at most
  // amplitude * period / (pi T) = 0.05 * 1.4 / (pi * 20) = 1.1e-3.
  EXPECT_NEAR(zsum / n, zeq, 1.2e-3);
  EXPECT_EQ(e.position()[1].z, 2.0);
  EXPECT_EQ(e.velocity()[1].z, 0.0);
  EXPECT_NEAR(e.spring_force(1), m * 1.0, 1e-12);
  EXPECT_NEAR(e.position()[1].x, 3 + 0.3 * e.time(), 1e-9);  // free in x
}

namespace {
/// A large sphere (diameter S) on four small free spheres in a square, on a flat fixed floor,
/// under gravity with static friction.  Returns the large sphere's displacement and the
/// largest angular speed over [t_settle, t_settle + t_watch].
std::pair<double, double> rest_on_small(double S, VerletVariant variant) {
  const double R = 1e4;
  Scene s = make_setup(0.005, 0.1, 0.5, open_box(2 * R), {0, 0, -1}, 0.005 / 50);
  const double r = 0.5;
  for (int a : {-1, 1})
    for (int c : {-1, 1}) s.add(r, {a * 0.5, c * 0.5, r});
  const double big = 0.5 * S;
  const double h = std::sqrt((big + r) * (big + r) - 0.5);
  const int ib = s.add(big, {0, 0, r + h});
  s.add(R, {0, 0, -R}, {}, true);
  EngineParams ep;
  ep.variant = variant;
  Engine e(s.st, s.f, ep);
  // 40 time units to settle: the heavy sphere's bounce on the small ones is damped by
  // dashpots sized for the small ones' mass (damping ratio ~0.02 at S = 10, decay time ~1.5).
  e.run(400000);
  const Vec3 x0 = e.position()[ib];
  double wmax = 0;
  for (int k = 0; k < 200; ++k) {
    e.run(1000);  // 20 more time units in all
    for (int i = 0; i < 5; ++i) wmax = std::max(wmax, norm(e.angular_velocity()[i]));
  }
  return {norm(e.position()[ib] - x0), wmax};
}
}  // namespace

// With the consistent scheme a large sphere resting on small ones stays at rest (no creep,
// no spin-up) at S = 3.2 and 10.  The standard half-step scheme is printed for comparison.
TEST(LargeSizeRatio, StaticFrictionHoldsALargeSphereAtRest) {
  for (double S : {3.2, 10.0}) {
    const auto c = rest_on_small(S, VerletVariant::consistent);
    const auto st = rest_on_small(S, VerletVariant::standard);
    std::printf("S = %.1f: consistent drift %.2e, max |omega| %.2e; standard drift %.2e, max |omega| %.2e\n", S,
                c.first, c.second, st.first, st.second);
    // At rest the remaining motion is rounding-level: 1e-9 is far above rounding (1e-16 * 20
    // time units / dt ~ 1e-11) and far below any creep that would matter (d = 1).
    EXPECT_LT(c.first, 1e-9) << "S = " << S;
    EXPECT_LT(c.second, 1e-8) << "S = " << S;
  }
}

TEST(Validation, RefusesBadStates) {
  Scene s = make_setup(0.005, 0.1, 0.5, open_box(5), {0, 0, -1}, 1e-4);
  s.add(0.5, {0, 0, 0});
  s.add(0.5, {0.8, 0, 0});  // overlap 0.2 = 40 % of the radius
  EXPECT_THROW(Engine(s.st, s.f, EngineParams{}), PhysicsError);
  s.f.position[1] = {1.5, 0, 0};
  EXPECT_NO_THROW(Engine(s.st, s.f, EngineParams{}));
  s.f.position[1] = {6, 0, 0};  // outside
  EXPECT_THROW(Engine(s.st, s.f, EngineParams{}), PhysicsError);
  s.f.position[1] = {1.5, 0, 0};
  s.f.velocity[1].x = std::nan("");
  EXPECT_THROW(Engine(s.st, s.f, EngineParams{}), PhysicsError);
  s.f.velocity[1].x = 0;
  s.st.materials.pair[0].tc = 0;
  EXPECT_THROW(Engine(s.st, s.f, EngineParams{}), UsageError);
  s.st.materials.pair[0].tc = 0.005;
  s.st.materials.pair[0].rc = 1.5;
  EXPECT_THROW(Engine(s.st, s.f, EngineParams{}), UsageError);
}
