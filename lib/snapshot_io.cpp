#include "snapshot_io.hpp"

#include "atomic_output.hpp"
#include "errors.hpp"
#include "h5.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <limits>
#include <map>

namespace gs {

namespace {

using h5::Dataset;
using h5::File;
using h5::Group;
using h5::check_schema;
using h5::read_provenance;
using h5::write_provenance;

constexpr int kNumDiag = 9;
const char* const kDiagNames[kNumDiag] = {"kinetic",          "rotational", "elastic",
                                          "gravity_potential", "spring_potential", "dissipated",
                                          "work_external",    "flow_height", "dissipation_power"};
double& diag_ref(Diagnostics& d, int k) {
  double* p[kNumDiag] = {&d.kinetic,          &d.rotational, &d.elastic,       &d.gravity_potential,
                         &d.spring_potential, &d.dissipated, &d.work_external, &d.flow_height,
                         &d.dissipation_power};
  return *p[k];
}
double diag_val(const Diagnostics& d, int k) { return diag_ref(const_cast<Diagnostics&>(d), k); }

const char* const kPairNames[5] = {"tc", "rc", "mu", "kt_over_kn", "gt_over_gn"};
double& pair_ref(PairParams& p, int k) {
  double* q[5] = {&p.tc, &p.rc, &p.mu, &p.kt_over_kn, &p.gt_over_gn};
  return *q[k];
}

// Rows per chunk of the small per-frame and per-contact datasets: large enough that a long
// run does not make millions of chunks, small enough that reading one frame (which reads
// whole chunks) costs little more than the frame itself: a frame of N particles has ~3N
// contacts, so a 1024-row contact chunk (136 KiB over all contact datasets) is below one
// frame's contacts for N > 340.
constexpr hsize_t kScalarChunk = 256;
constexpr hsize_t kContactChunk = 1024;
constexpr hsize_t kSeriesChunk = 256;

[[noreturn]] void misuse(const std::string& what) { throw Error(what, kExitFailure); }

// ---------------------------------------------------------------- static data

void write_static(Group& root, const StaticData& st, const Provenance& prov) {
  root.set_attr("schema", std::string(kSnapshotSchema));
  root.set_attr("schema_version", kSnapshotSchemaVersion);
  write_provenance(root, prov);

  Group s = root.create_group("setup");
  const Box& b = st.setup.box;
  s.set_attr("box_lo", std::vector<double>{b.lo.x, b.lo.y, b.lo.z});
  s.set_attr("box_hi", std::vector<double>{b.hi.x, b.hi.y, b.hi.z});
  s.set_attr("periodic", std::vector<int64_t>{b.periodic[0], b.periodic[1], b.periodic[2]});
  s.set_attr("gravity", std::vector<double>{st.setup.gravity.x, st.setup.gravity.y, st.setup.gravity.z});
  s.set_attr("dt", st.setup.dt);
  s.set_attr("config", st.config);

  const Materials& m = st.materials;
  const size_t ns = m.species.size();
  if (m.pair.size() != ns * ns) misuse("materials: pair table size does not match species count");
  Group g = root.create_group("materials");
  std::vector<std::string> names;
  std::vector<double> dens;
  for (const auto& sp : m.species) {
    names.push_back(sp.name);
    dens.push_back(sp.density);
  }
  g.write_strings("species_name", names);
  g.write("density", dens);
  for (int k = 0; k < 5; ++k) {
    std::vector<double> v(ns * ns);
    for (size_t q = 0; q < v.size(); ++q) v[q] = pair_ref(const_cast<PairParams&>(m.pair[q]), k);
    g.write(kPairNames[k], v, {ns, ns});
  }

  const ParticleTable& pt = st.particles;
  const size_t n = pt.size();
  if (pt.radius.size() != n || pt.mass.size() != n || pt.species.size() != n || pt.fixed.size() != n ||
      pt.spring_k.size() != n || pt.spring_anchor.size() != n)
    misuse("particle table columns have different lengths");
  Group p = root.create_group("particles");
  p.write("id", pt.id);
  p.write("radius", pt.radius);
  p.write("mass", pt.mass);
  p.write("species", pt.species);
  p.write("fixed", pt.fixed);
  p.write("spring_k", pt.spring_k);
  p.write("spring_anchor", pt.spring_anchor);
}

StaticData read_static(const Group& root, const std::string& label) {
  StaticData st;
  Group s = root.group("setup");
  auto lo = s.attr_doubles("box_lo"), hi = s.attr_doubles("box_hi"), g = s.attr_doubles("gravity");
  auto per = s.attr_ints("periodic");
  if (lo.size() != 3 || hi.size() != 3 || g.size() != 3 || per.size() != 3)
    throw InputError(s.where() + ": box_lo, box_hi, gravity and periodic must have 3 entries");
  st.setup.box.lo = {lo[0], lo[1], lo[2]};
  st.setup.box.hi = {hi[0], hi[1], hi[2]};
  for (int k = 0; k < 3; ++k) st.setup.box.periodic[k] = per[k] != 0;
  st.setup.gravity = {g[0], g[1], g[2]};
  st.setup.dt = s.attr_double("dt");
  st.config = s.attr_string("config");

  Group m = root.group("materials");
  auto names = m.dataset("species_name").read_strings();
  const size_t ns = names.size();
  auto dens = m.read<double>("density", static_cast<long long>(ns));
  for (size_t k = 0; k < ns; ++k) st.materials.species.push_back({names[k], dens[k]});
  st.materials.pair.assign(ns * ns, PairParams{});
  for (int k = 0; k < 5; ++k) {
    auto v = m.read<double>(kPairNames[k], static_cast<long long>(ns * ns));
    for (size_t q = 0; q < v.size(); ++q) pair_ref(st.materials.pair[q], k) = v[q];
  }

  Group p = root.group("particles");
  ParticleTable& pt = st.particles;
  pt.id = p.read<int64_t>("id");
  const auto n = static_cast<long long>(pt.id.size());
  pt.radius = p.read<double>("radius", n);
  pt.mass = p.read<double>("mass", n);
  pt.species = p.read<int32_t>("species", n);
  pt.fixed = p.read<uint8_t>("fixed", n);
  pt.spring_k = p.read<double>("spring_k", n);
  pt.spring_anchor = p.read<double>("spring_anchor", n);
  for (long long r = 0; r < n; ++r)
    if (pt.species[r] < 0 || static_cast<size_t>(pt.species[r]) >= ns)
      throw InputError(label + ": particle row " + std::to_string(r) + " has species " + std::to_string(pt.species[r]) +
                       " but only " + std::to_string(ns) + " species are defined");
  return st;
}

std::vector<int32_t> tracked_rows(const ParticleTable& pt) {
  std::vector<int32_t> t;
  for (size_t r = 0; r < pt.size(); ++r)
    if (pt.on_spring(r)) t.push_back(static_cast<int32_t>(r));
  return t;
}

// ---------------------------------------------------------------- frame datasets

struct FrameSets {
  Dataset time, step, position, velocity, omega, force, torque, has_force, rng_state, momentum, contact_start,
      contact_count;
  Dataset diag[kNumDiag];
  Dataset ci, cj, cfn, cft, cpoint, cbranch, cspring, coverlap;

  // The per-frame datasets, `time` last (it is written last, see write order).
  std::vector<Dataset*> per_frame() {
    std::vector<Dataset*> v = {&contact_start, &contact_count, &step,     &position, &velocity,
                                  &omega,         &force,         &torque,   &has_force, &rng_state,
                                  &momentum};
    for (auto& d : diag) v.push_back(&d);
    v.push_back(&time);
    return v;
  }
  std::vector<Dataset*> contacts() { return {&ci, &cj, &cfn, &cft, &cpoint, &cbranch, &cspring, &coverlap}; }
};

FrameSets create_frames(Group& root, size_t n, int deflate) {
  Group fr = root.create_group("frames");
  Group c = fr.create_group("contacts");
  FrameSets s;
  auto ext = [&](Group& g, const char* name, hid_t type, std::vector<hsize_t> chunk) {
    std::vector<hsize_t> dims = chunk;
    dims[0] = 0;
    return g.create_dataset(name, type, dims, h5::Layout{chunk, true, deflate});
  };
  const hsize_t N = n;
  // A time never written reads as NaN: the mark of a frame torn by a killed writer.
  s.time = fr.create_dataset("time", H5T_NATIVE_DOUBLE, {0}, h5::Layout{{kScalarChunk}, true, deflate, true});
  s.step = ext(fr, "step", H5T_NATIVE_INT64, {kScalarChunk});
  s.position = ext(fr, "position", H5T_NATIVE_DOUBLE, {1, N, 3});
  s.velocity = ext(fr, "velocity", H5T_NATIVE_DOUBLE, {1, N, 3});
  s.omega = ext(fr, "omega", H5T_NATIVE_DOUBLE, {1, N, 3});
  s.force = ext(fr, "force", H5T_NATIVE_DOUBLE, {1, N, 3});
  s.torque = ext(fr, "torque", H5T_NATIVE_DOUBLE, {1, N, 3});
  s.has_force = ext(fr, "has_force", H5T_NATIVE_UINT8, {kScalarChunk});
  s.rng_state = ext(fr, "rng_state", H5T_NATIVE_UINT64, {kScalarChunk, 4});
  s.momentum = ext(fr, "momentum", H5T_NATIVE_DOUBLE, {kScalarChunk, 3});
  s.contact_start = ext(fr, "contact_start", H5T_NATIVE_INT64, {kScalarChunk});
  s.contact_count = ext(fr, "contact_count", H5T_NATIVE_INT64, {kScalarChunk});
  for (int k = 0; k < kNumDiag; ++k) s.diag[k] = ext(fr, kDiagNames[k], H5T_NATIVE_DOUBLE, {kScalarChunk});
  s.ci = ext(c, "i", H5T_NATIVE_INT32, {kContactChunk});
  s.cj = ext(c, "j", H5T_NATIVE_INT32, {kContactChunk});
  s.cfn = ext(c, "force_normal", H5T_NATIVE_DOUBLE, {kContactChunk, 3});
  s.cft = ext(c, "force_tangential", H5T_NATIVE_DOUBLE, {kContactChunk, 3});
  s.cpoint = ext(c, "point", H5T_NATIVE_DOUBLE, {kContactChunk, 3});
  s.cbranch = ext(c, "branch", H5T_NATIVE_DOUBLE, {kContactChunk, 3});
  s.cspring = ext(c, "spring", H5T_NATIVE_DOUBLE, {kContactChunk, 3});
  s.coverlap = ext(c, "overlap", H5T_NATIVE_DOUBLE, {kContactChunk});
  return s;
}

void expect_shape(const Dataset& d, std::vector<hsize_t> tail) {
  auto dims = d.dims();
  bool ok = dims.size() == tail.size() + 1;
  for (size_t k = 0; ok && k < tail.size(); ++k) ok = dims[k + 1] == tail[k];
  if (!ok) {
    std::string want = "(F";
    for (auto t : tail) want += ", " + std::to_string(t);
    throw InputError(d.where() + ": inconsistent shape, expected " + want + ")");
  }
}

FrameSets open_frames(const Group& root, size_t n) {
  Group fr = root.group("frames");
  Group c = fr.group("contacts");
  FrameSets s;
  const hsize_t N = n;
  s.time = fr.dataset("time");           expect_shape(s.time, {});
  s.step = fr.dataset("step");           expect_shape(s.step, {});
  s.position = fr.dataset("position");   expect_shape(s.position, {N, 3});
  s.velocity = fr.dataset("velocity");   expect_shape(s.velocity, {N, 3});
  s.omega = fr.dataset("omega");         expect_shape(s.omega, {N, 3});
  s.force = fr.dataset("force");         expect_shape(s.force, {N, 3});
  s.torque = fr.dataset("torque");       expect_shape(s.torque, {N, 3});
  s.has_force = fr.dataset("has_force"); expect_shape(s.has_force, {});
  s.rng_state = fr.dataset("rng_state"); expect_shape(s.rng_state, {4});
  s.momentum = fr.dataset("momentum");   expect_shape(s.momentum, {3});
  s.contact_start = fr.dataset("contact_start"); expect_shape(s.contact_start, {});
  s.contact_count = fr.dataset("contact_count"); expect_shape(s.contact_count, {});
  for (int k = 0; k < kNumDiag; ++k) {
    s.diag[k] = fr.dataset(kDiagNames[k]);
    expect_shape(s.diag[k], {});
  }
  s.ci = c.dataset("i");                       expect_shape(s.ci, {});
  s.cj = c.dataset("j");                       expect_shape(s.cj, {});
  s.cfn = c.dataset("force_normal");           expect_shape(s.cfn, {3});
  s.cft = c.dataset("force_tangential");       expect_shape(s.cft, {3});
  s.cpoint = c.dataset("point");               expect_shape(s.cpoint, {3});
  s.cbranch = c.dataset("branch");             expect_shape(s.cbranch, {3});
  s.cspring = c.dataset("spring");             expect_shape(s.cspring, {3});
  s.coverlap = c.dataset("overlap");           expect_shape(s.coverlap, {});
  return s;
}

size_t count_frames(FrameSets& s) {
  hsize_t n = std::numeric_limits<hsize_t>::max();
  for (Dataset* d : s.per_frame()) n = std::min(n, d->rows());
  return static_cast<size_t>(n);
}

hsize_t count_contacts(FrameSets& s) {
  hsize_t n = std::numeric_limits<hsize_t>::max();
  for (Dataset* d : s.contacts()) n = std::min(n, d->rows());
  return n;
}

/// The frames a reader may use: count_frames(), less a last frame that a killed writer left
/// torn (its contacts past the contact arrays, or its time not after the frame before: on
/// disk as a fill value).  Only the frame being written can be torn; the ones before were
/// flushed whole.
size_t complete_frames(FrameSets& s) {
  size_t n = count_frames(s);
  if (n == 0) return n;
  int64_t cs = 0, cc = 0;
  s.contact_start.read_rows(n - 1, 1, &cs);
  s.contact_count.read_rows(n - 1, 1, &cc);
  bool torn = cs < 0 || cc < 0 || static_cast<hsize_t>(cs + cc) > count_contacts(s);
  double t[2] = {0, 0};
  if (n >= 2) {
    s.time.read_rows(n - 2, 2, t);
    torn = torn || !std::isfinite(t[1]) || !(t[1] > t[0]);
  } else {
    s.time.read_rows(0, 1, t);
    torn = torn || !std::isfinite(t[0]);
  }
  return torn ? n - 1 : n;
}

// ---------------------------------------------------------------- series datasets

struct SeriesSets {
  Dataset tracked, time, position, velocity, omega, fn, ft, force_spring, n_contacts, bulk_vx;
  std::vector<Dataset*> sampled() {
    // time last: a sample counts only once its time is written.
    return {&position, &velocity, &omega, &fn, &ft, &force_spring, &n_contacts, &bulk_vx, &time};
  }
  bool valid() const { return tracked.valid(); }
};

SeriesSets create_series(Group& root, const std::vector<int32_t>& tracked, int deflate) {
  SeriesSets s;
  if (tracked.empty()) return s;
  Group g = root.create_group("series");
  const hsize_t T = tracked.size();
  s.tracked = g.write("tracked", tracked);
  auto ext = [&](const char* name, std::vector<hsize_t> chunk) {
    std::vector<hsize_t> dims = chunk;
    dims[0] = 0;
    return g.create_dataset(name, H5T_NATIVE_DOUBLE, dims, h5::Layout{chunk, true, deflate});
  };
  s.time = g.create_dataset("time", H5T_NATIVE_DOUBLE, {0}, h5::Layout{{kSeriesChunk}, true, deflate, true});
  s.position = ext("position", {kSeriesChunk, T, 3});
  s.velocity = ext("velocity", {kSeriesChunk, T, 3});
  s.omega = ext("omega", {kSeriesChunk, T, 3});
  s.fn = ext("force_normal", {kSeriesChunk, T, 3});
  s.ft = ext("force_tangential", {kSeriesChunk, T, 3});
  s.force_spring = ext("force_spring", {kSeriesChunk, T});
  s.n_contacts = ext("n_contacts", {kSeriesChunk, T});
  s.bulk_vx = ext("bulk_vx", {kSeriesChunk, T});
  return s;
}

SeriesSets open_series(const Group& root, size_t n_particles, std::vector<int32_t>& tracked) {
  SeriesSets s;
  tracked.clear();
  if (!root.has("series")) return s;
  Group g = root.group("series");
  s.tracked = g.dataset("tracked");
  tracked = s.tracked.read<int32_t>();
  if (tracked.empty()) {
    s.tracked.close();
    return s;
  }
  for (int32_t r : tracked)
    if (r < 0 || static_cast<size_t>(r) >= n_particles)
      throw InputError(s.tracked.where() + ": tracked row " + std::to_string(r) + " out of range");
  const hsize_t T = tracked.size();
  s.time = g.dataset("time");                 expect_shape(s.time, {});
  s.position = g.dataset("position");         expect_shape(s.position, {T, 3});
  s.velocity = g.dataset("velocity");         expect_shape(s.velocity, {T, 3});
  s.omega = g.dataset("omega");               expect_shape(s.omega, {T, 3});
  s.fn = g.dataset("force_normal");           expect_shape(s.fn, {T, 3});
  s.ft = g.dataset("force_tangential");       expect_shape(s.ft, {T, 3});
  s.force_spring = g.dataset("force_spring"); expect_shape(s.force_spring, {T});
  s.n_contacts = g.dataset("n_contacts");     expect_shape(s.n_contacts, {T});
  s.bulk_vx = g.dataset("bulk_vx");           expect_shape(s.bulk_vx, {T});
  return s;
}

size_t count_samples(SeriesSets& s) {
  if (!s.valid()) return 0;
  hsize_t n = std::numeric_limits<hsize_t>::max();
  for (Dataset* d : s.sampled()) n = std::min(n, d->rows());
  return static_cast<size_t>(n);
}

/// count_samples() less a torn tail: the samples of the batch being written when the writer
/// was killed, whose times are not there (NaN, or 0 in files from before the NaN fill) and so
/// do not increase.  Only the last batch can be torn.
size_t complete_samples(SeriesSets& s) {
  size_t n = count_samples(s);
  double t[2] = {0, 0};
  while (n > 0) {
    if (n >= 2) {
      s.time.read_rows(n - 2, 2, t);
      if (t[1] > t[0]) break;
    } else {
      s.time.read_rows(0, 1, t);
      if (std::isfinite(t[0])) break;
    }
    --n;
  }
  return n;
}

void check_series_sizes(const SpringSeries& s) {
  const size_t S = s.samples(), T = s.tracked.size();
  const size_t m = S * T;
  if (s.position.size() != m || s.velocity.size() != m || s.omega.size() != m || s.force_normal.size() != m ||
      s.force_tangential.size() != m || s.force_spring.size() != m || s.n_contacts.size() != m || s.bulk_vx.size() != m)
    misuse("spring series arrays do not hold samples x tracked entries");
}

// ---------------------------------------------------------------- writer

class Writer {
 public:
  Writer(File file, const StaticData& st, const Provenance& prov, int deflate) : file_(std::move(file)) {
    write_static(file_, st, prov);
    n_ = st.particles.size();
    tracked_ = tracked_rows(st.particles);
    fr_ = create_frames(file_, n_, deflate);
    se_ = create_series(file_, tracked_, deflate);
    file_.create_group("markers");
    file_.flush();
  }

  // Reopens an existing stream file and drops everything after `keep` frames.
  Writer(File file, size_t keep) : file_(std::move(file)) {
    check_schema(file_, file_.path(), kSnapshotSchema, kSnapshotSchemaVersion);
    StaticData st = read_static(file_, file_.path());
    n_ = st.particles.size();
    fr_ = open_frames(file_, n_);
    se_ = open_series(file_, n_, tracked_);
    if (tracked_ != tracked_rows(st.particles))
      throw InputError(file_.path() + ": /series/tracked does not list the particles on springs");
    const size_t have = complete_frames(fr_);
    if (keep > have)
      throw InputError(file_.path() + ": cannot keep " + std::to_string(keep) + " frames, the file has " +
                       std::to_string(have) + " complete frames");
    hsize_t c_end = 0;
    double t_last = -std::numeric_limits<double>::infinity();
    if (keep > 0) {
      int64_t cs = 0, cc = 0;
      fr_.contact_start.read_rows(keep - 1, 1, &cs);
      fr_.contact_count.read_rows(keep - 1, 1, &cc);
      if (cs < 0 || cc < 0 || static_cast<hsize_t>(cs + cc) > count_contacts(fr_))
        throw InputError(file_.path() + ": contact_start/contact_count of frame " + std::to_string(keep - 1) +
                         " point past the contact arrays");
      c_end = static_cast<hsize_t>(cs + cc);
      fr_.time.read_rows(keep - 1, 1, &t_last);
    }
    for (Dataset* d : fr_.per_frame()) d->set_rows(keep);
    for (Dataset* d : fr_.contacts()) d->set_rows(c_end);
    if (se_.valid()) {
      const size_t ns = complete_samples(se_);
      std::vector<double> t(ns);
      if (ns) se_.time.read_rows(0, ns, t.data());
      // Samples are in time order; keep those up to the last kept frame (and none after a
      // time that does not increase: the debris of a torn write).
      size_t keep_s = 0;
      while (keep_s < ns && t[keep_s] <= t_last && (keep_s == 0 || t[keep_s] > t[keep_s - 1])) ++keep_s;
      for (Dataset* d : se_.sampled()) d->set_rows(keep_s);
      samples_ = keep_s;
    }
    frames_ = keep;
    contact_end_ = c_end;
    if (!file_.has("markers")) file_.create_group("markers");
    file_.flush();
  }

  void write_frame(const Frame& f) {
    live();
    if (f.position.size() != n_ || f.velocity.size() != n_ || f.omega.size() != n_)
      misuse("frame arrays do not have one entry per particle (" + std::to_string(n_) + ")");
    const uint8_t has_force = f.force.empty() && f.torque.empty() ? 0 : 1;
    if (has_force && (f.force.size() != n_ || f.torque.size() != n_))
      misuse("frame force/torque must be empty or have one entry per particle");
    const ContactList& c = f.contacts;
    const size_t nc = c.size();
    if (c.j.size() != nc || c.force_normal.size() != nc || c.force_tangential.size() != nc || c.point.size() != nc ||
        c.branch.size() != nc || c.spring.size() != nc || c.overlap.size() != nc)
      misuse("contact list arrays differ in length");
    // Contacts first, the other per-frame arrays next, flushed; then time, flushed: a frame is
    // counted only when its time is there.  A process killed in between leaves its rows in the
    // page cache as written, but HDF5 writes its metadata in no set order, so until the first
    // flush the on-disk extents may be any mix of the old and the new.  Time's extent is not
    // touched before that flush, so it cannot run ahead of the data (the reader also drops a
    // last frame that is torn anyway: complete_frames()).
    const hsize_t c0 = contact_end_, c1 = c0 + nc;
    for (Dataset* d : fr_.contacts()) d->set_rows(c1);
    fr_.ci.write_rows(c0, nc, c.i.data());
    fr_.cj.write_rows(c0, nc, c.j.data());
    fr_.cfn.write_rows(c0, nc, c.force_normal.data());
    fr_.cft.write_rows(c0, nc, c.force_tangential.data());
    fr_.cpoint.write_rows(c0, nc, c.point.data());
    fr_.cbranch.write_rows(c0, nc, c.branch.data());
    fr_.cspring.write_rows(c0, nc, c.spring.data());
    fr_.coverlap.write_rows(c0, nc, c.overlap.data());

    const hsize_t k = frames_;
    for (Dataset* d : fr_.per_frame())
      if (d != &fr_.time) d->set_rows(k + 1);
    const int64_t cs = static_cast<int64_t>(c0), cc = static_cast<int64_t>(nc);
    fr_.contact_start.write_rows(k, 1, &cs);
    fr_.contact_count.write_rows(k, 1, &cc);
    fr_.step.write_rows(k, 1, &f.step);
    fr_.position.write_rows(k, 1, f.position.data());
    fr_.velocity.write_rows(k, 1, f.velocity.data());
    fr_.omega.write_rows(k, 1, f.omega.data());
    fr_.has_force.write_rows(k, 1, &has_force);
    if (has_force) {
      fr_.force.write_rows(k, 1, f.force.data());
      fr_.torque.write_rows(k, 1, f.torque.data());
    } else {
      // Not recorded (e.g. a hand-made or converted frame): zeros on disk, has_force = 0, and the
      // reader returns empty force/torque, which tells the engine to recompute them.
      if (zeros_.size() != n_) zeros_.assign(n_, Vec3{});
      fr_.force.write_rows(k, 1, zeros_.data());
      fr_.torque.write_rows(k, 1, zeros_.data());
    }
    fr_.rng_state.write_rows(k, 1, f.rng_state.data());
    fr_.momentum.write_rows(k, 1, &f.diag.momentum);
    for (int q = 0; q < kNumDiag; ++q) {
      const double v = diag_val(f.diag, q);
      fr_.diag[q].write_rows(k, 1, &v);
    }
    file_.flush();
    fr_.time.set_rows(k + 1);
    fr_.time.write_rows(k, 1, &f.time);
    file_.flush();
    frames_ = k + 1;
    contact_end_ = c1;
  }

  void write_series(const SpringSeries& s) {
    live();
    if (s.tracked != tracked_) misuse("spring series: tracked particles differ from the stream's");
    check_series_sizes(s);
    const hsize_t S = s.samples();
    if (S == 0) return;
    const hsize_t s0 = samples_;
    // As in write_frame: time's rows only after the rest is flushed.
    for (Dataset* d : se_.sampled())
      if (d != &se_.time) d->set_rows(s0 + S);
    se_.position.write_rows(s0, S, s.position.data());
    se_.velocity.write_rows(s0, S, s.velocity.data());
    se_.omega.write_rows(s0, S, s.omega.data());
    se_.fn.write_rows(s0, S, s.force_normal.data());
    se_.ft.write_rows(s0, S, s.force_tangential.data());
    se_.force_spring.write_rows(s0, S, s.force_spring.data());
    se_.n_contacts.write_rows(s0, S, s.n_contacts.data());
    se_.bulk_vx.write_rows(s0, S, s.bulk_vx.data());
    file_.flush();
    se_.time.set_rows(s0 + S);
    se_.time.write_rows(s0, S, s.time.data());
    file_.flush();
    samples_ = s0 + S;
  }

  void set_marker(const std::string& name, double value) {
    live();
    file_.group("markers").set_attr(name, value);
    file_.flush();
  }

  size_t n_frames() const { return frames_; }
  const std::vector<int32_t>& tracked() const { return tracked_; }

  void set_provenance(const Provenance& prov) {
    live();
    if (H5Ldelete(file_.id(), "provenance", H5P_DEFAULT) < 0) throw IoError(file_.path() + ": cannot replace /provenance");
    write_provenance(file_, prov);
    file_.flush();
  }

  void close() {
    if (closed_) return;
    file_.flush();
    closed_ = true;
    fr_ = FrameSets();
    se_ = SeriesSets();
    file_.close();
  }

  // For in-memory files: the bytes of the complete file.
  std::vector<char> image() { return file_.image(); }

 private:
  void live() const {
    if (closed_) misuse("snapshot writer used after close()");
  }
  File file_;
  size_t n_ = 0;
  std::vector<int32_t> tracked_;
  FrameSets fr_;
  SeriesSets se_;
  size_t frames_ = 0, samples_ = 0;
  hsize_t contact_end_ = 0;
  bool closed_ = false;
  std::vector<Vec3> zeros_;
};

// ---------------------------------------------------------------- reader

class Reader {
 public:
  Reader(File file, const std::string& label) : file_(std::move(file)), label_(label) {
    check_schema(file_, label_, kSnapshotSchema, kSnapshotSchemaVersion);
    prov_ = read_provenance(file_);
    st_ = read_static(file_, label_);
    fr_ = open_frames(file_, st_.particles.size());
    se_ = open_series(file_, st_.particles.size(), tracked_);
    n_ = complete_frames(fr_);
    if (n_ > 0) {
      int64_t cs = 0, cc = 0;
      fr_.contact_start.read_rows(n_ - 1, 1, &cs);
      fr_.contact_count.read_rows(n_ - 1, 1, &cc);
      if (cs < 0 || cc < 0 || static_cast<hsize_t>(cs + cc) > count_contacts(fr_))
        throw InputError(label_ + ": inconsistent sizes: contacts of frame " + std::to_string(n_ - 1) +
                         " lie past the end of /frames/contacts");
    }
    samples_ = complete_samples(se_);
    if (file_.has("markers")) {
      Group m = file_.group("markers");
      for (const auto& name : m.attr_names()) markers_[name] = m.attr_double(name);
    }
  }

  const StaticData& st() const { return st_; }
  const Provenance& prov() const { return prov_; }
  size_t n_frames() const { return n_; }
  const std::map<std::string, double>& markers() const { return markers_; }

  std::vector<double> times() const {
    std::vector<double> t(n_);
    if (n_) fr_.time.read_rows(0, n_, t.data());
    return t;
  }
  std::vector<int64_t> steps() const {
    std::vector<int64_t> t(n_);
    if (n_) fr_.step.read_rows(0, n_, t.data());
    return t;
  }

  // Reads frame k into f, reusing f's storage.
  void read_frame(size_t k, Frame& f, bool with_contacts) const {
    if (k >= n_)
      throw InputError(label_ + ": frame " + std::to_string(k) + " requested, the file has " + std::to_string(n_));
    const size_t n = st_.particles.size();
    fr_.time.read_rows(k, 1, &f.time);
    fr_.step.read_rows(k, 1, &f.step);
    f.position.resize(n);
    f.velocity.resize(n);
    f.omega.resize(n);
    fr_.position.read_rows(k, 1, f.position.data());
    fr_.velocity.read_rows(k, 1, f.velocity.data());
    fr_.omega.read_rows(k, 1, f.omega.data());
    uint8_t has_force = 0;
    fr_.has_force.read_rows(k, 1, &has_force);
    if (has_force) {
      f.force.resize(n);
      f.torque.resize(n);
      fr_.force.read_rows(k, 1, f.force.data());
      fr_.torque.read_rows(k, 1, f.torque.data());
    } else {
      f.force.clear();
      f.torque.clear();
    }
    fr_.rng_state.read_rows(k, 1, f.rng_state.data());
    fr_.momentum.read_rows(k, 1, &f.diag.momentum);
    for (int q = 0; q < kNumDiag; ++q) fr_.diag[q].read_rows(k, 1, &diag_ref(f.diag, q));
    ContactList& c = f.contacts;
    if (!with_contacts) {
      c.clear();
      return;
    }
    int64_t cs = 0, cc = 0;
    fr_.contact_start.read_rows(k, 1, &cs);
    fr_.contact_count.read_rows(k, 1, &cc);
    if (cs < 0 || cc < 0 || static_cast<hsize_t>(cs + cc) > fr_.ci.rows())
      throw InputError(label_ + ": inconsistent sizes: contacts of frame " + std::to_string(k) +
                       " lie past the end of /frames/contacts");
    const size_t m = static_cast<size_t>(cc);
    const hsize_t a = static_cast<hsize_t>(cs);
    c.i.resize(m); c.j.resize(m); c.force_normal.resize(m); c.force_tangential.resize(m);
    c.point.resize(m); c.branch.resize(m); c.spring.resize(m); c.overlap.resize(m);
    fr_.ci.read_rows(a, m, c.i.data());
    fr_.cj.read_rows(a, m, c.j.data());
    fr_.cfn.read_rows(a, m, c.force_normal.data());
    fr_.cft.read_rows(a, m, c.force_tangential.data());
    fr_.cpoint.read_rows(a, m, c.point.data());
    fr_.cbranch.read_rows(a, m, c.branch.data());
    fr_.cspring.read_rows(a, m, c.spring.data());
    fr_.coverlap.read_rows(a, m, c.overlap.data());
  }

  SpringSeries read_series() const {
    SpringSeries s;
    s.tracked = tracked_;
    const size_t S = samples_, m = S * tracked_.size();
    if (m == 0) return s;
    s.time.resize(S);
    s.position.resize(m); s.velocity.resize(m); s.omega.resize(m);
    s.force_normal.resize(m); s.force_tangential.resize(m);
    s.force_spring.resize(m); s.n_contacts.resize(m); s.bulk_vx.resize(m);
    se_.time.read_rows(0, S, s.time.data());
    se_.position.read_rows(0, S, s.position.data());
    se_.velocity.read_rows(0, S, s.velocity.data());
    se_.omega.read_rows(0, S, s.omega.data());
    se_.fn.read_rows(0, S, s.force_normal.data());
    se_.ft.read_rows(0, S, s.force_tangential.data());
    se_.force_spring.read_rows(0, S, s.force_spring.data());
    se_.n_contacts.read_rows(0, S, s.n_contacts.data());
    se_.bulk_vx.read_rows(0, S, s.bulk_vx.data());
    return s;
  }

 private:
  File file_;
  std::string label_;
  Provenance prov_;
  StaticData st_;
  FrameSets fr_;
  SeriesSets se_;
  std::vector<int32_t> tracked_;
  size_t n_ = 0, samples_ = 0;
  std::map<std::string, double> markers_;
};

}  // namespace

// ---------------------------------------------------------------- SnapshotFile

struct SnapshotFile::Impl {
  Reader r;
};

SnapshotFile::SnapshotFile(std::unique_ptr<Impl> p) : impl_(std::move(p)) {}
SnapshotFile::SnapshotFile(SnapshotFile&&) noexcept = default;
SnapshotFile& SnapshotFile::operator=(SnapshotFile&&) noexcept = default;
SnapshotFile::~SnapshotFile() = default;

SnapshotFile SnapshotFile::open(const std::string& path) {
  return SnapshotFile(std::unique_ptr<Impl>(new Impl{Reader(File::open(path), path)}));
}

SnapshotFile SnapshotFile::open_logged(const std::string& path, const std::string& log_path) {
  h5::silence_errors();
  h5::Handle fapl(H5Pcreate(H5P_FILE_ACCESS), path);
  if (H5Pset_fapl_log(fapl.id(), log_path.c_str(), H5FD_LOG_LOC_READ | H5FD_LOG_NUM_READ, 0) < 0)
    throw IoError(log_path + ": cannot set up the HDF5 log driver");
  return SnapshotFile(std::unique_ptr<Impl>(new Impl{Reader(File::open_with_fapl(path, fapl.id()), path)}));
}

const StaticData& SnapshotFile::static_data() const { return impl_->r.st(); }
const Provenance& SnapshotFile::provenance() const { return impl_->r.prov(); }
size_t SnapshotFile::n_frames() const { return impl_->r.n_frames(); }
std::vector<double> SnapshotFile::times() const { return impl_->r.times(); }
std::vector<int64_t> SnapshotFile::steps() const { return impl_->r.steps(); }
Frame SnapshotFile::read_frame(size_t k, bool with_contacts) const {
  Frame f;
  impl_->r.read_frame(k, f, with_contacts);
  return f;
}
void SnapshotFile::read_frame_into(size_t k, Frame& f, bool with_contacts) const {
  impl_->r.read_frame(k, f, with_contacts);
}
SpringSeries SnapshotFile::read_series() const { return impl_->r.read_series(); }
double SnapshotFile::marker(const std::string& name) const {
  auto it = impl_->r.markers().find(name);
  return it == impl_->r.markers().end() ? std::numeric_limits<double>::quiet_NaN() : it->second;
}
std::map<std::string, double> SnapshotFile::markers() const { return impl_->r.markers(); }

// ---------------------------------------------------------------- SnapshotWriter

struct SnapshotWriter::Impl {
  Writer w;
};

SnapshotWriter::SnapshotWriter(std::unique_ptr<Impl> p) : impl_(std::move(p)) {}
SnapshotWriter::SnapshotWriter(SnapshotWriter&&) noexcept = default;
SnapshotWriter& SnapshotWriter::operator=(SnapshotWriter&&) noexcept = default;
SnapshotWriter::~SnapshotWriter() {
  if (impl_) {
    try {
      impl_->w.close();
    } catch (...) {
      // A destructor must not throw; the frames written so far were flushed already.
    }
  }
}

SnapshotWriter SnapshotWriter::create(const std::string& path, const StaticData& st, const Provenance& prov,
                                      int deflate_level) {
  if (deflate_level < 0 || deflate_level > 9) throw UsageError("deflate level must be 0..9");
  return SnapshotWriter(std::unique_ptr<Impl>(new Impl{Writer(File::create(path), st, prov, deflate_level)}));
}

SnapshotWriter SnapshotWriter::append(const std::string& path, size_t keep_frames) {
  return SnapshotWriter(std::unique_ptr<Impl>(new Impl{Writer(File::open(path, true), keep_frames)}));
}

void SnapshotWriter::write_frame(const Frame& f) { impl_->w.write_frame(f); }
void SnapshotWriter::write_series(const SpringSeries& s) { impl_->w.write_series(s); }
void SnapshotWriter::set_marker(const std::string& name, double value) { impl_->w.set_marker(name, value); }
void SnapshotWriter::set_provenance(const Provenance& prov) { impl_->w.set_provenance(prov); }
void SnapshotWriter::close() {
  if (!impl_) return;
  impl_->w.close();
}
size_t SnapshotWriter::n_frames() const { return impl_->w.n_frames(); }

// ---------------------------------------------------------------- pipe framing

namespace {

constexpr char kMagic[8] = {'G', 'S', 'A', 'F', 'F', 'S', 'T', 'R'};
constexpr uint32_t kFramingVersion = 1;
constexpr uint32_t kKindImage = 1, kKindEnd = 2;
constexpr size_t kHeaderSize = 24;
// A record larger than this is taken as a corrupt header rather than attempted.
constexpr uint64_t kMaxPayload = uint64_t(1) << 40;

void put_le(unsigned char* p, uint64_t v, int bytes) {
  for (int k = 0; k < bytes; ++k) p[k] = static_cast<unsigned char>(v >> (8 * k));
}
uint64_t get_le(const unsigned char* p, int bytes) {
  uint64_t v = 0;
  for (int k = 0; k < bytes; ++k) v |= uint64_t(p[k]) << (8 * k);
  return v;
}

void write_record(FILE* out, uint32_t kind, const std::vector<char>& payload) {
  unsigned char h[kHeaderSize];
  std::memcpy(h, kMagic, 8);
  put_le(h + 8, kFramingVersion, 4);
  put_le(h + 12, kind, 4);
  put_le(h + 16, payload.size(), 8);
  if (std::fwrite(h, 1, kHeaderSize, out) != kHeaderSize ||
      (!payload.empty() && std::fwrite(payload.data(), 1, payload.size(), out) != payload.size()) ||
      std::fflush(out) != 0)
    throw IoError("stdout: write failed (reader gone?)");
}

class PipeSink : public FrameSink {
 public:
  PipeSink(const StaticData& st, const Provenance& prov) : st_(st), prov_(prov) {
    pending_.tracked = tracked_rows(st.particles);
  }
  ~PipeSink() override = default;  // no end record: the reader learns the writer died

  void write_frame(const Frame& f) override { emit(&f); }

  void write_series(const SpringSeries& s) override {
    if (s.tracked != pending_.tracked) misuse("spring series: tracked particles differ from the stream's");
    check_series_sizes(s);
    auto cat = [](auto& a, const auto& b) { a.insert(a.end(), b.begin(), b.end()); };
    cat(pending_.time, s.time);
    cat(pending_.position, s.position);
    cat(pending_.velocity, s.velocity);
    cat(pending_.omega, s.omega);
    cat(pending_.force_normal, s.force_normal);
    cat(pending_.force_tangential, s.force_tangential);
    cat(pending_.force_spring, s.force_spring);
    cat(pending_.n_contacts, s.n_contacts);
    cat(pending_.bulk_vx, s.bulk_vx);
  }

  void set_marker(const std::string& name, double value) override {
    markers_[name] = value;
    markers_dirty_ = true;
  }
  void set_provenance(const Provenance& prov) override { prov_ = prov; }

  void finish() override {
    if (finished_) return;
    // A stream always carries its static data, so a stream without frames still gets a record.
    if (records_ == 0 || pending_.samples() > 0 || markers_dirty_) emit(nullptr);
    write_record(stdout, kKindEnd, {});
    finished_ = true;
  }

 private:
  void emit(const Frame* f) {
    if (finished_) misuse("frame sink used after finish()");
    std::vector<char> img;
    {
      Writer w(File::create_in_memory("stdout"), st_, prov_, 0);
      if (f) w.write_frame(*f);
      if (pending_.samples() > 0) w.write_series(pending_);
      for (const auto& m : markers_) w.set_marker(m.first, m.second);
      img = w.image();
    }
    write_record(stdout, kKindImage, img);
    pending_.clear_samples();
    markers_dirty_ = false;
    ++records_;
  }

  StaticData st_;
  Provenance prov_;
  SpringSeries pending_;
  std::map<std::string, double> markers_;
  bool markers_dirty_ = false, finished_ = false;
  size_t records_ = 0;
};

class FileSink : public FrameSink {
 public:
  FileSink(const std::string& path, const StaticData& st, const Provenance& prov)
      : out_(path), w_(SnapshotWriter::create(out_.path(), st, prov)) {}
  void write_frame(const Frame& f) override { w_.write_frame(f); }
  void write_series(const SpringSeries& s) override { w_.write_series(s); }
  void set_marker(const std::string& name, double value) override { w_.set_marker(name, value); }
  void set_provenance(const Provenance& prov) override { w_.set_provenance(prov); }
  void finish() override {
    w_.close();
    out_.commit();
  }

 private:
  OutputFile out_;
  SnapshotWriter w_;
};

// One input of a FrameSource: delivers frames of a file or of a pipe, in order.
class Input {
 public:
  virtual ~Input() = default;
  virtual const StaticData& st() const = 0;
  virtual const Provenance& prov() const = 0;
  /// Next frame with time > t_min into f; false at the end.  New series samples and markers
  /// are handed to `on_meta` before the frames they came with.
  virtual bool next(Frame& f, bool with_contacts, double t_min) = 0;
  virtual InputRef ref() = 0;
  /// Hands the series and markers available before any frame is read to on_meta.
  virtual void prime() = 0;
  std::function<void(const Reader&)> on_meta;
};

class FileInput : public Input {
 public:
  explicit FileInput(const std::string& path) : path_(path), r_(File::open(path), path), times_(r_.times()) {}
  const StaticData& st() const override { return r_.st(); }
  const Provenance& prov() const override { return r_.prov(); }
  void prime() override {
    if (on_meta) on_meta(r_);
  }
  bool next(Frame& f, bool with_contacts, double t_min) override {
    while (k_ < times_.size() && !(times_[k_] > t_min)) ++k_;
    if (k_ >= times_.size()) return false;
    r_.read_frame(k_++, f, with_contacts);
    return true;
  }
  InputRef ref() override { return {path_, sha256_file(path_)}; }

 private:
  std::string path_;
  Reader r_;
  std::vector<double> times_;
  size_t k_ = 0;
};

const char* const kPipeEndedMsg = "stdin: stream ended without end record (writer killed?)";

class PipeInput : public Input {
 public:
  PipeInput() {
    if (!read_record()) throw InputError(kPipeEndedMsg);
    if (!cur_) throw InputError("stdin: stream holds no data");
    st_ = cur_->st();
    prov_ = cur_->prov();
  }
  const StaticData& st() const override { return st_; }
  const Provenance& prov() const override { return prov_; }
  bool next(Frame& f, bool with_contacts, double t_min) override {
    for (;;) {
      if (cur_) {
        if (!meta_done_) {
          meta_done_ = true;
          if (on_meta) on_meta(*cur_);
        }
        while (k_ < cur_->n_frames()) {
          cur_->read_frame(k_++, f, with_contacts);
          if (f.time > t_min) return true;
        }
      }
      if (ended_) return false;
      if (!read_record()) throw InputError(kPipeEndedMsg);
    }
  }
  InputRef ref() override { return {"-", hash_.hex()}; }
  void prime() override {
    if (cur_ && !meta_done_ && on_meta) {
      meta_done_ = true;
      on_meta(*cur_);
    }
  }

 private:
  // Reads one record; false on EOF before an end record.  Sets cur_ or ended_.
  bool read_record() {
    unsigned char h[kHeaderSize];
    if (!read_exact(h, kHeaderSize)) return false;
    if (std::memcmp(h, kMagic, 8) != 0) throw InputError("stdin: not a gsaff snapshot stream (bad record magic)");
    const uint32_t version = static_cast<uint32_t>(get_le(h + 8, 4));
    const uint32_t kind = static_cast<uint32_t>(get_le(h + 12, 4));
    const uint64_t len = get_le(h + 16, 8);
    if (version != kFramingVersion)
      throw InputError("stdin: stream framing version " + std::to_string(version) + " is not supported (expected 1)");
    if (kind == kKindEnd) {
      ended_ = true;
      cur_.reset();
      return true;
    }
    if (kind != kKindImage) throw InputError("stdin: unknown stream record kind " + std::to_string(kind));
    if (len > kMaxPayload) throw InputError("stdin: corrupt stream record (length " + std::to_string(len) + ")");
    buf_.resize(static_cast<size_t>(len));
    if (!read_exact(buf_.data(), buf_.size())) return false;
    const std::string label = "stdin (record " + std::to_string(++records_) + ")";
    cur_.reset(new Reader(File::open_image(buf_.data(), buf_.size(), label), label));
    if (records_ > 1) {
      const ParticleTable& a = st_.particles;
      const ParticleTable& b = cur_->st().particles;
      if (a.id != b.id || a.radius != b.radius)
        throw InputError(label + ": particles differ from the first record of the stream");
    }
    k_ = 0;
    meta_done_ = false;
    return true;
  }
  bool read_exact(void* p, size_t n) {
    const size_t got = n ? std::fread(p, 1, n, stdin) : 0;
    hash_.update(p, got);
    if (got != n && std::ferror(stdin)) throw InputError("stdin: read error");
    return got == n;
  }

  StaticData st_;
  Provenance prov_;
  std::unique_ptr<Reader> cur_;
  std::vector<char> buf_;
  size_t k_ = 0, records_ = 0;
  bool ended_ = false, meta_done_ = false;
  Sha256 hash_;
};

class MultiSource : public FrameSource {
 public:
  explicit MultiSource(const std::vector<std::string>& paths) {
    if (paths.empty()) throw UsageError("no input stream given");
    for (const auto& p : paths) {
      if (p == "-") {
        if (have_pipe_) throw UsageError("stdin ('-') can be given only once");
        have_pipe_ = true;
        inputs_.emplace_back(new PipeInput());
      } else {
        inputs_.emplace_back(new FileInput(p));
      }
      names_.push_back(p);
      inputs_.back()->on_meta = [this](const Reader& r) { take_meta(r); };
      if (inputs_.size() == 1) series_.tracked = tracked_rows(inputs_.front()->st().particles);
      if (inputs_.size() > 1) check_same(*inputs_.front(), *inputs_.back(), names_.front(), p);
      inputs_.back()->prime();
    }
  }

  const StaticData& static_data() const override { return inputs_.front()->st(); }
  const Provenance& provenance() const override { return inputs_.front()->prov(); }
  bool next(Frame& f, bool with_contacts) override {
    while (cur_ < inputs_.size()) {
      if (inputs_[cur_]->next(f, with_contacts, last_time_)) {
        last_time_ = f.time;
        return true;
      }
      ++cur_;
    }
    return false;
  }
  const SpringSeries& series() const override { return series_; }
  double marker(const std::string& name) const override {
    auto it = markers_.find(name);
    return it == markers_.end() ? std::numeric_limits<double>::quiet_NaN() : it->second;
  }
  std::map<std::string, double> markers() const override { return markers_; }
  std::vector<InputRef> inputs() const override {
    std::vector<InputRef> v;
    for (auto& in : inputs_) v.push_back(in->ref());
    return v;
  }

 private:
  static void check_same(const Input& a, const Input& b, const std::string& na, const std::string& nb) {
    const ParticleTable& p = a.st().particles;
    const ParticleTable& q = b.st().particles;
    if (p.size() != q.size())
      throw InputError(nb + ": has " + std::to_string(q.size()) + " particles, " + na + " has " +
                       std::to_string(p.size()) + " (not the same run)");
    if (p.id != q.id || p.radius != q.radius)
      throw InputError(nb + ": particle ids or radii differ from " + na + " (not the same run)");
  }

  void take_meta(const Reader& r) {
    for (const auto& m : r.markers()) markers_[m.first] = m.second;
    SpringSeries s = r.read_series();
    if (s.tracked != series_.tracked)
      throw InputError("inputs track different particles on springs (not the same run)");
    const size_t T = series_.tracked.size();
    for (size_t q = 0; q < s.samples(); ++q) {
      if (!series_.time.empty() && !(s.time[q] > series_.time.back())) continue;  // overlap of a resumed run
      series_.time.push_back(s.time[q]);
      auto cat = [&](auto& dst, const auto& src) { dst.insert(dst.end(), src.begin() + q * T, src.begin() + (q + 1) * T); };
      cat(series_.position, s.position);
      cat(series_.velocity, s.velocity);
      cat(series_.omega, s.omega);
      cat(series_.force_normal, s.force_normal);
      cat(series_.force_tangential, s.force_tangential);
      cat(series_.force_spring, s.force_spring);
      cat(series_.n_contacts, s.n_contacts);
      cat(series_.bulk_vx, s.bulk_vx);
    }
  }

  std::vector<std::unique_ptr<Input>> inputs_;
  std::vector<std::string> names_;
  size_t cur_ = 0;
  double last_time_ = -std::numeric_limits<double>::infinity();
  bool have_pipe_ = false;
  SpringSeries series_;
  std::map<std::string, double> markers_;
};

}  // namespace

std::unique_ptr<FrameSource> FrameSource::open(const std::vector<std::string>& paths) {
  return std::unique_ptr<FrameSource>(new MultiSource(paths));
}

std::unique_ptr<FrameSink> FrameSink::create(const std::string& path, const StaticData& st, const Provenance& prov) {
  if (path == "-") return std::unique_ptr<FrameSink>(new PipeSink(st, prov));
  return std::unique_ptr<FrameSink>(new FileSink(path, st, prov));
}

}  // namespace gs
