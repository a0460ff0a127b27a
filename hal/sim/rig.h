// Description of a simulated sensor head: optics, poses, radiometry, noise.
// Frames: "head" is the mechanical frame of the sensor head (x toward the
// right camera, z forward, mm); the robot base frame is where scenes live.
#pragma once

#include <Eigen/Geometry>
#include <cmath>

#include "algo/calibration.h"
#include "algo/camera_model.h"

namespace seamhead::sim {

// Defocus grows a blur's sigma away from the focused distance:
// sigma(z) = sigma0 + defocus_px_mm * |1/z - 1/focus_mm| (px; z in mm along
// the optical axis). defocus_px_mm is about aperture (mm) x focal length (px)
// / 2.5; 0 = off (sigma0 everywhere).
struct Defocus {
  double focus_mm = 0;       // distance in focus; must be positive when defocus_px_mm > 0
  double defocus_px_mm = 0;  // px * mm
  bool on() const { return defocus_px_mm > 0; }
  double Sigma(double sigma0, double z_mm) const {
    return on() ? sigma0 + defocus_px_mm * std::abs(1.0 / z_mm - 1.0 / focus_mm) : sigma0;
  }
};

struct ProjectorModel {
  double fx = 1400, fy = 1400, cx = 640, cy = 400;
  int width = 1280, height = 800;
  double gamma = 2.2;          // output radiance = (value / 255)^gamma
  double blur_sigma_px = 0.8;  // defocus on the projected image, projector px
  double black_level = 0.004;  // radiance leaking at value 0 (DLP contrast ~250:1)
  Defocus defocus;             // z: depth of the surface point in the projector frame
};

struct Radiometry {
  double gain_dn = 420;            // DN for albedo 1, normal incidence, full white, at ref distance
  double reference_mm = 600;       // distance at which gain_dn holds (inverse square falloff)
  double ambient = 0.04;           // ambient irradiance, fraction of full projector white
  double dark_dn = 3;              // black level offset, DN
  double read_noise_dn = 1.6;      // sigma, DN
  double electrons_per_dn = 20;    // shot noise: var(DN) = signal / electrons_per_dn
  double blur_sigma_px = 0.8;      // camera defocus + optics, px
  Defocus defocus;                 // camera: z = the pixel's depth in the camera frame
  double frame_period_ms = 8.333;  // one 8-bit pattern (120 Hz)
};

// Distortion a real lens has beyond the 5-coefficient model (algo/camera_model.h),
// added to it in normalized coordinates (x, y), r^2 = x^2 + y^2:
//   x_d += x k4 r^8 + s1 r^2 + s2 r^4,   y_d += y k4 r^8 + s3 r^2 + s4 r^4
// k4 is the radial term after k3 (not OpenCV's rational k4); s1..s4 are
// OpenCV's thin-prism coefficients.
struct ExtraDistortion {
  double k4 = 0;
  double s1 = 0, s2 = 0, s3 = 0, s4 = 0;
  bool any() const { return k4 != 0 || s1 != 0 || s2 != 0 || s3 != 0 || s4 != 0; }
};

// A simulated camera's true lens: its 5-coefficient model plus the extra terms.
// With no extra terms Project and Ray are the model's own, bit for bit.
struct TrueLens {
  CameraModel model;
  ExtraDistortion extra;

  // Ideal normalized -> distorted normalized coordinates.
  Eigen::Vector2d Distort(const Eigen::Vector2d& xn) const;
  // Camera-frame point (mm) -> distorted pixel. z must be > 0.
  Eigen::Vector2d Project(const Eigen::Vector3d& p) const;
  // Distorted pixel -> unit-z ray (x, y, 1) in the camera frame (Newton; |residual| < 1e-12).
  Eigen::Vector3d Ray(const Eigen::Vector2d& pixel) const;
};

struct RigConfig {
  CameraModel left, right;
  ExtraDistortion left_extra, right_extra;  // the true lenses' terms beyond left / right
  ProjectorModel projector;
  Eigen::Isometry3d head_from_left = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d head_from_right = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d head_from_projector = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d robot_from_head = Eigen::Isometry3d::Identity();
  // When the head rides on a robot: its frame in the flange frame (truth for hand-eye).
  Eigen::Isometry3d flange_from_head = Eigen::Isometry3d::Identity();
  Radiometry radiometry;
  unsigned noise_seed = 1;

  TrueLens lens(int camera) const {
    return camera == 0 ? TrueLens{left, left_extra} : TrueLens{right, right_extra};
  }
};

// The 5-coefficient model nearest to a true lens: k1 k2 p1 p2 k3 by linear
// least squares on the distorted pixel positions of a grid over the image
// (every 8 px), fx fy cx cy kept. rms_px (optional): the RMS of the 2-D
// residual over the grid. Without extra terms: the lens's own model, rms 0.
CameraModel FitBrownModel(const TrueLens& lens, double* rms_px = nullptr);

// The calibration a perfect calibration of the rig would give: exact poses,
// and for each camera the 5-coefficient model nearest to its true lens
// (FitBrownModel), so a lens with extra terms leaves a residual, as a real one does.
StereoCalibration TrueCalibration(const RigConfig& rig);

}  // namespace seamhead::sim
