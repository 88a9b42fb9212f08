// The chute scenario (lib/scenario.hpp): base coverage, overlap-free filling, intruder
// insertion (fork), flow direction, flow height and the steady-state rule.
#include "engine.hpp"
#include "errors.hpp"
#include "scenario.hpp"
#include "units.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

using namespace gs;

namespace {
ScenarioOptions smoke() {
  ScenarioOptions o;
  o.lx = 8;
  o.ly = 7;
  o.lz = 14;
  o.height = 5;
  o.seed = 4;
  return o;
}

double min_gap(const StaticData& st, const Frame& f) {
  double worst = std::numeric_limits<double>::infinity();
  const size_t n = st.particles.size();
  for (size_t i = 0; i < n; ++i)
    for (size_t j = i + 1; j < n; ++j) {
      if (st.particles.fixed[i] && st.particles.fixed[j]) continue;
      const double d = norm(st.setup.box.minimum_image(f.position[i] - f.position[j]));
      worst = std::min(worst, d - st.particles.radius[i] - st.particles.radius[j]);
    }
  return worst;
}
}  // namespace

TEST(Chute, BaseIsFixedAndDenseEnough) {
  StaticData st;
  Frame f;
  ScenarioOptions paper = smoke();
  paper.lx = 30;
  paper.ly = 8.9;  // the paper's floor, for a coverage with small scatter
  paper.height = 1;
  build_chute(paper, st, f);
  size_t nbase = 0;
  double area = 0;
  for (size_t i = 0; i < st.particles.size(); ++i)
    if (st.particles.fixed[i]) {
      ++nbase;
      EXPECT_EQ(st.particles.species[i], kBase);
      area += kPi * st.particles.radius[i] * st.particles.radius[i];
    }
  const double coverage = area / (st.setup.box.length(0) * st.setup.box.length(1));
  // Random sequential addition of disks saturates at a coverage of 0.547 in an infinite plane;
  // the final sweep over a fine grid leaves no room for another disk.  On the paper's floor
  // (about 257 disks) the count scatters by a few disks, i.e. +-0.01 in coverage (3 sigma).
  EXPECT_GT(coverage, 0.52);
  EXPECT_LT(coverage, 0.575);
  // A bulk sphere (r = 0.5) placed anywhere (grid 0.02) rests on base spheres: its centre
  // cannot get below z = 0.3, far above the base's own centres (0 <= z <= 0.425).
  const double zmin = base_support_height(st, f, 0.5, 0.02);
  std::printf("base: %zu spheres, coverage %.3f, lowest resting bulk centre %.3f\n", nbase, coverage, zmin);
  EXPECT_GT(zmin, 0.3);
  // Fixed particles never move.
  StaticData st2 = st;
  Frame f2 = f;
  st2.setup.gravity = {std::sin(24 * kPi / 180), 0, -std::cos(24 * kPi / 180)};
  st2.setup.dt = 4e-4;
  for (auto& p : st2.materials.pair) p.tc = 0.02;
  Engine e(st2, f2, EngineParams{});
  e.run(2000);
  const auto x = e.position();
  for (size_t i = 0; i < st.particles.size(); ++i)
    if (st.particles.fixed[i]) {
      EXPECT_EQ(x[i], f.position[i]);
    }
}

TEST(Chute, FillingHasNoOverlapsAndTheRequestedCount) {
  StaticData st;
  Frame f;
  ScenarioOptions o = smoke();
  build_chute(o, st, f);
  size_t nbulk = 0;
  for (size_t i = 0; i < st.particles.size(); ++i) nbulk += st.particles.species[i] == kBulk;
  EXPECT_EQ(static_cast<long>(nbulk), std::lround(o.nu_fill * o.height * o.lx * o.ly / sphere_volume(0.5)));
  EXPECT_GT(min_gap(st, f), 0.0);
  EXPECT_NO_THROW(validate_state(st, f, 0.0, "chute"));
}

// The paper's 9415 spheres do not fit a loose simple-cubic lattice under z = 40, so they start
// from the random fill: no overlaps, inside the box, and no layers (a lattice would put whole
// layers at ~40 heights; a liquid-like fill has a distinct height for every sphere except those
// pushed flat against the bottom or top of the fill slab, measured 1.5 % of them).
TEST(Chute, PaperFillIsRandomInsideTheBoxAndOverlapFree) {
  StaticData st;
  Frame f;
  ScenarioOptions o;
  o.lx = 30;
  o.ly = 8.9;
  o.lz = 40;
  o.height = 32;
  build_chute(o, st, f);
  std::vector<double> z;
  for (size_t i = 0; i < st.particles.size(); ++i)
    if (st.particles.species[i] == kBulk) z.push_back(std::round(f.position[i].z * 1e6));
  EXPECT_EQ(static_cast<long>(z.size()), 9415);
  std::sort(z.begin(), z.end());
  const auto distinct = std::unique(z.begin(), z.end()) - z.begin();
  EXPECT_GT(static_cast<double>(distinct), 0.9 * static_cast<double>(z.size()));
  EXPECT_GT(min_gap(st, f), 0.0);
  EXPECT_NO_THROW(validate_state(st, f, 0.0, "chute"));
  // Too many for the box at random is a usage error naming the remedy, not a hang.
  o.height = 39;
  EXPECT_THROW(build_chute(o, st, f), UsageError);
}

TEST(Chute, IntrudersReplaceTheBulkTheyOverlapAndForkKeepsTheRest) {
  StaticData st;
  Frame f;
  ScenarioOptions o = smoke();
  build_chute(o, st, f);
  const size_t n0 = st.particles.size();
  StaticData fork = st;
  Frame ff = f;
  insert_intruders({IntruderSpec{2.4, 3.0, 20}, IntruderSpec{1.0, 4.0, std::numeric_limits<double>::infinity()}}, 0.0, fork, ff);
  EXPECT_EQ(fork.materials.size(), 3);
  EXPECT_EQ(fork.materials.of(kBulk, kIntruder).mu, 0.0);
  EXPECT_EQ(fork.materials.of(kBulk, kBulk).mu, st.materials.of(kBulk, kBulk).mu);
  size_t on_spring = 0;
  for (size_t i = 0; i < fork.particles.size(); ++i)
    if (fork.particles.on_spring(i)) {
      ++on_spring;
      EXPECT_EQ(fork.particles.species[i], kIntruder);
      EXPECT_EQ(ff.position[i].z, fork.particles.spring_anchor[i]);
    }
  EXPECT_EQ(on_spring, 2u);
  EXPECT_LT(fork.particles.size(), n0 + 2);  // bulk spheres were removed to make room
  EXPECT_GT(min_gap(fork, ff), 0.0);
  // Every surviving particle keeps its id and state.
  for (size_t i = 0; i < fork.particles.size(); ++i) {
    if (fork.particles.on_spring(i)) continue;
    const int64_t id = fork.particles.id[i];
    EXPECT_EQ(ff.position[i], f.position[static_cast<size_t>(id)]);
  }
}

TEST(Chute, FlowMovesDownslopeAndHasAHeight) {
  StaticData st;
  Frame f;
  build_chute(smoke(), st, f);
  st.setup.gravity = {std::sin(24 * kPi / 180), 0, -std::cos(24 * kPi / 180)};
  for (auto& p : st.materials.pair) p.tc = 0.02;
  st.setup.dt = 0.02 / 50;
  Engine e(st, f, EngineParams{});
  e.run(25000);  // 10 time units: the lattice collapses and starts to flow
  const auto v = e.velocity();
  double vx = 0, vy = 0;
  size_t n = 0;
  for (size_t i = 0; i < v.size(); ++i)
    if (!st.particles.fixed[i]) { vx += v[i].x; vy += v[i].y; ++n; }
  vx /= n;
  vy /= n;
  const double h = flow_height(st, e.frame());
  std::printf("smoke chute after 10 time units: mean v_x %.3f, v_y %.3f, flow height %.2f\n", vx, vy, h);
  EXPECT_GT(vx, 0.1);                 // downslope
  EXPECT_LT(std::fabs(vy), 0.2 * vx); // no cross-slope drift beyond fluctuations
  // 5 layers' worth of bulk at nu ~ 0.58: the measured height lies within a diameter of it.
  EXPECT_NEAR(h, 5.0, 1.0);
}

TEST(Chute, SteadyTimeRule) {
  std::vector<double> t, ke;
  for (int k = 0; k < 40; ++k) {
    t.push_back(k);
    ke.push_back(k < 10 ? 5.0 * k : 100.0 + (k % 2 ? 3 : -3));  // ramps up, then steady +-3 %
  }
  EXPECT_EQ(steady_time(t, ke, 0.1), 10.0);
  ke.back() = 200;  // still changing at the end: not steady
  EXPECT_TRUE(std::isnan(steady_time(t, ke, 0.1)));
  EXPECT_TRUE(std::isnan(steady_time({0, 1}, {1, 1}, 0.1)));
}
