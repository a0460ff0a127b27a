#include "algo/seam_lap.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "algo/geometry.h"
#include "algo/random.h"

namespace seamhead {

struct LapSeamFinder::EdgePoint {
  Eigen::Vector3d top;    // the boundary pixel's point on the upper plane
  Eigen::Vector3d lower;  // the lower pixel the walk reached, on the upper plane
  Eigen::Vector2d q;      // top in the upper plane's basis
  int x, y, lx, ly;       // boundary pixel, lower pixel
  int face;               // face points the walk crossed
  int owner;              // line; -1 none yet, -2 left out
};

struct LapSeamFinder::FacePoint {
  Eigen::Vector3d p;
  int pixel;
};

struct LapSeamFinder::Frame {
  const Primitive* up = nullptr;
  const Primitive* low = nullptr;
  std::int32_t lu = 0, ll = 0;     // labels
  Eigen::Vector3d nu, nl;          // unit normals, nu . nl > 0
  Eigen::Vector3d origin, e1, e2;  // the upper plane's basis
  double step = 0;                 // mm
  double Upper(const Eigen::Vector3d& p) const { return nu.dot(p - up->point_mm); }   // signed distance
  double Lower(const Eigen::Vector3d& p) const { return nl.dot(p - low->point_mm); }  // height above
};

namespace {

constexpr double kMinTrimMm = 0.05;  // trimmed refits never cut closer
constexpr int kRefits = 3;
constexpr int kRansacScorePoints = 1024;  // RANSAC scores a strided sample of this many
constexpr std::uint8_t kFaceMark = 16;    // marks: bits 0-3 edge point per walk direction, bit 4 face point

// A 2-D line by total least squares: centroid, unit direction; rms of the orthogonal distances.
struct Line2 {
  Eigen::Vector2d c = Eigen::Vector2d::Zero(), d = Eigen::Vector2d::UnitX();
  double rms = 0;
  int n = 0;
  double Distance(const Eigen::Vector2d& p) const {
    return std::abs(d.x() * (p.y() - c.y()) - d.y() * (p.x() - c.x()));
  }
};

// Accumulates points for Line2.
struct Moments2 {
  double n = 0, sx = 0, sy = 0, sxx = 0, sxy = 0, syy = 0;
  void Add(const Eigen::Vector2d& p) {
    n += 1;
    sx += p.x();
    sy += p.y();
    sxx += p.x() * p.x();
    sxy += p.x() * p.y();
    syy += p.y() * p.y();
  }
  bool Fit(Line2* line) const {
    if (n < 2) return false;
    const double mx = sx / n, my = sy / n;
    const double cxx = sxx / n - mx * mx, cxy = sxy / n - mx * my, cyy = syy / n - my * my;
    const double theta = 0.5 * std::atan2(2 * cxy, cxx - cyy);
    line->c = Eigen::Vector2d(mx, my);
    line->d = Eigen::Vector2d(std::cos(theta), std::sin(theta));
    // Smaller eigenvalue: the mean squared distance to the line.
    const double tr = cxx + cyy, det = cxx * cyy - cxy * cxy;
    const double small = 0.5 * tr - std::sqrt(std::max(0.0, 0.25 * tr * tr - det));
    line->rms = std::sqrt(std::max(0.0, small));
    line->n = static_cast<int>(n);
    return tr > 0;
  }
};

double NextThreshold(double rms, double cap) {
  return std::min(cap, std::max(3 * rms, kMinTrimMm));
}

bool IsPlane(const Primitive& p) {
  return p.type == Primitive::Type::kPlane && p.normal.allFinite() && p.normal.norm() > 0.5 &&
         p.point_mm.allFinite();
}

// The corner below the top edge, in the cross-section across it: the top point P (upper plane), the
// outward normal m and the plate normal n span it; the edge face is u = u0 + k v (u along m, v along n,
// from P); the corner is where it meets the lower plane. Also the derivative of the corner along the
// edge when P moves by dP.
struct CornerModel {
  Eigen::Vector3d m, n, nl, lower_point;
  double u0 = 0, k = 0;
  Eigen::Vector3d At(const Eigen::Vector3d& P, const Eigen::Vector3d& dP, Eigen::Vector3d* dX) const {
    const double D = nl.dot(n) + k * nl.dot(m);
    const double v = -(nl.dot(P - lower_point) + u0 * nl.dot(m)) / D;
    const double dv = -nl.dot(dP) / D;
    *dX = dP + dv * (k * m + n);
    return P + (u0 + k * v) * m + v * n;
  }
};

// A window's running bounds over points sorted by s, for increasing s.
struct Window {
  int lo = 0, hi = 0;
  template <typename S>
  void Advance(const S* sorted, int count, double s, double half) {
    while (lo < count && sorted[lo].s < s - half) ++lo;
    if (hi < lo) hi = lo;
    while (hi < count && sorted[hi].s <= s + half) ++hi;
  }
};

// The boundary's local course around s, over the edge points sorted by s (wide, narrow: the windows'
// bounds; s only increases from call to call), tricube weights: the slope *b by local linear regression over
// +-2 half, then the offset *a as the weighted mean of u - b (s_i - s) over +-half. The slope from the longer
// window is less noisy, and an offset with a given slope is no noisier at the end of a piece (where the
// window is one-sided) than in its middle. Each fit once more without the points beyond max(3 rms, 0.1 mm) of
// the first. False with too little support.
template <typename S>
bool LocalCourse(const S* sorted, int count, double s, double half, Window* wide, Window* narrow, double* a,
                 double* b) {
  auto weight = [](double d) {
    const double q = std::abs(d);
    if (q >= 1) return 0.0;
    const double t = 1 - q * q * q;
    return t * t * t;
  };
  // Slope: local linear over +-2 half.
  const double h2 = 2 * half;
  wide->Advance(sorted, count, s, h2);
  double a0 = 0, b0 = 0, cut = INFINITY;
  for (int pass = 0; pass < 2; ++pass) {
    double sw = 0, sd = 0, sdd = 0, su = 0, sdu = 0;
    int n = 0;
    for (int i = wide->lo; i < wide->hi; ++i) {
      const double d = (sorted[i].s - s) / h2, w = weight(d);
      if (w <= 0 || (pass > 0 && std::abs(sorted[i].u - a0 - b0 * d) > cut)) continue;
      sw += w;
      sd += w * d;
      sdd += w * d * d;
      su += w * sorted[i].u;
      sdu += w * d * sorted[i].u;
      ++n;
    }
    const double det = sw * sdd - sd * sd;
    if (n < 8 || !(det > 1e-6 * sw * sw)) return false;
    b0 = (sw * sdu - sd * su) / det;
    a0 = (su - b0 * sd) / sw;
    double r2 = 0;
    for (int i = wide->lo; i < wide->hi; ++i) {
      const double d = (sorted[i].s - s) / h2, e = sorted[i].u - a0 - b0 * d;
      r2 += weight(d) * e * e;
    }
    cut = std::max(3 * std::sqrt(r2 / sw), 0.1);
  }
  *b = b0 / h2;
  // Offset: the weighted mean with that slope over +-half.
  narrow->Advance(sorted, count, s, half);
  double off = a0;
  for (int pass = 0; pass < 2; ++pass) {
    double sw = 0, su = 0;
    int n = 0;
    for (int i = narrow->lo; i < narrow->hi; ++i) {
      const double e = sorted[i].u - *b * (sorted[i].s - s), w = weight((sorted[i].s - s) / half);
      if (w <= 0 || (pass > 0 && std::abs(e - off) > cut)) continue;
      sw += w;
      su += w * e;
      ++n;
    }
    if (n < 4 || !(sw > 0)) return false;
    off = su / sw;
    double r2 = 0;
    for (int i = narrow->lo; i < narrow->hi; ++i) {
      const double e = sorted[i].u - *b * (sorted[i].s - s) - off;
      r2 += weight((sorted[i].s - s) / half) * e * e;
    }
    cut = std::max(3 * std::sqrt(r2 / sw), 0.1);
  }
  *a = off;
  return true;
}

}  // namespace

struct LapSeamFinder::LineModel {
  Eigen::Vector3d c3, t3, m3;  // line point (the edge points' centroid), direction, outward normal
  CornerModel corner;
  double u_top = 0, u_slope = 0;  // the top edge: c3 + (u_top + u_slope s) m3 + s t3
  int first = 0, count = 0;       // its edge points in sorted_, by s
  double s_lo = 0, s_hi = 0;      // extent after clipping at the other edges
};

Status ValidateLapConfig(const LapConfig& c) {
  if (!(c.max_parallel_deg > 0 && c.max_parallel_deg <= 30))
    return Status::Error(Code::kOutOfRange, "lap: max_parallel_deg %g outside (0, 30]", c.max_parallel_deg);
  if (!(c.min_step_mm > 0 && c.min_step_mm < c.max_step_mm && c.max_step_mm <= 1000))
    return Status::Error(Code::kOutOfRange,
                         "lap: steps [%g, %g] mm: need 0 < min_step_mm < max_step_mm <= 1000", c.min_step_mm,
                         c.max_step_mm);
  if (c.touch_px < 1 || c.touch_px > 64)
    return Status::Error(Code::kOutOfRange, "lap: touch_px %d outside [1, 64]", c.touch_px);
  if (c.max_face_px < 0 || c.max_face_px > 512)
    return Status::Error(Code::kOutOfRange, "lap: max_face_px %d outside [0, 512]", c.max_face_px);
  if (!(c.spacing_mm >= 0.01 && c.spacing_mm <= 100))
    return Status::Error(Code::kOutOfRange, "lap: spacing_mm %g outside [0.01, 100]", c.spacing_mm);
  if (!(c.outlier_mm > 0 && c.outlier_mm <= 50))
    return Status::Error(Code::kOutOfRange, "lap: outlier_mm %g outside (0, 50]", c.outlier_mm);
  if (c.max_edge_points < 16 || c.max_edge_points > (1 << 22) || c.max_face_points < 16 ||
      c.max_face_points > (1 << 22))
    return Status::Error(Code::kOutOfRange, "lap: max_edge_points %d / max_face_points %d outside [16, %d]",
                         c.max_edge_points, c.max_face_points, 1 << 22);
  if (c.min_edge_points < 3 || c.min_edge_points > c.max_edge_points)
    return Status::Error(Code::kOutOfRange, "lap: min_edge_points %d outside [3, max_edge_points %d]",
                         c.min_edge_points, c.max_edge_points);
  if (!(std::abs(c.boundary_bias_row_px) <= 16 && std::abs(c.boundary_bias_col_px) <= 16 &&
        std::abs(c.crease_bias_px) <= 16))
    return Status::Error(Code::kOutOfRange, "lap: boundary biases %g, %g, %g px outside [-16, 16]",
                         c.boundary_bias_row_px, c.boundary_bias_col_px, c.crease_bias_px);
  if (!(c.bias_zero_step_mm >= 0 && c.bias_zero_step_mm < c.bias_full_step_mm && c.bias_full_step_mm <= 1000))
    return Status::Error(Code::kOutOfRange, "lap: bias steps [%g, %g] mm: need 0 <= zero < full <= 1000",
                         c.bias_zero_step_mm, c.bias_full_step_mm);
  if (!(c.face_margin_mm >= 0 && c.face_margin_mm <= 10))
    return Status::Error(Code::kOutOfRange, "lap: face_margin_mm %g outside [0, 10]", c.face_margin_mm);
  if (c.min_face_points < 3 || c.min_face_points > c.max_face_points)
    return Status::Error(Code::kOutOfRange, "lap: min_face_points %d outside [3, max_face_points %d]",
                         c.min_face_points, c.max_face_points);
  if (!(c.max_face_angle_deg > 0 && c.max_face_angle_deg <= 80))
    return Status::Error(Code::kOutOfRange, "lap: max_face_angle_deg %g outside (0, 80]",
                         c.max_face_angle_deg);
  if (!(c.max_face_incidence_deg > 0 && c.max_face_incidence_deg < 90))
    return Status::Error(Code::kOutOfRange, "lap: max_face_incidence_deg %g outside (0, 90)",
                         c.max_face_incidence_deg);
  if (!(c.max_gap_mm > 0 && c.max_gap_mm <= 1e4))
    return Status::Error(Code::kOutOfRange, "lap: max_gap_mm %g outside (0, 10000]", c.max_gap_mm);
  if (!(c.min_piece_mm >= 0 && c.min_piece_mm <= 1e4))
    return Status::Error(Code::kOutOfRange, "lap: min_piece_mm %g outside [0, 10000]", c.min_piece_mm);
  if (c.max_edges < 1 || c.max_edges > kMaxLapEdges)
    return Status::Error(Code::kOutOfRange, "lap: max_edges %d outside [1, %d]", c.max_edges, kMaxLapEdges);
  if (c.ransac_iterations < 1 || c.ransac_iterations > 100000)
    return Status::Error(Code::kOutOfRange, "lap: ransac_iterations %d outside [1, 100000]",
                         c.ransac_iterations);
  if (!(c.follow_window_mm >= 0 && c.follow_window_mm <= 1e4))
    return Status::Error(Code::kOutOfRange, "lap: follow_window_mm %g outside [0, 10000]",
                         c.follow_window_mm);
  return Status::Ok();
}

PlanePairGeometry MeasurePlanePair(const Primitive& a, const Primitive& b) {
  PlanePairGeometry g;
  if (!IsPlane(a) || !IsPlane(b)) return g;
  g.planes = true;
  const Eigen::Vector3d na = a.normal.normalized(), nb = b.normal.normalized();
  g.angle_deg = std::atan2(na.cross(nb).norm(), na.dot(nb)) * kRadToDeg;
  Eigen::Vector3d n = na + nb;
  if (n.norm() < 1e-9) n = na;  // opposite normals: no mean, the step is along a's
  n.normalize();
  // The offset of b's centroid from a's plane and of b's plane from a's centroid, averaged: symmetric and
  // independent of where the centroids lie when the planes are not quite parallel.
  const Eigen::Vector3d d = b.point_mm - a.point_mm;
  g.step_mm = 0.5 * (na.dot(d) + nb.dot(d));
  if (na.dot(nb) < 0) g.step_mm = n.dot(d);
  return g;
}

bool IsLapPair(const Primitive& a, const Primitive& b, const LapConfig& c, bool* a_is_upper) {
  const PlanePairGeometry g = MeasurePlanePair(a, b);
  if (!g.planes || !(g.angle_deg <= c.max_parallel_deg)) return false;
  const double step = std::abs(g.step_mm);
  if (!(step >= c.min_step_mm && step <= c.max_step_mm)) return false;
  if (a_is_upper) *a_is_upper = g.step_mm < 0;
  return true;
}

bool IsLapPair(std::span<const Primitive> primitives, int a, int b, const LapConfig& c, int* upper,
               int* lower) {
  const int n = static_cast<int>(primitives.size());
  if (a < 0 || b < 0 || a >= n || b >= n || a == b) return false;
  bool a_upper = false;
  if (!IsLapPair(primitives[a], primitives[b], c, &a_upper)) return false;
  if (upper) *upper = a_upper ? a : b;
  if (lower) *lower = a_upper ? b : a;
  return true;
}

LapSeamFinder::LapSeamFinder() = default;
LapSeamFinder::~LapSeamFinder() = default;

Status LapSeamFinder::Configure(int width, int height, const LapConfig& config) {
  SH_TRY(ValidateLapConfig(config));
  if (width < 3 || height < 3 || width > limits::kMaxImageWidth || height > limits::kMaxImageHeight)
    return Status::Error(Code::kOutOfRange, "lap: image %dx%d outside [3, %d]x[3, %d]", width, height,
                         limits::kMaxImageWidth, limits::kMaxImageHeight);
  config_ = config;
  width_ = width;
  height_ = height;
  edge_ = std::make_unique<EdgePoint[]>(config.max_edge_points);
  face_ = std::make_unique<FacePoint[]>(config.max_face_points);
  remaining_ = std::make_unique<int[]>(config.max_edge_points);
  walk_ = std::make_unique<int[]>(config.max_face_px + 1);
  sorted_ = std::make_unique<Sorted[]>(config.max_edge_points);
  lines_ = std::make_unique<LineModel[]>(kMaxLapEdges);
  mark_ = std::make_unique<std::uint8_t[]>(static_cast<std::size_t>(width) * height);
  std::fill(mark_.get(), mark_.get() + static_cast<std::size_t>(width) * height, 0);
  edges_ = faces_ = 0;
  return Status::Ok();
}

void LapSeamFinder::SetViewpoint(const Eigen::Vector3d& viewpoint_mm) {
  viewpoint_mm_ = viewpoint_mm;
  has_viewpoint_ = viewpoint_mm.allFinite();
}

// Step 2 of the header: edge points and face points (marks set while collecting, cleared at the end).
void LapSeamFinder::Collect(const PointGrid& grid, ImageView<const std::int32_t> labels, const Frame& f,
                            LapStats* st) {
  const LapConfig& c = config_;
  const double tol = c.outlier_mm, margin = std::min(c.face_margin_mm, 0.3 * f.step);
  const int w = width_, h = height_;
  static constexpr int kDx[4] = {1, -1, 0, 0}, kDy[4] = {0, 0, 1, -1};
  edges_ = faces_ = 0;
  for (int y = 0; y < h; ++y) {
    const std::int32_t* row = labels.row(y);
    for (int x = 0; x < w; ++x) {
      if (row[x] != f.lu || !grid.valid(x, y)) continue;
      for (int k = 0; k < 4; ++k) {
        const int dx = kDx[k], dy = kDy[k];
        const int x1 = x + dx, y1 = y + dy;
        if (x1 < 0 || y1 < 0 || x1 >= w || y1 >= h || labels.at(x1, y1) == f.lu) continue;
        // Walk outward until the lower region, giving up at the upper region, the image border, or
        // too many pixels of either kind.
        int other = 0, face = 0, kept = 0, hit = -1;
        for (int j = 1;; ++j) {
          const int qx = x + j * dx, qy = y + j * dy;
          if (qx < 0 || qy < 0 || qx >= w || qy >= h) break;
          const std::int32_t l = labels.at(qx, qy);
          if (l == f.lu) break;
          const bool valid = grid.valid(qx, qy);
          if (l == f.ll && valid) {
            hit = qy * w + qx;
            break;
          }
          bool between = false;
          if (valid) {
            const Eigen::Vector3d p = grid.point_d(qx, qy);
            const double zl = f.Lower(p), zu = f.Upper(p);
            between = zl > -tol && zu < tol;
            if (between && zl >= margin && zu <= -margin && kept < c.max_face_px) walk_[kept++] = qy * w + qx;
          }
          if (between ? ++face > c.max_face_px : ++other > c.touch_px) break;
        }
        if (hit < 0) continue;
        for (int i = 0; i < kept; ++i) {  // the walk's face points, once each
          const int g = walk_[i];
          if (mark_[g] & kFaceMark) continue;
          if (faces_ >= c.max_face_points) {
            st->face_capacity_reached = true;
            break;
          }
          mark_[g] |= kFaceMark;
          face_[faces_++] = FacePoint{grid.point_d(g % w, g / w), g};
        }
        // One edge point per boundary pixel and direction: the region's edge lies between the pixel and
        // its outward neighbour, on average half a pixel step out from the pixel's point.
        const int g = y * w + x;
        const std::uint8_t bit = static_cast<std::uint8_t>(1u << k);
        if (mark_[g] & bit) continue;
        if (edges_ >= c.max_edge_points) {
          st->edge_capacity_reached = true;
          continue;
        }
        mark_[g] |= bit;
        EdgePoint& e = edge_[edges_++];
        const Eigen::Vector3d p = grid.point_d(x, y), q = grid.point_d(hit % w, hit / w);
        e.top = p - f.Upper(p) * f.nu;
        const int bx = x - dx, by = y - dy;
        if (bx >= 0 && by >= 0 && bx < w && by < h && labels.at(bx, by) == f.lu && grid.valid(bx, by)) {
          const Eigen::Vector3d b = grid.point_d(bx, by);
          e.top += 0.5 * ((p - f.Upper(p) * f.nu) - (b - f.Upper(b) * f.nu));
        }
        e.lower = q - f.Upper(q) * f.nu;
        const Eigen::Vector3d r = e.top - f.origin;
        e.q = Eigen::Vector2d(r.dot(f.e1), r.dot(f.e2));
        e.x = x;
        e.y = y;
        e.lx = hit % w;
        e.ly = hit / w;
        e.face = kept;
        e.owner = -1;
      }
    }
  }
  for (int i = 0; i < edges_; ++i) mark_[static_cast<std::size_t>(edge_[i].y) * w + edge_[i].x] = 0;
  for (int i = 0; i < faces_; ++i) mark_[face_[i].pixel] = 0;
  st->boundary_points = edges_;
  st->face_candidates = faces_;
}

void LapSeamFinder::Model(const PointGrid& grid, ImageView<const std::int32_t> labels, const Frame& f,
                          int line, const Eigen::Vector2d& centre, const Eigen::Vector2d& direction,
                          double threshold, int first, LineModel* lm, LapEdgeStats* es) {
  const LapConfig& c = config_;
  const Eigen::Vector3d c3 = f.origin + centre.x() * f.e1 + centre.y() * f.e2;
  Eigen::Vector3d t3 = (direction.x() * f.e1 + direction.y() * f.e2).normalized();
  Eigen::Vector3d m3 = f.nu.cross(t3);
  // Inliers: within the trimmed threshold of the line; following the boundary, its whole band. Then the
  // outward side, the inliers' image moments, the walks that crossed a face.
  const Line2 line2{centre, direction};
  const double band = c.follow_window_mm > 0 ? INFINITY : threshold;
  auto inlier = [&](const EdgePoint& e) { return e.owner == line && line2.Distance(e.q) <= band; };
  double side = 0;
  int count = 0, crossed = 0;
  Moments2 image;
  for (int i = 0; i < edges_; ++i) {
    const EdgePoint& e = edge_[i];
    if (!inlier(e)) continue;
    side += m3.dot(e.lower - e.top);
    image.Add(Eigen::Vector2d(e.x, e.y));
    if (e.face > 0) ++crossed;
    ++count;
  }
  if (side < 0) m3 = -m3;
  t3 = f.nu.cross(m3);  // the upper plate on the left
  es->inliers = count;
  es->outward = m3;
  // The image normal of the boundary, outward, and the pixel footprint along it on the upper plate:
  // the derivative of the points along the image normal, from pixels 2 px inside.
  Line2 img;
  (void)image.Fit(&img);
  Eigen::Vector2d nu_img(-img.d.y(), img.d.x());
  double img_side = 0;
  for (int i = 0; i < edges_; ++i)
    if (inlier(edge_[i]))
      img_side += nu_img.dot(Eigen::Vector2d(edge_[i].lx - edge_[i].x, edge_[i].ly - edge_[i].y));
  if (img_side < 0) nu_img = -nu_img;
  const int sx = nu_img.x() >= 0 ? 1 : -1, sy = nu_img.y() >= 0 ? 1 : -1;
  const bool need_x = std::abs(nu_img.x()) > 0.1, need_y = std::abs(nu_img.y()) > 0.1;
  auto on_upper = [&](int x, int y, Eigen::Vector3d* p) {
    if (x < 0 || y < 0 || x >= width_ || y >= height_ || labels.at(x, y) != f.lu || !grid.valid(x, y))
      return false;
    const Eigen::Vector3d q = grid.point_d(x, y);
    *p = q - f.Upper(q) * f.nu;
    return true;
  };
  Sorted* sorted = sorted_.get() + first;
  // The footprint varies along the edge (perspective): a straight line in s through the points' values.
  double fn = 0, fs = 0, fss = 0, ff = 0, fsf = 0;
  int k = 0;
  for (int i = 0; i < edges_; ++i) {
    const EdgePoint& e = edge_[i];
    if (!inlier(e)) continue;
    const double s = t3.dot(e.top - c3);
    sorted[k++] = Sorted{s, m3.dot(e.top - c3)};
    Eigen::Vector3d px, py, J = Eigen::Vector3d::Zero();
    const bool okx = on_upper(e.x - 2 * sx, e.y, &px), oky = on_upper(e.x, e.y - 2 * sy, &py);
    if ((need_x && !okx) || (need_y && !oky)) continue;
    const Eigen::Vector3d p = grid.point_d(e.x, e.y), top = p - f.Upper(p) * f.nu;
    if (okx) J += nu_img.x() * (top - px) / (2.0 * sx);
    if (oky) J += nu_img.y() * (top - py) / (2.0 * sy);
    const double foot = J.dot(m3);
    fn += 1;
    fs += s;
    fss += s * s;
    ff += foot;
    fsf += s * foot;
  }
  std::sort(sorted, sorted + k, [](const Sorted& a, const Sorted& b) { return a.s < b.s; });
  double foot0 = fn > 0 ? ff / fn : 0, foot1 = 0;  // footprint at s = 0 (the centroid) and its slope
  const double fdet = fn * fss - fs * fs;
  if (fn >= 10 && fdet > 1e-9 * fn * fn) {
    foot1 = (fn * fsf - fs * ff) / fdet;
    foot0 = (ff - foot1 * fs) / fn;
  }
  if (!(foot0 > 0)) foot0 = foot1 = 0;
  es->footprint_mm = foot0;

  // An occluding step, or a seen edge face?
  es->occluding = has_viewpoint_ ? m3.dot(viewpoint_mm_ - c3) < 0 : 2 * crossed < count;
  // Where the corner comes from the boundary: the boundary's shift from the top edge along the image
  // normal (a step: by the normal's components across and along the rows, scaled by the step; a crease),
  // the footprint along the edge.
  const double ramp =
      std::clamp((f.step - c.bias_zero_step_mm) / (c.bias_full_step_mm - c.bias_zero_step_mm), 0.0, 1.0);
  const double shift_px = es->occluding ? ramp * (c.boundary_bias_row_px * nu_img.x() * nu_img.x() +
                                                  c.boundary_bias_col_px * nu_img.y() * nu_img.y())
                                        : c.crease_bias_px;
  es->bias_mm = shift_px * foot0;
  CornerModel corner{m3, f.nu, f.nl, f.low->point_mm, -es->bias_mm, 0};
  lm->u_slope = -shift_px * foot1;
  if (!es->occluding && k > 0) {
    // The face points of this line in the cross-section: u = m . (p - c3), v = n . (p - c3).
    const double s0 = sorted[0].s - c.outlier_mm, s1 = sorted[k - 1].s + c.outlier_mm;
    const double umax = f.step + c.outlier_mm;
    auto candidate = [&](const FacePoint& fp, Eigen::Vector2d* uv) {
      const Eigen::Vector3d r = fp.p - c3;
      const double s = t3.dot(r);
      if (s < s0 || s > s1) return false;
      *uv = Eigen::Vector2d(m3.dot(r), f.nu.dot(r));
      return std::abs(uv->x()) <= umax;
    };
    Moments2 mom;
    Eigen::Vector2d uv;
    for (int i = 0; i < faces_; ++i)
      if (candidate(face_[i], &uv)) mom.Add(uv);
    es->face_points = static_cast<int>(mom.n);
    // The face's line u(v) by trimmed least squares; square to the plates, its u by a trimmed mean.
    Line2 fl;
    bool ok = mom.n >= c.min_face_points && mom.Fit(&fl);
    double vmin = INFINITY, vmax = -INFINITY, mean_u = fl.c.x(), rms_u = INFINITY;
    int inliers_u = 0;
    for (int round = 0; ok && round < kRefits; ++round) {
      const double thr = NextThreshold(fl.rms, c.outlier_mm);
      const double thr_u = NextThreshold(
          round == 0 ? std::sqrt(std::max(0.0, mom.sxx / mom.n - mean_u * mean_u)) : rms_u, c.outlier_mm);
      Moments2 next;
      double lo_v = INFINITY, hi_v = -INFINITY, su = 0, suu = 0, nsu = 0;
      for (int i = 0; i < faces_; ++i) {
        if (!candidate(face_[i], &uv)) continue;
        if (std::abs(uv.x() - mean_u) <= thr_u) {
          su += uv.x();
          suu += uv.x() * uv.x();
          nsu += 1;
        }
        if (fl.Distance(uv) <= thr) {
          next.Add(uv);
          lo_v = std::min(lo_v, uv.y());
          hi_v = std::max(hi_v, uv.y());
        }
      }
      Line2 refit;
      if (next.n < c.min_face_points || !next.Fit(&refit) || nsu < c.min_face_points) {
        ok = round > 0;
        break;
      }
      fl = refit;
      vmin = lo_v;
      vmax = hi_v;
      mean_u = su / nsu;
      rms_u = std::sqrt(std::max(0.0, suu / nsu - mean_u * mean_u));
      inliers_u = static_cast<int>(nsu);
    }
    if (ok) {
      Eigen::Vector2d d = fl.d;  // (du, dv), upward
      if (d.y() < 0) d = -d;
      const double angle = std::atan2(-d.x(), d.y()) * kRadToDeg;  // > 0: the bottom leans outward
      const Eigen::Vector3d normal =
          c.square_edge ? m3 : Eigen::Vector3d((d.y() * m3 - d.x() * f.nu).normalized());  // outward
      bool seen = true;
      if (has_viewpoint_) {
        const Eigen::Vector3d at = c3 + fl.c.x() * m3 + fl.c.y() * f.nu;
        seen =
            normal.dot((viewpoint_mm_ - at).normalized()) >= std::cos(c.max_face_incidence_deg / kRadToDeg);
      }
      if (seen && std::abs(angle) <= c.max_face_angle_deg && vmax - vmin >= f.step / 4) {
        es->face_fit = true;
        es->face_inliers = c.square_edge ? inliers_u : fl.n;
        es->face_rms_mm = c.square_edge ? rms_u : fl.rms;
        es->face_angle_deg = angle;
        corner.k = c.square_edge ? 0 : d.x() / d.y();
        corner.u0 = c.square_edge ? mean_u : fl.c.x() - corner.k * fl.c.y();
        es->boundary_offset_mm = -corner.u0;
        es->bias_mm = 0;
        lm->u_slope = 0;
      }
    }
  }
  lm->c3 = c3;
  lm->t3 = t3;
  lm->m3 = m3;
  lm->corner = corner;
  lm->u_top = corner.u0;
  lm->first = first;
  lm->count = k;
  lm->s_lo = k > 0 ? sorted[0].s : 0;
  lm->s_hi = k > 0 ? sorted[k - 1].s : 0;
  const Eigen::Vector3d along = t3 + lm->u_slope * m3;  // d(top point)/ds
  es->top_edge = Line3{c3 + corner.u0 * m3, along.normalized()};
  Eigen::Vector3d d;
  const double mid = 0.5 * (lm->s_lo + lm->s_hi);
  const Eigen::Vector3d X = corner.At(c3 + mid * t3 + lm->u_slope * mid * m3, along, &d);
  es->corner = Line3{X, d.normalized()};
}

// Pieces: runs of edge points without gaps inside the extent, sampled along the corner.
Status LapSeamFinder::Emit(const LineModel& lm, LapEdgeStats* es, IntersectionCurve* out) {
  const LapConfig& c = config_;
  const Sorted* sorted = sorted_.get() + lm.first;
  const int k = lm.count;
  const bool follow = c.follow_window_mm > 0;
  const double half = 0.5 * c.follow_window_mm;
  Window wide, narrow;
  for (int a = 0; a < k;) {
    int b = a;
    while (b + 1 < k && sorted[b + 1].s - sorted[b].s <= c.max_gap_mm) ++b;
    const double sa = std::max(sorted[a].s, lm.s_lo), sb = std::min(sorted[b].s, lm.s_hi);
    a = b + 1;
    if (!(sb > sa)) continue;
    auto top = [&](double at, double off) { return lm.c3 + at * lm.t3 + (off + lm.u_slope * at) * lm.m3; };
    const Eigen::Vector3d along = lm.t3 + lm.u_slope * lm.m3;
    Eigen::Vector3d d0, d1;
    const Eigen::Vector3d X0 = lm.corner.At(top(sa, 0), along, &d0),
                          X1 = lm.corner.At(top(sb, 0), along, &d1);
    if ((X1 - X0).norm() < c.min_piece_mm) continue;
    if (!out->BeginPiece())
      return Status::Error(Code::kResourceExhausted, "lap: more than %d seam pieces", limits::kMaxSeamPieces);
    double s = sa, length = 0;
    Eigen::Vector3d prev = X0;
    while (s <= sb + 1e-9) {
      double off = 0, slope = 0;
      if (follow && !LocalCourse(sorted, k, s, half, &wide, &narrow, &off, &slope)) off = slope = 0;
      Eigen::Vector3d dX;
      const Eigen::Vector3d X = lm.corner.At(top(s, off), along + slope * lm.m3, &dX);
      const double speed = dX.norm();
      if (!(speed > 1e-9)) break;
      if (out->open_size() > 0) length += (X - prev).norm();
      prev = X;
      if (!out->Add(CurveSample{X, dX / speed}))
        return Status::Error(Code::kResourceExhausted, "lap: more than %d seam samples; raise spacing_mm",
                             out->capacity());
      s += c.spacing_mm / speed;
    }
    out->EndPiece();
    ++es->pieces;
    es->length_mm += length;
  }
  return Status::Ok();
}

Status LapSeamFinder::Find(const PointGrid& grid, ImageView<const std::int32_t> labels,
                           std::span<const Primitive> primitives, int upper, int lower,
                           IntersectionCurve* out, LapStats* stats) {
  LapStats local;
  LapStats* st = stats ? stats : &local;
  *st = LapStats{};
  if (!mark_) return Status::Error(Code::kFailedPrecondition, "lap: not configured");
  if (!out || out->capacity() == 0)
    return Status::Error(Code::kInvalidArgument, "lap: no configured output curve");
  out->clear();
  if (grid.empty() || grid.width != width_ || grid.height != height_ || labels.empty() ||
      labels.width != width_ || labels.height != height_)
    return Status::Error(Code::kInvalidArgument, "lap: grid %dx%d / labels %dx%d, configured for %dx%d",
                         grid.width, grid.height, labels.width, labels.height, width_, height_);
  const int n = static_cast<int>(primitives.size());
  if (upper < 0 || lower < 0 || upper >= n || lower >= n || upper == lower)
    return Status::Error(Code::kInvalidArgument, "lap: primitives %d and %d of %d", upper, lower, n);
  const Primitive &up = primitives[upper], &low = primitives[lower];
  if (!IsPlane(up) || !IsPlane(low))
    return Status::Error(Code::kInvalidArgument, "lap: regions %d and %d are a %s and a %s, need two planes",
                         up.region, low.region, TypeName(up.type), TypeName(low.type));
  const PlanePairGeometry pair = MeasurePlanePair(low, up);
  st->angle_deg = pair.angle_deg;
  st->step_mm = pair.step_mm;
  bool low_is_upper = false;
  if (!IsLapPair(low, up, config_, &low_is_upper) || low_is_upper)
    return Status::Error(
        Code::kInvalidArgument,
        "lap: regions %d over %d are no lap pair: normals %.2f deg apart (max %g), step %.2f mm "
        "(need [%g, %g])",
        up.region, low.region, pair.angle_deg, config_.max_parallel_deg, pair.step_mm, config_.min_step_mm,
        config_.max_step_mm);
  if (up.region == low.region || up.region == 0 || low.region == 0)
    return Status::Error(Code::kInvalidArgument, "lap: region labels %d and %d", up.region, low.region);

  Frame f;
  f.up = &up;
  f.low = &low;
  f.lu = up.region;
  f.ll = low.region;
  f.nu = up.normal.normalized();
  f.nl = low.normal.normalized();
  f.origin = up.point_mm;
  f.e1 = f.nu.unitOrthogonal();
  f.e2 = f.nu.cross(f.e1);
  f.step = pair.step_mm;
  Collect(grid, labels, f, st);

  // Step 3: sequential RANSAC, least squares with trimmed refits; then the model of each line.
  const LapConfig& c = config_;
  const double min_sep = 4 * c.outlier_mm;
  Lcg rng(0x2545F491u);
  int used = 0;  // of sorted_
  while (st->edges < c.max_edges) {
    const int line = st->edges;
    int r = 0;
    for (int i = 0; i < edges_; ++i)
      if (edge_[i].owner == -1) remaining_[r++] = i;
    if (r < c.min_edge_points) break;
    const int stride = std::max(1, r / kRansacScorePoints);
    int best = 0;
    Line2 cand;
    for (int it = 0; it < c.ransac_iterations; ++it) {
      const EdgePoint& a = edge_[remaining_[(rng.Next() >> 8) % r]];
      const EdgePoint& b = edge_[remaining_[(rng.Next() >> 8) % r]];
      const Eigen::Vector2d d = b.q - a.q;
      const double len = d.norm();
      if (len < min_sep) continue;
      const Line2 trial{a.q, d / len};
      int score = 0;
      for (int i = it % stride; i < r; i += stride)
        if (trial.Distance(edge_[remaining_[i]].q) <= c.outlier_mm) ++score;
      if (score > best) {
        best = score;
        cand = trial;
      }
    }
    if (best == 0) break;
    Line2 fit = cand;
    double thr = c.outlier_mm;
    bool ok = false;
    for (int round = 0; round <= kRefits; ++round) {
      Moments2 mom;
      for (int i = 0; i < r; ++i) {
        const EdgePoint& e = edge_[remaining_[i]];
        if (fit.Distance(e.q) <= thr) mom.Add(e.q);
      }
      Line2 next;
      if (mom.n < c.min_edge_points || !mom.Fit(&next)) break;
      fit = next;
      thr = NextThreshold(fit.rms, c.outlier_mm);
      ok = true;
    }
    // The band of the line leaves the pool either way.
    int band = 0;
    for (int i = 0; i < r; ++i) {
      EdgePoint& e = edge_[remaining_[i]];
      if (fit.Distance(e.q) <= c.outlier_mm) {
        e.owner = ok ? line : -2;
        ++band;
      }
    }
    if (!ok) {
      if (band == 0) break;
      continue;
    }
    // A fringe of an edge already found (parallel, within a few outlier bands) is not another edge.
    const Eigen::Vector3d c3 = f.origin + fit.c.x() * f.e1 + fit.c.y() * f.e2;
    const Eigen::Vector3d t3 = fit.d.x() * f.e1 + fit.d.y() * f.e2;
    bool duplicate = false;
    for (int j = 0; j < line; ++j)
      duplicate = duplicate || (std::abs(t3.dot(lines_[j].t3)) > std::cos(5 / kRadToDeg) &&
                                std::abs(lines_[j].m3.dot(c3 - lines_[j].c3)) < 3 * c.outlier_mm);
    if (duplicate) {
      for (int i = 0; i < r; ++i)
        if (edge_[remaining_[i]].owner == line) edge_[remaining_[i]].owner = -2;
      continue;
    }
    LapEdgeStats& es = st->edge[line];
    es = LapEdgeStats{};
    es.edge_points = band;
    es.rms_mm = fit.rms;
    Model(grid, labels, f, line, fit.c, fit.d, thr, used, &lines_[line], &es);
    used += lines_[line].count;
    ++st->edges;
  }
  // Edges meeting at a corner of the upper plate end there (the corner's edge points belong to both).
  for (int i = 0; i < st->edges; ++i)
    for (int j = 0; j < st->edges; ++j) {
      LineModel& a = lines_[i];
      const LineModel& b = lines_[j];
      const Eigen::Vector3d da = a.t3 + a.u_slope * a.m3, db = b.t3 + b.u_slope * b.m3, nb = f.nu.cross(db);
      const double den = nb.dot(da);
      if (i == j || std::abs(den) < std::sin(20 / kRadToDeg) * nb.norm() * da.norm()) continue;
      const Eigen::Vector3d pa = a.c3 + a.u_top * a.m3, pb = b.c3 + b.u_top * b.m3;
      const double sa = nb.dot(pb - pa) / den;        // along a
      const double sb = b.t3.dot(pa + sa * da - pb);  // along b
      const double m = c.max_gap_mm;
      const bool near_a = sa >= a.s_lo - m && sa <= a.s_hi + m, near_b = sb >= b.s_lo - m && sb <= b.s_hi + m;
      if (!near_a || !near_b) continue;
      if (std::abs(sa - a.s_hi) < std::abs(sa - a.s_lo))
        a.s_hi = std::min(a.s_hi, sa);
      else
        a.s_lo = std::max(a.s_lo, sa);
    }
  for (int i = 0; i < st->edges; ++i) SH_TRY(Emit(lines_[i], &st->edge[i], out));
  return Status::Ok();
}

}  // namespace seamhead
