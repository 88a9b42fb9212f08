// The HDF5 RAII layer, SHA-256 and atomic outputs.
#include "atomic_output.hpp"
#include "errors.hpp"
#include "h5.hpp"
#include "provenance.hpp"

#include "scratch.hpp"

#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>

using namespace gs;

namespace {
std::string tmp(const std::string& name) { return testdata::scratch(name); }
using testdata::exists;
}  // namespace

// FIPS 180-4 / NIST example vectors.
TEST(Sha256, KnownVectors) {
  EXPECT_EQ(sha256_hex("", 0), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(sha256_hex("abc", 3), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  const std::string two = "abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq";  // 56 bytes: padding spills
  EXPECT_EQ(sha256_hex(two.data(), two.size()), "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  const std::string million(1000000, 'a');
  EXPECT_EQ(sha256_hex(million.data(), million.size()),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

TEST(Sha256, IncrementalEqualsOneShotAndFile) {
  std::string data;
  for (int k = 0; k < 1000; ++k) data += static_cast<char>((k * 37) & 0xff);
  Sha256 s;
  // Uneven pieces cross the 64-byte block boundary in every way.
  size_t pos = 0, step = 1;
  while (pos < data.size()) {
    const size_t n = std::min(step, data.size() - pos);
    s.update(data.data() + pos, n);
    pos += n;
    step = step * 3 % 97 + 1;
  }
  EXPECT_EQ(s.hex(), sha256_hex(data.data(), data.size()));
  EXPECT_EQ(s.hex(), s.hex());  // hex() does not disturb the state
  const std::string p = tmp("bytes.bin");
  std::ofstream(p, std::ios::binary) << data;
  EXPECT_EQ(sha256_file(p), s.hex());
  EXPECT_THROW(sha256_file(tmp("absent.bin")), InputError);
}

TEST(Provenance, UtcTimeFormat) {
  const std::string t = utc_now_iso8601();
  ASSERT_EQ(t.size(), 20u);
  EXPECT_EQ(t[4], '-');
  EXPECT_EQ(t[10], 'T');
  EXPECT_EQ(t.back(), 'Z');
}

TEST(H5, TypedArraysAndAttributesRoundTrip) {
  const std::string p = tmp("types.h5");
  const std::vector<double> d = {-0.0, 1e-300, std::numeric_limits<double>::denorm_min(), -1.5e308,
                                 std::numeric_limits<double>::infinity()};
  const std::vector<int64_t> i = {std::numeric_limits<int64_t>::min(), -1, 0, std::numeric_limits<int64_t>::max()};
  const std::vector<uint64_t> u = {std::numeric_limits<uint64_t>::max(), 1};
  const std::vector<int32_t> i32 = {-7, 2147483647, 1, 2, 3, 4};
  const std::vector<uint8_t> u8 = {0, 1, 255};
  const std::vector<Vec3> v = {{1, 2, 3}, {-4, 5e-310, 6}};
  {
    h5::File f = h5::File::create(p);
    f.write("d", d);
    f.write("i", i);
    f.write("u", u);
    f.write("grid/i32", i32, {2, 3});  // intermediate group created on the way
    f.write("u8", u8);
    f.write("v", v);
    f.write_strings("s", {"", "héllo", std::string(70000, 'x')});
    f.write_strings("empty_s", {});
    f.write("empty_d", std::vector<double>{});
    f.set_attr("a_double", 1e-300);
    f.set_attr("a_int", std::numeric_limits<int64_t>::min());
    f.set_attr("a_str", "with\nnewline");
    f.set_attr("a_vec", std::vector<double>{1, 2, 3});
    f.set_attr("a_strs", std::vector<std::string>{"x", "y"});
    f.set_attr("a_none", std::vector<std::string>{});
    f.set_attr("a_double", 2.5);  // replaces
  }
  h5::File f = h5::File::open(p);
  auto rd = f.read<double>("d");
  ASSERT_EQ(rd.size(), d.size());
  for (size_t k = 0; k < d.size(); ++k) {
    EXPECT_EQ(std::signbit(rd[k]), std::signbit(d[k]));
    EXPECT_EQ(rd[k], d[k]);
  }
  EXPECT_EQ(f.read<int64_t>("i"), i);
  EXPECT_EQ(f.read<uint64_t>("u"), u);
  EXPECT_EQ(f.read<int32_t>("grid/i32", 6), i32);
  EXPECT_EQ(f.dataset("grid/i32").dims(), (std::vector<hsize_t>{2, 3}));
  EXPECT_EQ(f.read<uint8_t>("u8"), u8);
  EXPECT_EQ(f.dataset("v").read_vec3(), v);
  auto s = f.dataset("s").read_strings();
  ASSERT_EQ(s.size(), 3u);
  EXPECT_EQ(s[1], "héllo");
  EXPECT_EQ(s[2].size(), 70000u);
  EXPECT_TRUE(f.dataset("empty_s").read_strings().empty());
  EXPECT_TRUE(f.read<double>("empty_d").empty());
  EXPECT_EQ(f.attr_double("a_double"), 2.5);
  EXPECT_EQ(f.attr_int("a_int"), std::numeric_limits<int64_t>::min());
  EXPECT_EQ(f.attr_string("a_str"), "with\nnewline");
  EXPECT_EQ(f.attr_doubles("a_vec"), (std::vector<double>{1, 2, 3}));
  EXPECT_EQ(f.attr_strings("a_strs"), (std::vector<std::string>{"x", "y"}));
  EXPECT_TRUE(f.attr_strings("a_none").empty());
  EXPECT_TRUE(f.has("grid/i32"));
  EXPECT_FALSE(f.has("nogroup/x"));
  // Conversions HDF5 does for us, and refusals.
  EXPECT_EQ(f.attr_double("a_int"), static_cast<double>(std::numeric_limits<int64_t>::min()));
  EXPECT_THROW(f.attr_double("a_str"), InputError);
  EXPECT_THROW(f.attr_double("absent"), InputError);
  EXPECT_THROW(f.read<double>("d", 4), InputError);
  EXPECT_THROW(f.dataset("i").read_vec3(), InputError);  // 1-D is not (n, 3)
  try {
    f.dataset("nothing/here");
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), p + ":/nothing/here: missing dataset");
  }
}

TEST(H5, ExtendibleAppendAndRowReads) {
  const std::string p = tmp("ext.h5");
  {
    h5::File f = h5::File::create(p);
    h5::Dataset d = f.create_dataset("x", H5T_NATIVE_DOUBLE, {0, 2, 3}, h5::Layout{{1, 2, 3}, true, 4});
    for (int k = 0; k < 5; ++k) {
      std::vector<double> row(6);
      for (int q = 0; q < 6; ++q) row[q] = 10 * k + q;
      d.append_rows(1, row.data());
    }
    d.set_rows(4);  // shrink: the last row is gone
    f.flush();
  }
  h5::File f = h5::File::open(p);
  h5::Dataset d = f.dataset("x");
  EXPECT_EQ(d.rows(), 4u);
  EXPECT_EQ(d.row_size(), 6u);
  double two[12];
  d.read_rows(2, 2, two);
  for (int q = 0; q < 12; ++q) EXPECT_EQ(two[q], 20 + (q / 6) * 10 + q % 6);
  EXPECT_THROW(d.read_rows(3, 2, two), InputError);  // past the end
}

TEST(H5, InMemoryImageRoundTrip) {
  std::vector<char> img;
  {
    h5::File m = h5::File::create_in_memory("memory");
    m.write("a", std::vector<int64_t>{1, 2, 3});
    m.set_attr("label", "in memory");
    img = m.image();
  }
  ASSERT_GT(img.size(), 0u);
  h5::File f = h5::File::open_image(img.data(), img.size(), "image");
  EXPECT_EQ(f.read<int64_t>("a"), (std::vector<int64_t>{1, 2, 3}));
  EXPECT_EQ(f.attr_string("label"), "in memory");
  img.assign(img.size(), 0);  // the image was copied: the open file does not depend on the buffer
  EXPECT_EQ(f.read<int64_t>("a"), (std::vector<int64_t>{1, 2, 3}));
  std::vector<char> junk(1000, 'j');
  EXPECT_THROW(h5::File::open_image(junk.data(), junk.size(), "junk"), InputError);
}

TEST(H5, OpenErrorsAreOneLineInputErrors) {
  try {
    h5::File::open(tmp("absent.h5"));
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("absent.h5: cannot open"), std::string::npos);
    EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos);
  }
  const std::string t = tmp("text.txt");
  std::ofstream(t) << "text\n";
  try {
    h5::File::open(t);
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), t + ": not a readable HDF5 file");
  }
  EXPECT_THROW(h5::File::create("/nonexistent-dir/x.h5"), IoError);
}

TEST(AtomicOutput, CommitRenamesAndAbandonRemoves) {
  const std::string p = tmp("out.txt");
  {
    OutputFile o(p);
    EXPECT_EQ(o.path(), p + ".partial");
    std::ofstream(o.path()) << "x";
    EXPECT_FALSE(exists(p));
  }
  EXPECT_FALSE(exists(p + ".partial"));
  EXPECT_FALSE(exists(p));
  {
    OutputFile o(p, true);  // keep_on_failure
    std::ofstream(o.path()) << "x";
  }
  EXPECT_TRUE(exists(p + ".partial"));
  std::remove((p + ".partial").c_str());
  {
    OutputFile o(p);
    std::ofstream(o.path()) << "done";
    o.commit();
    EXPECT_TRUE(o.committed());
  }
  std::string s;
  std::ifstream(p) >> s;
  EXPECT_EQ(s, "done");
  write_text_atomic(p, "again\n");
  std::ifstream(p) >> s;
  EXPECT_EQ(s, "again");
  EXPECT_FALSE(exists(p + ".partial"));
  EXPECT_THROW(write_text_atomic("/nonexistent-dir/y.txt", "z"), IoError);
}
