// Stereo calibration as OpenCV's stereoCalibrate gives it, the rectification
// computed from it, and the head's mounting in the robot frame. mm, px.
#pragma once

#include <Eigen/Core>

#include "algo/camera_model.h"

namespace seamhead {

struct StereoCalibration {
  int width = 0, height = 0;                                     // image size, px
  CameraModel left, right;                                       // M1 D1, M2 D2
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();               // x_right = R * x_left + T
  Eigen::Vector3d T = Eigen::Vector3d::Zero();                   // mm
  Eigen::Matrix4d robot_from_cam = Eigen::Matrix4d::Identity();  // T_robot_cam: left cam mm -> robot mm
  // Head carried by the robot: T_flange_cam maps left-camera mm to flange mm
  // (hand-eye). With a flange pose T_robot_flange, T_robot_cam = T_robot_flange * T_flange_cam.
  bool has_flange_from_cam = false;
  Eigen::Matrix4d flange_from_cam = Eigen::Matrix4d::Identity();
};

struct Rectification {
  Eigen::Matrix3d R1 = Eigen::Matrix3d::Identity(), R2 = Eigen::Matrix3d::Identity();
  Eigen::Matrix<double, 3, 4> P1 = Eigen::Matrix<double, 3, 4>::Zero();
  Eigen::Matrix<double, 3, 4> P2 = Eigen::Matrix<double, 3, 4>::Zero();
  Eigen::Matrix4d Q = Eigen::Matrix4d::Identity();

  double focal() const { return P1(0, 0); }
  double baseline() const { return -P2(0, 3) / P2(0, 0); }  // mm
  // Disparity (x_left - x_right) of a point at depth z (rectified frame, mm).
  double DisparityAt(double z_mm) const { return focal() * baseline() / z_mm + P1(0, 2) - P2(0, 2); }
};

}  // namespace seamhead
