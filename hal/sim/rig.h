// Description of a simulated sensor head: optics, poses, radiometry, noise.
// Frames: "head" is the mechanical frame of the sensor head (x toward the
// right camera, z forward, mm); the robot base frame is where scenes live.
#pragma once

#include <Eigen/Geometry>

#include "algo/calibration.h"
#include "algo/camera_model.h"

namespace seamhead::sim {

struct ProjectorModel {
  double fx = 1400, fy = 1400, cx = 640, cy = 400;
  int width = 1280, height = 800;
  double gamma = 2.2;          // output radiance = (value / 255)^gamma
  double blur_sigma_px = 0.8;  // defocus on the projected image, projector px
  double black_level = 0.004;  // radiance leaking at value 0 (DLP contrast ~250:1)
};

struct Radiometry {
  double gain_dn = 420;            // DN for albedo 1, normal incidence, full white, at ref distance
  double reference_mm = 600;       // distance at which gain_dn holds (inverse square falloff)
  double ambient = 0.04;           // ambient irradiance, fraction of full projector white
  double dark_dn = 3;              // black level offset, DN
  double read_noise_dn = 1.6;      // sigma, DN
  double electrons_per_dn = 20;    // shot noise: var(DN) = signal / electrons_per_dn
  double blur_sigma_px = 0.8;      // camera defocus + optics, px
  double frame_period_ms = 8.333;  // one 8-bit pattern (120 Hz)
};

struct RigConfig {
  CameraModel left, right;
  ProjectorModel projector;
  Eigen::Isometry3d head_from_left = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d head_from_right = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d head_from_projector = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d robot_from_head = Eigen::Isometry3d::Identity();
  // When the head rides on a robot: its frame in the flange frame (truth for hand-eye).
  Eigen::Isometry3d flange_from_head = Eigen::Isometry3d::Identity();
  Radiometry radiometry;
  unsigned noise_seed = 1;
};

// The calibration a perfect calibration of the rig would give.
StereoCalibration TrueCalibration(const RigConfig& rig);

}  // namespace seamhead::sim
