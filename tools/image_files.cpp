#include "tools/image_files.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "algo/sssd.h"
#include "tools/cv_image.h"

namespace seamhead::tools {

namespace {
Status Write(const std::string& path, const cv::Mat& img) {
  try {
    if (cv::imwrite(path, img)) return Status::Ok();
  } catch (const cv::Exception& e) {
    return Status::Error(Code::kUnavailable, "%s: cannot write PNG: %s", path.c_str(), e.what());
  }
  return Status::Error(Code::kUnavailable, "%s: cannot write PNG", path.c_str());
}
}  // namespace

int DisparityPngOffset(const SssdConfig& m) {
  return m.min_disparity >= 1 ? 0 : m.min_disparity - 1;
}

Status WriteDisparityPng(const std::string& path, ImageView<const float> d, int offset) {
  cv::Mat img(d.height, d.width, CV_16UC1, cv::Scalar(0));
  for (int y = 0; y < d.height; ++y)
    for (int x = 0; x < d.width; ++x) {
      const float v = d.row(y)[x];
      if (!IsValidDisparity(v)) continue;
      const long q = std::lround(16.0 * (v - offset));
      img.at<std::uint16_t>(y, x) = static_cast<std::uint16_t>(std::clamp(q, 1L, 65535L));
    }
  return Write(path, img);
}

Status WriteErrorMap(const std::string& path, ImageView<const float> e, double full_scale) {
  cv::Mat img(e.height, e.width, CV_8UC3, cv::Scalar(0, 0, 0));
  for (int y = 0; y < e.height; ++y)
    for (int x = 0; x < e.width; ++x) {
      const float v = e.row(y)[x];
      if (!std::isfinite(v)) continue;
      const double a = std::clamp(v / full_scale, -1.0, 1.0);
      const int hi = 255, lo = static_cast<int>(255 * (1 - std::abs(a)));
      img.at<cv::Vec3b>(y, x) = a >= 0 ? cv::Vec3b(lo, lo, hi) : cv::Vec3b(hi, lo, lo);
    }
  return Write(path, img);
}

Status WriteFloatImage(const std::string& path, ImageView<const float> img) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) return Status::Error(Code::kUnavailable, "%s: cannot write", path.c_str());
  const std::int32_t hdr[2] = {img.width, img.height};
  bool ok = std::fwrite(hdr, sizeof hdr, 1, f) == 1;
  for (int y = 0; y < img.height; ++y)
    ok &= std::fwrite(img.row(y), sizeof(float), img.width, f) == static_cast<std::size_t>(img.width);
  return std::fclose(f) == 0 && ok ? Status::Ok()
                                   : Status::Error(Code::kDataLoss, "%s: write failed", path.c_str());
}

Status WriteLabelImage(const std::string& path, ImageView<const std::int32_t> labels) {
  cv::Mat img(labels.height, labels.width, CV_8UC3, cv::Scalar(0, 0, 0));
  for (int y = 0; y < labels.height; ++y)
    for (int x = 0; x < labels.width; ++x) {
      const std::uint32_t l = static_cast<std::uint32_t>(labels.row(y)[x]);
      if (l == 0) continue;
      const std::uint32_t hsh = l * 2654435761u;  // well-spread colours, stable per label
      img.at<cv::Vec3b>(y, x) = cv::Vec3b(64 + (hsh >> 8) % 192, 64 + (hsh >> 16) % 192, 64 + (hsh >> 24) % 192);
    }
  return Write(path, img);
}

Status WriteRejectionImage(const std::string& path, ImageView<const std::uint8_t> reasons,
                           ImageView<const float> disparity) {
  if (reasons.width != disparity.width || reasons.height != disparity.height)
    return Status::Error(Code::kInvalidArgument, "%s: %dx%d reasons for a %dx%d disparity image", path.c_str(),
                         reasons.width, reasons.height, disparity.width, disparity.height);
  // BGR per Rejection value, the legend of docs/result.md.
  static const cv::Vec3b kColour[kRejectionCount] = {
      {96, 96, 96},    // measured
      {0, 0, 0},       // unlit: black
      {255, 255, 255}, // saturated: white
      {80, 40, 40},    // no window (image border): dark blue
      {0, 128, 255},   // range edge: orange
      {0, 200, 200},   // weak: olive
      {255, 0, 0},     // left-right: blue
      {200, 200, 0},   // flagged near: cyan
      {0, 220, 0},     // centre: green
      {0, 0, 255},     // depth step: red
      {0, 255, 255},   // noisy: yellow
  };
  cv::Mat img(reasons.height, reasons.width, CV_8UC3);
  for (int y = 0; y < reasons.height; ++y)
    for (int x = 0; x < reasons.width; ++x) {
      const int why = reasons.row(y)[x];
      cv::Vec3b c = why < kRejectionCount ? kColour[why] : cv::Vec3b(0, 0, 128);  // unknown code: dark red
      if (why == 0 && !IsValidDisparity(disparity.row(y)[x])) c = cv::Vec3b(255, 0, 255);  // speckle filter
      img.at<cv::Vec3b>(y, x) = c;
    }
  return Write(path, img);
}

Status WriteSeamOverlay(const std::string& path, Gray8 image, const SeamSet& seams,
                        const Eigen::Matrix<double, 3, 4>& P1, const Eigen::Matrix4d& robot_from_rect) {
  cv::Mat img;
  cv::cvtColor(AsMat(image), img, cv::COLOR_GRAY2BGR);
  const Eigen::Matrix4d rect_from_robot = robot_from_rect.inverse();
  // One colour per seam type (BGR): butt red, fillet green, lap cyan, saddle yellow.
  const cv::Scalar colour[4] = {{40, 40, 255}, {40, 220, 40}, {230, 200, 0}, {0, 220, 255}};
  for (std::size_t i = 0; i < seams.seams().size(); ++i) {
    const Seam& s = seams.seams()[i];
    cv::Point prev;
    bool has_prev = false;
    for (const SeamPathPoint& p : seams.points(s)) {
      const Eigen::Vector3d x = P1 * (rect_from_robot * p.position_mm.homogeneous());
      if (!(x.z() > 0)) {
        has_prev = false;
        continue;
      }
      const cv::Point q(static_cast<int>(std::lround(x.x() / x.z())), static_cast<int>(std::lround(x.y() / x.z())));
      if (has_prev) cv::line(img, prev, q, colour[static_cast<int>(s.type)], 2, cv::LINE_AA);
      prev = q;
      has_prev = true;
    }
    if (s.count > 0) {
      const SeamPathPoint& p0 = seams.points(s)[0];
      const Eigen::Vector3d x = P1 * (rect_from_robot * p0.position_mm.homogeneous());
      if (x.z() > 0)
        cv::putText(img, std::to_string(i) + " " + SeamTypeName(s.type),
                    cv::Point(static_cast<int>(x.x() / x.z()) + 8, static_cast<int>(x.y() / x.z()) + 4),
                    cv::FONT_HERSHEY_SIMPLEX, 0.6, colour[static_cast<int>(s.type)], 2, cv::LINE_AA);
    }
  }
  return Write(path, img);
}

Status WriteGrayPng(const std::string& path, Gray8 image) {
  return Write(path, AsMat(image));
}

Status ReadGrayImage(const std::string& file, int width, int height, const char* what, MutableGray8 out) {
  if (!std::filesystem::exists(file)) return Status::Error(Code::kNotFound, "%s: missing (%s)", file.c_str(), what);
  cv::Mat img;
  try {
    img = cv::imread(file, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception&) {
  }
  if (img.empty()) return Status::Error(Code::kDataLoss, "%s: not a readable image (%s)", file.c_str(), what);
  if (img.type() != CV_8UC1)
    return Status::Error(Code::kInvalidArgument, "%s: not an 8-bit gray image (%s, %d channels, depth %d)",
                         file.c_str(), what, img.channels(), img.depth());
  if (img.cols != width || img.rows != height)
    return Status::Error(Code::kInvalidArgument, "%s: image is %dx%d, calibration says %dx%d (%s)", file.c_str(),
                         img.cols, img.rows, width, height, what);
  for (int y = 0; y < height; ++y) std::memcpy(out.row(y), img.ptr<std::uint8_t>(y), width);
  return Status::Ok();
}

}  // namespace seamhead::tools
