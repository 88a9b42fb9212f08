#pragma once
/// @file box.hpp
/// The simulation domain: an axis-aligned box, each direction periodic or bounded.
#include "vec3.hpp"

#include <cmath>

namespace gs {

struct Box {
  Vec3 lo{0, 0, 0};
  Vec3 hi{1, 1, 1};
  bool periodic[3] = {true, true, false};

  double length(int k) const { return hi[k] - lo[k]; }
  double volume() const { return length(0) * length(1) * length(2); }

  /// Minimum-image version of a separation vector d (periodic directions only).
  Vec3 minimum_image(Vec3 d) const {
    for (int k = 0; k < 3; ++k) {
      if (!periodic[k]) continue;
      const double L = length(k);
      d[k] -= L * std::nearbyint(d[k] / L);
    }
    return d;
  }
  /// Position wrapped into [lo, hi) along periodic directions.  Coordinates already inside
  /// are returned unchanged, bit for bit (a resumed run must see exactly the stored values).
  Vec3 wrap(Vec3 p) const {
    for (int k = 0; k < 3; ++k) {
      if (!periodic[k] || (p[k] >= lo[k] && p[k] < hi[k])) continue;
      const double L = length(k);
      double s = p[k] - lo[k];
      s -= L * std::floor(s / L);
      if (s >= L) s -= L;  // floor rounding can give exactly L
      p[k] = lo[k] + s;
      if (p[k] >= hi[k]) p[k] = lo[k];  // lo + s can round up to hi when lo != 0
    }
    return p;
  }
  bool contains(const Vec3& p) const {
    for (int k = 0; k < 3; ++k)
      if (!periodic[k] && (p[k] < lo[k] || p[k] > hi[k])) return false;
    return true;
  }
};

}  // namespace gs
