#pragma once
/// @file h5.hpp
/// A thin RAII layer over the HDF5 C API.  Every handle closes itself; every failure becomes
/// a gs::InputError (reading) or gs::IoError (creating/writing) whose one-line message names
/// the file and the object ("run.h5:/frames/position: ...").  HDF5's own error printing is
/// switched off the first time any handle is made, so a tool prints exactly one line.
///
/// Arrays are row-major; "rows" are the slowest dimension (frames of a stream), so
/// read_rows/write_rows/append_rows are hyperslab operations on dimension 0 only.
#include "provenance.hpp"
#include "vec3.hpp"

#include <hdf5.h>

#include <cstdint>
#include <string>
#include <vector>

namespace gs {
namespace h5 {

/// Turns off HDF5's automatic error stack printing (idempotent, cheap).
void silence_errors();

/// The HDF5 native memory type of T.
template <class T> hid_t native();
template <> inline hid_t native<double>() { return H5T_NATIVE_DOUBLE; }
template <> inline hid_t native<float>() { return H5T_NATIVE_FLOAT; }
template <> inline hid_t native<int64_t>() { return H5T_NATIVE_INT64; }
template <> inline hid_t native<uint64_t>() { return H5T_NATIVE_UINT64; }
template <> inline hid_t native<int32_t>() { return H5T_NATIVE_INT32; }
template <> inline hid_t native<uint8_t>() { return H5T_NATIVE_UINT8; }

/// Owns one hid_t of any kind (file, group, dataset, dataspace, attribute, type, plist).
class Handle {
 public:
  Handle() = default;
  /// Takes ownership of `id`; `where` names it in error messages ("file:/path").
  Handle(hid_t id, std::string where) : id_(id), where_(std::move(where)) {}
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  Handle(Handle&& o) noexcept : id_(o.id_), where_(std::move(o.where_)) { o.id_ = -1; }
  Handle& operator=(Handle&& o) noexcept;
  ~Handle() { close(); }

  hid_t id() const { return id_; }
  bool valid() const { return id_ >= 0; }
  const std::string& where() const { return where_; }
  /// Closes now (no-op if not open).
  void close() noexcept;

 protected:
  hid_t id_ = -1;
  std::string where_;
};

/// A group or dataset: something that carries attributes.
class Object : public Handle {
 public:
  using Handle::Handle;
  Object(Object&&) noexcept = default;
  Object& operator=(Object&&) noexcept = default;

  bool has_attr(const std::string& name) const;
  std::vector<std::string> attr_names() const;
  void delete_attr(const std::string& name);

  /// Scalar and 1-D attributes; set_* replaces an existing attribute of that name.
  void set_attr(const std::string& name, double v);
  void set_attr(const std::string& name, int64_t v);
  void set_attr(const std::string& name, int v) { set_attr(name, static_cast<int64_t>(v)); }
  void set_attr(const std::string& name, const std::string& v);
  void set_attr(const std::string& name, const char* v) { set_attr(name, std::string(v)); }
  void set_attr(const std::string& name, const std::vector<double>& v);
  void set_attr(const std::string& name, const std::vector<int64_t>& v);
  void set_attr(const std::string& name, const std::vector<std::string>& v);

  /// Readers throw InputError naming the attribute if absent or of an unconvertible type.
  double attr_double(const std::string& name) const;
  int64_t attr_int(const std::string& name) const;
  std::string attr_string(const std::string& name) const;
  std::vector<double> attr_doubles(const std::string& name) const;
  std::vector<int64_t> attr_ints(const std::string& name) const;
  std::vector<std::string> attr_strings(const std::string& name) const;

 private:
  Handle open_attr(const std::string& name) const;
  void write_attr_raw(const std::string& name, hid_t type, hid_t memtype, const std::vector<hsize_t>& dims,
                      const void* data);
};

/// Creation options of a dataset.
struct Layout {
  std::vector<hsize_t> chunk;   ///< empty: contiguous (fixed size)
  bool extendible = false;      ///< dimension 0 unlimited (needs chunk)
  int deflate = 0;              ///< gzip level 0-9 (needs chunk)
  bool nan_fill = false;        ///< doubles: rows never written read as NaN, not 0
};

class Dataset : public Object {
 public:
  using Object::Object;
  Dataset(Dataset&&) noexcept = default;
  Dataset& operator=(Dataset&&) noexcept = default;

  std::vector<hsize_t> dims() const;
  /// Extent of dimension 0 (0 for a scalar).
  hsize_t rows() const;
  /// Elements per row (product of dims[1..]).
  hsize_t row_size() const;
  /// Sets the extent of dimension 0 (grow or shrink; dataset must be chunked).
  void set_rows(hsize_t n);

  /// Whole-dataset typed read; throws InputError if the element count is not `expect`
  /// (expect = -1 accepts any).
  template <class T> std::vector<T> read(long long expect = -1) const {
    std::vector<T> v(checked_size(expect));
    if (!v.empty()) read_raw(native<T>(), v.data());
    return v;
  }
  /// Reads an (n, 3) dataset as Vec3 (checks the last dimension is 3).
  std::vector<Vec3> read_vec3(long long expect_rows = -1) const;
  std::vector<std::string> read_strings() const;

  /// Rows [first, first+count) into out (count * row_size() elements).
  template <class T> void read_rows(hsize_t first, hsize_t count, T* out) const {
    rows_raw(false, native<T>(), first, count, out);
  }
  void read_rows(hsize_t first, hsize_t count, Vec3* out) const {
    rows_raw(false, H5T_NATIVE_DOUBLE, first, count, out);
  }
  template <class T> void write_rows(hsize_t first, hsize_t count, const T* in) {
    rows_raw(true, native<T>(), first, count, const_cast<T*>(in));
  }
  void write_rows(hsize_t first, hsize_t count, const Vec3* in) {
    rows_raw(true, H5T_NATIVE_DOUBLE, first, count, const_cast<Vec3*>(in));
  }
  /// Extends dimension 0 by count and writes the new rows.
  template <class T> void append_rows(hsize_t count, const T* in) {
    const hsize_t n = rows();
    if (count == 0) return;
    set_rows(n + count);
    write_rows(n, count, in);
  }

  void read_raw(hid_t memtype, void* out) const;
  void write_raw(hid_t memtype, const void* in);

 private:
  size_t checked_size(long long expect) const;
  void rows_raw(bool write, hid_t memtype, hsize_t first, hsize_t count, void* buf) const;
};

class Group : public Object {
 public:
  using Object::Object;
  Group(Group&&) noexcept = default;
  Group& operator=(Group&&) noexcept = default;

  /// True if a link of that (relative, possibly nested) path exists.
  bool has(const std::string& path) const;
  Group group(const std::string& name) const;          ///< opens; InputError if absent
  Group create_group(const std::string& name);         ///< IoError on failure
  Group require_group(const std::string& name);        ///< opens or creates
  Dataset dataset(const std::string& name) const;      ///< opens; InputError "missing dataset"
  /// Creates a dataset of `file_type` with the given dims and layout.
  Dataset create_dataset(const std::string& name, hid_t file_type, const std::vector<hsize_t>& dims,
                         const Layout& layout = {});
  /// Names of the direct children (links) in creation order where tracked, else by name.
  std::vector<std::string> children() const;

  /// Writes a whole (fixed-size) dataset: dims' product must equal v.size().
  template <class T> Dataset write(const std::string& name, const std::vector<T>& v,
                                   std::vector<hsize_t> dims = {}) {
    if (dims.empty()) dims = {static_cast<hsize_t>(v.size())};
    Dataset d = create_dataset(name, native<T>(), dims);
    if (!v.empty()) d.write_raw(native<T>(), v.data());
    return d;
  }
  Dataset write(const std::string& name, const std::vector<Vec3>& v);
  /// 1-D variable-length UTF-8 string dataset.
  Dataset write_strings(const std::string& name, const std::vector<std::string>& v);

  template <class T> std::vector<T> read(const std::string& name, long long expect = -1) const {
    return dataset(name).read<T>(expect);
  }
};

class File : public Group {
 public:
  File() = default;
  File(File&&) noexcept = default;
  File& operator=(File&&) noexcept = default;

  /// Opens an existing file; InputError "PATH: not a readable HDF5 file" if it is not one.
  static File open(const std::string& path, bool writable = false);
  /// Opens with a given file-access property list (e.g. the log driver, for tests).
  static File open_with_fapl(const std::string& path, hid_t fapl);
  /// Creates (truncating) a file on disk; IoError on failure.
  static File create(const std::string& path);
  /// Creates a file held only in memory (core driver, no backing store); see image().
  static File create_in_memory(const std::string& label);
  /// Opens an in-memory image (copied); `label` names it in errors.
  static File open_image(const void* data, size_t size, const std::string& label);

  const std::string& path() const { return path_; }
  void flush();
  /// The file's bytes (for in-memory files: the complete, self-contained image).
  std::vector<char> image();

 private:
  File(hid_t id, std::string path) : Group(id, path + ":/"), path_(std::move(path)) {}
  std::string path_;
};

/// The file type used for variable-length UTF-8 strings (owned handle).
Handle vlen_string_type();

// Parts shared by every gsaff schema (docs/schema.md).

/// Writes group "provenance" under `root`: attributes tool, version, options, created;
/// string datasets inputs_path, inputs_sha256.
void write_provenance(Group& root, const Provenance& prov);
Provenance read_provenance(const Group& root);
/// Checks the root attributes schema / schema_version; InputError "LABEL: schema is 'x',
/// expected 'y'", or a newer version than `version`.
void check_schema(const Group& root, const std::string& label, const char* schema, int version);

}  // namespace h5
}  // namespace gs
