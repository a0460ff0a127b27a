// The result of one scan as JSON (result.json; schema in docs/result.md):
// what the head serves to the controller link and the operator page and
// what the host tools write. Built after the scan, off the scan path (it
// allocates). Strings are escaped by the JSON library, whatever a file or
// directory is called.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "algo/core/status.h"
#include "algo/primitives.h"
#include "algo/seam_path.h"
#include "firmware/engine/scan_engine.h"

namespace seamhead::fw {

using Json = nlohmann::ordered_json;

// What result.json is made of: the scan's report and views of what the engine measured. The engine
// fills it (below); the operator page fills it from its copy of a scan (firmware/web/web_snapshot.h).
struct ResultInputs {
  const ScanReport* report = nullptr;
  ImageView<const float> disparity;
  Eigen::Matrix4d Q = Eigen::Matrix4d::Identity();
  int width = 0, height = 0, pattern_frames = 0;
  int min_disparity = 0, num_disparities = 0;
  std::span<const Primitive> primitives;
  const SeamSet* seams = nullptr;
  const FitUpConfig* fit_up = nullptr;  // the job's taught seam and tolerances
};
ResultInputs InputsOf(const ScanReport& report, const ScanEngine& engine);

// scan_id, source, timings_ms, counts, image size, disparity range, match
// statistics and units. `source` says where the frames came from
// ("sim:<scene>", "replay:<dir>", "v4l2", ...).
Json ResultJson(const ResultInputs& in, const std::string& source);
inline Json ResultJson(const ScanReport& report, const ScanEngine& engine, const std::string& source) {
  return ResultJson(InputsOf(report, engine), source);
}

// The stage timings (ms) as result.json's "timings_ms" (also in the operator page's status).
Json TimingsJson(const StageTimes& ms);
// One object per primitive (schema: docs/result.md).
Json PrimitivesJson(std::span<const Primitive> primitives);

// One object per seam: type, length, B-spline curve and path points (docs/result.md).
Json SeamsJson(const SeamSet& seams);

// The fit-up check against the job's taught seam (docs/result.md).
Json FitUpJson(const FitUpReport& report, const FitUpConfig& job);

// Creates `dir` and its parents (an existing directory is fine).
Status MakeDirectory(const std::string& dir);

// Writes `json` pretty-printed, ending in a newline.
Status WriteJsonFile(const std::string& path, const Json& json);

}  // namespace seamhead::fw
