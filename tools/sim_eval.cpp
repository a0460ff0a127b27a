#include "tools/sim_eval.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "config/limits.h"

namespace seamhead::tools {

DepthReport EvaluateDepth(const fw::SimTarget& target, Image<float>* error_map) {
  const fw::ScanEngine& engine = target.engine();
  const sim::SimHead& head = target.head();
  DepthReport rep;
  const Rectification& rect = engine.rectification();
  const ImageView<const float> disp = engine.disparity();
  const Eigen::Matrix3d back = rect.R1.transpose() * rect.P1.leftCols<3>().inverse();
  const int w = disp.width, h = disp.height;
  std::vector<double> err;
  if (error_map) {
    error_map->Allocate(w, h);
    error_map->Fill(std::nanf(""));
  }
  err.reserve(static_cast<std::size_t>(w) * h);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const bool has = IsValidDisparity(disp.row(y)[x]);
      bool truth = false;
      double z_true = 0;
      if (engine.remap(0).Covered(x, y)) {
        const sim::SimHead::Truth t = head.TraceLeftRay(back * Eigen::Vector3d(x, y, 1));
        if (t.hit && t.lit && t.seen_by_right) {
          const Eigen::Vector3d pr = rect.R1 * t.point_left;  // rectified left frame
          const Eigen::Vector3d xr = rect.P2 * pr.homogeneous();
          const double u = xr.x() / xr.z();
          truth = u >= 0 && u <= w - 1;
          z_true = pr.z();
        }
      }
      if (!truth) {
        rep.outside_truth += has;
        continue;
      }
      ++rep.truth_pixels;
      if (!has) continue;
      ++rep.matched_pixels;
      const Eigen::Vector4d q = rect.Q * Eigen::Vector4d(x, y, disp.row(y)[x], 1.0);
      const double e = q.z() / q.w() - z_true;
      rep.mean_signed_mm += e;
      if (error_map) error_map->view().at(x, y) = static_cast<float>(e);
      err.push_back(std::abs(e));
    }
  }
  if (rep.truth_pixels > 0) rep.valid_fraction = static_cast<double>(rep.matched_pixels) / rep.truth_pixels;
  if (!err.empty()) {
    double s = 0, s2 = 0;
    int bad = 0;
    for (double e : err) {
      s += e;
      s2 += e * e;
      bad += e > 1.0;
      rep.max_abs_mm = std::max(rep.max_abs_mm, e);
    }
    rep.mean_abs_mm = s / err.size();
    rep.mean_signed_mm /= err.size();
    rep.rms_mm = std::sqrt(s2 / err.size());
    rep.bad_1mm_fraction = static_cast<double>(bad) / err.size();
    const std::size_t k = static_cast<std::size_t>(0.95 * (err.size() - 1));
    std::nth_element(err.begin(), err.begin() + k, err.end());
    rep.p95_mm = err[k];
  }
  return rep;
}

fw::Json DepthReportJson(const DepthReport& r) {
  return {{"mean_abs_mm", r.mean_abs_mm},       {"mean_signed_mm", r.mean_signed_mm},
          {"rms_mm", r.rms_mm},                 {"p95_mm", r.p95_mm},
          {"max_abs_mm", r.max_abs_mm},         {"valid_fraction", r.valid_fraction},
          {"bad_1mm_fraction", r.bad_1mm_fraction}, {"truth_pixels", r.truth_pixels},
          {"matched_pixels", r.matched_pixels}, {"outside_truth_points", r.outside_truth}};
}

}  // namespace seamhead::tools

namespace seamhead::tools {
namespace {

// A true surface of the scene: a plane (bounded: a rectangle) or a cylinder side.
struct TrueSurface {
  int object = -1, face = 0;
  bool cylinder = false;
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ(), point = Eigen::Vector3d::Zero();  // plane; cylinder axis
  double radius = 0;
  bool rectangle = false;
  double size[2] = {0, 0};
  Eigen::Vector3d corner[4];
  std::vector<int> pixels;                                    // sampled truth pixels (y * w + x)
  double axial_min = 1e300, axial_max = -1e300;               // cylinder: extent of the seen points
  std::string name;
};

const char* kFaceName[6] = {"-x", "+x", "-y", "+y", "-z", "+z"};

std::vector<TrueSurface> Surfaces(const sim::Scene& scene) {
  std::vector<TrueSurface> out;
  for (int i = 0; i < scene.size(); ++i) {
    const sim::Primitive& p = scene.object(i);
    const Eigen::Matrix3d R = p.pose.linear();
    const Eigen::Vector3d t = p.pose.translation();
    if (p.type == sim::Primitive::Type::kPlane) {
      TrueSurface s;
      s.object = i;
      s.normal = R.col(2);
      s.point = t;
      s.rectangle = p.size.x() > 0 && p.size.y() > 0;
      s.size[0] = p.size.x();
      s.size[1] = p.size.y();
      for (int k = 0; k < 4; ++k)
        s.corner[k] = p.pose * Eigen::Vector3d((k == 1 || k == 2 ? 0.5 : -0.5) * p.size.x(),
                                               (k >= 2 ? 0.5 : -0.5) * p.size.y(), 0);
      s.name = "object " + std::to_string(i) + " plane";
      out.push_back(s);
    } else if (p.type == sim::Primitive::Type::kBox) {
      for (int f = 0; f < 6; ++f) {
        const int a = f / 2, u = (a + 1) % 3, v = (a + 2) % 3;
        const double sign = f % 2 ? 1.0 : -1.0;
        TrueSurface s;
        s.object = i;
        s.face = f;
        s.normal = sign * R.col(a);
        s.point = t + sign * 0.5 * p.size[a] * R.col(a);
        s.rectangle = true;
        s.size[0] = p.size[u];
        s.size[1] = p.size[v];
        for (int k = 0; k < 4; ++k) {
          Eigen::Vector3d l = Eigen::Vector3d::Zero();
          l[a] = sign * 0.5 * p.size[a];
          l[u] = (k == 1 || k == 2 ? 0.5 : -0.5) * p.size[u];
          l[v] = (k >= 2 ? 0.5 : -0.5) * p.size[v];
          s.corner[k] = p.pose * l;
        }
        s.name = "object " + std::to_string(i) + " box face " + kFaceName[f];
        out.push_back(s);
      }
    } else {
      TrueSurface s;
      s.object = i;
      s.cylinder = true;
      s.normal = R.col(2);  // axis direction
      s.point = t;
      s.radius = p.size.x();
      s.name = "object " + std::to_string(i) + " cylinder";
      out.push_back(s);
    }
  }
  return out;
}

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::min(1.0, std::abs(a.normalized().dot(b.normalized())))) * 180 / M_PI;
}

}  // namespace

PrimitiveReport EvaluatePrimitives(const fw::SimTarget& target, int stride, int min_pixels) {
  PrimitiveReport rep;
  const fw::ScanEngine& engine = target.engine();
  const sim::SimHead& head = target.head();
  const ImageView<const std::int32_t> labels = engine.pipeline().labels();
  const std::span<const Primitive> prims = engine.primitives();
  if (labels.empty()) return rep;
  const Rectification& rect = engine.rectification();
  const Eigen::Matrix3d back = rect.R1.transpose() * rect.P1.leftCols<3>().inverse();
  const sim::RigConfig& rig = head.rig();
  const Eigen::Isometry3d robot_from_left = rig.robot_from_head * rig.head_from_left;
  const int w = labels.width, h = labels.height;
  std::vector<TrueSurface> surf = Surfaces(head.scene());
  auto find = [&](int object, int face) -> TrueSurface* {
    for (TrueSurface& s : surf)
      if (s.object == object && (s.cylinder || s.face == face)) return &s;
    return nullptr;
  };
  for (int y = 0; y < h; y += stride)
    for (int x = 0; x < w; x += stride) {
      if (!engine.remap(0).Covered(x, y)) continue;
      const sim::SimHead::Truth t = head.TraceLeftRay(back * Eigen::Vector3d(x, y, 1));
      if (!t.hit || !t.lit || !t.seen_by_right) continue;
      // As for the depth report: the rectified right position is inside the image.
      const Eigen::Vector3d xr = rect.P2 * (rect.R1 * t.point_left).homogeneous();
      if (xr.x() / xr.z() < 0 || xr.x() / xr.z() > w - 1) continue;
      const sim::Primitive& obj = head.scene().object(t.object);
      if (obj.type == sim::Primitive::Type::kCylinder && t.face != 0) continue;  // caps: not evaluated
      TrueSurface* s = find(t.object, t.face);
      if (!s) continue;
      s->pixels.push_back(y * w + x);
      if (s->cylinder) {
        const double a = s->normal.dot(robot_from_left * t.point_left - s->point);
        s->axial_min = std::min(s->axial_min, a);
        s->axial_max = std::max(s->axial_max, a);
      }
    }
  // Each seen surface's best-covering region, and that region's primitive.
  std::vector<const Primitive*> matched(surf.size(), nullptr);
  for (std::size_t k = 0; k < surf.size(); ++k) {
    TrueSurface& s = surf[k];
    if (static_cast<int>(s.pixels.size()) < min_pixels) continue;
    std::vector<int> count(limits::kMaxRegions + 1, 0);
    for (int i : s.pixels) {
      const int l = labels.data[(i / w) * labels.stride + i % w];
      if (l > 0 && l <= limits::kMaxRegions) ++count[l];
    }
    const int best = static_cast<int>(std::max_element(count.begin() + 1, count.end()) - count.begin());
    const double overlap = static_cast<double>(count[best]) / s.pixels.size();
    int second = 0;
    for (int l = 1; l <= limits::kMaxRegions; ++l)
      if (l != best) second = std::max(second, count[l]);
    const Primitive* p = nullptr;
    for (const Primitive& q : prims)
      if (q.region == best && count[best] > 0) p = &q;
    fw::Json j;
    j["surface"] = s.name;
    j["true_type"] = s.cylinder ? "cylinder" : "plane";
    j["truth_pixels_sampled"] = s.pixels.size();
    j["region_overlap"] = overlap;
    j["second_region_overlap"] = static_cast<double>(second) / s.pixels.size();  // > 0.05: split in pieces
    if (!p) {
      j["found"] = false;
      rep.surfaces.push_back(j);
      continue;
    }
    matched[k] = p;
    j["found"] = true;
    j["found_type"] = TypeName(p->type);
    j["fit_rms_mm"] = p->rms_mm;
    j["inliers"] = p->inliers;
    if (!s.cylinder && p->type == Primitive::Type::kPlane) {
      j["normal_error_deg"] = AngleDeg(p->normal, s.normal);
      j["offset_error_mm"] = std::abs(s.normal.dot(p->point_mm - s.point));
      // Edges only where the whole rectangle is in view: every corner
      // (2 mm inward) seen by the left camera on this very face.
      bool whole = s.rectangle && p->has_extent;
      const Eigen::Vector3d centre = 0.25 * (s.corner[0] + s.corner[1] + s.corner[2] + s.corner[3]);
      for (int c = 0; c < 4 && whole; ++c) {
        const Eigen::Vector3d q = s.corner[c] + 2.0 * (centre - s.corner[c]).normalized();
        const Eigen::Vector3d in_left = robot_from_left.inverse() * q;
        const sim::SimHead::Truth t = head.TraceLeftRay(in_left / in_left.z());
        const Eigen::Vector3d pr = rect.R1 * in_left;
        const Eigen::Vector3d px = rect.P1 * pr.homogeneous();
        const double u = px.x() / px.z(), v = px.y() / px.z();
        whole = t.hit && t.object == s.object && t.face == s.face && u >= 0 && v >= 0 && u <= w - 1 &&
                v <= h - 1 && (t.point_left - in_left).norm() < 0.5;
      }
      if (whole) {
        const double L = std::max(s.size[0], s.size[1]), W = std::min(s.size[0], s.size[1]);
        const double l = std::max(p->extent_mm[0], p->extent_mm[1]), wd = std::min(p->extent_mm[0], p->extent_mm[1]);
        j["edge_lengths_mm"] = {l, wd};
        j["true_edge_lengths_mm"] = {L, W};
        j["edge_length_error_mm"] = 0.5 * (std::abs(l - L) + std::abs(wd - W));
      }
    } else if (s.cylinder && p->type == Primitive::Type::kCylinder) {
      const double visible = s.axial_max - s.axial_min;
      j["radius_mm"] = p->radius_mm;
      j["radius_error_mm"] = std::abs(p->radius_mm - s.radius);
      j["axis_error_deg"] = AngleDeg(p->axis_dir, s.normal);
      j["length_mm"] = p->length_mm;
      j["visible_length_mm"] = visible;
      const double mid = s.normal.dot(p->axis_point_mm - s.point);
      j["axial_extent_mm"] = {mid - 0.5 * p->length_mm, mid + 0.5 * p->length_mm};
      j["visible_axial_extent_mm"] = {s.axial_min, s.axial_max};
      j["length_error_mm"] = std::abs(p->length_mm - visible);
    }
    rep.surfaces.push_back(j);
  }
  // Box vertices: three planes each; a hidden face is replaced by a scene
  // plane it lies on (the table a box stands on).
  const sim::Scene& scene = head.scene();
  for (int i = 0; i < scene.size(); ++i) {
    const sim::Primitive& box = scene.object(i);
    if (box.type != sim::Primitive::Type::kBox) continue;
    fw::Json list = fw::Json::array();
    double sum = 0;
    int n = 0;
    for (int v = 0; v < 8; ++v) {
      const int sx = v & 1, sy = (v >> 1) & 1, sz = (v >> 2) & 1;
      const Primitive* planes[3] = {nullptr, nullptr, nullptr};
      const int faces[3] = {sx, 2 + sy, 4 + sz};
      for (int a = 0; a < 3; ++a) {
        for (std::size_t k = 0; k < surf.size(); ++k)
          if (surf[k].object == i && surf[k].face == faces[a] && matched[k] &&
              matched[k]->type == Primitive::Type::kPlane)
            planes[a] = matched[k];
        if (planes[a]) continue;
        const TrueSurface* face = find(i, faces[a]);
        for (std::size_t k = 0; k < surf.size() && face; ++k) {
          const TrueSurface& o = surf[k];
          if (o.object == i || o.cylinder || !matched[k] || matched[k]->type != Primitive::Type::kPlane) continue;
          if (AngleDeg(o.normal, face->normal) < 0.5 && std::abs(o.normal.dot(face->point - o.point)) < 1.0)
            planes[a] = matched[k];
        }
      }
      if (!planes[0] || !planes[1] || !planes[2] || planes[0] == planes[1] || planes[1] == planes[2] ||
          planes[0] == planes[2])
        continue;
      Eigen::Matrix3d A;
      Eigen::Vector3d b;
      for (int a = 0; a < 3; ++a) {
        A.row(a) = planes[a]->normal.transpose();
        b[a] = planes[a]->normal.dot(planes[a]->point_mm);
      }
      const Eigen::Vector3d fitted = A.colPivHouseholderQr().solve(b);
      const Eigen::Vector3d truth =
          box.pose * Eigen::Vector3d((sx ? 0.5 : -0.5) * box.size.x(), (sy ? 0.5 : -0.5) * box.size.y(),
                                     (sz ? 0.5 : -0.5) * box.size.z());
      const double e = (fitted - truth).norm();
      list.push_back({{"vertex", std::string(sx ? "+x" : "-x") + (sy ? "+y" : "-y") + (sz ? "+z" : "-z")},
                      {"fitted_mm", {fitted.x(), fitted.y(), fitted.z()}},
                      {"true_mm", {truth.x(), truth.y(), truth.z()}},
                      {"error_mm", e}});
      sum += e;
      ++n;
    }
    if (n > 0)
      rep.vertices.push_back(
          {{"object", i}, {"evaluated", n}, {"vertex_error_mm", sum / n}, {"vertices", list}});
  }
  return rep;
}

}  // namespace seamhead::tools

namespace seamhead::tools {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// A point of a true seam's curve at a parameter: position (robot frame), for
// a gap the unit direction across the curve in the surface and the width.
struct CurvePoint {
  bool valid = false;
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  Eigen::Vector3d across = Eigen::Vector3d::Zero();
  double width = kNaN;
};

// The curve of a true seam by parameter over [u0, u1]; closed: u1 is u0 again.
struct ParamCurve {
  double u0 = 0, u1 = 1;
  bool closed = false;
  std::function<CurvePoint(double)> at;
};

ParamCurve CurveOf(const sim::Scene& scene, const sim::SeamTruth& s) {
  ParamCurve c;
  switch (s.source) {
    case sim::SeamTruth::Source::kLine:
      c.at = [s](double u) {
        CurvePoint q;
        q.valid = true;
        q.p = s.from_mm + u * (s.to_mm - s.from_mm);
        return q;
      };
      break;
    case sim::SeamTruth::Source::kGapOf: {
      const sim::Primitive prim = scene.object(s.object);
      if (prim.type == sim::Primitive::Type::kPlane) {  // u: local y along the plane
        c.u0 = -0.5 * prim.size.y();
        c.u1 = 0.5 * prim.size.y();
        c.at = [prim](double u) {
          CurvePoint q;
          q.valid = true;
          q.p = prim.pose * Eigen::Vector3d(prim.GapCentreX(u), u, 0);
          q.across = prim.pose.linear() * Eigen::Vector3d(1, -prim.GapSlope(u), 0).normalized();
          q.width = prim.GapWidthAt(u);
          return q;
        };
      } else {  // cylinder ring, u: angle around the axis
        c.u0 = 0;
        c.u1 = 2 * M_PI;
        c.closed = true;
        c.at = [prim](double u) {
          CurvePoint q;
          q.valid = true;
          const double r = prim.size.x();
          q.p = prim.pose * Eigen::Vector3d(r * std::cos(u), r * std::sin(u), prim.gap.z_mm);
          q.across = prim.pose.linear().col(2);
          q.width = prim.gap.width_start_mm;
          return q;
        };
      }
      break;
    }
    case sim::SeamTruth::Source::kIntersection: {
      // Around the thinner cylinder a: P(s) = Ca + s za + ra (cos u xa + sin u ya) on b's side:
      // |w|^2 - (w.zb)^2 = rb^2 with w = P(s) - Cb, a quadratic in s.
      sim::Primitive a = scene.object(s.object), b = scene.object(s.other);
      if (b.size.x() < a.size.x()) std::swap(a, b);
      c.u0 = 0;
      c.u1 = 2 * M_PI;
      c.closed = true;
      c.at = [a, b](double u) {
        CurvePoint q;
        const Eigen::Matrix3d Ra = a.pose.linear();
        const Eigen::Vector3d za = Ra.col(2), zb = b.pose.linear().col(2);
        const Eigen::Vector3d w0 = a.pose.translation() - b.pose.translation() +
                                   a.size.x() * (std::cos(u) * Ra.col(0) + std::sin(u) * Ra.col(1));
        const double k = za.dot(zb), w0z = w0.dot(zb);
        const double A = 1 - k * k, B = 2 * (w0.dot(za) - w0z * k),
                     C = w0.squaredNorm() - w0z * w0z - b.size.x() * b.size.x();
        const double disc = B * B - 4 * A * C;
        if (A < 1e-12 || disc < 0) return q;  // parallel axes, or no crossing at this angle
        for (double root : {(-B + std::sqrt(disc)) / (2 * A), (-B - std::sqrt(disc)) / (2 * A)}) {
          const Eigen::Vector3d w = w0 + root * za;
          if (std::abs(root) > 0.5 * a.size.z() || std::abs(w.dot(zb)) > 0.5 * b.size.z()) continue;
          q.valid = true;
          q.p = b.pose.translation() + w;
          return q;
        }
        return q;
      };
      break;
    }
  }
  return c;
}

// Inside the left image, hit within 1 mm by the left camera's ray, lit, seen by the right camera; on a
// surface (a gap's edges, `incidence`), also seen by both cameras at most kSeamMaxIncidenceDeg from the
// surface normal (beyond it the head measures no surface: on a pipe's flank the dense cloud ends near 73
// degrees). A corner (line, intersection) needs no such limit: it is seen where either side is.
bool VisibleAt(const sim::SimHead& head, const Eigen::Vector3d& q, bool incidence) {
  const sim::RigConfig& rig = head.rig();
  const Eigen::Isometry3d robot_from_left = rig.robot_from_head * rig.head_from_left;
  const Eigen::Vector3d ql = robot_from_left.inverse() * q;
  if (ql.z() <= 1e-6) return false;
  const Eigen::Vector2d px = rig.left.Project(ql);
  if (px.x() < 0 || px.y() < 0 || px.x() > rig.left.width - 1 || px.y() > rig.left.height - 1) return false;
  const sim::SimHead::Truth t = head.TraceLeftRay(ql);
  if (!(t.hit && t.lit && t.seen_by_right && (t.point_left - ql).norm() < 1.0)) return false;
  if (!incidence) return true;
  const double min_cos = std::cos(kSeamMaxIncidenceDeg * M_PI / 180);
  const Eigen::Vector3d right_centre = (rig.robot_from_head * rig.head_from_right).translation();
  const Eigen::Vector3d left_centre = robot_from_left.translation();
  for (const Eigen::Vector3d& eye : {left_centre, right_centre})
    if (std::abs(t.normal.dot((eye - q).normalized())) < min_cos) return false;
  return true;
}

struct Stats {
  double mean = kNaN, p95 = kNaN, max = kNaN;
};
Stats StatsOf(std::vector<double> v) {
  Stats s;
  if (v.empty()) return s;
  double sum = 0;
  s.max = 0;
  for (double x : v) {
    sum += x;
    s.max = std::max(s.max, x);
  }
  s.mean = sum / v.size();
  const std::size_t k = static_cast<std::size_t>(0.95 * (v.size() - 1));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  s.p95 = v[k];
  return s;
}
fw::Json Num(double v) {
  return std::isfinite(v) ? fw::Json(v) : fw::Json(nullptr);
}

// Nearest point of a sampled true curve to q.
struct Nearest {
  double dist = std::numeric_limits<double>::infinity();
  int sample = -1;                                     // nearest sample
  Eigen::Vector3d tangent = Eigen::Vector3d::UnitX();  // of the curve there
  double width = kNaN;
};
Nearest NearestOnCurve(const TrueSeamCurve& c, const Eigen::Vector3d& q) {
  Nearest n;
  const int count = static_cast<int>(c.samples.size());
  for (int i = 0; i < count; ++i) {
    const TrueSeamCurve::Sample& a = c.samples[i];
    if (!a.link) {  // a sample without a segment to the next
      const double d = (q - a.position_mm).norm();
      if (d < n.dist) n = {d, i, a.tangent, a.width_mm};
      continue;
    }
    const int j = (i + 1) % count;
    const TrueSeamCurve::Sample& b = c.samples[j];
    const Eigen::Vector3d ab = b.position_mm - a.position_mm;
    const double len2 = ab.squaredNorm();
    const double t = len2 > 0 ? std::clamp((q - a.position_mm).dot(ab) / len2, 0.0, 1.0) : 0.0;
    const double d = (q - a.position_mm - t * ab).norm();
    if (d < n.dist) {
      n.dist = d;
      n.sample = t < 0.5 ? i : j;
      n.tangent = len2 > 0 ? Eigen::Vector3d(ab / std::sqrt(len2)) : a.tangent;
      n.width = (1 - t) * a.width_mm + t * b.width_mm;
    }
  }
  return n;
}

double PointSegmentDistance(const Eigen::Vector3d& q, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0 ? std::clamp((q - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (q - a - t * ab).norm();
}

}  // namespace

TrueSeamCurve SampleTrueSeam(const sim::Scene& scene, int index, double step_mm, const sim::SimHead* head) {
  TrueSeamCurve out;
  out.truth = scene.seam(index);
  const ParamCurve c = CurveOf(scene, out.truth);
  // Dense samples by parameter, split into runs of valid points, each run
  // resampled every step_mm of arc length at exactly evaluated points.
  constexpr int kDense = 20000;
  const int n = c.closed ? kDense : kDense + 1;
  const double du = (c.u1 - c.u0) / kDense;
  std::vector<CurvePoint> dense(n);
  for (int i = 0; i < n; ++i) dense[i] = c.at(c.u0 + i * du);
  std::vector<std::pair<int, int>> runs;  // [first, last] dense indices
  bool all_valid = true;
  for (int i = 0; i < n; ++i) {
    if (!dense[i].valid) {
      all_valid = false;
      continue;
    }
    if (i > 0 && dense[i - 1].valid && !runs.empty() && runs.back().second == i - 1)
      runs.back().second = i;
    else
      runs.push_back({i, i});
  }
  const bool closed = c.closed && all_valid;
  if (c.closed && !all_valid && runs.size() > 1 && runs.front().first == 0 && runs.back().second == n - 1) {
    // A run through the parameter's wrap-around: join the last run to the first.
    runs.front().first = runs.back().first - n;
    runs.pop_back();
  }
  out.step_mm = step_mm;
  for (std::size_t r = 0; r < runs.size(); ++r) {
    const int first = runs[r].first, last = runs[r].second;
    const int m = last - first + (closed ? 1 : 0);  // segments of the run
    if (m <= 0) continue;
    std::vector<double> cum(m + 1, 0.0);
    const auto point = [&](int i) -> const CurvePoint& { return dense[((i % n) + n) % n]; };
    for (int i = 0; i < m; ++i) cum[i + 1] = cum[i] + (point(first + i + 1).p - point(first + i).p).norm();
    const double length = cum[m];
    out.length_mm += length;
    const int segments = std::max(1, static_cast<int>(std::lround(length / step_mm)));
    const double spacing = length / segments;
    if (r == 0) out.step_mm = spacing;
    const int count = closed ? segments : segments + 1;
    const double ua = c.u0 + first * du, ub = c.u0 + (first + m) * du;
    int seg = 0;
    for (int k = 0; k < count; ++k) {
      const double s = std::min(k * spacing, length);
      while (seg < m - 1 && cum[seg + 1] < s) ++seg;
      const double f = cum[seg + 1] > cum[seg] ? (s - cum[seg]) / (cum[seg + 1] - cum[seg]) : 0.0;
      const double u = ua + (seg + f) * du;
      CurvePoint q = c.at(u);
      if (!q.valid) q = point(first + seg);  // the dense point next to a root's edge
      const double h = 0.2 * du;
      const CurvePoint qa = c.at(closed ? u - h : std::max(ua, u - h)),
                       qb = c.at(closed ? u + h : std::min(ub, u + h));
      TrueSeamCurve::Sample smp;
      smp.position_mm = q.p;
      smp.tangent = qa.valid && qb.valid && (qb.p - qa.p).norm() > 0
                        ? Eigen::Vector3d((qb.p - qa.p).normalized())
                        : Eigen::Vector3d::UnitX();
      smp.width_mm = q.width;
      smp.link = k + 1 < count || closed;
      if (head) {
        if (std::isfinite(q.width)) {  // a gap: both edges just outside it
          const double off = 0.5 * q.width + 0.3;
          smp.visible = VisibleAt(*head, q.p + off * q.across, true) && VisibleAt(*head, q.p - off * q.across, true);
        } else {
          smp.visible = VisibleAt(*head, q.p, false);
        }
      }
      out.samples.push_back(smp);
    }
  }
  return out;
}

SeamReport EvaluateSeams(const sim::SimHead& head, const SeamSet& set) {
  SeamReport rep;
  const sim::Scene& scene = head.scene();
  const std::span<const Seam> measured = set.seams();
  rep.measured_seams = static_cast<int>(measured.size());
  std::vector<TrueSeamCurve> curves;
  for (int i = 0; i < scene.seam_count(); ++i) curves.push_back(SampleTrueSeam(scene, i, 0.25, &head));
  // Per measured seam and path point: the true seam it belongs to (-1: none) and the nearest point there.
  std::vector<std::vector<int>> owner(measured.size());
  std::vector<std::vector<Nearest>> nearest(measured.size());
  for (std::size_t m = 0; m < measured.size(); ++m) {
    const std::span<const SeamPathPoint> pts = set.points(measured[m]);
    owner[m].assign(pts.size(), -1);
    nearest[m].resize(pts.size());
    bool any = false;
    for (std::size_t k = 0; k < pts.size(); ++k) {
      for (std::size_t c = 0; c < curves.size(); ++c) {
        const Nearest n = NearestOnCurve(curves[c], pts[k].position_mm);
        if (n.dist <= kSeamAssignMm && n.dist < nearest[m][k].dist) {
          nearest[m][k] = n;
          owner[m][k] = static_cast<int>(c);
        }
      }
      any |= owner[m][k] >= 0;
      rep.unassigned_points += owner[m][k] < 0;
    }
    rep.false_seams += !any;
  }
  for (std::size_t c = 0; c < curves.size(); ++c) {
    const TrueSeamCurve& curve = curves[c];
    const std::vector<TrueSeamCurve::Sample>& smp = curve.samples;
    // Samples within kSeamBridgeMm of a visible sample.
    std::vector<char> near_visible(smp.size(), 0);
    std::vector<int> visible;
    for (std::size_t i = 0; i < smp.size(); ++i)
      if (smp[i].visible) visible.push_back(static_cast<int>(i));
    for (std::size_t i = 0; i < smp.size(); ++i)
      for (int v : visible)
        if ((smp[i].position_mm - smp[v].position_mm).norm() <= kSeamBridgeMm) {
          near_visible[i] = 1;
          break;
        }
    std::vector<double> dist, tangent_err, gap_err;
    int bridged = 0;
    std::vector<char> covered(smp.size(), 0);
    fw::Json per_piece = fw::Json::array();
    for (std::size_t m = 0; m < measured.size(); ++m) {
      const std::span<const SeamPathPoint> pts = set.points(measured[m]);
      std::vector<double> piece_dist;
      for (std::size_t k = 0; k < pts.size(); ++k) {
        if (owner[m][k] != static_cast<int>(c)) continue;
        const Nearest& n = nearest[m][k];
        piece_dist.push_back(n.dist);
        tangent_err.push_back(std::acos(std::min(1.0, std::abs(pts[k].tangent.normalized().dot(n.tangent)))) *
                              180 / M_PI);
        if (std::isfinite(n.width) && std::isfinite(pts[k].gap_mm))
          gap_err.push_back(std::abs(pts[k].gap_mm - n.width));
        bridged += !near_visible[n.sample];
      }
      if (piece_dist.empty()) continue;
      dist.insert(dist.end(), piece_dist.begin(), piece_dist.end());
      // Coverage by this piece: visible samples near a segment of consecutive assigned points.
      int piece_covered = 0;
      for (int v : visible) {
        bool near = false;
        for (std::size_t k = 0; k + 1 < pts.size() && !near; ++k)
          near = owner[m][k] == static_cast<int>(c) && owner[m][k + 1] == static_cast<int>(c) &&
                 PointSegmentDistance(smp[v].position_mm, pts[k].position_mm, pts[k + 1].position_mm) <=
                     kSeamCoverMm;
        if (pts.size() == 1) near = (smp[v].position_mm - pts[0].position_mm).norm() <= kSeamCoverMm;
        piece_covered += near;
        covered[v] |= near;
      }
      per_piece.push_back(
          {{"seam", m},
           {"type", SeamTypeName(measured[m].type)},
           {"points", piece_dist.size()},
           {"coverage", visible.empty() ? fw::Json(nullptr)
                                        : fw::Json(static_cast<double>(piece_covered) / visible.size())},
           {"mean_dist_mm", StatsOf(piece_dist).mean}});
    }
    int total_covered = 0;
    for (int v : visible) total_covered += covered[v];
    const Stats d = StatsOf(dist), te = StatsOf(tangent_err), ge = StatsOf(gap_err);
    const sim::SeamTruth& t = curve.truth;
    fw::Json j;
    j["index"] = c;
    j["type"] = sim::SeamTruthTypeName(t.type);
    j["source"] = t.source == sim::SeamTruth::Source::kGapOf  ? "gap_of"
                  : t.source == sim::SeamTruth::Source::kLine ? "line"
                                                              : "intersection";
    j["true_length_mm"] = curve.length_mm;
    double visible_length = 0;  // segments with both ends visible
    for (std::size_t i = 0; i < smp.size(); ++i) {
      const std::size_t k = (i + 1) % smp.size();
      if (smp[i].link && smp[i].visible && smp[k].visible)
        visible_length += (smp[k].position_mm - smp[i].position_mm).norm();
    }
    j["visible_length_mm"] = visible_length;
    j["points"] = dist.size();
    j["mean_dist_mm"] = Num(d.mean);
    j["max_dist_mm"] = Num(d.max);
    j["coverage"] =
        visible.empty() ? fw::Json(nullptr) : fw::Json(static_cast<double>(total_covered) / visible.size());
    j["tangent_error_deg"] = {{"mean", Num(te.mean)}, {"p95", Num(te.p95)}};
    if (t.source == sim::SeamTruth::Source::kGapOf)
      j["gap_error_mm"] = {{"mean", Num(ge.mean)}, {"p95", Num(ge.p95)}, {"points", gap_err.size()}};
    j["pieces"] = per_piece.size();
    j["per_piece"] = per_piece;
    j["bridged_points"] = bridged;
    rep.seams.push_back(j);
  }
  return rep;
}

fw::Json SeamReportJson(const SeamReport& r) {
  return {{"true_seams", r.seams},
          {"measured_seams", r.measured_seams},
          {"false_seams", r.false_seams},
          {"unassigned_points", r.unassigned_points}};
}

}  // namespace seamhead::tools
