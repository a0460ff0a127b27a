// The weld seams of one scan as the robot gets them: per seam its type, the fitted cubic B-spline curve
// (algo/bspline.h) and the path resampled along arc length, each path point with position, unit tangent,
// the surface normals on both sides, gap width, mismatch and a quality value. Robot frame, mm.
// SeamSet::Configure() allocates the path points once; filling and clearing never allocate.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <memory>
#include <span>

#include "algo/bspline.h"
#include "algo/core/fixed_vector.h"
#include "algo/core/status.h"
#include "config/limits.h"

namespace seamhead {

enum class SeamType : std::uint8_t { kButt, kFillet, kLap, kSaddle };

inline const char* SeamTypeName(SeamType type) {
  switch (type) {
    case SeamType::kButt:
      return "butt";
    case SeamType::kFillet:
      return "fillet";
    case SeamType::kLap:
      return "lap";
    case SeamType::kSaddle:
      return "saddle";
  }
  return "unknown";
}

struct SeamPathPoint {
  static constexpr double kNotMeasured = std::numeric_limits<double>::quiet_NaN();
  Eigen::Vector3d position_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d tangent = Eigen::Vector3d::UnitX();  // unit, along the path
  // Unit normals of the surfaces on the two sides of the seam, pointing toward the head (the torch side);
  // side a is on the left of the tangent seen from the head. Zero when not known.
  Eigen::Vector3d normal_a = Eigen::Vector3d::Zero(), normal_b = Eigen::Vector3d::Zero();
  double gap_mm = kNotMeasured;       // gap width across the seam (butt seams)
  double mismatch_mm = kNotMeasured;  // height step across the seam, side b above side a > 0
  double s_mm = 0;                    // arc length from the seam's start
  float quality = 0;                  // [0, 1]
};

struct Seam {
  SeamType type = SeamType::kButt;
  int first = 0, count = 0;  // path points in SeamSet::points()
  double length_mm = 0;
  BSplineCurve curve;
  int surface_a = -1, surface_b = -1;  // indices into the scan's primitives, -1 when none
  int source_points = 0;               // measured 3-D points (butt) or intersection samples the curve fits
  double fit_rms_mm = 0;               // of those to the curve
  float quality = 0;                   // mean of the path points'
};

class SeamSet {
 public:
  Status Configure(int max_points = limits::kMaxSeamPathPoints * 4) {
    if (max_points < 1 || max_points > 1 << 22)
      return Status::Error(Code::kInvalidArgument, "seam set: capacity %d", max_points);
    points_ = std::make_unique<SeamPathPoint[]>(max_points);
    capacity_ = max_points;
    clear();
    return Status::Ok();
  }
  void clear() {
    seams_.clear();
    used_ = 0;
  }
  // Copies `other`'s seams and path points into this set's storage (no allocation); kResourceExhausted
  // (and an empty set) when they do not fit.
  Status CopyFrom(const SeamSet& other) {
    clear();
    if (other.used_ > capacity_)
      return Status::Error(Code::kResourceExhausted, "seam set: %d path points, room for %d", other.used_, capacity_);
    for (const Seam& s : other.seams_) (void)seams_.push_back(s);
    for (int i = 0; i < other.used_; ++i) points_[i] = other.points_[i];
    used_ = other.used_;
    return Status::Ok();
  }
  std::span<const Seam> seams() const { return seams_; }
  std::span<const SeamPathPoint> points(const Seam& seam) const {
    return {points_.get() + seam.first, static_cast<std::size_t>(seam.count)};
  }
  std::span<SeamPathPoint> points(const Seam& seam) {
    return {points_.get() + seam.first, static_cast<std::size_t>(seam.count)};
  }
  int capacity() const { return capacity_; }
  int used() const { return used_; }
  // A new seam with room for `count` points, or null when either capacity is exhausted.
  Seam* Append(int count) {
    if (seams_.full() || count < 0 || used_ + count > capacity_) return nullptr;
    Seam s;
    s.first = used_;
    s.count = count;
    used_ += count;
    (void)seams_.push_back(s);
    return &seams_.back();
  }
  // Gives back the path points of the last seam beyond `count` (count <= its count).
  void ShrinkLast(int count) {
    Seam& s = seams_.back();
    used_ -= s.count - count;
    s.count = count;
  }
  void PopLast() {
    used_ = seams_.back().first;
    seams_.pop_back();
  }

 private:
  FixedVector<Seam, limits::kMaxSeams> seams_;
  std::unique_ptr<SeamPathPoint[]> points_;
  int capacity_ = 0, used_ = 0;
};

}  // namespace seamhead
