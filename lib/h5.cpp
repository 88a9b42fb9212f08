#include "h5.hpp"

#include "errors.hpp"

#include <hdf5_hl.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <limits>
#include <mutex>

namespace gs {
namespace h5 {

namespace {

[[noreturn]] void fail_read(const std::string& where, const std::string& what) {
  throw InputError(where + ": " + what);
}
[[noreturn]] void fail_write(const std::string& where, const std::string& what) {
  throw IoError(where + ": " + what);
}

std::string join(const std::string& where, const std::string& name) {
  if (!where.empty() && where.back() == '/') return where + name;
  return where + "/" + name;
}

Handle simple_space(const std::vector<hsize_t>& dims, const std::vector<hsize_t>* maxdims, const std::string& where) {
  hid_t s = dims.empty() ? H5Screate(H5S_SCALAR)
                         : H5Screate_simple(static_cast<int>(dims.size()), dims.data(), maxdims ? maxdims->data() : nullptr);
  if (s < 0) fail_write(where, "cannot create dataspace");
  return Handle(s, where);
}

}  // namespace

void silence_errors() {
  static std::once_flag once;
  std::call_once(once, [] { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); });
}

Handle vlen_string_type() {
  hid_t t = H5Tcopy(H5T_C_S1);
  if (t < 0 || H5Tset_size(t, H5T_VARIABLE) < 0 || H5Tset_cset(t, H5T_CSET_UTF8) < 0)
    throw IoError("cannot create HDF5 string type");
  return Handle(t, "string type");
}

// ---------------------------------------------------------------- Handle

Handle& Handle::operator=(Handle&& o) noexcept {
  if (this != &o) {
    close();
    id_ = o.id_;
    where_ = std::move(o.where_);
    o.id_ = -1;
  }
  return *this;
}

void Handle::close() noexcept {
  if (id_ < 0) return;
  switch (H5Iget_type(id_)) {
    case H5I_FILE: H5Fclose(id_); break;
    case H5I_GROUP: H5Gclose(id_); break;
    case H5I_DATASET: H5Dclose(id_); break;
    case H5I_DATASPACE: H5Sclose(id_); break;
    case H5I_ATTR: H5Aclose(id_); break;
    case H5I_DATATYPE: H5Tclose(id_); break;
    case H5I_GENPROP_LST: H5Pclose(id_); break;
    default: break;
  }
  id_ = -1;
}

// ---------------------------------------------------------------- Object (attributes)

bool Object::has_attr(const std::string& name) const { return H5Aexists(id_, name.c_str()) > 0; }

std::vector<std::string> Object::attr_names() const {
  std::vector<std::string> out;
  H5O_info_t info;
  if (H5Oget_info2(id_, &info, H5O_INFO_NUM_ATTRS) < 0) fail_read(where_, "cannot list attributes");
  for (hsize_t k = 0; k < info.num_attrs; ++k) {
    const ssize_t len = H5Aget_name_by_idx(id_, ".", H5_INDEX_NAME, H5_ITER_INC, k, nullptr, 0, H5P_DEFAULT);
    if (len < 0) fail_read(where_, "cannot list attributes");
    std::string s(static_cast<size_t>(len), '\0');
    H5Aget_name_by_idx(id_, ".", H5_INDEX_NAME, H5_ITER_INC, k, &s[0], s.size() + 1, H5P_DEFAULT);
    out.push_back(s);
  }
  return out;
}

void Object::delete_attr(const std::string& name) {
  if (has_attr(name) && H5Adelete(id_, name.c_str()) < 0) fail_write(where_, "cannot delete attribute '" + name + "'");
}

Handle Object::open_attr(const std::string& name) const {
  if (H5Aexists(id_, name.c_str()) <= 0) fail_read(where_, "missing attribute '" + name + "'");
  hid_t a = H5Aopen(id_, name.c_str(), H5P_DEFAULT);
  if (a < 0) fail_read(where_, "cannot open attribute '" + name + "'");
  return Handle(a, where_ + "@" + name);
}

void Object::write_attr_raw(const std::string& name, hid_t type, hid_t memtype, const std::vector<hsize_t>& dims,
                            const void* data) {
  delete_attr(name);
  const std::string w = where_ + "@" + name;
  // An empty array is stored with a null dataspace (a zero-size simple space is not allowed
  // for attributes in HDF5 1.10).
  bool empty = !dims.empty() && dims[0] == 0;
  Handle space = empty ? Handle(H5Screate(H5S_NULL), w) : simple_space(dims, nullptr, w);
  hid_t a = H5Acreate2(id_, name.c_str(), type, space.id(), H5P_DEFAULT, H5P_DEFAULT);
  if (a < 0) fail_write(w, "cannot create attribute");
  Handle ah(a, w);
  if (!empty && H5Awrite(a, memtype, data) < 0) fail_write(w, "cannot write attribute");
}

void Object::set_attr(const std::string& name, double v) { write_attr_raw(name, H5T_NATIVE_DOUBLE, H5T_NATIVE_DOUBLE, {}, &v); }
void Object::set_attr(const std::string& name, int64_t v) { write_attr_raw(name, H5T_NATIVE_INT64, H5T_NATIVE_INT64, {}, &v); }
void Object::set_attr(const std::string& name, const std::string& v) {
  Handle t = vlen_string_type();
  const char* p = v.c_str();
  write_attr_raw(name, t.id(), t.id(), {}, &p);
}
void Object::set_attr(const std::string& name, const std::vector<double>& v) {
  write_attr_raw(name, H5T_NATIVE_DOUBLE, H5T_NATIVE_DOUBLE, {v.size()}, v.data());
}
void Object::set_attr(const std::string& name, const std::vector<int64_t>& v) {
  write_attr_raw(name, H5T_NATIVE_INT64, H5T_NATIVE_INT64, {v.size()}, v.data());
}
void Object::set_attr(const std::string& name, const std::vector<std::string>& v) {
  Handle t = vlen_string_type();
  std::vector<const char*> p;
  p.reserve(v.size());
  for (const auto& s : v) p.push_back(s.c_str());
  write_attr_raw(name, t.id(), t.id(), {v.size()}, p.data());
}

namespace {

hssize_t attr_points(const Handle& a) {
  Handle s(H5Aget_space(a.id()), a.where());
  if (!s.valid()) fail_read(a.where(), "cannot read attribute dataspace");
  if (H5Sget_simple_extent_type(s.id()) == H5S_NULL) return 0;
  return H5Sget_simple_extent_npoints(s.id());
}

template <class T>
std::vector<T> attr_numeric(const Handle& a, hid_t memtype) {
  Handle t(H5Aget_type(a.id()), a.where());
  const H5T_class_t c = H5Tget_class(t.id());
  if (c != H5T_INTEGER && c != H5T_FLOAT) fail_read(a.where(), "attribute is not numeric");
  std::vector<T> v(static_cast<size_t>(attr_points(a)));
  if (!v.empty() && H5Aread(a.id(), memtype, v.data()) < 0) fail_read(a.where(), "cannot read attribute");
  return v;
}

// Reads string attribute/dataset contents, variable- or fixed-length.
std::vector<std::string> read_string_data(hid_t obj, bool is_attr, hid_t space, size_t n, const std::string& where) {
  Handle ftype(is_attr ? H5Aget_type(obj) : H5Dget_type(obj), where);
  if (!ftype.valid() || H5Tget_class(ftype.id()) != H5T_STRING) fail_read(where, "is not a string");
  std::vector<std::string> out;
  out.reserve(n);
  if (n == 0) return out;
  if (H5Tis_variable_str(ftype.id()) > 0) {
    Handle mt = vlen_string_type();
    std::vector<char*> p(n, nullptr);
    herr_t rc = is_attr ? H5Aread(obj, mt.id(), p.data()) : H5Dread(obj, mt.id(), H5S_ALL, H5S_ALL, H5P_DEFAULT, p.data());
    if (rc < 0) fail_read(where, "cannot read strings");
    for (char* s : p) out.emplace_back(s ? s : "");
    H5Dvlen_reclaim(mt.id(), space, H5P_DEFAULT, p.data());
  } else {
    const size_t len = H5Tget_size(ftype.id());
    Handle mt(H5Tcopy(ftype.id()), where);
    std::vector<char> buf(len * n + 1, '\0');
    herr_t rc = is_attr ? H5Aread(obj, mt.id(), buf.data()) : H5Dread(obj, mt.id(), H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data());
    if (rc < 0) fail_read(where, "cannot read strings");
    for (size_t k = 0; k < n; ++k) {
      const char* s = buf.data() + k * len;
      out.emplace_back(s, strnlen(s, len));
    }
  }
  return out;
}

}  // namespace

double Object::attr_double(const std::string& name) const {
  Handle a = open_attr(name);
  auto v = attr_numeric<double>(a, H5T_NATIVE_DOUBLE);
  if (v.size() != 1) fail_read(a.where(), "expected a scalar attribute");
  return v[0];
}
int64_t Object::attr_int(const std::string& name) const {
  Handle a = open_attr(name);
  auto v = attr_numeric<int64_t>(a, H5T_NATIVE_INT64);
  if (v.size() != 1) fail_read(a.where(), "expected a scalar attribute");
  return v[0];
}
std::vector<double> Object::attr_doubles(const std::string& name) const {
  Handle a = open_attr(name);
  return attr_numeric<double>(a, H5T_NATIVE_DOUBLE);
}
std::vector<int64_t> Object::attr_ints(const std::string& name) const {
  Handle a = open_attr(name);
  return attr_numeric<int64_t>(a, H5T_NATIVE_INT64);
}
std::vector<std::string> Object::attr_strings(const std::string& name) const {
  Handle a = open_attr(name);
  const size_t n = static_cast<size_t>(attr_points(a));
  Handle s(H5Aget_space(a.id()), a.where());
  return read_string_data(a.id(), true, s.id(), n, a.where());
}
std::string Object::attr_string(const std::string& name) const {
  auto v = attr_strings(name);
  if (v.size() != 1) fail_read(where_ + "@" + name, "expected a scalar string attribute");
  return v[0];
}

// ---------------------------------------------------------------- Dataset

std::vector<hsize_t> Dataset::dims() const {
  Handle s(H5Dget_space(id_), where_);
  if (!s.valid()) fail_read(where_, "cannot read dataspace");
  const int r = H5Sget_simple_extent_ndims(s.id());
  if (r < 0) fail_read(where_, "cannot read dataspace");
  std::vector<hsize_t> d(static_cast<size_t>(r));
  if (r > 0) H5Sget_simple_extent_dims(s.id(), d.data(), nullptr);
  return d;
}

hsize_t Dataset::rows() const {
  auto d = dims();
  return d.empty() ? 0 : d[0];
}

hsize_t Dataset::row_size() const {
  auto d = dims();
  hsize_t n = 1;
  for (size_t k = 1; k < d.size(); ++k) n *= d[k];
  return n;
}

void Dataset::set_rows(hsize_t n) {
  auto d = dims();
  if (d.empty()) fail_write(where_, "cannot resize a scalar");
  d[0] = n;
  if (H5Dset_extent(id_, d.data()) < 0) fail_write(where_, "cannot change extent");
}

size_t Dataset::checked_size(long long expect) const {
  auto d = dims();
  hsize_t n = 1;
  for (auto x : d) n *= x;
  if (expect >= 0 && n != static_cast<hsize_t>(expect))
    fail_read(where_, "has " + std::to_string(n) + " elements, expected " + std::to_string(expect));
  return static_cast<size_t>(n);
}

void Dataset::read_raw(hid_t memtype, void* out) const {
  if (H5Dread(id_, memtype, H5S_ALL, H5S_ALL, H5P_DEFAULT, out) < 0) fail_read(where_, "cannot read (corrupt or truncated?)");
}

void Dataset::write_raw(hid_t memtype, const void* in) {
  if (H5Dwrite(id_, memtype, H5S_ALL, H5S_ALL, H5P_DEFAULT, in) < 0) fail_write(where_, "cannot write");
}

std::vector<Vec3> Dataset::read_vec3(long long expect_rows) const {
  auto d = dims();
  if (d.size() != 2 || d[1] != 3) fail_read(where_, "expected an (n, 3) dataset");
  if (expect_rows >= 0 && d[0] != static_cast<hsize_t>(expect_rows))
    fail_read(where_, "has " + std::to_string(d[0]) + " rows, expected " + std::to_string(expect_rows));
  std::vector<Vec3> v(d[0]);
  if (!v.empty()) read_raw(H5T_NATIVE_DOUBLE, v.data());
  return v;
}

std::vector<std::string> Dataset::read_strings() const {
  const size_t n = checked_size(-1);
  Handle s(H5Dget_space(id_), where_);
  return read_string_data(id_, false, s.id(), n, where_);
}

void Dataset::rows_raw(bool write, hid_t memtype, hsize_t first, hsize_t count, void* buf) const {
  if (count == 0) return;
  Handle fs(H5Dget_space(id_), where_);
  const int r = H5Sget_simple_extent_ndims(fs.id());
  if (r < 1) (write ? fail_write : fail_read)(where_, "not an array");
  std::vector<hsize_t> d(static_cast<size_t>(r));
  H5Sget_simple_extent_dims(fs.id(), d.data(), nullptr);
  if (first + count > d[0])
    (write ? fail_write : fail_read)(where_, "rows " + std::to_string(first) + ".." + std::to_string(first + count) +
                                                 " out of range (" + std::to_string(d[0]) + " rows)");
  std::vector<hsize_t> start(d.size(), 0), cnt = d;
  start[0] = first;
  cnt[0] = count;
  if (H5Sselect_hyperslab(fs.id(), H5S_SELECT_SET, start.data(), nullptr, cnt.data(), nullptr) < 0)
    (write ? fail_write : fail_read)(where_, "cannot select rows");
  Handle ms(H5Screate_simple(r, cnt.data(), nullptr), where_);
  herr_t rc = write ? H5Dwrite(id_, memtype, ms.id(), fs.id(), H5P_DEFAULT, buf)
                    : H5Dread(id_, memtype, ms.id(), fs.id(), H5P_DEFAULT, buf);
  if (rc < 0) {
    if (write) fail_write(where_, "cannot write rows");
    fail_read(where_, "cannot read rows (corrupt or truncated?)");
  }
}

// ---------------------------------------------------------------- Group

bool Group::has(const std::string& path) const {
  // H5Lexists fails on a nested path whose parent is absent, so walk it one link at a time.
  std::string prefix;
  size_t pos = 0;
  while (pos <= path.size()) {
    size_t q = path.find('/', pos);
    if (q == std::string::npos) q = path.size();
    prefix += (prefix.empty() ? "" : "/") + path.substr(pos, q - pos);
    if (H5Lexists(id_, prefix.c_str(), H5P_DEFAULT) <= 0) return false;
    pos = q + 1;
  }
  return true;
}

Group Group::group(const std::string& name) const {
  const std::string w = join(where_, name);
  if (!has(name)) fail_read(w, "missing group");
  hid_t g = H5Gopen2(id_, name.c_str(), H5P_DEFAULT);
  if (g < 0) fail_read(w, "cannot open group");
  return Group(g, w);
}

Group Group::create_group(const std::string& name) {
  const std::string w = join(where_, name);
  Handle gcpl(H5Pcreate(H5P_GROUP_CREATE), w);
  H5Pset_obj_track_times(gcpl.id(), 0);
  hid_t g = H5Gcreate2(id_, name.c_str(), H5P_DEFAULT, gcpl.id(), H5P_DEFAULT);
  if (g < 0) fail_write(w, "cannot create group");
  return Group(g, w);
}

Group Group::require_group(const std::string& name) { return has(name) ? group(name) : create_group(name); }

Dataset Group::dataset(const std::string& name) const {
  const std::string w = join(where_, name);
  if (!has(name)) fail_read(w, "missing dataset");
  hid_t d = H5Dopen2(id_, name.c_str(), H5P_DEFAULT);
  if (d < 0) fail_read(w, "cannot open dataset");
  return Dataset(d, w);
}

Dataset Group::create_dataset(const std::string& name, hid_t file_type, const std::vector<hsize_t>& dims,
                              const Layout& layout) {
  const std::string w = join(where_, name);
  std::vector<hsize_t> maxdims = dims;
  if (layout.extendible) {
    if (dims.empty() || layout.chunk.size() != dims.size()) fail_write(w, "extendible dataset needs a chunk shape");
    maxdims[0] = H5S_UNLIMITED;
  }
  Handle space = simple_space(dims, &maxdims, w);
  Handle dcpl(H5Pcreate(H5P_DATASET_CREATE), w);
  // No modification times in object headers: the same content gives the same bytes.
  H5Pset_obj_track_times(dcpl.id(), 0);
  if (!layout.chunk.empty()) {
    if (layout.chunk.size() != dims.size()) fail_write(w, "chunk rank differs from dataset rank");
    std::vector<hsize_t> c = layout.chunk;
    for (auto& x : c) x = x == 0 ? 1 : x;  // HDF5 requires chunk dims >= 1
    if (H5Pset_chunk(dcpl.id(), static_cast<int>(c.size()), c.data()) < 0) fail_write(w, "bad chunk shape");
    if (layout.deflate > 0 && H5Pset_deflate(dcpl.id(), static_cast<unsigned>(layout.deflate)) < 0)
      fail_write(w, "cannot set compression");
  }
  if (layout.nan_fill) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    if (H5Pset_fill_value(dcpl.id(), H5T_NATIVE_DOUBLE, &nan) < 0) fail_write(w, "cannot set the fill value");
  }
  hid_t lcpl = H5Pcreate(H5P_LINK_CREATE);
  H5Pset_create_intermediate_group(lcpl, 1);
  Handle lc(lcpl, w);
  hid_t d = H5Dcreate2(id_, name.c_str(), file_type, space.id(), lcpl, dcpl.id(), H5P_DEFAULT);
  if (d < 0) fail_write(w, "cannot create dataset");
  return Dataset(d, w);
}

Dataset Group::write(const std::string& name, const std::vector<Vec3>& v) {
  Dataset d = create_dataset(name, H5T_NATIVE_DOUBLE, {v.size(), 3});
  if (!v.empty()) d.write_raw(H5T_NATIVE_DOUBLE, v.data());
  return d;
}

Dataset Group::write_strings(const std::string& name, const std::vector<std::string>& v) {
  Handle t = vlen_string_type();
  Dataset d = create_dataset(name, t.id(), {v.size()});
  std::vector<const char*> p;
  for (const auto& s : v) p.push_back(s.c_str());
  if (!v.empty()) d.write_raw(t.id(), p.data());
  return d;
}

std::vector<std::string> Group::children() const {
  std::vector<std::string> out;
  H5G_info_t info;
  if (H5Gget_info(id_, &info) < 0) fail_read(where_, "cannot list group");
  for (hsize_t k = 0; k < info.nlinks; ++k) {
    const ssize_t len = H5Lget_name_by_idx(id_, ".", H5_INDEX_NAME, H5_ITER_INC, k, nullptr, 0, H5P_DEFAULT);
    if (len < 0) fail_read(where_, "cannot list group");
    std::string s(static_cast<size_t>(len), '\0');
    H5Lget_name_by_idx(id_, ".", H5_INDEX_NAME, H5_ITER_INC, k, &s[0], s.size() + 1, H5P_DEFAULT);
    out.push_back(s);
  }
  return out;
}

// ---------------------------------------------------------------- File

File File::open(const std::string& path, bool writable) {
  silence_errors();
  FILE* probe = std::fopen(path.c_str(), "rb");
  if (!probe) fail_read(path, std::string("cannot open: ") + std::strerror(errno));
  std::fclose(probe);
  if (H5Fis_hdf5(path.c_str()) <= 0) fail_read(path, "not a readable HDF5 file");
  hid_t f = H5Fopen(path.c_str(), writable ? H5F_ACC_RDWR : H5F_ACC_RDONLY, H5P_DEFAULT);
  if (f < 0) fail_read(path, "not a readable HDF5 file");
  return File(f, path);
}

File File::open_with_fapl(const std::string& path, hid_t fapl) {
  silence_errors();
  hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, fapl);
  if (f < 0) fail_read(path, "not a readable HDF5 file");
  return File(f, path);
}

File File::create(const std::string& path) {
  silence_errors();
  hid_t f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  if (f < 0) fail_write(path, "cannot create HDF5 file");
  return File(f, path);
}

File File::create_in_memory(const std::string& label) {
  silence_errors();
  Handle fapl(H5Pcreate(H5P_FILE_ACCESS), label);
  // 1 MiB growth steps: few reallocations for typical frame images.
  if (H5Pset_fapl_core(fapl.id(), 1 << 20, 0) < 0) fail_write(label, "cannot set up in-memory file");
  // The name only has to be unique among open core files of this process.
  static unsigned long counter = 0;
  const std::string name = "gsaff-memory-" + std::to_string(++counter) + ".h5";
  hid_t f = H5Fcreate(name.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.id());
  if (f < 0) fail_write(label, "cannot create in-memory HDF5 file");
  return File(f, label);
}

File File::open_image(const void* data, size_t size, const std::string& label) {
  silence_errors();
  // H5LTopen_file_image copies the buffer (flags 0), so `data` may be freed afterwards.
  hid_t f = H5LTopen_file_image(const_cast<void*>(data), size, 0);
  if (f < 0) fail_read(label, "not a readable HDF5 file image");
  return File(f, label);
}

void File::flush() {
  if (H5Fflush(id_, H5F_SCOPE_GLOBAL) < 0) fail_write(path_, "cannot flush");
}

std::vector<char> File::image() {
  flush();
  const ssize_t n = H5Fget_file_image(id_, nullptr, 0);
  if (n < 0) fail_write(path_, "cannot get file image");
  std::vector<char> buf(static_cast<size_t>(n));
  if (H5Fget_file_image(id_, buf.data(), buf.size()) < 0) fail_write(path_, "cannot get file image");
  return buf;
}

// ---------------------------------------------------------------- shared schema parts

void write_provenance(Group& root, const Provenance& prov) {
  Group p = root.create_group("provenance");
  p.set_attr("tool", prov.tool);
  p.set_attr("version", prov.version);
  p.set_attr("options", prov.options);
  p.set_attr("created", prov.created);
  std::vector<std::string> paths, hashes;
  for (const auto& in : prov.inputs) {
    paths.push_back(in.path);
    hashes.push_back(in.sha256);
  }
  p.write_strings("inputs_path", paths);
  p.write_strings("inputs_sha256", hashes);
}

Provenance read_provenance(const Group& root) {
  Provenance prov;
  Group p = root.group("provenance");
  prov.tool = p.attr_string("tool");
  prov.version = p.attr_string("version");
  prov.options = p.attr_string("options");
  prov.created = p.attr_string("created");
  auto paths = p.dataset("inputs_path").read_strings();
  auto hashes = p.dataset("inputs_sha256").read_strings();
  if (paths.size() != hashes.size()) throw InputError(p.where() + ": inputs_path and inputs_sha256 differ in length");
  for (size_t k = 0; k < paths.size(); ++k) prov.inputs.push_back({paths[k], hashes[k]});
  return prov;
}

void check_schema(const Group& root, const std::string& label, const char* schema, int version) {
  if (!root.has_attr("schema"))
    throw InputError(label + ": no 'schema' attribute, expected a '" + schema + "' file");
  const std::string s = root.attr_string("schema");
  if (s != schema) throw InputError(label + ": schema is '" + s + "', expected '" + schema + "'");
  const int64_t v = root.attr_int("schema_version");
  if (v > version)
    throw InputError(label + ": schema version " + std::to_string(v) + " is newer than this program reads (" +
                     std::to_string(version) + ")");
  if (v < 1) throw InputError(label + ": invalid schema version " + std::to_string(v));
}

}  // namespace h5
}  // namespace gs
