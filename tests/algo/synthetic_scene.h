// Test scenes for the workpiece algorithms: a pinhole camera casts one ray per pixel onto planes,
// boxes and finite cylinders (robot frame, mm) and gives an organized point grid (NaN where no hit)
// with depth noise along the ray and gross outliers, or a disparity map for a given baseline.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

namespace seamhead::test {

struct Camera {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  Eigen::Matrix3d world_from_cam = Eigen::Matrix3d::Identity();  // columns: camera x (right), y (down), z
  double f = 1000, cx = 640, cy = 512;
  int width = 1280, height = 1024;

  static Camera LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, int width, int height,
                       double f, const Eigen::Vector3d& up = Eigen::Vector3d::UnitZ()) {
    Camera c;
    c.centre = eye;
    const Eigen::Vector3d z = (target - eye).normalized();
    const Eigen::Vector3d x = z.cross(up).normalized();  // right
    const Eigen::Vector3d y = z.cross(x);                // down
    c.world_from_cam.col(0) = x;
    c.world_from_cam.col(1) = y;
    c.world_from_cam.col(2) = z;
    c.f = f;
    c.cx = (width - 1) / 2.0;
    c.cy = (height - 1) / 2.0;
    c.width = width;
    c.height = height;
    return c;
  }
  Eigen::Vector3d Ray(double x, double y) const {
    return (world_from_cam * Eigen::Vector3d((x - cx) / f, (y - cy) / f, 1.0)).normalized();
  }
};

struct Shape {
  enum Kind { kPlane, kBox, kCylinder, kEllipsoid } kind = kPlane;
  // plane: point, normal; bounded to |u| <= half.x, |v| <= half.y in its (u, v) basis when bounded.
  Eigen::Vector3d point = Eigen::Vector3d::Zero(), normal = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d u = Eigen::Vector3d::UnitX(), v = Eigen::Vector3d::UnitY();
  Eigen::Vector3d half = Eigen::Vector3d::Zero();  // box: half sizes along (u, v, normal); plane: bounds
  bool bounded = false;
  // cylinder: point = middle of the axis, normal = axis direction, radius, half.z = half length.
  double radius = 0;

  static Shape Plane(const Eigen::Vector3d& p, const Eigen::Vector3d& n) {
    Shape s;
    s.kind = kPlane;
    s.point = p;
    s.normal = n.normalized();
    s.u = s.normal.unitOrthogonal();
    s.v = s.normal.cross(s.u);
    return s;
  }
  static Shape Box(const Eigen::Vector3d& centre, const Eigen::Matrix3d& axes, const Eigen::Vector3d& half) {
    Shape s;
    s.kind = kBox;
    s.point = centre;
    s.u = axes.col(0);
    s.v = axes.col(1);
    s.normal = axes.col(2);
    s.half = half;
    return s;
  }
  static Shape Cylinder(const Eigen::Vector3d& middle, const Eigen::Vector3d& axis, double r, double length) {
    Shape s;
    s.kind = kCylinder;
    s.point = middle;
    s.normal = axis.normalized();
    s.radius = r;
    s.half = Eigen::Vector3d(0, 0, length / 2);
    return s;
  }

  // ellipsoid: point = centre, semi-axes half along (u, v, normal).
  static Shape Ellipsoid(const Eigen::Vector3d& centre, const Eigen::Matrix3d& axes,
                         const Eigen::Vector3d& semi) {
    Shape s = Box(centre, axes, semi);
    s.kind = kEllipsoid;
    return s;
  }

  // Nearest hit distance along the unit ray o + t d, t > 0.
  bool Hit(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double* t_out) const {
    constexpr double kInf = std::numeric_limits<double>::infinity();
    if (kind == kPlane) {
      const double den = d.dot(normal);
      if (std::fabs(den) < 1e-12) return false;
      const double t = (point - o).dot(normal) / den;
      if (t <= 0) return false;
      if (bounded) {
        const Eigen::Vector3d q = o + t * d - point;
        if (std::fabs(q.dot(u)) > half.x() || std::fabs(q.dot(v)) > half.y()) return false;
      }
      *t_out = t;
      return true;
    }
    if (kind == kBox) {
      const Eigen::Vector3d axes[3] = {u, v, normal};
      double t0 = -kInf, t1 = kInf;
      for (int k = 0; k < 3; ++k) {
        const double oc = (o - point).dot(axes[k]), dc = d.dot(axes[k]);
        if (std::fabs(dc) < 1e-12) {
          if (std::fabs(oc) > half(k)) return false;
          continue;
        }
        double a = (-half(k) - oc) / dc, b = (half(k) - oc) / dc;
        if (a > b) std::swap(a, b);
        t0 = std::max(t0, a);
        t1 = std::min(t1, b);
      }
      if (t0 > t1 || t0 <= 0) return false;
      *t_out = t0;
      return true;
    }
    if (kind == kEllipsoid) {
      const Eigen::Vector3d q = o - point;
      const Eigen::Vector3d os(q.dot(u) / half.x(), q.dot(v) / half.y(), q.dot(normal) / half.z());
      const Eigen::Vector3d ds(d.dot(u) / half.x(), d.dot(v) / half.y(), d.dot(normal) / half.z());
      const double A = ds.squaredNorm(), B = 2 * os.dot(ds), C = os.squaredNorm() - 1,
                   disc = B * B - 4 * A * C;
      if (disc < 0) return false;
      const double t0 = (-B - std::sqrt(disc)) / (2 * A), t1 = (-B + std::sqrt(disc)) / (2 * A);
      const double t = t0 > 0 ? t0 : t1;
      if (t <= 0) return false;
      *t_out = t;
      return true;
    }
    // Cylinder: lateral surface, then the two caps.
    double best = kInf;
    const Eigen::Vector3d oc = o - point;
    const Eigen::Vector3d dp = d - d.dot(normal) * normal, op = oc - oc.dot(normal) * normal;
    const double A = dp.squaredNorm(), B = 2 * dp.dot(op), C = op.squaredNorm() - radius * radius;
    const double disc = B * B - 4 * A * C;
    if (A > 1e-12 && disc >= 0) {
      for (double sgn : {-1.0, 1.0}) {
        const double t = (-B + sgn * std::sqrt(disc)) / (2 * A);
        if (t > 0 && std::fabs((oc + t * d).dot(normal)) <= half.z() && t < best) best = t;
      }
    }
    for (double sgn : {-1.0, 1.0}) {
      const Eigen::Vector3d c = point + sgn * half.z() * normal;
      const double den = d.dot(normal);
      if (std::fabs(den) < 1e-12) continue;
      const double t = (c - o).dot(normal) / den;
      if (t > 0 && (o + t * d - c).norm() <= radius && t < best) best = t;
    }
    if (best == kInf) return false;
    *t_out = best;
    return true;
  }
};

struct Rendered {
  std::vector<float> xyz;     // width * height * 3, NaN where no hit
  std::vector<int> shape;     // index of the shape hit, -1 none
  std::vector<double> depth;  // camera z of the noise-free hit, NaN none
  int width = 0, height = 0;
};

struct Noise {
  double sigma_mm = 0;          // along the ray
  double outlier_fraction = 0;  // gross errors of 2..10 mm along the ray, either sign
  unsigned seed = 7;
};

inline Rendered Render(const std::vector<Shape>& shapes, const Camera& cam, const Noise& noise = {}) {
  Rendered r;
  r.width = cam.width;
  r.height = cam.height;
  const std::size_t n = static_cast<std::size_t>(cam.width) * cam.height;
  r.xyz.assign(3 * n, std::numeric_limits<float>::quiet_NaN());
  r.shape.assign(n, -1);
  r.depth.assign(n, std::numeric_limits<double>::quiet_NaN());
  std::mt19937 rng(noise.seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  for (int y = 0; y < cam.height; ++y)
    for (int x = 0; x < cam.width; ++x) {
      const Eigen::Vector3d d = cam.Ray(x, y);
      double best = std::numeric_limits<double>::infinity();
      int hit = -1;
      for (std::size_t k = 0; k < shapes.size(); ++k) {
        double t;
        if (shapes[k].Hit(cam.centre, d, &t) && t < best) {
          best = t;
          hit = static_cast<int>(k);
        }
      }
      const std::size_t i = static_cast<std::size_t>(y) * cam.width + x;
      if (hit < 0) continue;
      r.depth[i] = best * d.dot(cam.world_from_cam.col(2));
      double t = best + noise.sigma_mm * gauss(rng);
      if (noise.outlier_fraction > 0 && uni(rng) < noise.outlier_fraction)
        t += (uni(rng) < 0.5 ? -1 : 1) * (2 + 8 * uni(rng));
      const Eigen::Vector3d p = cam.centre + t * d;
      r.xyz[3 * i + 0] = static_cast<float>(p.x());
      r.xyz[3 * i + 1] = static_cast<float>(p.y());
      r.xyz[3 * i + 2] = static_cast<float>(p.z());
      r.shape[i] = hit;
    }
  return r;
}

}  // namespace seamhead::test
