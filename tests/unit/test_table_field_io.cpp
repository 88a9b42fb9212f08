// Table and field files: exact round trips, the text copy, the XDMF sidecar, refusals.
#include "errors.hpp"
#include "field_io.hpp"
#include "h5.hpp"
#include "table_io.hpp"

#include "scratch.hpp"

#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>

using namespace gs;

namespace {
std::string tmp(const std::string& name) { return testdata::scratch(name); }
using testdata::exists;
std::string slurp(const std::string& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
bool same_bits(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0);
}
Provenance prov() {
  Provenance p;
  p.tool = "test_table_field_io";
  p.version = "0.0.0+test";
  p.options = "x = 1\ny = \"two words\"\n";
  p.created = "2026-01-02T03:04:05Z";
  p.inputs = {{"run.h5", std::string(64, 'f')}};
  return p;
}
Table sample_table() {
  Table t;
  t.kind = "test/rows";
  const double nan = std::numeric_limits<double>::quiet_NaN();
  t.add("S", "1", "size ratio", {0.5, 1.0, 2.4, 3.2});
  t.add("lambda_x", "d_b/t", "velocity lag", {1e-300, -0.0, -0.0031234567890123457, nan});  // NaN = missing
  t.add("F_c", "m g", "contact force", {1.0 / 3.0, 2.0 / 3.0, 1e300, -5e-324});
  t.attributes["t_min"] = 20;
  t.attributes["t_max"] = 300.125;
  t.text["note"] = "two\nlines";
  return t;
}
}  // namespace

TEST(TableIo, RoundTripIsExact) {
  const std::string p = tmp("t.h5"), txt = tmp("t.txt");
  const Table t = sample_table();
  write_table(p, t, prov(), txt);
  EXPECT_FALSE(exists(p + ".partial"));
  Provenance pr;
  Table r = read_table(p, &pr);
  EXPECT_EQ(r.kind, t.kind);
  ASSERT_EQ(r.columns.size(), 3u);
  for (size_t c = 0; c < 3; ++c) {
    EXPECT_EQ(r.columns[c].name, t.columns[c].name);  // written order kept
    EXPECT_EQ(r.columns[c].units, t.columns[c].units);
    EXPECT_EQ(r.columns[c].description, t.columns[c].description);
    EXPECT_TRUE(same_bits(r.columns[c].values, t.columns[c].values)) << t.columns[c].name;
  }
  EXPECT_EQ(r.attributes, t.attributes);
  EXPECT_EQ(r.text, t.text);
  EXPECT_EQ(pr.options, prov().options);
  ASSERT_EQ(pr.inputs.size(), 1u);
  EXPECT_EQ(pr.inputs[0].sha256, prov().inputs[0].sha256);
  EXPECT_TRUE(r.has("F_c"));
  EXPECT_THROW(r.column("nope"), InputError);
}

// The text copy: every non-'#' line is a row; 17 significant digits give back the exact doubles.
TEST(TableIo, TextCopyParsesBackExactly) {
  const std::string p = tmp("t2.h5"), txt = tmp("t2.txt");
  const Table t = sample_table();
  write_table(p, t, prov(), txt);
  const std::string text = slurp(txt);
  EXPECT_EQ(text, table_to_text(t, prov()));
  std::istringstream in(text);
  std::string line, header;
  std::vector<std::vector<double>> rows;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    if (line[0] == '#') {
      header = line;
      continue;
    }
    std::istringstream ls(line);
    std::vector<double> row;
    std::string word;
    while (ls >> word) row.push_back(std::strtod(word.c_str(), nullptr));  // strtod reads "nan", "-0"
    rows.push_back(row);
  }
  EXPECT_EQ(header, "# S[1] lambda_x[d_b/t] F_c[m g]");
  ASSERT_EQ(rows.size(), t.rows());
  for (size_t c = 0; c < t.columns.size(); ++c) {
    std::vector<double> col;
    for (const auto& r : rows) col.push_back(r.at(c));
    EXPECT_TRUE(same_bits(col, t.columns[c].values)) << t.columns[c].name;
  }
  EXPECT_NE(text.find("# attribute t_max = 300.125"), std::string::npos);
  EXPECT_NE(text.find("# input: run.h5 sha256 ffff"), std::string::npos);
}

TEST(TableIo, RefusesBadTablesAndFiles) {
  Table t = sample_table();
  t.columns[1].values.pop_back();
  EXPECT_THROW(write_table(tmp("bad.h5"), t, prov()), Error);
  EXPECT_FALSE(exists(tmp("bad.h5")));
  EXPECT_FALSE(exists(tmp("bad.h5.partial")));
  Table u = sample_table();
  u.columns[0].units = "";
  EXPECT_THROW(write_table(tmp("bad.h5"), u, prov()), Error);

  EXPECT_THROW(read_table(tmp("absent.h5")), InputError);
  FieldFile f;
  f.coordinates = "z";
  f.axis_names = {"z"};
  f.axes = {{0, 1}};
  write_fields(tmp("fields.h5"), f, prov());
  try {
    read_table(tmp("fields.h5"));
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), tmp("fields.h5") + ": schema is 'gsaff-fields', expected 'gsaff-table'");
  }
  // Columns of different lengths in a file written by someone else.
  const std::string p = tmp("uneven.h5");
  write_table(p, sample_table(), prov());
  {
    h5::File h = h5::File::open(p, true);
    H5Ldelete(h.id(), "columns/F_c", H5P_DEFAULT);
    h5::Dataset d = h.group("columns").write("F_c", std::vector<double>{1, 2});
    d.set_attr("units", "m g");
    d.set_attr("description", "short");
  }
  EXPECT_THROW(read_table(p), InputError);
}

namespace {
FieldFile sample_fields(size_t axes) {
  FieldFile f;
  f.coordinates = axes == 1 ? "z" : (axes == 2 ? "xz" : "xyz");
  const std::vector<std::string> names = {"z", "y", "x"};
  for (size_t a = 0; a < axes; ++a) {
    f.axis_names.push_back(axes == 2 && a == 1 ? "x" : names[a]);
    std::vector<double> ax;
    for (size_t k = 0; k < 3 + a; ++k) ax.push_back(0.5 + double(k) - double(a));
    f.axes.push_back(ax);
  }
  Field rho{"density", "m/d^3", {}, {}}, p{"pressure", "m g/d^2", {}, {}};
  for (size_t k = 0; k < f.points(); ++k) {
    rho.data.push_back(0.577 + 1e-3 * double(k));
    p.data.push_back(-double(k) * 1e-300);
    p.error.push_back(1e-3 * double(k + 1));
  }
  f.fields = {rho, p};
  f.attributes["flow_height"] = 32.5;
  f.text["kernel"] = "gaussian, w = 1";
  return f;
}
}  // namespace

TEST(FieldIo, RoundTripIsExactForOneToThreeAxes) {
  for (size_t axes = 1; axes <= 3; ++axes) {
    const std::string p = tmp("f" + std::to_string(axes) + ".h5");
    const FieldFile f = sample_fields(axes);
    write_fields(p, f, prov());
    FieldFile r = read_fields(p);
    EXPECT_EQ(r.coordinates, f.coordinates);
    EXPECT_EQ(r.axis_names, f.axis_names);
    ASSERT_EQ(r.axes.size(), axes);
    for (size_t a = 0; a < axes; ++a) EXPECT_TRUE(same_bits(r.axes[a], f.axes[a]));
    ASSERT_EQ(r.fields.size(), 2u);
    for (size_t q = 0; q < 2; ++q) {
      EXPECT_EQ(r.fields[q].name, f.fields[q].name);
      EXPECT_EQ(r.fields[q].units, f.fields[q].units);
      EXPECT_TRUE(same_bits(r.fields[q].data, f.fields[q].data));
      EXPECT_TRUE(same_bits(r.fields[q].error, f.fields[q].error));
    }
    EXPECT_EQ(r.attributes, f.attributes);
    EXPECT_EQ(r.text, f.text);
    h5::File h = h5::File::open(p);
    std::vector<hsize_t> shape;
    for (const auto& a : f.axes) shape.push_back(a.size());
    EXPECT_EQ(h.dataset("fields/density").dims(), shape);  // stored with the grid's shape
  }
}

// The sidecar names the HDF5 file by basename, every field, and pads to 3 axes.
TEST(FieldIo, XdmfSidecarDescribesTheGrid) {
  const std::string p = tmp("xf.h5");
  write_fields(p, sample_fields(1), prov());
  ASSERT_TRUE(exists(p + ".xdmf"));
  const std::string x = slurp(p + ".xdmf");
  EXPECT_NE(x.find("TopologyType=\"3DRectMesh\" Dimensions=\"3 1 1\""), std::string::npos);
  EXPECT_NE(x.find("GeometryType=\"VXVYVZ\""), std::string::npos);
  EXPECT_NE(x.find(">xf.h5:/axes/z<"), std::string::npos);
  EXPECT_NE(x.find(">xf.h5:/fields/density<"), std::string::npos);
  EXPECT_NE(x.find(">xf.h5:/fields/pressure_error<"), std::string::npos);
  EXPECT_EQ(x.find(tmp("")), std::string::npos);  // no directory in the references
  write_fields(p, sample_fields(3), prov());
  EXPECT_NE(slurp(p + ".xdmf").find("Dimensions=\"3 4 5\""), std::string::npos);
}

TEST(FieldIo, RefusesInconsistentContent) {
  FieldFile f = sample_fields(2);
  f.fields[0].data.pop_back();
  EXPECT_THROW(write_fields(tmp("bad.h5"), f, prov()), Error);
  EXPECT_FALSE(exists(tmp("bad.h5")));
  FieldFile g = sample_fields(2);
  g.axes[0] = {0, 0, 1};  // not strictly increasing
  EXPECT_THROW(write_fields(tmp("bad.h5"), g, prov()), Error);
  FieldFile h = sample_fields(1);
  h.fields[1].units = "";
  EXPECT_THROW(write_fields(tmp("bad.h5"), h, prov()), Error);
  EXPECT_FALSE(exists(tmp("bad.h5.partial")));
  EXPECT_THROW(read_fields(tmp("nothing.h5")), InputError);
  EXPECT_THROW(sample_fields(1).field("velocity"), InputError);
}
