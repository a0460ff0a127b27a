// Rigid-body geometry shared by the head and the host tools: rotation and
// rigid-transform checks, rotations from roll-pitch-yaw degrees and unit
// quaternions, and the robot flange pose a controller sends. mm, degrees.
#pragma once

#include <cmath>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "algo/calibration.h"
#include "algo/core/status.h"

namespace seamhead {

inline constexpr double kRadToDeg = 180.0 / M_PI;

// Orthonormal within `tolerance` (Frobenius norm of R R^T - I) and det > 0.
bool IsRotation(const Eigen::Matrix3d& R, double tolerance = 1e-6);
// A 4x4 rigid transform: rotation block, translation, last row 0 0 0 1.
bool IsRigid(const Eigen::Matrix4d& T, double tolerance = 1e-6);

// R = Rz(rz) * Ry(ry) * Rx(rx), angles in degrees (the "rotation_deg" and
// "rpy_deg" convention of every seamhead file).
Eigen::Matrix3d RotationFromRpyDeg(double rx_deg, double ry_deg, double rz_deg);

// The rotation of the quaternion (w, x, y, z); kInvalidArgument unless its
// norm is 1 within 1e-3 (it is then normalised).
Result<Eigen::Matrix3d> RotationFromQuaternion(double w, double x, double y, double z);

// Parses "x,y,z,qw,qx,qy,qz": a pose of the flange in the robot base frame
// (mm, unit quaternion base <- flange). The message quotes the text.
Result<Eigen::Isometry3d> ParseFlangePose(const char* text);

// A head carried by the robot at flange pose base_from_flange:
// T_robot_cam = base_from_flange * T_flange_cam (kFailedPrecondition when the
// calibration has no T_flange_cam).
Status ApplyFlangePose(const Eigen::Isometry3d& base_from_flange, StereoCalibration* calib);

}  // namespace seamhead
