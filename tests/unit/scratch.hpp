#pragma once
/// @file scratch.hpp
/// A scratch folder for the unit tests that write files: one per test binary, made at first
/// use and removed when the binary exits.
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

namespace gs::testdata {

inline const std::string& scratch_dir() {
  static const std::string d = [] {
    char tmpl[] = "/tmp/gsaff-unit.XXXXXX";
    const char* p = mkdtemp(tmpl);
    return std::string(p ? p : "/tmp");
  }();
  static struct Cleanup {
    ~Cleanup() {
      if (d != "/tmp") std::filesystem::remove_all(d);
    }
  } cleanup;
  return d;
}

/// A path inside the scratch folder.
inline std::string scratch(const std::string& name) { return scratch_dir() + "/" + name; }

inline bool exists(const std::string& p) { return std::ifstream(p).good(); }

}  // namespace gs::testdata
