// The neighbour list on its own: it holds exactly the pairs within r_i + r_j + skin, is the
// same whether one thread or two build it, and carries the springs over to the new numbering.
#include "neighbor_list.hpp"

#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <set>
#include <utility>

using namespace gs;

namespace {

/// A random polydisperse gas in a box periodic in x and y (d = 0.9 to 1.1, a few fixed base
/// spheres and three large ones of r = 1.6), about 0.3 solid fraction so that many pairs sit
/// within the skin and many just outside it.
struct Gas {
  Box box;
  std::vector<Vec3> x;
  std::vector<double> r;
  std::vector<uint8_t> fixed;
};

Gas gas(unsigned seed, size_t n) {
  Gas g;
  g.box.lo = {0, 0, 0};
  g.box.hi = {12, 7, 10};
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  for (size_t i = 0; i < n; ++i) {
    g.x.push_back({12 * u(rng), 7 * u(rng), 10 * u(rng)});
    g.r.push_back(i % 97 == 5 ? 1.6 : 0.45 + 0.1 * u(rng));
    g.fixed.push_back(g.x.back().z < 0.5 ? 1 : 0);
  }
  return g;
}

std::set<std::pair<int32_t, int32_t>> pairs_of(const NeighborList& nl) {
  std::set<std::pair<int32_t, int32_t>> s;
  for (size_t i = 0; i < nl.rows(); ++i)
    for (size_t k = nl.begin(i); k < nl.end(i); ++k) {
      const int32_t a = static_cast<int32_t>(i), b = nl.j(k);
      EXPECT_TRUE(s.insert({std::min(a, b), std::max(a, b)}).second) << "pair listed twice: " << a << " " << b;
    }
  return s;
}

void build_with(int threads, NeighborList& nl, const Gas& g, const NeighborListParams& p,
                const std::vector<int32_t>* old_to_new = nullptr) {
  int team = 0;
#pragma omp parallel num_threads(threads)
  {
#pragma omp single
    team = omp_get_num_threads();
    nl.build(g.box, g.x, g.r, g.fixed, p, old_to_new);
  }
  EXPECT_EQ(team, threads) << "premise: a team of " << threads;
}

}  // namespace

// Against all N^2 / 2 pairs by the minimum image: every pair within r_i + r_j + skin is listed
// once, none beyond (the comparison is exact: the list uses the same sum and test), and no
// pair of two fixed spheres.
TEST(NeighborList, HoldsExactlyThePairsWithinTheSkin) {
  const Gas g = gas(11, 1500);
  NeighborListParams p;
  p.skin = 0.1;
  NeighborList nl;
  nl.build(g.box, g.x, g.r, g.fixed, p);
  std::set<std::pair<int32_t, int32_t>> want;
  for (size_t i = 0; i < g.x.size(); ++i)
    for (size_t j = i + 1; j < g.x.size(); ++j) {
      if (g.fixed[i] && g.fixed[j]) continue;
      const Vec3 d = g.box.minimum_image(g.x[i] - g.x[j]);
      const double cut = g.r[i] + g.r[j] + p.skin;
      if (norm2(d) < cut * cut) want.insert({static_cast<int32_t>(i), static_cast<int32_t>(j)});
    }
  EXPECT_GT(nl.n_large(), 10u) << "premise: large spheres take the direct search";
  EXPECT_GT(want.size(), 2000u);
  EXPECT_EQ(pairs_of(nl), want);
}

// Built by a team of two (each thread bins, collects the springs of and pairs its own rows),
// the list is the one a single thread builds, slot for slot, springs included.
TEST(NeighborList, TwoThreadsBuildTheSameListAndCarryTheSameSprings) {
  Gas g = gas(12, 3000);
  NeighborListParams p;
  p.skin = 0.1;
  NeighborList one, two;
  build_with(1, one, g, p);
  build_with(2, two, g, p);
  // Give each listed pair a spring that names it, then renumber the particles (reversed, as a
  // re-sort would) and move them a little: the springs must follow their pairs.
  for (NeighborList* nl : {&one, &two})
    for (size_t i = 0; i < nl->rows(); ++i)
      for (size_t k = nl->begin(i); k < nl->end(i); ++k)
        if (k % 3 != 0) nl->history(k) = Vec3{static_cast<double>(i), static_cast<double>(nl->j(k)), 1};
  const size_t n = g.x.size();
  std::vector<int32_t> old_to_new(n);
  Gas h = g;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-0.02, 0.02);
  for (size_t i = 0; i < n; ++i) {
    old_to_new[i] = static_cast<int32_t>(n - 1 - i);
    h.x[n - 1 - i] = h.box.wrap(g.x[i] + Vec3{u(rng), u(rng), 0});
    h.r[n - 1 - i] = g.r[i];
    h.fixed[n - 1 - i] = g.fixed[i];
  }
  build_with(1, one, h, p, &old_to_new);
  build_with(2, two, h, p, &old_to_new);
  ASSERT_EQ(one.size(), two.size());
  size_t carried = 0;
  for (size_t i = 0; i < n; ++i) {
    ASSERT_EQ(one.begin(i), two.begin(i));
    for (size_t k = one.begin(i); k < one.end(i); ++k) {
      ASSERT_EQ(one.j(k), two.j(k));
      EXPECT_EQ(one.history(k), two.history(k));
      const Vec3 s = one.history(k);
      if (s == Vec3{}) continue;
      ++carried;
      // The spring named its pair in the old numbering, stored from the old row's side: in
      // the new row's order it is that spring or (stored the other way round) its negative.
      const int32_t a = static_cast<int32_t>(n - 1 - i), b = static_cast<int32_t>(n - 1) - one.j(k);
      const bool same = s == Vec3{static_cast<double>(a), static_cast<double>(b), 1};
      const bool flipped = s == -Vec3{static_cast<double>(b), static_cast<double>(a), 1};
      EXPECT_TRUE(same || flipped) << "pair " << i << " " << one.j(k) << " has another pair's spring";
    }
  }
  EXPECT_GT(carried, one.size() / 2) << "most springs should survive a small move";
}

// The skin test may discount any uniform shift: a translation of every particle moves no pair.
// Translated by far more than the skin, the gas needs no rebuild in the translated frame (and
// every listed pair keeps its separation to rounding, with the build's periodic images); one
// sphere moved a little over skin / 2 further trips it, and the largest displacement is the
// one sphere's.
TEST(NeighborList, ATranslationOfEveryParticleNeedsNoRebuildInTheMovingFrame) {
  Gas g = gas(13, 1500);
  NeighborListParams p;
  p.skin = 0.1;
  NeighborList nl;
  nl.build(g.box, g.x, g.r, g.fixed, p);
  const Vec3 shift{0.7, -0.4, 0.2};  // |shift| = 0.83, 17 half-skins; unwrapped, as between builds
  std::vector<Vec3> y = g.x;
  for (Vec3& v : y) v = v + shift;
  EXPECT_TRUE(nl.needs_rebuild(y)) << "premise: in the lab frame every particle left the skin";
  EXPECT_FALSE(nl.needs_rebuild(y, shift));
  // Rounding of x + shift - shift: a few ulps of 12.
  EXPECT_LT(nl.max_displacement(y, shift), 1e-14);
  size_t pairs = 0;
  for (size_t i = 0; i < nl.rows(); ++i)
    for (size_t k = nl.begin(i); k < nl.end(i); ++k, ++pairs) {
      const size_t j = static_cast<size_t>(nl.j(k));
      EXPECT_NEAR(norm(y[i] - y[j] + nl.shift(k)), norm(g.x[i] - g.x[j] + nl.shift(k)), 1e-13);
    }
  EXPECT_GT(pairs, 2000u);
  const Vec3 step{0, 0.0306, -0.0408};  // |step| = 0.051, just over skin / 2
  y[700] = y[700] + step;
  EXPECT_TRUE(nl.needs_rebuild(y, shift));
  EXPECT_TRUE(nl.needs_rebuild(y, 600, 701, shift));
  EXPECT_FALSE(nl.needs_rebuild(y, 0, 700, shift)) << "the test of a range looks at that range only";
  EXPECT_NEAR(nl.max_displacement(y, shift), norm(step), 1e-13);
  const Vec3 bad{std::nan(""), 0, 0};
  EXPECT_TRUE(nl.needs_rebuild(g.x, bad)) << "a NaN frame must not hide every move";
}

// A frame whose velocity varies linearly with height (a sheared flow's profile) may be
// discounted too, at a price: two particles built dz apart are moved |shear| |dz| apart by it,
// so each may stray only (skin - |shear| (2 r_max + skin)) / 2 from where it carried them.
// Carried exactly by such a frame, the gas needs no rebuild; one sphere moved just past that
// limit trips it and one moved just short does not.  A periodic z would let two heights differ
// by the period, so there a sheared frame always rebuilds.
TEST(NeighborList, AShearedFrameCountsOnlyTheMotionOffItsProfile) {
  Gas g = gas(17, 1500);
  NeighborListParams p;
  p.skin = 0.1;
  NeighborList nl;
  nl.build(g.box, g.x, g.r, g.fixed, p);
  const Vec3 shift{0.3, -0.1, 0.05}, shear{0.01, 0.004, 0};  // over z in [0, 10]: 0.11 of shear
  const ListFrame frame{shift, shear};
  std::vector<Vec3> y = g.x;
  for (Vec3& v : y) v = v + shift + v.z * shear;
  EXPECT_TRUE(nl.needs_rebuild(y, shift)) << "premise: a uniform frame sees the shear";
  EXPECT_FALSE(nl.needs_rebuild(y, frame));
  EXPECT_LT(nl.max_displacement(y, frame), 1e-14);  // rounding of a few ulps of 12
  const double lim = nl.skin_limit(frame);
  // r_max = 1.6, the gas's largest sphere: 0.5 (0.1 - 0.01077 * 3.3).
  EXPECT_NEAR(lim, 0.5 * (0.1 - norm(shear) * 3.3), 1e-15);
  EXPECT_DOUBLE_EQ(nl.skin_limit(shift), 0.05) << "a uniform frame keeps the whole skin";
  const Vec3 dir = Vec3{2, -1, 2} / 3.0;
  std::vector<Vec3> a = y, b = y;
  a[900] = a[900] + (lim + 1e-4) * dir;
  b[900] = b[900] + (lim - 1e-4) * dir;
  EXPECT_TRUE(nl.needs_rebuild(a, frame));
  EXPECT_FALSE(nl.needs_rebuild(b, frame));
  EXPECT_NEAR(nl.max_displacement(a, frame), lim + 1e-4, 1e-13);
  EXPECT_TRUE(nl.needs_rebuild(y, ListFrame{shift, {0, 0, 0.5}})) << "a shear of 0.5 leaves no skin";
  EXPECT_TRUE(nl.needs_rebuild(y, ListFrame{shift, {std::nan(""), 0, 0}})) << "a NaN shear must not hide moves";
  Gas h = g;
  h.box.periodic[2] = true;
  NeighborList np;
  np.build(h.box, h.x, h.r, h.fixed, p);
  EXPECT_TRUE(np.needs_rebuild(h.x, ListFrame{{}, {1e-9, 0, 0}})) << "periodic z: no sheared frame";
  EXPECT_FALSE(np.needs_rebuild(h.x, ListFrame{}));
}

// What the sheared frame's limit must guarantee: while the test passes, no pair left out of
// the list touches.  Each of 40 trials carries the gas by a random sheared frame that also
// squeezes it in height (a vertical pair built dz apart then closes by the most the frame can
// close it, |shear| dz) and moves every sphere by 0.999 of the limit straight at its nearest
// unlisted partner (where the frame took it), the worst a pair's own moves can do.  The test
// must pass, and the closest unlisted pair (minimum image, brute force) must still be apart.
// The control: moved by 0.999 of skin / 2 instead, the uniform frame's limit, some touch.
TEST(NeighborList, NoUnlistedPairTouchesWhileTheShearedFrameTestPasses) {
  Gas g = gas(19, 1800);
  NeighborListParams p;
  p.skin = 0.1;
  NeighborList nl;
  nl.build(g.box, g.x, g.r, g.fixed, p);
  const std::set<std::pair<int32_t, int32_t>> listed = pairs_of(nl);
  const size_t n = g.x.size();
  std::vector<std::pair<size_t, size_t>> unlisted;  // pairs within 2 skins of touching
  for (size_t i = 0; i < n; ++i)
    for (size_t j = i + 1; j < n; ++j) {
      if (g.fixed[i] && g.fixed[j]) continue;
      if (listed.count({static_cast<int32_t>(i), static_cast<int32_t>(j)})) continue;
      if (norm(g.box.minimum_image(g.x[i] - g.x[j])) < g.r[i] + g.r[j] + 2 * p.skin) unlisted.push_back({i, j});
    }
  ASSERT_GT(unlisted.size(), 500u) << "premise: pairs just beyond the skin";
  // The closest unlisted pair over the trials, each sphere moved by `reach(frame)`.
  const auto closest = [&](auto reach) {
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> u(-1, 1);
    double c = std::numeric_limits<double>::infinity();
    for (int trial = 0; trial < 40; ++trial) {
      const Vec3 shift{u(rng), u(rng), 0.2 * u(rng)};
      const Vec3 shear = 0.01 * Vec3{u(rng), u(rng), -std::fabs(u(rng))};
      const ListFrame frame{shift, shear};
      const double lim = nl.skin_limit(frame);
      EXPECT_GT(lim, 0.01) << "premise: a frame that leaves some skin";
      std::vector<Vec3> y = g.x;
      for (Vec3& v : y) v = v + shift + v.z * shear;
      // Each sphere's nearest unlisted partner after the frame's move.
      std::vector<double> gap(n, std::numeric_limits<double>::infinity());
      std::vector<Vec3> to(n);
      for (auto [i, j] : unlisted) {
        const Vec3 d = g.box.minimum_image(y[j] - y[i]);
        const double s = norm(d) - g.r[i] - g.r[j];
        if (s < gap[i]) { gap[i] = s; to[i] = d / norm(d); }
        if (s < gap[j]) { gap[j] = s; to[j] = -d / norm(d); }
      }
      const double e = 0.999 * reach(frame);
      for (size_t i = 0; i < n; ++i)
        if (std::isfinite(gap[i])) y[i] = y[i] + e * to[i];
      EXPECT_EQ(nl.needs_rebuild(y, frame), e >= lim) << "trial " << trial;
      for (auto [i, j] : unlisted) c = std::min(c, norm(g.box.minimum_image(y[i] - y[j])) - g.r[i] - g.r[j]);
    }
    return c;
  };
  const double within = closest([&](const ListFrame& f) { return nl.skin_limit(f); });
  const double beyond = closest([&](const ListFrame&) { return 0.5 * p.skin; });
  std::printf("closest unlisted pair: %.4f apart within the limit, %.4f at skin / 2 (skin %.2f)\n", within,
              beyond, p.skin);
  EXPECT_GT(within, 0) << "an unlisted pair touches while the test passes";
  EXPECT_LT(within, 0.3 * p.skin) << "premise: the trials come near touching";
  EXPECT_LT(beyond, 0) << "control: the uniform frame's limit should not hold in a sheared frame";
}
