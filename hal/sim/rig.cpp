#include "hal/sim/rig.h"

namespace seamhead::sim {

StereoCalibration TrueCalibration(const RigConfig& rig) {
  StereoCalibration c;
  c.width = rig.left.width;
  c.height = rig.left.height;
  c.left = rig.left;
  c.right = rig.right;
  const Eigen::Isometry3d right_from_left = rig.head_from_right.inverse() * rig.head_from_left;
  c.R = right_from_left.linear();
  c.T = right_from_left.translation();
  c.robot_from_cam = (rig.robot_from_head * rig.head_from_left).matrix();
  return c;
}

}  // namespace seamhead::sim
