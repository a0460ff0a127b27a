#include "algo/segmentation.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <span>

#include "config/limits.h"

namespace seamhead {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;
constexpr int kHashSize = 2 * limits::kMaxPatchAdjacencies;  // a power of two
constexpr int kMergeScreenPoints = 256;                           // sample for a first, cheap merge trial
static_assert((kHashSize & (kHashSize - 1)) == 0, "adjacency hash size must be a power of two");

// Point moments of a patch: count, sum, sum of outer products (double: robot-frame offsets).
struct Moments {
  double n = 0;
  Eigen::Vector3d s = Eigen::Vector3d::Zero();
  Eigen::Matrix3d ss = Eigen::Matrix3d::Zero();
  void Add(const Eigen::Vector3d& p) {
    n += 1;
    s += p;
    ss.noalias() += p * p.transpose();
  }
  void Add(const Moments& o) {
    n += o.n;
    s += o.s;
    ss += o.ss;
  }
  // Total least squares plane of the points; false for fewer than 3.
  bool Plane(Eigen::Vector3d* normal, Eigen::Vector3d* centroid, double* rms) const {
    if (n < 3) return false;
    const Eigen::Vector3d c = s / n;
    const Eigen::Matrix3d cov = ss / n - c * c.transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
    es.computeDirect(cov);
    const Eigen::Vector3d nv = es.eigenvectors().col(0);
    if (!nv.allFinite()) return false;
    *normal = nv.normalized();
    *centroid = c;
    *rms = std::sqrt(std::max(es.eigenvalues()(0), 0.0));
    return true;
  }
};

// Distance of a pixel's point to its region's surface, with that region's tolerance.
struct SurfaceTest {
  bool cylinder = false, quadric = false;
  QuadricFit quad;
  Eigen::Vector3f n = Eigen::Vector3f::UnitZ(),
                  c = Eigen::Vector3f::Zero();  // plane normal / axis dir, point
  float r = 0, tol = 0;
  float Distance(const Eigen::Vector3f& p) const {
    if (quadric) return static_cast<float>(quad.SampsonDistance(p.cast<double>()));
    const Eigen::Vector3f q = p - c;
    if (!cylinder) return std::fabs(q.dot(n));
    return std::fabs((q - q.dot(n) * n).norm() - r);
  }
};

// Unit eigenvector of a symmetric positive semi-definite 3x3 matrix for its smallest eigenvalue, by
// Rayleigh quotient iteration on row cross products: the rows of C - lambda I span the plane
// orthogonal to that eigenvector, so their largest cross product is it. Two steps reach double
// precision for a plane-like patch (lambda0 << lambda1); returns false for a degenerate matrix.
bool SmallestEigenvector(const Eigen::Matrix3d& C, Eigen::Vector3d* v, double* lambda) {
  double shift = 0;
  Eigen::Vector3d best = Eigen::Vector3d::Zero();
  for (int it = 0; it < 2; ++it) {
    const Eigen::Matrix3d M = C - shift * Eigen::Matrix3d::Identity();
    const Eigen::Vector3d c0 = M.row(0).cross(M.row(1)), c1 = M.row(0).cross(M.row(2)),
                          c2 = M.row(1).cross(M.row(2));
    const double n0 = c0.squaredNorm(), n1 = c1.squaredNorm(), n2 = c2.squaredNorm();
    const Eigen::Vector3d& c = n0 >= n1 && n0 >= n2 ? c0 : (n1 >= n2 ? c1 : c2);
    const double nn = std::max({n0, n1, n2});
    if (!(nn > 1e-30 * std::pow(C.trace(), 4))) return it > 0 ? (*v = best, true) : false;
    best = c / std::sqrt(nn);
    shift = best.dot(C * best);
  }
  *v = best;
  *lambda = std::max(shift, 0.0);
  return v->allFinite();
}

}  // namespace

struct Segmenter::Patch {
  Moments m;
  double noise2 = 0;  // sum over its cells of the local plane fit's mean square residual
  int cells = 0, head = -1, tail = -1, parent = 0, version = 0, patches = 0;
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ(), centroid = Eigen::Vector3d::Zero();
  double plane_rms = 0;
  bool cylinder = false, quadric = false;
  CylinderFit cyl;
  QuadricFit quad;
  void UpdatePlane() { m.Plane(&normal, &centroid, &plane_rms); }
};

struct Segmenter::Pair {
  std::int32_t a = -1, b = -1;  // patch ids, a < b; a = -1: empty hash slot
  int contacts = 0;
  // Roots and their versions at the last failed cylinder trial: unchanged roots are not retried.
  int ra = -1, rb = -1, va = -1, vb = -1;
  int qra = -1, qrb = -1, qva = -1, qvb = -1;  // the same for quadric trials
};

Segmenter::Segmenter() = default;
Segmenter::~Segmenter() = default;

Status ValidateSegmentationConfig(const SegmentationConfig& c) {
  auto positive = [](float v) { return v > 0.0f && std::isfinite(v); };
  if (c.step < 1 || c.step > 16)
    return Status::Error(Code::kOutOfRange, "segmentation.step %d outside [1, 16]", c.step);
  if (c.normal_radius < 1 || c.normal_radius > 5)
    return Status::Error(Code::kOutOfRange, "segmentation.normal_radius %d outside [1, 5]", c.normal_radius);
  if (!positive(c.merge_noise_factor) || !positive(c.merge_floor_mm))
    return Status::Error(Code::kOutOfRange, "segmentation: merge_noise_factor %g, merge_floor_mm %g",
                         c.merge_noise_factor, c.merge_floor_mm);
  if (!positive(c.merge_quadric_rms_mm) || !(c.min_quadric_rank_margin >= 0 && c.min_quadric_rank_margin < 1))
    return Status::Error(Code::kOutOfRange,
                         "segmentation: merge_quadric_rms_mm %g, min_quadric_rank_margin %g",
                         c.merge_quadric_rms_mm, c.min_quadric_rank_margin);
  if (!positive(c.max_jump_mm) || !positive(c.pixel_max_jump_mm) || !positive(c.seed_max_rms_mm) ||
      !positive(c.max_distance_mm) || !positive(c.merge_plane_rms_mm) || !positive(c.merge_cylinder_rms_mm) ||
      !positive(c.label_max_distance_mm))
    return Status::Error(Code::kOutOfRange, "segmentation: distances (mm) must be > 0");
  if (!(c.max_angle_deg > 0 && c.max_angle_deg < 90) ||
      !(c.merge_plane_angle_deg > 0 && c.merge_plane_angle_deg < 90) ||
      !(c.merge_cylinder_max_angle_deg > 0 && c.merge_cylinder_max_angle_deg <= 90))
    return Status::Error(Code::kOutOfRange, "segmentation: angles must be in (0, 90) deg");
  if (c.min_patch_cells < 3 || c.min_region_cells < c.min_patch_cells)
    return Status::Error(Code::kOutOfRange,
                         "segmentation: min_patch_cells %d below 3 or above min_region_cells %d",
                         c.min_patch_cells, c.min_region_cells);
  if (c.merge_fit_points < 64 || c.merge_fit_points > limits::kMaxFitPoints)
    return Status::Error(Code::kOutOfRange, "segmentation.merge_fit_points %d outside [64, %d]",
                         c.merge_fit_points, limits::kMaxFitPoints);
  return Status::Ok();
}

Status Segmenter::Configure(int width, int height, const SegmentationConfig& config) {
  SH_TRY(ValidateSegmentationConfig(config));
  if (width < 2 || height < 2 || width > limits::kMaxImageWidth || height > limits::kMaxImageHeight)
    return Status::Error(Code::kInvalidArgument, "segmentation: size %dx%d", width, height);
  config_ = config;
  width_ = width;
  height_ = height;
  gw_ = (width + config.step - 1) / config.step;
  gh_ = (height + config.step - 1) / config.step;
  const std::size_t nc = static_cast<std::size_t>(gw_) * gh_, np = static_cast<std::size_t>(width) * height;
  normal_ = std::make_unique<float[]>(3 * nc);
  cell_xyz_ = std::make_unique<float[]>(3 * nc);
  rms_ = std::make_unique<float[]>(nc);
  cell_label_ = std::make_unique<std::int32_t[]>(nc);
  queue_ = std::make_unique<std::int32_t[]>(nc);
  next_ = std::make_unique<std::int32_t[]>(nc);
  order_ = std::make_unique<std::int32_t[]>(nc);
  tried_ = std::make_unique<std::uint8_t[]>(nc);
  label_ = std::make_unique<std::int32_t[]>(np);
  pixel_queue_ = std::make_unique<std::int32_t[]>(np);
  patch_ = std::make_unique<Patch[]>(limits::kMaxGrownPatches + 1);
  pair_ = std::make_unique<Pair[]>(limits::kMaxPatchAdjacencies);
  hash_ = std::make_unique<Pair[]>(kHashSize);
  rank_ = std::make_unique<int[]>(limits::kMaxGrownPatches + 1);
  final_label_ = std::make_unique<int[]>(limits::kMaxGrownPatches + 1);
  region_ = std::make_unique<Segment[]>(limits::kMaxRegions);
  fit_points_ = std::make_unique<Eigen::Vector3d[]>(config.merge_fit_points);
  fit_normals_ = std::make_unique<Eigen::Vector3d[]>(config.merge_fit_points);
  for (std::size_t i = 0; i < np; ++i) label_[i] = 0;
  regions_ = 0;
  return Status::Ok();
}

ImageView<const std::int32_t> Segmenter::labels() const {
  return {label_.get(), width_, height_, width_};
}

const Segment& Segmenter::region(int i) const {
  return region_[std::clamp(i, 0, limits::kMaxRegions - 1)];
}

bool Segmenter::Normal(int x, int y, Eigen::Vector3f* normal) const {
  if (!normal_ || x < 0 || y < 0 || x >= width_ || y >= height_) return false;
  const int s = config_.step;
  const int gx = std::min((x + s / 2) / s, gw_ - 1), gy = std::min((y + s / 2) / s, gh_ - 1);
  const float* n = normal_.get() + 3 * (static_cast<std::size_t>(gy) * gw_ + gx);
  if (std::isnan(n[0])) return false;
  *normal = Eigen::Vector3f(n[0], n[1], n[2]);
  return true;
}

Eigen::Vector3f Segmenter::CellPoint(int cell) const {
  return Eigen::Vector3f(cell_xyz_.get() + 3 * static_cast<std::size_t>(cell));
}

Status Segmenter::Run(const PointGrid& grid, SegmentationStats* stats) {
  if (!label_) return Status::Error(Code::kFailedPrecondition, "segmentation: not configured");
  if (grid.empty() || grid.width != width_ || grid.height != height_)
    return Status::Error(Code::kInvalidArgument, "segmentation: grid is %dx%d, configured %dx%d", grid.width,
                         grid.height, width_, height_);
  SegmentationStats st;
  st.cells = gw_ * gh_;
  LocalPlanes(grid);
  Grow(&st);
  Adjacency(&st);
  MergePlanes(&st);
  if (config_.merge_cylinders) MergeCylinders(&st);
  if (config_.merge_quadrics) MergeQuadrics(&st);
  Finish(&st);
  LabelPixels(grid, &st);
  for (int c = 0; c < st.cells; ++c) st.cells_with_normal += !std::isnan(normal_[3 * c]);
  if (stats) *stats = st;
  return Status::Ok();
}

// Local plane per cell over the (2r+1)^2 cells connected to it (within k * max_jump_mm at ring k).
void Segmenter::LocalPlanes(const PointGrid& grid) {
  const int R = config_.normal_radius, s = config_.step;
  const float jump = config_.max_jump_mm;
  const int min_count = std::max(6, (2 * R + 1) * (2 * R + 1) / 2);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  // The decimated points, contiguous; NaN where invalid.
  for (int gy = 0; gy < gh_; ++gy)
    for (int gx = 0; gx < gw_; ++gx) {
      float* q = cell_xyz_.get() + 3 * (static_cast<std::size_t>(gy) * gw_ + gx);
      if (grid.valid(gx * s, gy * s)) {
        const float* p = grid.at(gx * s, gy * s);
        q[0] = p[0], q[1] = p[1], q[2] = p[2];
      } else {
        q[0] = q[1] = q[2] = nan;
      }
    }
  const float* cp = cell_xyz_.get();
  float ring2[11][11];  // (k * max_jump)^2 at offset (i, j), k = max(|i|, |j|)
  for (int j = -R; j <= R; ++j)
    for (int i = -R; i <= R; ++i) {
      const float k = static_cast<float>(std::max(std::abs(i), std::abs(j))) * jump;
      ring2[j + R][i + R] = k * k;
    }
  for (int gy = 0; gy < gh_; ++gy) {
    for (int gx = 0; gx < gw_; ++gx) {
      const int c = gy * gw_ + gx;
      float* nc = normal_.get() + 3 * static_cast<std::size_t>(c);
      nc[0] = nc[1] = nc[2] = nan;
      rms_[c] = std::numeric_limits<float>::infinity();
      const float* p0 = cp + 3 * static_cast<std::size_t>(c);
      if (std::isnan(p0[0])) continue;
      float sx = 0, sy = 0, sz = 0, sxx = 0, sxy = 0, sxz = 0, syy = 0, syz = 0, szz = 0;
      int count = 0;
      const int y0 = std::max(gy - R, 0), y1 = std::min(gy + R, gh_ - 1);
      const int x0 = std::max(gx - R, 0), x1 = std::min(gx + R, gw_ - 1);
      for (int y = y0; y <= y1; ++y) {
        const float* row = cp + 3 * static_cast<std::size_t>(y) * gw_;
        const float* r2 = ring2[y - gy + R] + R - gx;
        for (int x = x0; x <= x1; ++x) {
          const float* q = row + 3 * x;
          const float dx = q[0] - p0[0], dy = q[1] - p0[1], dz = q[2] - p0[2];  // NaN fails the test below
          if (!(dx * dx + dy * dy + dz * dz <= r2[x])) continue;
          sx += dx, sy += dy, sz += dz;
          sxx += dx * dx, sxy += dx * dy, sxz += dx * dz;
          syy += dy * dy, syz += dy * dz, szz += dz * dz;
          ++count;
        }
      }
      if (count < min_count) continue;
      const double inv = 1.0 / count;
      const Eigen::Vector3d m(sx * inv, sy * inv, sz * inv);
      Eigen::Matrix3d cov;
      cov << sxx, sxy, sxz, sxy, syy, syz, sxz, syz, szz;
      cov = cov * inv - m * m.transpose();
      Eigen::Vector3d nn;
      double lambda = 0;
      if (!SmallestEigenvector(cov, &nn, &lambda)) continue;
      nc[0] = static_cast<float>(nn.x());
      nc[1] = static_cast<float>(nn.y());
      nc[2] = static_cast<float>(nn.z());
      rms_[c] = static_cast<float>(std::sqrt(lambda));
    }
  }
}

void Segmenter::Grow(SegmentationStats* st) {
  const int nc = gw_ * gh_;
  // Seeds, most planar first: counting sort of the local rms into buckets.
  constexpr int kBuckets = 64;
  int start[kBuckets + 1] = {};
  const float seed_max = config_.seed_max_rms_mm;
  auto bucket = [&](float r) { return std::min(static_cast<int>(r / seed_max * kBuckets), kBuckets - 1); };
  for (int c = 0; c < nc; ++c)
    if (rms_[c] <= seed_max) ++start[bucket(rms_[c]) + 1];
  for (int b = 0; b < kBuckets; ++b) start[b + 1] += start[b];
  const int seeds = start[kBuckets];
  for (int c = 0; c < nc; ++c)
    if (rms_[c] <= seed_max) order_[start[bucket(rms_[c])]++] = c;
  st->seeds = seeds;
  for (int c = 0; c < nc; ++c) {
    cell_label_[c] = 0;
    tried_[c] = 0;
  }
  patches_ = 0;
  const float jump2 = config_.max_jump_mm * config_.max_jump_mm;
  const double cos_max = std::cos(config_.max_angle_deg * kDeg);
  const double max_dist = config_.max_distance_mm;
  for (int si = 0; si < seeds; ++si) {
    const int seed = order_[si];
    if (cell_label_[seed] != 0 || tried_[seed]) continue;
    if (patches_ == limits::kMaxGrownPatches) {
      st->patch_capacity_reached = true;
      break;
    }
    const int id = patches_ + 1;
    Patch& P = patch_[id];
    P = Patch();
    Eigen::Vector3d nR = Eigen::Vector3f(normal_.get() + 3 * static_cast<std::size_t>(seed)).cast<double>();
    Eigen::Vector3d cR = CellPoint(seed).cast<double>();
    int head = 0, tail = 0, next_refit = 8;
    queue_[tail++] = seed;
    cell_label_[seed] = id;
    P.m.Add(cR);
    while (head < tail) {
      const int q = queue_[head++];
      const int qx = q % gw_, qy = q / gw_;
      const Eigen::Vector3f pq = CellPoint(q);
      const int nb[4] = {qx > 0 ? q - 1 : -1, qx + 1 < gw_ ? q + 1 : -1, qy > 0 ? q - gw_ : -1,
                         qy + 1 < gh_ ? q + gw_ : -1};
      for (int k = 0; k < 4; ++k) {
        const int b = nb[k];
        if (b < 0 || cell_label_[b] != 0) continue;
        const float* nf = normal_.get() + 3 * static_cast<std::size_t>(b);
        if (std::isnan(nf[0])) continue;
        const Eigen::Vector3f pb = CellPoint(b);
        if ((pb - pq).squaredNorm() > jump2) continue;
        const Eigen::Vector3d pd = pb.cast<double>();
        if (std::fabs(Eigen::Vector3f(nf).cast<double>().dot(nR)) < cos_max) continue;
        if (std::fabs((pd - cR).dot(nR)) > max_dist) continue;
        cell_label_[b] = id;
        queue_[tail++] = b;
        P.m.Add(pd);
        if (tail == next_refit) {
          Eigen::Vector3d n, c;
          double r;
          if (P.m.Plane(&n, &c, &r)) {
            nR = n;
            cR = c;
          }
          next_refit = next_refit < 512 ? 2 * next_refit : next_refit + 512;
        }
      }
    }
    if (tail < config_.min_patch_cells) {
      for (int i = 0; i < tail; ++i) {
        cell_label_[queue_[i]] = 0;
        tried_[queue_[i]] = 1;
      }
      ++st->dropped_small;
      continue;
    }
    for (int i = 0; i < tail; ++i) {
      next_[queue_[i]] = i + 1 < tail ? queue_[i + 1] : -1;
      tried_[queue_[i]] = 1;
      P.noise2 += static_cast<double>(rms_[queue_[i]]) * rms_[queue_[i]];
    }
    P.cells = tail;
    P.head = queue_[0];
    P.tail = queue_[tail - 1];
    P.parent = id;
    P.patches = 1;
    P.UpdatePlane();
    rank_[id] = 0;
    ++patches_;
  }
  st->patches = patches_;
}

void Segmenter::Adjacency(SegmentationStats* st) {
  for (int h = 0; h < kHashSize; ++h) hash_[h] = Pair();
  pairs_ = 0;
  const float jump2 = config_.max_jump_mm * config_.max_jump_mm;
  int used = 0;
  for (int c = 0; c < gw_ * gh_; ++c) {
    const int a = cell_label_[c];
    if (a == 0) continue;
    const int cx = c % gw_, cy = c / gw_;
    const int nb[2] = {cx + 1 < gw_ ? c + 1 : -1, cy + 1 < gh_ ? c + gw_ : -1};
    for (int b_cell : nb) {
      if (b_cell < 0) continue;
      const int b = cell_label_[b_cell];
      if (b == 0 || b == a) continue;
      if ((CellPoint(b_cell) - CellPoint(c)).squaredNorm() > jump2) continue;
      const int lo = std::min(a, b), hi = std::max(a, b);
      unsigned h =
          (static_cast<unsigned>(lo) * 73856093u ^ static_cast<unsigned>(hi) * 19349663u) & (kHashSize - 1);
      while (hash_[h].a != -1 && !(hash_[h].a == lo && hash_[h].b == hi)) h = (h + 1) & (kHashSize - 1);
      if (hash_[h].a == -1) {
        if (used == limits::kMaxPatchAdjacencies) {
          st->adjacency_capacity_reached = true;
          continue;
        }
        hash_[h].a = lo;
        hash_[h].b = hi;
        ++used;
      }
      ++hash_[h].contacts;
    }
  }
  for (int h = 0; h < kHashSize; ++h)
    if (hash_[h].a != -1) pair_[pairs_++] = hash_[h];
}

int Segmenter::Find(int p) {
  while (patch_[p].parent != p) {
    patch_[p].parent = patch_[patch_[p].parent].parent;
    p = patch_[p].parent;
  }
  return p;
}

// Joins two roots: the larger stays root and takes the other's moments and cells.
void Segmenter::Unite(int a, int b) {
  if (patch_[a].cells < patch_[b].cells) std::swap(a, b);
  Patch& A = patch_[a];
  Patch& B = patch_[b];
  B.parent = a;
  A.m.Add(B.m);
  A.noise2 += B.noise2;
  next_[A.tail] = B.head;
  A.tail = B.tail;
  A.cells += B.cells;
  A.patches += B.patches;
  A.version = std::max(A.version, B.version) + 1;
  if (!A.cylinder && B.cylinder) A.cyl = B.cyl;
  A.cylinder = A.cylinder || B.cylinder;
  if (!A.quadric && B.quadric) A.quad = B.quad;
  A.quadric = A.quadric || B.quadric;
  A.UpdatePlane();
}

void Segmenter::MergePlanes(SegmentationStats* st) {
  const double cos_max = std::cos(config_.merge_plane_angle_deg * kDeg);
  for (bool changed = true; changed;) {
    changed = false;
    for (int i = 0; i < pairs_; ++i) {
      const int ra = Find(pair_[i].a), rb = Find(pair_[i].b);
      if (ra == rb) continue;
      const Patch& A = patch_[ra];
      const Patch& B = patch_[rb];
      if (A.cylinder || B.cylinder || A.quadric || B.quadric || std::fabs(A.normal.dot(B.normal)) < cos_max)
        continue;
      Moments u = A.m;
      u.Add(B.m);
      Eigen::Vector3d n, c;
      double rms;
      if (!u.Plane(&n, &c, &rms) || rms > config_.merge_plane_rms_mm) continue;
      Unite(ra, rb);
      ++st->plane_merges;
      changed = true;
    }
  }
}

// Appends every stride-th cell of a root's list (point and normal) from `offset`; returns the new end.
int Segmenter::Gather(int root, int stride, int offset) {
  int k = offset, i = 0;
  for (int c = patch_[root].head; c >= 0 && k < config_.merge_fit_points; c = next_[c], ++i) {
    if (i % stride) continue;
    fit_points_[k] = CellPoint(c).cast<double>();
    fit_normals_[k] = Eigen::Vector3f(normal_.get() + 3 * static_cast<std::size_t>(c)).cast<double>();
    ++k;
  }
  return k;
}

void Segmenter::MergeCylinders(SegmentationStats* st) {
  const double cos_try = std::cos(config_.merge_cylinder_max_angle_deg * kDeg);
  const double sin_strip = std::sin(std::min(2.0 * config_.max_angle_deg, 89.0) * kDeg);
  for (bool changed = true; changed;) {
    changed = false;
    for (int i = 0; i < pairs_; ++i) {
      Pair& pr = pair_[i];
      const int ra = Find(pr.a), rb = Find(pr.b);
      if (ra == rb) continue;
      const Patch& A = patch_[ra];
      const Patch& B = patch_[rb];
      if (pr.contacts < 3) continue;                                                         // a corner touch
      if (pr.ra == ra && pr.rb == rb && pr.va == A.version && pr.vb == B.version) continue;  // failed before
      pr.ra = ra, pr.rb = rb, pr.va = A.version, pr.vb = B.version;
      // Cheap screens: strips of one cylinder have normals across its axis and not far apart.
      if (A.cylinder && B.cylinder) {
        // A narrow strip's own axis is poorly determined: it may still lie
        // across the larger part's axis like any strip of that cylinder.
        const Patch& big = A.cells >= B.cells ? A : B;
        const Patch& small = A.cells >= B.cells ? B : A;
        if (std::fabs(A.cyl.axis_dir.dot(B.cyl.axis_dir)) < std::cos(2.0 * config_.max_angle_deg * kDeg) &&
            std::fabs(small.normal.dot(big.cyl.axis_dir)) > sin_strip)
          continue;
      } else if (A.cylinder || B.cylinder) {
        const Patch& C = A.cylinder ? A : B;
        const Patch& S = A.cylinder ? B : A;
        if (std::fabs(S.normal.dot(C.cyl.axis_dir)) > sin_strip) continue;
      } else if (std::fabs(A.normal.dot(B.normal)) < cos_try) {
        continue;
      }
      const double tol = MergeTolerance(ra, rb, config_.merge_cylinder_rms_mm);
      ++st->cylinder_trials;
      // Screen on a small sample (cheap rejection), then refine on the full one.
      int stride = (A.cells + B.cells + kMergeScreenPoints - 1) / kMergeScreenPoints;
      int ka = Gather(ra, stride, 0);
      int kb = Gather(rb, stride, ka);
      std::span<const Eigen::Vector3d> pts(fit_points_.get(), kb);
      CylinderOptions quick = config_.cylinder;
      quick.robust.refits = std::min(quick.robust.refits, 1);
      quick.max_iterations = std::min(quick.max_iterations, 20);
      Result<CylinderFit> fit =
          A.cylinder   ? RefineCylinder(pts, A.cyl, quick)
          : B.cylinder ? RefineCylinder(pts, B.cyl, quick)
                       : FitCylinder(pts, std::span<const Eigen::Vector3d>(fit_normals_.get(), kb), quick);
      if (!fit.ok() || fit->rms_mm > 2 * tol) continue;
      stride = (A.cells + B.cells + config_.merge_fit_points - 1) / config_.merge_fit_points;
      ka = Gather(ra, stride, 0);
      kb = Gather(rb, stride, ka);
      pts = std::span<const Eigen::Vector3d>(fit_points_.get(), kb);
      fit = RefineCylinder(pts, *fit, config_.cylinder);
      if (!fit.ok() || fit->rms_mm > tol) continue;
      // Each part must lie on the union's cylinder, not just the union on average.
      if (!PartsFit(ka, kb, fit->threshold_mm, PartTolerance(ra, config_.merge_cylinder_rms_mm),
                    PartTolerance(rb, config_.merge_cylinder_rms_mm), false, &*fit, nullptr))
        continue;
      Unite(ra, rb);
      Patch& root = patch_[Find(ra)];
      root.cylinder = true;
      root.cyl = *fit;
      ++st->cylinder_merges;
      changed = true;
    }
  }
}

// Merge tolerance for two roots: relative to their local noise, within [merge_floor_mm, cap].
double Segmenter::MergeTolerance(int ra, int rb, double cap) const {
  const Patch& A = patch_[ra];
  const Patch& B = patch_[rb];
  const double noise = std::sqrt((A.noise2 + B.noise2) / std::max(A.cells + B.cells, 1));
  return std::min<double>(cap, std::max<double>(config_.merge_floor_mm, config_.merge_noise_factor * noise));
}

// The same for one root alone: a part is judged against its own noise, so a
// strip seen at a grazing angle (noisier) can still join the surface it lies on.
double Segmenter::PartTolerance(int r, double cap) const {
  const Patch& A = patch_[r];
  const double noise = std::sqrt(A.noise2 / std::max(A.cells, 1));
  return std::min<double>(cap, std::max<double>(config_.merge_floor_mm, config_.merge_noise_factor * noise));
}

// rms and inlier share of each part ([0, ka) and [ka, kb) of the gathered points) on a fitted surface,
// each within its own tolerance.
bool Segmenter::PartsFit(int ka, int kb, double threshold, double tol_a, double tol_b, bool quadric,
                         const CylinderFit* cyl, const QuadricFit* quad) const {
  for (int part = 0; part < 2; ++part) {
    const double tol = part == 0 ? tol_a : tol_b;
    const double part_threshold = std::max(threshold, 2.5 * tol);  // a noisier part gets its own inlier band
    const int lo = part == 0 ? 0 : ka, hi = part == 0 ? ka : kb;
    double s2 = 0;
    int in = 0;
    for (int k = lo; k < hi; ++k) {
      const double d =
          quadric ? quad->SampsonDistance(fit_points_[k]) : std::fabs(cyl->Distance(fit_points_[k]));
      if (!(d <= part_threshold)) continue;
      s2 += d * d;
      ++in;
    }
    if (hi <= lo || in < 0.9 * (hi - lo) || std::sqrt(s2 / std::max(in, 1)) > tol) return false;
  }
  return true;
}

void Segmenter::MergeQuadrics(SegmentationStats* st) {
  const double cos_try = std::cos(config_.merge_cylinder_max_angle_deg * kDeg);
  for (bool changed = true; changed;) {
    changed = false;
    for (int i = 0; i < pairs_; ++i) {
      Pair& pr = pair_[i];
      const int ra = Find(pr.a), rb = Find(pr.b);
      if (ra == rb || pr.contacts < 3) continue;
      const Patch& A = patch_[ra];
      const Patch& B = patch_[rb];
      if (pr.qra == ra && pr.qrb == rb && pr.qva == A.version && pr.qvb == B.version)
        continue;  // failed before
      pr.qra = ra, pr.qrb = rb, pr.qva = A.version, pr.qvb = B.version;
      const bool curved_a = A.quadric || A.cylinder, curved_b = B.quadric || B.cylinder;
      if (!curved_a && !curved_b && std::fabs(A.normal.dot(B.normal)) < cos_try) continue;
      const double tol = MergeTolerance(ra, rb, config_.merge_quadric_rms_mm);
      ++st->quadric_trials;
      int stride = (A.cells + B.cells + kMergeScreenPoints - 1) / kMergeScreenPoints;
      int ka = Gather(ra, stride, 0);
      int kb = Gather(rb, stride, ka);
      Result<QuadricFit> fit = FitQuadric(std::span<const Eigen::Vector3d>(fit_points_.get(), kb));
      if (!fit.ok() || fit->rms_mm > 2 * tol) continue;
      stride = (A.cells + B.cells + config_.merge_fit_points - 1) / config_.merge_fit_points;
      ka = Gather(ra, stride, 0);
      kb = Gather(rb, stride, ka);
      fit = FitQuadric(std::span<const Eigen::Vector3d>(fit_points_.get(), kb));
      if (!fit.ok() || fit->rms_mm > tol || fit->rank_margin < config_.min_quadric_rank_margin) continue;
      if (!PartsFit(ka, kb, fit->threshold_mm, tol, tol, true, nullptr, &*fit)) continue;
      Unite(ra, rb);
      Patch& root = patch_[Find(ra)];
      root.quadric = true;
      root.cylinder = false;  // one cylinder was only part of it
      root.quad = *fit;
      ++st->quadric_merges;
      changed = true;
    }
  }
}

void Segmenter::Finish(SegmentationStats* st) {
  int roots = 0;
  for (int i = 1; i <= patches_; ++i) {
    final_label_[i] = 0;
    if (Find(i) == i && patch_[i].cells >= config_.min_region_cells) rank_[roots++] = i;
  }
  std::sort(rank_.get(), rank_.get() + roots, [&](int a, int b) {
    return patch_[a].cells != patch_[b].cells ? patch_[a].cells > patch_[b].cells : a < b;
  });
  regions_ = std::min(roots, limits::kMaxRegions);
  st->dropped_over_capacity = roots - regions_;
  st->regions = regions_;
  for (int i = 0; i < regions_; ++i) {
    const Patch& P = patch_[rank_[i]];
    final_label_[rank_[i]] = i + 1;
    Segment& S = region_[i];
    S = Segment();
    S.label = i + 1;
    S.cells = P.cells;
    S.patches = P.patches;
    S.normal = P.normal;
    S.centroid_mm = P.centroid;
    S.plane_rms_mm = P.plane_rms;
    if (P.cylinder) {
      S.surface = Segment::Surface::kCylinder;
      S.axis_dir = P.cyl.axis_dir;
      S.axis_point_mm = P.cyl.axis_point_mm;
      S.radius_mm = P.cyl.radius_mm;
      S.cylinder_rms_mm = P.cyl.rms_mm;
    } else if (P.quadric) {
      S.surface = Segment::Surface::kQuadric;
      for (int k = 0; k < 10; ++k) S.quadric[k] = P.quad.q[k];
      S.quadric_rms_mm = P.quad.rms_mm;
    } else {
      S.surface =
          P.plane_rms <= config_.merge_plane_rms_mm ? Segment::Surface::kPlane : Segment::Surface::kCurved;
    }
  }
  for (int c = 0; c < gw_ * gh_; ++c) {
    const int l = cell_label_[c];
    cell_label_[c] = l ? final_label_[Find(l)] : 0;
  }
}

// Full resolution: each valid pixel takes, among the regions of the (up to) four cells around it, the
// one whose surface is nearest, if within tolerance and the cell's point is near; then the regions
// grow breadth-first over connected unlabelled pixels within tolerance of their surface.
void Segmenter::LabelPixels(const PointGrid& grid, SegmentationStats* st) {
  const int w = width_, h = height_, s = config_.step;
  SurfaceTest test[limits::kMaxRegions + 1];
  for (int i = 0; i < regions_; ++i) {
    const Segment& S = region_[i];
    SurfaceTest& t = test[i + 1];
    t.cylinder = S.surface == Segment::Surface::kCylinder;
    t.n = (t.cylinder ? S.axis_dir : S.normal).cast<float>();
    t.c = (t.cylinder ? S.axis_point_mm : S.centroid_mm).cast<float>();
    t.r = static_cast<float>(S.radius_mm);
    t.quadric = S.surface == Segment::Surface::kQuadric;
    for (int k = 0; k < 10; ++k) t.quad.q[k] = S.quadric[k];
    const double rms = t.cylinder ? S.cylinder_rms_mm : t.quadric ? S.quadric_rms_mm : S.plane_rms_mm;
    t.tol = static_cast<float>(std::max<double>(config_.label_max_distance_mm, 3.0 * rms));
  }
  const float jump2 = config_.pixel_max_jump_mm * config_.pixel_max_jump_mm;
  const float reach = (s + 1) * config_.pixel_max_jump_mm, reach2 = reach * reach;
  const float* xyz = grid.xyz;
  auto valid = [xyz](int i) {
    const float* p = xyz + 3 * static_cast<std::size_t>(i);
    return std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]);
  };
  auto point = [xyz](int i) { return Eigen::Vector3f(xyz + 3 * static_cast<std::size_t>(i)); };
  for (int y = 0; y < h; ++y) {
    std::int32_t* out = label_.get() + static_cast<std::size_t>(y) * w;
    const int gy0 = y / s, gy1 = std::min(gy0 + 1, gh_ - 1);
    for (int gx0 = 0; gx0 < gw_; ++gx0) {
      // The four cells around the pixels [gx0 * s, gx0 * s + s) of this row.
      const int gx1 = std::min(gx0 + 1, gw_ - 1);
      const int cells[4] = {gy0 * gw_ + gx0, gy0 * gw_ + gx1, gy1 * gw_ + gx0, gy1 * gw_ + gx1};
      const int l0 = cell_label_[cells[0]];
      const bool same =
          l0 == cell_label_[cells[1]] && l0 == cell_label_[cells[2]] && l0 == cell_label_[cells[3]];
      const int xend = std::min(gx0 * s + s, w);
      if (same && l0 == 0) {
        for (int x = gx0 * s; x < xend; ++x) out[x] = 0;
        continue;
      }
      for (int x = gx0 * s; x < xend; ++x) {
        out[x] = 0;
        const int p = y * w + x;
        if (!valid(p)) continue;
        const Eigen::Vector3f P = point(p);
        int best = 0;
        float best_d = std::numeric_limits<float>::infinity();
        for (int k = 0; k < (same ? 1 : 4); ++k) {
          const int L = cell_label_[cells[k]];
          if (L == 0 || (!same && (CellPoint(cells[k]) - P).squaredNorm() > reach2)) continue;
          const float d = test[L].Distance(P);
          if (d <= test[L].tol && d < best_d) best = L, best_d = d;
        }
        out[x] = best;
      }
    }
  }
  // Breadth-first growth from the labelled pixels next to unlabelled valid ones.
  int tail = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const int p = y * w + x;
      if (label_[p] == 0) continue;
      const bool edge = (x > 0 && label_[p - 1] == 0) || (x + 1 < w && label_[p + 1] == 0) ||
                        (y > 0 && label_[p - w] == 0) || (y + 1 < h && label_[p + w] == 0);
      if (edge) pixel_queue_[tail++] = p;
    }
  for (int head = 0; head < tail;) {
    const int p = pixel_queue_[head++];
    const int L = label_[p];
    const int px = p % w;
    const Eigen::Vector3f P = point(p);
    const int nb[4] = {px > 0 ? p - 1 : -1, px + 1 < w ? p + 1 : -1, p >= w ? p - w : -1,
                       p + w < w * h ? p + w : -1};
    for (int q : nb) {
      if (q < 0 || label_[q] != 0 || !valid(q)) continue;
      const Eigen::Vector3f Q = point(q);
      if ((Q - P).squaredNorm() > jump2 || !(test[L].Distance(Q) <= test[L].tol)) continue;
      label_[q] = L;
      pixel_queue_[tail++] = q;
    }
  }
  // Where two regions meet, each pixel goes to the nearer of the surfaces around it (growth order
  // decided above); changes propagate to the neighbours, within the tolerance bands only.
  tail = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const int p = y * w + x, L = label_[p];
      if (L == 0) continue;
      const bool border = (x > 0 && label_[p - 1] != L && label_[p - 1] != 0) ||
                          (x + 1 < w && label_[p + 1] != L && label_[p + 1] != 0) ||
                          (y > 0 && label_[p - w] != L && label_[p - w] != 0) ||
                          (y + 1 < h && label_[p + w] != L && label_[p + w] != 0);
      if (border) pixel_queue_[tail++] = p;
    }
  const int limit = static_cast<int>(std::min<std::size_t>(static_cast<std::size_t>(w) * h, 1u << 30));
  for (int head = 0, moves = 0; head < tail && moves < limit;) {
    const int p = pixel_queue_[head++];
    const int L = label_[p];
    const int px = p % w;
    const Eigen::Vector3f P = point(p);
    const int nb[4] = {px > 0 ? p - 1 : -1, px + 1 < w ? p + 1 : -1, p >= w ? p - w : -1,
                       p + w < w * h ? p + w : -1};
    int best = L;
    float best_d = test[L].Distance(P);
    for (int q : nb) {
      if (q < 0) continue;
      const int M = label_[q];
      if (M == 0 || M == best) continue;
      const float d = test[M].Distance(P);
      if (d <= test[M].tol && d < best_d && (point(q) - P).squaredNorm() <= jump2) best = M, best_d = d;
    }
    if (best == L) continue;
    label_[p] = best;
    ++moves;
    for (int q : nb)
      if (q >= 0 && label_[q] == L && tail < limit) pixel_queue_[tail++] = q;  // may now border `best`
    if (tail == limit) break;
  }
  // Pixel counts and bounding boxes, in local arrays (the region table is far apart in memory).
  int count[limits::kMaxRegions + 1] = {}, x0[limits::kMaxRegions + 1], x1[limits::kMaxRegions + 1],
                                  y0[limits::kMaxRegions + 1], y1[limits::kMaxRegions + 1];
  for (int y = 0; y < h; ++y) {
    const std::int32_t* row = label_.get() + static_cast<std::size_t>(y) * w;
    for (int x = 0; x < w; ++x) {
      const int L = row[x];
      if (L == 0) continue;
      if (count[L]++ == 0) x0[L] = x1[L] = x, y0[L] = y;
      x0[L] = std::min(x0[L], x), x1[L] = std::max(x1[L], x);
      y1[L] = y;
    }
  }
  for (int L = 1; L <= regions_; ++L) {
    Segment& S = region_[L - 1];
    S.pixels = count[L];
    st->labelled_pixels += count[L];
    if (count[L] > 0) S.x0 = x0[L], S.x1 = x1[L], S.y0 = y0[L], S.y1 = y1[L];
  }
}

}  // namespace seamhead
