#include "tools/board.h"

namespace seamhead::tools {

std::vector<Eigen::Vector3d> BoardModel(const BoardSpec& b) {
  std::vector<Eigen::Vector3d> m;
  for (int r = 0; r < b.rows; ++r)
    for (int c = 0; c < b.cols; ++c) m.emplace_back(c * b.square_mm, r * b.square_mm, 0);
  return m;
}

Eigen::Vector3d BoardCorner(const Eigen::Isometry3d& robot_from_board, const BoardSpec& b, int col, int row) {
  return robot_from_board * Eigen::Vector3d(col * b.square_mm, row * b.square_mm, 0);
}

Eigen::Isometry3d BoardCentre(const BoardSpec& b) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translation() = Eigen::Vector3d(0.5 * (b.cols - 1) * b.square_mm, 0.5 * (b.rows - 1) * b.square_mm, 0);
  return t;
}

sim::Primitive BoardPlane(const Eigen::Isometry3d& robot_from_board, const BoardSpec& b, double white,
                          double dark) {
  sim::Primitive board;
  board.type = sim::Primitive::Type::kPlane;
  board.pose = robot_from_board * BoardCentre(b);
  board.size = Eigen::Vector3d((b.cols + 3) * b.square_mm, (b.rows + 3) * b.square_mm, 0);
  board.material.albedo = white;
  board.material.dark_albedo = dark;
  board.material.specular = 0.0;
  board.material.checker_mm = b.square_mm;
  board.material.checker_cols = b.cols + 1;
  board.material.checker_rows = b.rows + 1;
  return board;
}

}  // namespace seamhead::tools
