// Configuration and calibration files: good files load, bad ones are refused
// with one line naming the file, the key and where possible the line.
#include <gtest/gtest.h>
#include <unistd.h>

#include <string>

#include <opencv2/core.hpp>

#include "firmware/config/config_files.h"
#include "firmware/targets/sim/sim_files.h"
#include "tools/calibration_files.h"
#include "algo/stereo_rectify.h"
#include "firmware/head/head_config.h"
#include "test_util.h"

namespace seamhead::test_config {
namespace {

using test::Contains;
const std::string kSrc = SEAMHEAD_SOURCE_DIR;

TEST(Config, ShippedFilesLoad) {
  auto rig = fw::LoadRig(kSrc + "/config/rig.yaml");
  ASSERT_TRUE(rig.ok()) << rig.status().message();
  EXPECT_EQ(rig->left.width, 1280);
  EXPECT_EQ(rig->left.height, 1024);
  EXPECT_NEAR((rig->head_from_right.translation() - rig->head_from_left.translation()).norm(), 150.0, 1e-9);
  EXPECT_GE(rig->radiometry.read_noise_dn, 1.5);
  EXPECT_GE(rig->radiometry.blur_sigma_px, 0.7);
  auto config = fw::LoadScanConfig(kSrc + "/config/scan.yaml");
  ASSERT_TRUE(config.ok()) << config.status().message();
  for (const char* scene : {"plate", "box", "pipe"}) {
    auto s = fw::LoadScene(kSrc + "/config/scenes/" + scene + ".yaml");
    EXPECT_TRUE(s.ok()) << scene << ": " << s.status().message();
  }
}

TEST(Config, MissingFileNamesIt) {
  auto r = fw::LoadScene("/nonexistent/scene.yaml");
  EXPECT_EQ(r.status().code(), Code::kNotFound);
  EXPECT_TRUE(Contains(r.status().message(), "/nonexistent/scene.yaml")) << r.status().message();
}

TEST(Config, CorruptYamlGivesFileAndLine) {
  const std::string dir = test::TempDir("corrupt");
  const std::string p =
      test::WriteFile(dir, "bad.yaml", "objects:\n  - type: plane\n    size_mm: [1, 2\n  bad: ]\n");
  auto r = fw::LoadScene(p);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Contains(r.status().message(), p + ":")) << r.status().message();
  EXPECT_TRUE(Contains(r.status().message(), "corrupt YAML")) << r.status().message();
}

TEST(Config, WrongValuesNameTheKey) {
  const std::string dir = test::TempDir("keys");
  auto p = test::WriteFile(dir, "s.yaml", "objects:\n  - type: sphere\n    position_mm: [0, 0, 0]\n");
  auto r = fw::LoadScene(p);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Contains(r.status().message(), "objects[0].type")) << r.status().message();
  EXPECT_TRUE(Contains(r.status().message(), ":2:")) << r.status().message();

  p = test::WriteFile(dir, "c.yaml", "matcher:\n  window_radius: 9\n");
  auto c = fw::LoadScanConfig(p);
  ASSERT_FALSE(c.ok());
  EXPECT_TRUE(Contains(c.status().message(), "matcher.window_radius")) << c.status().message();

  for (const char* radius : {"-1", "6"}) {
    p = test::WriteFile(dir, "pw.yaml", std::string("matcher:\n  plane_window_radius: ") + radius + "\n");
    c = fw::LoadScanConfig(p);
    ASSERT_FALSE(c.ok()) << radius;
    EXPECT_TRUE(Contains(c.status().message(), "matcher.plane_window_radius")) << c.status().message();
  }
  p = test::WriteFile(dir, "pw4.yaml", "matcher:\n  window_radius: 4\n");  // the default plane window 4: off
  EXPECT_TRUE(fw::LoadScanConfig(p).ok());

  p = test::WriteFile(dir, "c2.yaml", "working_range_mm: [700, 500]\n");
  c = fw::LoadScanConfig(p);
  ASSERT_FALSE(c.ok());
  EXPECT_TRUE(Contains(c.status().message(), "working_range_mm")) << c.status().message();

  p = test::WriteFile(dir, "c3.yaml", "patterns:\n  levels: many\n");
  c = fw::LoadScanConfig(p);
  ASSERT_FALSE(c.ok());
  EXPECT_TRUE(Contains(c.status().message(), "patterns.levels' is not an integer")) << c.status().message();
}

TEST(Config, PatternKeys) {
  // The shipped alternatives to config/scan.yaml differ in `patterns:` only.
  auto saw = fw::LoadScanConfig(kSrc + "/config/scan.yaml");
  ASSERT_TRUE(saw.ok()) << saw.status().message();
  EXPECT_EQ(saw->patterns.type, PatternType::kSawtooth);
  EXPECT_EQ(PatternFrameCount(saw->patterns), 10);  // 5 levels
  EXPECT_EQ(saw->patterns.phase_offsets[1], 0);
  EXPECT_DOUBLE_EQ(saw->patterns.image_px_per_projector_px, 1.45);
  auto sin = fw::LoadScanConfig(kSrc + "/config/scan-sinusoid.yaml");
  ASSERT_TRUE(sin.ok()) << sin.status().message();
  EXPECT_EQ(sin->patterns.type, PatternType::kSinusoid);
  EXPECT_EQ(PatternFrameCount(sin->patterns), 12);
  EXPECT_DOUBLE_EQ(sin->patterns.periods_px[1], 37.3);
  EXPECT_DOUBLE_EQ(sin->patterns.amplitude_dn, 95);
  auto rnd = fw::LoadScanConfig(kSrc + "/config/scan-random.yaml");
  ASSERT_TRUE(rnd.ok()) << rnd.status().message();
  EXPECT_EQ(rnd->patterns.type, PatternType::kRandom);
  EXPECT_EQ(PatternFrameCount(rnd->patterns), 12);
  EXPECT_EQ(rnd->patterns.seed, 10u);
  EXPECT_EQ(rnd->near_mm, saw->near_mm);
  EXPECT_EQ(rnd->matcher.window_radius, saw->matcher.window_radius);

  const std::string dir = test::TempDir("pattern_keys");
  auto p =
      test::WriteFile(dir, "a.yaml", "patterns:\n  levels: 3\n  period_ratio: 2.5\n  phase_offsets: true\n");
  auto c = fw::LoadScanConfig(p);
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_EQ(c->patterns.type, PatternType::kSawtooth) << "the default type";
  EXPECT_DOUBLE_EQ(c->patterns.phase_offsets[1], 0.5);
  EXPECT_EQ(c->patterns.phase_offsets, StaggeredPhaseOffsets(3, 2.5));
  p = test::WriteFile(dir, "b.yaml", "patterns:\n  phase_offsets: [0, 0.25, 0.5, 0.75]\n");
  c = fw::LoadScanConfig(p);
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_DOUBLE_EQ(c->patterns.phase_offsets[3], 0.75);
  p = test::WriteFile(dir, "c.yaml", "patterns:\n  type: sinusoid\n  levels: 2\n  shifts: 3\n");
  c = fw::LoadScanConfig(p);
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_EQ(PatternFrameCount(c->patterns), 6) << "periods from levels, coarsest and ratio";

  // Bad values: the file, the key and (where it is the key's own) the line.
  const struct {
    const char* yaml;
    const char* expect;
  } bad[] = {
      {"patterns:\n  type: zigzag\n", ":2: key 'patterns.type' must be sawtooth, sinusoid or random"},
      {"patterns:\n  levels: 0\n", ":2: key 'patterns.levels' must be within 1..10"},
      {"patterns:\n  period_ratio: 1\n", "key 'patterns.period_ratio' must be greater than 1"},
      {"patterns:\n  phase_offsets: [0, 0.5]\n", "key 'patterns.phase_offsets' must be a list of 4 numbers"},
      {"patterns:\n  phase_offsets: [0, 0.5, 1.5, 0]\n",
       "key 'patterns.phase_offsets' entries must be within [0, 1)"},
      {"patterns:\n  phase_offsets: maybe\n", "key 'patterns.phase_offsets' is not true/false"},
      {"patterns:\n  type: sinusoid\n  periods_px: [128, 2]\n",
       "key 'patterns.periods_px' entries must be at least 4 px"},
      {"patterns:\n  type: sinusoid\n  periods_px: 128\n",
       "key 'patterns.periods_px' must be a list of 1..10 periods"},
      {"patterns:\n  type: sinusoid\n  shifts: 2\n", "patterns.shifts = 2, need 3 or more"},
      {"patterns:\n  type: sinusoid\n  amplitude_dn: 200\n",
       "patterns.amplitude_dn = 200, must be within 1..127.5"},
      {"patterns:\n  type: sinusoid\n  levels: 9\n  period_ratio: 1.2\n",
       "patterns.shifts = 4 x 9 periods gives 36 frames"},
      {"patterns:\n  type: random\n  frames: 40\n", "patterns.frames = 40, must be 2..32"},
      {"patterns:\n  type: random\n  min_period_px: 2\n", "patterns.min_period_px = 2"},
      {"patterns:\n  seed: -3\n", "key 'patterns.seed' must be 0 or positive"},
      {"patterns:\n  image_px_per_projector_px: 0\n",
       "key 'patterns.image_px_per_projector_px' must be positive"},
  };
  int i = 0;
  for (const auto& b : bad) {
    p = test::WriteFile(dir, "bad" + std::to_string(i++) + ".yaml", b.yaml);
    c = fw::LoadScanConfig(p);
    ASSERT_FALSE(c.ok()) << b.yaml;
    EXPECT_TRUE(Contains(c.status().message(), p)) << c.status().message();
    EXPECT_TRUE(Contains(c.status().message(), b.expect)) << c.status().message();
  }
}

TEST(Calibration, RoundTripsAndOpenCvReadsIt) {
  auto rig = fw::LoadRig(kSrc + "/config/rig.yaml");
  ASSERT_TRUE(rig.ok());
  const StereoCalibration c = sim::TrueCalibration(*rig);
  auto rect = ComputeRectification(c, 0.0);
  ASSERT_TRUE(rect.ok());
  const std::string dir = test::TempDir("calib");
  ASSERT_TRUE(tools::SaveCalibration(dir + "/calib.yaml", c, &*rect).ok());
  auto back = fw::LoadCalibration(dir + "/calib.yaml");
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_NEAR(back->left.fx, c.left.fx, 1e-9);
  EXPECT_NEAR(back->right.k1, c.right.k1, 1e-12);
  EXPECT_NEAR((back->R - c.R).norm(), 0, 1e-12);
  EXPECT_NEAR((back->T - c.T).norm(), 0, 1e-9);
  EXPECT_NEAR((back->robot_from_cam - c.robot_from_cam).norm(), 0, 1e-9);
  // An independent reader: OpenCV's FileStorage.
  cv::FileStorage fs(dir + "/calib.yaml", cv::FileStorage::READ);
  ASSERT_TRUE(fs.isOpened());
  cv::Mat M1, T, Q;
  fs["M1"] >> M1;
  fs["T"] >> T;
  fs["Q"] >> Q;
  EXPECT_NEAR(M1.at<double>(0, 0), c.left.fx, 1e-9);
  EXPECT_NEAR(T.at<double>(0), c.T.x(), 1e-9);
  EXPECT_EQ(Q.rows, 4);
  EXPECT_EQ(static_cast<int>(fs["image_width"]), 1280);
}

TEST(Calibration, RefusesNonRotationsAndBadShapes) {
  auto rig = fw::LoadRig(kSrc + "/config/rig.yaml");
  ASSERT_TRUE(rig.ok());
  StereoCalibration c = sim::TrueCalibration(*rig);
  const std::string dir = test::TempDir("calib_bad");
  c.R(0, 0) = 1.2;  // not orthonormal
  ASSERT_TRUE(tools::SaveCalibration(dir + "/a.yaml", c, nullptr).ok());
  auto r = fw::LoadCalibration(dir + "/a.yaml");
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Contains(r.status().message(), "key 'R' is not a rotation matrix")) << r.status().message();
  EXPECT_TRUE(Contains(r.status().message(), dir + "/a.yaml")) << r.status().message();

  c = sim::TrueCalibration(*rig);
  c.robot_from_cam(0, 1) = 0.3;
  ASSERT_TRUE(tools::SaveCalibration(dir + "/b.yaml", c, nullptr).ok());
  r = fw::LoadCalibration(dir + "/b.yaml");
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Contains(r.status().message(), "T_robot_cam")) << r.status().message();

  const auto p =
      test::WriteFile(dir, "c.yaml",
                      "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\n"
                      "M1: !!opencv-matrix\n   rows: 2\n   cols: 3\n   dt: d\n   data: [1, 0, 0, 0, 1, 0]\n");
  r = fw::LoadCalibration(p);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Contains(r.status().message(), "key 'M1' is 2x3, expected 3x3")) << r.status().message();
}

TEST(Capture, ManifestErrorsNameTheFrame) {
  const std::string dir = test::TempDir("manifest");
  auto p = test::WriteFile(
      dir, "a.yaml",
      "frames:\n  - {left: a.png, right: b.png, role: pattern}\n  - {left: c.png, role: pattern}\n");
  auto r = tools::LoadCaptureManifest(p);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Contains(r.status().message(), "frames[1]")) << r.status().message();
  EXPECT_TRUE(Contains(r.status().message(), "left and right frame counts differ")) << r.status().message();

  p = test::WriteFile(dir, "b.yaml", "frames:\n  - {left: a.png, right: b.png, role: strobe}\n");
  r = tools::LoadCaptureManifest(p);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Contains(r.status().message(), "frames[0].role' is 'strobe'")) << r.status().message();
}

TEST(Config, HeadConfigurationLoadsAndResolvesPaths) {
  auto c = fw::LoadHeadConfig(kSrc + "/config/head-sim.yaml");
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_EQ(c->backend, fw::HeadConfig::Backend::kSim);
  EXPECT_TRUE(c->calibration_is_rig_truth);
  EXPECT_EQ(c->sim_rig, kSrc + "/config/rig.yaml");
  EXPECT_EQ(c->sim_scene, kSrc + "/config/scenes/plate.yaml");
  EXPECT_EQ(c->scan_file, kSrc + "/config/scan.yaml");

  const std::string dir = test::TempDir("head_config");
  auto p = test::WriteFile(dir, "h.yaml",
                           "backend: sim\nsim: {rig: r.yaml, scene: s.yaml}\ncalibration: cal/calib.yaml\n"
                           "scan:\n  matcher: {window_radius: 3}\nworking_range_mm: [400, 900]\nthreads: 2\n");
  c = fw::LoadHeadConfig(p);
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_EQ(c->calibration, dir + "/cal/calib.yaml");
  EXPECT_TRUE(c->scan_file.empty()) << "inline scan keys";
  EXPECT_EQ(c->scan.matcher.window_radius, 3);
  EXPECT_EQ(c->scan.near_mm, 400);
  EXPECT_EQ(c->scan.far_mm, 900);
  EXPECT_EQ(c->threads, 2);

  p = test::WriteFile(dir, "w.yaml",
                      "backend: sim\nsim: {rig: r.yaml, scene: s.yaml}\ncalibration: rig-truth\nscan: {}\n"
                      "working_range_mm: [900, 400]\n");
  c = fw::LoadHeadConfig(p);
  ASSERT_FALSE(c.ok());
  EXPECT_TRUE(Contains(c.status().message(), "working_range_mm")) << c.status().message();
  p = test::WriteFile(dir, "n.yaml", "backend: sim\nsim: {rig: r.yaml, scene: s.yaml}\ncalibration: rig-truth\n");
  c = fw::LoadHeadConfig(p);
  ASSERT_FALSE(c.ok());
  EXPECT_TRUE(Contains(c.status().message(), "'scan' is missing")) << c.status().message();
}

TEST(Config, ServiceModbusCanAndJobKeys) {
  const std::string dir = test::TempDir("head_service_config");
  const std::string head = "backend: sim\nsim: {rig: r.yaml, scene: s.yaml}\ncalibration: rig-truth\nscan: {}\n";
  auto p = test::WriteFile(dir, "ok.yaml",
                           head +
                               "service: {control: can, watchdog_ms: 5000, on_stop: abort, mount: flange, job: 7,"
                               " results_dir: out}\n"
                               "modbus: {port: 1502, max_clients: 3, wrong_unit_id: refuse, word_order: CDAB,"
                               " allow: [10.0.0.0/8, 127.0.0.1]}\n"
                               "can: {interface: vcan0, node_id: 5, heartbeat_ms: 50}\n"
                               "jobs:\n  - {id: 0, name: plate}\n"
                               "  - {id: 7, name: narrow, scan: {matcher: {window_radius: 2}},"
                               " working_range_mm: [550, 650]}\n");
  auto c = fw::LoadHeadConfig(p);
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_EQ(c->service.control, "can");
  EXPECT_EQ(c->service.watchdog_ms, 5000);
  EXPECT_TRUE(c->service.abort_on_stop);
  EXPECT_TRUE(c->service.flange_mounted);
  EXPECT_EQ(c->service.results_dir, dir + "/out");
  EXPECT_EQ(c->service.modbus_port, 1502);
  EXPECT_TRUE(c->service.modbus_refuse_wrong_unit);
  EXPECT_EQ(c->service.modbus_word_order, 1);
  ASSERT_EQ(c->service.modbus_allow.size(), 2u);
  EXPECT_EQ(c->service.modbus_allow[1], "127.0.0.1");
  EXPECT_TRUE(c->service.can);
  EXPECT_EQ(c->service.can_node_id, 5);
  ASSERT_EQ(c->jobs.size(), 2u);
  EXPECT_EQ(c->jobs[1].id, 7);
  EXPECT_EQ(c->jobs[1].scan.matcher.window_radius, 2);
  EXPECT_EQ(c->jobs[1].scan.near_mm, 550);
  // Without `jobs:`: job 0 "default" with the head's scan settings.
  p = test::WriteFile(dir, "default.yaml", head);
  c = fw::LoadHeadConfig(p);
  ASSERT_TRUE(c.ok()) << c.status().message();
  ASSERT_EQ(c->jobs.size(), 1u);
  EXPECT_EQ(c->jobs[0].name, "default");
  EXPECT_EQ(c->service.control, "modbus");
  EXPECT_EQ(c->service.modbus_port, 502);
  // Each bad value named by its key.
  const struct {
    const char* text;
    const char* names;
  } bad[] = {
      {"service: {control: plc}\n", "control"},
      {"service: {control: can}\n", "control: can needs"},
      {"modbus: {port: 70000}\n", "port"},
      {"modbus: {max_clients: 0}\n", "max_clients"},
      {"modbus: {allow: 10.0.0.1}\n", "allow"},
      {"can: {node_id: 128}\n", "node_id"},
      {"jobs:\n  - {id: 1}\n  - {id: 1}\n", "is used by another job"},
      {"jobs:\n  - {id: 1}\n", "job: 0 is not among the jobs"},
      {"jobs:\n  - {id: 0, working_range_mm: [700, 600]}\n", "working_range_mm"},
  };
  for (const auto& b : bad) {
    p = test::WriteFile(dir, "bad.yaml", head + b.text);
    c = fw::LoadHeadConfig(p);
    ASSERT_FALSE(c.ok()) << b.text;
    EXPECT_TRUE(Contains(c.status().message(), b.names)) << b.text << " -> " << c.status().message();
    EXPECT_TRUE(Contains(c.status().message(), "bad.yaml")) << c.status().message();
  }
}

TEST(Config, CaptureTimingKeys) {
  const std::string dir = test::TempDir("capture_keys");
  auto c = fw::LoadScanConfig(test::WriteFile(dir, "a.yaml", "capture: {trigger_pulse_us: 40, frame_timeout_ms: 90}\n"));
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_EQ(c->trigger_pulse_us, 40u);
  EXPECT_EQ(c->frame_timeout_ms, 90);
  c = fw::LoadScanConfig(test::WriteFile(dir, "b.yaml", "capture: {trigger_pulse_us: 0}\n"));
  ASSERT_FALSE(c.ok());
  EXPECT_TRUE(Contains(c.status().message(), "capture.trigger_pulse_us")) << c.status().message();
}

}  // namespace
}  // namespace seamhead::test_config
