#pragma once
/// @file engine.hpp
/// The DEM engine: spheres with translation and rotation, integrated by a consistent
/// velocity Verlet scheme (docs/physics.md), contact forces from contact_law.hpp applied
/// over the half neighbour list, gravity, vertical springs, fixed particles.
///
/// State is held as one array per particle property (SoA).  The step loop allocates
/// nothing and makes no virtual calls.  By default it runs in time tiles: slabs of rows
/// advanced several steps in a wavefront while their data is in cache (docs/physics.md, "Time
/// tiles").  Every sum is formed in an order fixed by the input and the thread count, so
/// results are bitwise reproducible for a fixed thread count.
#include "contact_law.hpp"
#include "neighbor_list.hpp"
#include "snapshot.hpp"

#include <atomic>
#include <cstdint>
#include <utility>
#include <vector>

namespace gs {

/// Half thickness of the slab around an intruder in which the bulk velocity is averaged.
constexpr double kSlabHalfWidth = 0.5;

enum class VerletVariant {
  consistent,  ///< dashpots see the predicted full-step velocity (default)
  standard     ///< dashpots see the half-step velocity, as in the usual velocity Verlet
};

struct EngineParams {
  NeighborListParams neighbor;
  VerletVariant variant = VerletVariant::consistent;
  int threads = 1;               ///< OpenMP threads for the step loop
  /// Steps advanced per time tile (1: one step at a time over all particles).  Tiles apply to
  /// 1 or 2 threads without a spring series; results depend on it (it is part of the run).
  int tile_steps = 8;
  /// Two threads in tiles: 0 to split the slabs by the threads' measured speeds; > 0 to fix
  /// thread 1's speed relative to thread 0's; < 0 to put the split at the ends of its range in
  /// turn, tile by tile (for tests).  The results do not depend on the split.
  double thread1_speed = 0;
  /// Two threads in tiles: 1 to let a thread that waits at the boundary start the next tile's
  /// far slabs meanwhile; 0 never.  For tests, so that what is done does not depend on the
  /// timing: 2 to do as many of them as allowed at every wait, with thread 0 waiting for the
  /// pairs at the boundary at the end of each position; 3 one slab step of them at every wait,
  /// thread 0 waiting for those pairs as early as it can.  The results do not depend on it.
  int fill_ahead = 1;
  /// The list's skin test in a frame that moves with the particles' velocities at the last
  /// build (any uniform translation leaves pair separations alone, and a shear costs little
  /// of the skin: in a chute a quarter of the lab frame's builds); false: in the lab frame,
  /// for comparisons.  Results depend on it through the moments of the builds.
  bool moving_list_frame = true;
  /// With moving_list_frame: the frame's velocity also varies linearly with height, fitted to
  /// the flow's profile at each build (a chute's shear); false: a uniform velocity only.
  /// Results depend on it through the moments of the builds.
  bool sheared_list_frame = true;
  int64_t sample_interval = 0;   ///< M: steps per spring-series sample (0: no series)
  double overlap_tolerance = 0.05;  ///< largest initial overlap accepted, relative to the smaller radius
};

class Engine {
 public:
  /// Validates and takes the initial state (throws PhysicsError / UsageError naming the problem).
  /// If `start.force` is empty, forces are computed from the state (a fresh start);
  /// otherwise the stored forces and the contact springs of `start.contacts` are used (resume).
  Engine(const StaticData& st, const Frame& start, const EngineParams& p);

  /// Advances n steps.  If `record_last` is set, the contacts of the last step are recorded.
  void run(int64_t n, bool record_last = false);
  /// The current state as a frame (contacts as recorded by the last run(..., true), if any),
  /// positions wrapped into the box along its periodic axes.
  Frame frame() const;
  /// Rebuilds the neighbour list now (done after every written frame so that a resumed run
  /// continues with the same list).  Inside a parallel region every thread of the team calls
  /// it (not from within a single).
  void rebuild();

  double time() const { return time_; }
  int64_t step() const { return step_; }
  size_t size() const { return n_; }
  Diagnostics diagnostics() const;
  const NeighborList& neighbors() const { return nl_; }
  /// Whether particles i and j (particle-table rows) are a pair of the neighbour list.
  bool listed(size_t i, size_t j) const {
    return nl_.find(inv_perm_[i], inv_perm_[j]) >= 0;
  }
  /// The row slabs of the time tiles (slab s: rows [slabs()[s], slabs()[s+1]), internal order).
  const std::vector<size_t>& slabs() const { return slab_; }
  /// The skin test frame's shear at the last build: the rate at which its velocity grows with
  /// height (0 for a uniform frame, the lab frame, or a box periodic in z; fit_list_frame).
  Vec3 list_shear() const { return list_g_; }
  /// Two threads in tiles: the first slab of thread 1's share.
  size_t tile_split() const { return tile_split_; }
  /// Two threads in tiles: the first and last slab the split may be (the range follows the
  /// slabs' estimated costs, so that results do not depend on the threads' speeds).
  std::pair<size_t, size_t> split_range() const { return {split_lo_, split_hi_}; }
  /// Tiles at whose end a particle was found beyond the skin test's limit (the look-ahead of the
  /// tile's list check fell short); the list is rebuilt before the next tile, or (two threads)
  /// the one after it if the next was already cleared to run on this list.  Expected 0.
  size_t late_rebuilds() const { return late_trips_; }
  /// Two threads in tiles: the seconds each thread has waited for the other at their shared
  /// slab boundary (for --timing; 0 with one thread).
  double boundary_wait(int thread) const { return boundary_wait_[thread]; }
  /// Two threads in tiles: the positions of a next tile each thread did while it waited.
  size_t filled_positions(int thread) const { return filled_[thread]; }
  /// Two threads in tiles: the tiles each thread began part way into a position (it filled
  /// some of that position's steps in the tile before).
  size_t tiles_begun_midway(int thread) const { return midway_[thread]; }
  /// Time tiles run so far (0 if every step went through the untiled loop).
  size_t tiles_run() const { return tiles_run_; }
  /// Whether the last spatial sort swept x folded at the periodic seam (else z): see sort_spatially().
  bool sweeps_folded_x() const { return fold_x_; }

  /// Spring-series samples completed since the last take_series(); their tracked rows.
  SpringSeries take_series();
  const std::vector<int32_t>& tracked() const { return tracked_; }

  /// Mean number of contacts per free particle at the last recorded step.
  double contacts_per_particle() const;

  /// Positions, velocities, forces in particle-table order (copies: for scenario code and tests).
  std::vector<Vec3> position() const { return unpermuted(x_); }
  std::vector<Vec3> velocity() const { return unpermuted(v_); }
  std::vector<Vec3> angular_velocity() const { return unpermuted(w_); }
  std::vector<Vec3> force() const { return unpermuted(f_); }
  std::vector<Vec3> torque() const { return unpermuted(t_); }
  /// Spring (or constraint) force on particle `row` at the last step.
  double spring_force(size_t row) const { return fspring_[static_cast<size_t>(inv_perm_[row])]; }

 private:
  /// Forces of the current positions (all threads), then combine_forces().
  void compute_forces(bool record, double disp_dt);
  /// Thread tid's share of compute_forces (its rows), to be called by every thread of a team.
  void force_pass(int tid, bool record, double disp_dt);
  /// Gravity and the vertical springs on rows [b, e), after the contact forces.
  void body_forces(size_t b, size_t e);
  /// The per-thread contact sums combined in thread order (serial).
  void combine_forces(bool record);
  /// Half-kick and drift of rows [b, e); returns gravity's and the springs' work on them.
  double kick_drift(size_t b, size_t e);
  /// Second half-kick of rows [b, e); returns the work of the step's second half.
  double final_kick(size_t b, size_t e);
  /// The springs' work 0.5 F_sp v_z dt on the spring particles in rows [b, e).
  double spring_work(size_t b, size_t e) const;
  /// im3_, ii3_, mg3_, held3_ from the per-particle arrays (after every reordering).
  void expand_per_coordinate();
  /// The serial end of a step: sums, energy bookkeeping, clock, series.
  void finish_step();
  void accumulate_series();
  void partition_rows();
  void split_rows();
  void pair_constants();
  void sync_pair_flags();
  void sort_spatially(std::vector<int32_t>& old_to_new);
  std::vector<Vec3> unpermuted(const std::vector<Vec3>& a) const;

  size_t n_ = 0;
  StaticData st_;
  EngineParams p_;
  ContactTable table_;
  Box box_;
  Vec3 g_;
  double dt_ = 0;
  double time_ = 0;
  int64_t step_ = 0;
  std::array<uint64_t, 4> rng_{};

  // per particle (SoA)
  std::vector<Vec3> x_, v_, w_, f_, t_, vp_, wp_;
  std::vector<double> inv_m_, inv_i_, radius_, mass_, inertia_, fspring_;
  std::vector<int32_t> species_;
  std::vector<uint8_t> fixed_;
  std::vector<double> spring_k_, anchor_;
  std::vector<int32_t> track_slot_;  ///< index into tracked_, or -1
  // per coordinate (3 per particle), for the kicks: inverse mass, inverse inertia, weight m g_k
  // (0 for fixed particles) and 1 for the z of a held (k = inf) particle
  std::vector<double> im3_, ii3_, mg3_;
  std::vector<uint8_t> held3_;

  // Internally particles are kept in spatial (cell) order for cache locality, re-sorted at
  // every neighbour-list build; perm_[internal] is the particle-table row.
  std::vector<int32_t> perm_, inv_perm_, tracked_int_;
  std::vector<int64_t> sort_key_;
  std::vector<int64_t> cell_fill_;    ///< counting sort of sort_spatially
  double sort_cell_ = 1;              ///< cell of the spatial sort: twice the median radius
  bool fold_x_ = false;               ///< the last sort swept x folded at the seam (else z)
  std::vector<int32_t> order_, order_scratch_;
  std::vector<Vec3> vscratch_;
  std::vector<double> dscratch_;
  std::vector<int32_t> iscratch_;
  std::vector<uint8_t> uscratch_;

  NeighborList nl_;
  std::vector<double> pair_mr_;      ///< reduced mass of each list pair
  std::vector<int32_t> pair_type_;   ///< species-pair index into table_ of each list pair
  std::vector<int32_t> pair_img_;    ///< periodic image of each list pair, bits (sx+1) | (sy+1) << 2 | (sz+1) << 4
  std::vector<double> pair_rs_;      ///< r_i + r_j of each list pair (the flags pass loads it instead of two gathers)
  double period_[3] = {0, 0, 0};     ///< box length along periodic axes, 0 along the others
  bool uniform_table_ = false;       ///< every species pair has the same contact constants
  std::vector<int32_t> pair_i_;      ///< row particle of each list pair
  std::vector<uint8_t> pair_flag_;   ///< per step: 1 touching, 2 touched at the last step but not now, 0 neither
  std::vector<size_t> row_split_;   ///< thread t handles rows [row_split_[t], row_split_[t+1])
  std::vector<double> row_cost_;     ///< estimated cost of each row (partition_rows)

  // per thread accumulators
  int nthreads_ = 1;
  std::vector<std::vector<Vec3>> tf_, tt_;
  std::vector<ContactList> tcontacts_;
  std::vector<std::vector<int32_t>> tcidx_;   ///< per thread: its touching/opened pairs, in list order
  std::vector<std::vector<double>> tblock_;   ///< per thread: kernel results of one block of contacts
  struct alignas(64) ThreadSums { double elastic = 0, dissipation = 0, loss = 0; size_t contacts = 0; };
  std::vector<ThreadSums> tsums_;
  /// Pair forces of the list rows [r0, r1) (thread tid's kernel buffers): forces on particles
  /// [own0, own1) are added to f_, t_ directly, others to the thread's buffers tf_, tt_.
  void pair_rows(int tid, size_t r0, size_t r1, size_t own0, size_t own1, bool record, bool track,
                 double disp_dt, ThreadSums& sums, size_t& lo, size_t& hi, Vec3* Fb, Vec3* Tb);

  // Time-tiled steps (run_tiled, docs/performance.md): the rows cut into slabs whose pairs
  // reach only the next slab up, advanced several steps in a wavefront while their data is in
  // cache; with two threads, two wavefronts meeting at one slab boundary.
  struct LevelSums { double drift_work = 0, final_work = 0, dissipation = 0, loss = 0; size_t contacts = 0; };
  bool tiled() const;
  void slab_forces(bool record, double disp_dt);
  void step_slabs_recorded();
  void partition_slabs();
  void slabs_from_reach();
  void choose_split();
  bool tile_rebuild_due(int levels);
  void run_tiled(int64_t n);
  /// What a thread may do of the next tile while it waits at the boundary in this one.
  struct Fill {
    bool ok = false;      ///< the next tile runs on this list (next_clear_)
    int levels = 0;       ///< its steps
    int par = 0;          ///< its parity (slab_sums_, tacc_)
    int64_t next = 0;     ///< its positions done so far
    int next_t = 0;       ///< and the steps done of position `next`
    double busy = 0;      ///< seconds spent on them
  };
  /// A wait at the boundary that fills with the next tile's positions.
  struct WaitAt {
    Engine* e;
    int tid, levels;
    Fill* f;
    double wait(const std::atomic<int>& a, int t, int64_t done) { return e->wait_filling(a, t, tid, done, levels, *f); }
  };
  double wait_filling(const std::atomic<int>& a, int t, int tid, int64_t done, int levels, Fill& f);
  /// Steps [t_begin, t_end) of position p (all steps by default).
  double up_position(int64_t p, int levels, size_t top, int par, WaitAt* wait, int t_begin = 0, int t_end = 1 << 30);
  double down_position(int64_t p, int levels, size_t bottom, int par, WaitAt* wait, int t_begin = 0, int t_end = 1 << 30);
  /// A tile's wavefront from position `start`, step `start_t` (what filling did of it before).
  double tile_up(int levels, int par, int64_t start, int start_t, Fill& f);
  double tile_down(int levels, int par, int64_t start, int start_t, Fill& f);
  void tile_drift(int tid, size_t q, int t, int par);
  void tile_pairs(int tid, size_t q, int t, int par);
  void tile_kick(int tid, size_t q, int t, bool last, int par);
  void finish_tile(int levels, int par);
  LevelSums& slab_sums(int par, size_t q, int t);
  [[noreturn]] void throw_short_team() const;
  std::vector<size_t> slab_;            ///< slab s holds rows [slab_[s], slab_[s+1])
  std::vector<double> slab_cost_;       ///< estimated cost of each slab (partition_rows' weights)
  size_t tile_split_ = 0;               ///< two threads: thread 1 takes slabs [tile_split_, end)
  double split_rate_[2] = {1, 1};       ///< measured cost per busy second of each thread
  std::vector<int32_t> far_, near_;     ///< scratch of partition_slabs
  std::vector<LevelSums> slab_sums_;    ///< per tile parity, slab and step of a tile: its sums
  /// Per thread and tile parity (index 2 tid + parity): the largest |v - U|^2 and squared
  /// displacement at the tile's end (in the list's moving frame), seconds of work on the tile.
  struct alignas(64) TileAcc { double v2 = 0, d2 = 0, busy = 0; };
  std::vector<TileAcc> tacc_;
  bool next_clear_ = false;             ///< the tile after the current one runs without a rebuild
  /// Two threads: slab q sums the pairs of the slab below apart (flow_, tlow_), so that its
  /// sums are the same whichever thread forms those pairs: the slabs the split may be.
  bool below_apart(size_t q) const { return q >= split_lo_ && q <= split_hi_ && q < slab_.size() - 1; }
  void choose_split_range();
  size_t split_lo_ = 0, split_hi_ = 0;  ///< two threads: tile_split_ stays in [split_lo_, split_hi_]
  std::vector<ThreadSums> slab_parts_;  ///< scratch of slab_forces: each slab's sums
  std::vector<Vec3> flow_, tlow_;       ///< force and torque on each particle from the pairs of the slab below
  std::atomic<int> iface_d_{0};         ///< steps of the tile for which thread 1 drifted its bottom slab
  std::atomic<int> iface_p_{0};         ///< steps for which thread 0 summed its pairs onto that slab
  bool late_trip_ = false;              ///< a particle was beyond the skin at a tile's end: rebuild before the next
  size_t late_trips_ = 0;
  size_t tiles_run_ = 0;
  double boundary_wait_[2] = {0, 0};
  size_t filled_[2] = {0, 0};
  size_t midway_[2] = {0, 0};
  double tile_v2_ = -1, tile_d2_ = -1;  ///< maxima at the end of the last tile (-1: unknown)
  /// The list's skin test runs in a frame whose velocity is list_u_ + z list_g_ since the
  /// build (fit_list_frame), from positions at step list_step_: see list_frame().
  Vec3 list_u_{}, list_g_{};
  int64_t list_step_ = 0;
  /// The frame for positions at step s: what the skin test discounts.
  ListFrame list_frame(int64_t s) const {
    const double tau = static_cast<double>(s - list_step_) * dt_;
    return {list_u_ * tau, list_g_ * tau};
  }
  void fit_list_frame();
  /// The largest squared speed of particles [b, e) relative to the skin test's frame.
  double max_frame_speed2(size_t b, size_t e) const;
  /// Builds the list from positions at step s (inside a step's drift they are one ahead).
  void rebuild_at(int64_t s);
  int64_t tile_base_[2] = {0, 0};       ///< per tile parity: the step that tile starts from
  std::vector<std::pair<size_t, size_t>> window_;  ///< per thread: foreign rows it wrote to
  std::vector<std::vector<Vec3>> ttrack_fn_, ttrack_ft_;
  std::vector<std::vector<double>> ttrack_nc_;

  // recorded contacts of the last recorded step
  ContactList contacts_;
  double elastic_ = 0;
  size_t n_contacts_ = 0;

  // energy bookkeeping
  double dissipated_ = 0;
  double work_ext_ = 0;
  double last_dissipation_power_ = 0;   ///< total dashpot + sliding power at the last force evaluation
  double prev_dissipation_power_ = 0;
  struct alignas(64) ThreadKick {
    double drift_work = 0, final_work = 0;
    bool moved = false;
  };
  std::vector<ThreadKick> tkick_;       ///< per thread: its kicks' work and whether its particles left the skin
  bool recording_ = false;              ///< the current step records its contacts
  bool rebuild_due_ = false;            ///< a particle left the skin: rebuild before the forces

  // spring series
  std::vector<int32_t> tracked_;
  std::vector<Vec3> trk_fn_, trk_ft_;        ///< contact force on tracked particles, this step
  std::vector<double> trk_nc_;
  struct SeriesAcc {
    Vec3 x0, x, v, w, fn, ft;
    double fsp = 0, nc = 0, bulk_vx = 0;
  };
  std::vector<SeriesAcc> acc_;
  std::vector<double> slab_sum_, slab_cnt_;
  int64_t acc_steps_ = 0;
  SpringSeries series_;
};

/// Throws PhysicsError if particles overlap by more than tol * min(r_i, r_j), a particle is
/// outside the box, or any value is not finite; `what` names the input in the message.
void validate_state(const StaticData& st, const Frame& f, double overlap_tol, const std::string& what);

}  // namespace gs
