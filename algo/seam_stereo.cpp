#include "algo/seam_stereo.h"

#include <algorithm>
#include <cmath>

namespace seamhead {

namespace {

bool Compatible(const SeamSample2D& l, const SeamSample2D& r, const SeamStereoConfig& c) {
  const double d = l.centre_x - r.centre_x;
  if (!(d >= c.min_disparity && d <= c.max_disparity)) return false;
  const double wl = l.right_x - l.left_x, wr = r.right_x - r.left_x;
  return std::max(wl, wr) <= c.max_width_ratio * std::min(wl, wr) + 1.0;
}

bool Finite(const Eigen::Matrix4d& m) {
  return m.allFinite();
}

}  // namespace

Status ValidateSeamStereoConfig(const SeamStereoConfig& c) {
  if (!(std::isfinite(c.min_disparity) && std::isfinite(c.max_disparity) &&
        c.min_disparity < c.max_disparity))
    return Status::Error(Code::kOutOfRange, "seam stereo: disparity range [%g, %g] px is empty",
                         c.min_disparity, c.max_disparity);
  if (c.min_overlap_rows < 1)
    return Status::Error(Code::kOutOfRange, "seam stereo: min_overlap_rows %d, need at least 1",
                         c.min_overlap_rows);
  if (!(c.max_width_ratio >= 1 && c.max_width_ratio <= 10))
    return Status::Error(Code::kOutOfRange, "seam stereo: max_width_ratio %g outside [1, 10]",
                         c.max_width_ratio);
  return Status::Ok();
}

Status MatchSeamPieces(const SeamPieces2D& left, const SeamPieces2D& right, const SeamStereoConfig& config,
                       SeamMatches* out, SeamMatchStats* stats) {
  SH_TRY(ValidateSeamStereoConfig(config));
  if (!out || out->capacity() == 0)
    return Status::Error(Code::kInvalidArgument, "seam stereo: no configured output");
  out->clear();
  if (stats) *stats = SeamMatchStats{};
  for (const SeamPiece2D& lp : left.pieces()) {
    int best = -1, best_count = 0;
    double best_spread = 0;
    for (int ri = 0; ri < static_cast<int>(right.pieces().size()); ++ri) {
      const SeamPiece2D& rp = right.pieces()[ri];
      const int y0 = std::max(lp.first_row, rp.first_row);
      const int y1 = std::min(lp.first_row + lp.count, rp.first_row + rp.count) - 1;
      int count = 0;
      double sum = 0, sum2 = 0;
      for (int y = y0; y <= y1; ++y) {
        const SeamSample2D& l = *left.AtRow(lp, y);
        const SeamSample2D& r = *right.AtRow(rp, y);
        if (!Compatible(l, r, config)) continue;
        const double d = l.centre_x - r.centre_x;
        ++count;
        sum += d;
        sum2 += d * d;
      }
      if (count < config.min_overlap_rows) continue;
      const double spread = sum2 / count - (sum / count) * (sum / count);
      if (count > best_count || (count == best_count && spread < best_spread)) {
        best = ri;
        best_count = count;
        best_spread = spread;
      }
    }
    if (best < 0) {
      if (stats) ++stats->unmatched_pieces;
      continue;
    }
    const SeamPiece2D& rp = right.pieces()[best];
    if (!out->BeginPiece()) {
      if (stats) stats->overflow += best_count;
      continue;
    }
    if (stats) ++stats->matched_pieces;
    const int y0 = std::max(lp.first_row, rp.first_row);
    const int y1 = std::min(lp.first_row + lp.count, rp.first_row + rp.count) - 1;
    for (int y = y0; y <= y1; ++y) {
      const SeamSample2D& l = *left.AtRow(lp, y);
      const SeamSample2D& r = *right.AtRow(rp, y);
      if (!Compatible(l, r, config)) {
        if (stats) ++stats->rows_rejected;
        continue;
      }
      SeamMatch m;
      m.y = l.y;
      m.left_x = l.left_x;
      m.centre_x = l.centre_x;
      m.right_x = l.right_x;
      m.d_left = l.left_x - r.left_x;
      m.d_centre = l.centre_x - r.centre_x;
      m.d_right = l.right_x - r.right_x;
      m.quality = std::min(l.quality, r.quality);
      if (!out->Add(m)) {
        if (stats) ++stats->overflow;
        continue;
      }
      if (stats) ++stats->rows;
    }
    out->EndPiece();
  }
  return Status::Ok();
}

Status TriangulateSeam(const SeamMatches& matches, const Eigen::Matrix4d& Q,
                       const Eigen::Matrix4d& robot_from_rect, SeamPoints3D* out, int* skipped) {
  if (!out || out->capacity() == 0)
    return Status::Error(Code::kInvalidArgument, "seam triangulation: no configured output");
  if (!Finite(Q) || !Finite(robot_from_rect))
    return Status::Error(Code::kInvalidArgument, "seam triangulation: Q or robot_from_rect is not finite");
  out->clear();
  if (skipped) *skipped = 0;
  const Eigen::Matrix4d M = robot_from_rect * Q;
  auto project = [&](double x, double y, double d, Eigen::Vector3d* p) {
    const Eigen::Vector4d h = M * Eigen::Vector4d(x, y, d, 1.0);
    if (!(std::abs(h.w()) > 1e-12) || !h.allFinite()) return false;
    // Behind the camera: Q's w = d / baseline keeps the sign of the disparity (OpenCV convention).
    if ((Q.row(3) * Eigen::Vector4d(x, y, d, 1.0)) <= 0) return false;
    *p = h.head<3>() / h.w();
    return p->allFinite();
  };
  for (const SeamRange& r : matches.pieces()) {
    if (!out->BeginPiece()) {
      if (skipped) *skipped += r.count;
      continue;
    }
    const int start = out->size();
    for (const SeamMatch& m : matches.items(r)) {
      SeamPoint3D p;
      if (!project(m.centre_x, m.y, m.d_centre, &p.position_mm) ||
          !project(m.left_x, m.y, m.d_left, &p.left_mm) || !project(m.right_x, m.y, m.d_right, &p.right_mm) ||
          !out->Add(p)) {
        if (skipped) ++*skipped;
        continue;
      }
      SeamPoint3D& q = out->items(SeamRange{out->size() - 1, 1})[0];
      q.row = m.y;
      q.left_x = m.left_x;
      q.right_x = m.right_x;
      q.quality = m.quality;
    }
    out->EndPiece();
    // Tangents by central differences within the piece, gap across them.
    const int n = out->size() - start;
    if (n <= 0) continue;
    std::span<SeamPoint3D> pts = out->items(SeamRange{start, n});
    for (int i = 0; i < n; ++i) {
      const int a = std::max(0, i - 2), b = std::min(n - 1, i + 2);
      Eigen::Vector3d t = pts[b].position_mm - pts[a].position_mm;
      const double len = t.norm();
      t = len > 1e-9 ? Eigen::Vector3d(t / len) : Eigen::Vector3d::UnitX();
      pts[i].tangent = t;
      const Eigen::Vector3d g = pts[i].right_mm - pts[i].left_mm;
      pts[i].gap_mm = n > 1 ? (g - g.dot(t) * t).norm() : g.norm();
    }
  }
  return Status::Ok();
}

namespace {

// Least-squares line P(x) = a + b x through the grid points of row y, x in [x0, x1]; one refit without
// points farther than max(2.5 rms, 0.2 mm). False with fewer than min_points points.
bool FitSide(const PointGrid& g, int y, int x0, int x1, int min_points, Eigen::Vector3d* a,
             Eigen::Vector3d* b) {
  x0 = std::max(0, x0);
  x1 = std::min(g.width - 1, x1);
  if (y < 0 || y >= g.height || x1 < x0) return false;
  double cutoff2 = INFINITY;
  for (int round = 0; round < 2; ++round) {
    double n = 0, sx = 0, sxx = 0;
    Eigen::Vector3d sp = Eigen::Vector3d::Zero(), sxp = Eigen::Vector3d::Zero();
    for (int x = x0; x <= x1; ++x) {
      if (!g.valid(x, y)) continue;
      const Eigen::Vector3d p = g.point_d(x, y);
      if (round == 1 && (p - (*a + *b * x)).squaredNorm() > cutoff2) continue;
      n += 1;
      sx += x;
      sxx += static_cast<double>(x) * x;
      sp += p;
      sxp += x * p;
    }
    if (n < min_points) return false;
    const double det = n * sxx - sx * sx;
    if (det <= 1e-9) return false;
    *b = (n * sxp - sx * sp) / det;
    *a = (sp - *b * sx) / n;
    if (round == 1) break;
    double rss = 0;
    for (int x = x0; x <= x1; ++x)
      if (g.valid(x, y)) rss += (g.point_d(x, y) - (*a + *b * x)).squaredNorm();
    const double cut = std::max(2.5 * std::sqrt(rss / n), 0.2);
    cutoff2 = cut * cut;
  }
  return true;
}

}  // namespace

Status CheckSeamAgainstSurface(const PointGrid& grid, const SeamSurfaceConfig& config, SeamPoints3D* points,
                               SeamSurfaceStats* stats) {
  if (grid.empty()) return Status::Error(Code::kInvalidArgument, "seam surface check: empty point grid");
  if (!points) return Status::Error(Code::kInvalidArgument, "seam surface check: no points");
  if (!(config.tolerance_mm > 0) || config.offset_px < 0 || config.band_px < 3 || config.band_px > 200 ||
      config.min_points < 2 || config.min_points > config.band_px)
    return Status::Error(Code::kOutOfRange,
                         "seam surface check: tolerance %g mm, offset %d px, band %d px, min_points %d: need "
                         "tolerance > 0, offset >= 0, band in [3, 200], 2 <= min_points <= band",
                         config.tolerance_mm, config.offset_px, config.band_px, config.min_points);
  if (stats) *stats = SeamSurfaceStats{};
  for (const SeamRange& r : points->pieces()) {
    for (SeamPoint3D& p : points->items(r)) {
      const int y = static_cast<int>(std::lround(p.row));
      const int xl = static_cast<int>(std::floor(p.left_x)) - config.offset_px;
      const int xr = static_cast<int>(std::ceil(p.right_x)) + config.offset_px;
      Eigen::Vector3d al, bl, ar, br;
      if (!FitSide(grid, y, xl - config.band_px + 1, xl, config.min_points, &al, &bl) ||
          !FitSide(grid, y, xr, xr + config.band_px - 1, config.min_points, &ar, &br)) {
        p.surface = SeamPoint3D::Surface::kNoSurface;
        p.surface_dist_mm = 0;
        if (stats) ++stats->no_surface;
        continue;
      }
      const Eigen::Vector3d sl = al + bl * p.left_x, sr = ar + br * p.right_x;
      p.surface_left_mm = sl;
      p.surface_right_mm = sr;
      const Eigen::Vector3d u = sr - sl;
      const double len = u.norm();
      const Eigen::Vector3d v = p.position_mm - sl;
      double dist;
      if (len < 1e-9) {
        dist = v.norm();
      } else {
        const double s = std::clamp(v.dot(u) / (len * len), 0.0, 1.0);
        dist = (v - s * u).norm();
      }
      p.surface_dist_mm = dist;
      if (stats) ++stats->checked;
      if (dist > config.tolerance_mm) {
        p.surface = SeamPoint3D::Surface::kOffSurface;
        if (stats) ++stats->rejected;
      } else {
        p.surface = SeamPoint3D::Surface::kOnSurface;
        if (stats) ++stats->on_surface;
      }
    }
  }
  if (config.remove_rejected)
    points->Filter([](const SeamPoint3D& p) { return p.surface != SeamPoint3D::Surface::kOffSurface; });
  return Status::Ok();
}

}  // namespace seamhead
