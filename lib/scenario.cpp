#include "scenario.hpp"

#include "box.hpp"
#include "errors.hpp"
#include "units.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

namespace gs {

namespace {

/// xoshiro256** with SplitMix64 seeding: small, fast and the same on every platform; its
/// state is stored in each frame (Frame::rng_state).
struct Rng {
  std::array<uint64_t, 4> s{};
  explicit Rng(uint64_t seed) {
    uint64_t z = seed;
    for (auto& w : s) {
      z += 0x9e3779b97f4a7c15ULL;
      uint64_t x = z;
      x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
      x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
      w = x ^ (x >> 31);
    }
  }
  static uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  uint64_t next() {
    const uint64_t r = rotl(s[1] * 5, 7) * 9, t = s[1] << 17;
    s[2] ^= s[0]; s[3] ^= s[1]; s[1] ^= s[2]; s[0] ^= s[3]; s[2] ^= t; s[3] = rotl(s[3], 45);
    return r;
  }
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  double normal() {
    const double u1 = 1.0 - uniform(), u2 = uniform();
    return std::sqrt(-2 * std::log(u1)) * std::cos(2 * kPi * u2);
  }
};

PairParams paper_pair() { return PairParams{}; }

double mass_of(double d) { return kPaperDensity * sphere_volume(0.5 * d); }

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, sep)) out.push_back(item);
  return out;
}

double parse_number(const std::string& t, const std::string& what) {
  if (t == "inf" || t == "Inf" || t == "infinity") return std::numeric_limits<double>::infinity();
  try {
    size_t pos = 0;
    const double v = std::stod(t, &pos);
    if (pos != t.size()) throw std::invalid_argument(t);
    return v;
  } catch (const std::exception&) {
    throw UsageError(what + ": '" + t + "' is not a number");
  }
}

/// Removes rows `drop` (sorted flags) from the particle table and the frame, remapping contacts.
void remove_rows(const std::vector<uint8_t>& drop, StaticData& st, Frame& f) {
  const size_t n = st.particles.size();
  std::vector<int32_t> map(n, -1);
  size_t w = 0;
  ParticleTable& P = st.particles;
  for (size_t r = 0; r < n; ++r) {
    if (drop[r]) continue;
    map[r] = static_cast<int32_t>(w);
    P.id[w] = P.id[r]; P.radius[w] = P.radius[r]; P.mass[w] = P.mass[r]; P.species[w] = P.species[r];
    P.fixed[w] = P.fixed[r]; P.spring_k[w] = P.spring_k[r]; P.spring_anchor[w] = P.spring_anchor[r];
    f.position[w] = f.position[r]; f.velocity[w] = f.velocity[r]; f.omega[w] = f.omega[r];
    if (!f.force.empty()) { f.force[w] = f.force[r]; f.torque[w] = f.torque[r]; }
    ++w;
  }
  P.resize(w);
  f.position.resize(w); f.velocity.resize(w); f.omega.resize(w);
  if (!f.force.empty()) { f.force.resize(w); f.torque.resize(w); }
  ContactList c;
  const ContactList& o = f.contacts;
  for (size_t k = 0; k < o.size(); ++k) {
    const int32_t a = map[o.i[k]], b = map[o.j[k]];
    if (a < 0 || b < 0) continue;
    c.i.push_back(a); c.j.push_back(b);
    c.force_normal.push_back(o.force_normal[k]); c.force_tangential.push_back(o.force_tangential[k]);
    c.point.push_back(o.point[k]); c.branch.push_back(o.branch[k]); c.spring.push_back(o.spring[k]);
    c.overlap.push_back(o.overlap[k]);
  }
  f.contacts = c;
}

void set_gravity(StaticData& st, double theta_deg, double g) {
  const double th = theta_deg * kPi / 180.0;
  st.setup.gravity = {g * std::sin(th), 0.0, -g * std::cos(th)};
}

/// n spheres of radius rf with centres uniform at random in the slab zlo <= z <= zhi (periodic
/// in x and y), then pushed apart pairwise in Jacobi sweeps over a cell grid until no two are
/// closer than 2 rf. The result is liquid-like: nothing in it to order the settled packing.
/// Overlap removal at these fractions (below ~0.55, far from jamming at 0.64) converges in a few
/// hundred sweeps; the caps below only turn an impossible request into an error.
std::vector<Vec3> random_fill(const Box& b, double zlo, double zhi, long n, double rf, Rng& rng) {
  const double lx = b.length(0), ly = b.length(1), dz = zhi - zlo;
  const double nu = static_cast<double>(n) * sphere_volume(rf) / (lx * ly * (dz + 2 * rf));
  if (!(dz > 0) || nu > 0.55)
    throw UsageError("chute: " + std::to_string(n) + " bulk particles do not fit at random below --lz (solid fraction " +
                     std::to_string(nu) + " > 0.55): raise --lz");
  std::vector<Vec3> x(static_cast<size_t>(n)), dx(static_cast<size_t>(n));
  for (Vec3& p : x) p = {b.lo.x + lx * rng.uniform(), b.lo.y + ly * rng.uniform(), zlo + dz * rng.uniform()};
  const double sigma = 2 * rf;
  const int nc[3] = {std::max(1, static_cast<int>(lx / sigma)), std::max(1, static_cast<int>(ly / sigma)),
                     std::max(1, static_cast<int>(dz / sigma))};
  const double len[3] = {lx, ly, dz}, org[3] = {b.lo.x, b.lo.y, zlo};
  std::vector<int> head(static_cast<size_t>(nc[0]) * nc[1] * nc[2]), next(x.size());
  auto coord = [&](const Vec3& p, int k) { return std::min(nc[k] - 1, std::max(0, static_cast<int>((p[k] - org[k]) / len[k] * nc[k]))); };
  // Neighbour cells along one axis, without repeats when the grid has fewer than 3 cells.
  auto around = [&](int c, int k, int out[3]) {
    int m = 0;
    for (int d = -1; d <= 1; ++d) {
      int v = c + d;
      if (k < 2) v = (v + nc[k]) % nc[k];
      else if (v < 0 || v >= nc[k]) continue;
      bool seen = false;
      for (int q = 0; q < m; ++q) seen |= out[q] == v;
      if (!seen) out[m++] = v;
    }
    return m;
  };
  for (int sweep = 0;; ++sweep) {
    if (sweep == 100000) throw UsageError("chute: the random fill did not converge: raise --lz");
    std::fill(head.begin(), head.end(), -1);
    for (size_t i = 0; i < x.size(); ++i) {
      const size_t c = (static_cast<size_t>(coord(x[i], 2)) * nc[1] + coord(x[i], 1)) * nc[0] + coord(x[i], 0);
      next[i] = head[c];
      head[c] = static_cast<int>(i);
    }
    std::fill(dx.begin(), dx.end(), Vec3{});
    bool overlap = false;
    for (size_t i = 0; i < x.size(); ++i) {
      int ax[3], ay[3], az[3];
      const int mx = around(coord(x[i], 0), 0, ax), my = around(coord(x[i], 1), 1, ay), mz = around(coord(x[i], 2), 2, az);
      for (int a = 0; a < mz; ++a)
        for (int c = 0; c < my; ++c)
          for (int e = 0; e < mx; ++e)
            for (int j = head[(static_cast<size_t>(az[a]) * nc[1] + ay[c]) * nc[0] + ax[e]]; j >= 0; j = next[j]) {
              if (static_cast<size_t>(j) <= i) continue;
              Vec3 d = b.minimum_image(x[i] - x[j]);
              double dist = norm(d);
              if (dist >= sigma) continue;
              overlap = true;
              if (dist < 1e-12) {
                d = {rng.normal(), rng.normal(), rng.normal()};
                dist = norm(d);
              }
              // Each moves half the overlap plus 1 %, so a pair just separated stays separated.
              const Vec3 push = d * (0.5 * (1.01 * sigma - dist) / dist);
              dx[i] += push;
              dx[static_cast<size_t>(j)] -= push;
            }
    }
    if (!overlap) break;
    for (size_t i = 0; i < x.size(); ++i) {
      x[i] = b.wrap(x[i] + dx[i]);
      x[i].z = std::min(zhi, std::max(zlo, x[i].z));
    }
  }
  return x;
}

}  // namespace

void replicate_x(int n, StaticData& st, Frame& f) {
  if (n <= 1) return;
  const size_t n0 = st.particles.size();
  const double L = st.setup.box.length(0);
  int64_t next_id = 0;
  for (int64_t v : st.particles.id) next_id = std::max(next_id, v + 1);
  const ContactList c0 = f.contacts;
  for (int copy = 1; copy < n; ++copy) {
    for (size_t r = 0; r < n0; ++r) {
      const ParticleTable& P = st.particles;
      st.particles.add(P.id[r] + copy * next_id, P.radius[r], P.mass[r], P.species[r], P.fixed[r], P.spring_k[r], P.spring_anchor[r]);
      f.position.push_back(f.position[r] + Vec3{copy * L, 0, 0});
      f.velocity.push_back(f.velocity[r]);
      f.omega.push_back(f.omega[r]);
      if (!f.force.empty()) { f.force.push_back(f.force[r]); f.torque.push_back(f.torque[r]); }
    }
  }
  st.setup.box.hi.x = st.setup.box.lo.x + n * L;
  // Contacts across the old periodic boundary now join copy k to copy k+1 (or the last to the
  // first): re-pair them by the branch vector.
  f.contacts.clear();
  for (int copy = 0; copy < n; ++copy)
    for (size_t k = 0; k < c0.size(); ++k) {
      const size_t i = c0.i[k] + copy * n0;
      const Vec3 xj = f.position[i] + c0.branch[k];
      int cj = copy;
      const double dx = f.position[c0.j[k] + copy * n0].x - xj.x;
      if (dx > 0.5 * L) cj = (copy + n - 1) % n;
      if (dx < -0.5 * L) cj = (copy + 1) % n;
      f.contacts.i.push_back(static_cast<int32_t>(i));
      f.contacts.j.push_back(static_cast<int32_t>(c0.j[k] + cj * n0));
      f.contacts.force_normal.push_back(c0.force_normal[k]);
      f.contacts.force_tangential.push_back(c0.force_tangential[k]);
      f.contacts.point.push_back(st.setup.box.wrap(c0.point[k] + Vec3{copy * L, 0, 0}));
      f.contacts.branch.push_back(c0.branch[k]);
      f.contacts.spring.push_back(c0.spring[k]);
      f.contacts.overlap.push_back(c0.overlap[k]);
    }
}

bool file_exists(const std::string& path) {
  struct stat sb;
  return ::stat(path.c_str(), &sb) == 0;
}

IntruderSpec parse_intruder(const std::string& text) {
  const auto parts = split(text, ',');
  if (parts.size() != 3) throw UsageError("intruder '" + text + "': expected S,z_I,k (e.g. 2.4,15,20 or 2.4,15,inf)");
  IntruderSpec s;
  s.S = parse_number(parts[0], "intruder size ratio");
  s.z_anchor = parse_number(parts[1], "intruder anchor height");
  s.k = parse_number(parts[2], "intruder spring stiffness");
  if (!(s.S > 0) || std::isinf(s.S)) throw UsageError("intruder '" + text + "': S must be > 0");
  if (!std::isfinite(s.z_anchor)) throw UsageError("intruder '" + text + "': z_I must be finite");
  if (!(s.k > 0)) throw UsageError("intruder '" + text + "': k must be > 0 (or inf)");
  return s;
}

void add_scenario_options(CLI::App& app, ScenarioOptions& o) {
  app.add_option("--lx", o.lx, "chute: box length along x (periodic)")->check(CLI::PositiveNumber);
  app.add_option("--ly", o.ly, "chute: box width along y (periodic)")->check(CLI::PositiveNumber);
  app.add_option("--lz", o.lz, "chute: box height (room for the initial lattice)")->check(CLI::PositiveNumber);
  app.add_option("--d-bulk", o.d_bulk, "chute: bulk diameter")->check(CLI::PositiveNumber);
  app.add_option("--height", o.height, "chute: target flow height (sets the bulk count)")->check(CLI::PositiveNumber);
  app.add_option("--n-bulk", o.n_bulk, "chute: number of bulk particles (overrides --height)");
  app.add_option("--nu-fill", o.nu_fill, "chute: solid fraction used to turn --height into a count")->check(CLI::Range(0.1, 0.74));
  app.add_option("--d-base", o.d_base, "chute: base particle diameter")->check(CLI::PositiveNumber);
  app.add_option("--lattice-gap", o.lattice_gap, "chute: extra spacing of the initial lattice, relative to d")->check(CLI::NonNegativeNumber);
  app.add_option("--v-random", o.v_random, "chute: rms of initial random velocities")->check(CLI::NonNegativeNumber);
  app.add_option("--seed", o.seed, "random seed");
  app.add_option("--intruder", o.intruders, "chute: an intruder 'S,z_I,k' (repeat; k = inf holds z)");
  app.add_option("--lammps-data", o.lammps_data, "scenario lammps: the LAMMPS data file to read");
}

void add_override_options(CLI::App& app, Overrides& o) {
  app.add_option("--dt", o.dt, "time step (default t_c/50)")->check(CLI::PositiveNumber);
  app.add_option("--tc", o.tc, "contact duration t_c of every pair")->check(CLI::PositiveNumber);
  app.add_option("--rc", o.rc, "restitution r_c of every pair, in (0, 1]");
  app.add_option("--mu", o.mu, "sliding friction of every pair")->check(CLI::NonNegativeNumber);
  app.add_option("--mu-bi", o.mu_bi, "bulk-intruder friction (species 0-2 and 2-2)")->check(CLI::NonNegativeNumber);
  app.add_option("--mu-pair", o.mu_pair, "friction of one species pair 'a,b,mu' (repeat)");
  app.add_option("--kt-over-kn", o.kt_over_kn, "tangential/normal stiffness")->check(CLI::NonNegativeNumber);
  app.add_option("--gt-over-gn", o.gt_over_gn, "tangential/normal damping")->check(CLI::NonNegativeNumber);
  app.add_option("--theta", o.theta_deg, "inclination in degrees: gravity g (sin theta, 0, -cos theta)");
  app.add_option("--g", o.g, "magnitude of gravity")->check(CLI::NonNegativeNumber);
  app.add_option("--insert", o.insert, "insert an intruder 'S,z_I,k' into the start state (fork; repeat)");
  app.add_option("--replicate-x", o.replicate_x, "copies of the start state side by side along x")->check(CLI::PositiveNumber);
}

void apply_overrides(const CLI::App& app, const Overrides& o, StaticData& st, Frame& f) {
  Materials& m = st.materials;
  const int n = m.size();
  auto given = [&](const char* name) { return app.count(name) > 0; };
  if (o.replicate_x > 1) replicate_x(o.replicate_x, st, f);
  if (!o.insert.empty()) {
    std::vector<IntruderSpec> specs;
    for (const auto& t : o.insert) specs.push_back(parse_intruder(t));
    insert_intruders(specs, o.mu_bi, st, f);
  }
  const int ns = m.size();
  for (int a = 0; a < ns; ++a)
    for (int b = 0; b < ns; ++b) {
      PairParams p = m.of(a, b);
      if (given("--tc")) p.tc = o.tc;
      if (given("--rc")) p.rc = o.rc;
      if (given("--mu")) p.mu = o.mu;
      if (given("--kt-over-kn")) p.kt_over_kn = o.kt_over_kn;
      if (given("--gt-over-gn")) p.gt_over_gn = o.gt_over_gn;
      m.pair[static_cast<size_t>(a) * ns + b] = p;
    }
  (void)n;
  if (given("--mu-bi")) {
    if (ns <= kIntruder) throw UsageError("--mu-bi: the state has no intruder species");
    PairParams p = m.of(kBulk, kIntruder);
    p.mu = o.mu_bi;
    m.set(kBulk, kIntruder, p);
    PairParams q = m.of(kIntruder, kIntruder);
    q.mu = o.mu_bi;
    m.set(kIntruder, kIntruder, q);
  }
  for (const auto& t : o.mu_pair) {
    const auto parts = split(t, ',');
    if (parts.size() != 3) throw UsageError("--mu-pair '" + t + "': expected a,b,mu");
    const int a = static_cast<int>(parse_number(parts[0], "--mu-pair species")), b = static_cast<int>(parse_number(parts[1], "--mu-pair species"));
    if (a < 0 || b < 0 || a >= ns || b >= ns) throw UsageError("--mu-pair '" + t + "': no such species");
    PairParams p = m.of(a, b);
    p.mu = parse_number(parts[2], "--mu-pair mu");
    m.set(a, b, p);
  }
  if (given("--theta") || given("--g")) {
    const double th = given("--theta") ? o.theta_deg : std::atan2(st.setup.gravity.x, -st.setup.gravity.z) * 180.0 / kPi;
    const double g = given("--g") ? o.g : norm(st.setup.gravity);
    set_gravity(st, th, g);
  }
  if (given("--dt")) {
    st.setup.dt = o.dt;
  } else if (given("--tc")) {
    st.setup.dt = o.tc / 50.0;
  }
  m.validate();
}

std::string scenario_names() { return "chute, lammps"; }

void build_scenario(const std::string& name, const ScenarioOptions& o, StaticData& st, Frame& f) {
  if (name == "chute") return build_chute(o, st, f);
  if (name == "lammps") {
    if (o.lammps_data.empty()) throw UsageError("scenario lammps needs --lammps-data FILE");
    return read_lammps_data(o.lammps_data, o, st, f);
  }
  throw UsageError("unknown scenario '" + name + "' (known: " + scenario_names() + ")");
}

void build_chute(const ScenarioOptions& o, StaticData& st, Frame& f) {
  Rng rng(o.seed);
  st = StaticData{};
  f = Frame{};
  st.materials.add("bulk", kPaperDensity, paper_pair());
  st.materials.add("base", kPaperDensity, paper_pair());
  Box& b = st.setup.box;
  b.lo = {0, 0, -o.d_base};
  b.hi = {o.lx, o.ly, o.lz};
  b.periodic[0] = b.periodic[1] = true;
  b.periodic[2] = false;
  set_gravity(st, 22.0, kPaperGravity);
  st.setup.dt = paper_pair().tc / 50.0;

  // Base: random sequential addition of disks (no overlap in projection) to saturation, with
  // the centres jittered in 0 <= z <= d_base/2 for roughness.
  const double rb = 0.5 * o.d_base;
  std::vector<Vec3> base;
  const double cell = o.d_base;
  const int ncx = std::max(1, static_cast<int>(o.lx / cell)), ncy = std::max(1, static_cast<int>(o.ly / cell));
  std::vector<std::vector<int>> grid(static_cast<size_t>(ncx) * ncy);
  auto cidx = [&](double x, double y) {
    const int cx = std::min(ncx - 1, static_cast<int>(x / o.lx * ncx)), cy = std::min(ncy - 1, static_cast<int>(y / o.ly * ncy));
    return std::pair<int, int>(cx, cy);
  };
  auto fits = [&](double x, double y) {
    const auto [cx, cy] = cidx(x, y);
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy) {
        const int gx = (cx + dx + ncx) % ncx, gy = (cy + dy + ncy) % ncy;
        for (int k : grid[static_cast<size_t>(gy) * ncx + gx]) {
          const Vec3 d = b.minimum_image(Vec3{x, y, 0} - Vec3{base[k].x, base[k].y, 0});
          if (d.x * d.x + d.y * d.y < o.d_base * o.d_base) return false;
        }
      }
    return true;
  };
  auto place = [&](double x, double y) {
    const auto [cx, cy] = cidx(x, y);
    grid[static_cast<size_t>(cy) * ncx + cx].push_back(static_cast<int>(base.size()));
    base.push_back({x, y, rb * rng.uniform()});
  };
  // Random phase until insertions become rare, then a sweep over a fine grid of candidate
  // centres in random order, which fills every hole left: the layer is saturated.
  for (long failures = 0; failures < 20000;) {
    const double x = o.lx * rng.uniform(), y = o.ly * rng.uniform();
    if (fits(x, y)) { place(x, y); failures = 0; } else { ++failures; }
  }
  {
    const double h = 0.02 * o.d_base;
    const long gx = static_cast<long>(o.lx / h), gy = static_cast<long>(o.ly / h);
    std::vector<long> cand(static_cast<size_t>(gx * gy));
    for (size_t k = 0; k < cand.size(); ++k) cand[k] = static_cast<long>(k);
    for (size_t k = cand.size(); k > 1; --k) std::swap(cand[k - 1], cand[rng.next() % k]);
    for (long c : cand) {
      const double x = (c % gx + 0.5) * o.lx / gx, y = (c / gx + 0.5) * o.ly / gy;
      if (fits(x, y)) place(x, y);
    }
  }
  int64_t id = 0;
  for (const Vec3& p : base) {
    st.particles.add(id++, rb, mass_of(o.d_base), kBase, true);
    f.position.push_back(p);
    f.velocity.push_back({});
    f.omega.push_back({});
  }

  // Intruders first (so their rows are easy to find), then the bulk lattice around them.
  std::vector<IntruderSpec> specs;
  for (const auto& t : o.intruders) specs.push_back(parse_intruder(t));
  const double r = 0.5 * o.d_bulk;
  long n_bulk = o.n_bulk > 0 ? o.n_bulk
                             : std::lround(o.nu_fill * o.height * o.lx * o.ly / sphere_volume(r));
  // A loose simple-cubic lattice of spacing s when it fits in the box. Otherwise a random
  // liquid-like fill (random_fill): stacked close-packed layers would fit too, but they settle
  // into a crystal that slides layer on layer and keeps accelerating (measured on the paper's
  // chute: nu 0.64 with layers, v_x 9 at t = 114 and rising), so the flow never becomes the
  // disordered dense flow the paper studies.
  const double s = o.d_bulk * (1 + o.lattice_gap);
  const double z0 = rb + rb + r + o.lattice_gap * o.d_bulk + 0.01;
  const int nx = static_cast<int>(o.lx / s), ny = static_cast<int>(o.ly / s);
  if (nx < 1 || ny < 1) throw UsageError("chute: box smaller than one bulk particle");
  const long per_layer = static_cast<long>(nx) * ny;
  const bool loose_fits = z0 + s * static_cast<double>((n_bulk + per_layer - 1) / per_layer - 1) + r <= o.lz;
  std::vector<Vec3> lattice;
  if (loose_fits) {
    const double ax = o.lx / nx, ay = o.ly / ny;
    long placed = 0;
    for (int layer = 0; placed < n_bulk; ++layer) {
      const double z = z0 + layer * s;
      for (int iy = 0; iy < ny && placed < n_bulk; ++iy)
        for (int ix = 0; ix < nx && placed < n_bulk; ++ix) {
          lattice.push_back(st.setup.box.wrap(Vec3{(ix + 0.5) * ax, (iy + 0.5) * ay, z}));
          ++placed;
        }
    }
  } else {
    lattice = random_fill(b, z0, o.lz - r - 0.01, n_bulk, r * (1 + o.lattice_gap), rng);
  }
  for (const Vec3& p : lattice) {
    st.particles.add(id++, r, mass_of(o.d_bulk), kBulk, false);
    f.position.push_back(p);
    f.velocity.push_back({o.v_random * rng.normal(), o.v_random * rng.normal(), o.v_random * rng.normal()});
    f.omega.push_back({});
  }
  f.rng_state = rng.s;
  if (!specs.empty()) insert_intruders(specs, 0.5, st, f);
}

void insert_intruders(const std::vector<IntruderSpec>& specs, double mu_bi, StaticData& st, Frame& f) {
  Materials& m = st.materials;
  if (m.size() <= kIntruder) {
    while (m.size() < kIntruder) m.add("species" + std::to_string(m.size()), kPaperDensity, m.of(0, 0));
    m.add("intruder", m.species[0].density, m.of(kBulk, kBulk));
    PairParams p = m.of(kBulk, kBulk);
    p.mu = mu_bi;
    m.set(kBulk, kIntruder, p);
    m.set(kIntruder, kIntruder, p);
  }
  const Box& b = st.setup.box;
  const size_t n0 = st.particles.size();
  int64_t next_id = 0;
  for (int64_t v : st.particles.id) next_id = std::max(next_id, v + 1);
  const double d_b = 2 * st.particles.radius[0];  // the bulk diameter is the unit of S
  double d_bulk = 0;
  for (size_t r = 0; r < n0; ++r)
    if (st.particles.species[r] == kBulk) { d_bulk = 2 * st.particles.radius[r]; break; }
  if (d_bulk == 0) d_bulk = d_b;
  std::vector<uint8_t> drop(n0 + specs.size(), 0);
  for (size_t k = 0; k < specs.size(); ++k) {
    const IntruderSpec& s = specs[k];
    const double ri = 0.5 * s.S * d_bulk;
    const Vec3 x{b.lo.x + (k + 0.5) * b.length(0) / specs.size(), b.lo.y + 0.5 * b.length(1), s.z_anchor};
    if (!b.contains(x)) throw UsageError("intruder at z_I = " + std::to_string(s.z_anchor) + " is outside the box");
    for (size_t r = 0; r < n0; ++r) {
      if (drop[r]) continue;
      const double d = norm(b.minimum_image(f.position[r] - x));
      if (d < ri + st.particles.radius[r] + 0.01 * d_bulk) {
        if (st.particles.fixed[r]) throw UsageError("intruder at z_I = " + std::to_string(s.z_anchor) + " overlaps the base");
        drop[r] = 1;
      }
    }
    st.particles.add(next_id++, ri, m.species[kIntruder].density * sphere_volume(ri), kIntruder, false, s.k, s.z_anchor);
    f.position.push_back(x);
    // Start with the mean velocity of the bulk at that height, so it joins the flow gently.
    Vec3 v{};
    double cnt = 0;
    for (size_t r = 0; r < n0; ++r)
      if (!st.particles.fixed[r] && std::fabs(f.position[r].z - x.z) < ri) { v += f.velocity[r]; cnt += 1; }
    if (cnt > 0) v = v / cnt;
    if (std::isinf(s.k)) v.z = 0;
    f.velocity.push_back(v);
    f.omega.push_back({});
    if (!f.force.empty()) { f.force.push_back({}); f.torque.push_back({}); }
  }
  remove_rows(drop, st, f);
}

void read_lammps_data(const std::string& path, const ScenarioOptions& o, StaticData& st, Frame& f) {
  std::ifstream in(path);
  if (!in) throw InputError(path + ": cannot read");
  st = StaticData{};
  f = Frame{};
  st.materials.add("bulk", kPaperDensity, paper_pair());
  st.materials.add("base", kPaperDensity, paper_pair());
  Box& b = st.setup.box;
  b.periodic[0] = b.periodic[1] = true;
  b.periodic[2] = false;
  set_gravity(st, 22.0, kPaperGravity);
  st.setup.dt = paper_pair().tc / 50.0;
  std::string line, section;
  struct Atom { int type; double d, rho; Vec3 x, v, w; };
  std::map<long, Atom> atoms;
  long lineno = 0;
  auto fail = [&](const std::string& why) { throw InputError(path + ":" + std::to_string(lineno) + ": " + why); };
  while (std::getline(in, line)) {
    ++lineno;
    const std::string t = line.substr(0, line.find('#'));
    std::istringstream ss(t);
    std::vector<std::string> w;
    for (std::string x; ss >> x;) w.push_back(x);
    if (w.empty()) continue;
    if (w.size() >= 4 && w[2] == "xlo") { b.lo.x = std::stod(w[0]); b.hi.x = std::stod(w[1]); continue; }
    if (w.size() >= 4 && w[2] == "ylo") { b.lo.y = std::stod(w[0]); b.hi.y = std::stod(w[1]); continue; }
    if (w.size() >= 4 && w[2] == "zlo") { b.lo.z = std::stod(w[0]); b.hi.z = std::stod(w[1]); continue; }
    if (w[0] == "Atoms" || w[0] == "Velocities") { section = w[0]; continue; }
    if (std::isalpha(static_cast<unsigned char>(w[0][0]))) { section = w[0]; continue; }
    try {
      if (section == "Atoms") {
        if (w.size() < 7) fail("atom line needs id type diameter density x y z");
        Atom a;
        a.type = std::stoi(w[1]); a.d = std::stod(w[2]); a.rho = std::stod(w[3]);
        a.x = {std::stod(w[4]), std::stod(w[5]), std::stod(w[6])};
        atoms[std::stol(w[0])] = a;
      } else if (section == "Velocities") {
        if (w.size() < 7) fail("velocity line needs id vx vy vz wx wy wz");
        auto it = atoms.find(std::stol(w[0]));
        if (it == atoms.end()) fail("velocity of unknown atom " + w[0]);
        it->second.v = {std::stod(w[1]), std::stod(w[2]), std::stod(w[3])};
        it->second.w = {std::stod(w[4]), std::stod(w[5]), std::stod(w[6])};
      }
    } catch (const std::invalid_argument&) {
      fail("not a number");
    }
  }
  if (atoms.empty()) throw InputError(path + ": no atoms (is it a LAMMPS data file with atom_style sphere?)");
  for (const auto& [id, a] : atoms) {
    const bool base = a.type == 2;
    st.particles.add(id, 0.5 * a.d, a.rho * sphere_volume(0.5 * a.d), base ? kBase : kBulk, base);
    f.position.push_back(b.wrap(a.x));
    f.velocity.push_back(base ? Vec3{} : a.v);
    f.omega.push_back(base ? Vec3{} : a.w);
  }
  (void)o;
}

double base_support_height(const StaticData& st, const Frame& f, double r, double h) {
  const Box& b = st.setup.box;
  double worst = std::numeric_limits<double>::infinity();
  for (double x = b.lo.x; x < b.hi.x; x += h)
    for (double y = b.lo.y; y < b.hi.y; y += h) {
      double zmin = -std::numeric_limits<double>::infinity();
      for (size_t k = 0; k < st.particles.size(); ++k) {
        if (!st.particles.fixed[k]) continue;
        const Vec3 d = b.minimum_image(Vec3{x, y, 0} - Vec3{f.position[k].x, f.position[k].y, 0});
        const double reach = r + st.particles.radius[k];
        const double rho2 = d.x * d.x + d.y * d.y;
        if (rho2 < reach * reach) zmin = std::max(zmin, f.position[k].z + std::sqrt(reach * reach - rho2));
      }
      worst = std::min(worst, zmin);
    }
  return worst;
}

double flow_height(const StaticData& st, const Frame& f) {
  const double dz = 0.1;
  double ztop = 0;
  for (size_t k = 0; k < st.particles.size(); ++k)
    if (!st.particles.fixed[k]) ztop = std::max(ztop, f.position[k].z + st.particles.radius[k]);
  const size_t nb = static_cast<size_t>(std::ceil(ztop / dz)) + 1;
  std::vector<double> vol(nb, 0.0);
  for (size_t k = 0; k < st.particles.size(); ++k) {
    if (st.particles.fixed[k]) continue;
    const double r = st.particles.radius[k], z = f.position[k].z;
    // Volume of the sphere between planes a and b: integral of pi (r^2 - (s - z)^2) ds.
    auto cap = [&](double s) { const double u = std::clamp(s - z, -r, r); return kPi * (r * r * u - u * u * u / 3); };
    const long b0 = std::max(0L, static_cast<long>(std::floor((z - r) / dz))), b1 = std::min<long>(static_cast<long>(nb) - 1, static_cast<long>(std::floor((z + r) / dz)));
    for (long bb = b0; bb <= b1; ++bb) vol[static_cast<size_t>(bb)] += cap((bb + 1) * dz) - cap(bb * dz);
  }
  const double area = st.setup.box.length(0) * st.setup.box.length(1);
  std::vector<double> nu(nb), nz;
  for (size_t k = 0; k < nb; ++k) {
    nu[k] = vol[k] / (area * dz);
    if (nu[k] > 0.1) nz.push_back(nu[k]);
  }
  if (nz.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::nth_element(nz.begin(), nz.begin() + static_cast<long>(nz.size() / 2), nz.end());
  const double half = 0.5 * nz[nz.size() / 2];
  for (size_t k = nb; k-- > 1;)
    if (nu[k - 1] >= half && nu[k] < half) {
      // Linear interpolation between bin centres.
      const double z1 = (k - 0.5) * dz, z2 = (k + 0.5) * dz;
      return z1 + (z2 - z1) * (nu[k - 1] - half) / (nu[k - 1] - nu[k]);
    }
  return std::numeric_limits<double>::quiet_NaN();
}

double steady_time(const std::vector<double>& times, const std::vector<double>& kinetic, double band) {
  const size_t n = times.size();
  if (n < 4 || kinetic.size() != n) return std::numeric_limits<double>::quiet_NaN();
  double mean = 0;
  for (size_t k = n / 2; k < n; ++k) mean += kinetic[k];
  mean /= static_cast<double>(n - n / 2);
  if (std::fabs(kinetic[n - 1] - mean) > band * mean) return std::numeric_limits<double>::quiet_NaN();
  size_t first = n - 1;
  while (first > 0 && std::fabs(kinetic[first - 1] - mean) <= band * mean) --first;
  return times[first];
}

}  // namespace gs
