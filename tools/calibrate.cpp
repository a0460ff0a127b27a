#include "tools/calibrate.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "firmware/config/config_files.h"
#include "firmware/targets/sim/sim_files.h"
#include "tools/calibration_files.h"
#include "firmware/engine/thread_pool.h"

namespace seamhead::tools {
namespace fs = std::filesystem;
namespace {

bool IsImage(const fs::path& p) {
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), ::tolower);
  return e == ".png" || e == ".jpg" || e == ".jpeg" || e == ".bmp" || e == ".tif" || e == ".tiff";
}

bool FindCorners(const cv::Mat& img, const BoardSpec& b, std::vector<cv::Point2f>* out) {
  return FindBoardCorners(img, b, out);
}

}  // namespace

bool FindBoardCorners(const cv::Mat& img, const BoardSpec& b, std::vector<cv::Point2f>* out) {
  const cv::Size size(b.cols, b.rows);
  for (int flags :
       {int(cv::CALIB_CB_ACCURACY | cv::CALIB_CB_NORMALIZE_IMAGE), int(cv::CALIB_CB_NORMALIZE_IMAGE)}) {
    try {
      if (cv::findChessboardCornersSB(img, size, *out, flags)) return true;
    } catch (const cv::Exception&) {
    }
  }
  out->clear();
  if (!cv::findChessboardCorners(img, size, *out,
                                 cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE))
    return false;
  cv::cornerSubPix(img, *out, cv::Size(11, 11), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, 0.01));
  return true;
}

namespace {

double HullFraction(const std::vector<cv::Point2f>& c, cv::Size size) {
  std::vector<cv::Point2f> hull;
  cv::convexHull(c, hull);
  return cv::contourArea(hull) / (static_cast<double>(size.width) * size.height);
}

}  // namespace

Result<BoardSpec> ParseBoard(const std::string& s, double square_mm) {
  BoardSpec b;
  char x = 0;
  std::istringstream in(s);
  if (!(in >> b.cols >> x >> b.rows) || (x != 'x' && x != 'X') || b.cols < 2 || b.rows < 2 || b.cols > 50 ||
      b.rows > 50)
    return Status::Error(Code::kInvalidArgument,
                         "--board '%s': expected <cols>x<rows> of inner corners, e.g. 9x6", s.c_str());
  if (!(square_mm > 0) || square_mm > 1000)
    return Status::Error(Code::kInvalidArgument, "--square %g: expected the square size in mm (0..1000)",
                         square_mm);
  b.square_mm = square_mm;
  return b;
}

Result<std::vector<ImagePair>> PairsFromDirectory(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return Status::Error(Code::kNotFound, "%s: not a directory", dir.c_str());
  std::map<std::string, std::string> left, right;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (!e.is_regular_file() || !IsImage(e.path())) continue;
    const std::string name = e.path().filename().string();
    if (name.rfind("left", 0) == 0) left[name.substr(4)] = e.path().string();
    if (name.rfind("right", 0) == 0) right[name.substr(5)] = e.path().string();
  }
  std::vector<ImagePair> pairs;
  for (const auto& [suffix, l] : left) {
    auto it = right.find(suffix);
    if (it != right.end()) pairs.push_back({l, it->second});
  }
  if (pairs.empty())
    return Status::Error(Code::kNotFound,
                         "%s: no image pairs (expected leftNN.png/jpg with matching rightNN)", dir.c_str());
  return pairs;
}

Result<std::vector<ImagePair>> PairsFromList(const std::string& file) {
  const fs::path base = fs::path(file).parent_path();
  auto resolve = [&](const std::string& p) { return fs::path(p).is_absolute() ? p : (base / p).string(); };
  std::vector<std::string> names;
  const std::string ext = fs::path(file).extension().string();
  if (ext == ".xml" || ext == ".yml" || ext == ".yaml") {
    try {
      cv::FileStorage fsr(file, cv::FileStorage::READ);
      if (!fsr.isOpened()) return Status::Error(Code::kNotFound, "%s: cannot open list", file.c_str());
      const cv::FileNode n = fsr.getFirstTopLevelNode();
      if (n.type() != cv::FileNode::SEQ)
        return Status::Error(Code::kInvalidArgument, "%s: first node is not a list of image names",
                             file.c_str());
      for (const auto& it : n) names.push_back(static_cast<std::string>(it));
    } catch (const cv::Exception& e) {
      return Status::Error(Code::kInvalidArgument, "%s: unreadable list", file.c_str());
    }
  } else {
    std::ifstream in(file);
    if (!in) return Status::Error(Code::kNotFound, "%s: cannot open list", file.c_str());
    std::string line;
    int lineno = 0;
    while (std::getline(in, line)) {
      ++lineno;
      if (line.empty() || line[0] == '#') continue;
      std::istringstream ls(line);
      std::string l, r, extra;
      if (!(ls >> l >> r) || (ls >> extra))
        return Status::Error(Code::kInvalidArgument, "%s:%d: expected '<left> <right>'", file.c_str(),
                             lineno);
      names.push_back(l);
      names.push_back(r);
    }
  }
  if (names.size() % 2 != 0)
    return Status::Error(Code::kInvalidArgument, "%s: odd number of images (%zu); need left/right pairs",
                         file.c_str(), names.size());
  std::vector<ImagePair> pairs;
  for (std::size_t i = 0; i < names.size(); i += 2)
    pairs.push_back({resolve(names[i]), resolve(names[i + 1])});
  if (pairs.empty()) return Status::Error(Code::kInvalidArgument, "%s: no image pairs listed", file.c_str());
  return pairs;
}

Result<CalibrationResult> CalibrateStereo(const std::vector<ImagePair>& pairs, const BoardSpec& board) {
  CalibrationResult res;
  std::vector<std::vector<cv::Point3f>> obj;
  std::vector<std::vector<cv::Point2f>> cl, cr;
  std::vector<cv::Point3f> board_pts;
  for (int r = 0; r < board.rows; ++r)
    for (int c = 0; c < board.cols; ++c)
      board_pts.emplace_back(static_cast<float>(c * board.square_mm), static_cast<float>(r * board.square_mm),
                             0.f);
  cv::Size size;
  double board_fraction = 0;
  cv::Mat cover(48, 64, CV_8UC1, cv::Scalar(0));
  // Read every image first (any unreadable one stops the calibration), then
  // find the corners of all of them in parallel.
  std::vector<cv::Mat> images(2 * pairs.size());
  for (std::size_t i = 0; i < images.size(); ++i) {
    const std::string& f = i % 2 == 0 ? pairs[i / 2].left : pairs[i / 2].right;
    try {
      images[i] = cv::imread(f, cv::IMREAD_GRAYSCALE);
    } catch (const cv::Exception&) {
    }
    if (images[i].empty()) return Status::Error(Code::kDataLoss, "%s: cannot read image", f.c_str());
    if (size.width == 0) size = images[i].size();
    if (images[i].size() != size)
      return Status::Error(Code::kInvalidArgument, "%s: image is %dx%d, the first image is %dx%d", f.c_str(),
                           images[i].cols, images[i].rows, size.width, size.height);
  }
  struct Job {
    const std::vector<cv::Mat>* images;
    const BoardSpec* board;
    std::vector<std::vector<cv::Point2f>> corners;
    std::vector<char> found;
  } job{&images, &board, std::vector<std::vector<cv::Point2f>>(images.size()),
        std::vector<char>(images.size(), 0)};
  {
    fw::ThreadPool pool;
    pool.Run(
        static_cast<int>(images.size()),
        [](void* ctx, int i) {
          Job* j = static_cast<Job*>(ctx);
          j->found[i] = FindCorners((*j->images)[i], *j->board, &j->corners[i]);
        },
        &job);
  }
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    const ImagePair& p = pairs[k];
    std::vector<cv::Point2f>& a = job.corners[2 * k];
    std::vector<cv::Point2f>& b = job.corners[2 * k + 1];
    const bool fa = job.found[2 * k], fb = job.found[2 * k + 1];
    if (!fa || !fb) {
      res.dropped.push_back((!fa ? p.left : p.right) + ": board not found");
      continue;
    }
    // Both detectors may number the corners from either end; make the right
    // view's order agree with the left one (the baseline is horizontal).
    const cv::Point2f da = a.back() - a.front(), db = b.back() - b.front();
    if (da.dot(db) < 0) std::reverse(b.begin(), b.end());
    obj.push_back(board_pts);
    cl.push_back(a);
    cr.push_back(b);
    res.used.push_back(p);
    board_fraction += HullFraction(a, size);
    std::vector<cv::Point2f> hull;
    cv::convexHull(a, hull);
    std::vector<cv::Point> scaled;
    for (const auto& q : hull)
      scaled.emplace_back(static_cast<int>(q.x * 64 / size.width), static_cast<int>(q.y * 48 / size.height));
    cv::fillConvexPoly(cover, scaled, cv::Scalar(255));
  }
  if (res.used.empty())
    return Status::Error(
        Code::kInvalidArgument,
        "board %dx%d not found in any of %zu pairs: does --board count inner corners (a board of "
        "10x7 squares has 9x6)?",
        board.cols, board.rows, pairs.size());
  if (res.used.size() < 3) {
    std::string names;
    for (const auto& d : res.dropped) names += (names.empty() ? "" : "; ") + d;
    return Status::Error(Code::kFailedPrecondition,
                         "only %zu usable pairs of %zu, need at least 3 (dropped: %s)", res.used.size(),
                         pairs.size(), names.c_str());
  }
  res.mean_board_fraction = board_fraction / res.used.size();
  res.coverage = cv::countNonZero(cover) / static_cast<double>(cover.total());

  cv::Mat K1, D1, K2, D2, R, T, E, F, per_view;
  std::vector<cv::Mat> rv, tv;
  const cv::TermCriteria crit(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-7);
  try {
    res.left_rms_px = cv::calibrateCamera(obj, cl, size, K1, D1, rv, tv, 0, crit);
    res.right_rms_px = cv::calibrateCamera(obj, cr, size, K2, D2, rv, tv, 0, crit);
    res.rms_px = cv::stereoCalibrate(obj, cl, cr, K1, D1, K2, D2, size, R, T, E, F, per_view,
                                     cv::CALIB_USE_INTRINSIC_GUESS, crit);
  } catch (const cv::Exception& e) {
    return Status::Error(Code::kInternal, "calibration failed: %s", e.what());
  }
  for (int i = 0; i < per_view.rows; ++i) {
    const double l = per_view.at<double>(i, 0), r = per_view.at<double>(i, 1);
    res.pair_rms_px.push_back(std::sqrt(0.5 * (l * l + r * r)));
  }
  // Epipolar error as OpenCV's stereo_calib sample: undistorted points, the
  // distance of each to the epipolar line of its partner, both ways, averaged.
  double err = 0;
  int n = 0;
  for (std::size_t i = 0; i < cl.size(); ++i) {
    std::vector<cv::Point2f> ua, ub;
    std::vector<cv::Vec3f> la, lb;
    cv::undistortPoints(cl[i], ua, K1, D1, cv::noArray(), K1);
    cv::undistortPoints(cr[i], ub, K2, D2, cv::noArray(), K2);
    cv::computeCorrespondEpilines(ua, 1, F, la);
    cv::computeCorrespondEpilines(ub, 2, F, lb);
    for (std::size_t j = 0; j < ua.size(); ++j) {
      err += std::abs(ua[j].x * lb[j][0] + ua[j].y * lb[j][1] + lb[j][2]) +
             std::abs(ub[j].x * la[j][0] + ub[j].y * la[j][1] + la[j][2]);
      ++n;
    }
  }
  res.epipolar_px = err / n;

  StereoCalibration& c = res.calib;
  c.width = size.width;
  c.height = size.height;
  CameraModel* cams[2] = {&c.left, &c.right};
  const cv::Mat* Ks[2] = {&K1, &K2};
  const cv::Mat* Ds[2] = {&D1, &D2};
  for (int k = 0; k < 2; ++k) {
    CameraModel& m = *cams[k];
    const cv::Mat& K = *Ks[k];
    const cv::Mat D = Ds[k]->reshape(1, 1);
    m.width = size.width;
    m.height = size.height;
    m.fx = K.at<double>(0, 0);
    m.fy = K.at<double>(1, 1);
    m.cx = K.at<double>(0, 2);
    m.cy = K.at<double>(1, 2);
    m.k1 = D.at<double>(0);
    m.k2 = D.at<double>(1);
    m.p1 = D.at<double>(2);
    m.p2 = D.at<double>(3);
    m.k3 = D.cols > 4 ? D.at<double>(4) : 0;
  }
  cv::cv2eigen(R, c.R);
  cv::cv2eigen(T, c.T);

  // Verdict a technician can act on.
  res.verdict = "good";
  auto mark = [&](const char* level, const std::string& why) {
    if (std::string(level) == "redo" || res.verdict == "good") res.verdict = level;
    res.reasons.push_back(why);
  };
  char buf[160];
  if (res.rms_px > 1.0 || res.epipolar_px > 1.0) {
    std::snprintf(buf, sizeof buf,
                  "reprojection %.2f px / epipolar %.2f px above 1 px: blurred images, a bent board or a "
                  "wrong --square/--board",
                  res.rms_px, res.epipolar_px);
    mark("redo", buf);
  } else if (res.rms_px > 0.5 || res.epipolar_px > 0.5) {
    std::snprintf(buf, sizeof buf, "reprojection %.2f px / epipolar %.2f px above 0.5 px", res.rms_px,
                  res.epipolar_px);
    mark("marginal", buf);
  }
  if (res.used.size() < 5) {
    std::snprintf(buf, sizeof buf, "only %zu usable poses: take 15-25", res.used.size());
    mark("redo", buf);
  } else if (res.used.size() < 10) {
    std::snprintf(buf, sizeof buf, "only %zu usable poses: 15-25 give stable distortion", res.used.size());
    mark("marginal", buf);
  }
  if (res.mean_board_fraction < 0.05) {
    std::snprintf(buf, sizeof buf,
                  "board covers %.1f %% of the image on average: bring it closer or use a larger board",
                  100 * res.mean_board_fraction);
    mark("marginal", buf);
  }
  if (res.coverage < 0.5) {
    std::snprintf(buf, sizeof buf,
                  "corners reach only %.0f %% of the image: also place the board near the edges and corners",
                  100 * res.coverage);
    mark("marginal", buf);
  }
  return res;
}

Status SaveCalibrationResult(const std::string& path, const CalibrationResult& r) {
  SH_TRY(SaveCalibration(path, r.calib, nullptr));
  std::FILE* f = std::fopen(path.c_str(), "a");
  if (!f) return Status::Error(Code::kUnavailable, "%s: cannot append", path.c_str());
  std::fprintf(
      f,
      "calibration_report:\n  rms_px: %.6f\n  epipolar_px: %.6f\n  left_rms_px: %.6f\n  right_rms_px: %.6f\n",
      r.rms_px, r.epipolar_px, r.left_rms_px, r.right_rms_px);
  std::fprintf(f, "  pairs_used: %zu\n  coverage: %.4f\n  mean_board_fraction: %.4f\n  verdict: %s\n",
               r.used.size(), r.coverage, r.mean_board_fraction, r.verdict.c_str());
  std::fprintf(f, "  pair_rms_px: [");
  for (std::size_t i = 0; i < r.pair_rms_px.size(); ++i)
    std::fprintf(f, "%s%.4f", i ? ", " : "", r.pair_rms_px[i]);
  std::fprintf(f, "]\n  pairs:\n");
  for (const auto& p : r.used) std::fprintf(f, "    - \"%s\"\n", fs::path(p.left).filename().c_str());
  if (!r.dropped.empty()) {
    std::fprintf(f, "  dropped:\n");
    for (const auto& d : r.dropped) std::fprintf(f, "    - \"%s\"\n", d.c_str());
  }
  return std::fclose(f) == 0 ? Status::Ok()
                             : Status::Error(Code::kDataLoss, "%s: write failed", path.c_str());
}

void PrintCalibrationReport(const CalibrationResult& r) {
  std::fprintf(stderr, "[calibrate] %zu pairs used, %zu dropped\n", r.used.size(), r.dropped.size());
  for (const auto& d : r.dropped) std::fprintf(stderr, "[calibrate]   dropped %s\n", d.c_str());
  for (std::size_t i = 0; i < r.used.size(); ++i)
    std::fprintf(stderr, "[calibrate]   %-40s rms %.3f px\n", fs::path(r.used[i].left).filename().c_str(),
                 r.pair_rms_px[i]);
  const StereoCalibration& c = r.calib;
  std::fprintf(stderr, "[calibrate] left  f %.2f %.2f c %.2f %.2f (rms %.3f px)\n", c.left.fx, c.left.fy,
               c.left.cx, c.left.cy, r.left_rms_px);
  std::fprintf(stderr, "[calibrate] right f %.2f %.2f c %.2f %.2f (rms %.3f px)\n", c.right.fx, c.right.fy,
               c.right.cx, c.right.cy, r.right_rms_px);
  std::fprintf(stderr, "[calibrate] baseline %.3f mm, T = [%.3f %.3f %.3f] mm\n", c.T.norm(), c.T.x(),
               c.T.y(), c.T.z());
  std::fprintf(stderr, "[calibrate] RMS reprojection error %.4f px, average epipolar error %.4f px\n",
               r.rms_px, r.epipolar_px);
  std::fprintf(stderr,
               "[calibrate] board covers %.1f %% of the image on average; corners reach %.0f %% of it\n",
               100 * r.mean_board_fraction, 100 * r.coverage);
  std::fprintf(stderr, "[calibrate] verdict: %s\n", r.verdict.c_str());
  for (const auto& why : r.reasons) std::fprintf(stderr, "[calibrate]   - %s\n", why.c_str());
}

}  // namespace seamhead::tools
