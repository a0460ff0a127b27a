// Workpiece models end to end: simulated scans of the reference workpieces
// through a calibration recovered by the simulated chain (sim-calib ->
// calibrate -> sim-chain -> register, made once per suite by the ctest
// fixture `recovered_calibration`), their primitives against the true
// surfaces (report.json), mesh.ply read by Open3D, segments.png written.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "test_util.h"

namespace seamhead {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
const std::string kSrc = SEAMHEAD_SOURCE_DIR;
const std::string kBin = SEAMHEAD_BIN;

std::string RecoveredCalibration() {
  const char* d = std::getenv("SEAMHEAD_RECOVERED_CALIB");
  return d ? std::string(d) : std::string();
}

struct Scan {
  int exit_code = -1;
  std::string err;
  json report, result;
};

// seamhead scan of a reference scene, through `calib` (empty: the rig's truth).
Scan ScanScene(const std::string& scene, const std::string& calib, const std::string& tag,
         const std::string& config = kSrc + "/config/scan.yaml") {
  const std::string out = test::TempDir("workpiece_" + scene + "_" + tag);
  std::string cmd = kBin + " scan --sim " + kSrc + "/config/scenes/" + scene + ".yaml --config " + config +
                    " --out " + out;
  if (!calib.empty()) cmd += " --calib " + calib;
  const int rc = std::system((cmd + " 2>" + out + "/log.txt >/dev/null").c_str());
  Scan s;
  s.exit_code = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  std::stringstream e;
  e << std::ifstream(out + "/log.txt").rdbuf();
  s.err = e.str();
  if (s.exit_code != 0) return s;
  s.report = json::parse(std::ifstream(out + "/report.json"));
  s.result = json::parse(std::ifstream(out + "/result.json"));
  EXPECT_TRUE(fs::exists(out + "/mesh.ply"));
  EXPECT_TRUE(fs::exists(out + "/segments.png"));
  return s;
}

const json* Surface(const json& report, const std::string& name) {
  for (const json& s : report["primitives"])
    if (s["surface"] == name) return &s;
  return nullptr;
}

void Print(const std::string& what, const json& report) {
  for (const json& s : report["primitives"]) std::printf("%s: %s\n", what.c_str(), s.dump().c_str());
  for (const json& v : report["vertices"])
    std::printf("%s: vertices of object %d: %d evaluated, mean %.4f mm\n", what.c_str(), v["object"].get<int>(),
                v["evaluated"].get<int>(), v["vertex_error_mm"].get<double>());
}

class Workpiece : public ::testing::Test {
 protected:
  void SetUp() override {
    calib_ = RecoveredCalibration();
    ASSERT_FALSE(calib_.empty()) << "SEAMHEAD_RECOVERED_CALIB is not set (the ctest fixture sets it)";
    ASSERT_TRUE(fs::exists(calib_)) << calib_ << ": the recovered_calibration fixture did not run";
  }
  std::string calib_;
};

TEST_F(Workpiece, PlateOnTableNormalEdgesAndFit) {
  for (const std::string& tag : {std::string("truth"), std::string("recovered")}) {
    const Scan s = ScanScene("plate_table", tag == "truth" ? "" : calib_, tag);
    ASSERT_EQ(s.exit_code, 0) << s.err;
    Print("plate_table (" + tag + ")", s.report);
    const json* top = Surface(s.report, "object 1 box face +z");
    ASSERT_NE(top, nullptr) << "the plate's top face was not seen";
    ASSERT_TRUE((*top)["found"].get<bool>()) << top->dump();
    EXPECT_EQ((*top)["found_type"], "plane");
    ASSERT_TRUE(top->contains("edge_length_error_mm")) << "the plate's four edges must be in view: " << top->dump();
    if (tag == "recovered") {
      EXPECT_LE((*top)["normal_error_deg"].get<double>(), 0.05);
      EXPECT_LE((*top)["edge_length_error_mm"].get<double>(), 0.75);
      EXPECT_LE((*top)["fit_rms_mm"].get<double>(), 0.25) << "smoothing is off in config/scan.yaml";
    }
    const json* table = Surface(s.report, "object 0 plane");
    ASSERT_NE(table, nullptr);
    EXPECT_EQ((*table)["found_type"], "plane");
  }
}

TEST_F(Workpiece, SaddleIsTwoCylinders) {
  for (const std::string& tag : {std::string("truth"), std::string("recovered")}) {
    const Scan s = ScanScene("saddle", tag == "truth" ? "" : calib_, tag);
    ASSERT_EQ(s.exit_code, 0) << s.err;
    Print("saddle (" + tag + ")", s.report);
    for (const char* pipe : {"object 1 cylinder", "object 2 cylinder"}) {
      const json* c = Surface(s.report, pipe);
      ASSERT_NE(c, nullptr) << pipe << " not seen";
      ASSERT_EQ((*c)["found_type"], "cylinder") << pipe << ": " << c->dump();
      EXPECT_GE((*c)["region_overlap"].get<double>(), 0.8) << pipe << " is mostly not in its region: " << c->dump();
      EXPECT_LE((*c)["second_region_overlap"].get<double>(), 0.05) << pipe << " is split into regions: " << c->dump();
      if (tag == "recovered") {
        EXPECT_LE((*c)["radius_error_mm"].get<double>(), 0.3) << pipe;
        EXPECT_LE((*c)["axis_error_deg"].get<double>(), 0.2) << pipe;
        EXPECT_LE((*c)["length_error_mm"].get<double>(), 1.0) << pipe;
      }
    }
  }
}

TEST_F(Workpiece, FixtureVerticesFromThreeFittedPlanes) {
  for (const std::string& tag : {std::string("truth"), std::string("recovered")}) {
    const Scan s = ScanScene("fixture", tag == "truth" ? "" : calib_, tag);
    ASSERT_EQ(s.exit_code, 0) << s.err;
    Print("fixture (" + tag + ")", s.report);
    ASSERT_EQ(s.report["vertices"].size(), 1u) << s.report["vertices"].dump();
    const json& v = s.report["vertices"][0];
    EXPECT_GE(v["evaluated"].get<int>(), 2) << "a top corner and a foot: " << v.dump();
    if (tag == "recovered") {
      EXPECT_LE(v["vertex_error_mm"].get<double>(), 1.0);
    }
  }
}

TEST_F(Workpiece, ResultJsonCarriesPrimitivesAndStageTimes) {
  const Scan s = ScanScene("saddle", calib_, "result");
  ASSERT_EQ(s.exit_code, 0) << s.err;
  const json& r = s.result;
  for (const char* stage : {"smooth", "mesh", "segment", "fit"}) EXPECT_TRUE(r["timings_ms"].contains(stage)) << stage;
  ASSERT_GE(r["primitives"].size(), 3u);
  int cylinders = 0;
  for (const json& p : r["primitives"]) {
    for (const char* key : {"type", "rms_mm", "inliers"}) EXPECT_TRUE(p.contains(key)) << p.dump();
    if (p["type"] == "cylinder") {
      ++cylinders;
      for (const char* key : {"axis_dir", "axis_point_mm", "radius_mm", "length_mm"})
        EXPECT_TRUE(p.contains(key)) << p.dump();
    }
    if (p["type"] == "plane") {
      for (const char* key : {"normal", "point_mm", "extent_mm", "corners_mm"}) EXPECT_TRUE(p.contains(key)) << p.dump();
    }
  }
  EXPECT_EQ(cylinders, 2);
}

}  // namespace
}  // namespace seamhead
