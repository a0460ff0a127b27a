#include "firmware/rectification.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

namespace seamhead::fw {

Result<Rectification> ComputeRectification(const StereoCalibration& c, double alpha) {
  cv::Mat M1, M2, R, T;
  cv::eigen2cv(c.left.K(), M1);
  cv::eigen2cv(c.right.K(), M2);
  cv::eigen2cv(c.R, R);
  Eigen::Vector3d t = c.T;
  cv::eigen2cv(t, T);
  const cv::Mat D1 = (cv::Mat_<double>(1, 5) << c.left.k1, c.left.k2, c.left.p1, c.left.p2, c.left.k3);
  const cv::Mat D2 = (cv::Mat_<double>(1, 5) << c.right.k1, c.right.k2, c.right.p1, c.right.p2, c.right.k3);
  cv::Mat R1, R2, P1, P2, Q;
  try {
    cv::stereoRectify(M1, D1, M2, D2, cv::Size(c.width, c.height), R, T, R1, R2, P1, P2, Q, 0, alpha,
                      cv::Size(c.width, c.height));
  } catch (const cv::Exception& e) {
    return Status::Error(Code::kInvalidArgument, "rectification failed: %s", e.what());
  }
  Rectification r;
  cv::cv2eigen(R1, r.R1);
  cv::cv2eigen(R2, r.R2);
  cv::cv2eigen(P1, r.P1);
  cv::cv2eigen(P2, r.P2);
  cv::cv2eigen(Q, r.Q);
  if (!(std::abs(r.baseline()) > 1.0))
    return Status::Error(Code::kInvalidArgument, "rectification: baseline %.3f mm is degenerate",
                         r.baseline());
  if (std::abs(r.P2(1, 3)) > 1e-6 * std::abs(r.P2(0, 3)))
    return Status::Error(Code::kInvalidArgument,
                         "rectification: cameras are stacked vertically; only horizontal rigs are supported");
  return r;
}

}  // namespace seamhead::fw
