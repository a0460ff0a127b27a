#include "algo/workpiece_model.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "algo/fit_plane.h"
#include "config/limits.h"

namespace seamhead {
namespace {

constexpr int kFitScreenPoints = 2000;

double Threshold(double fit_threshold, double rms, const RobustOptions& o) {
  return std::isfinite(fit_threshold) ? fit_threshold : NextThreshold(o, rms);
}

}  // namespace

Status ValidateWorkpieceConfig(const WorkpieceConfig& c) {
  SH_TRY(ValidateSegmentationConfig(c.segmentation));
  SH_TRY(ValidateRobustOptions(c.robust));
  if (!(c.plane_max_rms_mm > 0) || !(c.cylinder_max_rms_mm > 0) || !(c.cylinder_gain >= 1))
    return Status::Error(Code::kOutOfRange, "workpiece: plane_max_rms_mm %g, cylinder_max_rms_mm %g, gain %g",
                         c.plane_max_rms_mm, c.cylinder_max_rms_mm, c.cylinder_gain);
  if (c.max_fit_points < 100 || c.max_fit_points > limits::kMaxFitPoints)
    return Status::Error(Code::kOutOfRange, "workpiece.max_fit_points %d outside [100, %d]", c.max_fit_points,
                         limits::kMaxFitPoints);
  if (c.min_region_pixels < 9)
    return Status::Error(Code::kOutOfRange, "workpiece.min_region_pixels %d below 9", c.min_region_pixels);
  if (c.has_viewpoint && !c.viewpoint_mm.allFinite())
    return Status::Error(Code::kOutOfRange, "workpiece.viewpoint_mm is not finite");
  return Status::Ok();
}

Status WorkpieceModel::Configure(int width, int height, const WorkpieceConfig& config) {
  SH_TRY(ValidateWorkpieceConfig(config));
  SH_TRY(segmenter_.Configure(width, height, config.segmentation));
  const int outline = 2 * (width + height);
  SH_TRY(rectangle_.Configure(outline));
  config_ = config;
  width_ = width;
  height_ = height;
  primitive_ = std::make_unique<Primitive[]>(limits::kMaxPrimitives);
  points_ = std::make_unique<Eigen::Vector3d[]>(config.max_fit_points);
  normals_ = std::make_unique<Eigen::Vector3d[]>(config.max_fit_points);
  screen_ = std::make_unique<Eigen::Vector3d[]>(kFitScreenPoints);
  outline_ = std::make_unique<Eigen::Vector3d[]>(outline);
  column_top_ = std::make_unique<int[]>(width);
  column_bottom_ = std::make_unique<int[]>(width);
  count_ = 0;
  return Status::Ok();
}

// Strided sample of the region's pixels into points_ (and their cells' normals into normals_).
void WorkpieceModel::Gather(const PointGrid& grid, const Segment& s, int* points, int* normals) {
  const ImageView<const std::int32_t> labels = segmenter_.labels();
  const int stride = (s.pixels + config_.max_fit_points - 1) / config_.max_fit_points;
  int k = 0, kn = 0, i = 0;
  for (int y = s.y0; y <= s.y1; ++y) {
    const std::int32_t* row = labels.row(y);
    for (int x = s.x0; x <= s.x1; ++x) {
      if (row[x] != s.label || (i++ % stride) != 0 || k == config_.max_fit_points) continue;
      points_[k++] = grid.point_d(x, y);
      Eigen::Vector3f n;
      if (segmenter_.Normal(x, y, &n)) normals_[kn++] = n.cast<double>();
    }
  }
  *points = k;
  *normals = kn;
}

// Inliers over all pixels; the rectangle over the first and last inlier of every row and column.
void WorkpieceModel::FinishPlane(const PointGrid& grid, const Segment& s, double thr, Primitive* p) {
  const ImageView<const std::int32_t> labels = segmenter_.labels();
  for (int x = s.x0; x <= s.x1; ++x) column_top_[x] = column_bottom_[x] = -1;
  int k = 0, inliers = 0;
  for (int y = s.y0; y <= s.y1; ++y) {
    const std::int32_t* row = labels.row(y);
    int first = -1, last = -1;
    for (int x = s.x0; x <= s.x1; ++x) {
      if (row[x] != s.label) continue;
      if (!(std::fabs(p->normal.dot(grid.point_d(x, y) - p->point_mm)) <= thr)) continue;
      ++inliers;
      if (first < 0) first = x;
      last = x;
      if (column_top_[x] < 0) column_top_[x] = y;
      column_bottom_[x] = y;
    }
    if (first >= 0) outline_[k++] = grid.point_d(first, y);
    if (last > first) outline_[k++] = grid.point_d(last, y);
  }
  for (int x = s.x0; x <= s.x1; ++x) {
    if (column_top_[x] < 0) continue;
    outline_[k++] = grid.point_d(x, column_top_[x]);
    if (column_bottom_[x] > column_top_[x]) outline_[k++] = grid.point_d(x, column_bottom_[x]);
  }
  p->inliers = inliers;
  Result<PlaneRectangle> rect =
      rectangle_.Fit(std::span<const Eigen::Vector3d>(outline_.get(), k), p->normal, p->point_mm, thr);
  if (!rect.ok()) return;
  p->has_extent = true;
  p->extent_mm[0] = rect->extent_mm[0];
  p->extent_mm[1] = rect->extent_mm[1];
  for (int c = 0; c < 4; ++c) p->corners_mm[c] = rect->corners_mm[c];
}

void WorkpieceModel::FinishCylinder(const PointGrid& grid, const Segment& s, double thr, Primitive* p) {
  const ImageView<const std::int32_t> labels = segmenter_.labels();
  const Eigen::Vector3d a = p->axis_point_mm, d = p->axis_dir;
  double tmin = std::numeric_limits<double>::infinity(), tmax = -tmin;
  int inliers = 0;
  for (int y = s.y0; y <= s.y1; ++y) {
    const std::int32_t* row = labels.row(y);
    for (int x = s.x0; x <= s.x1; ++x) {
      if (row[x] != s.label) continue;
      const Eigen::Vector3d q = grid.point_d(x, y) - a;
      const double t = q.dot(d);
      if (!(std::fabs((q - t * d).norm() - p->radius_mm) <= thr)) continue;
      ++inliers;
      tmin = std::min(tmin, t);
      tmax = std::max(tmax, t);
    }
  }
  p->inliers = inliers;
  if (inliers > 0) {
    p->length_mm = tmax - tmin;
    p->axis_point_mm = a + 0.5 * (tmin + tmax) * d;
  }
}

void WorkpieceModel::FinishQuadric(const PointGrid& grid, const Segment& s, const QuadricFit& q,
                                   Primitive* p) {
  const ImageView<const std::int32_t> labels = segmenter_.labels();
  const double thr = Threshold(q.threshold_mm, q.rms_mm, config_.quadric.robust);
  int inliers = 0;
  for (int y = s.y0; y <= s.y1; ++y) {
    const std::int32_t* row = labels.row(y);
    for (int x = s.x0; x <= s.x1; ++x)
      if (row[x] == s.label && q.SampsonDistance(grid.point_d(x, y)) <= thr) ++inliers;
  }
  p->inliers = inliers;
}

Status WorkpieceModel::Run(const PointGrid& grid, WorkpieceStats* stats) {
  WorkpieceStats st;
  SH_TRY(SegmentSurfaces(grid, &st));
  SH_TRY(FitPrimitives(grid, &st));
  if (stats) *stats = st;
  return Status::Ok();
}

void WorkpieceModel::SetViewpoint(const Eigen::Vector3d& viewpoint_mm) {
  config_.has_viewpoint = true;
  config_.viewpoint_mm = viewpoint_mm;
}

Status WorkpieceModel::SegmentSurfaces(const PointGrid& grid, WorkpieceStats* stats) {
  if (!primitive_) return Status::Error(Code::kFailedPrecondition, "workpiece model: not configured");
  count_ = 0;
  segmented_ = false;
  SegmentationStats seg;
  SH_TRY(segmenter_.Run(grid, &seg));
  segmented_ = true;
  if (stats) stats->segmentation = seg;
  return Status::Ok();
}

Status WorkpieceModel::FitPrimitives(const PointGrid& grid, WorkpieceStats* stats) {
  if (!segmented_) return Status::Error(Code::kFailedPrecondition, "workpiece model: fit before segment");
  WorkpieceStats st;
  if (stats) st.segmentation = stats->segmentation;
  count_ = 0;
  for (int i = 0; i < segmenter_.region_count(); ++i) {
    const Segment& s = segmenter_.region(i);
    if (s.pixels < config_.min_region_pixels) {
      ++st.unfitted;
      continue;
    }
    int k = 0, kn = 0;
    Gather(grid, s, &k, &kn);
    const std::span<const Eigen::Vector3d> pts(points_.get(), k), nrm(normals_.get(), kn);
    Primitive& p = primitive_[count_];
    p = Primitive();
    p.region = s.label;
    p.points = s.pixels;
    const Result<PlaneFit> plane = FitPlane(pts, config_.robust);
    if (plane.ok()) p.plane_rms_mm = plane->rms_mm;
    bool done = false;
    if (plane.ok() && plane->rms_mm <= config_.plane_max_rms_mm) {
      // planar within tolerance
    } else {
      Result<CylinderFit> cyl = Status::Error(Code::kInvalidArgument, "no cylinder");
      if (s.surface == Segment::Surface::kCylinder) {
        CylinderFit init;
        init.axis_dir = s.axis_dir;
        init.axis_point_mm = s.axis_point_mm;
        init.radius_mm = s.radius_mm;
        cyl = RefineCylinder(pts, init, config_.cylinder);
      }
      if (!cyl.ok()) {
        // Screen on a small strided sample (a curved region that is no cylinder fails fast), then
        // refine on the full sample.
        const int stride = (k + kFitScreenPoints - 1) / kFitScreenPoints;
        int m = 0;
        for (int j = 0; j < k; j += stride) screen_[m++] = points_[j];
        cyl = FitCylinder(std::span<const Eigen::Vector3d>(screen_.get(), m), nrm, config_.cylinder);
        if (cyl.ok() && cyl->rms_mm <= 2 * config_.cylinder_max_rms_mm)
          cyl = RefineCylinder(pts, *cyl, config_.cylinder);
      }
      if (cyl.ok() && cyl->rms_mm <= config_.cylinder_max_rms_mm &&
          (!plane.ok() || cyl->rms_mm * config_.cylinder_gain <= plane->rms_mm)) {
        p.type = Primitive::Type::kCylinder;
        p.rms_mm = cyl->rms_mm;
        p.axis_dir = cyl->axis_dir;
        p.axis_point_mm = cyl->axis_point_mm;
        p.radius_mm = cyl->radius_mm;
        p.length_mm = cyl->length_mm;
        p.point_mm = cyl->axis_point_mm;
        FinishCylinder(grid, s, Threshold(cyl->threshold_mm, cyl->rms_mm, config_.cylinder.robust), &p);
        ++st.cylinders;
        done = true;
      } else {
        const Result<QuadricFit> quad = FitQuadric(pts, config_.quadric);
        if (quad.ok()) {
          p.type = Primitive::Type::kQuadric;
          p.rms_mm = quad->rms_mm;
          p.point_mm = quad->centroid_mm;
          for (int c = 0; c < 10; ++c) p.quadric[c] = quad->q[c];
          FinishQuadric(grid, s, *quad, &p);
          ++st.quadrics;
          done = true;
        }
      }
    }
    if (!done) {
      if (!plane.ok()) {  // nothing explains the region
        ++st.unfitted;
        continue;
      }
      p.type = Primitive::Type::kPlane;
      p.rms_mm = plane->rms_mm;
      p.normal = plane->normal;
      p.point_mm = plane->point_mm;
      if (config_.has_viewpoint && p.normal.dot(config_.viewpoint_mm - p.point_mm) < 0) p.normal = -p.normal;
      FinishPlane(grid, s, Threshold(plane->threshold_mm, plane->rms_mm, config_.robust), &p);
      ++st.planes;
    }
    ++count_;
  }
  if (stats) *stats = st;
  return Status::Ok();
}

}  // namespace seamhead
