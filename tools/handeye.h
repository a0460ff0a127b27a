// Host tool: hand-eye calibration of a head carried by the robot. From the
// robot's flange poses and the head's views of a fixed chessboard, solves
// T_flange_cam (cv::calibrateHandEye, every method; the one with the lowest
// residual is kept). Pose file format: docs/calibration.md.
#pragma once

#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "algo/calibration.h"
#include "tools/calibrate.h"
#include "tools/registration.h"
#include "hal/sim/rig.h"

namespace seamhead::tools {

struct Station {
  std::string left, right;                                             // images of the fixed board
  Eigen::Isometry3d base_from_flange = Eigen::Isometry3d::Identity();  // robot base <- flange, mm
};

struct HandEyeInput {
  BoardSpec board;
  std::vector<Station> stations;
};

// Reads the station file; image paths are relative to it.
Result<HandEyeInput> LoadStations(const std::string& path);
Status SaveStations(const std::string& path, const HandEyeInput& input);

struct HandEyeResult {
  Eigen::Isometry3d flange_from_cam = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d base_from_board = Eigen::Isometry3d::Identity();  // the fixed board, as a by-product
  std::string method;                                                 // the method kept
  std::vector<std::pair<std::string, double>>
      residual_mm;  // per method: RMS spread of the board corners in the base frame
  int stations_used = 0;
  std::vector<std::string> dropped;
};

Result<HandEyeResult> SolveHandEye(const HandEyeInput& input, const StereoCalibration& calib);

// Simulation: a robot carries the simulated head (rig.flange_from_head) to
// `stations` poses around a fixed board, with pose noise; writes the images
// and stations.yaml. Then solves hand-eye and measures the corners of a board
// at new poses in the robot base frame against the truth.
struct HandEyeSimOptions {
  int stations = 12;
  double position_noise_mm = 0.05;   // sigma of the robot's reported flange position
  double rotation_noise_deg = 0.01;  // sigma of its reported orientation
  BoardSpec board{9, 6, 30.0};
  unsigned seed = 5;
};
struct HandEyeSimResult {
  HandEyeResult solve;
  double translation_error_mm = 0, rotation_error_deg = 0;  // T_flange_cam against the truth
  AxisErrors targets;
};
Result<HandEyeSimResult> RunHandEyeSimulation(const sim::RigConfig& rig, const StereoCalibration& calib,
                                              const HandEyeSimOptions& options, const std::string& dir);

}  // namespace seamhead::tools
