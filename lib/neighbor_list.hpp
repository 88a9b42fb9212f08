#pragma once
/// @file neighbor_list.hpp
/// Half Verlet list with a skin, built from a two-level (hierarchical) cell grid, carrying the
/// tangential contact history of each pair.
///
/// Particles up to 1.25 times the 95th-percentile radius ("small", the bulk and base) are binned in
/// cells of size 2 r_small + skin; each small particle scans its 27 neighbouring cells.  The
/// few "large" particles (intruders) scan the cells within their own reach instead, and large
/// pairs are found by direct search, so one S = 3.2 intruder does not inflate the cells of
/// the whole bulk (docs/physics.md, "Neighbour search").
///
/// Rows are CSR by the first particle of the pair.  A rebuild is deterministic (it depends on
/// positions only) and carries the history over by particle pair, so the list is also the
/// "one explicit structure keyed by particle ids" holding contact history.
#include "box.hpp"
#include "vec3.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

namespace gs {

struct NeighborListParams {
  double skin = 0.1;
  double small_quantile = 0.95;  ///< radii up to this quantile (by count) are binned as "small"
  double small_margin = 1.25;    ///< ... and radii up to this factor above that quantile's radius
  /// The largest "small" radius if known (> 0: the caller's radii never change), else computed
  /// at each build from the two rules above (NeighborList::small_radius).
  double small_radius = 0;
};

/// The frame a skin test runs in, by a time tau after the build: it has carried a particle
/// built at height z0 by shift + z0 * shear.  shift = u tau and shear = (du/dz) tau for a
/// frame whose velocity u + z du/dz varies linearly with height, as a sheared flow's nearly
/// does; shear = 0 is a uniform translation.
struct ListFrame {
  Vec3 shift{};
  Vec3 shear{};
  ListFrame() = default;
  ListFrame(const Vec3& s) : shift(s) {}  // NOLINT(google-explicit-constructor): a uniform frame
  ListFrame(const Vec3& s, const Vec3& g) : shift(s), shear(g) {}
};

class NeighborList {
 public:
  /// Builds the list; history of pairs present before is carried over, others start at zero.
  /// `pos` must already be wrapped into the box along periodic directions.  If the particles
  /// were reordered since the last build, `old_to_new` maps their previous indices to the new.
  /// Inside an OpenMP parallel region every thread of the team must call it (the rows are
  /// split between them); the list is the same for any number of threads.
  void build(const Box& box, const std::vector<Vec3>& pos, const std::vector<double>& radius,
             const std::vector<uint8_t>& fixed, const NeighborListParams& p,
             const std::vector<int32_t>* old_to_new = nullptr);

  /// The largest radius binned as "small" by the rules of `p` (a quantile and a margin).
  static double small_radius(const std::vector<double>& radius, const NeighborListParams& p);

  /// True once some particle moved further than skin_limit(frame) from where `frame` carried
  /// it since the last build.  This is exact for any such frame.  A pair left out of the list
  /// was s0 >= r_i + r_j + skin apart at the build; the frame moves its two particles apart by
  /// at most |shear| |dz0| <= |shear| s0 (z is not periodic), and each particle moved e_i from
  /// where the frame took it, so the pair is now at least s0 (1 - |shear|) - e_i - e_j >
  /// r_i + r_j apart while e_i + e_j < skin - |shear| (2 r_max + skin).  A uniform shift
  /// (shear 0) leaves the whole skin: a translation moves no pair.  A sheared flow's particles
  /// move far less relative to a frame that follows its velocity profile.
  bool needs_rebuild(const std::vector<Vec3>& pos, const ListFrame& frame = {}) const {
    return needs_rebuild(pos, 0, pos.size(), frame);
  }
  /// The same test for particles [b, e) only (threads test their own ranges).
  bool needs_rebuild(const std::vector<Vec3>& pos, size_t b, size_t e, const ListFrame& frame = {}) const;
  /// The largest displacement of a particle since the last build from where `frame` carried it
  /// (infinite before the first build or for a frame that is not finite).
  double max_displacement(const std::vector<Vec3>& pos, const ListFrame& frame = {}) const {
    return std::sqrt(max_displacement2(pos, 0, pos.size(), frame));
  }
  /// The largest such squared displacement among particles [b, e).
  double max_displacement2(const std::vector<Vec3>& pos, size_t b, size_t e, const ListFrame& frame = {}) const;
  /// The displacement each particle may have from where `frame` carried it before the list can
  /// miss a contact: (skin - |shear| (2 r_max + skin)) / 2, with r_max the largest radius at
  /// the build; -infinity for a sheared frame in a box periodic in z (there a pair's heights
  /// may differ by the period) or a frame that is not finite.
  double skin_limit(const ListFrame& frame) const;
  double skin() const { return skin_; }
  /// The positions at the last build (where the skin test measures displacements from).
  const std::vector<Vec3>& reference_positions() const { return ref_pos_; }

  size_t rows() const { return offset_.empty() ? 0 : offset_.size() - 1; }
  size_t size() const { return j_.size(); }
  size_t begin(size_t i) const { return offset_[i]; }
  size_t end(size_t i) const { return offset_[i + 1]; }
  int32_t j(size_t k) const { return j_[k]; }
  /// Periodic shift to add to x_i - x_j for pair k.
  const Vec3& shift(size_t k) const { return shift_table_[image_[k]]; }
  Vec3& history(size_t k) { return history_[k]; }
  /// Raw arrays for the force loop: partner j, periodic image code and spring of each pair,
  /// and the 27 shifts the image codes index.
  const int32_t* j_data() const { return j_.data(); }
  const uint8_t* image_data() const { return image_.data(); }
  Vec3* history_data() { return history_.data(); }
  const Vec3* shift_table() const { return shift_table_; }
  const Vec3& history(size_t k) const { return history_[k]; }
  /// The pair slot of (i, j) in either order, or -1; second: whether the stored order is (j, i).
  long find(int32_t i, int32_t j, bool* swapped = nullptr) const;
  size_t builds() const { return builds_; }
  double cell_size() const { return cell_; }
  size_t n_large() const { return large_.size(); }

 private:
  std::vector<size_t> offset_;
  std::vector<int32_t> j_;
  std::vector<uint8_t> image_;
  std::vector<Vec3> history_;
  Vec3 shift_table_[27];
  std::vector<Vec3> ref_pos_;
  double skin_ = 0;
  double r_max_ = 0;         ///< the largest radius at the build (skin_limit)
  bool z_periodic_ = false;  ///< the box at the build
  double cell_ = 0;
  size_t builds_ = 0;
  std::vector<int32_t> large_;
  // reused buffers
  struct Carried { int32_t i, j; Vec3 h; };
  std::vector<uint8_t> is_large_;
  std::vector<int32_t> cell_of_, cell_members_;
  std::vector<size_t> cell_start_;
  std::vector<double> cell_x_, cell_y_, cell_z_, cell_r_;  ///< binned particles' positions and radii, by cell
  std::vector<uint8_t> cell_fixed_;
  // the grid of the current build
  int nc_[3] = {1, 1, 1};
  double lo_[3] = {0, 0, 0}, cl_[3] = {1, 1, 1};
  double r_small_ = 0;
  /// One thread's rows [begin, end) of a build: their pairs, before they are joined.
  struct Part {
    size_t begin = 0, end = 0, count = 0, base = 0;
    std::vector<int32_t> j;
    std::vector<uint8_t> image;
    std::vector<Carried> carried;  ///< springs of the old list's rows [begin, end), new numbering
    std::vector<size_t> in_cell;   ///< members per cell, then where the next one goes (place_cells)
  };
  std::vector<Part> parts_;
  void setup(const Box& box, const std::vector<Vec3>& pos, const std::vector<double>& radius,
             const NeighborListParams& p, int threads);
  void collect_springs(size_t r0, size_t r1, const std::vector<int32_t>* old_to_new, Part& part);
  void count_cells(const std::vector<Vec3>& pos, size_t r0, size_t r1, Part& part);
  void place_cells();
  void bin_rows(const std::vector<Vec3>& pos, const std::vector<double>& radius, const std::vector<uint8_t>& fixed,
                size_t r0, size_t r1, Part& part);
  int cell_coord(const Vec3& x, int k) const {
    const int c = static_cast<int>(std::floor((x[k] - lo_[k]) / cl_[k]));
    return std::min(std::max(c, 0), nc_[k] - 1);
  }
  size_t cell_index(int cx, int cy, int cz) const { return (static_cast<size_t>(cz) * nc_[1] + cy) * nc_[0] + cx; }
  void fill_rows(const Box& box, const std::vector<Vec3>& pos, const std::vector<double>& radius,
                 const std::vector<uint8_t>& fixed, size_t row_begin, size_t row_end, Part& part);
  void join(const std::vector<Vec3>& pos, size_t t);
};

}  // namespace gs
