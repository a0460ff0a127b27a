// Small helpers shared by the tests: temporary directories and files.
#pragma once

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "algo/core/status.h"

namespace seamhead::test {

inline std::string TempDir(const std::string& name) {
  const auto base = std::filesystem::temp_directory_path() / ("seamhead_test_" + std::to_string(::getpid()));
  const auto dir = base / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

inline std::string WriteFile(const std::string& dir, const std::string& name, const std::string& text) {
  const std::string path = dir + "/" + name;
  std::ofstream(path) << text;
  return path;
}

inline bool Contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

inline bool Contains(const Status& s, const std::string& part) {
  return Contains(std::string(s.message()), part);
}

}  // namespace seamhead::test
