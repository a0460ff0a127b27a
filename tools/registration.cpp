#include "tools/registration.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "algo/rigid_fit.h"
#include "tools/cv_image.h"

namespace seamhead::tools {

Result<std::vector<PointPair>> ReadPointPairs(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Status::Error(Code::kNotFound, "%s: cannot open", path.c_str());
  std::vector<PointPair> out;
  std::string line;
  int lineno = 0;
  bool header_seen = false;
  while (std::getline(in, line)) {
    ++lineno;
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    std::replace(line.begin(), line.end(), ',', ' ');
    std::istringstream ls(line);
    double v[6];
    int n = 0;
    while (n < 6 && ls >> v[n]) ++n;
    std::string rest;
    const bool extra = static_cast<bool>(ls >> rest);
    if (n == 0 && !header_seen && out.empty()) {
      header_seen = true;  // a header line
      continue;
    }
    if (n != 6 || extra)
      return Status::Error(Code::kInvalidArgument,
                           "%s:%d: expected 6 numbers x_cam,y_cam,z_cam,x_robot,y_robot,z_robot (mm)",
                           path.c_str(), lineno);
    out.push_back({{v[0], v[1], v[2]}, {v[3], v[4], v[5]}, lineno});
  }
  if (out.size() < 4)
    return Status::Error(Code::kInvalidArgument, "%s: %zu point pairs, registration needs at least 4",
                         path.c_str(), out.size());
  return out;
}

AxisErrors Errors(const std::vector<Eigen::Vector3d>& m, const std::vector<Eigen::Vector3d>& t) {
  AxisErrors e;
  for (std::size_t i = 0; i < m.size() && i < t.size(); ++i) {
    const Eigen::Vector3d d = (m[i] - t[i]).cwiseAbs();
    e.mean_abs += d;
    e.max_abs = e.max_abs.cwiseMax(d);
    ++e.count;
  }
  if (e.count) e.mean_abs /= e.count;
  return e;
}

void MatchNearest(const std::vector<Eigen::Vector3d>& measured, std::vector<Eigen::Vector3d>* truth) {
  std::vector<Eigen::Vector3d> out;
  for (const Eigen::Vector3d& m : measured) {
    std::size_t best = 0;
    for (std::size_t k = 1; k < truth->size(); ++k)
      if (((*truth)[k] - m).squaredNorm() < ((*truth)[best] - m).squaredNorm()) best = k;
    out.push_back((*truth)[best]);
  }
  *truth = out;
}

Result<Registration> RegisterPoints(const std::vector<PointPair>& all, double reject_mm) {
  if (all.size() < 4)
    return Status::Error(Code::kInvalidArgument, "registration: %zu pairs, need at least 4", all.size());
  for (std::size_t i = 0; i < all.size(); ++i)
    for (std::size_t j = i + 1; j < all.size(); ++j)
      if ((all[i].cam - all[j].cam).norm() < 0.5 || (all[i].robot - all[j].robot).norm() < 0.5)
        return Status::Error(Code::kInvalidArgument,
                             "lines %d and %d are the same point (closer than 0.5 mm)", all[i].line,
                             all[j].line);
  std::vector<PointPair> kept = all;
  Registration reg;
  auto fit = [](const std::vector<PointPair>& p, std::size_t skip) -> Result<RigidFit> {
    std::vector<Eigen::Vector3d> a, b;
    for (std::size_t i = 0; i < p.size(); ++i)
      if (i != skip) {
        a.push_back(p[i].cam);
        b.push_back(p[i].robot);
      }
    return FitRigid(a, b);
  };
  for (;;) {
    Result<RigidFit> f = fit(kept, kept.size());
    if (!f.ok()) {
      // Name the file lines rather than the indices of the kept set.
      return Status::Error(f.status().code(), "registration: %s (lines %d..%d)", f.status().message(),
                           kept.front().line, kept.back().line);
    }
    // Leave-one-out residuals: an outlier pulls a fit that includes it
    // towards itself, but a fit without it predicts it badly.
    std::vector<double> res(kept.size());
    std::size_t worst = 0;
    for (std::size_t i = 0; i < kept.size(); ++i) {
      Result<RigidFit> without = fit(kept, i);
      const Eigen::Isometry3d& T = without.ok() ? without->transform : f->transform;
      res[i] = (kept[i].robot - T * kept[i].cam).norm();
      if (res[i] > res[worst]) worst = i;
    }
    // Judge the worst pair against the spread of the others under a fit
    // without it (an outlier inflates any spread it is part of).
    if (kept.size() > 4) {
      Result<RigidFit> without = fit(kept, worst);
      if (without.ok()) {
        double s2 = 0;
        for (std::size_t i = 0; i < kept.size(); ++i)
          if (i != worst) s2 += (kept[i].robot - without->transform * kept[i].cam).squaredNorm();
        const double sigma = std::sqrt(s2 / (kept.size() - 1));
        if (res[worst] > std::max(reject_mm, 4 * sigma)) {
          reg.rejected_lines.push_back(kept[worst].line);
          kept.erase(kept.begin() + static_cast<std::ptrdiff_t>(worst));
          continue;
        }
      }
    }
    reg.robot_from_cam = f->transform;
    reg.rms_mm = f->rms_mm;
    break;
  }
  // Held-out errors: each kept pair predicted by a fit without it.
  std::vector<Eigen::Vector3d> pred, truth;
  for (std::size_t i = 0; i < kept.size(); ++i) {
    Result<RigidFit> f = fit(kept, i);
    if (!f.ok()) continue;
    pred.push_back(f->transform * kept[i].cam);
    truth.push_back(kept[i].robot);
  }
  reg.held_out = Errors(pred, truth);
  return reg;
}

Result<std::vector<Eigen::Vector3d>> MeasureBoardCorners(const StereoCalibration& calib,
                                                         const Rectification& rect, Gray8 left, Gray8 right,
                                                         const BoardSpec& board) {
  std::vector<cv::Point2f> c[2];
  const Gray8 img[2] = {left, right};
  for (int k = 0; k < 2; ++k) {
    const cv::Mat m = AsMat(img[k]);
    if (!FindBoardCorners(m, board, &c[k]))
      return Status::Error(Code::kNotFound, "board %dx%d not found in the %s image", board.cols, board.rows,
                           k == 0 ? "left" : "right");
  }
  // One board frame for every view, whatever order the detector chose:
  // right-handed with z toward the camera (in the image, x along a row and y
  // along a column turn counter-clockwise), and the square diagonally outside
  // corner 0 dark.
  const int cols = board.cols, rows = board.rows;
  for (int k = 0; k < 2; ++k) {
    std::vector<cv::Point2f>& p = c[k];
    const cv::Point2f ex = p[1] - p[0], ey = p[cols] - p[0];
    if (ex.x * ey.y - ex.y * ey.x > 0)
      for (int r = 0; r < rows; ++r) std::reverse(p.begin() + r * cols, p.begin() + (r + 1) * cols);
    const cv::Mat m = AsMat(img[k]);
    auto outside = [&](std::size_t first, std::size_t along_row, std::size_t along_col) {
      const cv::Point2f q = p[first] + 0.5f * ((p[first] - p[along_row]) + (p[first] - p[along_col]));
      const int x = std::clamp(static_cast<int>(q.x), 1, m.cols - 2),
                y = std::clamp(static_cast<int>(q.y), 1, m.rows - 2);
      return cv::mean(m(cv::Rect(x - 1, y - 1, 3, 3)))[0];
    };
    const std::size_t n = p.size();
    if (outside(0, 1, cols) > outside(n - 1, n - 2, n - 1 - cols)) std::reverse(p.begin(), p.end());
  }
  std::vector<cv::Point2f> u[2];
  const CameraModel* cams[2] = {&calib.left, &calib.right};
  for (int k = 0; k < 2; ++k) {
    cv::Mat K, R, P;
    cv::eigen2cv(cams[k]->K(), K);
    cv::eigen2cv(Eigen::Matrix3d(k == 0 ? rect.R1 : rect.R2), R);
    cv::eigen2cv(Eigen::Matrix<double, 3, 4>(k == 0 ? rect.P1 : rect.P2), P);
    const cv::Mat D =
        (cv::Mat_<double>(1, 5) << cams[k]->k1, cams[k]->k2, cams[k]->p1, cams[k]->p2, cams[k]->k3);
    cv::undistortPoints(c[k], u[k], K, D, R, P,
                        cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 50, 1e-9));
  }
  std::vector<Eigen::Vector3d> out;
  for (std::size_t i = 0; i < u[0].size(); ++i) {
    // Rectified: same row in both images; average the rows.
    const double y = 0.5 * (u[0][i].y + u[1][i].y), d = u[0][i].x - u[1][i].x;
    const Eigen::Vector4d h = rect.Q * Eigen::Vector4d(u[0][i].x, y, d, 1.0);
    out.push_back(rect.R1.transpose() * (h.head<3>() / h.w()));
  }
  return out;
}

}  // namespace seamhead::tools
