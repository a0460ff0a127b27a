// The command line end to end: a simulated plate scan meets the accuracy
// target, its saved capture replays to the same result, and bad inputs are
// refused with one line that names the file.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <vector>

#include "test_util.h"

namespace seamhead {
namespace {

namespace fs = std::filesystem;
using test::Contains;
const std::string kSrc = SEAMHEAD_SOURCE_DIR;
const std::string kBin = SEAMHEAD_BIN;

struct CliRun {
  int exit_code = -1;
  std::string err;
};

CliRun Cli(const std::string& args) {
  const std::string log = fs::temp_directory_path() / ("seamhead_cli_" + std::to_string(::getpid()) + ".log");
  const int rc = std::system((kBin + " " + args + " 2>" + log + " >/dev/null").c_str());
  CliRun r;
  r.exit_code = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  std::ifstream in(log);
  std::stringstream ss;
  ss << in.rdbuf();
  r.err = ss.str();
  return r;
}

std::string Slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

double JsonNumber(const std::string& json, const std::string& key) {
  const std::regex re("\"" + key + "\":\\s*(-?[0-9.eE+-]+)");
  std::smatch m;
  if (!std::regex_search(json, m, re)) return NAN;
  return std::stod(m[1]);
}

// Error output must be exactly one line, naming what was wrong.
void ExpectOneLineError(const CliRun& r, const std::string& must_name) {
  EXPECT_NE(r.exit_code, 0);
  std::istringstream lines(r.err);
  std::string line, error_line;
  int errors = 0;
  while (std::getline(lines, line))
    if (Contains(line, "error")) {
      ++errors;
      error_line = line;
    }
  EXPECT_EQ(errors, 1) << r.err;
  EXPECT_TRUE(Contains(error_line, must_name)) << "expected '" << must_name << "' in: " << error_line;
}

TEST(Cli, HelpAfterACommandPrintsTheUsageAndSucceeds) {
  for (const char* args : {"--help", "scan --help", "replay -h", "calibrate --board 9x6 --help"}) {
    const CliRun r = Cli(args);
    EXPECT_EQ(r.exit_code, 0) << args << ": " << r.err;
    EXPECT_EQ(r.err, "") << args;
  }
  const CliRun bad = Cli("scan --hepl");
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_TRUE(Contains(bad.err, "unknown argument '--hepl'")) << bad.err;
}

// ctest runs every test in a process of its own; the PlateScan tests share one
// scan of the plate (scan/ and capture/, read-only to them), made by the first
// process under a lock and reused by the others. The shared directory is named
// for the scan command, the seamhead binary and the configuration files it
// reads, so a rebuilt binary or an edited config scans again; only a scan that
// succeeded is reused, and the build's older shared scans are deleted. Each process writes
// its own outputs in its own directory.
CliRun SharedPlateScan(const std::string& own_dir) {
  const std::string prefix = "seamhead_e2e_plate_";
  const std::string args = "scan --sim " + kSrc + "/config/scenes/plate.yaml";
  std::uintmax_t key = std::hash<std::string>{}(args);
  for (const std::string& f : {kBin, kSrc + "/config/scenes/plate.yaml", kSrc + "/config/scan.yaml",
                               kSrc + "/config/rig.yaml"})
    key = key * 1000003u + fs::file_size(f) +
          static_cast<std::uintmax_t>(fs::last_write_time(f).time_since_epoch().count());
  const fs::path tmp = fs::path(kBin).parent_path().parent_path() / "e2e-shared";  // in the build tree
  fs::create_directories(tmp);
  const std::string name = prefix + std::to_string(key), shared = (tmp / name).string();
  CliRun r;
  const int lock = ::open((tmp / (prefix + "lock")).c_str(), O_CREAT | O_RDWR | O_CLOEXEC, 0644);
  if (lock < 0 || ::flock(lock, LOCK_EX) != 0) {
    r.err = "cannot lock " + (tmp / (prefix + "lock")).string() + " for the shared plate scan";
    if (lock >= 0) ::close(lock);
    return r;
  }
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(tmp, ec)) {  // shared scans of older binaries or configs
    const std::string n = e.path().filename().string();
    if (n.rfind(prefix, 0) == 0 && n != name && n != prefix + "lock") fs::remove_all(e.path(), ec);
  }
  if (std::ifstream done(shared + "/cli.rc"); done >> r.exit_code && r.exit_code == 0 &&
                                              fs::exists(shared + "/scan/result.json")) {
    r.err = Slurp(shared + "/cli.err");
  } else {
    fs::remove_all(shared, ec);
    fs::create_directories(shared);
    r = Cli(args + " --out " + shared + "/scan --save-capture " + shared + "/capture");
    std::ofstream(shared + "/cli.err") << r.err;
    std::ofstream(shared + "/cli.rc") << r.exit_code;  // last: the scan is complete
  }
  ::close(lock);
  fs::create_directory_symlink(shared + "/scan", own_dir + "/scan");
  fs::create_directory_symlink(shared + "/capture", own_dir + "/capture");
  return r;
}

class PlateScan : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = test::TempDir("e2e");
    run_ = SharedPlateScan(dir_);
  }
  static std::string dir_;
  static CliRun run_;
};
std::string PlateScan::dir_;
CliRun PlateScan::run_;

TEST_F(PlateScan, MeetsDepthTargetAgainstGroundTruth) {
  ASSERT_EQ(run_.exit_code, 0) << run_.err;
  const std::string report = Slurp(dir_ + "/scan/report.json");
  const double rms = JsonNumber(report, "rms_mm"), valid = JsonNumber(report, "valid_fraction");
  std::printf("plate: rms %.4f mm, mean |e| %.4f mm, p95 %.4f mm, valid %.4f, bad>1mm %.5f\n", rms,
              JsonNumber(report, "mean_abs_mm"), JsonNumber(report, "p95_mm"), valid,
              JsonNumber(report, "bad_1mm_fraction"));
  EXPECT_LE(rms, 0.3);
  EXPECT_GE(valid, 0.95);
  EXPECT_LE(JsonNumber(report, "bad_1mm_fraction"), 0.02);
  EXPECT_GT(JsonNumber(report, "truth_pixels"), 0.8 * 1280 * 1024);
}

TEST_F(PlateScan, WritesResultCloudAndDisparity) {
  ASSERT_EQ(run_.exit_code, 0) << run_.err;
  const std::string result = Slurp(dir_ + "/scan/result.json");
  for (const char* key : {"capture", "rectify", "match", "filter", "triangulate", "total"})
    EXPECT_FALSE(std::isnan(JsonNumber(result, key))) << key;
  EXPECT_GE(JsonNumber(result, "scan_id"), 1);
  const double valid = JsonNumber(result, "valid_points");
  EXPECT_GT(valid, 1e6);
  // PLY header: binary little endian with as many vertices as valid points.
  std::ifstream ply(dir_ + "/scan/cloud.ply", std::ios::binary);
  std::string line, header;
  while (std::getline(ply, line) && line != "end_header") header += line + "\n";
  EXPECT_TRUE(Contains(header, "format binary_little_endian 1.0"));
  EXPECT_TRUE(Contains(header, "element vertex " + std::to_string(static_cast<long>(valid)))) << header;
  // Robot frame: the plate passes through z = 0 and is tilted 15 degrees about x.
  float xyz[3];
  unsigned char rgb[3];
  std::vector<double> dist;
  const double n_y = -std::sin(15 * M_PI / 180), n_z = std::cos(15 * M_PI / 180);
  while (ply.read(reinterpret_cast<char*>(xyz), 12) && ply.read(reinterpret_cast<char*>(rgb), 3))
    dist.push_back(std::abs(n_y * xyz[1] + n_z * xyz[2]));
  ASSERT_EQ(dist.size(), static_cast<std::size_t>(valid)) << "PLY body is not as long as its header says";
  std::sort(dist.begin(), dist.end());
  double mean = 0;
  for (double d : dist) mean += d / dist.size();
  EXPECT_LT(mean, 0.3) << "points are not on the plate in the robot frame";
  EXPECT_LT(dist[dist.size() * 99 / 100], 1.5);
  const cv::Mat disp = cv::imread(dir_ + "/scan/disparity.png", cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(disp.empty());
  EXPECT_EQ(disp.type(), CV_16UC1);
  EXPECT_EQ(disp.cols, 1280);
  EXPECT_EQ(disp.rows, 1024);
  // rejected.png: grey exactly where disparity.png has a disparity (0 there: none).
  const cv::Mat why = cv::imread(dir_ + "/scan/rejected.png", cv::IMREAD_COLOR);
  ASSERT_EQ(why.size(), disp.size());
  long grey = 0, disagree = 0;
  for (int y = 0; y < why.rows; ++y)
    for (int x = 0; x < why.cols; ++x) {
      const bool measured = why.at<cv::Vec3b>(y, x) == cv::Vec3b(96, 96, 96);
      grey += measured;
      disagree += measured != (disp.at<std::uint16_t>(y, x) != 0);
    }
  EXPECT_EQ(grey, valid);
  EXPECT_EQ(disagree, 0);
}

TEST_F(PlateScan, OpenThreeDReadsTheCloudAndFindsThePlate) {
  ASSERT_EQ(run_.exit_code, 0) << run_.err;
  const long valid = static_cast<long>(JsonNumber(Slurp(dir_ + "/scan/result.json"), "valid_points"));
  const std::string cmd = "/usr/bin/python3 " + kSrc + "/tests/scripts/check_cloud_open3d.py " + dir_ +
                          "/scan/cloud.ply " + std::to_string(valid) + " 15";
  const int rc = std::system(cmd.c_str());
  const int code = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  if (code == 77) GTEST_SKIP() << "python3-open3d is not installed (scripts/install-deps brings it)";
  EXPECT_EQ(code, 0) << "Open3D disagrees with the cloud: see the line above";
}

TEST_F(PlateScan, OpenThreeDReadsTheMeshAndAgreesWithThePlaneFit) {
  ASSERT_EQ(run_.exit_code, 0) << run_.err;
  const std::string cmd = "/usr/bin/python3 " + kSrc + "/tests/scripts/check_mesh_open3d.py " + dir_ + "/scan 15";
  const int rc = std::system(cmd.c_str());
  const int code = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  if (code == 77) GTEST_SKIP() << "python3-open3d is not installed (scripts/install-deps brings it)";
  EXPECT_EQ(code, 0) << "Open3D disagrees with mesh.ply or the plane fit: see the lines above";
}

TEST_F(PlateScan, ReplayGivesTheSameDisparityAndPointCount) {
  ASSERT_EQ(run_.exit_code, 0) << run_.err;
  const CliRun r = Cli("replay " + dir_ + "/capture --out " + dir_ + "/replay");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const cv::Mat a = cv::imread(dir_ + "/scan/disparity.png", cv::IMREAD_UNCHANGED);
  const cv::Mat b = cv::imread(dir_ + "/replay/disparity.png", cv::IMREAD_UNCHANGED);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(cv::countNonZero(a != b), 0) << "replayed disparity differs";
  EXPECT_EQ(JsonNumber(Slurp(dir_ + "/scan/result.json"), "valid_points"),
            JsonNumber(Slurp(dir_ + "/replay/result.json"), "valid_points"));
  // The workpiece model runs the same way on a replayed capture.
  const nlohmann::json a_prims = nlohmann::json::parse(Slurp(dir_ + "/scan/result.json"))["primitives"];
  const nlohmann::json b_prims = nlohmann::json::parse(Slurp(dir_ + "/replay/result.json"))["primitives"];
  ASSERT_GE(a_prims.size(), 1u);
  EXPECT_EQ(a_prims, b_prims) << "replay modelled the workpiece differently";
  EXPECT_TRUE(fs::exists(dir_ + "/replay/mesh.ply"));
}

// A copy of the saved capture, damaged by `damage`, must be refused.
std::string DamagedCopy(const std::string& from, const std::string& name) {
  const std::string to = test::TempDir("bad_" + name);
  fs::copy(from, to, fs::copy_options::recursive | fs::copy_options::overwrite_existing);
  return to;
}

void Replace(const std::string& file, const std::string& what, const std::string& with) {
  std::string s = Slurp(file);
  const auto pos = s.find(what);
  ASSERT_NE(pos, std::string::npos) << what;
  s.replace(pos, what.size(), with);
  std::ofstream(file) << s;
}

TEST_F(PlateScan, BadCapturesAreRefusedWithOneLine) {
  ASSERT_EQ(run_.exit_code, 0) << run_.err;
  const std::string cap = dir_ + "/capture";
  {
    const std::string d = DamagedCopy(cap, "missing");
    fs::remove(d + "/frame03_right.png");
    ExpectOneLineError(Cli("replay " + d + " --out " + d + "/o"), "frame03_right.png");
  }
  {
    const std::string d = DamagedCopy(cap, "size");
    cv::imwrite(d + "/frame02_left.png", cv::Mat(480, 640, CV_8UC1, cv::Scalar(9)));
    ExpectOneLineError(Cli("replay " + d + " --out " + d + "/o"), "frame02_left.png: image is 640x480");
  }
  {
    const std::string d = DamagedCopy(cap, "garbage");
    std::ofstream(d + "/frame01_left.png") << "this is not a png";
    ExpectOneLineError(Cli("replay " + d + " --out " + d + "/o"), "frame01_left.png");
  }
  {
    const std::string d = DamagedCopy(cap, "yaml");
    std::ofstream(d + "/capture.yaml", std::ios::app) << "frames: [ {left: \n";
    ExpectOneLineError(Cli("replay " + d + " --out " + d + "/o"), "capture.yaml");
  }
  {
    const std::string d = DamagedCopy(cap, "count");
    Replace(d + "/capture.yaml", ", right: frame04_right.png", "");
    ExpectOneLineError(Cli("replay " + d + " --out " + d + "/o"), "left and right frame counts differ");
  }
  {
    const std::string d = DamagedCopy(cap, "role");
    Replace(d + "/capture.yaml", "role: uniform", "role: flash");
    ExpectOneLineError(Cli("replay " + d + " --out " + d + "/o"), "'flash'");
  }
  {
    const std::string d = DamagedCopy(cap, "calib");
    Replace(d + "/calib.yaml", "M2: !!opencv-matrix", "M2: [[[");
    ExpectOneLineError(Cli("replay " + d + " --out " + d + "/o"), "calib.yaml");
  }
  // Nothing produced before is lost: the original capture still replays.
  EXPECT_EQ(Cli("replay " + cap + " --out " + dir_ + "/replay2").exit_code, 0);
}

TEST_F(PlateScan, OutputsAreValidJsonWhateverTheDirectoryIsCalled) {
  ASSERT_EQ(run_.exit_code, 0) << run_.err;
  // A capture directory whose name needs escaping in JSON.
  const std::string weird = dir_ + "/we\"ird\\dir";
  fs::copy(dir_ + "/capture", weird, fs::copy_options::recursive | fs::copy_options::overwrite_existing);
  const std::string out = dir_ + "/out \"q\"";
  const CliRun r = Cli("replay '" + weird + "' --out '" + out + "'");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const std::string& f : {out + "/result.json", dir_ + "/scan/result.json", dir_ + "/scan/report.json"}) {
    const nlohmann::json j = nlohmann::json::parse(Slurp(f), nullptr, /*allow_exceptions=*/false);
    ASSERT_FALSE(j.is_discarded()) << f << " is not valid JSON";
    if (f == out + "/result.json") {
      EXPECT_EQ(j["source"].get<std::string>(), "replay:" + weird);
      EXPECT_GT(j["valid_points"].get<int>(), 1000000);
    }
  }
  // An independent parser agrees.
  const int rc = std::system(("/usr/bin/python3 -c 'import json,sys; json.load(open(sys.argv[1]))' '" + out +
                              "/result.json'")
                                 .c_str());
  EXPECT_EQ(rc, 0) << "python's json module refuses result.json";
}

TEST_F(PlateScan, RegisterWritesTRobotCamAndRefusesCollinearPoints) {
  ASSERT_EQ(run_.exit_code, 0) << run_.err;
  // Points seen by the head and touched by the robot: robot = T * cam with
  // T a 90 degree turn about z plus an offset; one touch is 5 mm off.
  std::ofstream csv(dir_ + "/points.csv");
  csv << "x_cam,y_cam,z_cam,x_robot,y_robot,z_robot\n";
  const double cam[7][3] = {{0, 0, 600},    {100, 0, 620},  {0, 80, 580},  {-90, -60, 640},
                            {50, -70, 590}, {-40, 90, 610}, {120, 60, 650}};
  for (int i = 0; i < 7; ++i) {
    const double x = -cam[i][1] + 500, y = cam[i][0] - 20, z = cam[i][2] - 600 + (i == 4 ? 5.0 : 0.0);
    csv << cam[i][0] << "," << cam[i][1] << "," << cam[i][2] << "," << x << "," << y << "," << z << "\n";
  }
  csv.close();
  const CliRun r = Cli("register --points " + dir_ + "/points.csv --calib " + dir_ +
                       "/capture/calib.yaml --out " + dir_ + "/registered.yaml");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(Contains(r.err, "rejected " + dir_ + "/points.csv:6")) << r.err;
  cv::FileStorage fs(dir_ + "/registered.yaml", cv::FileStorage::READ);
  ASSERT_TRUE(fs.isOpened());
  cv::Mat T;
  fs["T_robot_cam"] >> T;
  ASSERT_EQ(T.rows, 4);
  const cv::Mat expected = (cv::Mat_<double>(4, 4) << 0, -1, 0, 500, 1, 0, 0, -20, 0, 0, 1, -600, 0, 0, 0, 1);
  EXPECT_LT(cv::norm(T - expected), 1e-6) << "T_robot_cam not recovered: " << T;

  std::ofstream line(dir_ + "/line.csv");
  for (int i = 0; i < 5; ++i) line << 10 * i << ",0,600," << 10 * i << ",0,0\n";
  line.close();
  ExpectOneLineError(Cli("register --points " + dir_ + "/line.csv --calib " + dir_ +
                         "/capture/calib.yaml --out " + dir_ + "/never.yaml"),
                     dir_ + "/line.csv: registration: the 5 points are (nearly) collinear");
  EXPECT_FALSE(std::filesystem::exists(dir_ + "/never.yaml"));
}

TEST(Cli, MissingSceneAndUsageErrors) {
  ExpectOneLineError(Cli("scan --sim /no/such/scene.yaml --out /tmp/x"), "/no/such/scene.yaml");
  const CliRun r = Cli("scan --out /tmp/x");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_TRUE(Contains(r.err, "needs --sim"));
  EXPECT_EQ(Cli("frobnicate").exit_code, 2);
}

}  // namespace
}  // namespace seamhead
