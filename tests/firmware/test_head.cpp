// seamhead-head, the head's own executable: one scan from one config file
// gives the same cloud, bit for bit, as the host command line on the same
// scene and configuration; it links no OpenCV; bad input gets one line.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "test_util.h"

namespace seamhead {
namespace {

namespace fs = std::filesystem;
using test::Contains;
const std::string kSrc = SEAMHEAD_SOURCE_DIR;
const std::string kHead = SEAMHEAD_HEAD_BIN;
const std::string kCli = SEAMHEAD_BIN;

struct ShellRun {
  int exit_code = -1;
  std::string out, err;
};

ShellRun Sh(const std::string& cmd) {
  const std::string base = fs::temp_directory_path() / ("seamhead_head_" + std::to_string(::getpid()));
  const int rc = std::system((cmd + " >" + base + ".out 2>" + base + ".err").c_str());
  ShellRun r;
  r.exit_code = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  std::stringstream o, e;
  o << std::ifstream(base + ".out").rdbuf();
  e << std::ifstream(base + ".err").rdbuf();
  r.out = o.str();
  r.err = e.str();
  return r;
}

std::string Slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

int ErrorLines(const std::string& err) {
  std::istringstream lines(err);
  std::string line;
  int n = 0;
  while (std::getline(lines, line)) n += Contains(line, "error");
  return n;
}

TEST(Head, OneScanGivesTheSameCloudAsTheCommandLine) {
  const std::string dir = test::TempDir("head");
  const ShellRun head = Sh(kHead + " --config " + kSrc + "/config/head-sim.yaml --once --out " + dir + "/head");
  ASSERT_EQ(head.exit_code, 0) << head.err;
  EXPECT_TRUE(Contains(head.err, "valid points")) << "a summary is printed";
  const ShellRun cli = Sh(kCli + " scan --sim " + kSrc + "/config/scenes/plate.yaml --out " + dir + "/cli");
  ASSERT_EQ(cli.exit_code, 0) << cli.err;
  const std::string a = Slurp(dir + "/head/cloud.ply"), b = Slurp(dir + "/cli/cloud.ply");
  ASSERT_GT(a.size(), 1000000u);
  EXPECT_TRUE(a == b) << "cloud.ply differs: " << a.size() << " vs " << b.size() << " bytes";
  const std::string ja = Slurp(dir + "/head/result.json"), jb = Slurp(dir + "/cli/result.json");
  auto valid = [](const std::string& j) {
    const auto p = j.find("\"valid_points\":");
    return p == std::string::npos ? std::string() : j.substr(p, j.find(',', p) - p);
  };
  EXPECT_FALSE(valid(ja).empty()) << ja;
  EXPECT_EQ(valid(ja), valid(jb));
}

TEST(Head, LinksNoOpenCv) {
  const ShellRun ldd = Sh("ldd " + kHead);
  ASSERT_EQ(ldd.exit_code, 0) << ldd.err;
  EXPECT_TRUE(Contains(ldd.out, "libc.so")) << ldd.out;  // the listing is real
  EXPECT_FALSE(Contains(ldd.out, "opencv")) << "seamhead-head links OpenCV:\n" << ldd.out;
  const ShellRun cli = Sh("ldd " + kCli);
  EXPECT_TRUE(Contains(cli.out, "opencv")) << "the check can fail: the host CLI does link OpenCV";
}

TEST(Head, VersionUsageAndBadConfig) {
  const ShellRun v = Sh(kHead + " --version");
  EXPECT_EQ(v.exit_code, 0);
  EXPECT_TRUE(Contains(v.out, "seamhead-head ")) << v.out;
  EXPECT_EQ(Sh(kHead + " --once").exit_code, 2) << "no --config";
  EXPECT_EQ(Sh(kHead + " --config x.yaml --once scan").exit_code, 2) << "options are flags, not subcommands";

  const std::string dir = test::TempDir("head_bad");
  ShellRun r = Sh(kHead + " --config " + dir + "/missing.yaml --once");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(ErrorLines(r.err), 1) << r.err;
  EXPECT_TRUE(Contains(r.err, dir + "/missing.yaml")) << r.err;

  const std::string bad_backend = test::WriteFile(dir, "b.yaml", "backend: gopro\nsim: {rig: a, scene: b}\n");
  r = Sh(kHead + " --config " + bad_backend + " --once");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(ErrorLines(r.err), 1) << r.err;
  EXPECT_TRUE(Contains(r.err, "backend")) << r.err;
  EXPECT_TRUE(Contains(r.err, "gopro")) << r.err;

  // A scan section inline with a bad key names the key, in this file.
  const std::string inline_scan = test::WriteFile(
      dir, "i.yaml",
      "backend: sim\nsim: {rig: " + kSrc + "/config/rig.yaml, scene: " + kSrc +
          "/config/scenes/plate.yaml}\ncalibration: rig-truth\nscan:\n  matcher: {window_radius: 9}\n");
  r = Sh(kHead + " --config " + inline_scan + " --once");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(ErrorLines(r.err), 1) << r.err;
  EXPECT_TRUE(Contains(r.err, "scan.matcher.window_radius")) << r.err;

  // A calibration file that does not exist.
  const std::string no_calib = test::WriteFile(
      dir, "c.yaml",
      "backend: sim\nsim: {rig: " + kSrc + "/config/rig.yaml, scene: " + kSrc +
          "/config/scenes/plate.yaml}\ncalibration: nowhere/calib.yaml\nscan: " + kSrc + "/config/scan.yaml\n");
  r = Sh(kHead + " --config " + no_calib + " --once");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(Contains(r.err, "nowhere/calib.yaml")) << r.err;
}

}  // namespace
}  // namespace seamhead
