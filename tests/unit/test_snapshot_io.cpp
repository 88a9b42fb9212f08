// Snapshot stream files and pipes: exact round trips, append/truncate for resume, partial
// reads, and the refusal of broken inputs.
#include "errors.hpp"
#include "h5.hpp"
#include "snapshot_io.hpp"
#include "scratch.hpp"
#include "stream_testdata.hpp"

#include <gtest/gtest.h>

#include <unistd.h>
#include <fcntl.h>

#include <cstdio>
#include <filesystem>
#include <cstring>
#include <fstream>
#include <sstream>

using namespace gs;
using testdata::make_frame;
using testdata::make_series;
using testdata::make_static;

namespace {

std::string tmpdir() { return testdata::scratch_dir(); }
std::string tmp(const std::string& name) { return testdata::scratch(name); }

// Bitwise equality, so that NaN == NaN and -0 != +0 as the file must preserve them.
template <class T> bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}
bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

void expect_same_frame(const Frame& a, const Frame& b, bool with_contacts = true) {
  EXPECT_TRUE(same_bits(a.time, b.time));
  EXPECT_EQ(a.step, b.step);
  EXPECT_TRUE(same_bits(a.position, b.position));
  EXPECT_TRUE(same_bits(a.velocity, b.velocity));
  EXPECT_TRUE(same_bits(a.omega, b.omega));
  EXPECT_TRUE(same_bits(a.force, b.force));
  EXPECT_TRUE(same_bits(a.torque, b.torque));
  EXPECT_EQ(a.rng_state, b.rng_state);
  const Diagnostics &p = a.diag, &q = b.diag;
  EXPECT_TRUE(same_bits(p.kinetic, q.kinetic));
  EXPECT_TRUE(same_bits(p.rotational, q.rotational));
  EXPECT_TRUE(same_bits(p.elastic, q.elastic));
  EXPECT_TRUE(same_bits(p.gravity_potential, q.gravity_potential));
  EXPECT_TRUE(same_bits(p.spring_potential, q.spring_potential));
  EXPECT_TRUE(same_bits(p.dissipated, q.dissipated));
  EXPECT_TRUE(same_bits(p.work_external, q.work_external));
  EXPECT_TRUE(same_bits(p.dissipation_power, q.dissipation_power));
  EXPECT_TRUE(same_bits(p.flow_height, q.flow_height));
  EXPECT_TRUE(p.momentum == q.momentum);
  if (!with_contacts) return;
  const ContactList &c = a.contacts, &d = b.contacts;
  EXPECT_EQ(c.i, d.i);
  EXPECT_EQ(c.j, d.j);
  EXPECT_TRUE(same_bits(c.force_normal, d.force_normal));
  EXPECT_TRUE(same_bits(c.force_tangential, d.force_tangential));
  EXPECT_TRUE(same_bits(c.point, d.point));
  EXPECT_TRUE(same_bits(c.branch, d.branch));
  EXPECT_TRUE(same_bits(c.spring, d.spring));
  EXPECT_TRUE(same_bits(c.overlap, d.overlap));
}

void expect_same_series(const SpringSeries& a, const SpringSeries& b) {
  EXPECT_EQ(a.tracked, b.tracked);
  EXPECT_TRUE(same_bits(a.time, b.time));
  EXPECT_TRUE(same_bits(a.position, b.position));
  EXPECT_TRUE(same_bits(a.velocity, b.velocity));
  EXPECT_TRUE(same_bits(a.omega, b.omega));
  EXPECT_TRUE(same_bits(a.force_normal, b.force_normal));
  EXPECT_TRUE(same_bits(a.force_tangential, b.force_tangential));
  EXPECT_TRUE(same_bits(a.force_spring, b.force_spring));
  EXPECT_TRUE(same_bits(a.n_contacts, b.n_contacts));
  EXPECT_TRUE(same_bits(a.bulk_vx, b.bulk_vx));
}

void expect_same_static(const StaticData& a, const StaticData& b) {
  EXPECT_EQ(a.particles.id, b.particles.id);
  EXPECT_TRUE(same_bits(a.particles.radius, b.particles.radius));
  EXPECT_TRUE(same_bits(a.particles.mass, b.particles.mass));
  EXPECT_EQ(a.particles.species, b.particles.species);
  EXPECT_EQ(a.particles.fixed, b.particles.fixed);
  EXPECT_TRUE(same_bits(a.particles.spring_k, b.particles.spring_k));
  EXPECT_TRUE(same_bits(a.particles.spring_anchor, b.particles.spring_anchor));
  ASSERT_EQ(a.materials.size(), b.materials.size());
  for (int s = 0; s < a.materials.size(); ++s) {
    EXPECT_EQ(a.materials.species[s].name, b.materials.species[s].name);
    EXPECT_TRUE(same_bits(a.materials.species[s].density, b.materials.species[s].density));
  }
  ASSERT_EQ(a.materials.pair.size(), b.materials.pair.size());
  for (size_t q = 0; q < a.materials.pair.size(); ++q) {
    EXPECT_TRUE(same_bits(a.materials.pair[q].tc, b.materials.pair[q].tc));
    EXPECT_TRUE(same_bits(a.materials.pair[q].rc, b.materials.pair[q].rc));
    EXPECT_TRUE(same_bits(a.materials.pair[q].mu, b.materials.pair[q].mu));
    EXPECT_TRUE(same_bits(a.materials.pair[q].kt_over_kn, b.materials.pair[q].kt_over_kn));
    EXPECT_TRUE(same_bits(a.materials.pair[q].gt_over_gn, b.materials.pair[q].gt_over_gn));
  }
  EXPECT_TRUE(a.setup.box.lo == b.setup.box.lo);
  EXPECT_TRUE(a.setup.box.hi == b.setup.box.hi);
  for (int k = 0; k < 3; ++k) EXPECT_EQ(a.setup.box.periodic[k], b.setup.box.periodic[k]);
  EXPECT_TRUE(a.setup.gravity == b.setup.gravity);
  EXPECT_TRUE(same_bits(a.setup.dt, b.setup.dt));
  EXPECT_EQ(a.config, b.config);
}

Provenance test_prov() {
  Provenance p;
  p.tool = "test_snapshot_io";
  p.version = "0.0.0+test";
  p.options = "a = 1\nb = \"x y\"\n";
  p.created = "2026-01-02T03:04:05Z";
  p.inputs = {{"in/one.h5", std::string(64, 'a')}, {"-", std::string(64, 'b')}};
  return p;
}

// Unusual static values: negative anchor, a species with an odd pair table, a long config.
StaticData unusual_static() {
  StaticData st = make_static(20, 2);
  st.particles.id[0] = std::numeric_limits<int64_t>::min();
  st.particles.id[1] = std::numeric_limits<int64_t>::max();
  st.particles.spring_anchor[19] = -1e-300;
  st.particles.spring_k[18] = std::numeric_limits<double>::infinity();
  PairParams pp;
  pp.tc = 1e-300;
  pp.mu = 0;
  st.materials.set(0, 1, pp);
  st.config = std::string(100000, 'c');  // larger than HDF5's 64 KiB compact attribute limit
  return st;
}

}  // namespace

TEST(SnapshotIo, RoundTripIsBitwiseExact) {
  const std::string path = tmp("rt.h5");
  StaticData st = unusual_static();
  std::vector<Frame> frames;
  const size_t contacts[4] = {5, 0, 37, 1};
  for (size_t k = 0; k < 4; ++k) frames.push_back(make_frame(st, k, contacts[k], -1.0, 0.25, k % 2 == 1));
  frames[2].force.clear();  // a frame without recorded forces must come back without them
  frames[2].torque.clear();
  SpringSeries s1 = make_series(st, 3, -1.0, 0.1), s2 = make_series(st, 2, -0.7, 0.1);
  {
    SnapshotWriter w = SnapshotWriter::create(path, st, test_prov());
    for (const auto& f : frames) w.write_frame(f);
    w.write_series(s1);
    w.write_series(s2);
    w.set_marker("steady_time", 1e-300);
    w.set_marker("other", -5);
    w.set_marker("other", -6);  // overwriting keeps the last value
    EXPECT_EQ(w.n_frames(), 4u);
    w.close();
  }
  SnapshotFile f = SnapshotFile::open(path);
  expect_same_static(st, f.static_data());
  const Provenance& p = f.provenance();
  Provenance q = test_prov();
  EXPECT_EQ(p.tool, q.tool);
  EXPECT_EQ(p.version, q.version);
  EXPECT_EQ(p.options, q.options);
  EXPECT_EQ(p.created, q.created);
  ASSERT_EQ(p.inputs.size(), 2u);
  EXPECT_EQ(p.inputs[1].path, "-");
  EXPECT_EQ(p.inputs[0].sha256, q.inputs[0].sha256);
  ASSERT_EQ(f.n_frames(), 4u);
  for (size_t k = 0; k < 4; ++k) expect_same_frame(frames[k], f.read_frame(k));
  Frame nc = f.read_frame(2, false);
  EXPECT_EQ(nc.contacts.size(), 0u);
  expect_same_frame(frames[2], nc, false);
  std::vector<double> t = f.times();
  ASSERT_EQ(t.size(), 4u);
  for (size_t k = 0; k < 4; ++k) EXPECT_TRUE(same_bits(t[k], frames[k].time));
  EXPECT_EQ(f.steps()[1], frames[1].step);
  SpringSeries all = s1;
  for (size_t q2 = 0; q2 < s2.samples(); ++q2) all.time.push_back(s2.time[q2]);
  auto cat = [](auto& a, const auto& b) { a.insert(a.end(), b.begin(), b.end()); };
  cat(all.position, s2.position); cat(all.velocity, s2.velocity); cat(all.omega, s2.omega);
  cat(all.force_normal, s2.force_normal); cat(all.force_tangential, s2.force_tangential);
  cat(all.force_spring, s2.force_spring); cat(all.n_contacts, s2.n_contacts); cat(all.bulk_vx, s2.bulk_vx);
  expect_same_series(all, f.read_series());
  EXPECT_TRUE(same_bits(f.marker("steady_time"), 1e-300));
  EXPECT_EQ(f.marker("other"), -6);
  EXPECT_TRUE(std::isnan(f.marker("absent")));
}

TEST(SnapshotIo, AppendTruncatesThenContinues) {
  const std::string path = tmp("append.h5");
  StaticData st = make_static(30, 1);
  std::vector<Frame> a, b;
  for (size_t k = 0; k < 5; ++k) a.push_back(make_frame(st, k, 3 + k));
  {
    SnapshotWriter w = SnapshotWriter::create(path, st, test_prov());
    for (const auto& f : a) w.write_frame(f);
    w.write_series(make_series(st, 10, 0.0, 0.2));  // times 0.2 .. 2.0; frames at 0 .. 2.0
  }
  // Resume after frame 2 (t = 1.0): frames 3, 4 and samples with t > 1.0 must go.
  {
    SnapshotWriter w = SnapshotWriter::append(path, 3);
    EXPECT_EQ(w.n_frames(), 3u);
    for (size_t k = 3; k < 6; ++k) {
      b.push_back(make_frame(st, k, 11 * k, 0.0, 0.5, true));  // different content from a[3], a[4]
      w.write_frame(b.back());
    }
    w.write_series(make_series(st, 2, 1.0, 0.3));
  }
  {  // HDF5 refuses to open a file for writing that this process still has open for reading
    SnapshotFile f = SnapshotFile::open(path);
    ASSERT_EQ(f.n_frames(), 6u);
    for (size_t k = 0; k < 3; ++k) expect_same_frame(a[k], f.read_frame(k));
    for (size_t k = 3; k < 6; ++k) expect_same_frame(b[k - 3], f.read_frame(k));
    SpringSeries s = f.read_series();
    ASSERT_EQ(s.samples(), 5u + 2u);  // 0.2 .. 1.0 kept, then 1.3, 1.6
    EXPECT_DOUBLE_EQ(s.time[4], 1.0);
    EXPECT_DOUBLE_EQ(s.time[5], 1.3);
    {
      // Contacts of the appended frames start right after the kept ones: no stale rows between.
      h5::File raw = h5::File::open(path);
      auto start = raw.read<int64_t>("frames/contact_start");
      auto count = raw.read<int64_t>("frames/contact_count");
      ASSERT_EQ(start.size(), 6u);
      for (size_t k = 1; k < 6; ++k) EXPECT_EQ(start[k], start[k - 1] + count[k - 1]);
      EXPECT_EQ(raw.dataset("frames/contacts/i").rows(), static_cast<hsize_t>(start[5] + count[5]));
    }
  }

  EXPECT_THROW(SnapshotWriter::append(path, 7), InputError);
  { SnapshotWriter w = SnapshotWriter::append(path, 0); }
  EXPECT_EQ(SnapshotFile::open(path).n_frames(), 0u);
  EXPECT_EQ(SnapshotFile::open(path).read_series().samples(), 0u);
}

// A writer killed while writing frame k leaves some frame datasets one row longer; the frame
// must not be counted, and append() must cut the debris away.
TEST(SnapshotIo, HalfWrittenFrameIsNotCounted) {
  const std::string path = tmp("half.h5");
  StaticData st = make_static(12, 0);
  {
    SnapshotWriter w = SnapshotWriter::create(path, st, test_prov());
    w.write_frame(make_frame(st, 0, 4));
    w.write_frame(make_frame(st, 1, 4));
  }
  {
    h5::File raw = h5::File::open(path, true);
    raw.dataset("frames/contacts/i").set_rows(20);
    raw.dataset("frames/position").set_rows(3);
    raw.dataset("frames/velocity").set_rows(3);
  }
  EXPECT_EQ(SnapshotFile::open(path).n_frames(), 2u);
  Frame f2 = make_frame(st, 2, 6);
  {
    SnapshotWriter w = SnapshotWriter::append(path, 2);
    w.write_frame(f2);
  }
  SnapshotFile f = SnapshotFile::open(path);
  ASSERT_EQ(f.n_frames(), 3u);
  expect_same_frame(f2, f.read_frame(2));
  EXPECT_EQ(h5::File::open(path).dataset("frames/contacts/i").rows(), 14u);
}

// A writer killed with -9 inside write_frame leaves whatever metadata HDF5 had written by then:
// seen in a tool test, every per-frame dataset (time included) one row longer while the
// contact arrays kept their old length.  Such a last frame is torn and is not counted, nor one
// whose time was never written (it reads as NaN); append() cuts it away and continues.  A
// single torn frame leaves no frame; a torn series batch (its times never written) is not read
// and is dropped on append.
TEST(SnapshotIo, ATornLastFrameIsNotCounted) {
  StaticData st = make_static(12, 0);
  const char* per_frame[] = {"time", "step", "position", "velocity", "omega", "force", "torque", "has_force",
                             "rng_state", "momentum", "contact_start", "contact_count", "kinetic", "rotational",
                             "elastic", "dissipated", "work_external", "gravity_potential", "spring_potential",
                             "dissipation_power", "flow_height"};
  for (int kind = 0; kind < 3; ++kind) {
    SCOPED_TRACE(kind == 0 ? "contacts past the end" : kind == 1 ? "time not written" : "the only frame torn");
    const std::string path = tmp("torn" + std::to_string(kind) + ".h5");
    const size_t whole = kind == 2 ? 0 : 2;
    {
      SnapshotWriter w = SnapshotWriter::create(path, st, test_prov());
      for (size_t k = 0; k < whole; ++k) w.write_frame(make_frame(st, k, 4));
    }
    {
      h5::File raw = h5::File::open(path, true);
      for (const char* name : per_frame) raw.dataset(std::string("frames/") + name).set_rows(whole + 1);
      const int64_t cs = 4 * static_cast<int64_t>(whole), cc = kind == 0 ? 6 : 0;
      raw.dataset("frames/contact_start").write_rows(whole, 1, &cs);
      raw.dataset("frames/contact_count").write_rows(whole, 1, &cc);
      if (kind == 0) {
        const double t = 1.0;  // a time after frame 1's: only the contacts show the tear
        raw.dataset("frames/time").write_rows(whole, 1, &t);
      }
    }
    ASSERT_EQ(SnapshotFile::open(path).n_frames(), whole);
    const Frame next = make_frame(st, whole, 6);
    {
      SnapshotWriter w = SnapshotWriter::append(path, whole);
      w.write_frame(next);
    }
    SnapshotFile f = SnapshotFile::open(path);
    ASSERT_EQ(f.n_frames(), whole + 1);
    expect_same_frame(next, f.read_frame(whole));
    EXPECT_EQ(h5::File::open(path).dataset("frames/contacts/i").rows(), 4 * whole + 6);
  }
}

TEST(SnapshotIo, ATornSeriesBatchIsNotRead) {
  const std::string path = tmp("torn_series.h5");
  StaticData st = make_static(12, 2);
  const SpringSeries s = make_series(st, 5, 0.0, 0.1);  // times 0.1 .. 0.5
  {
    SnapshotWriter w = SnapshotWriter::create(path, st, test_prov());
    w.write_series(s);
    w.write_frame(make_frame(st, 2, 4));  // t = 1
  }
  {
    h5::File raw = h5::File::open(path, true);
    for (const char* name : {"time", "position", "velocity", "omega", "force_normal", "force_tangential",
                             "force_spring", "n_contacts", "bulk_vx"})
      raw.dataset(std::string("series/") + name).set_rows(8);  // three samples without their times
  }
  EXPECT_EQ(SnapshotFile::open(path).read_series().samples(), 5u);
  { SnapshotWriter w = SnapshotWriter::append(path, 1); }
  EXPECT_EQ(SnapshotFile::open(path).read_series().samples(), 5u);
  EXPECT_EQ(h5::File::open(path).dataset("series/time").rows(), 5u);
}

// Reading frame k of a 100-frame file must touch about one frame's bytes, not the file:
// the HDF5 log driver records every read.
namespace {
long long logged_read_bytes(const std::string& log) {
  std::ifstream in(log);
  std::string line;
  long long total = 0;
  while (std::getline(in, line)) {
    // Lines look like "   0-  95 (  96 bytes) (Unknown) Read"
    const auto p = line.find('(');
    if (line.find("Read") == std::string::npos || p == std::string::npos) continue;
    total += std::atoll(line.c_str() + p + 1);
  }
  return total;
}
}  // namespace

TEST(SnapshotIo, ReadsOneFrameWithoutTouchingOthers) {
  const std::string path = tmp("hundred.h5");
  // A dense packing has about 3 contacts per particle; N = 800 keeps the file at ~40 MB.
  const size_t kN = 800, kContacts = 2400;
  StaticData st = make_static(kN, 0);
  {
    SnapshotWriter w = SnapshotWriter::create(path, st, test_prov());
    for (size_t k = 0; k < 100; ++k) w.write_frame(make_frame(st, k, kContacts));
  }
  // position, velocity, omega, force, torque (N x 3 doubles) + contacts (2 int32, 5 Vec3, 1 double).
  const long long particle_bytes = static_cast<long long>(kN) * 5 * 3 * 8;
  const long long frame_bytes = particle_bytes + static_cast<long long>(kContacts) * (2 * 4 + 5 * 3 * 8 + 8);
  const std::string log0 = tmp("open.log"), log1 = tmp("read.log");
  std::remove(log0.c_str());
  std::remove(log1.c_str());
  { SnapshotFile f = SnapshotFile::open_logged(path, log0); }
  Frame got;
  {
    SnapshotFile f = SnapshotFile::open_logged(path, log1);
    got = f.read_frame(57);
  }
  expect_same_frame(make_frame(st, 57, kContacts), got);
  const long long frame_read = logged_read_bytes(log1) - logged_read_bytes(log0);
  std::ifstream sz(path, std::ios::ate | std::ios::binary);
  const long long file_bytes = static_cast<long long>(sz.tellg());
  RecordProperty("frame_bytes", std::to_string(frame_bytes));
  RecordProperty("read_bytes", std::to_string(frame_read));
  EXPECT_GT(file_bytes, 90 * frame_bytes);  // the file really holds the other frames
  // At least the frame's own data must be read (proves the log counts real reads) ...
  EXPECT_GE(frame_read, frame_bytes);
  // ... and less than two frames' worth: whole chunks are read (the contact chunks of
  // neighbouring frames, the 256-row chunks of the per-frame scalars) but no other frame.
  EXPECT_LT(frame_read, 2 * frame_bytes);
  std::remove(path.c_str());
}

TEST(SnapshotIo, RefusesBrokenInputs) {
  auto message = [](const std::string& path) -> std::string {
    try {
      SnapshotFile::open(path);
    } catch (const InputError& e) {
      return e.what();
    }
    return "no error";
  };
  EXPECT_NE(message(tmp("does-not-exist.h5")).find("does-not-exist.h5: cannot open"), std::string::npos);

  const std::string text = tmp("text.h5");
  std::ofstream(text) << "this is not HDF5\n";
  EXPECT_EQ(message(text), text + ": not a readable HDF5 file");

  const std::string good = tmp("good.h5");
  StaticData st = make_static(40, 1);
  {
    SnapshotWriter w = SnapshotWriter::create(good, st, test_prov());
    for (size_t k = 0; k < 10; ++k) w.write_frame(make_frame(st, k, 10));
  }
  std::ifstream in(good, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string cut = tmp("cut.h5");
  std::ofstream(cut, std::ios::binary).write(bytes.data(), bytes.size() / 2);
  EXPECT_EQ(message(cut), cut + ": not a readable HDF5 file");

  const std::string other = tmp("other.h5");
  {
    h5::File f = h5::File::create(other);
    f.set_attr("schema", "gsaff-table");
    f.set_attr("schema_version", 1);
  }
  EXPECT_EQ(message(other), other + ": schema is 'gsaff-table', expected 'gsaff-snapshot-stream'");

  const std::string newer = tmp("newer.h5");
  std::ofstream(newer, std::ios::binary).write(bytes.data(), bytes.size());
  { h5::File::open(newer, true).set_attr("schema_version", 2); }
  EXPECT_NE(message(newer).find("schema version 2 is newer"), std::string::npos);

  const std::string missing = tmp("missing.h5");
  std::ofstream(missing, std::ios::binary).write(bytes.data(), bytes.size());
  { H5Ldelete(h5::File::open(missing, true).id(), "frames/omega", H5P_DEFAULT); }
  EXPECT_EQ(message(missing), missing + ":/frames/omega: missing dataset");

  const std::string bad = tmp("inconsistent.h5");
  std::ofstream(bad, std::ios::binary).write(bytes.data(), bytes.size());
  {
    h5::File f = h5::File::open(bad, true);
    H5Ldelete(f.id(), "particles/mass", H5P_DEFAULT);
    f.group("particles").write("mass", std::vector<double>(39, 1.0));
  }
  EXPECT_NE(message(bad).find("/particles/mass: has 39 elements, expected 40"), std::string::npos);
}

TEST(SnapshotIo, SourceOverFilesSkipsOverlapAndChecksRun) {
  StaticData st = make_static(16, 1);
  const std::string p1 = tmp("part1.h5"), p2 = tmp("part2.h5"), p3 = tmp("alien.h5");
  {
    SnapshotWriter w = SnapshotWriter::create(p1, st, test_prov());
    for (size_t k = 0; k < 4; ++k) w.write_frame(make_frame(st, k, 2));  // t = 0 .. 1.5
    w.write_series(make_series(st, 3, 0.0, 0.5));                       // 0.5 .. 1.5
    w.set_marker("steady_time", 0.75);
  }
  {
    SnapshotWriter w = SnapshotWriter::create(p2, st, test_prov());
    for (size_t k = 2; k < 7; ++k) w.write_frame(make_frame(st, k, 3));  // t = 1.0 .. 3.0 (overlap)
    w.write_series(make_series(st, 4, 1.0, 0.5));                       // 1.5 .. 3.0 (1.5 overlaps)
  }
  auto src = FrameSource::open({p1, p2});
  Frame f;
  std::vector<double> times;
  std::vector<size_t> ncontacts;
  while (src->next(f)) {
    times.push_back(f.time);
    ncontacts.push_back(f.contacts.size());
  }
  EXPECT_EQ(times, (std::vector<double>{0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0}));
  EXPECT_EQ(ncontacts, (std::vector<size_t>{2, 2, 2, 2, 3, 3, 3}));  // overlap taken from the first file
  EXPECT_EQ(src->series().time, (std::vector<double>{0.5, 1.0, 1.5, 2.0, 2.5, 3.0}));
  EXPECT_EQ(src->marker("steady_time"), 0.75);
  auto in = src->inputs();
  ASSERT_EQ(in.size(), 2u);
  EXPECT_EQ(in[1].path, p2);
  EXPECT_EQ(in[1].sha256, sha256_file(p2));

  StaticData other = make_static(17, 1);
  { SnapshotWriter w = SnapshotWriter::create(p3, other, test_prov()); }
  EXPECT_THROW(FrameSource::open({p1, p3}), InputError);
  EXPECT_THROW(FrameSource::open({p1, tmp("nope.h5")}), InputError);
}

// The pipe form, in-process: stdout and stdin are pointed at a temporary file.
namespace {
struct Redirect {
  int fd, saved;
  Redirect(int target, const std::string& path, int flags) : fd(target) {
    std::fflush(target == 1 ? stdout : stdin);
    saved = dup(target);
    int f = ::open(path.c_str(), flags, 0644);
    dup2(f, target);
    ::close(f);
    if (target == 0) clearerr(stdin);
  }
  ~Redirect() {
    if (fd == 1) std::fflush(stdout);
    dup2(saved, fd);
    ::close(saved);
    if (fd == 0) clearerr(stdin);
  }
};
}  // namespace

TEST(SnapshotIo, PipeStreamCarriesTheSameData) {
  StaticData st = make_static(25, 2);
  std::vector<Frame> frames;
  for (size_t k = 0; k < 3; ++k) frames.push_back(make_frame(st, k, 4 * k, 0.0, 0.5, k == 1));
  const std::string pipe = tmp("stream.bin");
  {
    Redirect r(1, pipe, O_WRONLY | O_CREAT | O_TRUNC);
    auto sink = FrameSink::create("-", st, test_prov());
    sink->write_series(make_series(st, 2, -0.2, 0.1));
    sink->set_marker("steady_time", 0.5);
    for (const auto& f : frames) sink->write_frame(f);
    sink->write_series(make_series(st, 3, 1.0, 0.5));
    sink->finish();
  }
  std::vector<Frame> got;
  SpringSeries series;
  std::vector<InputRef> refs;
  double marker = 0;
  {
    Redirect r(0, pipe, O_RDONLY);
    auto src = FrameSource::open({"-"});
    expect_same_static(st, src->static_data());
    EXPECT_EQ(src->provenance().options, test_prov().options);
    Frame f;
    while (src->next(f)) got.push_back(f);
    series = src->series();
    marker = src->marker("steady_time");
    refs = src->inputs();
  }
  ASSERT_EQ(got.size(), 3u);
  for (size_t k = 0; k < 3; ++k) expect_same_frame(frames[k], got[k]);
  EXPECT_EQ(series.samples(), 5u);
  EXPECT_EQ(marker, 0.5);
  ASSERT_EQ(refs.size(), 1u);
  EXPECT_EQ(refs[0].path, "-");
  EXPECT_EQ(refs[0].sha256, sha256_file(pipe));  // stdin is hashed by the bytes read

  // A writer that dies before finish(): frames received are delivered, then an error.
  const std::string killed = tmp("killed.bin");
  {
    Redirect r(1, killed, O_WRONLY | O_CREAT | O_TRUNC);
    auto sink = FrameSink::create("-", st, test_prov());
    sink->write_frame(frames[0]);
    sink->write_frame(frames[1]);
  }
  {
    Redirect r(0, killed, O_RDONLY);
    auto src = FrameSource::open({"-"});
    Frame f;
    EXPECT_TRUE(src->next(f));
    EXPECT_TRUE(src->next(f));
    try {
      src->next(f);
      ADD_FAILURE() << "no error at the end of an unfinished stream";
    } catch (const InputError& e) {
      EXPECT_STREQ(e.what(), "stdin: stream ended without end record (writer killed?)");
    }
  }
  // Garbage on stdin is refused at open.
  const std::string junk = tmp("junk.bin");
  std::ofstream(junk) << "definitely not a snapshot stream, just some text\n";
  {
    Redirect r(0, junk, O_RDONLY);
    EXPECT_THROW(FrameSource::open({"-"}), InputError);
  }
}

TEST(SnapshotIo, FileSinkIsAtomic) {
  StaticData st = make_static(8, 0);
  const std::string path = tmp("sink.h5");
  std::remove(path.c_str());
  {
    auto sink = FrameSink::create(path, st, test_prov());
    sink->write_frame(make_frame(st, 0, 1));
    EXPECT_FALSE(std::ifstream(path).good());
    EXPECT_TRUE(std::ifstream(path + ".partial").good());
  }  // destroyed without finish(): nothing left
  EXPECT_FALSE(std::ifstream(path).good());
  EXPECT_FALSE(std::ifstream(path + ".partial").good());
  {
    auto sink = FrameSink::create(path, st, test_prov());
    sink->write_frame(make_frame(st, 0, 1));
    sink->finish();
  }
  EXPECT_EQ(SnapshotFile::open(path).n_frames(), 1u);
  EXPECT_FALSE(std::ifstream(path + ".partial").good());
}
