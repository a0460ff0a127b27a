// Click-to-measure: a corner near the operator's click in the rectified left image, refined to subpixel,
// matched along its rectified row in the right image, triangulated into the robot frame with a covariance.
// 1. start: the strongest Shi–Tomasi response (minimum eigenvalue of the Sobel structure tensor averaged
//    over a (2 response_radius + 1)² block) within the search radius of the click;
// 2. refinement: Förstner's gradient-orthogonality estimate as cv::cornerSubPix iterates it —
//    x = (Σ w g gᵀ)⁻¹ Σ w g gᵀ p over a (2 window_radius + 1)² bilinear patch around the current estimate,
//    w = exp(-(dx² + dy²) / window_radius²) outside a zero zone at the centre, gradients by Scharr's
//    operator (or central differences: then exactly cv::cornerSubPix) — until the step is below
//    epsilon_px; its covariance N⁻¹ (Σ w² r² g gᵀ) N⁻¹ (sandwich over the residuals r = gᵀ(x - p));
// 2b. edge lines (refinement kEdgeLines, from Förstner's estimate): the edges leaving the corner are the
//    steps of the mean intensity on circles of radius 4-7 px around it; along each, one subpixel edge point
//    per pixel column (per row for a steep edge) from the pixels themselves — the polarity-signed
//    central-difference maximum, Gaussian peak interpolation — tracked from clear of the corner's blurred
//    tip (and of any edge within 90 degrees) out to edge_length_px or where the edge ends;
//    a line by a Tukey-robust fit weighted by the gradient², its covariance from the residuals (fewer
//    effective points when they correlate along the edge) plus a sampling-phase term (edge_phase_sigma_px,
//    kept by an edge near an axis or a diagonal); the corner is the weighted least-squares intersection of
//    the lines, each by its offset variance where they meet, its covariance (Σ m mᵀ / σ²)⁻¹. Förstner's
//    point estimate is poorly conditioned along the bisector of an obtuse corner and pulled into the blurred
//    tip of an acute one; the lines use the whole edges. Where no two straight edges at least
//    min_edge_angle_deg apart are found, Förstner's estimate stays;
// 3. matching: in rectified images the epipolar line is the row: a (2 patch_radius + 1)² patch at the left
//    corner, normalized cross-correlation over the disparity range (d = x_left - x_right), parabola peak;
//    the right corner refined from there as in 2 (and 2b when the left corner has edge lines; when either
//    image has none, both corners are Förstner's); refused unless the rows of the corners refined apart
//    agree (|dy|), their disparity agrees with the correlation peak and the right patch correlates back to
//    the same disparity in the left image (left–right check); an edge-line pair is then solved with both
//    images' lines at once and the rows tied (row_sigma_px), the row-consistent pair: the row error of a
//    near-horizontal edge, shared, then moves both corners alike along their other edges (which run alike
//    in both images) instead of apart;
// 4. triangulation X = robot_from_rect * Q * [x y d 1]ᵀ (as algo/triangulate.h), its covariance J Σ Jᵀ by the
//    Jacobian of the Q mapping.
// Units px (origin at the centre of the top-left pixel), DN, mm. Configure() allocates every buffer; the
// calls allocate nothing.
#pragma once

#include <Eigen/Core>
#include <array>
#include <memory>
#include <span>

#include "algo/core/image.h"
#include "algo/core/status.h"

namespace seamhead {

struct CornerConfig {
  int response_radius = 2;     // Shi–Tomasi block (2r+1)², [1, 5]
  int max_search_radius = 32;  // largest search radius a click may ask for, px, [0, 100]
  double min_eigenvalue = 3;   // weakest-direction mean squared gradient, (DN/px)²: below, no corner
  int window_radius = 5;       // refinement window (2r+1)² (cv::cornerSubPix winSize), [2, 15]
  // Pixels with |dx| <= r and |dy| <= r of the estimate left out (cv::cornerSubPix zeroZone; -1: none),
  // [-1, window_radius - 2]: the blurred tip of a corner pulls the estimate inward.
  int zero_zone = 1;
  // Gradients of the refinement window: kScharr (isotropic: the edges' directions come out right at any
  // angle) or kCentral (central differences, as cv::cornerSubPix: oblique edges' directions are off by a
  // few degrees, which moves the estimate by a tenth of a pixel on blurred corners).
  enum class Gradient { kScharr, kCentral };
  Gradient gradient = Gradient::kScharr;
  int max_iterations = 40;
  double epsilon_px = 0.001;   // stop when the step is shorter
  double min_sigma_px = 0.03;  // floor of a corner's 1-sigma per axis (the residual model is optimistic)
  // Matching.
  int patch_radius = 7;                 // NCC patch (2r+1)², [2, 20]
  double min_ncc = 0.8;                 // correlation of the best disparity
  double min_ncc_margin = 0.02;         // the best peak above any other peak (> 2 px away) by this much
  double max_row_diff_px = 1.0;         // |y_right - y_left| of the corners refined apart
  double max_peak_diff_px = 2.0;        // |(x_left - x_right) - NCC peak disparity|
  double max_lr_diff_px = 2.0;          // left–right check: back-matched disparity vs the corners'
  double max_sigma_disparity_px = 0.6;  // a weaker-defined pair (obtuse, low-contrast corners) is refused
  // Refinement of RefineCorner, MatchAlongEpipolar and ProposeCorners (RefineAt is Förstner's alone).
  enum class Refinement { kForstner, kEdgeLines };
  Refinement refinement = Refinement::kEdgeLines;
  // Edge points out to this distance from the corner (or where the edge ends), px, [8, 96]: the longer, the
  // better an edge's sampling phases average out and a thin wedge at the corner (a shadow) stops mattering.
  int edge_length_px = 60;
  double min_edge_contrast_dn = 10;  // step across an edge on the circles around the corner
  double min_edge_angle_deg = 12;    // lines closer in direction than this define no point, (0, 90)
  double max_edge_shift_px = 2.5;    // the lines' intersection at most this far from Förstner's estimate
  // 1-sigma of an edge point's sampling-phase error, px (a point-sampling sensor, as the simulated head's:
  // 1/√12): averages out over the phases an oblique edge crosses the columns at, not along an edge near an
  // axis or a diagonal, [0, 1].
  double edge_phase_sigma_px = 0.3;
  // 1-sigma of the rectified rows' disagreement at a true pair (the rectification's accuracy), px, (0, 10]:
  // ties the rows of an edge-line pair, solved with both images' lines at once.
  double row_sigma_px = 0.1;
  // Automatic mode.
  int nms_radius = 12;          // proposed corners at least this far apart, px
  double quality_level = 0.05;  // proposals respond at least this fraction of the image's strongest
  int max_candidates = 4096;    // response maxima kept for the proposal, strongest first
  int max_attempts = 200;       // candidates refined and matched per ProposeCorners call at most
};

Status ValidateCornerConfig(const CornerConfig& config);

constexpr int kMaxCornerEdges = 4;  // edge lines per corner (a junction of up to four edges)

// One edge line of a corner (refinement kEdgeLines), about the lines' intersection in its own image.
struct CornerEdge {
  Eigen::Vector2d point_px = Eigen::Vector2d::Zero();    // the line's point nearest the intersection
  Eigen::Vector2d direction = Eigen::Vector2d::UnitX();  // unit, from the corner along the edge
  double sigma_px = 0;     // 1-sigma of the line's offset there (with the sampling-phase term)
  double contrast_dn = 0;  // intensity step across the edge toward increasing atan2(dy, dx), DN
  double residual_px = 0;  // the intersection's signed distance from this line
  int points = 0;          // edge points the robust fit kept
};

struct Corner {
  enum class Method { kForstner, kEdgeLines };
  Eigen::Vector2d position_px = Eigen::Vector2d::Zero();
  Eigen::Matrix2d covariance_px2 = Eigen::Matrix2d::Zero();  // of position_px (with the floor)
  double min_eigenvalue =
      0;                // refinement window's weighted mean gradient² in its weakest direction, (DN/px)²
  double response = 0;  // Shi–Tomasi response at the start pixel, (DN/px)²
  Eigen::Vector2i start_px = Eigen::Vector2i::Zero();
  int iterations = 0;
  bool converged = false;  // the last step was shorter than epsilon_px (else max_iterations ran out)
  Method method = Method::kForstner;  // which gave position_px and covariance_px2
  // Förstner's estimate (step 2) and its covariance (with the floor); position_px when kForstner.
  Eigen::Vector2d forstner_px = Eigen::Vector2d::Zero();
  Eigen::Matrix2d forstner_covariance_px2 = Eigen::Matrix2d::Zero();
  int num_edges = 0;  // edge lines intersected (kEdgeLines), in edges[0, num_edges)
  std::array<CornerEdge, kMaxCornerEdges> edges{};
  double sigma_px() const;  // 1-sigma along the worst axis
};

struct StereoCorner {
  Corner left, right;  // both by one method; kEdgeLines: positions and covariances of the row-consistent pair
  double disparity_px = 0;        // left.x - right.x
  double sigma_disparity_px = 0;  // from both corners' covariances (kEdgeLines: with their correlation)
  Eigen::Vector2d rect_px = Eigen::Vector2d::Zero();  // (x_left, mean of the two rows): triangulated
  // kForstner: the row's includes half the rows' disagreement; kEdgeLines: the rows are tied instead.
  Eigen::Vector2d sigma_xy_px = Eigen::Vector2d::Zero();
  double row_diff_px = 0;       // right.y - left.y of the corners refined apart
  double ncc = 0;               // correlation at the peak
  double ncc_second = -1;       // best other peak (> 2 px away), -1: none
  double ncc_disparity_px = 0;  // the correlation peak (parabola)
  double lr_disparity_px = 0;   // the right patch's best disparity back in the left image
};

struct MeasuredPoint {
  Eigen::Vector3d position_mm = Eigen::Vector3d::Zero();     // robot frame
  Eigen::Matrix3d covariance_mm2 = Eigen::Matrix3d::Zero();  // robot frame
  Eigen::Vector3d rect_mm = Eigen::Vector3d::Zero();         // rectified left camera frame
  double sigma_mm = 0;  // 1-sigma radius: sqrt(trace(covariance)), the RMS 3-D error expected
};

struct MeasuredCorner {
  StereoCorner stereo;
  MeasuredPoint point;
};

struct Distance3D {
  double distance_mm = 0;
  double sigma_mm = 0;  // along the line joining the points, both covariances
};

struct Plane3D {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // unit, (p2 - p1) x (p3 - p1)
  double offset_mm = 0;                               // normal . x = offset for points x on the plane
  double sigma_offset_mm = 0;                         // of the plane at the points' centroid along the normal
};

class CornerMeasurer {
 public:
  // Images of width x height (left and right rectified alike). Allocates.
  Status Configure(int width, int height, const CornerConfig& config);

  // The subpixel corner nearest in response to `click` (px) within search_radius px of it (<=
  // max_search_radius). kOutOfRange: click outside the image or too near its border for the window;
  // kNotFound: no response of min_eigenvalue there, or the refinement leaves the window. Refined by
  // config().refinement (kEdgeLines: Förstner's estimate where no two straight edges are found).
  Result<Corner> RefineCorner(Gray8 image, const Eigen::Vector2d& click, int search_radius);
  // Förstner's refinement (step 2) from `start` without the response search, e.g. at a predicted position.
  Result<Corner> RefineAt(Gray8 image, const Eigen::Vector2d& start) const;
  // Edge-line refinement (step 2b) from the Förstner estimate of a corner (its forstner_px, e.g. from
  // RefineAt): the corner with method kEdgeLines, the lines' intersection and its covariance. kNotFound when
  // fewer than two straight edges at least min_edge_angle_deg apart are found or their intersection lies
  // more than max_edge_shift_px away; kOutOfRange when the circles around it leave the image.
  Result<Corner> RefineByEdges(Gray8 image, const Corner& forstner) const;

  // The right partner of a left corner on the same rectified row, disparity in [min_d, max_d] px, refined
  // by the left corner's method (a kEdgeLines left corner falls back to its Förstner estimate when the
  // right one has no edge lines). kNotFound with the reason (no correlation, ambiguous, no corner, rows or
  // disparities disagree, the disparity's 1-sigma above max_sigma_disparity_px).
  Result<StereoCorner> MatchAlongEpipolar(Gray8 left, Gray8 right, const Corner& left_corner, double min_d,
                                          double max_d);

  // (x, y, d) px with 1-sigma sigma_d, sigma_xy (px) -> robot frame, mm. kOutOfRange when the point
  // lies at infinity or behind the camera (w <= 0); kInvalidArgument for non-finite input.
  static Result<MeasuredPoint> Triangulate(const Eigen::Matrix4d& Q, const Eigen::Matrix4d& robot_from_rect,
                                           double x, double y, double d, double sigma_d,
                                           const Eigen::Vector2d& sigma_xy);
  // RefineCorner + MatchAlongEpipolar + Triangulate.
  Result<MeasuredCorner> Measure(Gray8 left, Gray8 right, const Eigen::Vector2d& click, int search_radius,
                                 double min_d, double max_d, const Eigen::Matrix4d& Q,
                                 const Eigen::Matrix4d& robot_from_rect);

  static Distance3D Distance(const MeasuredPoint& a, const MeasuredPoint& b);
  // kInvalidArgument when the three points are (nearly) collinear.
  static Result<Plane3D> PlaneFrom3(const MeasuredPoint& p1, const MeasuredPoint& p2,
                                    const MeasuredPoint& p3);

  // Automatic mode: the strongest well-separated corners (response maxima, strongest first, at least
  // nms_radius apart) of the left image that refine and match, into `out` (at most out.size()).
  // Returns how many were written.
  Result<int> ProposeCorners(Gray8 left, Gray8 right, double min_d, double max_d,
                             std::span<StereoCorner> out);

  const CornerConfig& config() const { return config_; }

 private:
  struct Candidate {
    float response;
    int x, y;
  };
  Status CheckImage(Gray8 image, const char* what) const;
  Result<Corner> Refine(Gray8 image, const Eigen::Vector2d& start) const;  // as config_.refinement says
  // Shi–Tomasi response of every pixel of [x0, x1] x [y0, y1] (inclusive; inside the response margin)
  // into out (row stride `stride`).
  void MinEigen(Gray8 image, int x0, int y0, int x1, int y1, float* out, int stride);
  // NCC of the patch `ref` (sampled at (x, y) in `from`) along the row of `to` at x - d, d in [min_d, max_d]
  // (reverse: x + d). Best disparity (parabola), its NCC and the best other peak's.
  bool SearchRow(Gray8 to, const float* ref, double x, double y, double min_d, double max_d, bool reverse,
                 double* best_d, double* best_ncc, double* second_ncc);
  bool SamplePatch(Gray8 image, double x, double y, float* out) const;  // normalized: zero mean, unit norm

  CornerConfig config_;
  int width_ = 0, height_ = 0;
  bool configured_ = false;
  // Response work: ring of (2 response_radius + 1) product rows (gxx, gxy, gyy) and column sums.
  std::unique_ptr<float[]> ring_;
  std::unique_ptr<double[]> colsum_;
  std::unique_ptr<float[]> search_;    // the search square's responses
  std::unique_ptr<float[]> response_;  // whole-image responses (ProposeCorners)
  std::unique_ptr<Candidate[]> candidates_;
  std::unique_ptr<float[]> patch_[2];  // normalized NCC patches
  std::unique_ptr<float[]> ncc_;       // NCC per integer disparity
};

}  // namespace seamhead
