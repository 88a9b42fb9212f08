// The time-tiled step loop of the engine (Engine::run with tile_steps > 1): its slabs, and that
// it computes what the one-step-at-a-time loop computes.
#include "engine.hpp"
#include "units.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <random>
#include <set>
#include <utility>

using namespace gs;

namespace {

struct Scene {
  StaticData st;
  Frame f;
  void add(double r, Vec3 x, Vec3 v, bool fixed) {
    const double m = kPaperDensity * sphere_volume(r);
    st.particles.add(static_cast<int64_t>(st.particles.size()), r, m, 0, fixed, 0, 0);
    f.position.push_back(x);
    f.velocity.push_back(v);
    f.omega.push_back({});
  }
};

/// The bulk material of these scenes (t_c = 0.005, r_c = 0.5, mu = 0.5).
void add_bulk_material(Scene& s) {
  PairParams p;
  p.tc = 0.005;
  p.rc = 0.5;
  p.mu = 0.5;
  s.st.materials.add("bulk", kPaperDensity, p);
}

/// A bed periodic in x and y on a fixed base: a jittered lattice of bulk spheres (d = 0.9 to
/// 1.1), nx x ny x nz sites, falling under gravity, with one sphere of d = 3 among them (its
/// row holds partners below it).  The default is a column deep enough for ~15 slabs.
Scene column(unsigned seed, int nx = 6, int ny = 6, int nz = 20) {
  Scene s;
  add_bulk_material(s);
  const double a = 1.12;
  Box& b = s.st.setup.box;
  b.lo = {0, 0, 0};
  b.hi = {nx * a, ny * a, 2 * nz * a};
  b.periodic[0] = b.periodic[1] = true;
  b.periodic[2] = false;
  s.st.setup.gravity = {2, 0, -9.81};
  s.st.setup.dt = 1e-4;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int ix = 0; ix < nx; ++ix)
    for (int iy = 0; iy < ny; ++iy) s.add(0.45, {(ix + 0.5) * a, (iy + 0.5) * a, 0.45}, {}, true);
  const Vec3 big{(nx / 2) * a, (ny / 2) * a, std::min(9.5, nz / 2.0) * a};
  s.add(1.5, big, {}, false);
  for (int iz = 1; iz < nz; ++iz)
    for (int ix = 0; ix < nx; ++ix)
      for (int iy = 0; iy < ny; ++iy) {
        const Vec3 x{(ix + 0.5) * a + 0.03 * u(rng), (iy + 0.5) * a + 0.03 * u(rng), 0.45 + iz * a + 0.03 * u(rng)};
        if (norm(x - big) < 1.5 + 0.55 + 0.05) continue;
        s.add(0.5 + 0.05 * u(rng), x, {0.5 * u(rng), 0.5 * u(rng), 0.5 * u(rng)}, false);
      }
  return s;
}

/// A long shallow bed: x more than twice the bed's height, so the slabs are x folded at the
/// periodic seam (Engine::sweeps_folded_x).
Scene long_bed(unsigned seed) { return column(seed, 30, 6, 7); }

EngineParams params(int threads, int tiles, double skin) {
  EngineParams p;
  p.threads = threads;
  p.tile_steps = tiles;
  p.neighbor.skin = skin;
  return p;
}

/// The scene after 10 000 steps (1 time unit): fallen into contact, still moving.
Frame settled(const Scene& scene) {
  Engine e(scene.st, scene.f, params(1, 1, 0.1));
  e.run(10000, true);
  return e.frame();
}
Frame settled() { return settled(column(3)); }

void expect_same_state(const Engine& a, const Engine& b) {
  EXPECT_EQ(a.position(), b.position());
  EXPECT_EQ(a.velocity(), b.velocity());
  EXPECT_EQ(a.angular_velocity(), b.angular_velocity());
  EXPECT_EQ(a.force(), b.force());
  EXPECT_EQ(a.torque(), b.torque());
}

}  // namespace

namespace {

// Every pair of the list joins a slab to itself or to the next one up, and a pair stored
// with its partner below (the large sphere's row) stays inside one slab: what lets a tile
// advance slab q to step t + 1 as soon as slabs q - 1, q and q + 1 reached step t.
void expect_slab_invariant(Engine& e) {
  for (int round = 0; round < 2; ++round) {
    const std::vector<size_t>& sl = e.slabs();
    ASSERT_GE(sl.size(), 8u) << "the scene should give several slabs";
    ASSERT_EQ(sl.front(), 0u);
    ASSERT_EQ(sl.back(), e.size());
    std::vector<size_t> slab_of(e.size());
    for (size_t q = 0; q + 1 < sl.size(); ++q) {
      ASSERT_LT(sl[q], sl[q + 1]);
      for (size_t i = sl[q]; i < sl[q + 1]; ++i) slab_of[i] = q;
    }
    const NeighborList& nl = e.neighbors();
    size_t back = 0;
    for (size_t i = 0; i < e.size(); ++i)
      for (size_t k = nl.begin(i); k < nl.end(i); ++k) {
        const size_t j = static_cast<size_t>(nl.j(k));
        if (j < i) {
          ++back;
          EXPECT_EQ(slab_of[j], slab_of[i]) << "back pair " << i << " " << j;
        } else {
          EXPECT_LE(slab_of[j], slab_of[i] + 1) << "pair " << i << " " << j;
        }
      }
    EXPECT_GT(back, 0u) << "the large sphere's row should hold partners below it";
    e.run(2000);  // rebuilt lists, new slabs
  }
}

}  // namespace

TEST(Tiles, PairsJoinOnlyASlabAndTheNextAndBackPairsStayInTheirSlab) {
  const Frame start = settled();
  Scene s = column(3);
  Engine e(s.st, start, params(1, 8, 0.1));
  EXPECT_FALSE(e.sweeps_folded_x()) << "a column taller than wide is swept in z";
  expect_slab_invariant(e);
}

// A bed more than twice as long as it is high is swept along x folded at the seam: a layer is
// the two sheets at the same distance either side of it, so the pairs still form one chain of
// slabs, and more of them than the bed's height gives.
TEST(Tiles, ALongBedIsSweptInXFoldedAtTheSeamWithTheSameSlabChain) {
  Scene s = long_bed(5);
  const Frame start = settled(s);
  Engine e(s.st, start, params(1, 8, 0.1));
  EXPECT_TRUE(e.sweeps_folded_x());
  // Measured: 16 slabs over the half length of 16.8 (about one interaction range each); the
  // same bed swept in z gives 5.  Without the fold the seam's pairs would join the first
  // layer to the last and leave 2.
  EXPECT_GE(e.slabs().size() - 1, 11u);
  expect_slab_invariant(e);
  EXPECT_TRUE(e.sweeps_folded_x()) << "still folded after the rebuilds";
}

// One thread: a tile sums each particle's forces in row order, as the one-step loop does, so
// while neither rebuilds its list (a wide skin) the two give the same state to the bit, and
// record the same contacts in the same order.  Only the energy sums are added in another order.
namespace {
void expect_tiles_match_step_loop(const Scene& s, const Frame& start) {
  Engine steps(s.st, start, params(1, 1, 0.5));
  Engine tiles(s.st, start, params(1, 8, 0.5));
  const size_t b0 = steps.neighbors().builds(), b1 = tiles.neighbors().builds();
  steps.run(101, true);
  tiles.run(101, true);
  ASSERT_EQ(steps.neighbors().builds(), b0) << "premise: no rebuild in the window";
  ASSERT_EQ(tiles.neighbors().builds(), b1) << "premise: no rebuild in the window";
  EXPECT_GT(tiles.contacts_per_particle(), 1.0);
  EXPECT_EQ(steps.tiles_run(), 0u);
  EXPECT_GT(tiles.tiles_run(), 10u) << "the tiled engine should have run in tiles";
  expect_same_state(steps, tiles);
  const ContactList a = steps.frame().contacts, b = tiles.frame().contacts;
  EXPECT_EQ(a.i, b.i);
  EXPECT_EQ(a.j, b.j);
  EXPECT_EQ(a.force_normal, b.force_normal);
  EXPECT_EQ(a.spring, b.spring);
  const Diagnostics da = steps.diagnostics(), db = tiles.diagnostics();
  // Sums of ~200 steps of ~3000 terms in another order: relative rounding ~1e-13.
  EXPECT_NEAR(db.dissipated, da.dissipated, 1e-10 * std::fabs(da.dissipated));
  EXPECT_NEAR(db.work_external, da.work_external, 1e-10 * std::fabs(da.work_external));
  EXPECT_EQ(tiles.late_rebuilds(), 0u);
}
}  // namespace

TEST(Tiles, OneThreadTilesGiveTheStepLoopsStateBitForBit) { expect_tiles_match_step_loop(column(3), settled()); }

TEST(Tiles, OneThreadTilesGiveTheStepLoopsStateBitForBitFoldedInX) {
  const Scene s = long_bed(5);
  expect_tiles_match_step_loop(s, settled(s));
}

// Two threads: two wavefronts meet at a slab boundary that follows the threads' speeds within
// a range of slabs fixed by the slabs' costs.  A slab in that range sums its own pairs and the
// slab below's apart, whichever thread formed them; thread 0's slabs below it add the slab
// below's first, thread 1's above it their own first.  So the results do not depend on where
// in the range the boundary is.
namespace {
void expect_split_independent(const Scene& s, const Frame& start) {
  // Thread 1 fixed at 0.8 and 1.25 times thread 0's speed (inside the range), at a fifth and
  // at 1000 times (clamped to its ends), and the split that follows the measured speeds.
  const double speeds[] = {0.8, 1.25, 0.2, 1000, 0};
  std::vector<std::unique_ptr<Engine>> runs;
  for (double v : speeds) {
    EngineParams p = params(2, 8, 0.1);
    p.thread1_speed = v;
    runs.push_back(std::make_unique<Engine>(s.st, start, p));
  }
  const Engine& a = *runs[0];
  const auto [lo, hi] = a.split_range();
  std::printf("slabs %zu, range %zu-%zu, splits %zu, %zu, %zu, %zu\n", a.slabs().size() - 1, lo, hi, a.tile_split(),
              runs[1]->tile_split(), runs[2]->tile_split(), runs[3]->tile_split());
  ASSERT_GE(hi, lo + 2) << "premise: the range should span several slabs (the splits compared below)";
  EXPECT_GE(a.tile_split(), runs[1]->tile_split()) << "a faster thread 1 should not get fewer slabs";
  EXPECT_EQ(runs[2]->tile_split(), hi) << "a slow thread 1 should get the range's last slab";
  EXPECT_EQ(runs[3]->tile_split(), lo) << "a very fast thread 1 should get the range's first slab";
  const size_t b0 = a.neighbors().builds();
  for (auto& e : runs) e->run(1000, true);
  EXPECT_GT(a.neighbors().builds(), b0 + 2) << "the window should include rebuilds";
  EXPECT_GT(a.contacts_per_particle(), 1.0);
  for (size_t k = 1; k < runs.size(); ++k) {
    SCOPED_TRACE("thread 1 speed " + std::to_string(speeds[k]));
    const Engine& b = *runs[k];
    EXPECT_GT(b.tiles_run(), 100u);
    expect_same_state(a, b);
    EXPECT_EQ(a.diagnostics().dissipated, b.diagnostics().dissipated);
    EXPECT_EQ(a.frame().contacts.i, b.frame().contacts.i);
    EXPECT_EQ(b.late_rebuilds(), 0u);
  }
}
}  // namespace

TEST(Tiles, TwoThreadsGiveTheSameBitsWhereverTheSlabsAreSplit) { expect_split_independent(column(3), settled()); }

TEST(Tiles, TwoThreadsGiveTheSameBitsWhereverTheSlabsAreSplitFoldedInX) {
  const Scene s = long_bed(5);
  expect_split_independent(s, settled(s));
}

// A recorded step (each written frame has one) is a serial step that sums the forces as the
// two threads' tiles do, slab by slab in each thread's order, so recording every 50 steps
// leaves the state of a run that records only its last step unchanged, to the bit.  A wide
// skin keeps the list from being rebuilt at different moments in the two runs.
TEST(Tiles, TwoThreadsRecordedStepsLeaveTheTrajectoryUnchanged) {
  const Frame start = settled();
  Scene s = column(3);
  Engine once(s.st, start, params(2, 8, 0.5)), often(s.st, start, params(2, 8, 0.5));
  const size_t b0 = once.neighbors().builds(), b1 = often.neighbors().builds();
  once.run(200, true);
  for (int k = 0; k < 4; ++k) often.run(50, true);
  ASSERT_EQ(once.neighbors().builds(), b0) << "premise: no rebuild in the window";
  ASSERT_EQ(often.neighbors().builds(), b1) << "premise: no rebuild in the window";
  const auto [lo, hi] = once.split_range();
  ASSERT_LT(hi + 1, once.slabs().size() - 1) << "premise: slabs above the range, summed in thread 1's order";
  ASSERT_GT(lo, 1u) << "premise: slabs below the range, summed in thread 0's order";
  EXPECT_GT(often.tiles_run(), 20u);
  expect_same_state(once, often);
  EXPECT_EQ(once.frame().contacts.force_normal, often.frame().contacts.force_normal);
  // The contacts are recorded in row order, as one thread records them (the states differ in
  // the last bits only, so the same pairs touch).
  Engine one(s.st, start, params(1, 8, 0.5));
  one.run(200, true);
  EXPECT_EQ(one.frame().contacts.i, once.frame().contacts.i);
  EXPECT_EQ(one.frame().contacts.j, once.frame().contacts.j);
}

// A thread that waits at the boundary may start the next tile's far slabs, when the look-ahead
// clears the next tile to run on the same list.  Those slabs are done with the current tile and
// are the thread's whatever the split, so the results are those of waiting idle, to the bit.
// Mode 2 fills at every wait as far as allowed, whatever the timing, so this test does not
// depend on which thread happened to wait; mode 3 fills one step at every wait, so that tiles
// begin part way into a position the last one started, and thread 0 sums the pairs at the
// boundary as early as it can (modes 0-2 at the end of each position when thread 1 is late).
TEST(Tiles, TwoThreadsStartingTheNextTileWhileWaitingGiveTheSameBits) {
  Scene s = column(3, 6, 6, 30);  // deeper: slabs outside the split range on both sides
  const Frame deep = settled(s);
  std::vector<std::unique_ptr<Engine>> runs;
  for (int mode : {0, 1, 2, 2, 3}) {
    EngineParams p = params(2, 8, 0.1);
    p.fill_ahead = mode;
    // The last run moves the split between the ends of its range at every tile, so that the
    // next tile's started slabs must be the thread's under either split.
    if (runs.size() >= 3) p.thread1_speed = -1;
    runs.push_back(std::make_unique<Engine>(s.st, deep, p));
  }
  const size_t b0 = runs[0]->neighbors().builds();
  for (auto& e : runs) e->run(1000, true);
  EXPECT_GT(runs[0]->neighbors().builds(), b0 + 2) << "the window should include rebuilds";
  const auto [lo, hi] = runs[2]->split_range();
  std::printf("slabs %zu, range %zu-%zu, filled by mode 2: %zu, %zu; by mode 1: %zu, %zu\n",
              runs[2]->slabs().size() - 1, lo, hi, runs[2]->filled_positions(0), runs[2]->filled_positions(1),
              runs[1]->filled_positions(0), runs[1]->filled_positions(1));
  EXPECT_EQ(runs[0]->filled_positions(0) + runs[0]->filled_positions(1), 0u);
  EXPECT_GT(runs[2]->filled_positions(0), 100u) << "thread 0 should have started next tiles";
  EXPECT_GT(runs[2]->filled_positions(1), 100u) << "thread 1 should have started next tiles";
  std::printf("mode 3: tiles begun part way into a position: %zu, %zu\n", runs[4]->tiles_begun_midway(0),
              runs[4]->tiles_begun_midway(1));
  // Thread 0's far slabs here are few (the next tile's positions up to split_lo - 2 = 1, three
  // slab steps), and it finishes them; thread 1's reach further, so its tiles begin midway.
  EXPECT_GT(runs[4]->tiles_begun_midway(1), 20u) << "thread 1 should have begun tiles part way";
  for (size_t k = 1; k < runs.size(); ++k) {
    SCOPED_TRACE("fill mode " + std::to_string(k));
    expect_same_state(*runs[0], *runs[k]);
    EXPECT_EQ(runs[0]->diagnostics().dissipated, runs[k]->diagnostics().dissipated);
    EXPECT_EQ(runs[0]->diagnostics().work_external, runs[k]->diagnostics().work_external);
    EXPECT_EQ(runs[0]->neighbors().builds(), runs[k]->neighbors().builds());
    EXPECT_EQ(runs[k]->late_rebuilds(), 0u);
  }
}

// Two threads against one: the same physics, summed in another order.  The states start
// 1 ulp apart and the difference grows with the packing's chaos; after 1000 steps it was
// ~1e-13 in positions.  A pair missing or counted twice for one step would move a sphere by
// ~F dt^2 / m ~ 1e-8 at once and far more after 1000 steps, so 1e-9 separates the two.
TEST(Tiles, TwoThreadsAgreeWithOneToRounding) {
  const Frame start = settled();
  Scene s = column(3);
  Engine one(s.st, start, params(1, 8, 0.1));
  Engine two(s.st, start, params(2, 8, 0.1));
  one.run(1000);
  two.run(1000);
  EXPECT_GT(one.tiles_run(), 100u);
  EXPECT_GT(two.tiles_run(), 100u);
  const std::vector<Vec3> x1 = one.position(), x2 = two.position();
  double worst = 0;
  for (size_t i = 0; i < x1.size(); ++i) worst = std::max(worst, norm(s.st.setup.box.minimum_image(x1[i] - x2[i])));
  std::printf("1 vs 2 threads after 1000 steps: largest position difference %.2e\n", worst);
  EXPECT_LT(worst, 1e-9);
  EXPECT_NEAR(two.diagnostics().kinetic, one.diagnostics().kinetic, 1e-9 * one.diagnostics().kinetic);
}

// Tiles against single steps over a longer run with rebuilds at different moments (a tile
// rebuilds up to a tile early): the same flow, and the energy budget closes the same way.
TEST(Tiles, TheEnergyBudgetClosesAsInTheStepLoop) {
  const Frame start = settled();
  Scene s = column(3);
  auto budget = [](const Engine& e) {
    const Diagnostics d = e.diagnostics();
    return d.kinetic + d.rotational + d.elastic + d.dissipated - d.work_external;
  };
  double residual[2];
  for (int k = 0; k < 2; ++k) {
    Engine e(s.st, start, params(1, k == 0 ? 1 : 8, 0.1));
    e.run(1, true);
    const double b0 = budget(e);
    e.run(4000, true);
    EXPECT_EQ(e.tiles_run() > 0, k == 1);
    residual[k] = std::fabs(budget(e) - b0) / e.diagnostics().dissipated;
    EXPECT_EQ(e.late_rebuilds(), 0u);
  }
  std::printf("energy budget residual / dissipated: steps %.2e, tiles %.2e\n", residual[0], residual[1]);
  // As Conservation.EnergyBudgetCloses: sliding is integrated to first order in dt (~2 %).
  EXPECT_LT(residual[1], 0.02);
  EXPECT_NEAR(residual[1], residual[0], 1e-3);
}

// The list's skin test runs in a frame that follows the particles' velocity profile, sheared
// with height (Engine::fit_list_frame), which neither a uniform translation nor a shear can
// fool: a bed pushed to slide at 3 d/t over its fixed base (both in one: a shear across the
// base and a slide above it) still has every overlapping pair in its list, checked against all
// pairs by brute force after every three tiles (pairs within 1e-9 of touching are left out:
// rounding may put them on either side), and every 20th check after a recorded step.  One
// thread and two, in tiles of 8 steps and untiled; with two threads in tiles, the split at the
// ends of its range in turn and the next tile started at every wait (fill modes 2 and 3), so
// that both tile parities, the positions done ahead, tiles begun midway and the boundary's
// pairs summed early and late are tested.  The lab frame's test, for comparison, must build
// the list clearly more often, and a uniform frame more often than the sheared one (measured:
// 71 and 34 against 30 builds in tiles, 48 against 25 untiled).  With the tiles' skin tests switched off the brute-force check fails after 175
// steps, so it does see a stale list.
TEST(Tiles, ABedSlidingOverItsBaseKeepsEveryTouchingPairInItsList) {
  const Scene s = column(3);
  Frame start = settled();
  const ParticleTable& pt = s.st.particles;
  for (size_t i = 0; i < start.velocity.size(); ++i)
    if (!pt.fixed[i]) start.velocity[i].x += 3;
  const Box& box = s.st.setup.box;
  struct Case { int threads, tiles; bool moving, sheared; int fill; };
  const Case cases[] = {{1, 8, true, true, 1},  {1, 8, false, false, 1}, {1, 1, true, true, 1}, {1, 1, false, false, 1},
                        {2, 8, true, true, 2},  {2, 1, true, true, 1},   {1, 8, true, false, 1}, {2, 8, true, true, 3}};
  const size_t nc = sizeof(cases) / sizeof(cases[0]);
  size_t builds[nc];
  for (size_t c = 0; c < nc; ++c) {
    const Case& k = cases[c];
    const char* frame = !k.moving ? "lab" : k.sheared ? "sheared" : "uniform";
    SCOPED_TRACE(std::to_string(k.threads) + " threads, tiles of " + std::to_string(k.tiles) + ", " + frame +
                 " frame, fill mode " + std::to_string(k.fill));
    EngineParams p = params(k.threads, k.tiles, 0.1);
    p.moving_list_frame = k.moving;
    p.sheared_list_frame = k.sheared;
    p.fill_ahead = k.fill;
    if (k.threads == 2 && k.tiles > 1) p.thread1_speed = -1;
    Engine e(s.st, start, p);
    const size_t b0 = e.neighbors().builds();
    size_t checked = 0, touching = 0;
    for (int n = 0; n < 80; ++n) {
      e.run(25, n % 20 == 19);  // 25 steps: three tiles and one step, or a recorded step
      const std::vector<Vec3> x = e.position();
      size_t missing = 0;
      for (size_t i = 0; i < x.size(); ++i)
        for (size_t j = i + 1; j < x.size(); ++j) {
          if (pt.fixed[i] && pt.fixed[j]) continue;
          const double gap = norm(box.minimum_image(x[i] - x[j])) - pt.radius[i] - pt.radius[j];
          if (gap > -1e-9) continue;
          ++touching;
          if (!e.listed(i, j)) ++missing;
        }
      ASSERT_EQ(missing, 0u) << "touching pairs not in the list after " << 25 * (n + 1) << " steps";
      ++checked;
    }
    builds[c] = e.neighbors().builds() - b0;
    std::printf("%d thread(s), tiles of %d, %s frame: %zu list builds in 2000 steps, %.1f touching pairs per check\n",
                k.threads, k.tiles, frame, builds[c],
                static_cast<double>(touching) / static_cast<double>(checked));
    EXPECT_GT(touching, 500 * checked) << "premise: a bed in contact";
    if (k.tiles > 1) {
      EXPECT_GT(e.tiles_run(), 200u);
    }
    if (k.threads == 2 && k.tiles > 1) {
      EXPECT_GT(e.filled_positions(0) + e.filled_positions(1), 100u);
    }
    EXPECT_EQ(e.late_rebuilds(), 0u);
  }
  EXPECT_LT(builds[0], 0.7 * builds[1]) << "the moving frame should save builds (tiles)";
  EXPECT_LT(builds[2], 0.7 * builds[3]) << "the moving frame should save builds (untiled)";
  EXPECT_LT(builds[0], builds[6]) << "the sheared frame should save builds over a uniform one";
}

// A tile's look-ahead trusts that no particle doubles its speed within the tile.  In a bed at
// rest without gravity, a sphere set down at rest overlapping the top sphere by 0.02 is thrown
// off faster than that (the look-ahead sees nothing coming).  With a skin of 0.02 and tiles of
// 64 steps it is beyond half the skin at the first tile's end: that counts as a late rebuild,
// and the next tile starts with a rebuild.
TEST(Tiles, ASphereThrownBeyondTheSkinWithinATileCountsAsALateRebuild) {
  Scene s = column(3);
  s.st.setup.gravity = {0, 0, 0};
  Frame start = s.f;
  for (Vec3& v : start.velocity) v = {};
  size_t top = 0;
  for (size_t i = 0; i < start.position.size(); ++i)
    if (start.position[i].z > start.position[top].z) top = i;
  const double r = 0.45;
  const Vec3 x = start.position[top] + Vec3{0, 0, s.st.particles.radius[top] + r - 0.02};
  s.add(r, x, {}, false);
  start.position.push_back(x);
  start.velocity.push_back({});
  start.omega.push_back({});
  Engine e(s.st, start, params(1, 64, 0.02));
  const size_t b0 = e.neighbors().builds();
  e.run(64);
  ASSERT_EQ(e.tiles_run(), 1u) << "premise: one tile";
  EXPECT_EQ(e.neighbors().builds(), b0) << "premise: the look-ahead saw nothing coming";
  const double moved = norm(e.position().back() - x);
  std::printf("the thrown sphere moved %.4f in the tile\n", moved);
  ASSERT_GT(moved, 0.011) << "premise: beyond half the skin";
  EXPECT_EQ(e.late_rebuilds(), 1u);
  e.run(8);
  EXPECT_EQ(e.neighbors().builds(), b0 + 1) << "the next tile should start with a rebuild";
  EXPECT_EQ(e.late_rebuilds(), 1u);
}

namespace {
/// Spheres (d = 0.9) on a lattice of spacing 1.3 without gravity, periodic in x and y, each
/// moving at v_x = 0.1 z: a plain shear flow in which no two ever touch (layers 1.3 apart
/// slide past each other; spheres in a layer move together), so it stays exactly that.
Scene shear_lattice(int layers) {
  Scene s;
  add_bulk_material(s);
  const double a = 1.3;
  const int n = 6;
  Box& b = s.st.setup.box;
  b.lo = {0, 0, 0};
  b.hi = {n * a, n * a, (layers + 1) * a};
  b.periodic[0] = b.periodic[1] = true;
  b.periodic[2] = false;
  s.st.setup.gravity = {0, 0, 0};
  s.st.setup.dt = 1e-4;
  for (int iz = 0; iz < layers; ++iz)
    for (int ix = 0; ix < n; ++ix)
      for (int iy = 0; iy < n; ++iy) {
        const Vec3 x{(ix + 0.5) * a, (iy + 0.5) * a, (iz + 0.5) * a};
        s.add(0.45, x, {0.1 * x.z, 0, 0}, false);
      }
  return s;
}
}  // namespace

// The list's frame follows a shear profile (Engine::fit_list_frame).  In the shear flow of
// eight layers (v_x = 0.1 z, z from 0.65 to 9.75) it fits the shear exactly, so no sphere
// strays from it and the list lasts until the shear alone has used the skin (0.1):
// |G| tau (2 r_max + skin) = 0.1 tau (0.9 + 0.1) = 0.1 at tau = 1, one build per 10 000 steps.
// A uniform frame lasts while 0.455 tau (half the speed range) plus the tile's look-ahead
// (8 steps at twice that speed) stays below skin / 2, tau = 0.108: a build per 1083 steps; the
// lab frame's fastest sphere (0.975) a build per 503 steps.  Over 20 000 steps that is 2, 18 and
// 39 builds (allowing one either way for where the builds fall in the tiles).  In a film of two
// layers the shear's cost, |G| (2 r_max + skin), outweighs the speed it saves unless the skin
// is small: with skin 0.5 the uniform frame (2 x 0.065 = 0.13 against 0.14) serves longer, with
// 0.3 the sheared one (0.12).
TEST(Tiles, TheListsFrameFollowsAShearFlowsProfile) {
  const Scene s = shear_lattice(8);
  size_t builds[3];
  for (int k = 0; k < 3; ++k) {
    EngineParams p = params(1, 8, 0.1);
    p.moving_list_frame = k < 2;
    p.sheared_list_frame = k == 0;
    Engine e(s.st, s.f, p);
    const size_t b0 = e.neighbors().builds();
    if (k == 0) {
      EXPECT_NEAR(e.list_shear().x, 0.1, 1e-12);
      EXPECT_NEAR(e.list_shear().y, 0, 1e-12);
      EXPECT_NEAR(e.list_shear().z, 0, 1e-12);
    } else {
      EXPECT_EQ(e.list_shear(), Vec3{});
    }
    e.run(20000);
    builds[k] = e.neighbors().builds() - b0;
    EXPECT_EQ(e.contacts_per_particle(), 0) << "premise: no sphere ever touches another";
    EXPECT_EQ(e.late_rebuilds(), 0u);
  }
  std::printf("builds in 20 000 steps: %zu sheared, %zu uniform, %zu lab frame\n", builds[0], builds[1], builds[2]);
  EXPECT_GE(builds[0], 1u);
  EXPECT_LE(builds[0], 3u);
  EXPECT_GE(builds[1], 17u);
  EXPECT_LE(builds[1], 19u);
  EXPECT_GE(builds[2], 38u);
  EXPECT_LE(builds[2], 40u);
  const Scene film = shear_lattice(2);
  EXPECT_EQ(Engine(film.st, film.f, params(1, 8, 0.5)).list_shear(), Vec3{}) << "the uniform frame serves longer";
  EXPECT_NEAR(Engine(film.st, film.f, params(1, 8, 0.3)).list_shear().x, 0.1, 1e-12) << "the sheared one serves longer";
}
