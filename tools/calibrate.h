// Host tool: stereo calibration from chessboard pairs (Zhang), with the
// error figures a technician needs and a verdict.
#pragma once

#include <string>
#include <vector>

#include "algo/calibration.h"
#include "algo/core/status.h"
#include "tools/board.h"

namespace cv {
class Mat;
template <typename T>
class Point_;
}  // namespace cv

namespace seamhead::tools {

struct ImagePair {
  std::string left, right;
};

struct CalibrationResult {
  StereoCalibration calib;
  double rms_px = 0;                         // stereo reprojection RMS over all used corners
  double epipolar_px = 0;                    // mean epipolar error as OpenCV's stereo_calib sample defines it
  double left_rms_px = 0, right_rms_px = 0;  // single-camera calibrations
  std::vector<ImagePair> used;
  std::vector<double> pair_rms_px;   // per used pair
  std::vector<std::string> dropped;  // "file: reason"
  double coverage = 0;               // fraction of the left image covered by corners of some view
  double mean_board_fraction = 0;    // mean image area share of the board's corner hull
  std::string verdict;               // good / marginal / redo
  std::vector<std::string> reasons;
};

// Pairs from a directory: left*.png|jpg matched with right* of the same suffix.
Result<std::vector<ImagePair>> PairsFromDirectory(const std::string& dir);
// Pairs from a list file: OpenCV's imagelist (XML/YAML, left/right
// alternating) or a text file with "left right" per line; relative paths are
// relative to the list file.
Result<std::vector<ImagePair>> PairsFromList(const std::string& file);
Result<BoardSpec> ParseBoard(const std::string& cols_x_rows, double square_mm);

// Inner corners with subpixel accuracy: OpenCV's sector-based detector
// (with, then without its accuracy mode), then the classic detector plus
// cornerSubPix. Corners in row-major order from one end of the board.
bool FindBoardCorners(const cv::Mat& image, const BoardSpec& board, std::vector<cv::Point_<float>>* corners);

Result<CalibrationResult> CalibrateStereo(const std::vector<ImagePair>& pairs, const BoardSpec& board);

// Writes calib.yaml (capture format) plus a `calibration_report` section.
Status SaveCalibrationResult(const std::string& path, const CalibrationResult& r);
void PrintCalibrationReport(const CalibrationResult& r);

}  // namespace seamhead::tools
