// Lap seams (algo/seam_lap.h) on synthetic scans: a pinhole camera casts one ray per pixel onto a lower
// plate and an upper plate lying on it (its edge face square to the plates), giving the organized point
// grid with depth noise, and labels as a segmentation would leave them: the edge face unlabelled, the
// upper region fattened toward the background at an occluding step (step_fatten_px, measured exactly
// across the projected top edge), its boundary jittered by a pixel, eroded at the creases beside a seen
// face, and mixed-depth points where the step occludes. Planes are fitted to the labelled points. Every
// seam sample is checked against the true corner (distance, tangent, orientation) and the samples must
// cover the corner where it is in view. Negative cases: no step, a right angle, regions that do not touch.
// Built with SEAMHEAD_ALLOC_COUNTER (its own binary, support/alloc_counter.cpp): only the allocation test.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <random>
#include <vector>

#include "algo/fit_plane.h"
#include "algo/seam_lap.h"
#include "synthetic_scene.h"
#ifdef SEAMHEAD_ALLOC_COUNTER
#include "alloc_counter.h"
#endif

#include "primitive_fixtures.h"

namespace seamhead::test_seam_lap {
namespace {

constexpr double kDeg = M_PI / 180;
constexpr int kW = 640, kH = 512;
constexpr double kFocal = 900;

// A lower plate (plane through origin, unit normal n, in-plane axes e1, e2) and an upper plate of
// thickness h lying on it, where inside(a, b) (in-plane coordinates) holds; its edge face is square.
struct Lap {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero(), n = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d e1 = Eigen::Vector3d::UnitX(), e2 = Eigen::Vector3d::UnitY();
  double h = 8;
  std::function<bool(const Eigen::Vector2d&)> inside;
  std::vector<std::vector<Eigen::Vector2d>> edges;  // the plate's outline pieces, dense, in-plane

  Eigen::Vector3d Lift(const Eigen::Vector2d& q, double height) const {
    return origin + q.x() * e1 + q.y() * e2 + height * n;
  }
  Eigen::Vector2d Coords(const Eigen::Vector3d& p) const {
    const Eigen::Vector3d r = p - origin;
    return {r.dot(e1), r.dot(e2)};
  }
  static Lap Tilted(const Eigen::Vector3d& n, double h) {
    Lap lap;
    lap.n = n.normalized();
    lap.e1 = (Eigen::Vector3d::UnitX() - lap.n.x() * lap.n).normalized();
    lap.e2 = lap.n.cross(lap.e1);
    lap.h = h;
    return lap;
  }
};

// A straight outline piece from a to b, dense.
std::vector<Eigen::Vector2d> Segment(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  std::vector<Eigen::Vector2d> out;
  const int n = std::max(2, static_cast<int>((b - a).norm() / 2) + 1);
  for (int i = 0; i < n; ++i) out.push_back(a + (b - a) * (static_cast<double>(i) / (n - 1)));
  return out;
}

// The upper plate on the side of the line through p (direction angle `deg` in the plane) opposite to
// `outward`'s side: a half plane.
Lap HalfPlate(Lap lap, const Eigen::Vector2d& p, double deg, double length = 700) {
  const Eigen::Vector2d t(std::cos(deg * kDeg), std::sin(deg * kDeg)), m(t.y(), -t.x());  // m: outward
  lap.inside = [p, m](const Eigen::Vector2d& q) { return (q - p).dot(m) < 0; };
  lap.edges = {Segment(p - 0.5 * length * t, p + 0.5 * length * t)};
  return lap;
}

// A rectangle (half sizes) centred at c, rotated by deg in the plane.
Lap RectanglePlate(Lap lap, const Eigen::Vector2d& c, const Eigen::Vector2d& half, double deg) {
  const Eigen::Rotation2Dd R(deg * kDeg);
  lap.inside = [c, half, R](const Eigen::Vector2d& q) {
    const Eigen::Vector2d l = R.inverse() * (q - c);
    return std::abs(l.x()) < half.x() && std::abs(l.y()) < half.y();
  };
  const Eigen::Vector2d k[4] = {
      c + R * Eigen::Vector2d(-half.x(), -half.y()), c + R * Eigen::Vector2d(half.x(), -half.y()),
      c + R * Eigen::Vector2d(half.x(), half.y()), c + R * Eigen::Vector2d(-half.x(), half.y())};
  lap.edges.clear();
  for (int i = 0; i < 4; ++i) lap.edges.push_back(Segment(k[i], k[(i + 1) % 4]));
  return lap;
}

// Plate on the side a < a0 + amp sin(2 pi b / period) in (a, b), the plane's coordinates rotated by deg
// (a wavy edge along the rotated e2).
Lap WavyPlate(Lap lap, double a0, double amp, double period, double deg) {
  const Eigen::Rotation2Dd R(deg * kDeg);
  auto edge = [=](double b) { return a0 + amp * std::sin(2 * M_PI * b / period); };
  lap.inside = [edge, R](const Eigen::Vector2d& q) {
    const Eigen::Vector2d l = R.inverse() * q;
    return l.x() < edge(l.y());
  };
  std::vector<Eigen::Vector2d> e;
  for (double b = -350; b <= 350; b += 0.05) e.push_back(R * Eigen::Vector2d(edge(b), b));
  lap.edges = {e};
  return lap;
}

struct Look {
  double fatten_px = 2;  // occluding steps: lower pixels this close (image) to the top edge turn upper
  double jitter = 0.2;   // boundary pixels eroded, and (at a step) dilated by one, each with this chance
  double crease_erode =
      0.5;             // seen face: top and lower boundary pixels beside it unlabelled with this chance
  double mixed = 0.3;  // at a step: the first lower pixel gets a mixed depth (unlabelled) with this chance
  double sigma_mm = 0.05;  // depth noise along the ray
  unsigned seed = 1;
};

struct Scan {
  std::vector<float> xyz;
  std::vector<std::int32_t> labels;   // 1 lower, 2 upper, 0 none
  std::vector<Primitive> primitives;  // [0] lower, [1] upper
  PointGrid grid() const { return {xyz.data(), kW, kH}; }
  ImageView<const std::int32_t> label_view() const { return {labels.data(), kW, kH, kW}; }
};

Eigen::Vector2d Project(const test::Camera& cam, const Eigen::Vector3d& p) {
  const Eigen::Vector3d c = cam.world_from_cam.transpose() * (p - cam.centre);
  return {cam.f * c.x() / c.z() + cam.cx, cam.f * c.y() / c.z() + cam.cy};
}

double SegmentDistance(const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  const Eigen::Vector2d d = b - a;
  const double t = std::clamp(d.squaredNorm() > 0 ? (p - a).dot(d) / d.squaredNorm() : 0.0, 0.0, 1.0);
  return (a + t * d - p).norm();
}

// Does the face under outline piece e, point i, turn away from the camera (an occluding step)?
bool Occluding(const Lap& lap, const test::Camera& cam, const std::vector<Eigen::Vector2d>& e, int i) {
  const int j = std::min(i + 1, static_cast<int>(e.size()) - 1), k = std::max(j - 1, 0);
  const Eigen::Vector2d t = (e[j] - e[k]).normalized();
  Eigen::Vector2d m(t.y(), -t.x());
  if (lap.inside(e[i] + 0.5 * m)) m = -m;  // outward
  const Eigen::Vector3d m3 = m.x() * lap.e1 + m.y() * lap.e2;
  return m3.dot(cam.centre - lap.Lift(e[i], lap.h)) < 0;
}

Primitive FitRegion(const Scan& s, int label, const test::Camera& cam) {
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < kW * kH; ++i)
    if (s.labels[i] == label) pts.emplace_back(s.xyz[3 * i], s.xyz[3 * i + 1], s.xyz[3 * i + 2]);
  Primitive p;
  p.type = Primitive::Type::kPlane;
  p.region = label;
  p.points = static_cast<int>(pts.size());
  const Result<PlaneFit> fit = FitPlane(pts);
  EXPECT_TRUE(fit.ok()) << fit.status().message();
  if (!fit.ok()) return p;
  p.normal = fit->normal;
  p.point_mm = fit->point_mm;
  if (p.normal.dot(cam.centre - p.point_mm) < 0) p.normal = -p.normal;
  p.inliers = fit->inliers;
  p.rms_mm = fit->rms_mm;
  return p;
}

Scan Render(const Lap& lap, const test::Camera& cam, const Look& look) {
  Scan s;
  const int n = kW * kH;
  s.xyz.assign(3 * n, std::numeric_limits<float>::quiet_NaN());
  s.labels.assign(n, 0);
  std::vector<int> kind(n, 0);  // 1 lower, 2 top, 3 face
  std::vector<double> t_top(n, 0), t_low(n, 0);
  std::mt19937 rng(look.seed);
  std::normal_distribution<double> gauss(0, 1);
  std::uniform_real_distribution<double> uni(0, 1);
  auto set = [&](int i, const Eigen::Vector3d& d, double t) {
    const Eigen::Vector3d p = cam.centre + (t + look.sigma_mm * gauss(rng)) * d;
    for (int k = 0; k < 3; ++k) s.xyz[3 * i + k] = static_cast<float>(p[k]);
  };
  const double above = lap.n.dot(cam.centre - lap.origin);
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const int i = y * kW + x;
      const Eigen::Vector3d d = cam.Ray(x, y);
      const double den = lap.n.dot(d);
      if (den > -1e-6) continue;
      t_top[i] = (lap.h - above) / den;
      t_low[i] = -above / den;
      double t;
      if (lap.inside(lap.Coords(cam.centre + t_top[i] * d))) {
        kind[i] = 2;
        t = t_top[i];
      } else if (!lap.inside(lap.Coords(cam.centre + t_low[i] * d))) {
        kind[i] = 1;
        t = t_low[i];
      } else {  // through the edge face: bisection for where the ray enters the plate
        double a = t_top[i], b = t_low[i];
        for (int it = 0; it < 60; ++it) {
          const double mid = 0.5 * (a + b);
          (lap.inside(lap.Coords(cam.centre + mid * d)) ? b : a) = mid;
        }
        kind[i] = 3;
        t = 0.5 * (a + b);
      }
      set(i, d, t);
      s.labels[i] = kind[i] == 3 ? 0 : kind[i];
    }
  // The projected top edges of occluding steps, as image segments.
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> step_edges;
  for (const auto& e : lap.edges)
    for (int i = 0; i + 1 < static_cast<int>(e.size()); ++i)
      if (Occluding(lap, cam, e, i))
        step_edges.emplace_back(Project(cam, lap.Lift(e[i], lap.h)), Project(cam, lap.Lift(e[i + 1], lap.h)));
  auto to_upper = [&](int i) {
    set(i, cam.Ray(i % kW, i / kW), t_top[i]);
    s.labels[i] = 2;
  };
  auto near = [&](int i, int label, int r, const std::vector<std::int32_t>& lab) {
    const int x = i % kW, y = i / kW;
    for (int dy = -r; dy <= r; ++dy)
      for (int dx = -r; dx <= r; ++dx) {
        const int qx = x + dx, qy = y + dy;
        if (qx >= 0 && qy >= 0 && qx < kW && qy < kH && lab[qy * kW + qx] == label) return true;
      }
    return false;
  };
  // Fattening at occluding steps, measured across the projected top edge.
  if (look.fatten_px > 0) {
    const std::vector<std::int32_t> lab = s.labels;
    const int r = static_cast<int>(std::ceil(look.fatten_px)) + 1;
    for (int i = 0; i < n; ++i) {
      if (kind[i] != 1 || !near(i, 2, r, lab)) continue;
      const Eigen::Vector2d px(i % kW, i / kW);
      double dist = INFINITY;
      for (const auto& [a, b] : step_edges) dist = std::min(dist, SegmentDistance(px, a, b));
      if (dist <= look.fatten_px) to_upper(i);
    }
  }
  // Boundary jitter, crease erosion, mixed points.
  const std::vector<std::int32_t> lab = s.labels;
  static constexpr int kDx[4] = {1, -1, 0, 0}, kDy[4] = {0, 0, 1, -1};
  for (int i = 0; i < n; ++i) {
    const int x = i % kW, y = i / kW;
    bool by_other = false, by_face = false;
    for (int k = 0; k < 4; ++k) {
      const int qx = x + kDx[k], qy = y + kDy[k];
      if (qx < 0 || qy < 0 || qx >= kW || qy >= kH) continue;
      const int q = qy * kW + qx;
      if (lab[q] != lab[i]) by_other = true;
      if (kind[q] == 3) by_face = true;
    }
    if (lab[i] == 2 && by_other) {
      const double u = uni(rng);
      if (by_face && uni(rng) < look.crease_erode) {
        s.labels[i] = 0;
      } else if (u < look.jitter) {
        s.labels[i] = 0;
      } else if (u < 2 * look.jitter && !by_face) {
        for (int k = 0; k < 4; ++k) {
          const int qx = x + kDx[k], qy = y + kDy[k];
          if (qx >= 0 && qy >= 0 && qx < kW && qy < kH && lab[qy * kW + qx] == 1 && kind[qy * kW + qx] == 1)
            to_upper(qy * kW + qx);
        }
      }
    } else if (lab[i] == 1 && by_face && uni(rng) < look.crease_erode) {
      s.labels[i] = 0;
    } else if (lab[i] == 1 && kind[i] == 1 && by_other && near(i, 2, 1, lab) && uni(rng) < look.mixed) {
      set(i, cam.Ray(x, y), 0.5 * (t_top[i] + t_low[i]));
      s.labels[i] = 0;
    }
  }
  s.primitives = {FitRegion(s, 1, cam), FitRegion(s, 2, cam)};
  return s;
}

// The synthetic matcher fattens the upper region isotropically by bias_px at any step.
LapConfig Config(double bias_px = 2) {
  LapConfig c;
  c.boundary_bias_row_px = c.boundary_bias_col_px = bias_px;  // the synthetic matcher fattens isotropically,
  c.bias_zero_step_mm = 0;                                    // whatever the step
  c.bias_full_step_mm = 1;
  c.crease_bias_px = 0;
  return c;
}

#ifndef SEAMHEAD_ALLOC_COUNTER

struct Accuracy {
  int samples = 0, pieces = 0;
  double max_mm = 0, rms_mm = 0, max_angle_deg = 0;
  double coverage = 1;       // worst over the outline pieces in view
  int in_view = 0;           // outline pieces with a visible stretch
  bool oriented = true;      // n x tangent points into the upper plate
  double max_height_mm = 0;  // above the lower plate
};

// Nearest outline piece and point on it (segment index) to q; distance in the plane.
double NearestOnOutline(const Lap& lap, const Eigen::Vector2d& q, int only, int* piece, int* segment) {
  double best = INFINITY;
  for (int k = 0; k < static_cast<int>(lap.edges.size()); ++k) {
    if (only >= 0 && k != only) continue;
    const auto& e = lap.edges[k];
    for (int i = 0; i + 1 < static_cast<int>(e.size()); ++i) {
      const double d = SegmentDistance(q, e[i], e[i + 1]);
      if (d < best) {
        best = d;
        *piece = k;
        *segment = i;
      }
    }
  }
  return best;
}

// Every sample against the true corner under the outline piece most of its seam piece lies on (a seam
// piece ends at the plate's corner); coverage of each outline piece where its top edge is in the image
// (10 px from the border) and 10 mm from the piece's ends (the plate's corners).
Accuracy Evaluate(const IntersectionCurve& curve, const Lap& lap, const test::Camera& cam) {
  Accuracy a;
  a.pieces = static_cast<int>(curve.pieces().size());
  double sum2 = 0;
  for (const SeamRange& r : curve.pieces()) {
    const auto items = curve.items(r);
    std::vector<int> votes(lap.edges.size(), 0);
    for (const CurveSample& cs : items) {
      int k = 0, i = 0;
      NearestOnOutline(lap, lap.Coords(cs.position_mm), -1, &k, &i);
      ++votes[k];
    }
    const int own = static_cast<int>(std::max_element(votes.begin(), votes.end()) - votes.begin());
    for (int j = 0; j < r.count; ++j) {
      const CurveSample& cs = items[j];
      const Eigen::Vector2d q = lap.Coords(cs.position_mm);
      const double height = lap.n.dot(cs.position_mm - lap.origin);
      a.max_height_mm = std::max(a.max_height_mm, std::abs(height));
      int k = 0, i = 0;
      const double dist = std::hypot(NearestOnOutline(lap, q, own, &k, &i), height);
      const auto& e = lap.edges[own];
      const Eigen::Vector2d dir = (e[i + 1] - e[i]).normalized();
      const Eigen::Vector3d t3 = dir.x() * lap.e1 + dir.y() * lap.e2;
      const double angle = std::acos(std::min(1.0, std::abs(t3.dot(cs.tangent)))) / kDeg;
      a.max_mm = std::max(a.max_mm, dist);
      sum2 += dist * dist;
      a.max_angle_deg = std::max(a.max_angle_deg, angle);
      const Eigen::Vector3d left = lap.n.cross(cs.tangent);
      if (j >= 3 && j + 3 < r.count &&
          (!lap.inside(lap.Coords(cs.position_mm + 3 * left)) ||
           lap.inside(lap.Coords(cs.position_mm - 3 * left))))
        a.oriented = false;
      ++a.samples;
    }
  }
  a.rms_mm = a.samples > 0 ? std::sqrt(sum2 / a.samples) : 0;
  for (const auto& e : lap.edges) {
    int visible = 0, covered = 0;
    double along = 0, total = 0;
    for (int i = 0; i + 1 < static_cast<int>(e.size()); ++i) total += (e[i + 1] - e[i]).norm();
    double next = 0;
    for (int i = 0; i + 1 < static_cast<int>(e.size()); ++i) {
      const double l = (e[i + 1] - e[i]).norm();
      while (next <= along + l) {
        const Eigen::Vector2d q = e[i] + (next - along) / l * (e[i + 1] - e[i]);
        const Eigen::Vector2d px = Project(cam, lap.Lift(q, lap.h));
        if (next >= 10 && next <= total - 10 && px.x() >= 10 && px.y() >= 10 && px.x() <= kW - 11 &&
            px.y() <= kH - 11) {
          ++visible;
          const Eigen::Vector3d X = lap.Lift(q, 0);
          for (const CurveSample& cs : curve.all())
            if ((cs.position_mm - X).norm() <= 1.0) {
              ++covered;
              break;
            }
        }
        next += 1;
      }
      along += l;
    }
    if (visible > 20) {
      ++a.in_view;
      a.coverage = std::min(a.coverage, static_cast<double>(covered) / visible);
    }
  }
  return a;
}

// Each edge found says occluding exactly where the truth does.
void ExpectOcclusionAsTrue(const LapStats& st, const Lap& lap, const test::Camera& cam) {
  for (int i = 0; i < st.edges; ++i) {
    int k = 0, j = 0;
    NearestOnOutline(lap, lap.Coords(st.edge[i].corner.point_mm), -1, &k, &j);
    EXPECT_EQ(st.edge[i].occluding, Occluding(lap, cam, lap.edges[k], j)) << "edge " << i;
  }
}

void Print(const char* name, const Accuracy& a, const LapStats& st) {
  std::printf(
      "%s: %d edges, %d pieces, %d samples; off the corner max %.3f rms %.3f mm, tangent max %.3f deg, "
      "coverage %.3f (%d in view)\n",
      name, st.edges, a.pieces, a.samples, a.max_mm, a.rms_mm, a.max_angle_deg, a.coverage, a.in_view);
  for (int i = 0; i < st.edges; ++i) {
    const LapEdgeStats& e = st.edge[i];
    std::printf(
        "  edge %d: %d/%d points, rms %.3f mm, %s, face %d/%d pts rms %.3f angle %.2f deg, boundary offset "
        "%.3f mm, footprint %.3f mm, bias %.3f mm, %d pieces %.1f mm\n",
        i, e.inliers, e.edge_points, e.rms_mm, e.occluding ? "occluding" : "face seen", e.face_inliers,
        e.face_points, e.face_rms_mm, e.face_angle_deg, e.boundary_offset_mm, e.footprint_mm, e.bias_mm,
        e.pieces, e.length_mm);
  }
}

struct LapRun {
  IntersectionCurve curve;
  LapStats stats;
  Status status;
};

void Find(const Scan& s, const test::Camera& cam, const LapConfig& c, LapRun* run, bool viewpoint = true) {
  ASSERT_TRUE(run->curve.Configure(limits::kMaxSeamPathPoints).ok());
  LapSeamFinder finder;
  ASSERT_TRUE(finder.Configure(kW, kH, c).ok());
  if (viewpoint) finder.SetViewpoint(cam.centre);
  int upper = -1, lower = -1;
  ASSERT_TRUE(IsLapPair(s.primitives, 0, 1, c, &upper, &lower));
  EXPECT_EQ(upper, 1);
  EXPECT_EQ(lower, 0);
  run->status = finder.Find(s.grid(), s.label_view(), s.primitives, upper, lower, &run->curve, &run->stats);
}

void ExpectAccurate(const Accuracy& a, int edges_in_view) {
  EXPECT_GT(a.samples, 0);
  EXPECT_LT(a.max_mm, 0.2);
  EXPECT_LT(a.max_angle_deg, 1.0);
  EXPECT_GE(a.coverage, 0.9);
  EXPECT_EQ(a.in_view, edges_in_view);
  EXPECT_TRUE(a.oriented);
  EXPECT_LT(a.max_height_mm, 0.2);
}

TEST(SeamLap, TopViewOccludingStepCompensatesTheFattening) {
  // Looking straight down; the edge (rotated 25 deg in the image) beside the image centre, its face turned
  // away from the camera: the top edge occludes the corner, the matcher fattens the upper plate by 2 px.
  const test::Camera cam =
      test::Camera::LookAt({0, 0, 450}, {0, 0, 0}, kW, kH, kFocal, Eigen::Vector3d::UnitY());
  const Lap lap = HalfPlate(Lap{}, {40, 0}, 115);
  const Scan s = Render(lap, cam, Look{});
  LapRun run;
  Find(s, cam, Config(2), &run);
  ASSERT_TRUE(run.status.ok()) << run.status.message();
  const Accuracy a = Evaluate(run.curve, lap, cam);
  Print("top view, occluding, 2 px fattening compensated", a, run.stats);
  ASSERT_EQ(run.stats.edges, 1);
  EXPECT_TRUE(run.stats.edge[0].occluding);
  EXPECT_FALSE(run.stats.edge[0].face_fit);
  ExpectOcclusionAsTrue(run.stats, lap, cam);
  EXPECT_NEAR(run.stats.step_mm, 8, 0.05);
  ExpectAccurate(a, 1);
  for (int i = 1; i < run.curve.pieces()[0].count; ++i)
    EXPECT_NEAR((run.curve.all()[i].position_mm - run.curve.all()[i - 1].position_mm).norm(), 1.0, 1e-6);
  // Without the compensation the corner lies about 2 px (1 mm) outward.
  LapRun raw;
  Find(s, cam, Config(0), &raw);
  ASSERT_TRUE(raw.status.ok());
  const Accuracy b = Evaluate(raw.curve, lap, cam);
  Print("top view, occluding, not compensated", b, raw.stats);
  EXPECT_GT(b.max_mm, 0.6);
}

TEST(SeamLap, ObliqueViewOntoTheEdgeFaceFitsTheFace) {
  // The camera 33 deg off the normal on the lower plate's side: the edge face is seen (a strip of ~8 px,
  // unlabelled), the boundaries beside it eroded at the creases; the corner comes from the face.
  const test::Camera cam = test::Camera::LookAt({250, 30, 380}, {0, 0, 0}, kW, kH, kFocal);
  const Lap lap = HalfPlate(Lap{}, {0, 0}, 80);
  const Scan s = Render(lap, cam, Look{});
  LapRun run;
  Find(s, cam, Config(2), &run);
  ASSERT_TRUE(run.status.ok()) << run.status.message();
  const Accuracy a = Evaluate(run.curve, lap, cam);
  Print("oblique view onto the face", a, run.stats);
  ASSERT_EQ(run.stats.edges, 1);
  EXPECT_FALSE(run.stats.edge[0].occluding);
  EXPECT_TRUE(run.stats.edge[0].face_fit);
  EXPECT_NEAR(run.stats.edge[0].face_angle_deg, 0, 2);
  ExpectAccurate(a, 1);
}

TEST(SeamLap, ObliqueViewFromBehindTheStep) {
  // The same plate seen from the upper plate's side: the face is hidden, mixed-depth points at the step
  // look like a face but are seen edge-on and are not fitted.
  const test::Camera cam = test::Camera::LookAt({-250, 30, 380}, {0, 0, 0}, kW, kH, kFocal);
  const Lap lap = HalfPlate(Lap{}, {0, 0}, 80);
  const Scan s = Render(lap, cam, Look{});
  LapRun run;
  Find(s, cam, Config(2), &run);
  ASSERT_TRUE(run.status.ok()) << run.status.message();
  const Accuracy a = Evaluate(run.curve, lap, cam);
  Print("oblique view from behind the step", a, run.stats);
  ASSERT_EQ(run.stats.edges, 1);
  EXPECT_TRUE(run.stats.edge[0].occluding);
  ExpectAccurate(a, 1);
}

TEST(SeamLap, TiltedRectangularPlateHasFourEdges) {
  // Both plates tilted 15 deg, a 140 x 90 mm plate 6 mm thick rotated 30 deg, seen obliquely: two faces
  // seen, two steps occluding, every edge a piece.
  Lap base =
      Lap::Tilted(Eigen::AngleAxisd(15 * kDeg, Eigen::Vector3d::UnitX()) * Eigen::Vector3d::UnitZ(), 6);
  const Lap lap = RectanglePlate(base, {5, -5}, {70, 45}, 30);
  const test::Camera cam = test::Camera::LookAt({-90, -200, 400}, {0, 0, 0}, kW, kH, kFocal);
  const Scan s = Render(lap, cam, Look{});
  LapRun run;
  Find(s, cam, Config(2), &run);
  ASSERT_TRUE(run.status.ok()) << run.status.message();
  const Accuracy a = Evaluate(run.curve, lap, cam);
  Print("tilted rectangular plate", a, run.stats);
  EXPECT_EQ(run.stats.edges, 4);
  EXPECT_EQ(a.pieces, 4);
  ExpectOcclusionAsTrue(run.stats, lap, cam);
  ExpectAccurate(a, 4);
}

TEST(SeamLap, WavyEdgeIsFollowedWithALocalWindow) {
  // An edge bent +-1 mm over 120 mm (its mean 20 deg off the image columns: where a boundary runs along
  // the pixel grid for long, its position is only known to +-half a pixel): a straight line misses it by up
  // to 1 mm, the local regression follows it, less tightly at the ends of the piece (the image border),
  // where its windows are one-sided.
  const test::Camera cam =
      test::Camera::LookAt({0, 0, 450}, {0, 0, 0}, kW, kH, kFocal, Eigen::Vector3d::UnitY());
  const Lap lap = WavyPlate(Lap{}, 40, 1.0, 120, 20);
  const Scan s = Render(lap, cam, Look{});
  LapConfig c = Config(2);
  LapRun line;
  Find(s, cam, c, &line);
  ASSERT_TRUE(line.status.ok());
  const Accuracy straight = Evaluate(line.curve, lap, cam);
  Print("wavy edge, straight line", straight, line.stats);
  EXPECT_GT(straight.max_mm, 0.9);
  c.follow_window_mm = 24;
  LapRun follow;
  Find(s, cam, c, &follow);
  ASSERT_TRUE(follow.status.ok());
  const Accuracy a = Evaluate(follow.curve, lap, cam);
  Print("wavy edge, followed (24 mm window)", a, follow.stats);
  EXPECT_LT(a.rms_mm, 0.1);
  EXPECT_LT(a.max_mm, 0.3);
  EXPECT_LT(a.max_angle_deg, 2.5);
  EXPECT_GE(a.coverage, 0.9);
  EXPECT_TRUE(a.oriented);
  for (int i = 1; i < follow.curve.pieces()[0].count; ++i)
    EXPECT_NEAR((follow.curve.all()[i].position_mm - follow.curve.all()[i - 1].position_mm).norm(), 1.0,
                0.01);
}

TEST(SeamLap, WithoutViewpointTheWalksDecide) {
  const test::Camera top =
      test::Camera::LookAt({0, 0, 450}, {0, 0, 0}, kW, kH, kFocal, Eigen::Vector3d::UnitY());
  const Lap occluding = HalfPlate(Lap{}, {40, 0}, 115);
  Look clean;
  clean.mixed = 0;  // without a viewpoint, mixed points at a step would pass for a face
  const Scan s1 = Render(occluding, top, clean);
  LapRun a;
  Find(s1, top, Config(2), &a, false);
  ASSERT_TRUE(a.status.ok());
  ASSERT_EQ(a.stats.edges, 1);
  EXPECT_TRUE(a.stats.edge[0].occluding);
  ExpectAccurate(Evaluate(a.curve, occluding, top), 1);
  const test::Camera oblique = test::Camera::LookAt({250, 30, 380}, {0, 0, 0}, kW, kH, kFocal);
  const Lap seen = HalfPlate(Lap{}, {0, 0}, 80);
  const Scan s2 = Render(seen, oblique, clean);
  LapRun b;
  Find(s2, oblique, Config(2), &b, false);
  ASSERT_TRUE(b.status.ok());
  ASSERT_EQ(b.stats.edges, 1);
  EXPECT_TRUE(b.stats.edge[0].face_fit);
  ExpectAccurate(Evaluate(b.curve, seen, oblique), 1);
}

TEST(SeamLap, PairClassification) {
  const LapConfig c;
  const Primitive floor = test::PlanePrimitive({0, 0, 1}, {0, 0, 0}, 1);
  const Primitive plate = test::PlanePrimitive({0.02, 0, 1}, {30, 10, 8}, 2);
  const Primitive same = test::PlanePrimitive({0, 0.01, 1}, {50, 50, 0.3}, 3);  // no step
  const Primitive wall = test::PlanePrimitive({1, 0, 0}, {0, 0, 8}, 4);         // a right angle: fillet
  const Primitive high = test::PlanePrimitive({0, 0, 1}, {0, 0, 45}, 5);        // a step beyond 30 mm
  const Primitive tilted = test::PlanePrimitive({std::sin(8 * kDeg), 0, std::cos(8 * kDeg)}, {0, 0, 8}, 6);
  Primitive cyl = plate;
  cyl.type = Primitive::Type::kCylinder;
  bool a_upper = true;
  EXPECT_TRUE(IsLapPair(floor, plate, c, &a_upper));
  EXPECT_FALSE(a_upper);
  EXPECT_TRUE(IsLapPair(plate, floor, c, &a_upper));
  EXPECT_TRUE(a_upper);
  EXPECT_FALSE(IsLapPair(floor, same, c));
  EXPECT_FALSE(IsLapPair(floor, wall, c));
  EXPECT_FALSE(IsLapPair(floor, high, c));
  EXPECT_FALSE(IsLapPair(floor, tilted, c));
  EXPECT_FALSE(IsLapPair(floor, cyl, c));
  const PlanePairGeometry g = MeasurePlanePair(floor, wall);
  EXPECT_TRUE(g.planes);
  EXPECT_NEAR(g.angle_deg, 90, 1e-9);
  EXPECT_NEAR(MeasurePlanePair(floor, plate).step_mm, 8, 0.35);
  EXPECT_NEAR(MeasurePlanePair(plate, floor).step_mm, -8, 0.35);
  const std::vector<Primitive> prims = {plate, floor, wall};
  int upper = -1, lower = -1;
  EXPECT_TRUE(IsLapPair(prims, 1, 0, c, &upper, &lower));
  EXPECT_EQ(upper, 0);
  EXPECT_EQ(lower, 1);
  EXPECT_FALSE(IsLapPair(prims, 1, 2, c));
  EXPECT_FALSE(IsLapPair(prims, 0, 0, c));
  EXPECT_FALSE(IsLapPair(prims, 0, 3, c));
}

TEST(SeamLap, NotALapPairIsRefused) {
  const test::Camera cam =
      test::Camera::LookAt({0, 0, 450}, {0, 0, 0}, kW, kH, kFocal, Eigen::Vector3d::UnitY());
  const Lap lap = HalfPlate(Lap{}, {40, 0}, 115);
  Scan s = Render(lap, cam, Look{});
  IntersectionCurve curve;
  ASSERT_TRUE(curve.Configure(limits::kMaxSeamPathPoints).ok());
  LapSeamFinder finder;
  ASSERT_TRUE(finder.Configure(kW, kH, LapConfig{}).ok());
  // Upper and lower swapped.
  Status st = finder.Find(s.grid(), s.label_view(), s.primitives, 0, 1, &curve);
  EXPECT_EQ(st.code(), Code::kInvalidArgument) << st.message();
  // No step: the upper plane moved down onto the lower one.
  std::vector<Primitive> flat = s.primitives;
  flat[1].point_mm -= 8 * flat[1].normal;
  st = finder.Find(s.grid(), s.label_view(), flat, 1, 0, &curve);
  EXPECT_EQ(st.code(), Code::kInvalidArgument) << st.message();
  EXPECT_TRUE(curve.pieces().empty());
  // A right angle.
  std::vector<Primitive> corner = s.primitives;
  corner[1].normal = Eigen::Vector3d::UnitX();
  st = finder.Find(s.grid(), s.label_view(), corner, 1, 0, &curve);
  EXPECT_EQ(st.code(), Code::kInvalidArgument) << st.message();
  std::printf("refused: %s\n", st.message());
  // Not a plane, an index out of range, grid of another size.
  std::vector<Primitive> cyl = s.primitives;
  cyl[0].type = Primitive::Type::kCylinder;
  EXPECT_EQ(finder.Find(s.grid(), s.label_view(), cyl, 1, 0, &curve).code(), Code::kInvalidArgument);
  EXPECT_EQ(finder.Find(s.grid(), s.label_view(), s.primitives, 2, 0, &curve).code(), Code::kInvalidArgument);
  const PointGrid small{s.xyz.data(), kW / 2, kH};
  EXPECT_EQ(finder.Find(small, s.label_view(), s.primitives, 1, 0, &curve).code(), Code::kInvalidArgument);
  IntersectionCurve unconfigured;
  EXPECT_EQ(finder.Find(s.grid(), s.label_view(), s.primitives, 1, 0, &unconfigured).code(),
            Code::kInvalidArgument);
  LapSeamFinder fresh;
  EXPECT_EQ(fresh.Find(s.grid(), s.label_view(), s.primitives, 1, 0, &curve).code(),
            Code::kFailedPrecondition);
}

TEST(SeamLap, RegionsThatDoNotTouchGiveNoSeam) {
  const test::Camera cam =
      test::Camera::LookAt({0, 0, 450}, {0, 0, 0}, kW, kH, kFocal, Eigen::Vector3d::UnitY());
  const Lap lap = HalfPlate(Lap{}, {40, 0}, 115);
  Scan s = Render(lap, cam, Look{});
  // Unlabel a band 12 px wide beyond the upper region (no points there: a shadow wider than touch_px).
  std::vector<std::int32_t> lab = s.labels;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      bool near_upper = false;
      for (int d = -12; d <= 12 && !near_upper; ++d)
        near_upper = (x + d >= 0 && x + d < kW && lab[y * kW + x + d] == 2) ||
                     (y + d >= 0 && y + d < kH && lab[(y + d) * kW + x] == 2);
      const int i = y * kW + x;
      if (near_upper && lab[i] == 1) {
        s.labels[i] = 0;
        for (int k = 0; k < 3; ++k) s.xyz[3 * i + k] = std::numeric_limits<float>::quiet_NaN();
      }
    }
  LapRun run;
  Find(s, cam, LapConfig{}, &run);
  ASSERT_TRUE(run.status.ok()) << run.status.message();
  EXPECT_EQ(run.stats.boundary_points, 0);
  EXPECT_EQ(run.stats.edges, 0);
  EXPECT_TRUE(run.curve.pieces().empty());
  // With a third region between them instead (off both plates), they do not touch either.
  for (int i = 0; i < kW * kH; ++i)
    if (s.labels[i] == 0 && std::isnan(s.xyz[3 * i])) {
      s.labels[i] = 7;
      const Eigen::Vector3d p = cam.centre + 200 * cam.Ray(i % kW, i / kW);
      for (int k = 0; k < 3; ++k) s.xyz[3 * i + k] = static_cast<float>(p[k]);
    }
  LapRun third;
  Find(s, cam, LapConfig{}, &third);
  ASSERT_TRUE(third.status.ok());
  EXPECT_TRUE(third.curve.pieces().empty());
}

TEST(SeamLap, ConfigIsValidated) {
  EXPECT_TRUE(ValidateLapConfig(LapConfig{}).ok());
  auto bad = [](auto change) {
    LapConfig c;
    change(c);
    return ValidateLapConfig(c).code() == Code::kOutOfRange;
  };
  EXPECT_TRUE(bad([](LapConfig& c) { c.max_parallel_deg = 0; }));
  EXPECT_TRUE(bad([](LapConfig& c) { c.min_step_mm = 40; }));
  EXPECT_TRUE(bad([](LapConfig& c) { c.touch_px = 0; }));
  EXPECT_TRUE(bad([](LapConfig& c) { c.spacing_mm = 0; }));
  EXPECT_TRUE(bad([](LapConfig& c) { c.outlier_mm = -1; }));
  EXPECT_TRUE(bad([](LapConfig& c) { c.min_edge_points = 2; }));
  EXPECT_TRUE(bad([](LapConfig& c) { c.boundary_bias_row_px = 20; }));
  EXPECT_TRUE(bad([](LapConfig& c) { c.boundary_bias_col_px = -20; }));
  EXPECT_TRUE(bad([](LapConfig& c) { c.bias_full_step_mm = 1; }));
  EXPECT_TRUE(bad([](LapConfig& c) { c.max_edges = kMaxLapEdges + 1; }));
  EXPECT_TRUE(bad([](LapConfig& c) { c.max_face_incidence_deg = 90; }));
  EXPECT_TRUE(bad([](LapConfig& c) { c.follow_window_mm = NAN; }));
  LapSeamFinder f;
  EXPECT_FALSE(f.Configure(kW, kH, LapConfig{.max_parallel_deg = 40}).ok());
  EXPECT_FALSE(f.Configure(1, kH, LapConfig{}).ok());
}

#else  // SEAMHEAD_ALLOC_COUNTER

TEST(SeamLapNoAlloc, FindAllocatesNothingAfterConfigure) {
  const test::Camera top =
      test::Camera::LookAt({0, 0, 450}, {0, 0, 0}, kW, kH, kFocal, Eigen::Vector3d::UnitY());
  const test::Camera oblique = test::Camera::LookAt({-90, -200, 400}, {0, 0, 0}, kW, kH, kFocal);
  const Lap wavy = WavyPlate(Lap{}, 40, 1.0, 120, 20);
  const Lap rect = RectanglePlate(
      Lap::Tilted(Eigen::AngleAxisd(15 * kDeg, Eigen::Vector3d::UnitX()) * Eigen::Vector3d::UnitZ(), 6),
      {5, -5}, {70, 45}, 30);
  const test::Camera face_cam = test::Camera::LookAt({250, 30, 380}, {0, 0, 0}, kW, kH, kFocal);
  const Lap half = HalfPlate(Lap{}, {0, 0}, 80);
  const Scan s1 = Render(wavy, top, Look{}), s2 = Render(rect, oblique, Look{}),
             s3 = Render(half, face_cam, Look{});
  LapConfig c = Config(2);
  LapConfig cf = c;
  cf.follow_window_mm = 24;
  LapSeamFinder finder, follower, blind;
  ASSERT_TRUE(finder.Configure(kW, kH, c).ok());
  ASSERT_TRUE(follower.Configure(kW, kH, cf).ok());
  ASSERT_TRUE(blind.Configure(kW, kH, c).ok());  // no viewpoint
  finder.SetViewpoint(oblique.centre);
  follower.SetViewpoint(top.centre);
  IntersectionCurve curve;
  ASSERT_TRUE(curve.Configure(limits::kMaxSeamPathPoints).ok());
  LapStats st;
  std::vector<Primitive> wall = s2.primitives;
  wall[1].normal = Eigen::Vector3d::UnitX();
  bool ok = true;
  int samples = 0;
  auto run = [&] {
    ok = ok && follower.Find(s1.grid(), s1.label_view(), s1.primitives, 1, 0, &curve, &st).ok();
    samples += curve.size();
    ok = ok && finder.Find(s2.grid(), s2.label_view(), s2.primitives, 1, 0, &curve, &st).ok();
    samples += curve.size();
    ok = ok && finder.Find(s2.grid(), s2.label_view(), s2.primitives, 1, 0, &curve).ok();
    ok = ok && blind.Find(s3.grid(), s3.label_view(), s3.primitives, 1, 0, &curve, &st).ok() &&
         st.edges == 1 && st.edge[0].face_fit;
    samples += curve.size();
    ok = ok && !finder.Find(s2.grid(), s2.label_view(), wall, 1, 0, &curve).ok();  // an error path
    ok = ok && IsLapPair(s2.primitives, 0, 1, c) && !IsLapPair(wall, 0, 1, c);
  };
  run();  // warm-up
  ASSERT_TRUE(ok);
  samples = 0;
  const std::size_t before = test::AllocationCount();
  const auto t0 = std::chrono::steady_clock::now();
  test::ForbidEigenMalloc(true);
  for (int round = 0; round < 2; ++round) run();
  test::ForbidEigenMalloc(false);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  const std::size_t allocations = test::AllocationCount() - before;
  EXPECT_TRUE(ok);
  EXPECT_GT(samples, 1000);
  EXPECT_EQ(allocations, 0u);
  std::printf("2 rounds of lap seams (%d x %d, 5 calls each): %zu allocations, %d samples, %.1f ms\n", kW, kH,
              allocations, samples, ms);
}

#endif  // SEAMHEAD_ALLOC_COUNTER

}  // namespace
}  // namespace seamhead::test_seam_lap
