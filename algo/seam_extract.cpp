#include "algo/seam_extract.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "config/limits.h"

namespace seamhead {
namespace {

constexpr double kDegToRad = 3.14159265358979323846 / 180.0;

Eigen::Vector3d TowardViewer(Eigen::Vector3d n, const Eigen::Vector3d& at, const Eigen::Vector3d& eye) {
  if (n.dot(eye - at) < 0) n = -n;
  return n;
}

// The unit normal of a fitted surface at a point near it, toward the viewpoint; zero if undefined.
Eigen::Vector3d PrimitiveNormal(const Primitive& p, const Eigen::Vector3d& at, const Eigen::Vector3d& eye) {
  Eigen::Vector3d n = Eigen::Vector3d::Zero();
  switch (p.type) {
    case Primitive::Type::kPlane:
      n = p.normal;
      break;
    case Primitive::Type::kCylinder: {
      Eigen::Vector3d v = at - p.axis_point_mm;
      v -= v.dot(p.axis_dir) * p.axis_dir;
      n = v;
      break;
    }
    case Primitive::Type::kQuadric: {
      const double* q = p.quadric;
      const double x = at.x(), y = at.y(), z = at.z();
      n = Eigen::Vector3d(2 * q[0] * x + q[3] * y + q[4] * z + q[6], 2 * q[1] * y + q[3] * x + q[5] * z + q[7],
                          2 * q[2] * z + q[4] * x + q[5] * y + q[8]);
      break;
    }
  }
  const double len = n.norm();
  if (!(len > 1e-12)) return Eigen::Vector3d::Zero();
  return TowardViewer(n / len, at, eye);
}

// A point of the primitive that stands for "where it is" (sides of a seam).
Eigen::Vector3d PrimitiveCentre(const Primitive& p) {
  return p.type == Primitive::Type::kCylinder ? p.axis_point_mm : p.point_mm;
}

Eigen::Vector3d Project(const SeamGeometry& g, const Eigen::Matrix4d& rect_from_robot, const Eigen::Vector3d& p,
                        bool* in_front) {
  const Eigen::Vector4d r = rect_from_robot * p.homogeneous();
  const Eigen::Vector3d x = g.P1 * r;
  *in_front = x.z() > 1e-9;
  return *in_front ? Eigen::Vector3d(x.x() / x.z(), x.y() / x.z(), 1) : Eigen::Vector3d::Zero();
}

// "Both surfaces seen near this curve point": labels a and b within `px` of its left-image pixel, and a
// grid point there within `mm` of it (nothing in front).
struct SeenInImage {
  const SeamGeometry* geometry;
  Eigen::Matrix4d rect_from_robot;
  PointGrid grid;
  ImageView<const std::int32_t> labels;
  int label_a, label_b, px;
  double mm;

  static bool Test(const void* self, const Eigen::Vector3d& p) {
    const SeenInImage& s = *static_cast<const SeenInImage*>(self);
    bool in_front = false;
    const Eigen::Vector3d uv = Project(*s.geometry, s.rect_from_robot, p, &in_front);
    if (!in_front) return false;
    const int cx = static_cast<int>(std::lround(uv.x())), cy = static_cast<int>(std::lround(uv.y()));
    if (cx < 0 || cy < 0 || cx >= s.grid.width || cy >= s.grid.height) return false;
    int na = 0, nb = 0;
    double best2 = s.mm * s.mm;
    bool near = false;
    for (int y = std::max(0, cy - s.px); y <= std::min(s.grid.height - 1, cy + s.px); ++y) {
      const std::int32_t* lab = s.labels.row(y);
      for (int x = std::max(0, cx - s.px); x <= std::min(s.grid.width - 1, cx + s.px); ++x) {
        na += lab[x] == s.label_a;
        nb += lab[x] == s.label_b;
        if (!near && s.grid.valid(x, y) && (s.grid.point_d(x, y) - p).squaredNorm() <= best2) near = true;
      }
    }
    return near && na >= 2 && nb >= 2;
  }
};

// Least-squares plane through points: centroid and unit normal (smallest eigenvector of the scatter).
struct PlaneAccumulator {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  Eigen::Matrix3d outer = Eigen::Matrix3d::Zero();
  int n = 0;
  void Add(const Eigen::Vector3d& p) {
    sum += p;
    outer += p * p.transpose();
    ++n;
  }
  bool Fit(Eigen::Vector3d* centroid, Eigen::Vector3d* normal) const {
    if (n < 3) return false;
    *centroid = sum / n;
    const Eigen::Matrix3d cov = outer / n - *centroid * centroid->transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
    if (es.info() != Eigen::Success) return false;
    *normal = es.eigenvectors().col(0);
    return std::isfinite(normal->x());
  }
};

}  // namespace

Status ValidateSeamExtractConfig(const SeamExtractConfig& c) {
  SH_TRY(ValidateSeamFeatureConfig(c.features));
  SH_TRY(ValidateSeamStereoConfig(c.stereo));
  SH_TRY(ValidateBSplineFitConfig(c.curve));
  SH_TRY(ValidateLapConfig(c.lap));
  if (!(c.spacing_mm >= 0.1 && c.spacing_mm <= 100))
    return Status::Error(Code::kOutOfRange, "seam spacing_mm %g: need 0.1..100", c.spacing_mm);
  if (c.min_points < 4 || c.min_points > limits::kMaxSeamPoints)
    return Status::Error(Code::kOutOfRange, "seam min_points %d: need 4..%d", c.min_points,
                         limits::kMaxSeamPoints);
  if (!(c.max_hole_mm > 0) || !(c.min_length_mm >= 0) || !(c.duplicate_mm >= 0))
    return Status::Error(Code::kOutOfRange,
                         "seam max_hole_mm %g, min_length_mm %g, duplicate_mm %g: need > 0, >= 0, >= 0",
                         c.max_hole_mm, c.min_length_mm, c.duplicate_mm);
  if (!(c.min_fillet_angle_deg > 0 && c.min_fillet_angle_deg < 90) ||
      !(c.min_saddle_angle_deg > 0 && c.min_saddle_angle_deg < 90))
    return Status::Error(Code::kOutOfRange, "seam min_fillet_angle_deg %g, min_saddle_angle_deg %g: need (0, 90)",
                         c.min_fillet_angle_deg, c.min_saddle_angle_deg);
  if (c.min_surface_points < 10 || c.seen_px < 1 || c.seen_px > 50 || !(c.seen_mm > 0))
    return Status::Error(Code::kOutOfRange,
                         "seam min_surface_points %d, seen_px %d, seen_mm %g: need >= 10, 1..50, > 0",
                         c.min_surface_points, c.seen_px, c.seen_mm);
  if (c.surface.band_px < 3 || c.surface.offset_px < 0)
    return Status::Error(Code::kOutOfRange, "seam surface band_px %d, offset_px %d: need >= 3, >= 0",
                         c.surface.band_px, c.surface.offset_px);
  return Status::Ok();
}

Status SeamExtractor::Configure(int width, int height, const SeamExtractConfig& config) {
  SH_TRY(ValidateSeamExtractConfig(config));
  config_ = config;
  width_ = width;
  height_ = height;
  for (int c = 0; c < 2; ++c) {
    SH_TRY(detector_[c].Configure(width, height, config.features));
    SH_TRY(pieces_[c].Configure(limits::kMaxSeamSamples));
  }
  SH_TRY(matches_.Configure(limits::kMaxSeamPoints));
  SH_TRY(points_.Configure(limits::kMaxSeamPoints));
  const int fit_capacity = std::max(limits::kMaxSeamPoints, limits::kMaxSeamPathPoints);
  SH_TRY(fitter_.Configure(fit_capacity));
  fit_points_ = std::make_unique<Eigen::Vector3d[]>(fit_capacity);
  mismatch_ = std::make_unique<double[]>(fit_capacity);
  samples_ = std::make_unique<PathSample[]>(limits::kMaxSeamPathPoints);
  SH_TRY(intersection_.Configure(limits::kMaxSeamPathPoints));
  if (config.gapless) SH_TRY(lap_.Configure(width, height, config.lap));
  label_capacity_ = limits::kMaxRegions + 1;
  primitive_of_label_ = std::make_unique<int[]>(label_capacity_);
  std::fill_n(primitive_of_label_.get(), label_capacity_, -1);
  return Status::Ok();
}

struct SeamExtractor::DetectJob {
  SeamExtractor* self;
  Gray8 image[2];
};

void SeamExtractor::DetectTask(void* context, int camera) {
  DetectJob& job = *static_cast<DetectJob*>(context);
  SeamExtractor& s = *job.self;
  s.detect_status_[camera] = s.detector_[camera].Detect(job.image[camera], &s.pieces_[camera],
                                                        &s.detect_stats_[camera]);
}

Status SeamExtractor::Detect(Gray8 left, Gray8 right, Executor* executor, SeamExtractStats* stats) {
  if (width_ == 0) return Status::Error(Code::kFailedPrecondition, "seam extractor: not configured");
  pieces_[0].clear();
  pieces_[1].clear();
  points_.clear();
  matches_.clear();
  if (!config_.butt) return Status::Ok();
  DetectJob job{this, {left, right}};
  if (executor && executor->concurrency() >= 2) {
    executor->Run(2, &SeamExtractor::DetectTask, &job);
  } else {
    DetectTask(&job, 0);
    DetectTask(&job, 1);
  }
  for (int c = 0; c < 2; ++c)
    if (!detect_status_[c].ok())
      return Status::Error(detect_status_[c].code(), "seam features, %s image: %s", c == 0 ? "left" : "right",
                           detect_status_[c].message());
  if (stats) {
    stats->left = detect_stats_[0];
    stats->right = detect_stats_[1];
  }
  return Status::Ok();
}

Status SeamExtractor::Measure(const SeamGeometry& g, const PointGrid& grid, SeamExtractStats* stats) {
  matches_.clear();
  points_.clear();
  if (!config_.butt) return Status::Ok();
  SeamMatchStats ms;
  SH_TRY(MatchSeamPieces(pieces_[0], pieces_[1], config_.stereo, &matches_, &ms));
  int skipped = 0;
  SH_TRY(TriangulateSeam(matches_, g.Q, g.robot_from_rect, &points_, &skipped));
  SeamSurfaceStats ss;
  if (!grid.empty() && points_.size() > 0) {
    SH_TRY(CheckSeamAgainstSurface(grid, config_.surface, &points_, &ss));
    // A gap with no measured surface beside it (a shadow, the penumbra at its edge) is not trusted.
    if (config_.require_surface)
      points_.Filter([](const SeamPoint3D& p) { return p.surface == SeamPoint3D::Surface::kOnSurface; });
  }
  if (stats) {
    stats->match = ms;
    stats->triangulation_skipped = skipped;
    stats->surface = ss;
  }
  return Status::Ok();
}

Status SeamExtractor::AddPath(std::span<const Eigen::Vector3d> pts, SeamType type, SeamSet* out,
                              SeamExtractStats* stats, Seam** seam) {
  *seam = nullptr;
  if (pts.size() < 4) {
    ++stats->dropped_short;
    return Status::Ok();
  }
  BSplineFitStats fs;
  if (Status s = fitter_.Fit(pts, config_.curve, &curve_, &fs); !s.ok()) {
    // Degenerate point sets (all in one spot) are no seam; anything else is a fault.
    if (s.code() == Code::kInvalidArgument) {
      ++stats->dropped_short;
      return Status::Ok();
    }
    return s;
  }
  if (curve_.length_mm < config_.min_length_mm) {
    ++stats->dropped_short;
    return Status::Ok();
  }
  int n = 0;
  SH_TRY(ResampleByArcLength(curve_, config_.spacing_mm,
                             {samples_.get(), static_cast<std::size_t>(limits::kMaxSeamPathPoints)}, &n));
  Seam* s = out->Append(n);
  if (!s) {
    ++stats->overflow;
    return Status::Ok();
  }
  s->type = type;
  s->length_mm = curve_.length_mm;
  s->curve = curve_;
  s->source_points = static_cast<int>(pts.size());
  s->fit_rms_mm = fs.rms_mm;
  std::span<SeamPathPoint> path = out->points(*s);
  for (int i = 0; i < n; ++i) {
    path[i] = SeamPathPoint{};
    path[i].position_mm = samples_[i].position_mm;
    path[i].tangent = samples_[i].tangent;
    path[i].s_mm = samples_[i].s_mm;
  }
  *seam = s;
  return Status::Ok();
}

Eigen::Vector3d SeamExtractor::SurfaceNormal(const PointGrid& grid, ImageView<const std::int32_t> labels,
                                             std::span<const Primitive> primitives, int x, int y,
                                             const Eigen::Vector3d& at) const {
  x = std::clamp(x, 0, width_ - 1);
  y = std::clamp(y, 0, height_ - 1);
  if (labels.data != nullptr) {
    const int label = labels.row(y)[x];
    if (label > 0 && label < label_capacity_ && primitive_of_label_[label] >= 0) {
      const Eigen::Vector3d n = PrimitiveNormal(primitives[primitive_of_label_[label]], at, viewpoint_);
      if (n.squaredNorm() > 0) return n;
    }
  }
  // The local grid normal: cross product of the row and column differences over +-k px.
  constexpr int k = 4;
  if (x < k || y < k || x >= width_ - k || y >= height_ - k) return Eigen::Vector3d::Zero();
  if (!grid.valid(x - k, y) || !grid.valid(x + k, y) || !grid.valid(x, y - k) || !grid.valid(x, y + k))
    return Eigen::Vector3d::Zero();
  const Eigen::Vector3d n = (grid.point_d(x + k, y) - grid.point_d(x - k, y))
                                .cross(grid.point_d(x, y + k) - grid.point_d(x, y - k));
  const double len = n.norm();
  if (!(len > 1e-12)) return Eigen::Vector3d::Zero();
  return TowardViewer(n / len, at, viewpoint_);
}

// Per seam point, the surfaces on both sides as planes fitted over the neighbouring rows (+-kRows points,
// from offset_px + 2 to offset_px + 2 + band_px beside each gap edge, clear of the matcher's window
// straddling the gap): the point is moved along the mean normal to midway between the two planes (the
// gap centre at the plate surface, far less noisy than one row's extrapolation), and the planes' height
// difference there is its mismatch. Points without enough surface keep the row's estimate.
void SeamExtractor::RefineButtPoints(const PointGrid& grid, ImageView<const std::int32_t> labels,
                                     std::span<const Primitive> primitives, std::span<const SeamPoint3D> run) {
  constexpr int kRows = 6, kMinPoints = 30;
  const int n = static_cast<int>(run.size());
  const int inner = config_.surface.offset_px + 2, band = std::max(config_.surface.band_px, 8);
  for (int i = 0; i < n; ++i) {
    const SeamPoint3D& c = run[i];
    const bool on = c.surface == SeamPoint3D::Surface::kOnSurface;
    Eigen::Vector3d p = on ? Eigen::Vector3d(0.5 * (c.surface_left_mm + c.surface_right_mm)) : c.position_mm;
    double mismatch = SeamPathPoint::kNotMeasured;
    PlaneAccumulator side[2];
    for (int k = std::max(0, i - kRows); k <= std::min(n - 1, i + kRows); ++k) {
      const int y = static_cast<int>(std::lround(run[k].row));
      if (y < 0 || y >= grid.height) continue;
      const int xl = static_cast<int>(std::floor(run[k].left_x)) - inner;
      const int xr = static_cast<int>(std::ceil(run[k].right_x)) + inner;
      for (int x = std::max(0, xl - band + 1); x <= xl; ++x)
        if (grid.valid(x, y)) side[0].Add(grid.point_d(x, y));
      for (int x = xr; x <= std::min(grid.width - 1, xr + band - 1); ++x)
        if (grid.valid(x, y)) side[1].Add(grid.point_d(x, y));
    }
    Eigen::Vector3d ca, na, cb, nb;
    if (side[0].n >= kMinPoints && side[1].n >= kMinPoints && side[0].Fit(&ca, &na) && side[1].Fit(&cb, &nb)) {
      // One normal for both sides: the fitted surface's where the side belongs to a primitive (thousands of
      // points), else the mean of the two patches'. Heights are the patches' centroids along it.
      Eigen::Vector3d nm = Eigen::Vector3d::Zero();
      if (labels.data != nullptr && primitives.size() > 0) {
        const int y = static_cast<int>(std::lround(c.row));
        nm = SurfaceNormal(grid, labels, primitives, static_cast<int>(std::floor(c.left_x)) - inner - band / 2,
                           y, p) +
             SurfaceNormal(grid, labels, primitives, static_cast<int>(std::ceil(c.right_x)) + inner + band / 2,
                           y, p);
      }
      na = TowardViewer(na, p, viewpoint_);
      nb = TowardViewer(nb, p, viewpoint_);
      if (!(nm.squaredNorm() > 1e-12)) nm = na + nb;
      nm.normalize();
      // Position: midway between the two patch planes where the line along their mean normal meets them
      // (their tilt errors cancel in the mean). Mismatch: the step of the patch centroids along the one normal
      // (each patch's own tilt, extrapolated across the gap, would add its noise to the step).
      const Eigen::Vector3d np = (na + nb).normalized();
      const double da = na.dot(np), db = nb.dot(np);
      if (da > 0.5 && db > 0.5) p += 0.5 * (na.dot(ca - p) / da + nb.dot(cb - p) / db) * np;
      mismatch = nm.dot(cb - ca);
    }
    fit_points_[i] = p;
    mismatch_[i] = mismatch;
  }
}

void SeamExtractor::ButtAttributes(const PointGrid& grid,
                                   ImageView<const std::int32_t> labels, std::span<const Primitive> primitives,
                                   std::span<const SeamPoint3D> src, Seam* seam, SeamSet* out) {
  std::span<SeamPathPoint> path = out->points(*seam);
  const int ns = static_cast<int>(src.size());
  const int side_px = config_.surface.offset_px + config_.surface.band_px / 2;
  int j = 0;
  double quality_sum = 0;
  for (SeamPathPoint& p : path) {
    // Nearest source point: both run along the seam, so walk forward.
    auto d2 = [&](int i) { return (src[i].position_mm - p.position_mm).squaredNorm(); };
    while (j + 1 < ns && d2(j + 1) <= d2(j)) ++j;
    const SeamPoint3D& c = src[j];
    const int row = static_cast<int>(std::lround(c.row));
    p.normal_a = SurfaceNormal(grid, labels, primitives, static_cast<int>(std::floor(c.left_x)) - side_px, row,
                               p.position_mm);
    p.normal_b = SurfaceNormal(grid, labels, primitives, static_cast<int>(std::ceil(c.right_x)) + side_px, row,
                               p.position_mm);
    Eigen::Vector3d n = p.normal_a + p.normal_b;
    if (!(n.squaredNorm() > 1e-12)) n = viewpoint_ - p.position_mm;
    n.normalize();
    const Eigen::Vector3d across = p.tangent.cross(n).normalized();
    // Gap and mismatch: the points within +-2 of the nearest, from the surfaces beside the gap where known.
    double gap = 0, mismatch = 0, q = 0;
    int count = 0, with_surface = 0;
    for (int i = std::max(0, j - 2); i <= std::min(ns - 1, j + 2); ++i) {
      const bool surf = src[i].surface == SeamPoint3D::Surface::kOnSurface;
      // Side a (image left) to side b (image right).
      const Eigen::Vector3d u =
          surf ? Eigen::Vector3d(src[i].surface_right_mm - src[i].surface_left_mm) : src[i].right_mm - src[i].left_mm;
      gap += std::abs(u.dot(across));
      if (std::isfinite(mismatch_[i])) {
        mismatch += mismatch_[i];
        ++with_surface;
      }
      q += src[i].quality * (surf ? 1.0 : 0.5);
      ++count;
    }
    p.gap_mm = gap / count;
    p.mismatch_mm = with_surface > 0 ? mismatch / with_surface : SeamPathPoint::kNotMeasured;
    p.quality = static_cast<float>(q / count);
    quality_sum += p.quality;
  }
  seam->quality = path.empty() ? 0.0f : static_cast<float>(quality_sum / path.size());
}

void SeamExtractor::GaplessAttributes(std::span<const Primitive> prims, int a, int b, SeamType type, Seam* seam,
                                      SeamSet* out) {
  std::span<SeamPathPoint> path = out->points(*seam);
  if (path.empty()) return;
  // Which primitive is on side a (tangent x normal): decided once, at the path's middle.
  const SeamPathPoint& mid = path[path.size() / 2];
  Eigen::Vector3d n = PrimitiveNormal(prims[a], mid.position_mm, viewpoint_) +
                      PrimitiveNormal(prims[b], mid.position_mm, viewpoint_);
  if (!(n.squaredNorm() > 1e-12)) n = viewpoint_ - mid.position_mm;
  const Eigen::Vector3d across = mid.tangent.cross(n.normalized());
  const double side_a = (PrimitiveCentre(prims[a]) - mid.position_mm).dot(across);
  const double side_b = (PrimitiveCentre(prims[b]) - mid.position_mm).dot(across);
  if (side_b > side_a)
    std::swap(a, b);
  seam->surface_a = a;
  seam->surface_b = b;
  const auto ratio = [](const Primitive& p) { return p.points > 0 ? static_cast<double>(p.inliers) / p.points : 0.0; };
  const float quality = static_cast<float>(std::min(ratio(prims[a]), ratio(prims[b])));
  // Lap: the step from the lower plate to the upper one, positive when side b is the upper.
  double step = SeamPathPoint::kNotMeasured;
  if (type == SeamType::kLap) step = prims[a].normal.dot(prims[b].point_mm - prims[a].point_mm);
  for (SeamPathPoint& p : path) {
    p.normal_a = PrimitiveNormal(prims[a], p.position_mm, viewpoint_);
    p.normal_b = PrimitiveNormal(prims[b], p.position_mm, viewpoint_);
    p.mismatch_mm = step;
    p.quality = quality;
  }
  seam->quality = quality;
}

Status SeamExtractor::AddGapless(const SeamGeometry& g, const PointGrid& grid, ImageView<const std::int32_t> labels,
                                 std::span<const Primitive> prims, SeamSet* out, SeamExtractStats* stats) {
  if (labels.data == nullptr || prims.empty()) return Status::Ok();
  // Bounding boxes of the primitives' labelled grid points (every other pixel is enough).
  Box3 box[limits::kMaxPrimitives];
  bool any[limits::kMaxPrimitives] = {};
  const int np = std::min<int>(static_cast<int>(prims.size()), limits::kMaxPrimitives);
  for (int y = 0; y < grid.height; y += 2) {
    const std::int32_t* lab = labels.row(y);
    for (int x = 0; x < grid.width; x += 2) {
      const int label = lab[x];
      if (label <= 0 || label >= label_capacity_) continue;
      const int i = primitive_of_label_[label];
      if (i < 0 || i >= np || !grid.valid(x, y)) continue;
      const Eigen::Vector3d p = grid.point_d(x, y);
      if (!any[i]) {
        box[i].min_mm = box[i].max_mm = p;
        any[i] = true;
      } else {
        box[i].min_mm = box[i].min_mm.cwiseMin(p);
        box[i].max_mm = box[i].max_mm.cwiseMax(p);
      }
    }
  }
  const Eigen::Matrix4d rect_from_robot = g.robot_from_rect.inverse();
  const double cos_fillet = std::cos(config_.min_fillet_angle_deg * kDegToRad);
  const double cos_saddle = std::cos(config_.min_saddle_angle_deg * kDegToRad);
  constexpr double kMarginMm = 10;
  for (int i = 0; i < np; ++i) {
    for (int j = i + 1; j < np; ++j) {
      const Primitive& a = prims[i];
      const Primitive& b = prims[j];
      if (!any[i] || !any[j] || a.points < config_.min_surface_points || b.points < config_.min_surface_points)
        continue;
      Box3 roi{box[i].min_mm.cwiseMax(box[j].min_mm) - Eigen::Vector3d::Constant(kMarginMm),
               box[i].max_mm.cwiseMin(box[j].max_mm) + Eigen::Vector3d::Constant(kMarginMm)};
      if ((roi.min_mm.array() > roi.max_mm.array()).any()) continue;
      SeenInImage seen{&g, rect_from_robot, grid, labels, a.region, b.region, config_.seen_px, config_.seen_mm};
      const SeenBy predicate{&SeenInImage::Test, &seen};
      SeamType type;
      int lower = -1, upper = -1;
      intersection_.clear();
      if (a.type == Primitive::Type::kPlane && b.type == Primitive::Type::kPlane) {
        if (std::abs(a.normal.dot(b.normal)) <= cos_fillet) {
          // An inside corner: each plane lies in front of the other (normals toward the head).
          if (!(a.normal.dot(b.point_mm - a.point_mm) > 0 && b.normal.dot(a.point_mm - b.point_mm) > 0)) continue;
          type = SeamType::kFillet;
          SH_TRY(IntersectPlanesInBox(a, b, roi, predicate, config_.intersection, &intersection_));
        } else if (IsLapPair(prims, i, j, config_.lap, &upper, &lower)) {
          type = SeamType::kLap;
          SH_TRY(lap_.Find(grid, labels, prims, upper, lower, &intersection_));
        } else {
          continue;
        }
      } else if (a.type == Primitive::Type::kCylinder && b.type == Primitive::Type::kCylinder) {
        if (std::abs(a.axis_dir.dot(b.axis_dir)) > cos_saddle) continue;
        type = SeamType::kSaddle;
        SH_TRY(IntersectCylindersInBox(a, b, roi, predicate, config_.intersection, &intersection_));
      } else {
        continue;
      }
      for (const SeamRange& r : intersection_.pieces()) {
        std::span<const CurveSample> cs = intersection_.items(r);
        const int n = static_cast<int>(cs.size());
        // Run down the image: reverse when the last sample projects above the first.
        bool f0 = false, f1 = false;
        const double row0 = Project(g, rect_from_robot, cs.front().position_mm, &f0).y();
        const double row1 = Project(g, rect_from_robot, cs.back().position_mm, &f1).y();
        const bool reverse = row1 < row0;
        for (int k = 0; k < n; ++k) fit_points_[k] = cs[reverse ? n - 1 - k : k].position_mm;
        Seam* seam = nullptr;
        SH_TRY(AddPath({fit_points_.get(), static_cast<std::size_t>(n)}, type, out, stats, &seam));
        if (!seam) continue;
        GaplessAttributes(prims, i, j, type, seam, out);
        switch (type) {
          case SeamType::kFillet:
            ++stats->fillet;
            break;
          case SeamType::kLap:
            ++stats->lap;
            break;
          case SeamType::kSaddle:
            ++stats->saddle;
            break;
          case SeamType::kButt:
            break;
        }
      }
    }
  }
  return Status::Ok();
}

Status SeamExtractor::BuildPaths(const SeamGeometry& g, const PointGrid& grid, ImageView<const std::int32_t> labels,
                                 std::span<const Primitive> prims, SeamSet* out, SeamExtractStats* stats) {
  if (width_ == 0) return Status::Error(Code::kFailedPrecondition, "seam extractor: not configured");
  if (!out || out->capacity() == 0) return Status::Error(Code::kInvalidArgument, "seam extractor: no seam set");
  SeamExtractStats local;
  if (!stats) stats = &local;
  stats->butt = stats->fillet = stats->lap = stats->saddle = 0;
  stats->dropped_short = stats->dropped_duplicate = stats->overflow = 0;
  out->clear();
  std::fill_n(primitive_of_label_.get(), label_capacity_, -1);
  for (int i = 0; i < static_cast<int>(prims.size()); ++i)
    if (prims[i].region > 0 && prims[i].region < label_capacity_) primitive_of_label_[prims[i].region] = i;

  if (config_.gapless) SH_TRY(AddGapless(g, grid, labels, prims, out, stats));
  const int gapless_seams = static_cast<int>(out->seams().size());

  if (!config_.butt) return Status::Ok();
  for (const SeamRange& r : points_.pieces()) {
    std::span<const SeamPoint3D> piece = points_.items(r);
    int start = 0;
    const int n = static_cast<int>(piece.size());
    for (int k = 1; k <= n; ++k) {
      if (k < n && (piece[k].position_mm - piece[k - 1].position_mm).norm() <= config_.max_hole_mm) continue;
      std::span<const SeamPoint3D> run = piece.subspan(start, k - start);
      start = k;
      if (static_cast<int>(run.size()) < config_.min_points) {
        ++stats->dropped_short;
        continue;
      }
      RefineButtPoints(grid, labels, prims, run);
      Seam* seam = nullptr;
      SH_TRY(AddPath({fit_points_.get(), run.size()}, SeamType::kButt, out, stats, &seam));
      if (!seam) continue;
      // The curve was fitted to the surface midpoints: attributes from the same points.
      ButtAttributes(grid, labels, prims, run, seam, out);
      // Along a gapless seam (the shadow line beside a step or corner)? Then it is no butt seam.
      bool duplicate = false;
      const std::span<const SeamPathPoint> path = out->points(*seam);
      for (int s = 0; s < gapless_seams && !duplicate; ++s) {
        const std::span<const SeamPathPoint> other = out->points(out->seams()[s]);
        double sum = 0;
        for (const SeamPathPoint& p : path) {
          double best = INFINITY;
          for (const SeamPathPoint& q : other) best = std::min(best, (q.position_mm - p.position_mm).squaredNorm());
          sum += std::sqrt(best);
        }
        duplicate = sum / path.size() < config_.duplicate_mm;
      }
      if (duplicate) {
        out->PopLast();
        ++stats->dropped_duplicate;
        continue;
      }
      ++stats->butt;
    }
  }
  return Status::Ok();
}

}  // namespace seamhead
