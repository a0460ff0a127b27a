#include "algo/min_area_rect.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>

namespace seamhead {
namespace {

using P2 = MinAreaRectangle::Point2;

double Cross(const P2& o, const P2& a, const P2& b) {
  return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
}

// Andrew's monotone chain over sorted points; writes the counter-clockwise hull (no repeated point)
// into `hull` (room for 2n) and returns its size.
int MonotoneChain(const P2* p, int n, P2* hull) {
  if (n < 3) {
    for (int i = 0; i < n; ++i) hull[i] = p[i];
    return n;
  }
  int k = 0;
  for (int i = 0; i < n; ++i) {
    while (k >= 2 && Cross(hull[k - 2], hull[k - 1], p[i]) <= 0) --k;
    hull[k++] = p[i];
  }
  for (int i = n - 2, lower = k + 1; i >= 0; --i) {
    while (k >= lower && Cross(hull[k - 2], hull[k - 1], p[i]) <= 0) --k;
    hull[k++] = p[i];
  }
  return k - 1;
}

}  // namespace

Status MinAreaRectangle::Configure(int max_points) {
  if (max_points < 3) return Status::Error(Code::kInvalidArgument, "rectangle: capacity %d", max_points);
  capacity_ = max_points;
  pts_ = std::make_unique<P2[]>(max_points);
  hull_ = std::make_unique<P2[]>(2 * static_cast<std::size_t>(max_points) + 1);
  return Status::Ok();
}

Result<PlaneRectangle> MinAreaRectangle::Fit(std::span<const Eigen::Vector3d> points,
                                             const Eigen::Vector3d& normal, const Eigen::Vector3d& point_mm,
                                             double max_distance_mm) {
  if (!pts_) return Status::Error(Code::kFailedPrecondition, "rectangle: not configured");
  if (points.size() > static_cast<std::size_t>(capacity_))
    return Status::Error(Code::kResourceExhausted, "rectangle: %zu points, capacity %d", points.size(),
                         capacity_);
  if (!normal.allFinite() || std::fabs(normal.norm() - 1) > 1e-6 || !point_mm.allFinite() ||
      !(max_distance_mm > 0))
    return Status::Error(Code::kInvalidArgument, "rectangle: plane not valid (|normal| %g, distance %g mm)",
                         normal.norm(), max_distance_mm);
  const Eigen::Vector3d e1 = normal.unitOrthogonal(), e2 = normal.cross(e1);
  int n = 0;
  for (const Eigen::Vector3d& p : points) {
    if (!p.allFinite()) continue;
    const Eigen::Vector3d q = p - point_mm;
    if (!(std::fabs(q.dot(normal)) <= max_distance_mm)) continue;
    pts_[n++] = {q.dot(e1), q.dot(e2)};
  }
  if (n < 3) return Status::Error(Code::kInvalidArgument, "rectangle: %d points in the plane, need 3", n);
  const int used = n;
  // Akl–Toussaint: drop the points strictly inside the hull of the 8 extremes in x, y, x+y, x-y.
  {
    int ext[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    auto key = [](const P2& p, int k) {
      switch (k) {
        case 0:
          return p.x;
        case 1:
          return p.y;
        case 2:
          return p.x + p.y;
        default:
          return p.x - p.y;
      }
    };
    for (int i = 1; i < n; ++i)
      for (int k = 0; k < 4; ++k) {
        if (key(pts_[i], k) > key(pts_[ext[2 * k]], k)) ext[2 * k] = i;
        if (key(pts_[i], k) < key(pts_[ext[2 * k + 1]], k)) ext[2 * k + 1] = i;
      }
    P2 oct[8], oct_hull[17];
    for (int k = 0; k < 8; ++k) oct[k] = pts_[ext[k]];
    std::sort(oct, oct + 8, [](const P2& a, const P2& b) { return a.x < b.x || (a.x == b.x && a.y < b.y); });
    const int m = MonotoneChain(oct, 8, oct_hull);
    if (m >= 3) {
      int kept = 0;
      for (int i = 0; i < n; ++i) {
        bool inside = true;
        for (int j = 0; j < m && inside; ++j)
          inside = Cross(oct_hull[j], oct_hull[(j + 1) % m], pts_[i]) > 1e-9;
        if (!inside) pts_[kept++] = pts_[i];
      }
      n = kept;
    }
  }
  std::sort(pts_.get(), pts_.get() + n,
            [](const P2& a, const P2& b) { return a.x < b.x || (a.x == b.x && a.y < b.y); });
  const int h = MonotoneChain(pts_.get(), n, hull_.get());
  const P2* H = hull_.get();
  double area2 = 0;
  for (int i = 0; i < h; ++i) area2 += Cross({0, 0}, H[i], H[(i + 1) % h]);
  double span = 0;
  for (int i = 0; i < h; ++i) span = std::max(span, std::hypot(H[i].x - H[0].x, H[i].y - H[0].y));
  if (h < 3 || !(area2 > 1e-9 * span * span))
    return Status::Error(Code::kInvalidArgument, "rectangle: the %d points are collinear in the plane", n);

  // Rotating calipers: for hull edge i, r / l are the extremes along the edge, t the farthest across it.
  auto along = [&](int k, double ex, double ey) { return H[k].x * ex + H[k].y * ey; };
  double best = std::numeric_limits<double>::infinity();
  double bex = 1, bey = 0, bmin = 0, bmax = 0, bbase = 0, btop = 0;
  int r = 0, t = 0, l = 0;
  for (int i = 0; i < h; ++i) {
    const int j = (i + 1) % h;
    const double len = std::hypot(H[j].x - H[i].x, H[j].y - H[i].y);
    if (!(len > 0)) continue;
    const double ex = (H[j].x - H[i].x) / len, ey = (H[j].y - H[i].y) / len;
    const double nx = -ey, ny = ex;  // inward for a counter-clockwise hull
    if (i == 0) {
      for (int k = 1; k < h; ++k) {
        if (along(k, ex, ey) > along(r, ex, ey)) r = k;
        if (along(k, nx, ny) > along(t, nx, ny)) t = k;
        if (along(k, ex, ey) < along(l, ex, ey)) l = k;
      }
    } else {
      while (along((r + 1) % h, ex, ey) > along(r, ex, ey)) r = (r + 1) % h;
      while (along((t + 1) % h, nx, ny) > along(t, nx, ny)) t = (t + 1) % h;
      while (along((l + 1) % h, ex, ey) < along(l, ex, ey)) l = (l + 1) % h;
    }
    const double lo = along(l, ex, ey), hi = along(r, ex, ey);
    const double base = along(i, nx, ny), top = along(t, nx, ny);
    const double area = (hi - lo) * (top - base);
    if (area < best) {
      best = area;
      bex = ex, bey = ey, bmin = lo, bmax = hi, bbase = base, btop = top;
    }
  }
  const double bnx = -bey, bny = bex;
  auto to3 = [&](double a, double b) {
    const double x = a * bex + b * bnx, y = a * bey + b * bny;
    return Eigen::Vector3d(point_mm + x * e1 + y * e2);
  };
  PlaneRectangle rect;
  rect.corners_mm[0] = to3(bmin, bbase);
  rect.corners_mm[1] = to3(bmax, bbase);
  rect.corners_mm[2] = to3(bmax, btop);
  rect.corners_mm[3] = to3(bmin, btop);
  rect.center_mm = to3(0.5 * (bmin + bmax), 0.5 * (bbase + btop));
  const Eigen::Vector3d da = (bex * e1 + bey * e2).normalized(), db = (bnx * e1 + bny * e2).normalized();
  const double a = bmax - bmin, b = btop - bbase;
  rect.extent_mm[0] = std::max(a, b);
  rect.extent_mm[1] = std::min(a, b);
  rect.length_dir = a >= b ? da : db;
  rect.width_dir = a >= b ? db : da;
  rect.points = used;
  rect.hull_vertices = h;
  return rect;
}

}  // namespace seamhead
