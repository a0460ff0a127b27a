#include "firmware/result/result_json.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <vector>

namespace seamhead::fw {

Json ResultJson(const ScanReport& r, const ScanEngine& engine, const std::string& source) {
  const SssdConfig& m = engine.matcher_config();
  Json j;
  j["scan_id"] = r.scan_id;
  j["source"] = source;
  j["timings_ms"] = {{"capture", r.ms.capture}, {"rectify", r.ms.rectify},         {"match", r.ms.match},
                     {"filter", r.ms.filter},   {"smooth", r.ms.smooth},           {"triangulate", r.ms.triangulate},
                     {"mesh", r.ms.mesh},       {"segment", r.ms.segment},         {"fit", r.ms.fit},
                     {"total", r.ms.total}};
  j["valid_points"] = r.valid_points;
  j["frames"] = r.frames;
  j["pattern_frames"] = engine.plan().patterns();
  j["first_sequence"] = r.first_sequence;
  j["stale_frames_dropped"] = r.stale_frames;
  j["skipped_frames"] = r.skipped_frames;
  j["image_size"] = {engine.calibration().width, engine.calibration().height};
  j["disparity_range_px"] = {m.min_disparity, m.min_disparity + m.num_disparities - 1};
  j["match"] = {{"valid", r.match.valid},
                {"unlit", r.match.unlit},
                {"saturated", r.match.saturated},
                {"lr_rejected", r.match.lr_rejected},
                {"edge_rejected", r.match.edge_rejected},
                {"weak_rejected", r.match.weak_rejected},
                {"speckle_removed", r.speckle_removed}};
  j["mesh"] = {{"vertices", r.mesh_vertices}, {"faces", r.mesh_faces}};
  const WorkpieceStats& w = r.workpiece;
  j["segmentation"] = {{"regions", w.segmentation.regions},
                       {"labelled_pixels", w.segmentation.labelled_pixels},
                       {"planes", w.planes},
                       {"cylinders", w.cylinders},
                       {"quadrics", w.quadrics},
                       {"unfitted", w.unfitted}};
  j["primitives"] = PrimitivesJson(engine.primitives());
  j["units"] = {{"points", "mm, robot base frame"}, {"timings", "ms"}};
  return j;
}

namespace {
Json Vec(const Eigen::Vector3d& v) {
  return Json::array({v.x(), v.y(), v.z()});
}
}  // namespace

Json PrimitivesJson(std::span<const Primitive> primitives) {
  Json all = Json::array();
  for (const Primitive& p : primitives) {
    Json j;
    j["type"] = TypeName(p.type);
    j["region"] = p.region;
    j["rms_mm"] = p.rms_mm;
    j["inliers"] = p.inliers;
    j["points"] = p.points;
    switch (p.type) {
      case Primitive::Type::kPlane: {
        j["normal"] = Vec(p.normal);
        j["point_mm"] = Vec(p.point_mm);
        if (p.has_extent) {
          j["extent_mm"] = {p.extent_mm[0], p.extent_mm[1]};
          Json c = Json::array();
          for (const Eigen::Vector3d& q : p.corners_mm) c.push_back(Vec(q));
          j["corners_mm"] = c;
        }
        break;
      }
      case Primitive::Type::kCylinder:
        j["axis_dir"] = Vec(p.axis_dir);
        j["axis_point_mm"] = Vec(p.axis_point_mm);
        j["radius_mm"] = p.radius_mm;
        j["length_mm"] = p.length_mm;
        break;
      case Primitive::Type::kQuadric:
        j["coefficients"] = Json(std::vector<double>(p.quadric, p.quadric + 10));
        break;
    }
    all.push_back(j);
  }
  return all;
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
