#include "tools/handeye.h"

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgcodecs.hpp>

#include "algo/geometry.h"
#include "algo/random.h"
#include "algo/rigid_fit.h"
#include "tools/cv_image.h"
#include "firmware/config/config_files.h"
#include "firmware/targets/sim/sim_files.h"
#include "tools/calibration_files.h"
#include "tools/image_files.h"
#include "algo/stereo_rectify.h"
#include "tools/sim_calib.h"
#include "firmware/config/yaml_reader.h"
#include "hal/sim/sim_head.h"

namespace seamhead::tools {
namespace fs = std::filesystem;
namespace {

Result<Eigen::Matrix3d> RotationFrom(const fw::YamlNode& st) {
  const int keys = st.Has("flange_quaternion_wxyz") + st.Has("flange_rpy_deg") + st.Has("flange_rotation");
  if (keys != 1)
    return st.Error(nullptr, "needs exactly one of flange_quaternion_wxyz, flange_rpy_deg, flange_rotation");
  if (st.Has("flange_quaternion_wxyz")) {
    SH_ASSIGN_OR_RETURN(std::vector<double> q, st.Numbers("flange_quaternion_wxyz", 4));
    Result<Eigen::Matrix3d> R = RotationFromQuaternion(q[0], q[1], q[2], q[3]);
    if (!R.ok())
      return st.Error("flange_quaternion_wxyz",
                      "is not a unit quaternion (norm differs from 1 by more than 1e-3)");
    return *R;
  }
  if (st.Has("flange_rpy_deg")) {
    SH_ASSIGN_OR_RETURN(std::vector<double> r, st.Numbers("flange_rpy_deg", 3));
    return RotationFromRpyDeg(r[0], r[1], r[2]);
  }
  SH_ASSIGN_OR_RETURN(std::vector<double> m, st.Numbers("flange_rotation", 9));
  Eigen::Matrix3d R;
  R << m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8];
  if (!IsRotation(R))
    return st.Error("flange_rotation", "is not a rotation matrix (orthonormal, determinant +1)");
  return R;
}

}  // namespace

Result<HandEyeInput> LoadStations(const std::string& path) {
  SH_ASSIGN_OR_RETURN(fw::YamlFile file, fw::YamlFile::Load(path));
  const fw::YamlNode root = file.root();
  HandEyeInput in;
  SH_ASSIGN_OR_RETURN(fw::YamlNode b, root.Child("board"));
  SH_ASSIGN_OR_RETURN(in.board.cols, b.Integer("cols"));
  SH_ASSIGN_OR_RETURN(in.board.rows, b.Integer("rows"));
  SH_ASSIGN_OR_RETURN(in.board.square_mm, b.Number("square_mm"));
  if (in.board.cols < 2 || in.board.rows < 2 || in.board.square_mm <= 0)
    return b.Error(nullptr, "must give cols, rows (inner corners, >= 2) and a positive square_mm");
  SH_ASSIGN_OR_RETURN(fw::YamlNode list, root.Child("stations"));
  if (!list.IsSequence() || list.size() < 3) return list.Error(nullptr, "must list at least 3 stations");
  const fs::path base = fs::path(path).parent_path();
  for (int i = 0; i < list.size(); ++i) {
    const fw::YamlNode st = list.At(i);
    Station s;
    SH_ASSIGN_OR_RETURN(std::string l, st.String("left"));
    SH_ASSIGN_OR_RETURN(std::string r, st.String("right"));
    s.left = fs::path(l).is_absolute() ? l : (base / l).string();
    s.right = fs::path(r).is_absolute() ? r : (base / r).string();
    SH_ASSIGN_OR_RETURN(std::vector<double> p, st.Numbers("flange_position_mm", 3));
    SH_ASSIGN_OR_RETURN(Eigen::Matrix3d R, RotationFrom(st));
    s.base_from_flange.linear() = R;
    s.base_from_flange.translation() = Eigen::Vector3d(p[0], p[1], p[2]);
    in.stations.push_back(s);
  }
  return in;
}

Status SaveStations(const std::string& path, const HandEyeInput& in) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) return Status::Error(Code::kUnavailable, "%s: cannot write", path.c_str());
  std::fprintf(
      f,
      "# Hand-eye stations: robot flange pose (robot base <- flange, mm) and the stereo pair of the\n"
      "# fixed board seen there. Format: docs/calibration.md\n");
  std::fprintf(f, "board: {cols: %d, rows: %d, square_mm: %.6g}\nstations:\n", in.board.cols, in.board.rows,
               in.board.square_mm);
  for (const Station& s : in.stations) {
    const Eigen::Quaterniond q(s.base_from_flange.linear());
    const Eigen::Vector3d t = s.base_from_flange.translation();
    std::fprintf(f,
                 "  - left: %s\n    right: %s\n    flange_position_mm: [%.5f, %.5f, %.5f]\n"
                 "    flange_quaternion_wxyz: [%.10f, %.10f, %.10f, %.10f]\n",
                 fs::path(s.left).filename().c_str(), fs::path(s.right).filename().c_str(), t.x(), t.y(),
                 t.z(), q.w(), q.x(), q.y(), q.z());
  }
  return std::fclose(f) == 0 ? Status::Ok()
                             : Status::Error(Code::kDataLoss, "%s: write failed", path.c_str());
}

Result<HandEyeResult> SolveHandEye(const HandEyeInput& in, const StereoCalibration& calib) {
  SH_ASSIGN_OR_RETURN(const Rectification rect, ComputeRectification(calib, 0.0));
  const std::vector<Eigen::Vector3d> model = BoardModel(in.board);
  HandEyeResult res;
  std::vector<cv::Mat> Rg, tg, Rt, tt;
  std::vector<Eigen::Isometry3d> flange, cam_board;
  for (const Station& s : in.stations) {
    cv::Mat img[2];
    for (int k = 0; k < 2; ++k) {
      const std::string& f = k == 0 ? s.left : s.right;
      try {
        img[k] = cv::imread(f, cv::IMREAD_GRAYSCALE);
      } catch (const cv::Exception&) {
      }
      if (img[k].empty()) return Status::Error(Code::kDataLoss, "%s: cannot read image", f.c_str());
      if (img[k].cols != calib.width || img[k].rows != calib.height)
        return Status::Error(Code::kInvalidArgument, "%s: image is %dx%d, calibration says %dx%d", f.c_str(),
                             img[k].cols, img[k].rows, calib.width, calib.height);
    }
    Result<std::vector<Eigen::Vector3d>> pts = MeasureBoardCorners(
        calib, rect, {img[0].data, img[0].cols, img[0].rows, static_cast<int>(img[0].step)},
        {img[1].data, img[1].cols, img[1].rows, static_cast<int>(img[1].step)}, in.board);
    if (!pts.ok()) {
      res.dropped.push_back(s.left + ": " + pts.status().message());
      continue;
    }
    Result<RigidFit> fit = FitRigid(model, *pts);
    if (!fit.ok()) {
      res.dropped.push_back(s.left + ": " + fit.status().message());
      continue;
    }
    flange.push_back(s.base_from_flange);
    cam_board.push_back(fit->transform);
    // Fresh matrices each time: cv::Mat copies share their data.
    cv::Mat R1, t1, R2, t2;
    cv::eigen2cv(Eigen::Matrix3d(s.base_from_flange.linear()), R1);
    cv::eigen2cv(Eigen::Vector3d(s.base_from_flange.translation()), t1);
    cv::eigen2cv(Eigen::Matrix3d(fit->transform.linear()), R2);
    cv::eigen2cv(Eigen::Vector3d(fit->transform.translation()), t2);
    Rg.push_back(R1);
    tg.push_back(t1);
    Rt.push_back(R2);
    tt.push_back(t2);
  }
  res.stations_used = static_cast<int>(flange.size());
  if (res.stations_used < 3)
    return Status::Error(Code::kFailedPrecondition,
                         "hand-eye: only %d usable stations of %zu, need at least 3", res.stations_used,
                         in.stations.size());
  const std::pair<const char*, cv::HandEyeCalibrationMethod> methods[] = {
      {"tsai", cv::CALIB_HAND_EYE_TSAI},
      {"park", cv::CALIB_HAND_EYE_PARK},
      {"horaud", cv::CALIB_HAND_EYE_HORAUD},
      {"andreff", cv::CALIB_HAND_EYE_ANDREFF},
      {"daniilidis", cv::CALIB_HAND_EYE_DANIILIDIS}};
  double best = 1e300;
  for (const auto& [name, method] : methods) {
    cv::Mat R, t;
    try {
      cv::calibrateHandEye(Rg, tg, Rt, tt, R, t, method);
    } catch (const cv::Exception&) {
      continue;
    }
    Eigen::Matrix3d Re;
    Eigen::Vector3d te;
    cv::cv2eigen(R, Re);
    cv::cv2eigen(t, te);
    if (!Re.allFinite() || !te.allFinite()) continue;
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.linear() = Re;
    X.translation() = te;
    // Residual: the fixed board's corners seen from every station should land
    // on the same base-frame points.
    std::vector<Eigen::Vector3d> mean(model.size(), Eigen::Vector3d::Zero());
    for (std::size_t i = 0; i < flange.size(); ++i)
      for (std::size_t k = 0; k < model.size(); ++k)
        mean[k] += flange[i] * X * cam_board[i] * model[k] / flange.size();
    double s2 = 0;
    for (std::size_t i = 0; i < flange.size(); ++i)
      for (std::size_t k = 0; k < model.size(); ++k)
        s2 += (flange[i] * X * cam_board[i] * model[k] - mean[k]).squaredNorm();
    const double rms = std::sqrt(s2 / (flange.size() * model.size()));
    res.residual_mm.emplace_back(name, rms);
    if (rms < best) {
      best = rms;
      res.flange_from_cam = X;
      res.method = name;
      Result<RigidFit> board = FitRigid(model, mean);
      if (board.ok()) res.base_from_board = board->transform;
    }
  }
  if (res.method.empty()) return Status::Error(Code::kInternal, "hand-eye: no method gave a solution");
  return res;
}

Result<HandEyeSimResult> RunHandEyeSimulation(const sim::RigConfig& rig_in, const StereoCalibration& calib,
                                              const HandEyeSimOptions& o, const std::string& dir) {
  SH_TRY(MakeDirectory(dir));
  sim::RigConfig rig = rig_in;
  const BoardSpec& b = o.board;
  // The fixed board lies on the table, centred 700 mm in front of the robot.
  Eigen::Isometry3d base_board = Eigen::Isometry3d::Identity();
  base_board.translation() =
      Eigen::Vector3d(700 - 0.5 * (b.cols - 1) * b.square_mm, 150 - 0.5 * (b.rows - 1) * b.square_mm, 0);
  const Eigen::Vector3d centre =
      base_board * Eigen::Vector3d(0.5 * (b.cols - 1) * b.square_mm, 0.5 * (b.rows - 1) * b.square_mm, 0);
  Lcg rng(o.seed);
  auto uni = [&]() { return rng.Uniform(); };
  auto gauss = [&]() { return rng.Gaussian(); };
  // A head pose looking at the board centre from `dist`, tilted and rolled.
  auto head_pose = [&](double tilt_deg, double dist) {
    const double k = M_PI / 180;
    const double az = M_PI * uni(), tilt = tilt_deg * k * (0.4 + 0.6 * std::abs(uni()));
    const Eigen::Vector3d view =
        -Eigen::Vector3d(std::sin(tilt) * std::cos(az), std::sin(tilt) * std::sin(az), std::cos(tilt));
    const Eigen::Vector3d pos = centre - dist * view;
    Eigen::Vector3d x = view.cross(Eigen::Vector3d::UnitY());
    if (x.norm() < 1e-6) x = Eigen::Vector3d::UnitX();
    x.normalize();
    Eigen::Matrix3d R;
    R.col(2) = view;
    R.col(0) = x;
    R.col(1) = view.cross(x);
    R = R * Eigen::AngleAxisd(30 * k * uni(), Eigen::Vector3d::UnitZ()).toRotationMatrix();
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = R;
    T.translation() = pos;
    return T;
  };
  auto noisy = [&](const Eigen::Isometry3d& T) {
    Eigen::Isometry3d n = T;
    const Eigen::Vector3d axis = Eigen::Vector3d(gauss(), gauss(), gauss());
    n.linear() =
        T.linear() *
        Eigen::AngleAxisd(o.rotation_noise_deg * M_PI / 180 * axis.norm() / std::sqrt(3.0), axis.normalized())
            .toRotationMatrix();
    n.translation() += o.position_noise_mm * Eigen::Vector3d(gauss(), gauss(), gauss());
    return n;
  };
  sim::SimHead head;
  Image<std::uint8_t> l, r;
  HandEyeInput input;
  input.board = b;
  for (int i = 0; i < o.stations; ++i) {
    const Eigen::Isometry3d base_head = head_pose(30, 560 + 80 * uni());
    rig.robot_from_head = base_head;
    SH_TRY(RenderBoard(head, rig, base_board, b, &l, &r).WithContext("station %d: ", i + 1));
    char ln[64], rn[64];
    std::snprintf(ln, sizeof ln, "station%02d_left.png", i + 1);
    std::snprintf(rn, sizeof rn, "station%02d_right.png", i + 1);
    SH_TRY(WriteGrayPng(dir + "/" + ln, l.view()));
    SH_TRY(WriteGrayPng(dir + "/" + rn, r.view()));
    input.stations.push_back(
        {dir + "/" + ln, dir + "/" + rn, noisy(base_head * rig.flange_from_head.inverse())});
  }
  SH_TRY(SaveStations(dir + "/stations.yaml", input));
  SH_ASSIGN_OR_RETURN(const HandEyeInput loaded, LoadStations(dir + "/stations.yaml"));
  HandEyeSimResult res;
  SH_ASSIGN_OR_RETURN(res.solve, SolveHandEye(loaded, calib));
  const Eigen::Isometry3d truth = rig.flange_from_head * rig.head_from_left;
  res.translation_error_mm = (res.solve.flange_from_cam.translation() - truth.translation()).norm();
  res.rotation_error_deg =
      Eigen::AngleAxisd(Eigen::Matrix3d(res.solve.flange_from_cam.linear() * truth.linear().transpose()))
          .angle() *
      180 / M_PI;
  // Targets: the board's corners measured from new robot poses, reported in
  // the base frame through the (noisy) flange pose and T_flange_cam.
  SH_ASSIGN_OR_RETURN(const Rectification rect, ComputeRectification(calib, 0.0));
  std::vector<Eigen::Vector3d> measured, truth_pts;
  const std::vector<Eigen::Vector3d> model = BoardModel(b);
  for (int i = 0; i < 6; ++i) {
    const Eigen::Isometry3d base_head = head_pose(25, 570 + 60 * uni());
    rig.robot_from_head = base_head;
    SH_TRY(RenderBoard(head, rig, base_board, b, &l, &r));
    SH_ASSIGN_OR_RETURN(std::vector<Eigen::Vector3d> cam,
                        MeasureBoardCorners(calib, rect, l.view(), r.view(), b));
    const Eigen::Isometry3d base_cam =
        noisy(base_head * rig.flange_from_head.inverse()) * res.solve.flange_from_cam;
    std::vector<Eigen::Vector3d> truth_left;
    const Eigen::Isometry3d left_from_base = (base_head * rig.head_from_left).inverse();
    for (const Eigen::Vector3d& q : model) truth_left.push_back(left_from_base * base_board * q);
    MatchNearest(cam, &truth_left);
    for (std::size_t k = 0; k < cam.size(); ++k) {
      measured.push_back(base_cam * cam[k]);
      truth_pts.push_back(left_from_base.inverse() * truth_left[k]);
    }
  }
  res.targets = Errors(measured, truth_pts);
  return res;
}

}  // namespace seamhead::tools
