#include "algo/seam_intersect.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "algo/geometry.h"

namespace seamhead {

namespace {

Status CheckConfig(const IntersectionConfig& c, const Box3& roi, IntersectionCurve* curve) {
  if (!curve || curve->capacity() == 0)
    return Status::Error(Code::kInvalidArgument, "intersection: no configured output curve");
  if (!(c.spacing_mm >= 0.01 && c.spacing_mm <= 100))
    return Status::Error(Code::kOutOfRange, "intersection: spacing %g mm outside [0.01, 100]", c.spacing_mm);
  if (!(c.min_angle_deg >= 0 && c.min_angle_deg < 90))
    return Status::Error(Code::kOutOfRange, "intersection: min_angle_deg %g outside [0, 90)",
                         c.min_angle_deg);
  if (c.dense_steps < 64 || c.dense_steps > 65536)
    return Status::Error(Code::kOutOfRange, "intersection: dense_steps %d outside [64, 65536]",
                         c.dense_steps);
  if (c.min_piece_samples < 1)
    return Status::Error(Code::kOutOfRange, "intersection: min_piece_samples %d, need at least 1",
                         c.min_piece_samples);
  if (!roi.min_mm.allFinite() || !roi.max_mm.allFinite() || !(roi.max_mm.array() > roi.min_mm.array()).all())
    return Status::Error(Code::kInvalidArgument, "intersection: region of interest is empty or not finite");
  return Status::Ok();
}

// Appends samples to the curve, a piece per run of seen samples; short runs are dropped.
class Emitter {
 public:
  Emitter(IntersectionCurve* curve, const SeenBy& seen, int min_samples)
      : curve_(curve), seen_(seen), min_(min_samples) {}
  Status Add(const Eigen::Vector3d& p, const Eigen::Vector3d& t) {
    const bool seen = seen_(p);
    if (added_++ == 0) first_seen_ = seen;
    if (!seen) {
      split_ = true;
      Flush(false);
      return Status::Ok();
    }
    if (!open_) {
      if (!curve_->BeginPiece())
        return Status::Error(Code::kResourceExhausted, "intersection: more than %d pieces",
                             limits::kMaxSeamPieces);
      open_ = true;
    }
    if (!curve_->Add(CurveSample{p, t}))
      return Status::Error(Code::kResourceExhausted,
                           "intersection: more than %d samples; raise the spacing or shrink the box",
                           curve_->capacity());
    return Status::Ok();
  }
  void Flush(bool closed) {
    if (!open_) return;
    if (curve_->open_size() < min_)
      curve_->DropPiece();
    else
      curve_->EndPiece(closed);
    open_ = false;
  }
  bool split() const { return split_; }
  bool open() const { return open_; }
  bool first_seen() const { return first_seen_; }

 private:
  IntersectionCurve* curve_;
  SeenBy seen_;
  int min_;
  bool open_ = false, split_ = false, first_seen_ = false;
  int added_ = 0;
};

}  // namespace

bool NearBothPointSets::Test(const void* self, const Eigen::Vector3d& p) {
  const NearBothPointSets& s = *static_cast<const NearBothPointSets*>(self);
  const double r2 = s.radius_mm * s.radius_mm;
  auto near = [&](std::span<const Eigen::Vector3d> set) {
    for (const Eigen::Vector3d& q : set)
      if ((q - p).squaredNorm() <= r2) return true;
    return false;
  };
  return near(s.a) && near(s.b);
}

Result<Line3> IntersectPlanes(const Primitive& a, const Primitive& b, double min_angle_deg) {
  if (a.type != Primitive::Type::kPlane || b.type != Primitive::Type::kPlane)
    return Status::Error(Code::kInvalidArgument, "plane intersection: regions %d and %d are a %s and a %s",
                         a.region, b.region, TypeName(a.type), TypeName(b.type));
  const double la = a.normal.norm(), lb = b.normal.norm();
  if (!(la > 0.5) || !(lb > 0.5) || !a.point_mm.allFinite() || !b.point_mm.allFinite())
    return Status::Error(Code::kInvalidArgument, "plane intersection: regions %d and %d: bad normal or point",
                         a.region, b.region);
  const Eigen::Vector3d n1 = a.normal / la, n2 = b.normal / lb;
  const Eigen::Vector3d u = n1.cross(n2);
  const double angle = std::atan2(u.norm(), std::abs(n1.dot(n2))) * kRadToDeg;
  if (!(angle >= min_angle_deg))
    return Status::Error(
        Code::kInvalidArgument,
        "plane intersection: regions %d and %d are parallel within %.2f deg (need >= %g deg)", a.region,
        b.region, angle, min_angle_deg);
  const double d1 = n1.dot(a.point_mm), d2 = n2.dot(b.point_mm);
  const Eigen::Vector3d x0 = (d1 * n2.cross(u) + d2 * u.cross(n1)) / u.squaredNorm();
  Line3 line;
  line.direction = u.normalized();
  // Deterministic orientation: the largest component positive.
  int k;
  line.direction.cwiseAbs().maxCoeff(&k);
  if (line.direction[k] < 0) line.direction = -line.direction;
  const Eigen::Vector3d mid = 0.5 * (a.point_mm + b.point_mm);
  line.point_mm = x0 + (mid - x0).dot(line.direction) * line.direction;
  return line;
}

Status IntersectPlanesInBox(const Primitive& a, const Primitive& b, const Box3& roi, const SeenBy& seen,
                            const IntersectionConfig& config, IntersectionCurve* curve) {
  SH_TRY(CheckConfig(config, roi, curve));
  curve->clear();
  SH_ASSIGN_OR_RETURN(const Line3 line, IntersectPlanes(a, b, config.min_angle_deg));
  // Slab clipping of x0 + t u to the box.
  double t0 = -INFINITY, t1 = INFINITY;
  for (int k = 0; k < 3; ++k) {
    const double o = line.point_mm[k], d = line.direction[k];
    if (std::abs(d) < 1e-12) {
      if (o < roi.min_mm[k] || o > roi.max_mm[k]) return Status::Ok();
      continue;
    }
    double ta = (roi.min_mm[k] - o) / d, tb = (roi.max_mm[k] - o) / d;
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  if (!(t1 >= t0)) return Status::Ok();
  Emitter out(curve, seen, config.min_piece_samples);
  const int steps = static_cast<int>(std::floor((t1 - t0) / config.spacing_mm + 1e-9));
  for (int i = 0; i <= steps; ++i)
    SH_TRY(out.Add(line.point_mm + (t0 + i * config.spacing_mm) * line.direction, line.direction));
  out.Flush(false);
  return Status::Ok();
}

namespace {

struct CylinderPair {
  Eigen::Vector3d ab, db, e1, e2;  // branch: axis point, axis, frame around it
  double rb;
  Eigen::Vector3d ah, dh;  // header
  double rh;
  Box3 roi;
  // The point of the branch's generator at angle phi on the header, inside the box, nearest to the
  // branch's middle; false if there is none.
  bool At(double phi, Eigen::Vector3d* p) const {
    const Eigen::Vector3d q = ab + rb * (std::cos(phi) * e1 + std::sin(phi) * e2);
    const Eigen::Vector3d A = db.cross(dh), B = (q - ah).cross(dh);
    const double a = A.squaredNorm(), b = A.dot(B), c = B.squaredNorm() - rh * rh;
    const double disc = b * b - a * c;
    if (disc < 0 || !(a > 0)) return false;
    const double sq = std::sqrt(disc);
    const double s1 = (-b - sq) / a, s2 = (-b + sq) / a;
    const Eigen::Vector3d p1 = q + s1 * db, p2 = q + s2 * db;
    const bool in1 = roi.Contains(p1), in2 = roi.Contains(p2);
    if (!in1 && !in2) return false;
    *p = in1 && (!in2 || std::abs(s1) <= std::abs(s2)) ? p1 : p2;
    return true;
  }
};

}  // namespace

Status IntersectCylindersInBox(const Primitive& a, const Primitive& b, const Box3& roi, const SeenBy& seen,
                               const IntersectionConfig& config, IntersectionCurve* curve) {
  SH_TRY(CheckConfig(config, roi, curve));
  curve->clear();
  if (a.type != Primitive::Type::kCylinder || b.type != Primitive::Type::kCylinder)
    return Status::Error(Code::kInvalidArgument, "cylinder intersection: regions %d and %d are a %s and a %s",
                         a.region, b.region, TypeName(a.type), TypeName(b.type));
  if (!(a.radius_mm > 0) || !(b.radius_mm > 0) || !(a.axis_dir.norm() > 0.5) || !(b.axis_dir.norm() > 0.5) ||
      !a.axis_point_mm.allFinite() || !b.axis_point_mm.allFinite())
    return Status::Error(Code::kInvalidArgument,
                         "cylinder intersection: regions %d and %d: radius, axis or axis point not valid",
                         a.region, b.region);
  const Primitive& branch = a.radius_mm <= b.radius_mm ? a : b;
  const Primitive& header = a.radius_mm <= b.radius_mm ? b : a;
  CylinderPair cp;
  cp.ab = branch.axis_point_mm;
  cp.db = branch.axis_dir.normalized();
  cp.rb = branch.radius_mm;
  cp.ah = header.axis_point_mm;
  cp.dh = header.axis_dir.normalized();
  cp.rh = header.radius_mm;
  cp.roi = roi;
  const double angle = std::atan2(cp.db.cross(cp.dh).norm(), std::abs(cp.db.dot(cp.dh))) * kRadToDeg;
  if (!(angle >= config.min_angle_deg))
    return Status::Error(
        Code::kInvalidArgument,
        "cylinder intersection: axes of regions %d and %d are parallel within %.2f deg (need >= "
        "%g deg)",
        a.region, b.region, angle, config.min_angle_deg);
  Eigen::Vector3d e1 = cp.dh - cp.dh.dot(cp.db) * cp.db;
  cp.e1 = e1.normalized();
  cp.e2 = cp.db.cross(cp.e1);

  const int N = config.dense_steps;
  const double step = 2 * M_PI / N;
  Eigen::Vector3d p;
  int first_gap = -1;
  for (int k = 0; k < N && first_gap < 0; ++k)
    if (!cp.At(k * step, &p)) first_gap = k;
  const bool ring = first_gap < 0;
  const int start = ring ? 0 : first_gap;
  Emitter out(curve, seen, config.min_piece_samples);
  auto tangent = [&](double phi, const Eigen::Vector3d& at) {
    Eigen::Vector3d q0, q1;
    const double h = 0.05 * step;
    const bool ok0 = cp.At(phi - h, &q0), ok1 = cp.At(phi + h, &q1);
    Eigen::Vector3d d = Eigen::Vector3d::UnitX();
    if (ok0 && ok1)
      d = q1 - q0;
    else if (ok1)
      d = q1 - at;
    else if (ok0)
      d = at - q0;
    const double n = d.norm();
    return n > 0 ? Eigen::Vector3d(d / n) : Eigen::Vector3d::UnitX();
  };
  // Walk the dense angles once around from `start`; every run of roots is resampled along its arc length,
  // the point at each target recomputed exactly from the interpolated angle.
  double ring_length = INFINITY;
  if (ring) {
    ring_length = 0;
    Eigen::Vector3d q0, q1;
    (void)cp.At(0, &q0);
    for (int j = 1; j <= N; ++j) {
      (void)cp.At(j * step, &q1);
      ring_length += (q1 - q0).norm();
      q0 = q1;
    }
  }
  int k = start;
  const int end = start + N;
  while (k < end) {
    if (!cp.At(k * step, &p)) {
      ++k;
      continue;
    }
    SH_TRY(out.Add(p, tangent(k * step, p)));
    Eigen::Vector3d prev = p;
    double length = 0, target = config.spacing_mm;
    int j = k;
    const int limit = ring ? end : end - 1;  // a ring's last segment returns to its first point
    while (j < limit && target < ring_length - 0.5 * config.spacing_mm) {
      Eigen::Vector3d next;
      if (!cp.At((j + 1) * step, &next)) break;
      const double seg = (next - prev).norm();
      while (seg > 0 && target <= length + seg && target < ring_length - 0.5 * config.spacing_mm) {
        const double phi = (j + (target - length) / seg) * step;
        Eigen::Vector3d q;
        if (!cp.At(phi, &q)) q = prev + (target - length) / seg * (next - prev);
        SH_TRY(out.Add(q, tangent(phi, q)));
        target += config.spacing_mm;
      }
      length += seg;
      prev = next;
      ++j;
    }
    if (ring && out.split() && out.first_seen() && out.open()) {
      out.Flush(false);
      curve->JoinLastToFirst();  // the ring's start lies inside a seen run
    } else {
      out.Flush(ring && !out.split());
    }
    k = ring ? end : j + 1;
  }
  out.Flush(false);
  return Status::Ok();
}

}  // namespace seamhead
