#include "tools/accuracy.h"

#include <algorithm>
#include <cmath>

#include "algo/sssd.h"

namespace seamhead::tools {
namespace {

const char* kBoxFace[6] = {"-x", "+x", "-y", "+y", "-z", "+z"};
const char* kCylinderFace[3] = {"side", "cap -z", "cap +z"};

std::string SurfaceName(const sim::Primitive& p, int object, int face) {
  const std::string id = std::to_string(object);
  switch (p.type) {
    case sim::Primitive::Type::kPlane:
      return "plane " + id;
    case sim::Primitive::Type::kBox:
      return "box " + id + " " + kBoxFace[std::clamp(face, 0, 5)];
    case sim::Primitive::Type::kCylinder:
      return "cylinder " + id + " " + kCylinderFace[std::clamp(face, 0, 2)];
  }
  return "object " + id;
}

// Signed distance (mm) of the point measured at truth pixel (x, y) with
// disparity d from the true surface, along its normal (positive: toward the camera).
double SignedError(const SurfaceTruth& truth, int x, int y, double d) {
  const Eigen::Vector4d q = truth.rectification().Q * Eigen::Vector4d(x, y, d, 1.0);
  const Eigen::Vector3d p = q.head<3>() / q.w();
  return (p - truth.point(x, y).cast<double>()).dot(truth.normal(x, y).cast<double>());
}

// Accumulates one surface's errors.
struct SurfaceErrors {
  std::vector<double> abs;
  double sum = 0, sum2 = 0;
  int bad = 0, valid = 0, lit = 0;
  void Add(double e) {
    abs.push_back(std::abs(e));
    sum += e;
    sum2 += e * e;
    bad += std::abs(e) > 1.0;
  }
  SurfaceAccuracy Finish(int surface) {
    SurfaceAccuracy a;
    a.surface = surface;
    a.lit_pixels = lit;
    a.valid = valid;
    a.points = static_cast<int>(abs.size());
    a.valid_fraction = lit > 0 ? static_cast<double>(valid) / lit : 0.0;
    if (abs.empty()) return a;
    const double n = static_cast<double>(abs.size());
    a.mean_signed_mm = sum / n;
    a.rms_mm = std::sqrt(sum2 / n);
    a.bad_1mm_fraction = bad / n;
    double s = 0;
    for (double e : abs) s += e;
    a.mean_abs_mm = s / n;
    a.max_abs_mm = *std::max_element(abs.begin(), abs.end());
    const std::size_t k = static_cast<std::size_t>(0.95 * (abs.size() - 1));
    std::nth_element(abs.begin(), abs.begin() + k, abs.end());
    a.p95_mm = abs[k];
    return a;
  }
};

}  // namespace

SurfaceTruth SurfaceTruth::Trace(const fw::SimTarget& target) {
  const fw::ScanEngine& engine = target.engine();
  const sim::SimHead& head = target.head();
  SurfaceTruth t;
  t.rect_ = engine.rectification();
  t.width_ = engine.disparity().width;
  t.height_ = engine.disparity().height;
  const std::size_t n = static_cast<std::size_t>(t.width_) * t.height_;
  t.label_.assign(n, -1);
  t.point_.assign(n, Eigen::Vector3f::Zero());
  t.normal_.assign(n, Eigen::Vector3f::Zero());
  t.disparity_.assign(n, std::nanf(""));
  const Rectification& rect = t.rect_;
  const Eigen::Matrix3d back = rect.R1.transpose() * rect.P1.leftCols<3>().inverse();
  const sim::RigConfig& rig = head.rig();
  const Eigen::Matrix3d rect_from_robot =
      rect.R1 * (rig.robot_from_head * rig.head_from_left).linear().transpose();
  for (int y = 0; y < t.height_; ++y)
    for (int x = 0; x < t.width_; ++x) {
      if (!engine.remap(0).Covered(x, y)) continue;
      const sim::SimHead::Truth tr = head.TraceLeftRay(back * Eigen::Vector3d(x, y, 1));
      if (!tr.hit || !tr.lit || !tr.seen_by_right) continue;
      const Eigen::Vector3d pr = rect.R1 * tr.point_left;
      const Eigen::Vector3d xr = rect.P2 * pr.homogeneous();
      const double u = xr.x() / xr.z();
      if (u < 0 || u > t.width_ - 1) continue;  // as the depth report: inside the right rectified image
      int s = -1;
      for (std::size_t k = 0; k < t.surfaces_.size(); ++k)
        if (t.surfaces_[k].object == tr.object && t.surfaces_[k].face == tr.face) s = static_cast<int>(k);
      if (s < 0) {
        s = static_cast<int>(t.surfaces_.size());
        t.surfaces_.push_back({tr.object, tr.face, SurfaceName(head.scene().object(tr.object), tr.object, tr.face)});
      }
      const std::size_t i = static_cast<std::size_t>(y) * t.width_ + x;
      ++t.surfaces_[s].lit_pixels;
      t.label_[i] = s;
      t.point_[i] = pr.cast<float>();
      t.normal_[i] = (rect_from_robot * tr.normal).normalized().cast<float>();
      t.disparity_[i] = static_cast<float>(x - u);
    }
  return t;
}

SurfaceReport EvaluateSurfaces(const SurfaceTruth& truth, ImageView<const float> disparity,
                               ImageView<const std::uint8_t> mask) {
  SurfaceReport rep;
  std::vector<SurfaceErrors> per(truth.surfaces().size());
  SurfaceErrors all;
  for (int y = 0; y < truth.height(); ++y)
    for (int x = 0; x < truth.width(); ++x) {
      const float d = disparity.row(y)[x];
      const bool has = IsValidDisparity(d);
      const int s = truth.SurfaceAt(x, y);
      if (s < 0) {
        rep.outside_truth += has;
        continue;
      }
      ++per[s].lit;
      ++all.lit;
      if (!has) continue;
      ++per[s].valid;
      ++all.valid;
      if (!mask.empty() && mask.row(y)[x] == 0) continue;
      const double e = SignedError(truth, x, y, d);
      per[s].Add(e);
      all.Add(e);
    }
  for (std::size_t k = 0; k < per.size(); ++k) rep.surfaces.push_back(per[k].Finish(static_cast<int>(k)));
  rep.all = all.Finish(-1);
  return rep;
}

Image<std::uint8_t> BothValid(ImageView<const float> a, ImageView<const float> b) {
  Image<std::uint8_t> m;
  m.Allocate(a.width, a.height);
  for (int y = 0; y < a.height; ++y)
    for (int x = 0; x < a.width; ++x)
      m.view().at(x, y) = IsValidDisparity(a.row(y)[x]) && IsValidDisparity(b.row(y)[x]) ? 1 : 0;
  return m;
}

Image<float> SurfaceErrorMap(const SurfaceTruth& truth, ImageView<const float> disparity) {
  Image<float> out;
  out.Allocate(truth.width(), truth.height());
  out.Fill(std::nanf(""));
  for (int y = 0; y < truth.height(); ++y)
    for (int x = 0; x < truth.width(); ++x) {
      const float d = disparity.row(y)[x];
      if (truth.SurfaceAt(x, y) < 0 || !IsValidDisparity(d)) continue;
      out.view().at(x, y) = static_cast<float>(SignedError(truth, x, y, d));
    }
  return out;
}

}  // namespace seamhead::tools

namespace seamhead::tools {

Image<float> TrueDisparityMap(const SurfaceTruth& truth) {
  Image<float> out;
  out.Allocate(truth.width(), truth.height());
  out.Fill(std::nanf(""));
  for (int y = 0; y < truth.height(); ++y)
    for (int x = 0; x < truth.width(); ++x)
      if (truth.SurfaceAt(x, y) >= 0) out.view().at(x, y) = truth.disparity(x, y);
  return out;
}

}  // namespace seamhead::tools
