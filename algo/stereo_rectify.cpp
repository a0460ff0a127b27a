#include "algo/stereo_rectify.h"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <cfloat>
#include <cmath>

namespace seamhead {
namespace {

using Matrix34 = Eigen::Matrix<double, 3, 4>;

// OpenCV's stereoRectify undistorts with cv::undistortPoints' fixed 5 iterations, and its intermediate
// points are float; both are kept here so that the principal points and the alpha scale agree with it.
constexpr int kUndistortSteps = 5;
constexpr int kGrid = 9;  // the inner/outer rectangles come from a 9x9 grid over the image

// Rounds to float as OpenCV's float intermediates do. Through a volatile: GCC 12's SLP vectorizer drops a
// double -> float -> double round trip of vectorized pairs at -O2 (wrong code), a plain cast is not enough.
float ToFloat(double v) {
  const volatile float f = static_cast<float>(v);
  return f;
}

// Rotation matrix -> rotation vector (Rodrigues) after projection onto SO(3) (R = U Vᵀ of its SVD), as
// cv::Rodrigues; like it, takes a rotation with sin(angle) < 1e-5 for none.
Eigen::Vector3d RotationVector(const Eigen::Matrix3d& m) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d R = svd.matrixU() * svd.matrixV().transpose();
  const Eigen::Vector3d skew(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));  // 2 sin θ · axis
  const double s = std::sqrt(skew.squaredNorm() * 0.25);
  const double c = std::clamp((R(0, 0) + R(1, 1) + R(2, 2) - 1) * 0.5, -1.0, 1.0);
  if (s < 1e-5) {
    if (c > 0) return Eigen::Vector3d::Zero();
    const Eigen::AngleAxisd half_turn(R);  // θ ≈ π: the axis is not in the skew part
    return half_turn.angle() * half_turn.axis();
  }
  return skew * (std::acos(c) / (2 * s));
}

// Rotation vector -> matrix, Rodrigues' formula R = cos θ I + (1 - cos θ) r rᵀ + sin θ [r]×.
Eigen::Matrix3d RotationMatrix(const Eigen::Vector3d& v) {
  const double theta = v.norm();
  if (theta < DBL_EPSILON) return Eigen::Matrix3d::Identity();
  const Eigen::Vector3d r = v * (1 / theta);
  Eigen::Matrix3d cross;
  cross << 0, -r.z(), r.y(), r.z(), 0, -r.x(), -r.y(), r.x(), 0;
  const double c = std::cos(theta);
  return c * Eigen::Matrix3d::Identity() + (1 - c) * (r * r.transpose()) + std::sin(theta) * cross;
}

// Distorted pixel -> ideal normalized coordinates, as cv::undistortPoints without R and P.
Eigen::Vector2d UndistortPixel(const CameraModel& cam, double u, double v) {
  const Eigen::Vector2d xd((u - cam.cx) * (1 / cam.fx), (v - cam.cy) * (1 / cam.fy));
  return cam.UndistortFixedPoint(xd, kUndistortSteps);
}

// Principal point that puts the mean of the four image corners, undistorted, rotated by R and projected
// with focal length f, at the image centre ((w-1)/2, (h-1)/2). Float intermediates as OpenCV's.
Eigen::Vector2d CornerCentredPrincipalPoint(const CameraModel& cam, const Eigen::Matrix3d& R, double f, int w,
                                            int h) {
  double sum_x = 0, sum_y = 0;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector2d n = UndistortPixel(cam, (i % 2) * (w - 1.0), (i / 2) * (h - 1.0));
    const double X = ToFloat(n.x()), Y = ToFloat(n.y());
    const double x = R(0, 0) * X + R(0, 1) * Y + R(0, 2);
    const double y = R(1, 0) * X + R(1, 1) * Y + R(1, 2);
    const double z = R(2, 0) * X + R(2, 1) * Y + R(2, 2);
    const double iz = z != 0 ? 1 / z : 1;
    sum_x += ToFloat(x * iz * f);
    sum_y += ToFloat(y * iz * f);
  }
  return {(w - 1.0) / 2 - sum_x * 0.25, (h - 1.0) / 2 - sum_y * 0.25};
}

// cv::Rect_<float>: the far edges are x + width, y + height evaluated in float.
struct FloatRect {
  float x, y, width, height;
};

// Rectangles of the image's 9x9 grid points undistorted, rotated by R and projected by P (px): the
// largest one inside the grid's border (inner) and the bounding one (outer), float as OpenCV's.
void GridRectangles(const CameraModel& cam, const Eigen::Matrix3d& R, const Matrix34& P, int w, int h,
                    FloatRect* inner, FloatRect* outer) {
  const Eigen::Matrix3d H = P.leftCols<3>() * R;
  float ix0 = -FLT_MAX, ix1 = FLT_MAX, iy0 = -FLT_MAX, iy1 = FLT_MAX;
  float ox0 = FLT_MAX, ox1 = -FLT_MAX, oy0 = FLT_MAX, oy1 = -FLT_MAX;
  for (int gy = 0; gy < kGrid; ++gy) {
    for (int gx = 0; gx < kGrid; ++gx) {
      const float u = static_cast<float>(gx) * w / (kGrid - 1), v = static_cast<float>(gy) * h / (kGrid - 1);
      const Eigen::Vector2d n = UndistortPixel(cam, u, v);
      const double hx = H(0, 0) * n.x() + H(0, 1) * n.y() + H(0, 2);
      const double hy = H(1, 0) * n.x() + H(1, 1) * n.y() + H(1, 2);
      const double iw = 1 / (H(2, 0) * n.x() + H(2, 1) * n.y() + H(2, 2));
      const float px = ToFloat(hx * iw), py = ToFloat(hy * iw);
      ox0 = std::min(ox0, px);
      ox1 = std::max(ox1, px);
      oy0 = std::min(oy0, py);
      oy1 = std::max(oy1, py);
      if (gx == 0) ix0 = std::max(ix0, px);
      if (gx == kGrid - 1) ix1 = std::min(ix1, px);
      if (gy == 0) iy0 = std::max(iy0, py);
      if (gy == kGrid - 1) iy1 = std::min(iy1, py);
    }
  }
  *inner = {ix0, iy0, ix1 - ix0, iy1 - iy0};
  *outer = {ox0, oy0, ox1 - ox0, oy1 - oy0};
}

// Scale about the principal point (cx, cy) that makes rectangle r just fill (fill = true: the smallest
// scale for which r covers the w x h image) or just fit inside the image (fill = false: the largest).
double RectangleScale(const FloatRect& r, double cx, double cy, int w, int h, bool fill) {
  const double right = ToFloat(r.x + r.width), bottom = ToFloat(r.y + r.height);
  const double s[4] = {cx / (cx - r.x), cy / (cy - r.y), (w - cx) / (right - cx), (h - cy) / (bottom - cy)};
  return fill ? *std::max_element(s, s + 4) : *std::min_element(s, s + 4);
}

}  // namespace

Result<Rectification> ComputeRectification(const StereoCalibration& calib, double alpha) {
  const int w = calib.width, h = calib.height;
  if (w < 2 || h < 2) return Status::Error(Code::kInvalidArgument, "rectification: image size %dx%d", w, h);

  // Bouguet: each camera turns by half the relative rotation (so both look the same way), then both turn
  // about the axis t × e (e = ±x) by the angle between t and e so that the baseline becomes horizontal.
  const Eigen::Matrix3d half = RotationMatrix(-0.5 * RotationVector(calib.R));
  Eigen::Vector3d t = half * calib.T;
  const double nt = t.norm();
  if (!(nt > 0))
    return Status::Error(Code::kInvalidArgument, "rectification: baseline %.3f mm is degenerate", nt);
  if (!(std::abs(t.x()) > std::abs(t.y())))  // OpenCV would rectify to columns: refused, as before
    return Status::Error(Code::kInvalidArgument,
                         "rectification: cameras are stacked vertically; only horizontal rigs are supported");
  const Eigen::Vector3d e(t.x() > 0 ? 1 : -1, 0, 0);
  Eigen::Vector3d turn = t.cross(e);
  const double nw = turn.norm();
  if (nw > 0) turn *= std::acos(std::abs(t.x()) / nt) / nw;
  const Eigen::Matrix3d align = RotationMatrix(turn);
  Rectification r;
  r.R1 = align * half.transpose();
  r.R2 = align * half;
  t = r.R2 * calib.T;  // (±|T|, 0, 0) up to rounding

  // Common focal length: the mean vertical focal length, as OpenCV 4.6 (older versions took the smaller
  // one, shrunk for barrel distortion by 1 + k1 r² at the half diagonal).
  double f = (calib.left.fy + calib.right.fy) * 0.5;
  // Principal points centre each camera's corners; one common row so that epipolar lines are rows.
  Eigen::Vector2d c1 = CornerCentredPrincipalPoint(calib.left, r.R1, f, w, h);
  Eigen::Vector2d c2 = CornerCentredPrincipalPoint(calib.right, r.R2, f, w, h);
  c1.y() = c2.y() = (c1.y() + c2.y()) * 0.5;
  r.P1 << f, 0, c1.x(), 0, 0, f, c1.y(), 0, 0, 0, 1, 0;
  r.P2 << f, 0, c2.x(), t.x() * f, 0, f, c2.y(), 0, 0, 0, 1, 0;

  // alpha scales the focal length between s0 (inner rectangles fill the images) and s1 (outer fit).
  FloatRect inner1, outer1, inner2, outer2;
  GridRectangles(calib.left, r.R1, r.P1, w, h, &inner1, &outer1);
  GridRectangles(calib.right, r.R2, r.P2, w, h, &inner2, &outer2);
  alpha = std::min(alpha, 1.0);
  double s = 1;
  if (alpha >= 0) {
    const double s0 = std::max(RectangleScale(inner1, c1.x(), c1.y(), w, h, true),
                               RectangleScale(inner2, c2.x(), c2.y(), w, h, true));
    const double s1 = std::min(RectangleScale(outer1, c1.x(), c1.y(), w, h, false),
                               RectangleScale(outer2, c2.x(), c2.y(), w, h, false));
    s = s0 * (1 - alpha) + s1 * alpha;
  }
  f *= s;
  r.P1(0, 0) = r.P1(1, 1) = r.P2(0, 0) = r.P2(1, 1) = f;
  r.P2(0, 3) *= s;
  // Q maps (x, y, disparity, 1) to homogeneous left-rectified camera coordinates.
  r.Q << 1, 0, 0, -c1.x(), 0, 1, 0, -c1.y(), 0, 0, 0, f, 0, 0, -1 / t.x(), (c1.x() - c2.x()) / t.x();

  if (!(std::abs(r.baseline()) > 1.0))
    return Status::Error(Code::kInvalidArgument, "rectification: baseline %.3f mm is degenerate",
                         r.baseline());
  return r;
}

}  // namespace seamhead
