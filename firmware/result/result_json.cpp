#include "firmware/result/result_json.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>

namespace seamhead::fw {

Json ResultJson(const ScanReport& r, const ScanEngine& engine, const std::string& source) {
  const SssdConfig& m = engine.matcher_config();
  Json j;
  j["scan_id"] = r.scan_id;
  j["source"] = source;
  j["timings_ms"] = {{"capture", r.ms.capture}, {"rectify", r.ms.rectify},         {"match", r.ms.match},
                     {"filter", r.ms.filter},   {"triangulate", r.ms.triangulate}, {"total", r.ms.total}};
  j["valid_points"] = r.valid_points;
  j["frames"] = r.frames;
  j["pattern_frames"] = engine.plan().patterns();
  j["first_sequence"] = r.first_sequence;
  j["stale_frames_dropped"] = r.stale_frames;
  j["image_size"] = {engine.calibration().width, engine.calibration().height};
  j["disparity_range_px"] = {m.min_disparity, m.min_disparity + m.num_disparities - 1};
  j["match"] = {{"valid", r.match.valid},
                {"unlit", r.match.unlit},
                {"saturated", r.match.saturated},
                {"lr_rejected", r.match.lr_rejected},
                {"edge_rejected", r.match.edge_rejected},
                {"weak_rejected", r.match.weak_rejected},
                {"speckle_removed", r.speckle_removed}};
  j["units"] = {{"points", "mm, robot base frame"}, {"timings", "ms"}};
  return j;
}

Status MakeDirectory(const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec)
    return Status::Error(Code::kUnavailable, "%s: cannot create directory: %s", dir.c_str(),
                         ec.message().c_str());
  return Status::Ok();
}

Status WriteJsonFile(const std::string& path, const Json& json) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f)
    return Status::Error(Code::kUnavailable, "%s: cannot write: %s", path.c_str(), std::strerror(errno));
  const std::string text = json.dump(2) + "\n";
  const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
  if (std::fclose(f) != 0 || !ok) return Status::Error(Code::kDataLoss, "%s: write failed", path.c_str());
  return Status::Ok();
}

}  // namespace seamhead::fw
