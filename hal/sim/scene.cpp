#include "hal/sim/scene.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace seamhead::sim {
namespace {

// Intersections in the primitive's local frame; return t or +inf and the
// local normal.
constexpr double kInf = std::numeric_limits<double>::infinity();

double HitPlane(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Primitive& prim, double t_min,
                Eigen::Vector3d* n) {
  if (std::abs(d.z()) < 1e-12) return kInf;
  const double t = -o.z() / d.z();
  if (t <= t_min) return kInf;
  const Eigen::Vector3d p = o + t * d;
  const Eigen::Vector3d& size = prim.size;
  if (size.x() > 0 && std::abs(p.x()) > 0.5 * size.x()) return kInf;
  if (size.y() > 0 && std::abs(p.y()) > 0.5 * size.y()) return kInf;
  if (prim.InGap(p)) return kInf;
  *n = Eigen::Vector3d(0, 0, 1);
  return t;
}

double HitBox(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& size, double t_min,
              Eigen::Vector3d* n) {
  double t0 = -kInf, t1 = kInf;
  int axis0 = -1, axis1 = -1;
  for (int a = 0; a < 3; ++a) {
    const double h = 0.5 * size[a];
    if (std::abs(d[a]) < 1e-15) {
      if (o[a] < -h || o[a] > h) return kInf;
      continue;
    }
    double ta = (-h - o[a]) / d[a], tb = (h - o[a]) / d[a];
    if (ta > tb) std::swap(ta, tb);
    if (ta > t0) {
      t0 = ta;
      axis0 = a;
    }
    if (tb < t1) {
      t1 = tb;
      axis1 = a;
    }
    if (t0 > t1) return kInf;
  }
  double t = t0;
  int axis = axis0;
  if (t <= t_min) {
    t = t1;
    axis = axis1;
  }
  if (t <= t_min || axis < 0) return kInf;
  *n = Eigen::Vector3d::Zero();
  (*n)[axis] = 1.0;
  return t;
}

double HitCylinder(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Primitive& prim, double t_min,
                   Eigen::Vector3d* n) {
  const double r = prim.size.x(), half = 0.5 * prim.size.z();
  // The ring gap: the side is open there (the ray goes on to the far wall's inside).
  const double gap_lo = prim.gap.enabled ? prim.gap.z_mm - 0.5 * prim.gap.width_start_mm : kInf;
  const double gap_hi = prim.gap.enabled ? prim.gap.z_mm + 0.5 * prim.gap.width_start_mm : -kInf;
  double best = kInf;
  const double a = d.x() * d.x() + d.y() * d.y();
  if (a > 1e-15) {
    const double b = 2 * (o.x() * d.x() + o.y() * d.y());
    const double c = o.x() * o.x() + o.y() * o.y() - r * r;
    const double disc = b * b - 4 * a * c;
    if (disc >= 0) {
      const double s = std::sqrt(disc);
      for (double t : {(-b - s) / (2 * a), (-b + s) / (2 * a)}) {
        if (t <= t_min || t >= best) continue;
        const Eigen::Vector3d p = o + t * d;
        if (std::abs(p.z()) > half || (p.z() > gap_lo && p.z() < gap_hi)) continue;
        best = t;
        *n = Eigen::Vector3d(p.x(), p.y(), 0).normalized();
      }
    }
  }
  if (std::abs(d.z()) > 1e-15) {
    for (double zc : {-half, half}) {
      const double t = (zc - o.z()) / d.z();
      if (t <= t_min || t >= best) continue;
      const Eigen::Vector3d p = o + t * d;
      if (p.x() * p.x() + p.y() * p.y() > r * r) continue;
      best = t;
      *n = Eigen::Vector3d(0, 0, 1);
    }
  }
  return best;
}

// Largest |slope| and |curvature| of a plane gap's centre curve.
double GapMaxSlope(const Gap& g) {
  return g.amplitude_mm > 0 ? g.amplitude_mm * 2 * M_PI / g.period_mm : 0.0;
}
double GapMaxCurvature(const Gap& g) {
  return g.amplitude_mm > 0 ? g.amplitude_mm * std::pow(2 * M_PI / g.period_mm, 2) : 0.0;
}

}  // namespace

const char* SeamTruthTypeName(SeamTruth::Type type) {
  switch (type) {
    case SeamTruth::Type::kButt:
      return "butt";
    case SeamTruth::Type::kFillet:
      return "fillet";
    case SeamTruth::Type::kLap:
      return "lap";
    case SeamTruth::Type::kSaddle:
      return "saddle";
  }
  return "unknown";
}

double Primitive::GapCentreX(double y) const {
  if (gap.amplitude_mm <= 0) return gap.offset_mm;
  return gap.offset_mm + gap.amplitude_mm * std::sin(2 * M_PI * y / gap.period_mm + gap.phase_rad);
}

double Primitive::GapSlope(double y) const {
  if (gap.amplitude_mm <= 0) return 0;
  const double k = 2 * M_PI / gap.period_mm;
  return gap.amplitude_mm * k * std::cos(k * y + gap.phase_rad);
}

double Primitive::GapWidthAt(double y) const {
  if (type != Type::kPlane || size.y() <= 0) return gap.width_start_mm;
  const double f = std::clamp(y / size.y() + 0.5, 0.0, 1.0);
  return gap.width_start_mm + f * (gap.width_end_mm - gap.width_start_mm);
}

double Primitive::GapNearestY(double x, double y, double* distance) const {
  double s = y;
  if (gap.amplitude_mm > 0) {
    // Newton on g(s) = (c(s) - x) c'(s) + (s - y), the derivative of half the squared distance.
    const double k = 2 * M_PI / gap.period_mm, a = gap.amplitude_mm;
    for (int it = 0; it < 5; ++it) {
      const double sn = std::sin(k * s + gap.phase_rad), cs = std::cos(k * s + gap.phase_rad);
      const double c = gap.offset_mm + a * sn, c1 = a * k * cs, c2 = -a * k * k * sn;
      const double g = (c - x) * c1 + (s - y);
      const double g1 = std::max(0.1, c1 * c1 + (c - x) * c2 + 1);
      const double step = g / g1;
      s -= step;
      if (std::abs(step) < 1e-9) break;
    }
  }
  if (distance) *distance = std::hypot(x - GapCentreX(s), y - s);
  return s;
}

double Primitive::GapEdgeDistance(const Eigen::Vector3d& q, double at_least_mm) const {
  if (!gap.enabled) return kInf;
  if (type == Type::kCylinder) return std::abs(q.z() - gap.z_mm) - 0.5 * gap.width_start_mm;
  // Quick rejection: a point within D of the curve (perpendicular) lies within
  // D * sqrt(1 + slope^2) + curvature * D^2 / 2 of it along x.
  const double half_max = 0.5 * std::max(gap.width_start_mm, gap.width_end_mm);
  const double D = half_max + at_least_mm, m = GapMaxSlope(gap);
  const double h = std::abs(q.x() - GapCentreX(q.y()));
  if (h > D * std::sqrt(1 + m * m) + 0.5 * GapMaxCurvature(gap) * D * D) return at_least_mm;  // farther than D
  double d = 0;
  const double s = GapNearestY(q.x(), q.y(), &d);
  return d - 0.5 * GapWidthAt(s);
}

double Material::AlbedoAt(const Eigen::Vector3d& q) const {
  if (checker_mm <= 0 || checker_cols <= 0 || checker_rows <= 0) return albedo;
  const double u = q.x() / checker_mm + 0.5 * checker_cols, v = q.y() / checker_mm + 0.5 * checker_rows;
  if (u < 0 || v < 0 || u >= checker_cols || v >= checker_rows) return albedo;
  const int parity = (static_cast<int>(std::floor(u)) + static_cast<int>(std::floor(v))) & 1;
  return parity == 0 ? dark_albedo : albedo;
}

Status Scene::Add(const Primitive& p) {
  if (count_ >= limits::kMaxSceneObjects)
    return Status::Error(Code::kResourceExhausted, "scene has more than %d objects",
                         limits::kMaxSceneObjects);
  if (p.gap.enabled) {
    const Gap& g = p.gap;
    if (p.type == Primitive::Type::kBox)
      return Status::Error(Code::kInvalidArgument, "scene object %d: a box cannot have a gap", count_);
    if (!(g.width_start_mm > 0) || !(g.width_end_mm > 0))
      return Status::Error(Code::kInvalidArgument, "scene object %d: gap width must be positive", count_);
    if (p.type == Primitive::Type::kPlane) {
      if (p.size.x() <= 0 || p.size.y() <= 0)
        return Status::Error(Code::kInvalidArgument, "scene object %d: a gap needs a bounded plane", count_);
      if (g.amplitude_mm < 0 || (g.amplitude_mm > 0 && !(g.period_mm > 0)))
        return Status::Error(Code::kInvalidArgument, "scene object %d: gap amplitude %g / period %g", count_,
                             g.amplitude_mm, g.period_mm);
      // The nearest-point search needs a radius of curvature well above the gap.
      const double D = 0.5 * std::max(g.width_start_mm, g.width_end_mm) + 2.0;
      if (GapMaxCurvature(g) * D > 0.5)
        return Status::Error(Code::kInvalidArgument,
                             "scene object %d: gap curve bends tighter than its width", count_);
    } else if (std::abs(g.z_mm) + 0.5 * g.width_start_mm >= 0.5 * p.size.z()) {
      return Status::Error(Code::kInvalidArgument, "scene object %d: gap ring lies outside the cylinder",
                           count_);
    }
  }
  objects_[count_] = p;
  inverse_[count_] = p.pose.inverse();
  gap_count_ += p.gap.enabled;
  ++count_;
  return Status::Ok();
}

Status Scene::AddSeam(const SeamTruth& s) {
  if (seam_count_ >= kMaxSeams)
    return Status::Error(Code::kResourceExhausted, "scene has more than %d seams", kMaxSeams);
  const auto exists = [&](int i) { return i >= 0 && i < count_; };
  switch (s.source) {
    case SeamTruth::Source::kGapOf:
      if (!exists(s.object) || !objects_[s.object].gap.enabled)
        return Status::Error(Code::kInvalidArgument, "seam %d: object %d has no gap", seam_count_, s.object);
      break;
    case SeamTruth::Source::kLine:
      if (!((s.to_mm - s.from_mm).norm() > 1e-6))
        return Status::Error(Code::kInvalidArgument, "seam %d: line has no length", seam_count_);
      break;
    case SeamTruth::Source::kIntersection:
      if (!exists(s.object) || !exists(s.other) || s.object == s.other ||
          objects_[s.object].type != Primitive::Type::kCylinder ||
          objects_[s.other].type != Primitive::Type::kCylinder)
        return Status::Error(Code::kInvalidArgument, "seam %d: objects %d and %d are not two cylinders",
                             seam_count_, s.object, s.other);
      break;
  }
  seams_[seam_count_++] = s;
  return Status::Ok();
}

Status Scene::SetEnvironment(const Environment& e) {
  if (e.ambient && !(*e.ambient >= 0))
    return Status::Error(Code::kInvalidArgument, "scene environment: ambient %g is negative", *e.ambient);
  if (e.glow && !(e.glow_power >= 0))
    return Status::Error(Code::kInvalidArgument, "scene environment: glow power %g is negative",
                         e.glow_power);
  environment_ = e;
  return Status::Ok();
}

Status Scene::SetInterreflection(const Interreflection& r) {
  if (r.diffuse_samples < 0 || r.diffuse_samples > Interreflection::kMaxDiffuseSamples ||
      r.glossy_samples < 0 || r.glossy_samples > Interreflection::kMaxGlossySamples)
    return Status::Error(Code::kInvalidArgument,
                         "scene interreflection: %d diffuse / %d glossy samples (0..%d / 0..%d)",
                         r.diffuse_samples, r.glossy_samples, Interreflection::kMaxDiffuseSamples,
                         Interreflection::kMaxGlossySamples);
  interreflection_ = r;
  return Status::Ok();
}

bool Scene::Intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_min, double t_max,
                      Hit* hit) const {
  double best = t_max;
  bool found = false;
  for (int i = 0; i < count_; ++i) {
    const Eigen::Vector3d o = inverse_[i] * origin;
    const Eigen::Vector3d d = inverse_[i].linear() * dir;
    Eigen::Vector3d n_local;
    double t = kInf;
    switch (objects_[i].type) {
      case Primitive::Type::kPlane:
        t = HitPlane(o, d, objects_[i], t_min, &n_local);
        break;
      case Primitive::Type::kBox:
        t = HitBox(o, d, objects_[i].size, t_min, &n_local);
        break;
      case Primitive::Type::kCylinder:
        t = HitCylinder(o, d, objects_[i], t_min, &n_local);
        break;
    }
    if (t < best) {
      best = t;
      found = true;
      if (hit) {
        Eigen::Vector3d n = objects_[i].pose.linear() * n_local;
        if (n.dot(dir) > 0) n = -n;
        hit->t = t;
        hit->normal = n;
        hit->object = i;
        hit->local = o + t * d;
      }
    }
  }
  return found;
}

bool Scene::NearGap(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_max,
                    double margin_per_mm) const {
  if (gap_count_ == 0) return false;
  for (int i = 0; i < count_; ++i) {
    const Primitive& p = objects_[i];
    if (!p.gap.enabled) continue;
    const Eigen::Vector3d o = inverse_[i] * origin;
    const Eigen::Vector3d d = inverse_[i].linear() * dir;
    double ts[2] = {kInf, kInf};
    if (p.type == Primitive::Type::kPlane) {
      if (std::abs(d.z()) > 1e-12) ts[0] = -o.z() / d.z();
    } else {
      const double a = d.x() * d.x() + d.y() * d.y();
      const double b = 2 * (o.x() * d.x() + o.y() * d.y());
      const double c = o.x() * o.x() + o.y() * o.y() - p.size.x() * p.size.x();
      const double disc = b * b - 4 * a * c;
      if (a > 1e-15 && disc >= 0) {
        ts[0] = (-b - std::sqrt(disc)) / (2 * a);
        ts[1] = (-b + std::sqrt(disc)) / (2 * a);
      }
    }
    for (double t : ts) {
      if (!(t > 0) || t > t_max + 1e-6) continue;
      const Eigen::Vector3d q = o + t * d;
      const double margin = margin_per_mm * t;
      if (p.type == Primitive::Type::kPlane &&
          (std::abs(q.x()) > 0.5 * p.size.x() + margin || std::abs(q.y()) > 0.5 * p.size.y() + margin))
        continue;
      if (p.type == Primitive::Type::kCylinder && std::abs(q.z()) > 0.5 * p.size.z()) continue;
      if (std::abs(p.GapEdgeDistance(q, margin)) < margin) return true;
    }
  }
  return false;
}

}  // namespace seamhead::sim
