#include "firmware/outputs.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <vector>

namespace seamhead::fw {

Status MakeDirectory(const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec)
    return Status::Error(Code::kUnavailable, "%s: cannot create directory: %s", dir.c_str(),
                         ec.message().c_str());
  return Status::Ok();
}

Status WritePly(const std::string& path, const PointBuffer& p) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f)
    return Status::Error(Code::kUnavailable, "%s: cannot write: %s", path.c_str(), std::strerror(errno));
  std::fprintf(f,
               "ply\nformat binary_little_endian 1.0\ncomment seamhead point cloud, robot frame, mm\n"
               "element vertex %d\nproperty float x\nproperty float y\nproperty float z\n"
               "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n",
               p.count);
  std::vector<unsigned char> rec(static_cast<std::size_t>(p.count) * 15);
  for (int i = 0; i < p.count; ++i) {
    unsigned char* r = &rec[static_cast<std::size_t>(i) * 15];
    std::memcpy(r, &p.xyz[3 * i], 12);
    r[12] = r[13] = r[14] = p.gray ? p.gray[i] : 200;
  }
  const bool ok = std::fwrite(rec.data(), 1, rec.size(), f) == rec.size();
  if (std::fclose(f) != 0 || !ok) return Status::Error(Code::kDataLoss, "%s: write failed", path.c_str());
  return Status::Ok();
}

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
  try {
    if (!cv::imwrite(path, img))
      return Status::Error(Code::kUnavailable, "%s: cannot write PNG", path.c_str());
  } catch (const cv::Exception& e) {
    return Status::Error(Code::kUnavailable, "%s: cannot write PNG: %s", path.c_str(), e.what());
  }
  return Status::Ok();
}

Status WriteResultJson(const std::string& path, const ScanReport& r, const ScanEngine& engine,
                       const ResultExtras& extras) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) return Status::Error(Code::kUnavailable, "%s: cannot write", path.c_str());
  const SssdConfig& m = engine.matcher_config();
  std::fprintf(f, "{\n  \"scan_id\": %u,\n  \"source\": \"%s\",\n", r.scan_id, extras.source.c_str());
  std::fprintf(f,
               "  \"timings_ms\": {\"capture\": %.3f, \"rectify\": %.3f, \"match\": %.3f, "
               "\"filter\": %.3f, \"triangulate\": %.3f, \"total\": %.3f},\n",
               r.ms.capture, r.ms.rectify, r.ms.match, r.ms.filter, r.ms.triangulate, r.ms.total);
  std::fprintf(f, "  \"valid_points\": %d,\n  \"frames\": %d,\n  \"pattern_frames\": %d,\n", r.valid_points,
               r.frames, engine.plan().patterns());
  std::fprintf(f, "  \"image_size\": [%d, %d],\n", engine.calibration().width, engine.calibration().height);
  std::fprintf(f, "  \"disparity_range_px\": [%d, %d],\n", m.min_disparity,
               m.min_disparity + m.num_disparities - 1);
  std::fprintf(f, "  \"disparity_png\": {\"scale\": 16, \"offset_px\": %d},\n", DisparityPngOffset(m));
  std::fprintf(f,
               "  \"match\": {\"valid\": %d, \"unlit\": %d, \"saturated\": %d, \"lr_rejected\": %d, "
               "\"edge_rejected\": %d, \"weak_rejected\": %d, \"speckle_removed\": %d},\n",
               r.match.valid, r.match.unlit, r.match.saturated, r.match.lr_rejected, r.match.edge_rejected,
               r.match.weak_rejected, r.speckle_removed);
  if (!extras.report.empty()) std::fprintf(f, "%s,\n", extras.report.c_str());
  std::fprintf(f, "  \"units\": {\"points\": \"mm, robot base frame\", \"timings\": \"ms\"}\n}\n");
  if (std::fclose(f) != 0) return Status::Error(Code::kDataLoss, "%s: write failed", path.c_str());
  return Status::Ok();
}

Status SaveCapture(const std::string& dir, const ScanEngine& engine, double near_mm, double far_mm) {
  SH_TRY(MakeDirectory(dir));
  SH_TRY(SaveCalibration(dir + "/calib.yaml", engine.calibration(), &engine.rectification()));
  CaptureManifest m;
  m.has_working_range = true;
  m.near_mm = near_mm;
  m.far_mm = far_mm;
  const FramePlan& plan = engine.plan();
  for (int i = 0; i < plan.count; ++i) {
    char l[64], r[64];
    std::snprintf(l, sizeof l, "frame%02d_left.png", i);
    std::snprintf(r, sizeof r, "frame%02d_right.png", i);
    for (int cam = 0; cam < 2; ++cam) {
      const Gray8 g = engine.raw(i, cam);
      const cv::Mat img(g.height, g.width, CV_8UC1, const_cast<std::uint8_t*>(g.data), g.stride);
      const std::string file = dir + "/" + (cam == 0 ? l : r);
      if (!cv::imwrite(file, img))
        return Status::Error(Code::kUnavailable, "%s: cannot write PNG", file.c_str());
    }
    m.frames.push_back({l, r, plan.frames[i].what});
  }
  return SaveCaptureManifest(dir + "/capture.yaml", m);
}

Status LoadCaptureImages(const std::string& dir, const CaptureManifest& manifest, int width, int height,
                         replay::ReplayHead* head) {
  for (std::size_t i = 0; i < manifest.frames.size(); ++i) {
    for (int cam = 0; cam < 2; ++cam) {
      const std::string name = cam == 0 ? manifest.frames[i].left : manifest.frames[i].right;
      const std::string file = dir + "/" + name;
      if (!std::filesystem::exists(file))
        return Status::Error(Code::kNotFound, "%s: missing (frame %zu %s)", file.c_str(), i,
                             cam == 0 ? "left" : "right");
      cv::Mat img;
      try {
        img = cv::imread(file, cv::IMREAD_UNCHANGED);
      } catch (const cv::Exception&) {
      }
      if (img.empty())
        return Status::Error(Code::kDataLoss, "%s: not a readable image (frame %zu)", file.c_str(), i);
      if (img.type() != CV_8UC1)
        return Status::Error(Code::kInvalidArgument,
                             "%s: not an 8-bit gray image (frame %zu, %d channels, depth %d)", file.c_str(),
                             i, img.channels(), img.depth());
      if (img.cols != width || img.rows != height)
        return Status::Error(Code::kInvalidArgument, "%s: image is %dx%d, calibration says %dx%d (frame %zu)",
                             file.c_str(), img.cols, img.rows, width, height, i);
      MutableGray8 dst = head->frame(static_cast<int>(i), cam);
      for (int y = 0; y < height; ++y) std::memcpy(dst.row(y), img.ptr<std::uint8_t>(y), width);
    }
  }
  return Status::Ok();
}

}  // namespace seamhead::fw

namespace seamhead::fw {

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
  if (!cv::imwrite(path, img)) return Status::Error(Code::kUnavailable, "%s: cannot write PNG", path.c_str());
  return Status::Ok();
}

Status WriteFloatImage(const std::string& path, ImageView<const float> img) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) return Status::Error(Code::kUnavailable, "%s: cannot write", path.c_str());
  const std::int32_t hdr[2] = {img.width, img.height};
  std::fwrite(hdr, sizeof hdr, 1, f);
  for (int y = 0; y < img.height; ++y) std::fwrite(img.row(y), sizeof(float), img.width, f);
  return std::fclose(f) == 0 ? Status::Ok()
                             : Status::Error(Code::kDataLoss, "%s: write failed", path.c_str());
}

}  // namespace seamhead::fw
