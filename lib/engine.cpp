#include "engine.hpp"

#include "errors.hpp"
#include "units.hpp"

#include <omp.h>

#if defined(__AVX512F__) && defined(__AVX512VL__) && defined(__AVX512BW__)
#include <immintrin.h>
#define GS_AVX512_TRANSPOSE 1
#endif

#include <algorithm>
#include <atomic>
#include <thread>
#include <cmath>
#include <limits>
#include <sstream>
#include <type_traits>

namespace gs {

namespace {

constexpr int kBlock = 64;        ///< contacts per block: staged inputs and results stay in L1
/// Distance between two field arrays of a block, in doubles.  Not a multiple of 64 bytes times
/// a power of two: with a stride of kBlock (512 bytes) the 44 arrays a contact touches fall into
/// 8 of the L1 cache's 64 sets.
constexpr int kFieldStride = kBlock + 8;
constexpr int kBlockFields = 23;  ///< result arrays per block (BlockField)
constexpr int kStageFields = 21;  ///< staged input arrays per block (StageField)
/// Two threads in tiles: how far thread 0's share of the estimated cost may move from one half
/// as the split follows the threads' speeds.  0.12 admits speeds in a ratio up to 1.6 at
/// least (the cores of the bench machine were seen 1.4 apart); each slab in the range pays
/// ~8 % more for summing the slab below's pairs apart (docs/performance.md, session 7).
constexpr double kSplitReach = 0.12;

std::string fmt(double v) {
  std::ostringstream s;
  s.precision(6);
  s << v;
  return s.str();
}

}  // namespace

void validate_state(const StaticData& st, const Frame& f, double overlap_tol, const std::string& what) {
  const ParticleTable& P = st.particles;
  const size_t n = P.size();
  if (P.radius.size() != n || P.mass.size() != n || P.species.size() != n || P.fixed.size() != n ||
      P.spring_k.size() != n || P.spring_anchor.size() != n)
    throw InputError(what + ": particle table columns have different lengths");
  if (f.position.size() != n || f.velocity.size() != n || f.omega.size() != n)
    throw InputError(what + ": frame arrays do not match the particle count " + std::to_string(n));
  if (n == 0) throw PhysicsError(what + ": no particles");
  const Box& b = st.setup.box;
  for (int k = 0; k < 3; ++k)
    if (!(b.hi[k] > b.lo[k]) || !std::isfinite(b.lo[k]) || !std::isfinite(b.hi[k]))
      throw PhysicsError(what + ": box is empty or not finite along axis " + std::to_string(k));
  if (!(st.setup.dt > 0) || !std::isfinite(st.setup.dt)) throw UsageError(what + ": time step must be > 0");
  if (!isfinite(st.setup.gravity)) throw PhysicsError(what + ": gravity is not finite");
  st.materials.validate();
  const int ns = st.materials.size();
  for (size_t i = 0; i < n; ++i) {
    const std::string who = what + ": particle " + std::to_string(P.id[i]);
    if (!(P.radius[i] > 0) || !std::isfinite(P.radius[i])) throw PhysicsError(who + " has radius " + fmt(P.radius[i]));
    if (!(P.mass[i] > 0) || !std::isfinite(P.mass[i])) throw PhysicsError(who + " has mass " + fmt(P.mass[i]));
    if (P.species[i] < 0 || P.species[i] >= ns) throw PhysicsError(who + " has unknown species " + std::to_string(P.species[i]));
    if (!isfinite(f.position[i]) || !isfinite(f.velocity[i]) || !isfinite(f.omega[i]))
      throw PhysicsError(who + " has a non-finite position or velocity");
    if (!(P.spring_k[i] >= 0) || std::isnan(P.spring_anchor[i]) || std::isinf(P.spring_anchor[i]))
      throw PhysicsError(who + " has an invalid spring");
    for (int k = 0; k < 3; ++k)
      if (f.position[i][k] < b.lo[k] || f.position[i][k] > b.hi[k])
        throw PhysicsError(who + " is outside the box (" + "xyz"[k] + " = " + fmt(f.position[i][k]) + ")");
  }
  for (int k = 0; k < 3; ++k) {
    if (!b.periodic[k]) continue;
    double rmax = 0;
    for (double r : P.radius) rmax = std::max(rmax, r);
    if (b.length(k) <= 2 * (2 * rmax + 0.1))
      throw PhysicsError(what + ": periodic box length along " + std::string(1, "xyz"[k]) +
                         " is too small for the largest particle (need > " + fmt(2 * (2 * rmax + 0.1)) + ")");
  }
  // Overlaps, through a neighbour list with zero skin.
  std::vector<Vec3> pos = f.position;
  NeighborList nl;
  NeighborListParams np;
  np.skin = 0;
  nl.build(b, pos, P.radius, P.fixed, np);
  for (size_t i = 0; i < n; ++i)
    for (size_t k = nl.begin(i); k < nl.end(i); ++k) {
      const size_t j = static_cast<size_t>(nl.j(k));
      const double d = norm(pos[i] - pos[j] + nl.shift(k));
      const double delta = P.radius[i] + P.radius[j] - d;
      const double rmin = std::min(P.radius[i], P.radius[j]);
      if (delta > overlap_tol * rmin)
        throw PhysicsError(what + ": particles " + std::to_string(P.id[i]) + " and " + std::to_string(P.id[j]) +
                           " overlap by " + fmt(delta) + " (more than " + fmt(overlap_tol) + " of the smaller radius)");
    }
}

Engine::Engine(const StaticData& st, const Frame& start, const EngineParams& p)
    : st_(st), p_(p), table_(st.materials) {
  validate_state(st, start, p.overlap_tolerance, "initial state");
  if (p.threads < 1) throw UsageError("threads must be >= 1");
  if (p.sample_interval < 0) throw UsageError("sample interval must be >= 0");
  n_ = st.particles.size();
  box_ = st.setup.box;
  for (int k = 0; k < 3; ++k) period_[k] = box_.periodic[k] ? box_.length(k) : 0.0;
  uniform_table_ = std::all_of(table_.c.begin(), table_.c.end(), [&](const PairConstants& c) {
    const PairConstants& a = table_.c.front();
    return c.kn_per_mass == a.kn_per_mass && c.gn_per_mass == a.gn_per_mass && c.kt_over_kn == a.kt_over_kn &&
           c.gt_over_gn == a.gt_over_gn && c.mu == a.mu;
  });
  g_ = st.setup.gravity;
  dt_ = st.setup.dt;
  time_ = start.time;
  step_ = start.step;
  rng_ = start.rng_state;
  dissipated_ = start.diag.dissipated;
  work_ext_ = start.diag.work_external;

  const ParticleTable& P = st.particles;
  x_ = start.position;
  v_ = start.velocity;
  w_ = start.omega;
  vp_ = v_;
  wp_ = w_;
  radius_ = P.radius;
  {
    // The sort grid: about one bulk diameter (the median radius; radii never change, so once).
    std::vector<double> r(radius_);
    std::nth_element(r.begin(), r.begin() + static_cast<long>(n_ / 2), r.end());
    sort_cell_ = std::max(2 * r[n_ / 2], 1e-9);
  }
  // Radii never change: the neighbour list's small/large split is found once.
  p_.neighbor.small_radius = NeighborList::small_radius(radius_, p_.neighbor);
  mass_ = P.mass;
  species_ = P.species;
  fixed_ = P.fixed;
  spring_k_ = P.spring_k;
  anchor_ = P.spring_anchor;
  inv_m_.resize(n_);
  inv_i_.resize(n_);
  inertia_.resize(n_);
  for (size_t i = 0; i < n_; ++i) {
    inertia_[i] = sphere_inertia(mass_[i], radius_[i]);
    inv_m_[i] = fixed_[i] ? 0.0 : 1.0 / mass_[i];
    inv_i_[i] = fixed_[i] ? 0.0 : 1.0 / inertia_[i];
    if (fixed_[i]) { v_[i] = vp_[i] = w_[i] = wp_[i] = Vec3{}; }
    if (std::isinf(spring_k_[i])) { v_[i].z = 0; vp_[i].z = 0; }
  }
  fspring_.assign(n_, 0.0);
  track_slot_.assign(n_, -1);
  for (size_t i = 0; i < n_; ++i)
    if (!fixed_[i] && spring_k_[i] != 0) {
      track_slot_[i] = static_cast<int32_t>(tracked_.size());
      tracked_.push_back(static_cast<int32_t>(i));
    }
  series_.tracked = tracked_;
  acc_.assign(tracked_.size(), SeriesAcc{});
  trk_fn_.assign(tracked_.size(), Vec3{});
  trk_ft_.assign(tracked_.size(), Vec3{});
  trk_nc_.assign(tracked_.size(), 0.0);
  slab_sum_.assign(tracked_.size(), 0.0);
  slab_cnt_.assign(tracked_.size(), 0.0);

  nthreads_ = p.threads;
  if (nthreads_ > 1) {
    // The row split and the two wavefronts need the whole team: refuse before any output.
    int team = 0;
#pragma omp parallel num_threads(nthreads_)
    {
#pragma omp single
      team = omp_get_num_threads();
    }
    if (team != nthreads_) throw_short_team();
  }
  if (p.tile_steps < 1) throw UsageError("tile steps must be >= 1");
  if (std::isnan(p.thread1_speed)) throw UsageError("thread 1's speed must be a number");
  if (p.thread1_speed > 0) split_rate_[1] = p.thread1_speed;
  if (p.fill_ahead < 0 || p.fill_ahead > 3) throw UsageError("fill_ahead must be 0, 1, 2 or 3");
  tf_.assign(nthreads_, std::vector<Vec3>(nthreads_ > 1 ? n_ : 0));
  tt_.assign(nthreads_, std::vector<Vec3>(nthreads_ > 1 ? n_ : 0));
  tcontacts_.assign(nthreads_, ContactList{});
  tsums_.assign(nthreads_, ThreadSums{});
  tkick_.assign(static_cast<size_t>(nthreads_), ThreadKick{});
  tacc_.assign(2 * static_cast<size_t>(nthreads_), TileAcc{});
  window_.assign(static_cast<size_t>(nthreads_), {0, 0});
  ttrack_fn_.assign(nthreads_, std::vector<Vec3>(tracked_.size()));
  ttrack_ft_.assign(nthreads_, std::vector<Vec3>(tracked_.size()));
  ttrack_nc_.assign(nthreads_, std::vector<double>(tracked_.size()));
  f_.assign(n_, Vec3{});
  t_.assign(n_, Vec3{});
  perm_.resize(n_);
  inv_perm_.resize(n_);
  for (size_t i = 0; i < n_; ++i) perm_[i] = inv_perm_[i] = static_cast<int32_t>(i);
  tracked_int_ = tracked_;
  if (!start.force.empty()) {
    if (start.force.size() != n_ || start.torque.size() != n_)
      throw InputError("initial state: force/torque arrays do not match the particle count");
    f_ = start.force;
    t_ = start.torque;
  }

  rebuild();
  // Contact springs of the start frame (a resumed or forked run) go into the new list.
  const ContactList& c = start.contacts;
  for (size_t k = 0; k < c.size(); ++k) {
    bool swapped = false;
    if (c.i[k] < 0 || c.j[k] < 0 || static_cast<size_t>(c.i[k]) >= n_ || static_cast<size_t>(c.j[k]) >= n_)
      throw InputError("initial state: contact refers to a particle row out of range");
    const long slot = nl_.find(inv_perm_[c.i[k]], inv_perm_[c.j[k]], &swapped);
    if (slot < 0)
      throw InputError("initial state: contact (" + std::to_string(c.i[k]) + ", " + std::to_string(c.j[k]) +
                       ") is not a neighbour pair; the frame is inconsistent");
    nl_.history(static_cast<size_t>(slot)) = swapped ? -c.spring[k] : c.spring[k];
  }
  sync_pair_flags();
  if (start.force.empty()) {
    // Fresh start: forces of the initial state, springs not advanced (nothing has moved yet).
    if (tiled()) slab_forces(true, 0.0); else compute_forces(true, 0.0);
    prev_dissipation_power_ = last_dissipation_power_;
  } else {
    // Resume: the stored forces (permuted with the rest above) are those the next half-kick needs.
    contacts_ = start.contacts;
    elastic_ = start.diag.elastic;
    n_contacts_ = c.size();
    prev_dissipation_power_ = start.diag.dissipation_power;
    last_dissipation_power_ = start.diag.dissipation_power;
    for (size_t i = 0; i < n_; ++i) {
      if (fixed_[i] || spring_k_[i] == 0) continue;
      // A held height's constraint force is refreshed at the first step; it does no work.
      fspring_[i] = std::isinf(spring_k_[i]) ? 0.0 : -spring_k_[i] * (x_[i].z - anchor_[i]);
    }
  }
  partition_rows();  // now that the flags know the contacts
  partition_slabs();
}

void Engine::rebuild() { rebuild_at(step_); }

void Engine::rebuild_at(int64_t s) {
  // Called by every thread of a team, or outside any parallel region: the neighbour list's
  // rows and the passes over the pairs are split between the threads, the rest done by one.
#pragma omp single
  {
    for (size_t i = 0; i < n_; ++i) x_[i] = box_.wrap(x_[i]);
    list_step_ = s;
    sort_spatially(order_scratch_);
    fit_list_frame();
    expand_per_coordinate();
  }
  nl_.build(box_, x_, radius_, fixed_, p_.neighbor, &order_scratch_);
  pair_constants();
  sync_pair_flags();
  partition_rows();
  partition_slabs();
#pragma omp single
  {
    late_trip_ = false;
    tile_v2_ = tile_d2_ = -1;  // both are taken in the new build's frame
  }
}

namespace {
template <class T>
void apply_order(std::vector<T>& a, const std::vector<int32_t>& order, std::vector<T>& scratch) {
  scratch.resize(a.size());
  for (size_t k = 0; k < a.size(); ++k) scratch[k] = a[static_cast<size_t>(order[k])];
  a.swap(scratch);
}
}  // namespace

void Engine::fit_list_frame() {
  // The skin test's frame follows the flow's velocity profile: a velocity u + z G, G the
  // least-squares slope of each velocity component on height (the fixed base's zeros
  // included), u the middle of what is left, so the largest speed relative to the frame is as
  // small as that slope allows.  In the chute that speed falls from 3.5 in the lab frame (1.9
  // relative to a uniform frame) to ~1.0, for a shear of ~0.09 that costs the skin only
  // |G| tau (2 r_max + skin) (NeighborList::needs_rebuild).  The sheared frame is taken only
  // if the skin lasts longer in it at the build's speeds, 2 |v - u - z G|_max + |G| (2 r_max +
  // skin) against 2 |v - u0|_max for the best uniform frame u0: a few large spheres in a
  // strongly sheared flow may make the uniform one better.  It is a pure function of the
  // state, summed in the sorted order, so a resumed run, which builds at the same step from
  // the same state, tests in the same frame.
  list_u_ = list_g_ = Vec3{};
  if (!p_.moving_list_frame || n_ == 0) return;
  const auto finite = [](const Vec3& a) { return std::isfinite(a.x) && std::isfinite(a.y) && std::isfinite(a.z); };
  // The middle of v - z g, and the largest speed relative to the frame it makes.
  const auto centre = [&](const Vec3& g, Vec3& u) {
    Vec3 lo = v_[0] - x_[0].z * g, hi = lo;
    for (size_t i = 1; i < n_; ++i) {
      const Vec3 r = v_[i] - x_[i].z * g;
      lo = {std::min(lo.x, r.x), std::min(lo.y, r.y), std::min(lo.z, r.z)};
      hi = {std::max(hi.x, r.x), std::max(hi.y, r.y), std::max(hi.z, r.z)};
    }
    u = 0.5 * (lo + hi);
    double m2 = 0;
    for (size_t i = 0; i < n_; ++i) m2 = std::max(m2, norm2(v_[i] - x_[i].z * g - u));
    return std::sqrt(m2);
  };
  Vec3 u0;
  const double rate0 = 2 * centre(Vec3{}, u0);
  if (!finite(u0) || !std::isfinite(rate0)) return;
  list_u_ = u0;
  if (!p_.sheared_list_frame || box_.periodic[2] || n_ < 2) return;
  double zm = 0, rmax = 0;
  Vec3 vm{};
  for (size_t i = 0; i < n_; ++i) {
    zm += x_[i].z;
    vm = vm + v_[i];
    rmax = std::max(rmax, radius_[i]);
  }
  zm /= static_cast<double>(n_);
  vm = vm / static_cast<double>(n_);
  double szz = 0;
  Vec3 szv{};
  for (size_t i = 0; i < n_; ++i) {
    const double dz = x_[i].z - zm;
    szz += dz * dz;
    szv = szv + dz * (v_[i] - vm);
  }
  if (!(szz > 0)) return;
  const Vec3 g = szv / szz;
  Vec3 u;
  const double rate = 2 * centre(g, u) + norm(g) * (2 * rmax + p_.neighbor.skin);
  if (finite(g) && finite(u) && rate < rate0) {
    list_u_ = u;
    list_g_ = g;
  }
}

void Engine::sort_spatially(std::vector<int32_t>& old_to_new) {
  // Key: the particle's cell on a grid of about one bulk diameter, the sweep coordinate
  // slowest; ties broken by particle-table row, so the order depends on the positions only
  // (and a resumed run, which starts from table order, reaches exactly the same order at its
  // first build).  The time tiles' slabs are layers of consecutive rows, so the sweep
  // coordinate decides their size.  It is z (horizontal layers), unless x is periodic and more
  // than twice the bed's height: then it is x folded at the periodic seam, |x - x_seam|, so
  // that each layer is the pair of vertical sheets at the same distance (in fine cells) either
  // side of the seam, and a pair joins layers no further apart than its particles' x cells
  // are.  A long chute's layers then hold as many particles as a short one's (2 Ly H against
  // Lx Ly).  The height is the highest particle's, so a particle flung far above the bed can
  // switch a build back to z: a pure function of the positions still.
  const double cell = sort_cell_;
  double zlo = box_.lo.z, zhi = box_.lo.z;
  for (size_t i = 0; i < n_; ++i) {
    zlo = std::min(zlo, x_[i].z);
    zhi = std::max(zhi, x_[i].z);
  }
  const int64_t nx = std::max<int64_t>(1, static_cast<int64_t>(box_.length(0) / cell));
  const int64_t ny = std::max<int64_t>(1, static_cast<int64_t>(box_.length(1) / cell));
  const int64_t nz = static_cast<int64_t>((zhi - zlo) / cell) + 1;
  fold_x_ = box_.periodic[0] && nx >= 8 && 2 * (zhi - zlo) < box_.length(0);
  // Folded layers half a cell thick: the greedy slab cut then finds slabs about one
  // interaction range thick (55 slabs on the 4x chute against 43 with whole cells).
  const double fcell = 0.5 * cell;
  const int64_t nf = std::max<int64_t>(1, static_cast<int64_t>(box_.length(0) / fcell));
  sort_key_.resize(n_);
  int64_t cells = 1;
  for (size_t i = 0; i < n_; ++i) {
    const int64_t cy = std::min(ny - 1, std::max<int64_t>(0, static_cast<int64_t>((x_[i].y - box_.lo.y) / cell)));
    const int64_t cz = std::min(nz - 1, std::max<int64_t>(0, static_cast<int64_t>((x_[i].z - zlo) / cell)));
    if (fold_x_) {
      const int64_t cf = std::min(nf - 1, std::max<int64_t>(0, static_cast<int64_t>((x_[i].x - box_.lo.x) / fcell)));
      const int64_t mirror = nf - 1 - cf;
      const int64_t layer = std::min(cf, mirror), side = cf > mirror ? 1 : 0;
      sort_key_[i] = ((layer * nz + cz) * ny + cy) * 2 + side;
    } else {
      const int64_t cx = std::min(nx - 1, std::max<int64_t>(0, static_cast<int64_t>((x_[i].x - box_.lo.x) / cell)));
      sort_key_[i] = (cz * ny + cy) * nx + cx;
    }
    cells = std::max(cells, sort_key_[i] + 1);
  }
  order_.resize(n_);
  if (cells <= 8 * static_cast<int64_t>(n_) + 64) {
    // A counting sort by cell, filled in particle-table order: the order by (cell, table
    // row), which a comparison sort of the same keys gives, in linear time.
    cell_fill_.assign(static_cast<size_t>(cells) + 1, 0);
    for (size_t i = 0; i < n_; ++i) ++cell_fill_[static_cast<size_t>(sort_key_[i]) + 1];
    for (size_t c = 0; c < static_cast<size_t>(cells); ++c) cell_fill_[c + 1] += cell_fill_[c];
    for (size_t r = 0; r < n_; ++r) {
      const int32_t i = inv_perm_[r];
      order_[static_cast<size_t>(cell_fill_[static_cast<size_t>(sort_key_[static_cast<size_t>(i)])]++)] = i;
    }
  } else {
    // A particle far above the rest (cells beyond 8 per particle): sort the keys instead.
    for (size_t i = 0; i < n_; ++i) sort_key_[i] = sort_key_[i] * static_cast<int64_t>(n_) + perm_[i];
    for (size_t i = 0; i < n_; ++i) order_[i] = static_cast<int32_t>(i);
    std::sort(order_.begin(), order_.end(), [&](int32_t a, int32_t b) { return sort_key_[a] < sort_key_[b]; });
  }
  old_to_new.resize(n_);
  for (size_t k = 0; k < n_; ++k) old_to_new[static_cast<size_t>(order_[k])] = static_cast<int32_t>(k);
  apply_order(x_, order_, vscratch_); apply_order(v_, order_, vscratch_); apply_order(w_, order_, vscratch_);
  apply_order(f_, order_, vscratch_); apply_order(t_, order_, vscratch_);
  apply_order(vp_, order_, vscratch_); apply_order(wp_, order_, vscratch_);
  apply_order(inv_m_, order_, dscratch_); apply_order(inv_i_, order_, dscratch_); apply_order(radius_, order_, dscratch_);
  apply_order(mass_, order_, dscratch_); apply_order(inertia_, order_, dscratch_); apply_order(fspring_, order_, dscratch_);
  apply_order(spring_k_, order_, dscratch_); apply_order(anchor_, order_, dscratch_);
  apply_order(species_, order_, iscratch_); apply_order(track_slot_, order_, iscratch_); apply_order(perm_, order_, iscratch_);
  apply_order(fixed_, order_, uscratch_);
  for (size_t k = 0; k < n_; ++k) inv_perm_[static_cast<size_t>(perm_[k])] = static_cast<int32_t>(k);
  for (size_t s = 0; s < tracked_.size(); ++s) tracked_int_[s] = inv_perm_[static_cast<size_t>(tracked_[s])];
}

std::vector<Vec3> Engine::unpermuted(const std::vector<Vec3>& a) const {
  std::vector<Vec3> out(a.size());
  for (size_t k = 0; k < a.size(); ++k) out[static_cast<size_t>(perm_[k])] = a[k];
  return out;
}

void Engine::pair_constants() {
  // Per pair of the list: its reduced mass and species-pair type (saves a division and
  // three scattered loads per contact and step).
  // (Like the other passes of a rebuild: called by every thread of a team, rows split.)
#pragma omp single
  {
    const size_t np = nl_.size();
    pair_mr_.resize(np);
    pair_type_.resize(np);
    pair_i_.resize(np);
    pair_img_.resize(np);
    pair_rs_.resize(np);
  }
  const uint8_t* img = nl_.image_data();
  const size_t ns = static_cast<size_t>(table_.n);
#pragma omp for schedule(static)
  for (size_t i = 0; i < n_; ++i)
    for (size_t k = nl_.begin(i); k < nl_.end(i); ++k) {
      const size_t j = static_cast<size_t>(nl_.j(k));
      pair_i_[k] = static_cast<int32_t>(i);
      // The list's image code is (sx+1)*9 + (sy+1)*3 + (sz+1); as bit fields it decodes with
      // shifts and masks inside the vectorized loops (no gather from the shift table).
      const int code = img[k];
      pair_img_[k] = (code / 9) | ((code / 3 % 3) << 2) | ((code % 3) << 4);
      pair_rs_[k] = radius_[i] + radius_[j];
      pair_mr_[k] = reduced_mass(inv_m_[i], inv_m_[j]);
      pair_type_[k] = static_cast<int32_t>(static_cast<size_t>(species_[i]) * ns + static_cast<size_t>(species_[j]));
    }
}

void Engine::sync_pair_flags() {
  const size_t np = nl_.size();
#pragma omp single
  pair_flag_.resize(np);
#pragma omp for schedule(static)
  for (size_t k = 0; k < np; ++k) pair_flag_[k] = nl_.history(k) != Vec3{} ? 1 : 0;
}

void Engine::partition_rows() {
  // Contiguous row ranges of about equal cost, fixed for a given list.  The weights are the
  // measured cycles per step of the three kinds of work (docs/performance.md, phase profile):
  // ~3 per list pair (flags pass), ~50 per contact (staging, kernel, accumulation) and ~20 per
  // particle (kicks, body forces); the contacts are the pairs holding a spring now.
  constexpr double kPairCost = 3, kContactCost = 50, kRowCost = 20;
#pragma omp single
  row_cost_.resize(n_);
#pragma omp for schedule(static)
  for (size_t i = 0; i < n_; ++i) {
    double c = kRowCost;
    for (size_t k = nl_.begin(i); k < nl_.end(i); ++k) c += kPairCost + (pair_flag_[k] ? kContactCost : 0.0);
    row_cost_[i] = c;
  }
#pragma omp single
  split_rows();
}

void Engine::split_rows() {
  row_split_.assign(nthreads_ + 1, 0);
  double total = 0;
  for (size_t i = 0; i < n_; ++i) total += row_cost_[i];
  size_t row = 0;
  double acc = 0;
  for (int t = 1; t < nthreads_; ++t) {
    const double target = total * t / nthreads_;
    while (row < n_ && acc + row_cost_[row] <= target) acc += row_cost_[row++];
    row_split_[t] = row;
  }
  row_split_[nthreads_] = n_;
  tcidx_.resize(static_cast<size_t>(nthreads_));
  tblock_.resize(static_cast<size_t>(nthreads_));
  for (int t = 0; t < nthreads_; ++t) {
    tcidx_[t].resize(nl_.begin(row_split_[t + 1]) - nl_.begin(row_split_[t]) + 8);
    tblock_[t].resize((kBlockFields + kStageFields) * kFieldStride);
  }
}

namespace {

// Results of the contact kernel for one block of contacts, one array of kBlock per field.
enum BlockField {
  bFnx, bFny, bFnz, bFtx, bFty, bFtz, bTix, bTiy, bTiz, bTjx, bTjy, bTjz,
  bHx, bHy, bHz, bNx, bNy, bNz, bAi, bDelta, bDiss, bLoss, bElastic
};

/// a b + c, rounded once where the hardware has FMA (as the compiler contracts such expressions
/// there), twice where it has not (std::fma would be a slow library call).
[[gnu::always_inline]] inline double madd(double a, double b, double c) {
#ifdef __FMA__
  return std::fma(a, b, c);
#else
  return a * b + c;
#endif
}

/// The periodic shift of a pair along one axis from its bit-coded image (pair_img_): sx * L
/// with sx in {-1, 0, 1}, exactly the neighbour list's shift-table entry.
[[gnu::always_inline]] inline double image_shift(int32_t img, int axis, const double* period) {
  return static_cast<double>(((img >> (2 * axis)) & 3) - 1) * period[axis];
}

// The per-particle inputs of one block of contacts, staged contiguously (one array of kBlock
// per field) so that the kernel loads them as vectors instead of gathering them element by
// element: x_i - x_j, v_i - v_j, w_i, w_j, and the same for the full-step velocities.
enum StageField {
  sDx, sDy, sDz, sDvx, sDvy, sDvz, sWix, sWiy, sWiz, sWjx, sWjy, sWjz,
  sDvpx, sDvpy, sDvpz, sWpix, sWpiy, sWpiz, sWpjx, sWpjy, sWpjz
};

#ifdef GS_AVX512_TRANSPOSE
/// Components of the Vec3s A[idx[0..7]] as three vectors: eight 3-wide loads (masked, so the
/// last particle's load does not read past the array) and a 4x8 transpose, which is cheaper
/// than three 8-wide gathers.
[[gnu::always_inline]] inline void load_xyz8(const double* A, const int32_t* idx, __m512d& x, __m512d& y, __m512d& z) {
  auto row = [&](int q) { return _mm256_maskz_loadu_pd(0x7, A + 3 * static_cast<size_t>(idx[q])); };
  const __m512d a0 = _mm512_insertf64x4(_mm512_zextpd256_pd512(row(0)), row(4), 1);  // x0 y0 z0 . x4 y4 z4 .
  const __m512d a1 = _mm512_insertf64x4(_mm512_zextpd256_pd512(row(1)), row(5), 1);
  const __m512d a2 = _mm512_insertf64x4(_mm512_zextpd256_pd512(row(2)), row(6), 1);
  const __m512d a3 = _mm512_insertf64x4(_mm512_zextpd256_pd512(row(3)), row(7), 1);
  const __m512d t0 = _mm512_unpacklo_pd(a0, a1);  // x0 x1 z0 z1 x4 x5 z4 z5
  const __m512d t1 = _mm512_unpackhi_pd(a0, a1);  // y0 y1 . . y4 y5 . .
  const __m512d t2 = _mm512_unpacklo_pd(a2, a3);  // x2 x3 z2 z3 x6 x7 z6 z7
  const __m512d t3 = _mm512_unpackhi_pd(a2, a3);
  const __m512i lo = _mm512_setr_epi64(0, 1, 8, 9, 4, 5, 12, 13), hi = _mm512_setr_epi64(2, 3, 10, 11, 6, 7, 14, 15);
  x = _mm512_permutex2var_pd(t0, lo, t2);
  y = _mm512_permutex2var_pd(t1, lo, t3);
  z = _mm512_permutex2var_pd(t0, hi, t2);
}
#endif

/// Stages the inputs of contacts kk[0, nb) into st (StageField arrays of kBlock).
template <bool kConsistent>
[[gnu::always_inline]] inline void stage_block(const int32_t* kk, int nb, const int32_t* pi, const int32_t* pj,
                                               const double* X, const double* V, const double* W, const double* VP,
                                               const double* WP, double* st) {
  int c = 0;
#ifdef GS_AVX512_TRANSPOSE
  for (; c + 8 <= nb; c += 8) {
    int32_t ii[8], jj[8];
    for (int q = 0; q < 8; ++q) { ii[q] = pi[kk[c + q]]; jj[q] = pj[kk[c + q]]; }
    auto put = [&](int f, __m512d v) { _mm512_storeu_pd(st + f * kFieldStride + c, v); };
    // A[i] - A[j] into fields f, f+1, f+2; or A[i] into fi.. and A[j] into fj..
    auto difference = [&](const double* A, int f) {
      __m512d ax, ay, az, bx, by, bz;
      load_xyz8(A, ii, ax, ay, az);
      load_xyz8(A, jj, bx, by, bz);
      put(f, _mm512_sub_pd(ax, bx)); put(f + 1, _mm512_sub_pd(ay, by)); put(f + 2, _mm512_sub_pd(az, bz));
    };
    auto both = [&](const double* A, int fi, int fj) {
      __m512d x, y, z;
      load_xyz8(A, ii, x, y, z);
      put(fi, x); put(fi + 1, y); put(fi + 2, z);
      load_xyz8(A, jj, x, y, z);
      put(fj, x); put(fj + 1, y); put(fj + 2, z);
    };
    difference(X, sDx);
    difference(V, sDvx);
    both(W, sWix, sWjx);
    if (kConsistent) {
      difference(VP, sDvpx);
      both(WP, sWpix, sWpjx);
    }
  }
#endif
  for (; c < nb; ++c) {
    const size_t i3 = 3 * static_cast<size_t>(pi[kk[c]]), j3 = 3 * static_cast<size_t>(pj[kk[c]]);
    for (int a = 0; a < 3; ++a) {
      st[(sDx + a) * kFieldStride + c] = X[i3 + a] - X[j3 + a];
      st[(sDvx + a) * kFieldStride + c] = V[i3 + a] - V[j3 + a];
      st[(sWix + a) * kFieldStride + c] = W[i3 + a];
      st[(sWjx + a) * kFieldStride + c] = W[j3 + a];
      if (kConsistent) {
        st[(sDvpx + a) * kFieldStride + c] = VP[i3 + a] - VP[j3 + a];
        st[(sWpix + a) * kFieldStride + c] = WP[i3 + a];
        st[(sWpjx + a) * kFieldStride + c] = WP[j3 + a];
      }
    }
  }
}

/// Flags pass over the list pairs [k0, k1), then their compaction: flag 1 if touching; 2 if
/// not touching but touching at the last evaluation (flag 1 before: the contact may have opened
/// and hold a spring to drop); 0 otherwise.  Writes the flagged (1 or 2) pair indices to cidx
/// in list order and returns their number.  Only a pair flagged 1 at the last evaluation can
/// hold a spring (sync_pair_flags() sets the flags from the springs after a rebuild or load).
/// cidx needs room for 8 entries beyond the pairs (whole-vector stores).
size_t flag_pairs(size_t k0, size_t k1, const int32_t* pi, const int32_t* pj, const int32_t* img,
                  const double* period, const double* X, const double* pair_rs, uint8_t* flag, int32_t* cidx) {
  const double P[3] = {period[0], period[1], period[2]};
  size_t k = k0, nc = 0;
#ifdef GS_AVX512_TRANSPOSE
  const __m512d Lx = _mm512_set1_pd(P[0]), Ly = _mm512_set1_pd(P[1]), Lz = _mm512_set1_pd(P[2]);
  const __m256i three = _mm256_set1_epi32(3), one = _mm256_set1_epi32(1);
  const __m256i iota = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  for (; k + 8 <= k1; k += 8) {
    __m512d xi, yi, zi, xj, yj, zj;
    load_xyz8(X, pi + k, xi, yi, zi);
    load_xyz8(X, pj + k, xj, yj, zj);
    const __m256i code = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(img + k));
    // sx * L with sx in {-1, 0, 1}, as image_shift() computes it
    auto shift = [&](int axis, __m512d L) {
      const __m256i sa = _mm256_sub_epi32(_mm256_and_si256(_mm256_srli_epi32(code, 2 * axis), three), one);
      return _mm512_mul_pd(_mm512_cvtepi32_pd(sa), L);
    };
    const __m512d dx = _mm512_add_pd(_mm512_sub_pd(xi, xj), shift(0, Lx));
    const __m512d dy = _mm512_add_pd(_mm512_sub_pd(yi, yj), shift(1, Ly));
    const __m512d dz = _mm512_add_pd(_mm512_sub_pd(zi, zj), shift(2, Lz));
    const __m512d r2 = _mm512_fmadd_pd(dz, dz, _mm512_fmadd_pd(dy, dy, _mm512_mul_pd(dx, dx)));
    const __m512d rs = _mm512_loadu_pd(pair_rs + k);
    const __mmask8 touch = _mm512_cmp_pd_mask(r2, _mm512_mul_pd(rs, rs), _CMP_LT_OQ);
    const __m128i old = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(flag + k));
    const __mmask16 was = _mm_cmpeq_epi8_mask(old, _mm_set1_epi8(1));
    const __mmask16 opened = static_cast<__mmask16>(was & ~touch & 0xff);
    const __m128i nf = _mm_or_si128(_mm_maskz_mov_epi8(touch, _mm_set1_epi8(1)), _mm_maskz_mov_epi8(opened, _mm_set1_epi8(2)));
    _mm_storel_epi64(reinterpret_cast<__m128i*>(flag + k), nf);
    const __mmask8 keep = static_cast<__mmask8>(touch | opened);
    const __m256i kv = _mm256_add_epi32(_mm256_set1_epi32(static_cast<int>(k)), iota);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(cidx + nc), _mm256_maskz_compress_epi32(keep, kv));
    nc += static_cast<size_t>(__builtin_popcount(keep));
  }
#endif
  for (; k < k1; ++k) {
    const size_t i3 = 3 * static_cast<size_t>(pi[k]), j3 = 3 * static_cast<size_t>(pj[k]);
    const double dx = X[i3] - X[j3] + image_shift(img[k], 0, P), dy = X[i3 + 1] - X[j3 + 1] + image_shift(img[k], 1, P),
                 dz = X[i3 + 2] - X[j3 + 2] + image_shift(img[k], 2, P);
    const double r2 = madd(dz, dz, madd(dy, dy, dx * dx));
    const double rs = pair_rs[k];
    const bool touch = r2 < rs * rs;
    flag[k] = touch ? uint8_t{1} : (flag[k] == 1 ? uint8_t{2} : uint8_t{0});
    cidx[nc] = static_cast<int32_t>(k);
    nc += flag[k] != 0;
  }
  return nc;
}

/// The contact kernel over one block of compacted pairs kk[0, nb): everything of a contact
/// that does not touch shared accumulators, vectorized across contacts: the geometry of each
/// contact (normal, overlap, contact-point velocities, torque levers) around contact_kernel()
/// (contact_law.hpp), the one definition of the force law, which is inlined here.  Opened
/// pairs in the block produce values that the caller ignores.  always_inline: GCC inlined it
/// into compute_forces by itself until the law moved out to contact_kernel(), and then stopped
/// (its size estimate grew); forcing it keeps the generated code as it was.
template <bool kConsistent, bool kUniform>
[[gnu::always_inline]] inline void contact_block(const int32_t* kk, int nb, const int32_t* pi, const int32_t* pj,
                                                 const int32_t* img, const double* period, const double* st,
                                                 const double* rad, const Vec3* hist3, const double* mr,
                                                 const int32_t* type, const PairConstants* tab, double dt,
                                                 double* out) {
  const double* H = &hist3[0].x;
  const double* TAB = &tab[0].kn_per_mass;
  constexpr int kTabStride = sizeof(PairConstants) / sizeof(double);
  static_assert(sizeof(PairConstants) == 5 * sizeof(double), "PairConstants: five doubles");
  // One species-pair table entry for all (the common case): broadcast instead of gathered.
  const double u0 = TAB[0], u1 = TAB[1], u2 = TAB[2], u3 = TAB[3], u4 = TAB[4];
  const double P[3] = {period[0], period[1], period[2]};
#pragma omp simd
  for (int c = 0; c < nb; ++c) {
    const int k = kk[c];
    const int k3 = 3 * k;
    const int t5 = kUniform ? 0 : kTabStride * type[k];
    const int32_t im = img[k];
    auto in = [&](int f) { return st[f * kFieldStride + c]; };
    const double dx = in(sDx) + image_shift(im, 0, P), dy = in(sDy) + image_shift(im, 1, P),
                 dz = in(sDz) + image_shift(im, 2, P);
    const double r2 = dx * dx + dy * dy + dz * dz;
    const double ri = rad[pi[k]], rj = rad[pj[k]];
    const double rs = ri + rj;
    const double r = std::sqrt(r2);
    const double inv_r = 1.0 / r;
    const double nx = dx * inv_r, ny = dy * inv_r, nz = dz * inv_r;
    const double delta = rs - r;
    const double ai = ri - 0.5 * delta, aj = rj - 0.5 * delta;
    // vdisp = v_i - v_j - (ai w_i + aj w_j) x n
    double ox = in(sWix) * ai + in(sWjx) * aj, oy = in(sWiy) * ai + in(sWjy) * aj, oz = in(sWiz) * ai + in(sWjz) * aj;
    const double vdx = in(sDvx) - (oy * nz - oz * ny);
    const double vdy = in(sDvy) - (oz * nx - ox * nz);
    const double vdz = in(sDvz) - (ox * ny - oy * nx);
    double vwx = vdx, vwy = vdy, vwz = vdz;
    if (kConsistent) {
      ox = in(sWpix) * ai + in(sWpjx) * aj; oy = in(sWpiy) * ai + in(sWpjy) * aj; oz = in(sWpiz) * ai + in(sWpjz) * aj;
      vwx = in(sDvpx) - (oy * nz - oz * ny);
      vwy = in(sDvpy) - (oz * nx - ox * nz);
      vwz = in(sDvpz) - (ox * ny - oy * nx);
    }
    // The contact law (contact_law.hpp), inlined: the spring hx, hy, hz is updated in place.
    const PairCoefficients pk =
        kUniform ? pair_coefficients(u0, u1, u2, u3, u4, mr[k])
                 : pair_coefficients(TAB[t5 + 0], TAB[t5 + 1], TAB[t5 + 2], TAB[t5 + 3], TAB[t5 + 4], mr[k]);
    double hx = H[k3], hy = H[k3 + 1], hz = H[k3 + 2];
    const ContactResult cr = contact_kernel(pk, delta, nx, ny, nz, vdx, vdy, vdz, vwx, vwy, vwz, dt, hx, hy, hz);
    const double fnx = cr.fnx, fny = cr.fny, fnz = cr.fnz;
    const double ftx = cr.ftx, fty = cr.fty, ftz = cr.ftz;
    // torque lever: tq = -(n x ft)
    const double tqx = -(ny * ftz - nz * fty), tqy = -(nz * ftx - nx * ftz), tqz = -(nx * fty - ny * ftx);
    out[bFnx * kFieldStride + c] = fnx; out[bFny * kFieldStride + c] = fny; out[bFnz * kFieldStride + c] = fnz;
    out[bFtx * kFieldStride + c] = ftx; out[bFty * kFieldStride + c] = fty; out[bFtz * kFieldStride + c] = ftz;
    out[bTix * kFieldStride + c] = tqx * ai; out[bTiy * kFieldStride + c] = tqy * ai; out[bTiz * kFieldStride + c] = tqz * ai;
    out[bTjx * kFieldStride + c] = tqx * aj; out[bTjy * kFieldStride + c] = tqy * aj; out[bTjz * kFieldStride + c] = tqz * aj;
    out[bHx * kFieldStride + c] = hx; out[bHy * kFieldStride + c] = hy; out[bHz * kFieldStride + c] = hz;
    out[bNx * kFieldStride + c] = nx; out[bNy * kFieldStride + c] = ny; out[bNz * kFieldStride + c] = nz;
    out[bAi * kFieldStride + c] = ai;
    out[bDelta * kFieldStride + c] = delta;
    out[bDiss * kFieldStride + c] = cr.dissipation_power;
    out[bLoss * kFieldStride + c] = cr.tangential_loss;
    out[bElastic * kFieldStride + c] = cr.elastic;
  }
}

/// What a recording step keeps of each contact, and where.
struct Recorder {
  ContactList* rec;
  const Vec3* x;          ///< positions (internal order)
  const int32_t* perm;    ///< internal row -> particle-table row
  const int32_t* img;     ///< bit-coded periodic image of each list pair
  const double* period;   ///< box length along periodic axes, 0 along the others
  double* elastic;        ///< sum of the contacts' stored energy
};

/// Adds one block's kernel results to the particles and sums, in list order, and on a
/// recording step (kRecord) keeps each contact's record: a function of its own with restrict
/// pointers so that its loop keeps its pointers in registers (inside force_pass it spilled
/// them).  Forces on particles outside this thread's rows [r0, r1) go to its buffers Fb, Tb.
template <bool kRecord>
void accumulate_block(const int32_t* __restrict kk, int nb, const double* __restrict out,
                      const int32_t* __restrict pi, const int32_t* __restrict pj, const uint8_t* __restrict flag,
                      Vec3* __restrict hist, const int32_t* __restrict type, const double* __restrict mr,
                      const PairConstants* __restrict tab, const int32_t* __restrict track_slot, bool track,
                      size_t r0, size_t r1, Vec3* __restrict F, Vec3* __restrict T, Vec3* __restrict Fb,
                      Vec3* __restrict Tb, Vec3* __restrict tfn, Vec3* __restrict tft, double* __restrict tnc,
                      double& dissipation, double& loss, size_t& contacts, size_t& lo, size_t& hi,
                      const Recorder* recorder) {
  auto o = [&](int f, int c) { return out[f * kFieldStride + c]; };
  for (int c = 0; c < nb; ++c) {
    const size_t k = static_cast<size_t>(kk[c]);
    const size_t i = static_cast<size_t>(pi[k]), j = static_cast<size_t>(pj[k]);
    if (flag[k] != 1) {
      // The contact opened: the energy left in its tangential spring is lost.
      if (hist[k] == Vec3{}) continue;
      const PairConstants& pc = tab[type[k]];
      loss += 0.5 * pc.kt_over_kn * pc.kn_per_mass * mr[k] * norm2(hist[k]);
      hist[k] = Vec3{};
      continue;
    }
    const Vec3 fn{o(bFnx, c), o(bFny, c), o(bFnz, c)};
    const Vec3 ft{o(bFtx, c), o(bFty, c), o(bFtz, c)};
    const Vec3 fij = fn + ft;
    F[i] += fij;
    T[i] += Vec3{o(bTix, c), o(bTiy, c), o(bTiz, c)};
    const Vec3 tqj{o(bTjx, c), o(bTjy, c), o(bTjz, c)};
    // Selects, not a branch: in a time tile about half the partners are in the next slab.
    const bool own = j >= r0 && j < r1;
    Vec3* Fj = own ? F : Fb;
    Vec3* Tj = own ? T : Tb;
    Fj[j] -= fij;
    Tj[j] += tqj;
    lo = own ? lo : std::min(lo, j);
    hi = own ? hi : std::max(hi, j);
    hist[k] = Vec3{o(bHx, c), o(bHy, c), o(bHz, c)};
    dissipation += o(bDiss, c);
    loss += o(bLoss, c);
    ++contacts;
    if (kRecord) {
      const Recorder& r = *recorder;
      const Vec3 nrm{o(bNx, c), o(bNy, c), o(bNz, c)};
      const Vec3 d = r.x[i] - r.x[j] + Vec3{image_shift(r.img[k], 0, r.period), image_shift(r.img[k], 1, r.period),
                                            image_shift(r.img[k], 2, r.period)};
      *r.elastic += o(bElastic, c);
      r.rec->i.push_back(r.perm[i]);
      r.rec->j.push_back(r.perm[j]);
      r.rec->force_normal.push_back(fn);
      r.rec->force_tangential.push_back(ft);
      r.rec->point.push_back(r.x[i] - o(bAi, c) * nrm);
      r.rec->branch.push_back(-d);
      r.rec->spring.push_back(hist[k]);
      r.rec->overlap.push_back(o(bDelta, c));
    }
    if (!track) continue;
    const int32_t ti = track_slot[i], tj = track_slot[j];
    if (ti >= 0) { tfn[ti] += fn; tft[ti] += ft; tnc[ti] += 1; }
    if (tj >= 0) { tfn[tj] -= fn; tft[tj] -= ft; tnc[tj] += 1; }
  }
}

}  // namespace

namespace {
/// Adds the buffered forces and torques fb, tb of particles [b, e) to F, T and clears them.
void drain(Vec3* F, Vec3* T, Vec3* fb, Vec3* tb, size_t b, size_t e) {
  for (size_t j = b; j < e; ++j) {
    F[j] += fb[j];
    T[j] += tb[j];
    fb[j] = Vec3{};
    tb[j] = Vec3{};
  }
}
}  // namespace

void Engine::compute_forces(bool record, double disp_dt) {
  bool short_team = false;
#pragma omp parallel num_threads(nthreads_) if (nthreads_ > 1)
  {
    if (omp_get_num_threads() != nthreads_) {
#pragma omp single
      short_team = true;
    } else {
      force_pass(omp_get_thread_num(), record, disp_dt);
    }
  }
  if (short_team) throw_short_team();
  combine_forces(record);
}

void Engine::force_pass(int tid, bool record, double disp_dt) {
  const size_t ntrack = tracked_.size();
  // A thread owns the rows [r0, r1): it adds forces on those particles directly; forces on
  // particles of other threads go to its own buffer, added after the loop (in thread order).
  const size_t r0 = row_split_[tid], r1 = row_split_[tid + 1];
  std::fill(f_.data() + r0, f_.data() + r1, Vec3{});
  std::fill(t_.data() + r0, t_.data() + r1, Vec3{});
  size_t lo = n_, hi = 0;  // window of foreign particles this thread wrote to
  ThreadSums sums;
  tcontacts_[tid].clear();
  Vec3* tfn = ttrack_fn_[tid].data();
  Vec3* tft = ttrack_ft_[tid].data();
  double* tnc = ttrack_nc_[tid].data();
  for (size_t s = 0; s < ntrack; ++s) { tfn[s] = tft[s] = Vec3{}; tnc[s] = 0; }
  pair_rows(tid, r0, r1, r0, r1, record, ntrack > 0, disp_dt, sums, lo, hi,
            nthreads_ > 1 ? tf_[tid].data() : nullptr, nthreads_ > 1 ? tt_[tid].data() : nullptr);
  tsums_[tid] = sums;
  window_[static_cast<size_t>(tid)] = {lo, hi + 1};

  if (nthreads_ > 1) {
#pragma omp barrier
    // Each thread adds the other threads' contributions to its own particles, in thread
    // order, and clears those buffer entries for the next step.
    Vec3* F = f_.data();
    Vec3* T = t_.data();
    for (int s = 0; s < nthreads_; ++s) {
      if (s == tid) continue;
      const size_t b = std::max(window_[static_cast<size_t>(s)].first, r0);
      const size_t e = std::min(window_[static_cast<size_t>(s)].second, r1);
      drain(F, T, tf_[static_cast<size_t>(s)].data(), tt_[static_cast<size_t>(s)].data(), b, e);
    }
  }
  body_forces(r0, r1);
}

void Engine::pair_rows(int tid, size_t r0, size_t r1, size_t own0, size_t own1, bool record, bool track,
                       double disp_dt, ThreadSums& sums, size_t& lo, size_t& hi, Vec3* Fb, Vec3* Tb) {
  const bool consistent = p_.variant == VerletVariant::consistent;
  Vec3* F = f_.data();
  Vec3* T = t_.data();
  ContactList& rec = tcontacts_[tid];
  Vec3* tfn = ttrack_fn_[tid].data();
  Vec3* tft = ttrack_ft_[tid].data();
  double* tnc = ttrack_nc_[tid].data();
  const int32_t* pi = pair_i_.data();
  const int32_t* pj = nl_.j_data();
  const int32_t* img = pair_img_.data();
  Vec3* hist = nl_.history_data();
  uint8_t* flag = pair_flag_.data();
  const size_t k0 = nl_.begin(r0), k1 = nl_.begin(r1);

  // 1. Which pairs touch (or have just opened), then their indices compacted in list order.
  int32_t* cidx = tcidx_[tid].data();
  const size_t nc = flag_pairs(k0, k1, pi, pj, img, period_, &x_[0].x, pair_rs_.data(), flag, cidx);

  // 2. Per block: the kernel vectorized across contacts, then the accumulation in list order
  // (the same order of additions as a loop over the list, so sums do not depend on blocking).
  double* out = tblock_[tid].data();
  double* stage = out + kBlockFields * kFieldStride;
  for (size_t b0 = 0; b0 < nc; b0 += kBlock) {
    const int nb = static_cast<int>(std::min<size_t>(kBlock, nc - b0));
    const int32_t* kk = cidx + b0;
    const auto block = [&](auto consistent_tag, auto uniform_tag) {
      constexpr bool kC = decltype(consistent_tag)::value;
      stage_block<kC>(kk, nb, pi, pj, &x_[0].x, &v_[0].x, &w_[0].x, &vp_[0].x, &wp_[0].x, stage);
      contact_block<kC, decltype(uniform_tag)::value>(kk, nb, pi, pj, img, period_, stage, radius_.data(), hist,
                                                      pair_mr_.data(), pair_type_.data(), table_.c.data(),
                                                      disp_dt, out);
    };
    if (consistent) {
      if (uniform_table_) block(std::true_type{}, std::true_type{}); else block(std::true_type{}, std::false_type{});
    } else {
      if (uniform_table_) block(std::false_type{}, std::true_type{}); else block(std::false_type{}, std::false_type{});
    }
    const auto accumulate = [&](auto record_tag, const Recorder* recorder) {
      accumulate_block<decltype(record_tag)::value>(
          kk, nb, out, pi, pj, flag, hist, pair_type_.data(), pair_mr_.data(), table_.c.data(), track_slot_.data(),
          track, own0, own1, F, T, Fb, Tb, tfn, tft, tnc, sums.dissipation, sums.loss, sums.contacts, lo, hi,
          recorder);
    };
    if (record) {
      const Recorder recorder{&rec, x_.data(), perm_.data(), img, period_, &sums.elastic};
      accumulate(std::true_type{}, &recorder);
    } else {
      accumulate(std::false_type{}, nullptr);
    }
  }
}

void Engine::body_forces(size_t b, size_t e) {
  // Gravity on every particle (fixed ones, whose inverse mass is 0, get no force and torque),
  // vectorized; then the vertical springs of the spring particles among [b, e): a held height
  // (k = inf) becomes a constraint force.
  double* F = &f_[0].x;
  double* T = &t_[0].x;
  const double* m = mass_.data();
  const double* im = inv_m_.data();
  const double gx = g_.x, gy = g_.y, gz = g_.z;
#pragma omp simd
  for (size_t i = b; i < e; ++i) {
    const bool fixed = im[i] == 0.0;
    // fma: the rounding of f += m g as the compiler contracted it before this loop existed
    F[3 * i] = fixed ? 0.0 : madd(m[i], gx, F[3 * i]);
    F[3 * i + 1] = fixed ? 0.0 : madd(m[i], gy, F[3 * i + 1]);
    F[3 * i + 2] = fixed ? 0.0 : madd(m[i], gz, F[3 * i + 2]);
    T[3 * i] = fixed ? 0.0 : T[3 * i];
    T[3 * i + 1] = fixed ? 0.0 : T[3 * i + 1];
    T[3 * i + 2] = fixed ? 0.0 : T[3 * i + 2];
  }
  for (int32_t r : tracked_int_) {
    const size_t i = static_cast<size_t>(r);
    if (i < b || i >= e) continue;
    const double k = spring_k_[i];
    if (std::isinf(k)) {
      fspring_[i] = -f_[i].z;
      f_[i].z = 0;
    } else {
      const double fs = -k * (x_[i].z - anchor_[i]);
      fspring_[i] = fs;
      f_[i].z += fs;
    }
  }
}

void Engine::combine_forces(bool record) {
  const size_t ntrack = tracked_.size();
  // Thread results combined in thread order: bitwise reproducible for a fixed thread count.
  double diss = 0, el = 0, loss = 0;
  size_t nc = 0;
  for (int t = 0; t < nthreads_; ++t) {
    diss += tsums_[t].dissipation;
    el += tsums_[t].elastic;
    loss += tsums_[t].loss;
    nc += tsums_[t].contacts;
  }
  dissipated_ += loss;
  for (size_t s = 0; s < ntrack; ++s) {
    Vec3 a{}, b{};
    double c = 0;
    for (int t = 0; t < nthreads_; ++t) { a += ttrack_fn_[t][s]; b += ttrack_ft_[t][s]; c += ttrack_nc_[t][s]; }
    trk_fn_[s] = a; trk_ft_[s] = b; trk_nc_[s] = c;
  }
  last_dissipation_power_ = diss;
  n_contacts_ = nc;
  if (record) {
    elastic_ = el;
    contacts_.clear();
    size_t total = 0;
    for (int t = 0; t < nthreads_; ++t) total += tcontacts_[t].size();
    contacts_.reserve(total);
    for (int t = 0; t < nthreads_; ++t) {
      const ContactList& c = tcontacts_[t];
      contacts_.i.insert(contacts_.i.end(), c.i.begin(), c.i.end());
      contacts_.j.insert(contacts_.j.end(), c.j.begin(), c.j.end());
      contacts_.force_normal.insert(contacts_.force_normal.end(), c.force_normal.begin(), c.force_normal.end());
      contacts_.force_tangential.insert(contacts_.force_tangential.end(), c.force_tangential.begin(), c.force_tangential.end());
      contacts_.point.insert(contacts_.point.end(), c.point.begin(), c.point.end());
      contacts_.branch.insert(contacts_.branch.end(), c.branch.begin(), c.branch.end());
      contacts_.spring.insert(contacts_.spring.end(), c.spring.begin(), c.spring.end());
      contacts_.overlap.insert(contacts_.overlap.end(), c.overlap.begin(), c.overlap.end());
    }
  }

}

namespace {
// The two kicks over the coordinates [3b, 3e) of particles [b, e), as flat arrays of doubles:
// each coordinate has its own inverse mass (im3), inverse inertia (ii3), weight (mg3) and
// "held" flag (the z of a k = inf particle), so the loops stream unit-stride memory without
// the shuffles a stride-3 loop over particles needs.  Selects instead of branches, so that
// they vectorize.  Fixed particles go through the same arithmetic: their im3, ii3, mg3 are 0
// and their velocities, forces and torques exactly 0, so they do not move (a coordinate -0.0
// becomes +0.0, nothing else changes).  Each returns gravity's work on the step's half it
// covers (trapezoidal: the old-force half in the first, the new-force half in the second);
// the springs' share is added by the caller, over the few spring particles.
double kick_drift_range(size_t b, size_t e, double h, double dt, double* __restrict X, double* __restrict V,
                        double* __restrict W, double* __restrict VP, double* __restrict WP,
                        const double* __restrict F, const double* __restrict T, const double* __restrict im3,
                        const double* __restrict ii3, const double* __restrict mg3, const uint8_t* __restrict held3) {
  double work = 0;
#pragma omp simd reduction(+ : work)
  for (size_t c = 3 * b; c < 3 * e; ++c) {
    const double a = F[c] * im3[c];
    double vh = V[c] + h * a;
    double vp = vh + h * a;
    vh = held3[c] ? 0.0 : vh;
    vp = held3[c] ? 0.0 : vp;
    const double d = vh * dt;
    X[c] = X[c] + d;
    V[c] = vh;
    VP[c] = vp;
    const double al = T[c] * ii3[c];
    const double w = W[c] + h * al;
    W[c] = w;
    WP[c] = w + h * al;
    work += mg3[c] * d;
  }
  return 0.5 * work;
}

double final_kick_range(size_t b, size_t e, double h, double dt, double* __restrict V, double* __restrict W,
                        const double* __restrict F, const double* __restrict T, const double* __restrict im3,
                        const double* __restrict ii3, const double* __restrict mg3, const uint8_t* __restrict held3) {
  double work = 0;
#pragma omp simd reduction(+ : work)
  for (size_t c = 3 * b; c < 3 * e; ++c) {
    work += mg3[c] * (V[c] * dt);  // v_ still holds the half-step velocity
    const double v = V[c] + (h * F[c]) * im3[c];
    V[c] = held3[c] ? 0.0 : v;
    W[c] = W[c] + (h * T[c]) * ii3[c];
  }
  return 0.5 * work;
}
}  // namespace

void Engine::expand_per_coordinate() {
  im3_.resize(3 * n_);
  ii3_.resize(3 * n_);
  mg3_.resize(3 * n_);
  held3_.resize(3 * n_);
  for (size_t i = 0; i < n_; ++i)
    for (int k = 0; k < 3; ++k) {
      im3_[3 * i + k] = inv_m_[i];
      ii3_[3 * i + k] = inv_i_[i];
      mg3_[3 * i + k] = fixed_[i] ? 0.0 : g_[k] * mass_[i];
      held3_[3 * i + k] = k == 2 && std::isinf(spring_k_[i]) ? 1 : 0;
    }
}

double Engine::spring_work(size_t b, size_t e) const {
  // The vertical springs' share of the step's work, 0.5 F_sp dz, over the spring particles in [b, e).
  double work = 0;
  for (int32_t r : tracked_int_) {
    const size_t i = static_cast<size_t>(r);
    if (i < b || i >= e || std::isinf(spring_k_[i])) continue;
    work += 0.5 * fspring_[i] * (v_[i].z * dt_);
  }
  return work;
}

double Engine::kick_drift(size_t b, size_t e) {
  const double w = kick_drift_range(b, e, 0.5 * dt_, dt_, &x_[0].x, &v_[0].x, &w_[0].x, &vp_[0].x, &wp_[0].x,
                                    &f_[0].x, &t_[0].x, im3_.data(), ii3_.data(), mg3_.data(), held3_.data());
  return w + spring_work(b, e);  // v_ is the half-step velocity now, the step's drift
}

double Engine::final_kick(size_t b, size_t e) {
  const double sw = spring_work(b, e);  // before the kick: v_ is still the half-step velocity
  return final_kick_range(b, e, 0.5 * dt_, dt_, &v_[0].x, &w_[0].x, &f_[0].x, &t_[0].x, im3_.data(), ii3_.data(),
                          mg3_.data(), held3_.data()) + sw;
}

void Engine::finish_step() {
  // The order of these additions is fixed (thread order), so the energy sums are bitwise
  // reproducible for a fixed thread count.
  combine_forces(recording_);
  double fk = 0;
  for (int t = 0; t < nthreads_; ++t) fk += tkick_[static_cast<size_t>(t)].final_work;
  work_ext_ += fk;
  dissipated_ += 0.5 * dt_ * (prev_dissipation_power_ + last_dissipation_power_);
  prev_dissipation_power_ = last_dissipation_power_;
  ++step_;
  time_ += dt_;
  accumulate_series();
}

void Engine::accumulate_series() {
  const size_t nt = tracked_.size();
  if (nt == 0 || p_.sample_interval <= 0) return;
  for (size_t s = 0; s < nt; ++s) {
    const size_t r = static_cast<size_t>(tracked_int_[s]);
    SeriesAcc& a = acc_[s];
    // Positions accumulate as displacements from the window's first sample (periodic-safe).
    if (acc_steps_ == 0) a.x0 = x_[r];
    a.x += box_.minimum_image(x_[r] - a.x0);
    a.v += v_[r];
    a.w += w_[r];
    a.fn += trk_fn_[s];
    a.ft += trk_ft_[s];
    a.fsp += fspring_[r];
    a.nc += trk_nc_[s];
  }
  // Mean v_x of the other free particles in the slab |z - z_i| < 1/2 of each tracked particle.
  for (size_t s = 0; s < nt; ++s) { slab_sum_[s] = 0; slab_cnt_[s] = 0; }
  for (size_t i = 0; i < n_; ++i) {
    if (fixed_[i] || track_slot_[i] >= 0) continue;
    const double z = x_[i].z, vx = v_[i].x;
    for (size_t s = 0; s < nt; ++s)
      if (std::fabs(z - x_[static_cast<size_t>(tracked_int_[s])].z) < kSlabHalfWidth) { slab_sum_[s] += vx; slab_cnt_[s] += 1; }
  }
  for (size_t s = 0; s < nt; ++s)
    acc_[s].bulk_vx += slab_cnt_[s] > 0 ? slab_sum_[s] / slab_cnt_[s] : std::numeric_limits<double>::quiet_NaN();
  ++acc_steps_;
  if (step_ % p_.sample_interval != 0) return;
  const double inv = 1.0 / static_cast<double>(acc_steps_);
  series_.time.push_back(time_);
  for (size_t s = 0; s < nt; ++s) {
    SeriesAcc& a = acc_[s];
    series_.position.push_back(box_.wrap(a.x0 + a.x * inv));
    series_.velocity.push_back(a.v * inv);
    series_.omega.push_back(a.w * inv);
    series_.force_normal.push_back(a.fn * inv);
    series_.force_tangential.push_back(a.ft * inv);
    series_.force_spring.push_back(a.fsp * inv);
    series_.n_contacts.push_back(a.nc * inv);
    series_.bulk_vx.push_back(a.bulk_vx * inv);
    a = SeriesAcc{};
  }
  acc_steps_ = 0;
}

void Engine::run(int64_t n, bool record_last) {
  if (n <= 0) return;
  if (tiled()) {
    // Tiles of up to p_.tile_steps steps; a recorded last step is one serial step that sums as
    // the tiles do and records the contacts in row order.
    run_tiled(n - (record_last ? 1 : 0));
    if (record_last) step_slabs_recorded();
    return;
  }
  // One parallel region for all n steps.  A thread kicks, drifts and final-kicks the rows it
  // owns in the force loop (row_split_), so those need no barrier; the barriers are where
  // positions of other threads' particles are read (after the drift), where their force
  // buffers are read (inside force_pass) and, with tracked particles, where the series reads
  // every particle (after the final kick).  The serial work of a step (energy sums, series,
  // rebuild) runs in one thread between them.
  const bool series = !tracked_.empty() && p_.sample_interval > 0;
  bool pending = false;  // a step whose serial part (finish_step) has not run yet
  const int64_t first = step_;  // step_ advances inside the loop, one step behind the drift
  bool short_team = false;
#pragma omp parallel num_threads(nthreads_) if (nthreads_ > 1)
  {
    // The rows are split for nthreads_ threads: a smaller team would skip some.
    if (omp_get_num_threads() != nthreads_) {
#pragma omp single
      short_team = true;
    }
    const int tid = omp_get_thread_num();
    ThreadKick& mine = tkick_[static_cast<size_t>(tid)];
    for (int64_t s = 0; s < n && !short_team; ++s) {
      const size_t r0 = row_split_[static_cast<size_t>(tid)], r1 = row_split_[static_cast<size_t>(tid) + 1];
      mine.drift_work = kick_drift(r0, r1);
      mine.moved = nl_.needs_rebuild(x_, r0, r1, list_frame(first + s + 1));
#pragma omp barrier
#pragma omp single
      {
        if (pending) finish_step();
        double kd = 0;
        bool moved = false;
        for (int t = 0; t < nthreads_; ++t) {
          kd += tkick_[static_cast<size_t>(t)].drift_work;
          moved = moved || tkick_[static_cast<size_t>(t)].moved;
        }
        work_ext_ += kd;
        rebuild_due_ = moved;
        recording_ = record_last && s == n - 1;
      }
      if (rebuild_due_) rebuild_at(first + s + 1);
      force_pass(tid, recording_, dt_);
      const size_t f0 = row_split_[static_cast<size_t>(tid)], f1 = row_split_[static_cast<size_t>(tid) + 1];
      mine.final_work = final_kick(f0, f1);
      if (series) {
#pragma omp barrier
#pragma omp single
        finish_step();
      } else {
#pragma omp single nowait
        pending = true;
      }
    }
  }
  if (short_team) throw_short_team();
  if (!series) finish_step();
}

void Engine::partition_slabs() {
  // Slabs of consecutive rows (sorted with the sweep coordinate slowest, sort_spatially: so
  // horizontal layers, or pairs of vertical sheets folded at the x seam) such that a row's
  // pairs reach only its own slab and the next: far_[a] is the highest row paired with row a,
  // and the boundary s_{k+2} lies above far_ of every row before s_{k+1}.  A large particle's row also
  // holds partners below it (j < i); those must be in its own slab, so no boundary falls
  // between a large row and its lowest partner.  Each slab is otherwise as thin as that allows,
  // about one interaction range.
#pragma omp single
  {
    far_.resize(n_);
    near_.resize(n_ + 1);
    near_[n_] = static_cast<int32_t>(n_);
  }
#pragma omp for schedule(static)
  for (size_t i = 0; i < n_; ++i) {
    int32_t far = static_cast<int32_t>(i), near = far;
    for (size_t k = nl_.begin(i); k < nl_.end(i); ++k) {
      const int32_t j = nl_.j(k);
      far = std::max(far, j);
      near = std::min(near, j);
    }
    far_[i] = far;
    near_[i] = near;
  }
#pragma omp single
  slabs_from_reach();
}

void Engine::slabs_from_reach() {
  // The rows paired with a row below them (large particles' rows) raise that row's reach.
  for (size_t i = 0; i < n_; ++i)
    if (static_cast<size_t>(near_[i]) < i)
      for (size_t k = nl_.begin(i); k < nl_.end(i); ++k) {
        const size_t j = static_cast<size_t>(nl_.j(k));
        if (j < i) far_[j] = std::max(far_[j], static_cast<int32_t>(i));
      }
  // near_[s] becomes the lowest partner of any row >= s: a boundary at s is allowed iff >= s.
  for (size_t s = n_; s-- > 0;) near_[s] = std::min(near_[s], near_[s + 1]);
  const auto allowed = [&](size_t s) {
    while (s < n_ && static_cast<size_t>(near_[s]) < s) ++s;
    return s;
  };
  slab_.assign(1, 0);
  size_t reach = 0;  // max far_ over rows [0, current boundary)
  size_t row = 0;
  while (slab_.back() < n_) {
    const size_t s = slab_.back();
    for (; row < s; ++row) reach = std::max(reach, static_cast<size_t>(far_[row]));
    const size_t next = slab_.size() == 1 ? static_cast<size_t>(far_[0]) + 1 : std::max(s + 1, reach + 1);
    slab_.push_back(std::min(n_, allowed(std::max(next, s + 1))));
  }
  // Estimated cost of each slab (partition_rows' weights), for the split between two threads.
  const size_t ns = slab_.size() - 1;
  slab_cost_.assign(ns, 0.0);
  for (size_t q = 0; q < ns; ++q)
    for (size_t i = slab_[q]; i < slab_[q + 1]; ++i) slab_cost_[q] += row_cost_[i];
  size_t most = 0;
  for (size_t q = 0; q < ns; ++q) most = std::max(most, nl_.begin(slab_[q + 1]) - nl_.begin(slab_[q]));
  for (auto& c : tcidx_) c.resize(std::max(c.size(), most + 8));
  slab_sums_.resize(2 * ns * static_cast<size_t>(p_.tile_steps));
  flow_.resize(nthreads_ == 2 ? n_ : 0);
  tlow_.resize(nthreads_ == 2 ? n_ : 0);
  choose_split_range();
  choose_split();
}

void Engine::choose_split_range() {
  // The slabs whose first row the split may be: from the last where thread 0's share of the
  // estimated cost is at most 1/2 - kSplitReach to the first where it is at least 1/2 +
  // kSplitReach (so a heavy slab, an intruder's, cannot close the range).  Only they sum the
  // slab below's pairs apart; the range depends on the slabs' costs alone, not on speeds.
  const size_t ns = slab_.size() - 1;
  split_lo_ = split_hi_ = ns;
  if (nthreads_ != 2 || ns < 4) return;
  double total = 0;
  for (double c : slab_cost_) total += c;
  double below = 0;
  size_t lo = 1, hi = ns - 1;
  for (size_t m = 1; m < ns; ++m) {
    below += slab_cost_[m - 1];
    if (below <= (0.5 - kSplitReach) * total) lo = m;
    if (below >= (0.5 + kSplitReach) * total) { hi = m; break; }
  }
  split_lo_ = lo;
  split_hi_ = std::max(hi, lo);
}

void Engine::choose_split() {
  // Thread 0 takes slabs [0, m), thread 1 [m, ns): the m in [split_lo_, split_hi_] that makes
  // the two halves take the same time at the threads' measured speeds (cost per second, 1
  // until measured).  The results do not depend on m within that range.
  const size_t ns = slab_.size() - 1;
  tile_split_ = ns;
  if (nthreads_ != 2 || ns < 4) return;
  if (p_.thread1_speed < 0) {  // tests: the range's ends in turn, tile by tile, rebuilds or not
    tile_split_ = tiles_run_ % 2 ? split_lo_ : split_hi_;
    return;
  }
  double total = 0;
  for (double c : slab_cost_) total += c;
  double below = 0, best = std::numeric_limits<double>::infinity();
  for (size_t m = 1; m <= split_hi_; ++m) {
    below += slab_cost_[m - 1];
    if (m < split_lo_) continue;
    const double t = std::max(below / split_rate_[0], (total - below) / split_rate_[1]);
    if (t < best) { best = t; tile_split_ = m; }
  }
}

bool Engine::tiled() const {
  return p_.tile_steps > 1 && nthreads_ <= 2 && slab_.size() > 4 && (tracked_.empty() || p_.sample_interval <= 0);
}

void Engine::slab_forces(bool record, double disp_dt) {
  // The forces of the current positions summed as the tiles sum them, in one thread: the
  // slabs below split_hi_ in thread 0's order (up), the others in thread 1's (down).  The
  // energy sums are added in slab order.
  const size_t ns = slab_.size() - 1;
  std::fill(f_.begin(), f_.end(), Vec3{});
  std::fill(t_.begin(), t_.end(), Vec3{});
  std::vector<ThreadSums>& parts = slab_parts_;
  parts.assign(ns, ThreadSums{});
  size_t lo = n_, hi = 0;
  tcontacts_[0].clear();
  const auto slab = [&](size_t q) {
    pair_rows(0, slab_[q], slab_[q + 1], 0, below_apart(q + 1) ? slab_[q + 1] : n_, record, false, disp_dt,
              parts[q], lo, hi, flow_.data(), tlow_.data());
  };
  for (size_t q = 0; q < std::min(split_hi_, ns); ++q) slab(q);
  for (size_t q = ns; q-- > split_hi_;) slab(q);
  if (record && split_hi_ < ns) {
    // The slabs from split_hi_ up were recorded top first: put their contacts in row order.
    ContactList& c = tcontacts_[0];
    std::vector<size_t> at(ns + 1, 0);  // where slab q's contacts start in the recorded list
    size_t pos = 0;
    for (size_t q = 0; q < split_hi_; ++q) { at[q] = pos; pos += parts[q].contacts; }
    for (size_t q = ns; q-- > split_hi_;) { at[q] = pos; pos += parts[q].contacts; }
    std::vector<size_t> from;
    from.reserve(c.size());
    for (size_t q = 0; q < ns; ++q)
      for (size_t k = 0; k < parts[q].contacts; ++k) from.push_back(at[q] + k);
    const auto reorder = [&](auto& v) {
      auto w = v;
      for (size_t k = 0; k < from.size(); ++k) w[k] = v[from[k]];
      v.swap(w);
    };
    reorder(c.i); reorder(c.j); reorder(c.force_normal); reorder(c.force_tangential);
    reorder(c.point); reorder(c.branch); reorder(c.spring); reorder(c.overlap);
  }
  ThreadSums sums;
  for (size_t q = 0; q < ns; ++q) {
    if (below_apart(q)) drain(f_.data(), t_.data(), flow_.data(), tlow_.data(), slab_[q], slab_[q + 1]);
    sums.dissipation += parts[q].dissipation;
    sums.loss += parts[q].loss;
    sums.elastic += parts[q].elastic;
    sums.contacts += parts[q].contacts;
  }
  body_forces(0, n_);
  dissipated_ += sums.loss;
  last_dissipation_power_ = sums.dissipation;
  n_contacts_ = sums.contacts;
  if (record) {
    elastic_ = sums.elastic;
    contacts_ = tcontacts_[0];
  }
}

void Engine::step_slabs_recorded() {
  // One step in one thread with the contacts recorded: the step of run()'s loop with the
  // forces summed as the tiles sum them.
  work_ext_ += kick_drift(0, n_);
  if (late_trip_ || nl_.needs_rebuild(x_, list_frame(step_ + 1))) rebuild_at(step_ + 1);
  slab_forces(true, dt_);
  work_ext_ += final_kick(0, n_);
  dissipated_ += 0.5 * dt_ * (prev_dissipation_power_ + last_dissipation_power_);
  prev_dissipation_power_ = last_dissipation_power_;
  ++step_;
  time_ += dt_;
}

bool Engine::tile_rebuild_due(int levels) {
  // The list must hold for the whole tile, so the skin test looks ahead: the largest
  // displacement so far plus what the fastest particle could add in `levels` steps at twice
  // its speed (a collision lasts ~50 steps; in a few steps no particle doubles its speed).
  // Both are taken in the skin test's moving frame (list_frame).  The maxima come from the
  // last tile's final kicks, or from a pass here after a rebuild or at the start of a run.
  if (tile_v2_ < 0) tile_v2_ = max_frame_speed2(0, n_);
  if (tile_d2_ < 0) tile_d2_ = nl_.max_displacement2(x_, 0, n_, list_frame(step_));
  const double span = levels * dt_;
  const double ahead = span * (2 * std::sqrt(tile_v2_) + norm(g_) * span);
  return !(std::sqrt(tile_d2_) + ahead < nl_.skin_limit(list_frame(step_ + levels)));
}

void Engine::run_tiled(int64_t n) {
  const bool two = nthreads_ == 2;
  tile_v2_ = tile_d2_ = -1;  // the state may have changed since the last tile (a resume, a test)
  for (auto& a : tacc_) a = TileAcc{};
  int levels = 0, next_levels = 0, par = 0;
  next_clear_ = false;
  int64_t left = n;
  bool short_team = false;
#pragma omp parallel num_threads(nthreads_) if (two)
  {
    // Two wavefronts need two threads: a smaller team (OMP_THREAD_LIMIT, OMP_DYNAMIC, a call
    // from inside a parallel region) would wait for a thread that is not there.
    if (omp_get_num_threads() != nthreads_) {
#pragma omp single
      short_team = true;
    }
    const int tid = omp_get_thread_num();
    int64_t ahead = 0;  // positions of this tile the thread did while it waited in the last
    int ahead_t = 0;    // and the steps it did of the next
    while (!short_team) {
#pragma omp single
      {
        levels = static_cast<int>(std::min<int64_t>(p_.tile_steps, left));
        // A tile cleared at the start of the last one needs no check (its far slabs may have
        // started); the decisions depend on the state alone, not on what the threads did.
        rebuild_due_ = levels > 0 && !next_clear_ && (late_trip_ || tile_rebuild_due(levels));
      }
      if (rebuild_due_) rebuild();
#pragma omp single
      {
        iface_d_.store(0, std::memory_order_relaxed);
        iface_p_.store(0, std::memory_order_relaxed);
        tile_base_[par] = step_;
        tile_base_[par ^ 1] = step_ + levels;
        next_levels = static_cast<int>(std::min<int64_t>(p_.tile_steps, std::max<int64_t>(0, left - levels)));
        // The next tile is cleared to run on this list if the look-ahead covers both tiles:
        // then a thread waiting at the boundary in this one may start the next one's far slabs.
        next_clear_ = two && levels > 0 && next_levels > 0 && !late_trip_ && !tile_rebuild_due(levels + next_levels);
        const size_t per = (slab_.size() - 1) * static_cast<size_t>(p_.tile_steps);
        std::fill(slab_sums_.begin() + static_cast<long>((par ^ 1) * per),
                  slab_sums_.begin() + static_cast<long>((par ^ 1) * per + per), LevelSums{});
      }
      if (levels == 0) break;
      Fill f;
      f.ok = next_clear_;
      f.levels = next_levels;
      f.par = par ^ 1;
      f.next = 0;
      f.next_t = 0;
      const double t0 = omp_get_wtime();
      const double waited = tid == 0 ? tile_up(levels, par, ahead, ahead_t, f) : tile_down(levels, par, ahead, ahead_t, f);
      tacc_[2 * static_cast<size_t>(tid) + static_cast<size_t>(par)].busy += omp_get_wtime() - t0 - waited - f.busy;
      tacc_[2 * static_cast<size_t>(tid) + static_cast<size_t>(par ^ 1)].busy += f.busy;
      boundary_wait_[tid] += waited;
      ahead = f.next;
      ahead_t = f.next_t;
      if (ahead_t > 0) ++midway_[tid];
#pragma omp barrier
#pragma omp single
      {
        finish_tile(levels, par);
        left -= levels;
        par ^= 1;
      }
    }
  }
  if (short_team) throw_short_team();
}

void Engine::throw_short_team() const {
  throw UsageError("OpenMP gave fewer threads than the " + std::to_string(nthreads_) +
                   " asked for (OMP_THREAD_LIMIT or OMP_DYNAMIC set?)");
}

Engine::LevelSums& Engine::slab_sums(int par, size_t q, int t) {
  const size_t ns = slab_.size() - 1;
  return slab_sums_[(static_cast<size_t>(par) * ns + q) * static_cast<size_t>(p_.tile_steps) + static_cast<size_t>(t)];
}

void Engine::tile_drift(int tid, size_t q, int t, int par) {
  const size_t b = slab_[q], e = slab_[q + 1];
  slab_sums(par, q, t).drift_work = kick_drift(b, e);
  std::fill(f_.data() + b, f_.data() + e, Vec3{});
  std::fill(t_.data() + b, t_.data() + e, Vec3{});
}

void Engine::tile_pairs(int tid, size_t q, int t, int par) {
  // Forces on the slab above go to flow_, tlow_ if it sums the slab below's pairs apart, else
  // to f_, t_ with the rest.
  ThreadSums sums;
  size_t lo = n_, hi = 0;
  const size_t own1 = below_apart(q + 1) ? slab_[q + 1] : n_;
  pair_rows(tid, slab_[q], slab_[q + 1], 0, own1, false, false, dt_, sums, lo, hi, flow_.data(), tlow_.data());
  LevelSums& L = slab_sums(par, q, t);
  L.dissipation = sums.dissipation;
  L.loss = sums.loss;
  L.contacts = sums.contacts;
}

void Engine::tile_kick(int tid, size_t q, int t, bool last, int par) {
  // A particle's force adds its slab's pairs and the slab below's, each in row order.  Thread
  // 0, sweeping up, adds the slab below's first; thread 1, sweeping down, its own slab's.  The
  // slabs where the split may fall (two threads) sum the two apart and add them here, so the
  // results are the same wherever in that range the split is.
  const size_t b = slab_[q], e = slab_[q + 1];
  if (below_apart(q)) drain(f_.data(), t_.data(), flow_.data(), tlow_.data(), b, e);
  body_forces(b, e);
  slab_sums(par, q, t).final_work = final_kick(b, e);
  if (!last) return;
  // The next tile's list check needs the fastest particle and the largest displacement.
  TileAcc& k = tacc_[2 * static_cast<size_t>(tid) + static_cast<size_t>(par)];
  k.v2 = std::max(k.v2, max_frame_speed2(b, e));
  k.d2 = std::max(k.d2, nl_.max_displacement2(x_, b, e, list_frame(tile_base_[par] + t + 1)));
}

double Engine::max_frame_speed2(size_t b, size_t e) const {
  // Relative to the skin test's frame, whose velocity at a particle is u + z0 du/dz, z0 its
  // height at the build.
  const double* V = &v_[0].x;
  const double* R = &nl_.reference_positions()[0].x;
  const double ux = list_u_.x, uy = list_u_.y, uz = list_u_.z, gx = list_g_.x, gy = list_g_.y, gz = list_g_.z;
  double v2 = 0;
#pragma omp simd reduction(max : v2)
  for (size_t i = b; i < e; ++i) {
    const double z0 = R[3 * i + 2];
    const double vx = V[3 * i] - ux - gx * z0, vy = V[3 * i + 1] - uy - gy * z0, vz = V[3 * i + 2] - uz - gz * z0;
    v2 = std::max(v2, vx * vx + vy * vy + vz * vz);
  }
  return v2;
}

double Engine::wait_filling(const std::atomic<int>& a, int t, int tid, int64_t done, int levels, Fill& f) {
  // While the other thread is not there yet, the next tile's positions one step at a time (a
  // whole position, up to tile_steps slab steps, would keep the other thread waiting in turn
  // when it arrives early in it), on slabs this tile is done with (slab p of the next tile
  // needs position p + levels of this one) and that are this thread's whatever the split
  // (outside split_range()).
  const int64_t ns = static_cast<int64_t>(slab_.size() - 1);
  const int64_t limit = tid == 0 ? static_cast<int64_t>(split_lo_) - 2 : ns - 2 - static_cast<int64_t>(split_hi_);
  const auto can_fill = [&] { return f.ok && p_.fill_ahead > 0 && f.next <= limit && f.next + levels < done; };
  const auto fill_one = [&] {
    const double s0 = omp_get_wtime();
    const int t = f.next_t;
    if (tid == 0) up_position(f.next, f.levels, slab_.size() - 1, f.par, nullptr, t, t + 1);
    else down_position(f.next, f.levels, 0, f.par, nullptr, t, t + 1);
    // A position p < ns has a slab step for each t <= p (no fill reaches p >= ns).
    if (++f.next_t > std::min<int64_t>(f.levels - 1, f.next)) {
      ++f.next;
      f.next_t = 0;
      ++filled_[tid];
    }
    f.busy += omp_get_wtime() - s0;
  };
  if (p_.fill_ahead == 2)
    while (can_fill()) fill_one();
  if (p_.fill_ahead == 3 && can_fill()) fill_one();
  if (a.load(std::memory_order_acquire) > t) return 0;
  const double t0 = omp_get_wtime(), filled = f.busy;
  for (int spins = 0; a.load(std::memory_order_acquire) <= t; ++spins) {
    if (p_.fill_ahead == 1 && can_fill()) {
      fill_one();
      continue;
    }
#ifdef GS_AVX512_TRANSPOSE
    _mm_pause();
#endif
    if (spins > 4096) std::this_thread::yield();
  }
  return omp_get_wtime() - t0 - (f.busy - filled);  // the wait proper, without the filling
}

double Engine::up_position(int64_t p, int levels, size_t top, int par, WaitAt* wait, int t_begin, int t_end) {
  // Position p of thread 0's wavefront up through slabs [0, top): for each step t of the tile
  // (the oldest first), drift slab q = p - t, then the pair forces of slab q - 1 (both slabs
  // its pairs touch have drifted) and its final kick (the pairs touching it are those of slabs
  // q - 2 and q - 1).  Step t + 1 of slab q starts after that kick of slab q, so each step
  // trails the one before by one slab and levels + 1 slabs are in use at a time.  With two
  // threads slab `top` is thread 1's: its drift is awaited, and its kick awaits these pairs.
  const size_t ns = slab_.size() - 1;
  const bool shared = top < ns;
  // The edge slab's pairs of step te (the slab below thread 1's, drifted at step te in this
  // position) need thread 1's drift of its bottom slab, and thread 1's next position starts
  // with the kick that needs them.  They are done as soon as both slabs have drifted, if
  // thread 1 is there, else at the end of the position: so each thread may run up to a
  // position ahead of the other, not in lock step.  Slab top - 1 receives the pairs of slab
  // top - 2 first either way, so the sums do not depend on which.  (For tests, whatever the
  // timing: fill_ahead 2 always waits at the end, fill_ahead 3 always as soon as both slabs
  // have drifted.)
  const int64_t te = p + 1 - static_cast<int64_t>(top);
  double waited = 0;
  bool edge = !(shared && te >= 0 && te < levels);  // nothing to do, or done
  const auto edge_pairs = [&] {
    tile_pairs(0, top - 1, static_cast<int>(te), par);
    iface_p_.store(static_cast<int>(te) + 1, std::memory_order_release);
    edge = true;
  };
  for (int t = t_begin; t < std::min(levels, t_end); ++t) {
    const int64_t q = p - t;
    if (q < 0) break;
    if (q > static_cast<int64_t>(top)) continue;
    if (q < static_cast<int64_t>(top)) tile_drift(0, static_cast<size_t>(q), t, par);
    if (q >= 1) {
      const size_t s = static_cast<size_t>(q - 1);
      if (!(shared && s + 1 == top)) tile_pairs(0, s, t, par);  // the edge slab's: done apart
      tile_kick(0, s, t, t == levels - 1, par);
    }
    if (!edge && t == te) {
      if (p_.fill_ahead == 3) {
        waited += wait->wait(iface_d_, static_cast<int>(te), p);
        edge_pairs();
      } else if (p_.fill_ahead < 2 && iface_d_.load(std::memory_order_acquire) > t) {
        edge_pairs();
      }
    }
  }
  if (!edge) {
    waited += wait->wait(iface_d_, static_cast<int>(te), p);
    edge_pairs();
  }
  return waited;
}

double Engine::down_position(int64_t p, int levels, size_t bottom, int par, WaitAt* wait, int t_begin, int t_end) {
  // Position p of thread 1's wavefront, down through slabs [bottom, ns) so that it meets thread
  // 0's at their common boundary at the same step: for each step t, drift slab
  // q = ns - 1 - (p - t) and its pair forces (slab q + 1 drifted before), then the final kick
  // of slab q + 1 (its pairs are those of slabs q and q + 1).  The kick of the bottom slab
  // waits for thread 0's pairs onto it.
  const size_t ns = slab_.size() - 1;
  double waited = 0;
  for (int t = t_begin; t < std::min(levels, t_end); ++t) {
    if (p - t < 0) break;
    const int64_t q = static_cast<int64_t>(ns) - 1 - (p - t);
    if (q < static_cast<int64_t>(bottom) - 1) continue;
    if (q >= static_cast<int64_t>(bottom)) {
      tile_drift(1, static_cast<size_t>(q), t, par);
      if (q == static_cast<int64_t>(bottom)) iface_d_.store(t + 1, std::memory_order_release);
      tile_pairs(1, static_cast<size_t>(q), t, par);
    }
    if (q + 1 < static_cast<int64_t>(ns)) {
      const size_t s = static_cast<size_t>(q + 1);
      if (s == bottom) waited += wait->wait(iface_p_, t, p);
      tile_kick(1, s, t, t == levels - 1, par);
    }
  }
  return waited;
}

double Engine::tile_up(int levels, int par, int64_t start, int start_t, Fill& f) {
  const size_t top = tile_split_;
  const int64_t last = static_cast<int64_t>(top) + levels - 1;
  WaitAt w{this, 0, levels, &f};
  double waited = 0;
  for (int64_t p = start; p <= last; ++p) waited += up_position(p, levels, top, par, &w, p == start ? start_t : 0);
  return waited;
}

double Engine::tile_down(int levels, int par, int64_t start, int start_t, Fill& f) {
  const size_t ns = slab_.size() - 1, bottom = tile_split_;
  const int64_t last = static_cast<int64_t>(ns - bottom) + levels - 1;
  WaitAt w{this, 1, levels, &f};
  double waited = 0;
  for (int64_t p = start; p <= last; ++p) waited += down_position(p, levels, bottom, par, &w, p == start ? start_t : 0);
  return waited;
}

void Engine::finish_tile(int levels, int par) {
  ++tiles_run_;
  // The serial bookkeeping of each step, in step order (the same sequence as finish_step);
  // the slabs' sums added in slab order, so they do not depend on the threads either.
  const size_t ns = slab_.size() - 1;
  for (int t = 0; t < levels; ++t) {
    LevelSums L;
    for (size_t q = 0; q < ns; ++q) {
      const LevelSums& a = slab_sums(par, q, t);
      L.drift_work += a.drift_work;
      L.final_work += a.final_work;
      L.dissipation += a.dissipation;
      L.loss += a.loss;
      L.contacts += a.contacts;
    }
    work_ext_ += L.drift_work;
    dissipated_ += L.loss;
    last_dissipation_power_ = L.dissipation;
    n_contacts_ = L.contacts;
    work_ext_ += L.final_work;
    dissipated_ += 0.5 * dt_ * (prev_dissipation_power_ + last_dissipation_power_);
    prev_dissipation_power_ = last_dissipation_power_;
    ++step_;
    time_ += dt_;
  }
  tile_v2_ = tile_d2_ = 0;
  double busy[2] = {0, 0};
  for (int k = 0; k < nthreads_; ++k) {
    TileAcc& a = tacc_[2 * static_cast<size_t>(k) + static_cast<size_t>(par)];
    tile_v2_ = std::max(tile_v2_, a.v2);
    tile_d2_ = std::max(tile_d2_, a.d2);
    if (k < 2) busy[k] = a.busy;
    a = TileAcc{};
  }
  // The skin test proper, on the displacements at the tile's end (the look-ahead needs them
  // anyway): a tile cannot stop halfway, so a test at every step of it could only have
  // rebuilt at the same moment, before the next tile.
  const double lim = nl_.skin_limit(list_frame(step_));
  if (!(lim > 0 && tile_d2_ <= lim * lim)) {
    late_trip_ = true;
    ++late_trips_;
  }
  if (nthreads_ == 2 && tile_split_ < slab_.size() - 1 && p_.thread1_speed == 0) {
    // The threads' speeds (estimated cost per busy second), smoothed over tiles, steer the split.
    double c0 = 0, c1 = 0;
    for (size_t q = 0; q < slab_cost_.size(); ++q) (q < tile_split_ ? c0 : c1) += slab_cost_[q];
    for (int k = 0; k < 2; ++k) {
      if (busy[k] <= 0) continue;
      const double rate = (k == 0 ? c0 : c1) * levels / busy[k];
      split_rate_[k] = split_rate_[k] <= 1 ? rate : 0.7 * split_rate_[k] + 0.3 * rate;
    }
    choose_split();
  } else if (p_.thread1_speed < 0) {
    choose_split();
  }
}

SpringSeries Engine::take_series() {
  SpringSeries out = series_;
  series_.clear_samples();
  return out;
}

double Engine::contacts_per_particle() const {
  size_t free = 0;
  for (size_t i = 0; i < n_; ++i) free += fixed_[i] ? 0 : 1;
  return free ? 2.0 * static_cast<double>(n_contacts_) / static_cast<double>(free) : 0.0;
}

Diagnostics Engine::diagnostics() const {
  Diagnostics d;
  for (size_t i = 0; i < n_; ++i) {
    if (fixed_[i]) continue;
    d.kinetic += 0.5 * mass_[i] * norm2(v_[i]);
    d.rotational += 0.5 * inertia_[i] * norm2(w_[i]);
    d.gravity_potential -= mass_[i] * dot(g_, box_.wrap(x_[i]));  // of the positions frame() gives
    if (spring_k_[i] != 0 && !std::isinf(spring_k_[i])) {
      const double dz = x_[i].z - anchor_[i];
      d.spring_potential += 0.5 * spring_k_[i] * dz * dz;
    }
    d.momentum += mass_[i] * v_[i];
  }
  d.elastic = elastic_;
  d.dissipated = dissipated_;
  d.work_external = work_ext_;
  d.dissipation_power = last_dissipation_power_;
  return d;
}

Frame Engine::frame() const {
  Frame f;
  f.time = time_;
  f.step = step_;
  f.position = unpermuted(x_);
  // Between list builds a particle may have crossed a periodic face: the frame holds it
  // inside the box, so that the frame is a valid initial state (after a build, as dem-run
  // writes its frames, every position is inside already and is kept to the bit).
  for (Vec3& x : f.position) x = box_.wrap(x);
  f.velocity = unpermuted(v_);
  f.omega = unpermuted(w_);
  f.force = unpermuted(f_);
  f.torque = unpermuted(t_);
  f.contacts = contacts_;
  f.diag = diagnostics();
  f.rng_state = rng_;
  return f;
}

}  // namespace gs
