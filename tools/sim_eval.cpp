#include "tools/sim_eval.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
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
