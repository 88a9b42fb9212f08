#include "neighbor_list.hpp"

#include "errors.hpp"

#include <omp.h>

#if defined(__AVX512F__) && defined(__AVX512VL__) && defined(__AVX512BW__)
#include <immintrin.h>
#define GS_AVX512_CANDIDATES 1
#endif

#include <algorithm>
#include <cmath>
#include <limits>

namespace gs {

namespace {

/// The distinct cell indices within `reach` cells of `c` along one direction of n cells.
int neighbor_cells(int c, int reach, int n, bool periodic, int* out) {
  int count = 0;
  if (periodic && 2 * reach + 1 >= n) {
    for (int k = 0; k < n; ++k) out[count++] = k;
    return count;
  }
  for (int d = -reach; d <= reach; ++d) {
    int k = c + d;
    // One wrap is enough (2 reach + 1 < n here); no integer division, which cost a third of
    // the build when this ran for every particle.
    if (periodic) k = k < 0 ? k + n : (k >= n ? k - n : k);
    else if (k < 0 || k >= n) continue;
    out[count++] = k;
  }
  return count;
}

inline int image_code(int sx, int sy, int sz) { return (sx + 1) * 9 + (sy + 1) * 3 + (sz + 1); }

}  // namespace

double NeighborList::small_radius(const std::vector<double>& radius, const NeighborListParams& p) {
  const size_t n = radius.size();
  if (n == 0) return 0;
  std::vector<double> r(radius.begin(), radius.end());
  size_t q = static_cast<size_t>(std::ceil(p.small_quantile * static_cast<double>(n)));
  q = std::min(std::max<size_t>(q, 1), n) - 1;
  std::nth_element(r.begin(), r.begin() + static_cast<long>(q), r.end());
  // Radii a little above the quantile are binned as small too (cells at most 25 % wider):
  // in a polydisperse bulk they are many, and a large particle's row holds partners below it,
  // which keeps the time tiles' slabs from being cut there (Engine::partition_slabs).
  const double limit = p.small_margin * r[q];
  double r_small = r[q];
  for (double x : r) r_small = x <= limit ? std::max(r_small, x) : r_small;
  return r_small;
}

void NeighborList::build(const Box& box, const std::vector<Vec3>& pos, const std::vector<double>& radius,
                         const std::vector<uint8_t>& fixed, const NeighborListParams& p,
                         const std::vector<int32_t>* old_to_new) {
  // Called by every thread of a team (or outside any parallel region).  Each thread takes the
  // rows [n t / nt, n (t + 1) / nt): it collects their springs, bins them into the cells and
  // forms their pairs, each into its own part; the parts are joined in row order.  Only the
  // grid and the cells' prefix sums are set up by one thread.  The list is the same for any
  // number of threads.
#pragma omp single
  setup(box, pos, radius, p, omp_get_num_threads());
  const size_t n = pos.size(), nt = parts_.size(), t = static_cast<size_t>(omp_get_thread_num());
  const size_t r0 = n * t / nt, r1 = n * (t + 1) / nt;
  Part& part = parts_[t];
  collect_springs(r0, r1, old_to_new, part);
  count_cells(pos, r0, r1, part);
#pragma omp barrier
#pragma omp single
  place_cells();
  bin_rows(pos, radius, fixed, r0, r1, part);
#pragma omp barrier
  fill_rows(box, pos, radius, fixed, r0, r1, part);
#pragma omp barrier
  join(pos, t);
}

void NeighborList::setup(const Box& box, const std::vector<Vec3>& pos, const std::vector<double>& radius,
                         const NeighborListParams& p, int threads) {
  const size_t n = pos.size();
  skin_ = p.skin;
  parts_.resize(static_cast<size_t>(threads));
  for (int sx = -1; sx <= 1; ++sx)
    for (int sy = -1; sy <= 1; ++sy)
      for (int sz = -1; sz <= 1; ++sz)
        shift_table_[image_code(sx, sy, sz)] = {box.periodic[0] ? sx * box.length(0) : 0.0,
                                                box.periodic[1] ? sy * box.length(1) : 0.0,
                                                box.periodic[2] ? sz * box.length(2) : 0.0};

  // Small/large split by radius quantile (given by the caller when its radii never change).
  const double r_small = p.small_radius > 0 ? p.small_radius : small_radius(radius, p);
  large_.clear();
  double r_max = r_small;
  for (size_t i = 0; i < n; ++i)
    if (radius[i] > r_small) {
      large_.push_back(static_cast<int32_t>(i));
      r_max = std::max(r_max, radius[i]);
    }
  is_large_.assign(n, 0);
  for (int32_t i : large_) is_large_[i] = 1;
  r_max_ = r_max;
  z_periodic_ = box.periodic[2];

  cell_ = std::max(2 * r_small + skin_, 1e-12);
  double zmin = box.lo.z, zmax = box.hi.z;
  for (size_t i = 0; i < n; ++i) { zmin = std::min(zmin, pos[i].z); zmax = std::max(zmax, pos[i].z); }
  for (int k = 0; k < 3; ++k) {
    double a = box.lo[k], b = box.hi[k];
    if (!box.periodic[k]) {
      a = (k == 2) ? zmin : a;
      b = (k == 2) ? zmax : b;
      if (k != 2) {
        for (size_t i = 0; i < n; ++i) { a = std::min(a, pos[i][k]); b = std::max(b, pos[i][k]); }
      }
      a -= 1e-9; b += 1e-9;
    }
    lo_[k] = a;
    nc_[k] = std::max(1, static_cast<int>(std::floor((b - a) / cell_)));
    if (nc_[k] > 4096) nc_[k] = 4096;
    cl_[k] = (b - a) / nc_[k];
  }
  r_small_ = r_small;
  cell_of_.resize(n);
}

void NeighborList::collect_springs(size_t r0, size_t r1, const std::vector<int32_t>* old_to_new, Part& part) {
  // The springs to carry over from the old list: only pairs in contact have one (others are
  // exactly zero).
  part.carried.clear();
  if (offset_.size() != cell_of_.size() + 1) return;  // no old list of these particles
  for (size_t i = r0; i < r1; ++i)
    for (size_t k = offset_[i]; k < offset_[i + 1]; ++k)
      if (history_[k] != Vec3{}) {
        const int32_t a = old_to_new ? (*old_to_new)[i] : static_cast<int32_t>(i);
        const int32_t b = old_to_new ? (*old_to_new)[static_cast<size_t>(j_[k])] : j_[k];
        part.carried.push_back({a, b, history_[k]});
      }
}

void NeighborList::count_cells(const std::vector<Vec3>& pos, size_t r0, size_t r1, Part& part) {
  const size_t ncell = static_cast<size_t>(nc_[0]) * nc_[1] * nc_[2];
  part.in_cell.assign(ncell, 0);
  for (size_t i = r0; i < r1; ++i) {
    if (is_large_[i]) continue;
    const size_t c = cell_index(cell_coord(pos[i], 0), cell_coord(pos[i], 1), cell_coord(pos[i], 2));
    cell_of_[i] = static_cast<int32_t>(c);
    ++part.in_cell[c];
  }
}

void NeighborList::place_cells() {
  // Cell c holds cell_members_[cell_start_[c] .. cell_start_[c+1]) in increasing particle
  // order: the parts' members of c one after the other, in part (so row) order.  Each part's
  // in_cell becomes where its next member of that cell goes.
  const size_t ncell = static_cast<size_t>(nc_[0]) * nc_[1] * nc_[2];
  cell_start_.resize(ncell + 1);
  size_t at = 0;
  for (size_t c = 0; c < ncell; ++c) {
    cell_start_[c] = at;
    for (Part& q : parts_) {
      const size_t m = q.in_cell[c];
      q.in_cell[c] = at;
      at += m;
    }
  }
  cell_start_[ncell] = at;
  // Padded by a vector's width: the candidate loop loads whole vectors (masked).
  cell_members_.resize(at + 8);
  cell_x_.resize(at + 8);
  cell_y_.resize(at + 8);
  cell_z_.resize(at + 8);
  cell_r_.resize(at + 8);
  cell_fixed_.resize(at + 8);
  // The old list's row ranges were read by collect_springs; from here on the new list's.
  offset_.assign(cell_of_.size() + 1, 0);
}

void NeighborList::bin_rows(const std::vector<Vec3>& pos, const std::vector<double>& radius,
                            const std::vector<uint8_t>& fixed, size_t r0, size_t r1, Part& part) {
  // The binned particles with their positions, radii and fixed flags copied alongside, so that
  // the candidate loop reads contiguous memory.
  for (size_t i = r0; i < r1; ++i) {
    if (is_large_[i]) continue;
    const size_t at = part.in_cell[static_cast<size_t>(cell_of_[i])]++;
    cell_members_[at] = static_cast<int32_t>(i);
    cell_x_[at] = pos[i].x;
    cell_y_[at] = pos[i].y;
    cell_z_[at] = pos[i].z;
    cell_r_[at] = radius[i];
    cell_fixed_[at] = fixed[i];
  }
}

void NeighborList::fill_rows(const Box& box, const std::vector<Vec3>& pos, const std::vector<double>& radius,
                             const std::vector<uint8_t>& fixed, size_t row_begin, size_t row_end, Part& part) {
  part.begin = row_begin;
  part.end = row_end;
  std::vector<int32_t>& jv = part.j;
  std::vector<uint8_t>& iv = part.image;
  const int* nc = nc_;
  const double* cl = cl_;
  const double r_small = r_small_;
  size_t count = 0;
  const double len[3] = {box.length(0), box.length(1), box.length(2)};
  const double half[3] = {0.5 * len[0], 0.5 * len[1], 0.5 * len[2]};
  const bool per[3] = {box.periodic[0], box.periodic[1], box.periodic[2]};
  auto image_of = [&](double& d, int k) {
    // Minimum image along a periodic axis: the shift code and the shifted difference.
    const int s = !per[k] ? 0 : (d > half[k] ? -1 : (d < -half[k] ? 1 : 0));
    d = s == -1 ? d - len[k] : (s == 1 ? d + len[k] : d);
    return s;
  };
  auto try_pair = [&](size_t i, size_t jj) {
    if (fixed[i] && fixed[jj]) return;
    Vec3 d = pos[i] - pos[jj];
    const int sx = image_of(d.x, 0), sy = image_of(d.y, 1), sz = image_of(d.z, 2);
    const double cut = radius[i] + radius[jj] + skin_;
    if (norm2(d) < cut * cut) {
      if (jv.size() <= count) { jv.resize(2 * count + 64); iv.resize(2 * count + 64); }
      jv[count] = static_cast<int32_t>(jj);
      iv[count] = static_cast<uint8_t>(image_code(sx, sy, sz));
      ++count;
    }
  };

  auto reach_of = [&](double r, int* reach) {
    for (int k = 0; k < 3; ++k) reach[k] = std::min(static_cast<int>(std::ceil(r / cl[k] - 1e-12)), 2047);
  };
  int reach_small[3];
  reach_of(2 * r_small + skin_, reach_small);
  int cx_list[4096], cy_list[4096], cz_list[4096];
  for (size_t i = row_begin; i < row_end; ++i) {
    const bool large = is_large_[i] != 0;
    const int c0 = cell_coord(pos[i], 0), c1 = cell_coord(pos[i], 1), c2 = cell_coord(pos[i], 2);
    int reach[3] = {reach_small[0], reach_small[1], reach_small[2]};
    if (large) reach_of(radius[i] + r_small + skin_, reach);
    const int nx = neighbor_cells(c0, reach[0], nc[0], box.periodic[0], cx_list);
    const int ny = neighbor_cells(c1, reach[1], nc[1], box.periodic[1], cy_list);
    const int nz = neighbor_cells(c2, reach[2], nc[2], box.periodic[2], cz_list);
    const double xi = pos[i].x, yi = pos[i].y, zi = pos[i].z, ri = radius[i];
    const bool fi = fixed[i] != 0;
    // Small-small pairs belong to the lower index (a candidate jj <= i is skipped); small-large
    // pairs to the large particle, whose row takes every small candidate.
    const int32_t jmin = large ? -1 : static_cast<int32_t>(i);
    for (int a = 0; a < nz; ++a)
      for (int b = 0; b < ny; ++b)
        for (int e = 0; e < nx;) {
          // Consecutive x cells are consecutive in the cell order: one contiguous range.
          int e1 = e + 1;
          while (e1 < nx && cx_list[e1] == cx_list[e1 - 1] + 1) ++e1;
          const size_t m0 = cell_start_[cell_index(cx_list[e], cy_list[b], cz_list[a])];
          const size_t m1 = cell_start_[cell_index(cx_list[e1 - 1], cy_list[b], cz_list[a]) + 1];
          e = e1;
          if (jv.size() < count + (m1 - m0) + 8) {
            jv.resize(2 * (count + (m1 - m0)) + 64);
            iv.resize(jv.size());
          }
          int32_t* jo = jv.data();
          uint8_t* io = iv.data();
          size_t m = m0;
#ifdef GS_AVX512_CANDIDATES
          // Eight candidates at a time, the same arithmetic as the scalar loop below (so the
          // same list): minimum image by compare and masked add, the kept ones compressed.
          for (; m < m1; m += 8) {
            const __mmask8 lanes = static_cast<__mmask8>(m1 - m >= 8 ? 0xff : (1u << (m1 - m)) - 1);
            __m512d d[3] = {_mm512_sub_pd(_mm512_set1_pd(xi), _mm512_loadu_pd(&cell_x_[m])),
                            _mm512_sub_pd(_mm512_set1_pd(yi), _mm512_loadu_pd(&cell_y_[m])),
                            _mm512_sub_pd(_mm512_set1_pd(zi), _mm512_loadu_pd(&cell_z_[m]))};
            __m256i code = _mm256_set1_epi32(13);
            const int weight[3] = {9, 3, 1};
            for (int k = 0; k < 3; ++k) {
              if (!per[k]) continue;
              const __mmask8 hi = _mm512_cmp_pd_mask(d[k], _mm512_set1_pd(half[k]), _CMP_GT_OQ);
              const __mmask8 lo = _mm512_cmp_pd_mask(d[k], _mm512_set1_pd(-half[k]), _CMP_LT_OQ);
              d[k] = _mm512_mask_sub_pd(d[k], hi, d[k], _mm512_set1_pd(len[k]));
              d[k] = _mm512_mask_add_pd(d[k], lo, d[k], _mm512_set1_pd(len[k]));
              code = _mm256_mask_sub_epi32(code, hi, code, _mm256_set1_epi32(weight[k]));
              code = _mm256_mask_add_epi32(code, lo, code, _mm256_set1_epi32(weight[k]));
            }
            const __m512d r2 = _mm512_fmadd_pd(d[2], d[2], _mm512_fmadd_pd(d[1], d[1], _mm512_mul_pd(d[0], d[0])));
            const __m512d cut = _mm512_add_pd(_mm512_add_pd(_mm512_set1_pd(ri), _mm512_loadu_pd(&cell_r_[m])), _mm512_set1_pd(skin_));
            const __m256i jj = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(&cell_members_[m]));
            __mmask8 keep = static_cast<__mmask8>(lanes & _mm512_cmp_pd_mask(r2, _mm512_mul_pd(cut, cut), _CMP_LT_OQ) &
                                                  _mm256_cmpgt_epi32_mask(jj, _mm256_set1_epi32(jmin)));
            if (fi) {
              const __m128i fx = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(&cell_fixed_[m]));
              keep = static_cast<__mmask8>(keep & _mm_cmpeq_epi8_mask(fx, _mm_setzero_si128()));
            }
            _mm256_storeu_si256(reinterpret_cast<__m256i*>(jo + count), _mm256_maskz_compress_epi32(keep, jj));
            _mm_storel_epi64(reinterpret_cast<__m128i*>(io + count), _mm256_cvtepi32_epi8(_mm256_maskz_compress_epi32(keep, code)));
            count += static_cast<size_t>(__builtin_popcount(keep));
          }
#endif
          for (; m < m1; ++m) {
            const int32_t jj = cell_members_[m];
            double d[3] = {xi - cell_x_[m], yi - cell_y_[m], zi - cell_z_[m]};
            const int sx = image_of(d[0], 0), sy = image_of(d[1], 1), sz = image_of(d[2], 2);
            const double cut = ri + cell_r_[m] + skin_;
            const bool keep = jj > jmin && !(fi && cell_fixed_[m]) && d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < cut * cut;
            // Written unconditionally, kept by advancing the count: no unpredictable branch.
            jo[count] = jj;
            io[count] = static_cast<uint8_t>(image_code(sx, sy, sz));
            count += keep ? 1 : 0;
          }
        }
    if (large)
      for (int32_t jj : large_)
        if (static_cast<size_t>(jj) > i) try_pair(i, static_cast<size_t>(jj));
    offset_[i + 1] = count;  // within the part; join() adds the part's base
  }
  part.count = count;
}

void NeighborList::join(const std::vector<Vec3>& pos, size_t t) {
  // Every thread copies its own part into place (its rows were written by its core).
#pragma omp single
  {
    size_t total = 0;
    for (Part& q : parts_) {
      q.base = total;
      total += q.count;
    }
    j_.resize(total);
    image_.resize(total);
    history_.resize(total);
    ref_pos_.resize(pos.size());
  }
  const Part& q = parts_[t];
  std::copy(q.j.begin(), q.j.begin() + static_cast<long>(q.count), j_.begin() + static_cast<long>(q.base));
  std::copy(q.image.begin(), q.image.begin() + static_cast<long>(q.count), image_.begin() + static_cast<long>(q.base));
  std::fill(history_.begin() + static_cast<long>(q.base), history_.begin() + static_cast<long>(q.base + q.count), Vec3{});
  for (size_t i = q.begin; i < q.end; ++i) offset_[i + 1] += q.base;
#pragma omp barrier
  // Carry the contact history over, pair by pair (a pair stored the other way round has the
  // opposite spring: it is the displacement of the row particle relative to the other).  Each
  // carried pair has its own slot, so the threads share them out.
  for (const Carried& cp : q.carried) {
    bool swapped = false;
    const long slot = find(cp.i, cp.j, &swapped);
    if (slot >= 0) history_[static_cast<size_t>(slot)] = swapped ? -cp.h : cp.h;
  }
  std::copy(pos.begin() + static_cast<long>(q.begin), pos.begin() + static_cast<long>(q.end),
            ref_pos_.begin() + static_cast<long>(q.begin));
#pragma omp single
  ++builds_;
}

namespace {
bool finite(const ListFrame& f) {
  return std::isfinite(f.shift.x) && std::isfinite(f.shift.y) && std::isfinite(f.shift.z) &&
         std::isfinite(f.shear.x) && std::isfinite(f.shear.y) && std::isfinite(f.shear.z);
}
}  // namespace

double NeighborList::skin_limit(const ListFrame& f) const {
  const double g = norm(f.shear);
  if (!finite(f) || (g > 0 && z_periodic_)) return -std::numeric_limits<double>::infinity();
  return 0.5 * (skin_ - g * (2 * r_max_ + skin_));
}

bool NeighborList::needs_rebuild(const std::vector<Vec3>& pos, size_t b, size_t e, const ListFrame& f) const {
  if (ref_pos_.size() != pos.size()) return true;
  // A NaN frame (never made by the engine) would hide every move: its limit is -infinity.
  const double lim = skin_limit(f);
  if (!(lim > 0)) return true;
  const double lim2 = lim * lim;
  const double* X = &pos[0].x;
  const double* R = &ref_pos_[0].x;
  const double sx = f.shift.x, sy = f.shift.y, sz = f.shift.z, gx = f.shear.x, gy = f.shear.y, gz = f.shear.z;
  // Every particle tested, no early exit: the loop vectorizes and is cheaper than the branch.
  int moved = 0;
#pragma omp simd reduction(| : moved)
  for (size_t i = b; i < e; ++i) {
    const double z0 = R[3 * i + 2];
    const double dx = X[3 * i] - R[3 * i] - sx - gx * z0, dy = X[3 * i + 1] - R[3 * i + 1] - sy - gy * z0,
                 dz = X[3 * i + 2] - z0 - sz - gz * z0;
    moved |= dx * dx + dy * dy + dz * dz > lim2 ? 1 : 0;
  }
  return moved != 0;
}

double NeighborList::max_displacement2(const std::vector<Vec3>& pos, size_t b, size_t e, const ListFrame& f) const {
  if (ref_pos_.size() != pos.size() || !finite(f)) return std::numeric_limits<double>::infinity();
  const double* X = &pos[0].x;
  const double* R = &ref_pos_[0].x;
  const double sx = f.shift.x, sy = f.shift.y, sz = f.shift.z, gx = f.shear.x, gy = f.shear.y, gz = f.shear.z;
  double m2 = 0;
#pragma omp simd reduction(max : m2)
  for (size_t i = b; i < e; ++i) {
    const double z0 = R[3 * i + 2];
    const double dx = X[3 * i] - R[3 * i] - sx - gx * z0, dy = X[3 * i + 1] - R[3 * i + 1] - sy - gy * z0,
                 dz = X[3 * i + 2] - z0 - sz - gz * z0;
    m2 = std::max(m2, dx * dx + dy * dy + dz * dz);
  }
  return m2;
}

long NeighborList::find(int32_t i, int32_t jj, bool* swapped) const {
  for (int pass = 0; pass < 2; ++pass) {
    const int32_t a = pass == 0 ? i : jj, b = pass == 0 ? jj : i;
    if (a < 0 || static_cast<size_t>(a) + 1 >= offset_.size()) continue;
    for (size_t k = offset_[a]; k < offset_[a + 1]; ++k)
      if (j_[k] == b) {
        if (swapped) *swapped = pass == 1;
        return static_cast<long>(k);
      }
  }
  return -1;
}

}  // namespace gs
