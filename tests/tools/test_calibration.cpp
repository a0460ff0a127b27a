// Calibration on real photos (OpenCV's stereo sample pairs) and in
// simulation, where the truth is known: calibrate -> register -> measure.
// The simulated calibration and registration chain are the suite's fixture
// (fixture.recovered_calibration, run through the CLI); this file checks them.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "algo/geometry.h"
#include "tools/calibrate.h"
#include "firmware/config/config_files.h"
#include "firmware/targets/sim/sim_files.h"
#include "tools/calibration_files.h"
#include "tools/handeye.h"
#include "tools/sim_calib.h"
#include "firmware/targets/sim/sim_target.h"
#include "tools/sim_eval.h"
#include "test_util.h"

namespace seamhead {
namespace {

using test::Contains;
const std::string kSrc = SEAMHEAD_SOURCE_DIR;
const std::string kData = "/usr/share/doc/opencv-doc/examples/data";

TEST(CalibrateRealPhotos, OpenCvStereoSampleBeatsTheSampleByAQuarter) {
  ASSERT_TRUE(std::filesystem::exists(kData + "/stereo_calib.xml")) << "opencv-doc is not installed";
  auto pairs = tools::PairsFromList(kData + "/stereo_calib.xml");
  ASSERT_TRUE(pairs.ok()) << pairs.status().message();
  EXPECT_EQ(pairs->size(), 13u);
  auto r = tools::CalibrateStereo(*pairs, {9, 6, 25.0});
  ASSERT_TRUE(r.ok()) << r.status().message();
  std::printf("opencv-doc pairs: RMS %.4f px (sample 0.634), epipolar %.4f px (sample 0.445), %zu pairs\n",
              r->rms_px, r->epipolar_px, r->used.size());
  EXPECT_LE(r->rms_px, 0.48);
  EXPECT_LE(r->epipolar_px, 0.33);
  EXPECT_EQ(r->used.size(), 13u);
  EXPECT_NEAR(r->calib.T.norm(), 83, 3) << "25 mm squares: the baseline is about 83 mm";
  // The written file loads as a calibration again.
  const std::string dir = test::TempDir("cal_real");
  ASSERT_TRUE(tools::SaveCalibrationResult(dir + "/calib.yaml", *r).ok());
  auto back = fw::LoadCalibration(dir + "/calib.yaml");
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_NEAR(back->left.fx, r->calib.left.fx, 1e-9);
}

TEST(CalibrateRealPhotos, BadInputIsRefusedWithTheFile) {
  auto pairs = tools::PairsFromList(kData + "/stereo_calib.xml");
  ASSERT_TRUE(pairs.ok());
  // A board size that does not match (three pairs: a search that finds nothing is the slowest).
  const std::vector<tools::ImagePair> three(pairs->begin(), pairs->begin() + 3);
  auto r = tools::CalibrateStereo(three, {10, 7, 25.0});
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Contains(r.status().message(), "board 10x7 not found in any of 3 pairs"))
      << r.status().message();
  // Fewer than three usable pairs.
  std::vector<tools::ImagePair> two(pairs->begin(), pairs->begin() + 2);
  r = tools::CalibrateStereo(two, {9, 6, 25.0});
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Contains(r.status().message(), "only 2 usable pairs")) << r.status().message();
  // An unreadable image.
  const std::string dir = test::TempDir("cal_bad");
  std::ofstream(dir + "/left99.png") << "not an image";
  std::vector<tools::ImagePair> bad = *pairs;
  bad[4].left = dir + "/left99.png";
  r = tools::CalibrateStereo(bad, {9, 6, 25.0});
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Contains(r.status().message(), dir + "/left99.png: cannot read image")) << r.status().message();
  // A list with an odd number of images, and a board argument that is not one.
  const auto list = test::WriteFile(dir, "list.txt", "a.png b.png\nc.png\n");
  auto l = tools::PairsFromList(list);
  ASSERT_FALSE(l.ok());
  EXPECT_TRUE(Contains(l.status().message(), list + ":2:")) << l.status().message();
  EXPECT_FALSE(tools::ParseBoard("9by6", 25).ok());
  EXPECT_FALSE(tools::ParseBoard("9x6", -3).ok());
}

// The directory of the suite's fixture.recovered_calibration (tests/CMakeLists.txt,
// scripts/recovered-calibration): the simulated rig calibrated through the CLI,
// sim-calib -> calibrate (stereo.yaml) -> sim-chain (chain/chain.json) -> register
// (calib.yaml). Empty if ctest did not pass SEAMHEAD_RECOVERED_CALIB.
std::string RecoveredDir() {
  const char* calib = std::getenv("SEAMHEAD_RECOVERED_CALIB");
  if (calib == nullptr || *calib == '\0') return "";
  return std::filesystem::path(calib).parent_path().string();
}

TEST(CalibrateSimulatedRig, RecoversTheRigAndTheChainMeasuresInMillimetres) {
  const std::string fixture = RecoveredDir();
  ASSERT_FALSE(fixture.empty()) << "SEAMHEAD_RECOVERED_CALIB is not set: run this test through ctest, which "
                                   "makes the calibration with fixture.recovered_calibration";
  ASSERT_TRUE(std::filesystem::exists(std::getenv("SEAMHEAD_RECOVERED_CALIB")))
      << std::getenv("SEAMHEAD_RECOVERED_CALIB") << " is missing: fixture.recovered_calibration failed";
  auto rig = fw::LoadRig(kSrc + "/config/rig.yaml");
  ASSERT_TRUE(rig.ok());
  const std::string dir = test::TempDir("cal_sim");

  // The calibrate step's result (Zhang from 20 rendered chessboard pairs).
  const std::string stereo_yaml = fixture + "/stereo.yaml";
  auto calib = fw::LoadCalibration(stereo_yaml);
  ASSERT_TRUE(calib.ok()) << calib.status().message() << " (delete " << fixture
                          << " to have fixture.recovered_calibration make it again)";
  cv::FileStorage fs(stereo_yaml, cv::FileStorage::READ);
  const cv::FileNode cal_report = fs["calibration_report"];
  ASSERT_TRUE(cal_report.isMap() && cal_report["pairs_used"].isInt() && cal_report["rms_px"].isReal())
      << stereo_yaml << ": no calibration_report with pairs_used and rms_px";
  const std::size_t pairs_used = static_cast<std::size_t>(static_cast<int>(cal_report["pairs_used"]));
  const double rms_px = static_cast<double>(cal_report["rms_px"]);
  const StereoCalibration truth = sim::TrueCalibration(*rig);
  const tools::CalibrationErrors e = tools::CompareCalibration(*calib, truth);
  std::printf(
      "sim calibration: %zu pairs, RMS %.4f px, focal %.4f %%, principal point %.3f px, baseline %.4f mm, "
      "rotation %.5f deg\n",
      pairs_used, rms_px, e.focal_percent, e.principal_px, e.baseline_mm, e.rotation_deg);
  EXPECT_GE(pairs_used, 15u);
  EXPECT_LE(e.focal_percent, 0.2);
  EXPECT_LE(e.baseline_mm, 0.2);
  EXPECT_LE(e.rotation_deg, 0.1);

  // The plate scan through the recovered calibration still meets the target.
  StereoCalibration recovered = *calib;
  recovered.robot_from_cam = truth.robot_from_cam;
  auto scene = fw::LoadScene(kSrc + "/config/scenes/plate.yaml");
  auto config = fw::LoadScanConfig(kSrc + "/config/scan.yaml");
  ASSERT_TRUE(scene.ok() && config.ok());
  auto sys = std::make_unique<fw::SimTarget>();
  ASSERT_TRUE(sys->Configure(*rig, *scene, *config, &recovered).ok());
  fw::ScanReport report;
  ASSERT_TRUE(sys->engine().Scan(&report).ok());
  const tools::DepthReport depth = tools::EvaluateDepth(*sys);
  std::printf("plate through recovered calibration: rms %.4f mm, mean |e| %.4f mm, valid %.4f\n",
              depth.rms_mm, depth.mean_abs_mm, depth.valid_fraction);
  EXPECT_LE(depth.rms_mm, 0.3);
  EXPECT_GE(depth.valid_fraction, 0.95);

  // The sim-chain step: the head registered to the robot from touched points,
  // then targets measured in the robot frame (chain/chain.json).
  const std::string chain_json = fixture + "/chain/chain.json";
  std::ifstream chain_file(chain_json);
  ASSERT_TRUE(chain_file) << chain_json << ": cannot read (fixture.recovered_calibration's sim-chain step)";
  const nlohmann::json chain = nlohmann::json::parse(chain_file, nullptr, false);
  ASSERT_FALSE(chain.is_discarded()) << chain_json << ": not JSON";
  for (const char* key : {"targets", "mean_abs_mm", "max_abs_mm", "scan_targets", "scan_mean_abs_mm",
                          "scan_max_abs_mm"})
    ASSERT_TRUE(chain.contains(key)) << chain_json << " has no " << key << " (written by an older seamhead "
                                     << "sim-chain? delete " << fixture << " to make it again)";
  auto axis = [&](const char* count, const char* mean, const char* max) {
    tools::AxisErrors a;
    a.count = chain.at(count).get<int>();
    for (int k = 0; k < 3; ++k) {
      a.mean_abs[k] = chain.at(mean).at(k).get<double>();
      a.max_abs[k] = chain.at(max).at(k).get<double>();
    }
    return a;
  };
  const tools::AxisErrors t = axis("targets", "mean_abs_mm", "max_abs_mm");
  std::printf("chain targets (%d): mean |e| [%.3f %.3f %.3f] mm, max |e| [%.3f %.3f %.3f] mm\n", t.count,
              t.mean_abs.x(), t.mean_abs.y(), t.mean_abs.z(), t.max_abs.x(), t.max_abs.y(), t.max_abs.z());
  EXPECT_GT(t.count, 200);
  EXPECT_LE(t.mean_abs.x(), 0.10);
  EXPECT_LE(t.mean_abs.y(), 0.10);
  EXPECT_LE(t.mean_abs.z(), 0.25);
  EXPECT_LE(t.max_abs.x(), 0.3);
  EXPECT_LE(t.max_abs.y(), 0.3);
  EXPECT_LE(t.max_abs.z(), 0.8);
  // The same targets located by full spacetime scans (disparity at the corner).
  const tools::AxisErrors sc = axis("scan_targets", "scan_mean_abs_mm", "scan_max_abs_mm");
  std::printf("chain targets in scans (%d): mean |e| [%.3f %.3f %.3f] mm, max |e| [%.3f %.3f %.3f] mm\n",
              sc.count, sc.mean_abs.x(), sc.mean_abs.y(), sc.mean_abs.z(), sc.max_abs.x(), sc.max_abs.y(),
              sc.max_abs.z());
  EXPECT_GT(sc.count, 100);
  EXPECT_LE(sc.mean_abs.x(), 0.10);
  EXPECT_LE(sc.mean_abs.y(), 0.10);
  EXPECT_LE(sc.mean_abs.z(), 0.25);
  EXPECT_LE(sc.max_abs.x(), 0.3);
  EXPECT_LE(sc.max_abs.y(), 0.3);
  EXPECT_LE(sc.max_abs.z(), 0.8);

  // Head on the robot: hand-eye from 12 stations around a fixed board (robot
  // pose noise 0.05 mm, 0.01 deg), then targets seen from new flange poses.
  auto he = tools::RunHandEyeSimulation(*rig, *calib, tools::HandEyeSimOptions{}, dir + "/handeye");
  ASSERT_TRUE(he.ok()) << he.status().message();
  const tools::AxisErrors& h = he->targets;
  std::printf(
      "hand-eye (%s, %d stations): T_flange_cam off by %.3f mm, %.4f deg; targets mean |e| [%.3f %.3f %.3f] "
      "mm, max |e| [%.3f %.3f %.3f] mm\n",
      he->solve.method.c_str(), he->solve.stations_used, he->translation_error_mm, he->rotation_error_deg,
      h.mean_abs.x(), h.mean_abs.y(), h.mean_abs.z(), h.max_abs.x(), h.max_abs.y(), h.max_abs.z());
  EXPECT_EQ(he->solve.residual_mm.size(), 5u) << "all five OpenCV methods compared";
  EXPECT_LE(he->translation_error_mm, 0.3);
  EXPECT_LE(he->rotation_error_deg, 0.05);
  // The robot's own pose noise (0.01 deg at ~0.7 m is 0.12 mm) dominates here.
  EXPECT_LE(h.mean_abs.maxCoeff(), 0.2);
  EXPECT_LE(h.max_abs.maxCoeff(), 0.6);

  // A scan from a flange pose reports the plate in the robot base frame.
  StereoCalibration on_robot = *calib;
  on_robot.has_flange_from_cam = true;
  on_robot.flange_from_cam = he->solve.flange_from_cam.matrix();
  sim::RigConfig moved = *rig;
  const Eigen::Isometry3d flange = rig->robot_from_head * rig->flange_from_head.inverse();
  ASSERT_TRUE(ApplyFlangePose(flange, &on_robot).ok());
  moved.robot_from_head = flange * rig->flange_from_head;
  auto sys2 = std::make_unique<fw::SimTarget>();
  ASSERT_TRUE(sys2->Configure(moved, *scene, *config, &on_robot).ok());
  ASSERT_TRUE(sys2->engine().Scan(&report).ok());
  const PointBuffer& pts = sys2->engine().points();
  const double ny = -std::sin(15 * M_PI / 180), nz = std::cos(15 * M_PI / 180);
  double mean = 0;
  for (int i = 0; i < pts.count; ++i)
    mean += std::abs(ny * pts.xyz[3 * i + 1] + nz * pts.xyz[3 * i + 2]) / pts.count;
  std::printf("scan through hand-eye: %d points, mean distance to the true plate %.3f mm\n", pts.count, mean);
  EXPECT_GT(pts.count, 1000000);
  EXPECT_LT(mean, 0.4);
}

}  // namespace
}  // namespace seamhead
