#include "algo/seam_offset.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "algo/rigid_fit.h"

namespace seamhead {

namespace {

struct Foot {
  Eigen::Vector3d point, direction;  // nearest point, unit direction of its segment
  double dist2;
  int segment;
  bool end;  // the nearest point is an end point of the polyline
};

// Nearest point on the polyline to p over segments [lo, hi).
Foot Nearest(std::span<const Eigen::Vector3d> line, const Eigen::Vector3d& p, int lo, int hi) {
  Foot best{line[0], Eigen::Vector3d::UnitX(), INFINITY, 0, true};
  const int last = static_cast<int>(line.size()) - 2;
  for (int s = std::max(0, lo); s <= std::min(last, hi - 1); ++s) {
    const Eigen::Vector3d a = line[s], d = line[s + 1] - a;
    const double l2 = d.squaredNorm();
    double t = l2 > 0 ? (p - a).dot(d) / l2 : 0;
    t = std::clamp(t, 0.0, 1.0);
    const Eigen::Vector3d q = a + t * d;
    const double e = (p - q).squaredNorm();
    if (e < best.dist2)
      best = Foot{q, l2 > 0 ? Eigen::Vector3d(d / std::sqrt(l2)) : Eigen::Vector3d::UnitX(), e, s,
                  (s == 0 && t <= 0) || (s == last && t >= 1)};
  }
  return best;
}

Foot NearestHinted(std::span<const Eigen::Vector3d> line, const Eigen::Vector3d& p, int* hint) {
  const int segments = static_cast<int>(line.size()) - 1;
  constexpr int kWindow = 8;
  if (*hint >= 0) {
    const int lo = std::max(0, *hint - kWindow), hi = std::min(segments, *hint + kWindow + 1);
    const Foot f = Nearest(line, p, lo, hi);
    // Inside the window (not on its border unless that is the polyline's end): accept.
    if ((f.segment > lo || lo == 0) && (f.segment < hi - 1 || hi == segments)) {
      *hint = f.segment;
      return f;
    }
  }
  const Foot f = Nearest(line, p, 0, segments);
  *hint = f.segment;
  return f;
}

constexpr double kSettledMm = 0.05;  // point-to-point rounds end when no point moves more
constexpr int kMaxPointToPoint = 20;

Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

Eigen::Vector3d PrincipalDirection(std::span<const Eigen::Vector3d> pts, int n) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (int i = 0; i < n; ++i) c += pts[i];
  c /= n;
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  for (int i = 0; i < n; ++i) S += (pts[i] - c) * (pts[i] - c).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(S);
  Eigen::Vector3d d = es.eigenvectors().col(2);
  if (d.dot(pts[n - 1] - pts[0]) < 0) d = -d;  // along the points' order
  return d;
}

}  // namespace

Status ValidateSeamOffsetConfig(const SeamOffsetConfig& c) {
  if (c.max_iterations < 1 || c.max_iterations > 1000)
    return Status::Error(Code::kOutOfRange, "seam offset: max_iterations %d outside [1, 1000]",
                         c.max_iterations);
  if (!(c.tolerance_mm > 0 && c.tolerance_mm <= 1))
    return Status::Error(Code::kOutOfRange, "seam offset: tolerance %g mm outside (0, 1]", c.tolerance_mm);
  if (!(c.max_pair_mm > 0) || !(c.trim_sigmas >= 1) || c.min_pairs < 3)
    return Status::Error(Code::kOutOfRange,
                         "seam offset: max_pair %g mm, trim %g sigmas, min_pairs %d: need > 0, >= 1, >= 3",
                         c.max_pair_mm, c.trim_sigmas, c.min_pairs);
  return Status::Ok();
}

Status SeamOffsetEstimator::Configure(int max_points) {
  if (max_points < 3 || max_points > 1 << 22)
    return Status::Error(Code::kInvalidArgument, "seam offset: capacity %d points", max_points);
  capacity_ = max_points;
  from_ = std::make_unique<Eigen::Vector3d[]>(max_points);
  to_ = std::make_unique<Eigen::Vector3d[]>(max_points);
  dir_ = std::make_unique<Eigen::Vector3d[]>(max_points);
  hint_ = std::make_unique<int[]>(max_points);
  return Status::Ok();
}

Result<SeamOffset> SeamOffsetEstimator::Estimate(std::span<const Eigen::Vector3d> taught,
                                                 std::span<const Eigen::Vector3d> measured,
                                                 const SeamOffsetConfig& config) {
  if (!from_) return Status::Error(Code::kFailedPrecondition, "seam offset: not configured");
  SH_TRY(ValidateSeamOffsetConfig(config));
  const int nt = static_cast<int>(taught.size()), nm = static_cast<int>(measured.size());
  if (nt < config.min_pairs || nm < config.min_pairs)
    return Status::Error(Code::kInvalidArgument,
                         "seam offset: %d taught and %d measured points, need %d each", nt, nm,
                         config.min_pairs);
  if (nm > capacity_)
    return Status::Error(Code::kResourceExhausted, "seam offset: %d measured points, capacity %d", nm,
                         capacity_);
  for (int i = 0; i < nt; ++i)
    if (!taught[i].allFinite())
      return Status::Error(Code::kInvalidArgument, "seam offset: taught point %d not finite", i);
  for (int i = 0; i < nm; ++i)
    if (!measured[i].allFinite())
      return Status::Error(Code::kInvalidArgument, "seam offset: measured point %d not finite", i);

  SeamOffset r;
  for (int i = 0; i < nm; ++i) hint_[i] = -1;
  for (int i = 0; i < nm; ++i) {
    const Foot f = NearestHinted(taught, measured[i], &hint_[i]);
    if (!f.end) r.max_offset_mm = std::max(r.max_offset_mm, std::sqrt(f.dist2));
  }
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  double rms = INFINITY;
  // Stage 1, point to point (SVD) until the pairs settle; stage 2, point to line (Gauss-Newton on the
  // distances of the measured points to the moved taught tangents, Chen & Medioni 1992 with the normal
  // plane of a curve), which also converges along the seam instead of creeping.
  bool point_to_line = false;
  for (int it = 1; it <= config.max_iterations; ++it) {
    const Eigen::Isometry3d inv = T.inverse();
    const double cut =
        std::min(config.max_pair_mm,
                 std::isfinite(rms) ? config.trim_sigmas * std::max(rms, 1e-3) : config.max_pair_mm);
    int n = 0;
    for (int i = 0; i < nm; ++i) {
      const Foot f = NearestHinted(taught, inv * measured[i], &hint_[i]);
      if (f.end || f.dist2 > cut * cut) continue;
      from_[n] = f.point;
      dir_[n] = f.direction;
      to_[n] = measured[i];
      ++n;
    }
    if (n < config.min_pairs)
      return Status::Error(Code::kInvalidArgument,
                           "seam offset: %d point pairs within %.2f mm, need %d: the seams do not overlap", n,
                           cut, config.min_pairs);
    std::span<const Eigen::Vector3d> from(from_.get(), n), to(to_.get(), n);
    Eigen::Isometry3d next = T;
    if (point_to_line) {
      Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Zero();
      Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
      for (int i = 0; i < n; ++i) {
        const Eigen::Vector3d q = T * from[i], t = T.linear() * dir_[i];
        const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - t * t.transpose();
        Eigen::Matrix<double, 3, 6> J;
        J.leftCols<3>() = -P * Skew(q);
        J.rightCols<3>() = P;
        A += J.transpose() * J;
        g += J.transpose() * (P * (q - to[i]));
      }
      const Eigen::Matrix<double, 6, 1> x = A.ldlt().solve(-g);
      if (!x.allFinite()) return Status::Error(Code::kInternal, "seam offset: point-to-line step not finite");
      const Eigen::Vector3d w = x.head<3>();
      Eigen::Isometry3d step = Eigen::Isometry3d::Identity();
      if (w.norm() > 0) step.linear() = Eigen::AngleAxisd(w.norm(), w / w.norm()).toRotationMatrix();
      step.translation() = x.tail<3>();
      next = step * T;
    } else {
      Result<RigidFit> fit = FitRigid(from, to, 0.0);
      if (fit.ok()) {
        next = fit->transform;
        r.straight = false;
      } else {
        // Collinear pairs (a straight seam): smallest rotation of the direction, centroid shift.
        const Eigen::Vector3d dt = PrincipalDirection(from, n), dm = PrincipalDirection(to, n);
        Eigen::Vector3d ct = Eigen::Vector3d::Zero(), cm = Eigen::Vector3d::Zero();
        for (int i = 0; i < n; ++i) {
          ct += from[i];
          cm += to[i];
        }
        ct /= n;
        cm /= n;
        next = Eigen::Isometry3d::Identity();
        next.linear() = Eigen::Quaterniond::FromTwoVectors(dt, dm).toRotationMatrix();
        next.translation() = cm - next.linear() * ct;
        r.straight = true;
      }
    }
    double moved = 0, s2 = 0;
    for (int i = 0; i < n; ++i) moved = std::max(moved, (next * from[i] - T * from[i]).norm());
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3d e = to[i] - next * from[i], t = next.linear() * dir_[i];
      s2 += point_to_line ? (e - e.dot(t) * t).squaredNorm() : e.squaredNorm();
    }
    rms = std::sqrt(s2 / n);
    T = next;
    r.iterations = it;
    if (!point_to_line && !r.straight && (moved < kSettledMm || it >= kMaxPointToPoint)) {
      point_to_line = true;
      continue;
    }
    if (moved < config.tolerance_mm && (point_to_line || r.straight)) break;
  }
  // Final deviations against the moved taught polyline.
  const Eigen::Isometry3d inv = T.inverse();
  double s2 = 0, mx = 0;
  int pairs = 0;
  for (int i = 0; i < nm; ++i) {
    const Foot f = NearestHinted(taught, inv * measured[i], &hint_[i]);
    if (f.end) continue;
    const double d = std::sqrt(f.dist2);
    if (d > std::min(config.max_pair_mm, config.trim_sigmas * std::max(rms, 1e-3))) continue;
    s2 += d * d;
    mx = std::max(mx, d);
    ++pairs;
  }
  r.transform = T;
  r.translation_mm = T.translation();
  const Eigen::AngleAxisd aa(T.linear());
  r.rotation_deg = aa.angle() * 180.0 / M_PI;
  r.rotation_axis = aa.angle() > 0 ? aa.axis() : Eigen::Vector3d::UnitZ();
  r.max_deviation_mm = mx;
  r.rms_mm = pairs > 0 ? std::sqrt(s2 / pairs) : 0;
  r.pairs = pairs;
  return r;
}

}  // namespace seamhead
