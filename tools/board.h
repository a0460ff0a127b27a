// The chessboard target of the calibration tools: its inner-corner model in
// the board frame (origin at the first inner corner, x along a row of
// corners, y along a column, z the plane normal; mm) and the simulated
// printed board that the simulator renders.
#pragma once

#include <Eigen/Geometry>
#include <vector>

#include "hal/sim/scene.h"

namespace seamhead::tools {

struct BoardSpec {
  int cols = 9, rows = 6;  // inner corners
  double square_mm = 25.0;
};

// Inner corners in the board frame, row by row.
std::vector<Eigen::Vector3d> BoardModel(const BoardSpec& board);
// Robot-frame position of inner corner (col, row) of a board at `robot_from_board`.
Eigen::Vector3d BoardCorner(const Eigen::Isometry3d& robot_from_board, const BoardSpec& board, int col, int row);
// Board frame -> frame at the centre of the printed board.
Eigen::Isometry3d BoardCentre(const BoardSpec& board);
// The printed board as a scene plane: (cols+1) x (rows+1) squares with a
// square margin, white albedo `white`, dark squares `dark`, matte.
sim::Primitive BoardPlane(const Eigen::Isometry3d& robot_from_board, const BoardSpec& board, double white,
                          double dark);

}  // namespace seamhead::tools
