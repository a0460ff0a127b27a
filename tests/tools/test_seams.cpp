// Weld seams end to end: simulated scans of the reference seams through a calibration recovered by the
// simulated chain (sim-calib -> calibrate -> sim-chain -> register, made once per suite by the ctest
// fixture `recovered_calibration`), the measured paths against the true seam curves (report.json
// `seams`), the taught-seam offset of a moved workpiece, and the path files a robot program reads.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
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

struct Scan {
  int exit_code = -1;
  std::string out, err;
  json report, result;
};

Scan ScanScene(const std::string& scene_file, const std::string& calib, const std::string& tag,
               const std::string& config = kSrc + "/config/scan.yaml") {
  Scan s;
  s.out = test::TempDir("seams_" + tag);
  const std::string cmd = kBin + " scan --sim " + scene_file + " --config " + config + " --out " + s.out +
                          (calib.empty() ? "" : " --calib " + calib);
  const int rc = std::system((cmd + " 2>" + s.out + "/log.txt >/dev/null").c_str());
  s.exit_code = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  std::stringstream e;
  e << std::ifstream(s.out + "/log.txt").rdbuf();
  s.err = e.str();
  if (s.exit_code != 0) return s;
  s.report = json::parse(std::ifstream(s.out + "/report.json"));
  s.result = json::parse(std::ifstream(s.out + "/result.json"));
  return s;
}

std::string Scene(const std::string& name) { return kSrc + "/config/scenes/" + name + ".yaml"; }

void Print(const std::string& what, const Scan& s) {
  for (const json& t : s.report["seams"]) std::printf("%s: %s\n", what.c_str(), t.dump().c_str());
  for (const json& m : s.result["seams"])
    std::printf("%s: measured %s, %.1f mm, %zu points\n", what.c_str(), m["type"].get<std::string>().c_str(),
                m["length_mm"].get<double>(), m["points"].size());
}

class Seams : public ::testing::Test {
 protected:
  void SetUp() override {
    const char* d = std::getenv("SEAMHEAD_RECOVERED_CALIB");
    calib_ = d ? d : "";
    ASSERT_FALSE(calib_.empty()) << "SEAMHEAD_RECOVERED_CALIB is not set (the ctest fixture sets it)";
    ASSERT_TRUE(fs::exists(calib_)) << calib_ << ": the recovered_calibration fixture did not run";
  }

  // One true seam of `type` in the scan's report, measured within the limits.
  void ExpectSeam(const Scan& s, const std::string& type, double max_mean_mm, double min_coverage) {
    ASSERT_EQ(s.exit_code, 0) << s.err;
    Print(type, s);
    ASSERT_EQ(s.report["seams"].size(), 1u) << "one true seam in the scene";
    const json& t = s.report["seams"][0];
    EXPECT_EQ(t["type"], type);
    ASSERT_GT(t["points"].get<int>(), 0) << "no measured path point near the true seam";
    EXPECT_LE(t["mean_dist_mm"].get<double>(), max_mean_mm);
    EXPECT_GE(t["coverage"].get<double>(), min_coverage);
    EXPECT_LE(t["tangent_error_deg"]["mean"].get<double>(), 2.0);
    EXPECT_LE(t["tangent_error_deg"]["p95"].get<double>(), 5.0);
    if (type == "butt") {
      EXPECT_LE(t["gap_error_mm"]["mean"].get<double>(), 0.3);
    }
    EXPECT_EQ(t["bridged_points"].get<int>(), 0);
    // Every measured seam is of the true seam's type and on it: no false seams.
    for (const json& m : s.result["seams"]) EXPECT_EQ(m["type"], type);
    EXPECT_EQ(s.report["false_seams"].get<int>(), 0);
  }
  std::string calib_;
};

TEST_F(Seams, SSeamButt) {
  ExpectSeam(ScanScene(Scene("s_seam"), calib_, "s_seam"), "butt", 0.3, 0.95);
}

TEST_F(Seams, PipeButt) {
  ExpectSeam(ScanScene(Scene("pipe_butt"), calib_, "pipe_butt"), "butt", 0.35, 0.95);
}

TEST_F(Seams, Fillet) {
  ExpectSeam(ScanScene(Scene("fillet"), calib_, "fillet"), "fillet", 0.4, 0.9);
}

TEST_F(Seams, Lap) {
  ExpectSeam(ScanScene(Scene("lap"), calib_, "lap"), "lap", 0.4, 0.9);
}

TEST_F(Seams, Saddle) {
  ExpectSeam(ScanScene(Scene("saddle"), calib_, "saddle"), "saddle", 0.4, 0.9);
}

TEST_F(Seams, TiltedPlateHasNoSeam) {
  const Scan s = ScanScene(Scene("plate"), calib_, "plate");
  ASSERT_EQ(s.exit_code, 0) << s.err;
  EXPECT_TRUE(s.result["seams"].empty()) << s.result["seams"].dump().substr(0, 400);
  EXPECT_TRUE(s.report["seams"].empty());
}

TEST_F(Seams, ShadowedSeamComesInPiecesNotBridged) {
  const Scan s = ScanScene(Scene("s_seam_shadow"), calib_, "s_seam_shadow");
  ASSERT_EQ(s.exit_code, 0) << s.err;
  Print("shadow", s);
  ASSERT_EQ(s.report["seams"].size(), 1u);
  const json& t = s.report["seams"][0];
  EXPECT_GE(t["pieces"].get<int>(), 2) << "the shadow cuts the seam";
  EXPECT_EQ(t["bridged_points"].get<int>(), 0) << "a path runs through the shadow";
  EXPECT_LT(t["visible_length_mm"].get<double>(), 0.85 * t["true_length_mm"].get<double>())
      << "the obstacle hides part of the seam";
  EXPECT_GE(t["coverage"].get<double>(), 0.9);
  EXPECT_LE(t["mean_dist_mm"].get<double>(), 0.3);
  for (const json& p : t["per_piece"]) EXPECT_GT(p["coverage"].get<double>(), 0.0);
}

// The s_seam workpiece moved by a known rigid offset: the scan of the moved scene reports that offset from
// the seam taught on the first scan.
TEST_F(Seams, TaughtSeamOffsetOfAMovedWorkpiece) {
  const Scan taught = ScanScene(Scene("s_seam"), calib_, "taught");
  ASSERT_EQ(taught.exit_code, 0) << taught.err;
  int butt = -1;
  for (std::size_t i = 0; i < taught.result["seams"].size(); ++i)
    if (taught.result["seams"][i]["type"] == "butt") butt = static_cast<int>(i);
  ASSERT_GE(butt, 0);
  const std::string taught_csv = taught.out + "/seam_" + std::to_string(butt) + ".csv";
  ASSERT_TRUE(fs::exists(taught_csv));

  // The moved workpiece: 3 mm, -2 mm, 1.5 mm and 1 degree about an axis near the plate normal.
  const Eigen::Vector3d t_mm(3.0, -2.0, 1.5);
  const Eigen::Vector3d rpy_deg(0.2, -0.3, 0.9);
  const std::string dir = test::TempDir("job_moved");
  {
    std::ifstream in(Scene("s_seam"));
    std::stringstream text;
    text << in.rdbuf();
    std::ofstream out(dir + "/s_seam_moved.yaml");
    out << text.str() << "\ntransform:\n  position_mm: [" << t_mm.x() << ", " << t_mm.y() << ", " << t_mm.z()
        << "]\n  rotation_deg: [" << rpy_deg.x() << ", " << rpy_deg.y() << ", " << rpy_deg.z() << "]\n";
    std::ofstream job(dir + "/scan_job.yaml");
    std::ifstream base(kSrc + "/config/scan.yaml");
    job << base.rdbuf() << "\njob:\n  taught_seam: " << taught_csv
        << "\n  gap_mm: [0.5, 2.5]\n  max_mismatch_mm: 0.3\n  max_deviation_mm: 1.0\n";
  }
  const Scan moved = ScanScene(dir + "/s_seam_moved.yaml", calib_, "moved", dir + "/scan_job.yaml");
  ASSERT_EQ(moved.exit_code, 0) << moved.err;
  const json& f = moved.result["fit_up"];
  std::printf("fit_up: %s\n", f.dump().c_str());
  ASSERT_TRUE(f["checked"].get<bool>()) << f.dump();
  EXPECT_TRUE(f["go"].get<bool>()) << f["reason"];
  // R = Rz * Ry * Rx, the scene's convention.
  const double d2r = M_PI / 180;
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(rpy_deg.z() * d2r, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(rpy_deg.y() * d2r, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(rpy_deg.x() * d2r, Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
  const json& q = f["rotation_quaternion_wxyz"];
  const Eigen::Quaterniond qm(q[0].get<double>(), q[1].get<double>(), q[2].get<double>(), q[3].get<double>());
  const Eigen::Vector3d tm(f["translation_mm"][0].get<double>(), f["translation_mm"][1].get<double>(),
                           f["translation_mm"][2].get<double>());
  const double rot_err_deg = Eigen::AngleAxisd(qm.toRotationMatrix().transpose() * R).angle() / d2r;
  const double true_angle_deg = Eigen::AngleAxisd(R).angle() / d2r;
  std::printf("offset: true angle %.4f deg, measured %.4f deg, rotation error %.4f deg, translation error %.4f mm\n",
              true_angle_deg, f["rotation_deg"].get<double>(), rot_err_deg, (tm - t_mm).norm());
  EXPECT_LE((tm - t_mm).norm(), 0.2);
  EXPECT_LE(rot_err_deg, 0.05);
}

// A saved capture replayed gives the seams the simulated scan gave, point for point.
TEST_F(Seams, ReplayOfACaptureGivesTheSameSeams) {
  const std::string dir = test::TempDir("job_replay");
  const std::string cap = dir + "/capture", out = dir + "/replayed";
  const std::string scan = kBin + " scan --sim " + Scene("s_seam") + " --calib " + calib_ + " --save-capture " + cap +
                           " --out " + dir + "/scanned 2>" + dir + "/scan.log";
  ASSERT_EQ(std::system(scan.c_str()), 0) << scan;
  const std::string replay = kBin + " replay " + cap + " --out " + out + " 2>" + dir + "/replay.log";
  ASSERT_EQ(std::system(replay.c_str()), 0) << replay;
  const json a = json::parse(std::ifstream(dir + "/scanned/result.json"));
  const json b = json::parse(std::ifstream(out + "/result.json"));
  ASSERT_EQ(a["seams"].size(), 1u);
  EXPECT_EQ(a["seams"], b["seams"]) << "the replayed seams differ";
  std::stringstream ca, cb;
  ca << std::ifstream(dir + "/scanned/seam_0.csv").rdbuf();
  cb << std::ifstream(out + "/seam_0.csv").rdbuf();
  EXPECT_EQ(ca.str(), cb.str());
}

// A job's tolerances decide: a gap wider than allowed is a no-go with the reason.
TEST_F(Seams, FitUpRefusesAGapWiderThanTheJobAllows) {
  const Scan taught = ScanScene(Scene("s_seam"), "", "taught_truth");
  ASSERT_EQ(taught.exit_code, 0) << taught.err;
  const std::string dir = test::TempDir("job_tight");
  {
    std::ofstream job(dir + "/scan_job.yaml");
    std::ifstream base(kSrc + "/config/scan.yaml");
    job << base.rdbuf() << "\njob:\n  taught_seam: " << taught.out << "/seam_0.csv\n  gap_mm: [0.5, 1.5]\n";
  }
  const Scan s = ScanScene(Scene("s_seam"), "", "tight", dir + "/scan_job.yaml");
  ASSERT_EQ(s.exit_code, 0) << s.err;
  const json& f = s.result["fit_up"];
  ASSERT_TRUE(f["checked"].get<bool>()) << f.dump();
  EXPECT_FALSE(f["go"].get<bool>());
  EXPECT_NE(f["reason"].get<std::string>().find("gap"), std::string::npos) << f["reason"];
  EXPECT_GT(f["gap_mm"][1].get<double>(), 1.7) << "the gap widens to 2 mm";
}

TEST_F(Seams, ABrokenTaughtSeamFileIsRefusedWithItsLine) {
  const std::string dir = test::TempDir("job_bad_taught");
  {
    std::ofstream csv(dir + "/taught.csv");
    csv << "# taught\n1,2,3\n4,5,6\n7,eight,9\n";
    std::ofstream job(dir + "/scan_job.yaml");
    std::ifstream base(kSrc + "/config/scan.yaml");
    job << base.rdbuf() << "\njob:\n  taught_seam: taught.csv\n";
  }
  const Scan s = ScanScene(Scene("s_seam"), "", "bad_taught", dir + "/scan_job.yaml");
  EXPECT_NE(s.exit_code, 0);
  EXPECT_NE(s.err.find("taught.csv:4"), std::string::npos) << s.err;
  EXPECT_NE(s.err.find("job.taught_seam"), std::string::npos) << s.err;
}

}  // namespace
}  // namespace seamhead
