#include "tools/sim_calib.h"

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <cstring>

#include "firmware/config/config_files.h"
#include "firmware/targets/sim/sim_files.h"
#include "tools/calibration_files.h"
#include "tools/image_files.h"
#include "algo/stereo_rectify.h"
#include "firmware/targets/sim/sim_target.h"
#include "hal/sim/sim_head.h"
#include "tools/cv_image.h"

namespace seamhead::tools {

Eigen::Isometry3d RandomBoardPose(const sim::RigConfig& rig, const BoardSpec& b, double near_mm,
                                  double far_mm, double max_tilt_deg, Lcg* st) {
  const double z = 0.5 * (near_mm + far_mm) + 0.5 * (far_mm - near_mm) * st->Uniform();
  const double half_w = 0.5 * rig.left.width / rig.left.fx * z,
               half_h = 0.5 * rig.left.height / rig.left.fy * z;
  const double bw = (b.cols + 1) * b.square_mm, bh = (b.rows + 1) * b.square_mm;
  const double x = 0.8 * std::max(0.0, half_w - 0.6 * bw - 40) * st->Uniform();
  const double y = 0.8 * std::max(0.0, half_h - 0.6 * bh) * st->Uniform();
  const double k = M_PI / 180;
  Eigen::Isometry3d centre = Eigen::Isometry3d::Identity();
  centre.linear() = (Eigen::AngleAxisd(0.6 * max_tilt_deg * k * st->Uniform(), Eigen::Vector3d::UnitZ()) *
                     Eigen::AngleAxisd(max_tilt_deg * k * st->Uniform(), Eigen::Vector3d::UnitY()) *
                     Eigen::AngleAxisd(max_tilt_deg * k * st->Uniform(), Eigen::Vector3d::UnitX()))
                        .toRotationMatrix();
  centre.translation() = Eigen::Vector3d(x, y, z);
  return centre * BoardCentre(b).inverse();  // head frame <- first inner corner
}

Status RenderBoard(sim::SimHead& head, const sim::RigConfig& rig, const Eigen::Isometry3d& robot_from_board,
                   const BoardSpec& b, Image<std::uint8_t>* left, Image<std::uint8_t>* right) {
  // White squares stay below saturation at the nearest pose.
  sim::Scene scene;
  SH_TRY(scene.Add(BoardPlane(robot_from_board, b, 0.38, 0.04)));
  SH_TRY(head.Configure(rig, scene));
  Image<std::uint8_t> white;
  white.Allocate(rig.projector.width, rig.projector.height);
  white.Fill(255);
  const Gray8 pat = white.view();
  SH_TRY(head.projector().LoadPatterns({&pat, 1}));
  SH_TRY(head.projector().Select(hal::Illumination::kUniform));
  left->Allocate(rig.left.width, rig.left.height);
  right->Allocate(rig.left.width, rig.left.height);
  hal::SteadyClock clock;
  SH_TRY(head.camera().Start());
  SH_TRY(head.camera_trigger().Pulse(clock, 100));
  Result<hal::StereoFrame> frame = head.camera().Acquire(clock.DeadlineIn(100));
  if (frame.ok()) {
    for (int y = 0; y < rig.left.height; ++y) {
      std::memcpy(left->view().row(y), frame->left.row(y), rig.left.width);
      std::memcpy(right->view().row(y), frame->right.row(y), rig.left.width);
    }
    SH_TRY(head.camera().Release(*frame));
  }
  SH_TRY(head.camera().Stop());
  return frame.status();
}

Result<ChainResult> RunRegistrationChain(const sim::RigConfig& rig, const StereoCalibration& calib,
                                         const ChainOptions& o, const std::string& dir) {
  SH_TRY(MakeDirectory(dir));
  SH_ASSIGN_OR_RETURN(const Rectification rect, ComputeRectification(calib, 0.0));
  const Eigen::Isometry3d robot_from_left = rig.robot_from_head * rig.head_from_left;
  sim::SimHead head;
  Image<std::uint8_t> l, r;
  Lcg pose_rng(o.seed);
  Lcg noise(o.seed * 2654435761u + 1u);  // the robot's touch-probe noise
  Lcg* st = &pose_rng;
  auto gauss = [&]() { return noise.Gaussian(); };
  // Measures one board: corners in the left camera frame, in (col, row) order.
  auto measure = [&](const Eigen::Isometry3d& robot_from_board, std::vector<Eigen::Vector3d>* cam,
                     std::vector<Eigen::Vector3d>* truth) -> Status {
    SH_TRY(RenderBoard(head, rig, robot_from_board, o.board, &l, &r));
    SH_ASSIGN_OR_RETURN(std::vector<Eigen::Vector3d> m,
                        MeasureBoardCorners(calib, rect, l.view(), r.view(), o.board));
    truth->clear();
    for (int row = 0; row < o.board.rows; ++row)
      for (int col = 0; col < o.board.cols; ++col)
        truth->push_back(BoardCorner(robot_from_board, o.board, col, row));
    // Pair each measured corner with its true corner (nearest in the true
    // left camera frame; corners are a square apart, errors a fraction of a mm).
    std::vector<Eigen::Vector3d> truth_left;
    for (const Eigen::Vector3d& p : *truth) truth_left.push_back(robot_from_left.inverse() * p);
    MatchNearest(m, &truth_left);
    for (Eigen::Vector3d& p : truth_left) p = robot_from_left * p;
    *truth = truth_left;
    *cam = m;
    return Status::Ok();
  };
  ChainResult res;
  std::vector<PointPair> pairs;
  std::FILE* csv = std::fopen((dir + "/points.csv").c_str(), "w");
  if (!csv) return Status::Error(Code::kUnavailable, "%s/points.csv: cannot write", dir.c_str());
  std::fprintf(
      csv,
      "# x_cam,y_cam,z_cam,x_robot,y_robot,z_robot (mm): head-measured board corners and the robot's\n"
      "# touch measurements of the same corners (simulated, sigma %.3f mm per axis)\n",
      o.robot_noise_mm);
  int line = 2;
  for (int i = 0; i < o.register_poses; ++i) {
    const Eigen::Isometry3d board = rig.robot_from_head * RandomBoardPose(rig, o.board, 520, 680, 25, st);
    std::vector<Eigen::Vector3d> cam, truth;
    if (Status s = measure(board, &cam, &truth); !s.ok())
      return s.WithContext("registration pose %d: ", i + 1);
    const int c = o.board.cols - 1, rr = o.board.rows - 1;
    for (int idx : {0, c, rr * o.board.cols, rr * o.board.cols + c, (rr / 2) * o.board.cols + c / 2}) {
      const Eigen::Vector3d touched =
          truth[idx] + o.robot_noise_mm * Eigen::Vector3d(gauss(), gauss(), gauss());
      pairs.push_back({cam[idx], touched, ++line});
      std::fprintf(csv, "%.4f,%.4f,%.4f,%.4f,%.4f,%.4f\n", cam[idx].x(), cam[idx].y(), cam[idx].z(),
                   touched.x(), touched.y(), touched.z());
    }
  }
  std::fclose(csv);
  SH_ASSIGN_OR_RETURN(res.registration, RegisterPoints(pairs));
  std::vector<Eigen::Vector3d> measured_all, truth_all;
  for (int i = 0; i < o.check_poses; ++i) {
    const Eigen::Isometry3d board = rig.robot_from_head * RandomBoardPose(rig, o.board, 500, 700, 30, st);
    std::vector<Eigen::Vector3d> cam, truth;
    if (Status s = measure(board, &cam, &truth); !s.ok()) return s.WithContext("target pose %d: ", i + 1);
    for (std::size_t k = 0; k < cam.size(); ++k) {
      measured_all.push_back(res.registration.robot_from_cam * cam[k]);
      truth_all.push_back(truth[k]);
    }
  }
  res.targets = Errors(measured_all, truth_all);
  res.target_count = static_cast<int>(measured_all.size());

  // The same kind of targets measured by full scans: the board (printed in
  // grey and white so the patterns stay visible on it) on a matte table, the
  // corners found in the rectified uniform image and located in 3-D through
  // the scan's own disparity map.
  std::vector<Eigen::Vector3d> scan_measured, scan_truth;
  for (int i = 0; i < o.scan_poses; ++i) {
    const Eigen::Isometry3d board_pose =
        rig.robot_from_head * RandomBoardPose(rig, o.board, 540, 660, 20, st);
    const sim::Primitive board = BoardPlane(board_pose, o.board, 0.40, 0.14);
    sim::Primitive table;
    table.type = sim::Primitive::Type::kPlane;
    table.pose.translation() = Eigen::Vector3d(0, 0, -120);
    table.material.albedo = 0.3;
    table.material.specular = 0.05;
    sim::Scene scene;
    SH_TRY(scene.Add(board));
    SH_TRY(scene.Add(table));
    StereoCalibration c = calib;
    c.robot_from_cam = res.registration.robot_from_cam.matrix();
    fw::ScanConfig sc = o.scan;
    // Boards at 540..660 mm, tilted. No wider: 480..760 mm searched 194
    // disparities, beyond the 180 px after which the default saw-tooth
    // repeats on this rig (CheckPatternAlias).
    sc.near_mm = 500;
    sc.far_mm = 740;
    auto sys = std::make_unique<fw::SimTarget>();
    SH_TRY(sys->Configure(rig, scene, sc, &c).WithContext("scan pose %d: ", i + 1));
    fw::ScanReport rep;
    SH_TRY(sys->engine().Scan(&rep).WithContext("scan pose %d: ", i + 1));
    const fw::ScanEngine& e = sys->engine();
    const int uni = e.plan().Find(hal::Illumination::kUniform);
    if (uni < 0)
      return Status::Error(Code::kInvalidArgument, "scan targets need a uniform frame in the plan");
    const Gray8 g = e.rectified(uni, 0);
    const cv::Mat img = AsMat(g);
    std::vector<cv::Point2f> corners;
    if (!FindBoardCorners(img, o.board, &corners))
      return Status::Error(Code::kNotFound, "scan pose %d: board not found in the rectified uniform image",
                           i + 1);
    const ImageView<const float> disp = e.disparity();
    const Rectification& rect_s = e.rectification();
    std::vector<Eigen::Vector3d> cam_pts;
    for (const cv::Point2f& q : corners) {
      const int x0 = static_cast<int>(std::floor(q.x)), y0 = static_cast<int>(std::floor(q.y));
      if (x0 < 0 || y0 < 0 || x0 + 1 >= disp.width || y0 + 1 >= disp.height) continue;
      const float d00 = disp.at(x0, y0), d10 = disp.at(x0 + 1, y0), d01 = disp.at(x0, y0 + 1),
                  d11 = disp.at(x0 + 1, y0 + 1);
      if (!IsValidDisparity(d00) || !IsValidDisparity(d10) || !IsValidDisparity(d01) ||
          !IsValidDisparity(d11))
        continue;
      const double ax = q.x - x0, ay = q.y - y0;
      const double d = (1 - ay) * ((1 - ax) * d00 + ax * d10) + ay * ((1 - ax) * d01 + ax * d11);
      const Eigen::Vector4d h = rect_s.Q * Eigen::Vector4d(q.x, q.y, d, 1.0);
      cam_pts.push_back(rect_s.R1.transpose() * (h.head<3>() / h.w()));
    }
    std::vector<Eigen::Vector3d> truth_left;
    for (int row = 0; row < o.board.rows; ++row)
      for (int col = 0; col < o.board.cols; ++col)
        truth_left.push_back(robot_from_left.inverse() * BoardCorner(board_pose, o.board, col, row));
    MatchNearest(cam_pts, &truth_left);
    for (std::size_t k = 0; k < cam_pts.size(); ++k) {
      scan_measured.push_back(res.registration.robot_from_cam * cam_pts[k]);
      scan_truth.push_back(robot_from_left * truth_left[k]);
    }
  }
  res.scan_targets = Errors(scan_measured, scan_truth);
  res.scan_target_count = static_cast<int>(scan_measured.size());
  return res;
}

Status RenderCalibrationImages(const sim::RigConfig& rig, const SimCalibOptions& o, const std::string& dir) {
  if (o.poses < 3 || o.poses > 100)
    return Status::Error(Code::kOutOfRange, "--poses %d: must be 3..100", o.poses);
  SH_TRY(MakeDirectory(dir));
  const StereoCalibration truth = sim::TrueCalibration(rig);
  SH_TRY(SaveCalibration(dir + "/truth.yaml", truth, nullptr));
  std::FILE* poses = std::fopen((dir + "/board_poses.yaml").c_str(), "w");
  if (!poses) return Status::Error(Code::kUnavailable, "%s/board_poses.yaml: cannot write", dir.c_str());
  std::fprintf(poses,
               "# board frame -> robot frame per image (origin at the first inner corner, x along the\n"
               "# rows of corners, y along the columns, z the plane normal), 4x4 row-major, mm\nposes:\n");

  Lcg state(o.seed);
  sim::SimHead head;
  Image<std::uint8_t> l, r;
  for (int i = 0; i < o.poses; ++i) {
    // 470..730 mm away, spread over the common field of view, tilted up to 35 degrees.
    const Eigen::Isometry3d head_board = RandomBoardPose(rig, o.board, 470, 730, 35, &state);
    const Eigen::Isometry3d robot_board = rig.robot_from_head * head_board;
    SH_TRY(RenderBoard(head, rig, robot_board, o.board, &l, &r).WithContext("pose %d: ", i + 1));
    char name[64];
    for (int cam = 0; cam < 2; ++cam) {
      std::snprintf(name, sizeof name, "%s%02d.png", cam == 0 ? "left" : "right", i + 1);
      SH_TRY(WriteGrayPng(dir + "/" + name, (cam == 0 ? l : r).view()));
    }
    const Eigen::Matrix4d M = robot_board.matrix();
    std::fprintf(poses, "  - [");
    for (int a = 0; a < 16; ++a) std::fprintf(poses, "%.9g%s", M(a / 4, a % 4), a == 15 ? "]\n" : ", ");
    std::fprintf(stderr, "[sim-calib] pose %2d/%d: board at %.0f mm\n", i + 1, o.poses, head_board.translation().z());
  }
  std::fclose(poses);
  return Status::Ok();
}

CalibrationErrors CompareCalibration(const StereoCalibration& e, const StereoCalibration& t) {
  CalibrationErrors r;
  const CameraModel* em[2] = {&e.left, &e.right};
  const CameraModel* tm[2] = {&t.left, &t.right};
  for (int k = 0; k < 2; ++k) {
    r.focal_percent = std::max({r.focal_percent, 100 * std::abs(em[k]->fx - tm[k]->fx) / tm[k]->fx,
                                100 * std::abs(em[k]->fy - tm[k]->fy) / tm[k]->fy});
    r.principal_px = std::max(r.principal_px, std::hypot(em[k]->cx - tm[k]->cx, em[k]->cy - tm[k]->cy));
  }
  r.baseline_mm = std::abs(e.T.norm() - t.T.norm());
  r.translation_mm = (e.T - t.T).norm();
  const Eigen::AngleAxisd aa(Eigen::Matrix3d(e.R * t.R.transpose()));
  r.rotation_deg = std::abs(aa.angle()) * 180 / M_PI;
  return r;
}

}  // namespace seamhead::tools
