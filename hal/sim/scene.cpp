#include "hal/sim/scene.h"

#include <cmath>
#include <limits>

namespace seamhead::sim {
namespace {

// Intersections in the primitive's local frame; return t or +inf and the
// local normal.
constexpr double kInf = std::numeric_limits<double>::infinity();

double HitPlane(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& size, double t_min,
                Eigen::Vector3d* n) {
  if (std::abs(d.z()) < 1e-12) return kInf;
  const double t = -o.z() / d.z();
  if (t <= t_min) return kInf;
  const Eigen::Vector3d p = o + t * d;
  if (size.x() > 0 && std::abs(p.x()) > 0.5 * size.x()) return kInf;
  if (size.y() > 0 && std::abs(p.y()) > 0.5 * size.y()) return kInf;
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

double HitCylinder(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& size,
                   double t_min, Eigen::Vector3d* n) {
  const double r = size.x(), half = 0.5 * size.z();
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
        if (std::abs(p.z()) > half) continue;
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

}  // namespace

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
  objects_[count_] = p;
  inverse_[count_] = p.pose.inverse();
  ++count_;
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
        t = HitPlane(o, d, objects_[i].size, t_min, &n_local);
        break;
      case Primitive::Type::kBox:
        t = HitBox(o, d, objects_[i].size, t_min, &n_local);
        break;
      case Primitive::Type::kCylinder:
        t = HitCylinder(o, d, objects_[i].size, t_min, &n_local);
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

}  // namespace seamhead::sim
