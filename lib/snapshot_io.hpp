#pragma once
/// @file snapshot_io.hpp
/// Reading and writing snapshot streams (schema "gsaff-snapshot-stream", docs/schema.md).
///
/// On disk a stream is one HDF5 file: static groups written once and chunked, extendible
/// frame datasets appended to (the file is flushed after each frame, so a killed writer loses
/// at most the frame it was writing).  Through a pipe ("-") a stream is a framed sequence of
/// self-contained HDF5 file images (docs/schema.md, "Pipe framing"); readers accept both.
#include "provenance.hpp"
#include "snapshot.hpp"

#include <map>
#include <memory>
#include <string>
#include <vector>

namespace gs {

constexpr const char* kSnapshotSchema = "gsaff-snapshot-stream";
constexpr int kSnapshotSchemaVersion = 1;

/// Random access to a snapshot stream file on disk.
class SnapshotFile {
 public:
  /// Opens for reading; throws InputError if missing, not HDF5, truncated or of another schema.
  static SnapshotFile open(const std::string& path);
  /// As open(), but every read of the file is logged to `log_path` by HDF5's log driver
  /// (one "addr-addr (n bytes) ... Read" line each); for tests that prove what is read.
  static SnapshotFile open_logged(const std::string& path, const std::string& log_path);
  SnapshotFile(SnapshotFile&&) noexcept;
  SnapshotFile& operator=(SnapshotFile&&) noexcept;
  ~SnapshotFile();

  const StaticData& static_data() const;
  const Provenance& provenance() const;
  size_t n_frames() const;
  std::vector<double> times() const;    ///< time of every frame (reads one small dataset)
  std::vector<int64_t> steps() const;
  /// Reads frame k only (hyperslab reads; other frames are not touched).
  Frame read_frame(size_t k, bool with_contacts = true) const;
  /// As read_frame, into `f`, reusing its storage (no allocation once f has the capacity).
  void read_frame_into(size_t k, Frame& f, bool with_contacts = true) const;
  /// The whole fine time series of the particles on springs (empty if none).
  SpringSeries read_series() const;
  /// A marker written by SnapshotWriter::set_marker (group /markers), or NaN if absent.
  double marker(const std::string& name) const;
  /// Every marker of the file (group /markers).
  std::map<std::string, double> markers() const;

 private:
  struct Impl;
  explicit SnapshotFile(std::unique_ptr<Impl>);
  std::unique_ptr<Impl> impl_;
};

/// Appends to a stream file.  Use through OutputFile (atomic_output.hpp) so that an
/// unfinished file never carries its final name.
class SnapshotWriter {
 public:
  /// Creates a new file at `path` (overwriting) holding the static data and provenance.
  /// deflate_level 1-9 gzip-compresses the frame and series datasets (0: none).
  static SnapshotWriter create(const std::string& path, const StaticData& st, const Provenance& prov,
                               int deflate_level = 0);
  /// Opens an existing stream to append; frames after the first `keep_frames` and series
  /// samples after the last kept frame's time (or after a time that does not increase: a
  /// batch torn by a kill) are dropped (resume after a kill).  `keep_frames` may not exceed
  /// the complete frames (a torn last frame does not count).
  static SnapshotWriter append(const std::string& path, size_t keep_frames);
  SnapshotWriter(SnapshotWriter&&) noexcept;
  SnapshotWriter& operator=(SnapshotWriter&&) noexcept;
  ~SnapshotWriter();

  /// Appends a frame (with its contacts) and flushes the file.
  void write_frame(const Frame& f);
  /// Appends the samples held in `s` (s.tracked must match the stream's) and flushes.
  void write_series(const SpringSeries& s);
  /// Sets (or overwrites) a named scalar marker (group /markers), e.g. "steady_time".
  void set_marker(const std::string& name, double value);
  /// Replaces the /provenance group (e.g. when an input's hash is known only at the end).
  void set_provenance(const Provenance& prov);
  /// Flushes and closes; further calls throw.
  void close();
  size_t n_frames() const;

 private:
  struct Impl;
  explicit SnapshotWriter(std::unique_ptr<Impl>);
  std::unique_ptr<Impl> impl_;
};

/// Sequential frame source over one or more files of the same run, or a pipe ("-" = stdin).
/// Frames come in time order; with several files, duplicate times are skipped.
class FrameSource {
 public:
  virtual ~FrameSource() = default;
  virtual const StaticData& static_data() const = 0;
  virtual const Provenance& provenance() const = 0;
  /// Reads the next frame into f; false at the end of the stream.
  virtual bool next(Frame& f, bool with_contacts = true) = 0;
  /// Samples of the spring series seen so far (all of them once next() returned false).
  virtual const SpringSeries& series() const = 0;
  /// Markers (e.g. "steady_time") seen so far.
  virtual double marker(const std::string& name) const = 0;
  /// Hashes of the inputs, for the provenance of derived files.
  virtual std::vector<InputRef> inputs() const = 0;
  /// Every marker seen so far (name -> value).
  virtual std::map<std::string, double> markers() const { return {}; }

  static std::unique_ptr<FrameSource> open(const std::vector<std::string>& paths);
};

/// Sequential frame sink: a file (through OutputFile semantics) or a pipe ("-" = stdout).
class FrameSink {
 public:
  virtual ~FrameSink() = default;
  virtual void write_frame(const Frame& f) = 0;
  virtual void write_series(const SpringSeries& s) = 0;
  virtual void set_marker(const std::string& name, double value) = 0;
  /// Replaces the provenance, e.g. once the hash of stdin is known at the end of the input:
  /// a file gets it at finish(), a pipe from its next record on.
  virtual void set_provenance(const Provenance& prov) = 0;
  /// Completes the output: a file is renamed to its final name, a pipe gets its end record.
  virtual void finish() = 0;

  static std::unique_ptr<FrameSink> create(const std::string& path, const StaticData& st, const Provenance& prov);
};

}  // namespace gs
