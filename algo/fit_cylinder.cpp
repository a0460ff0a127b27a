#include "algo/fit_cylinder.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <cmath>
#include <limits>

namespace seamhead {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kInf = std::numeric_limits<double>::infinity();

using Vector5d = Eigen::Matrix<double, 5, 1>;
using Matrix5d = Eigen::Matrix<double, 5, 5>;

struct Cylinder {
  Eigen::Vector3d d, a;
  double r;
  double Residual(const Eigen::Vector3d& p) const {
    const Eigen::Vector3d q = p - a;
    return (q - q.dot(d) * d).norm() - r;
  }
};

// Truncated quadratic loss over the points; counts and sums the inliers.
double Loss(std::span<const Eigen::Vector3d> pts, const Cylinder& c, double thr, int* inliers, double* sum2) {
  const double t2 = thr * thr;
  double loss = 0, s2 = 0;
  int k = 0;
  for (const Eigen::Vector3d& p : pts) {
    const double e = c.Residual(p);
    const double e2 = e * e;
    if (e2 <= t2) {
      loss += e2;
      s2 += e2;
      ++k;
    } else {
      loss += t2;
    }
  }
  if (inliers) *inliers = k;
  if (sum2) *sum2 = s2;
  return loss;
}

// Moves the axis point to the foot of the centroid on the axis (same cylinder, small |t|).
void Recentre(Cylinder* c, const Eigen::Vector3d& centroid) {
  c->a += (centroid - c->a).dot(c->d) * c->d;
}

// Levenberg–Marquardt on the truncated loss with threshold thr; returns iterations used.
int Levenberg(std::span<const Eigen::Vector3d> pts, const Eigen::Vector3d& centroid, double thr,
              const CylinderOptions& o, Cylinder* c) {
  double mu = 1e-3;
  double loss = Loss(pts, *c, thr, nullptr, nullptr);
  const double t2 = thr * thr;
  int it = 0;
  for (; it < o.max_iterations; ++it) {
    const Eigen::Vector3d u = c->d.unitOrthogonal(), v = c->d.cross(u);
    Matrix5d H = Matrix5d::Zero();
    Vector5d g = Vector5d::Zero();
    for (const Eigen::Vector3d& p : pts) {
      const Eigen::Vector3d q = p - c->a;
      const double t = q.dot(c->d);
      const Eigen::Vector3d w = q - t * c->d;
      const double rho = w.norm();
      if (!(rho > 0)) continue;
      const double e = rho - c->r;
      if (e * e > t2) continue;
      const Eigen::Vector3d wh = w / rho;
      const double wu = wh.dot(u), wv = wh.dot(v);
      Vector5d j;
      j << -t * wu, -t * wv, -wu, -wv, -1.0;
      H.noalias() += j * j.transpose();
      g.noalias() += j * e;
    }
    bool improved = false;
    while (mu < 1e12) {
      Matrix5d A = H;
      A.diagonal() += mu * H.diagonal() + Vector5d::Constant(1e-12 * (H.trace() + 1e-30));
      const Vector5d step = A.ldlt().solve(-g);
      if (!step.allFinite()) {
        mu *= 4;
        continue;
      }
      Cylinder n = *c;
      n.d = (c->d + step(0) * u + step(1) * v).normalized();
      n.a = c->a + step(2) * u + step(3) * v;
      n.r = c->r + step(4);
      Recentre(&n, centroid);
      if (n.r > o.min_radius_mm) {
        const double nl = Loss(pts, n, thr, nullptr, nullptr);
        if (nl < loss) {
          const double gain = loss - nl;
          *c = n;
          loss = nl;
          mu = std::max(mu / 3, 1e-12);
          improved = true;
          if (gain <= 1e-12 * loss || step.norm() < 1e-12) return it + 1;
          break;
        }
      }
      mu *= 4;
    }
    if (!improved) break;
  }
  return it;
}

// Arc of normals on their great circle: 1/2 - sin(t) / (2t) is the share of the normals' scatter
// across their mean for an even spread over t; inverted by bisection on [0, pi].
double NormalArcDeg(double share) {
  double lo = 0, hi = kPi;
  for (int i = 0; i < 60; ++i) {
    const double m = 0.5 * (lo + hi);
    const double h = m > 1e-12 ? 0.5 - std::sin(m) / (2 * m) : 0.0;
    (h < share ? lo : hi) = m;
  }
  return 0.5 * (lo + hi) * 180 / kPi;
}

Status CheckPoints(std::span<const Eigen::Vector3d> points, Eigen::Vector3d* centroid) {
  if (points.size() < 6)
    return Status::Error(Code::kInvalidArgument, "cylinder fit: %zu points, need at least 6", points.size());
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (!points[i].allFinite())
      return Status::Error(Code::kInvalidArgument, "cylinder fit: point %zu is not finite", i);
    c += points[i];
  }
  *centroid = c / static_cast<double>(points.size());
  return Status::Ok();
}

Status ValidateOptions(const CylinderOptions& o) {
  SH_TRY(ValidateRobustOptions(o.robust));
  if (o.max_iterations < 1 || o.max_iterations > 500)
    return Status::Error(Code::kOutOfRange, "cylinder fit: max_iterations %d outside [1, 500]",
                         o.max_iterations);
  if (!(o.min_radius_mm > 0 && o.max_radius_mm > o.min_radius_mm && std::isfinite(o.max_radius_mm)))
    return Status::Error(Code::kOutOfRange, "cylinder fit: radius range [%g, %g] mm", o.min_radius_mm,
                         o.max_radius_mm);
  if (!(o.min_arc_deg >= 0 && o.min_arc_deg < 180) || !(o.min_sagitta_sigmas >= 0))
    return Status::Error(Code::kOutOfRange, "cylinder fit: min_arc_deg %g / min_sagitta_sigmas %g",
                         o.min_arc_deg, o.min_sagitta_sigmas);
  return Status::Ok();
}

Result<CylinderFit> Refine(std::span<const Eigen::Vector3d> pts, const Eigen::Vector3d& centroid, Cylinder c,
                           const CylinderOptions& o) {
  Recentre(&c, centroid);
  double thr = kInf, rms = 0;
  int inliers = 0, iterations = 0;
  for (int round = 0; round <= o.robust.refits; ++round) {
    iterations += Levenberg(pts, centroid, thr, o, &c);
    double s2 = 0;
    Loss(pts, c, thr, &inliers, &s2);
    if (inliers < 6)
      return Status::Error(Code::kInvalidArgument, "cylinder fit: %d of %zu points within %.3f mm, need 6",
                           inliers, pts.size(), thr);
    rms = std::sqrt(s2 / inliers);
    if (round < o.robust.refits) thr = NextThreshold(o.robust, rms);
  }
  if (!c.d.allFinite() || !c.a.allFinite() || !std::isfinite(c.r) || !std::isfinite(rms))
    return Status::Error(Code::kInternal, "cylinder fit: non-finite parameters");
  if (c.r > o.max_radius_mm)
    return Status::Error(
        Code::kInvalidArgument,
        "cylinder fit: radius %.0f mm above %.0f mm: the patch is (nearly) flat, not a cylinder", c.r,
        o.max_radius_mm);
  // Extent along the axis and arc around it, over the inliers.
  const Eigen::Vector3d u = c.d.unitOrthogonal(), v = c.d.cross(u);
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  double tmin = kInf, tmax = -kInf;
  for (const Eigen::Vector3d& p : pts) {
    if (!(std::fabs(c.Residual(p)) <= thr)) continue;
    const Eigen::Vector3d q = p - c.a;
    const double t = q.dot(c.d);
    tmin = std::min(tmin, t);
    tmax = std::max(tmax, t);
    const Eigen::Vector2d w(q.dot(u), q.dot(v));
    if (w.norm() > 0) mean += w.normalized();
  }
  double arc = 2 * kPi;
  if (mean.norm() > 0.05 * inliers) {
    const Eigen::Vector2d m = mean.normalized();
    double amin = kInf, amax = -kInf;
    for (const Eigen::Vector3d& p : pts) {
      if (!(std::fabs(c.Residual(p)) <= thr)) continue;
      const Eigen::Vector3d q = p - c.a;
      const Eigen::Vector2d w(q.dot(u), q.dot(v));
      const double phi = std::atan2(m.x() * w.y() - m.y() * w.x(), m.dot(w));
      amin = std::min(amin, phi);
      amax = std::max(amax, phi);
    }
    arc = amax - amin;
  }
  const double sagitta = arc >= kPi ? c.r : c.r * (1 - std::cos(arc / 2));
  if (sagitta < o.min_sagitta_sigmas * rms)
    return Status::Error(Code::kInvalidArgument,
                         "cylinder fit: the patch is flat: its arc bulges %.3f mm, within %.0f x rms %.3f mm "
                         "(radius %.0f mm, arc %.1f deg)",
                         sagitta, o.min_sagitta_sigmas, rms, c.r, arc * 180 / kPi);
  CylinderFit fit;
  int k = 0;
  c.d.cwiseAbs().maxCoeff(&k);
  fit.axis_dir = c.d(k) < 0 ? Eigen::Vector3d(-c.d) : c.d;
  fit.axis_point_mm = c.a + 0.5 * (tmin + tmax) * c.d;
  fit.radius_mm = c.r;
  fit.length_mm = tmax - tmin;
  fit.rms_mm = rms;
  fit.threshold_mm = thr;
  fit.arc_deg = arc * 180 / kPi;
  fit.inliers = inliers;
  fit.iterations = iterations;
  return fit;
}

}  // namespace

double CylinderFit::Distance(const Eigen::Vector3d& p) const {
  const Eigen::Vector3d q = p - axis_point_mm;
  return (q - q.dot(axis_dir) * axis_dir).norm() - radius_mm;
}

Result<CylinderFit> FitCylinder(std::span<const Eigen::Vector3d> points,
                                std::span<const Eigen::Vector3d> normals, const CylinderOptions& o) {
  SH_TRY(ValidateOptions(o));
  Eigen::Vector3d centroid;
  SH_TRY(CheckPoints(points, &centroid));
  // Axis: the direction least represented in the normals.
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  int k = 0;
  for (std::size_t i = 0; i < normals.size(); ++i) {
    const Eigen::Vector3d& n = normals[i];
    if (!n.allFinite())
      return Status::Error(Code::kInvalidArgument, "cylinder fit: normal %zu is not finite", i);
    const double len = n.norm();
    if (!(len > 1e-9)) continue;
    S.noalias() += (n / len) * (n / len).transpose();
    ++k;
  }
  if (k < 3)
    return Status::Error(Code::kInvalidArgument, "cylinder fit: %d usable normals, need at least 3", k);
  S /= k;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(S);
  const Eigen::Vector3d e = es.eigenvalues();
  // Normal noise spreads equally along the axis (e0) and across the normals' mean: remove it.
  const double across = std::max(e(1) - e(0), 0.0), along = std::max(e(2) - e(0), 1e-300);
  const double arc_deg = NormalArcDeg(across / (across + along));
  if (arc_deg < o.min_arc_deg)
    return Status::Error(
        Code::kInvalidArgument,
        "cylinder fit: the patch is flat (its normals span %.1f deg < %.1f deg): not a cylinder", arc_deg,
        o.min_arc_deg);
  Cylinder c;
  c.d = es.eigenvectors().col(0).normalized();
  // Circle of the points projected along d (Kasa): x^2 + y^2 + D x + E y + F = 0 in least squares.
  const Eigen::Vector3d u = c.d.unitOrthogonal(), v = c.d.cross(u);
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : points) {
    const Eigen::Vector3d q = p - centroid;
    const Eigen::Vector3d row(q.dot(u), q.dot(v), 1.0);
    A.noalias() += row * row.transpose();
    b += row * -(row(0) * row(0) + row(1) * row(1));
  }
  const Eigen::LDLT<Eigen::Matrix3d> ldlt(A);
  const Eigen::Vector3d def = ldlt.solve(b);
  const double cx = -def(0) / 2, cy = -def(1) / 2, r2 = cx * cx + cy * cy - def(2);
  if (ldlt.info() != Eigen::Success || !def.allFinite() || !(r2 > 0) ||
      !(std::abs(A.determinant()) > 1e-12 * std::pow(A.trace(), 3)))
    return Status::Error(Code::kInvalidArgument,
                         "cylinder fit: the %zu points projected along the axis are collinear: no circle",
                         points.size());
  c.a = centroid + cx * u + cy * v;
  c.r = std::sqrt(r2);
  if (c.r > 10 * o.max_radius_mm)
    return Status::Error(Code::kInvalidArgument,
                         "cylinder fit: initial radius %.0f mm: the patch is (nearly) flat, not a cylinder",
                         c.r);
  return Refine(points, centroid, c, o);
}

Result<CylinderFit> RefineCylinder(std::span<const Eigen::Vector3d> points, const CylinderFit& initial,
                                   const CylinderOptions& o) {
  SH_TRY(ValidateOptions(o));
  Eigen::Vector3d centroid;
  SH_TRY(CheckPoints(points, &centroid));
  if (!initial.axis_dir.allFinite() || !(initial.axis_dir.norm() > 0) || !initial.axis_point_mm.allFinite() ||
      !(initial.radius_mm > o.min_radius_mm) || !std::isfinite(initial.radius_mm))
    return Status::Error(Code::kInvalidArgument, "cylinder fit: initial cylinder is not valid (radius %g mm)",
                         initial.radius_mm);
  Cylinder c{initial.axis_dir.normalized(), initial.axis_point_mm, initial.radius_mm};
  return Refine(points, centroid, c, o);
}

}  // namespace seamhead
