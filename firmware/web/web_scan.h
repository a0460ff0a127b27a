// One scan as the operator page serves it. Built from a snapshot on the page's threads (allocates):
// the points and the mesh are recomputed from the snapshot's disparity with the pipeline's own code
// (DisparityToPoints, ScatterToGrid, GridMesher), so cloud.ply and mesh.ply are byte for byte the
// files `seamhead-head --out` writes. Build() only copies; the points, the meshes, result.json and
// the encoded images are made on first request and cached for every client (a page that only
// watches the images costs no triangulation).
#pragma once

#include <Eigen/Core>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "algo/calibration.h"
#include "algo/core/image.h"
#include "algo/core/status.h"
#include "algo/mesh.h"
#include "algo/primitives.h"
#include "algo/seam_path.h"
#include "algo/triangulate.h"
#include "firmware/engine/scan_config.h"
#include "firmware/result/result_json.h"
#include "firmware/web/web_snapshot.h"

namespace seamhead::fw {

using Bytes = std::shared_ptr<const std::string>;

class WebScan {
 public:
  enum class Image2D { kLeft, kRight, kDisparity };

  static Result<std::shared_ptr<WebScan>> Build(const ScanSnapshot& snapshot, const std::string& source);

  std::uint32_t scan_id() const { return report_.scan_id; }
  const ScanReport& report() const { return report_; }
  int width() const { return width_; }
  int height() const { return height_; }
  Gray8 left() const { return {left_.data(), width_, height_, width_}; }
  Gray8 right() const { return {right_.data(), width_, height_, width_}; }
  const Rectification& rectification() const { return rect_; }
  const Eigen::Matrix4d& robot_from_rect() const { return robot_from_rect_; }
  std::span<const Primitive> primitives() const { return primitives_; }
  const SeamSet& seams() const { return seams_; }
  // The disparity search range of the scan (px).
  int min_disparity() const { return min_disparity_; }
  int max_disparity() const { return min_disparity_ + num_disparities_ - 1; }

  // Where a robot-frame point shows in the rectified left / right image (px); empty behind the head.
  std::optional<Eigen::Vector2d> ProjectLeft(const Eigen::Vector3d& robot_mm) const;
  std::optional<Eigen::Vector2d> ProjectRight(const Eigen::Vector3d& robot_mm) const;

  // result.json (docs/result.md), the same document the head writes (made on first use).
  Bytes ResultJsonBytes() const;
  int seam_count() const { return static_cast<int>(seams_.seams().size()); }
  // JPEG of an image at 1/scale (1, 2, 4), outlines of the model and the seams drawn over when
  // `overlay` (left and right).
  Result<Bytes> Jpeg(Image2D image, int scale, bool overlay) const;
  // Binary cloud / mesh for the browser, every `step`-th pixel (docs/web.md).
  Bytes CloudBin(int step) const;
  Result<Bytes> MeshBin(int step) const;
  // Full-resolution files (cloud.ply: empty when the points cannot be made).
  Bytes CloudPly() const;
  Result<Bytes> MeshPly() const;

 private:
  WebScan() = default;
  Result<Bytes> Cached(const std::string& key, const std::function<Result<std::string>()>& make) const;
  Result<std::shared_ptr<GridMesher>> Mesh(int step) const;
  std::vector<std::uint8_t> Overlay(Image2D image, int scale) const;
  Status EnsurePointsLocked() const;  // the points and their grid, made on first use (mu_ held)

  ScanReport report_;
  int width_ = 0, height_ = 0;
  std::vector<std::uint8_t> left_, right_;
  std::vector<float> disparity_;
  std::vector<std::int32_t> labels_;  // empty: no model
  std::vector<Primitive> primitives_;
  SeamSet seams_;
  Rectification rect_;
  Eigen::Matrix4d robot_from_rect_ = Eigen::Matrix4d::Identity();
  Eigen::Matrix4d rect_from_robot_ = Eigen::Matrix4d::Identity();
  int min_disparity_ = 0, num_disparities_ = 0, pattern_frames_ = 0;
  bool mesh_enabled_ = false;
  MeshConfig mesh_config_;
  std::string source_;
  FitUpConfig fit_up_;  // what result.json reports of the job's fit-up check

  mutable std::mutex mu_;  // the caches and the points
  // Points: the pipeline's PointBuffer rebuilt (on first use: a page that only watches the images
  // costs no triangulation).
  mutable std::vector<float> xyz_;
  mutable std::vector<std::uint8_t> gray_;
  mutable std::vector<std::int32_t> pixel_;
  mutable PointBuffer points_;
  mutable std::vector<float> grid_;
  mutable bool have_points_ = false;
  mutable std::map<std::string, Bytes> cache_;
  mutable std::map<int, std::shared_ptr<GridMesher>> meshes_;
};

}  // namespace seamhead::fw
