// Host tool: renders a chessboard in many poses through the simulated rig
// (same optics, noise, blur as scans) for calibrating it, and compares a
// calibration with the rig's truth.
#pragma once

#include <string>

#include "algo/calibration.h"
#include "algo/random.h"
#include "tools/calibrate.h"
#include "tools/registration.h"
#include "firmware/engine/scan_config.h"
#include "hal/sim/rig.h"
#include "hal/sim/sim_head.h"

namespace seamhead::tools {

struct SimCalibOptions {
  int poses = 20;               // 15..25 is the recommended range
  BoardSpec board{9, 6, 30.0};  // inner corners, square mm
  unsigned seed = 7;
};

// Writes leftNN.png / rightNN.png, truth.yaml (the rig's true calibration)
// and board_poses.yaml (board frame in the robot frame per image).
Status RenderCalibrationImages(const sim::RigConfig& rig, const SimCalibOptions& options,
                               const std::string& dir);

// Renders a printed chessboard whose first inner corner frame is
// `robot_from_board` (x along columns, y along rows, mm) under uniform
// projector light; fills left/right (rig-sized). `head` is reconfigured.
Status RenderBoard(sim::SimHead& head, const sim::RigConfig& rig, const Eigen::Isometry3d& robot_from_board,
                   const BoardSpec& board, Image<std::uint8_t>* left, Image<std::uint8_t>* right);
// A random board pose in front of the head (head frame), distance near..far mm.
Eigen::Isometry3d RandomBoardPose(const sim::RigConfig& rig, const BoardSpec& board, double near_mm,
                                  double far_mm, double max_tilt_deg, Lcg* rng);

struct ChainOptions {
  int register_poses = 6;        // boards whose 4 outer corners and centre the robot touches
  int check_poses = 6;           // boards whose every corner is a target
  double robot_noise_mm = 0.05;  // sigma per axis of the robot's touch measurement
  BoardSpec board{9, 6, 30.0};
  unsigned seed = 11;
  int scan_poses = 3;  // boards also measured by full spacetime scans (0: skip)
  fw::ScanConfig scan;  // configuration of those scans
};
struct ChainResult {
  Registration registration;
  AxisErrors targets;  // corners triangulated from the uniform images, robot frame
  int target_count = 0;
  AxisErrors scan_targets;  // corners located in the scan's disparity map, robot frame
  int scan_target_count = 0;
};
// Calibrated head -> registration from touched points -> targets measured in
// the robot frame, all against the simulator's truth. Writes points.csv.
Result<ChainResult> RunRegistrationChain(const sim::RigConfig& rig, const StereoCalibration& calib,
                                         const ChainOptions& options, const std::string& dir);

struct CalibrationErrors {
  double focal_percent = 0;   // max |f - f_true| / f_true over fx, fy of both cameras
  double principal_px = 0;    // max principal point distance
  double baseline_mm = 0;     // | |T| - |T_true| |
  double translation_mm = 0;  // |T - T_true|
  double rotation_deg = 0;    // angle of R * R_true^T
};
CalibrationErrors CompareCalibration(const StereoCalibration& estimate, const StereoCalibration& truth);

}  // namespace seamhead::tools
