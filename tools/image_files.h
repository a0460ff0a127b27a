// Pictures of a scan for people and other programs (host tools; OpenCV
// writes and reads the files): the 16-bit disparity PNG, the signed depth
// error map, 8-bit gray frames, and a raw float dump.
#pragma once

#include <Eigen/Core>
#include <string>

#include "algo/core/image.h"
#include "algo/core/status.h"
#include "algo/seam_path.h"
#include "algo/sssd.h"
#include "firmware/result/result_json.h"

namespace seamhead::tools {

// 16-bit PNG, value = round(16 * (d - offset_px)), 0 = no disparity.
// offset_px is 0 when every disparity of the search range is >= 1 px (then
// the file is exactly OpenCV's CV_16S x16 convention), else min_disparity - 1.
int DisparityPngOffset(const SssdConfig& matcher);
Status WriteDisparityPng(const std::string& path, ImageView<const float> disparity, int offset_px);

// A picture of a signed error map (mm): blue = too near, red = too far,
// saturating at +-full_scale_mm; black where there is no value.
Status WriteErrorMap(const std::string& path, ImageView<const float> error_mm, double full_scale_mm);
// Raw little-endian float32 dump (width, height as int32 header) for analysis.
Status WriteFloatImage(const std::string& path, ImageView<const float> img);

// Why pixels have no disparity (SssdMatcher::reasons(), Rejection): a colour
// per reason (docs/result.md has the legend); measured pixels grey, and
// magenta where the matcher measured a pixel the speckle filter then removed.
Status WriteRejectionImage(const std::string& path, ImageView<const std::uint8_t> reasons,
                           ImageView<const float> disparity);

// A colour per region label (0: black), for people to see a segmentation.
Status WriteLabelImage(const std::string& path, ImageView<const std::int32_t> labels);

// The seams drawn over the rectified left image (colour per type, index and type at the start).
Status WriteSeamOverlay(const std::string& path, Gray8 image, const SeamSet& seams,
                        const Eigen::Matrix<double, 3, 4>& P1, const Eigen::Matrix4d& robot_from_rect);

// 8-bit gray PNG.
Status WriteGrayPng(const std::string& path, Gray8 image);
// Reads an 8-bit gray image of exactly width x height into `out`; the
// message names the file and `what` (e.g. "frame 3 left").
Status ReadGrayImage(const std::string& path, int width, int height, const char* what, MutableGray8 out);

using fw::MakeDirectory;

}  // namespace seamhead::tools
