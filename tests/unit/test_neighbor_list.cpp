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
