// Host tools: registering a fixed head to the robot from point pairs, and
// measuring chessboard corners as 3-D targets with the calibrated head.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "algo/calibration.h"
#include "algo/core/image.h"
#include "algo/core/status.h"
#include "tools/calibrate.h"

namespace seamhead::tools {

struct PointPair {
  Eigen::Vector3d cam, robot;  // mm: the head's measurement (left camera frame), the robot's (base frame)
  int line = 0;                // line in the CSV file
};

// CSV: x_cam,y_cam,z_cam,x_robot,y_robot,z_robot per line (mm); '#' comments,
// blank lines and one header line are allowed.
Result<std::vector<PointPair>> ReadPointPairs(const std::string& path);

struct AxisErrors {
  Eigen::Vector3d mean_abs = Eigen::Vector3d::Zero();  // per-axis mean |error|, mm
  Eigen::Vector3d max_abs = Eigen::Vector3d::Zero();   // per-axis max |error|, mm
  int count = 0;
};
AxisErrors Errors(const std::vector<Eigen::Vector3d>& measured, const std::vector<Eigen::Vector3d>& truth);
// Reorders `truth` so that truth[i] is the point nearest to measured[i].
void MatchNearest(const std::vector<Eigen::Vector3d>& measured, std::vector<Eigen::Vector3d>* truth);

struct Registration {
  Eigen::Isometry3d robot_from_cam = Eigen::Isometry3d::Identity();
  double rms_mm = 0;
  std::vector<int> rejected_lines;  // pairs dropped for their residual
  AxisErrors held_out;              // leave-one-out errors of the kept pairs
};

// Kabsch fit, then drops the pair with the worst leave-one-out residual
// while that residual exceeds max(reject_mm, 4 x the RMS residual of the
// other pairs under a fit without it) and more than 4 pairs remain.
Result<Registration> RegisterPoints(const std::vector<PointPair>& pairs, double reject_mm = 1.0);

// Inner corners of a chessboard seen in a raw stereo pair, triangulated in
// the left camera frame (mm), row by row in the board frame: x along the
// `cols` direction, y along the rows, z toward the camera, corner 0 the one
// whose diagonally outside square is dark.
Result<std::vector<Eigen::Vector3d>> MeasureBoardCorners(const StereoCalibration& calib,
                                                         const Rectification& rect, Gray8 left, Gray8 right,
                                                         const BoardSpec& board);

}  // namespace seamhead::tools
