#include "firmware/result/result_json.h"

#include <Eigen/Geometry>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <vector>

#include "firmware/engine/depth_summary.h"

namespace seamhead::fw {

Json TimingsJson(const StageTimes& ms) {
  return {{"capture", ms.capture},         {"rectify", ms.rectify},       {"match", ms.match},
          {"filter", ms.filter},           {"smooth", ms.smooth},         {"triangulate", ms.triangulate},
          {"mesh", ms.mesh},               {"segment", ms.segment},       {"fit", ms.fit},
          {"seam_detect", ms.seam_detect}, {"seam_match", ms.seam_match}, {"seam_path", ms.seam_path},
          {"total", ms.total}};
}

ResultInputs InputsOf(const ScanReport& report, const ScanEngine& engine) {
  ResultInputs in;
  in.report = &report;
  in.disparity = engine.disparity();
  in.Q = engine.rectification().Q;
  in.width = engine.calibration().width;
  in.height = engine.calibration().height;
  in.pattern_frames = engine.plan().patterns();
  in.min_disparity = engine.matcher_config().min_disparity;
  in.num_disparities = engine.matcher_config().num_disparities;
  in.primitives = engine.primitives();
  in.seams = &engine.pipeline().seams();
  in.fit_up = &engine.config().fit_up;
  return in;
}

Json ResultJson(const ResultInputs& in, const std::string& source) {
  const ScanReport& r = *in.report;
  Json j;
  j["scan_id"] = r.scan_id;
  j["source"] = source;
  j["timings_ms"] = TimingsJson(r.ms);
  j["valid_points"] = r.valid_points;
  const DepthSummary depth = SummarizeDepth(in.disparity, in.Q);
  j["depth"] = {{"min_mm", depth.min_mm}, {"max_mm", depth.max_mm}, {"mean_mm", depth.mean_mm},
                {"valid_fraction", depth.valid_fraction}};
  j["frames"] = r.frames;
  j["pattern_frames"] = in.pattern_frames;
  j["first_sequence"] = r.first_sequence;
  j["stale_frames_dropped"] = r.stale_frames;
  j["skipped_frames"] = r.skipped_frames;
  j["image_size"] = {in.width, in.height};
  j["disparity_range_px"] = {in.min_disparity, in.min_disparity + in.num_disparities - 1};
  j["match"] = {{"valid", r.match.valid},
                {"unlit", r.match.unlit},
                {"saturated", r.match.saturated},
                {"partly_clipped", r.match.partly_clipped},
                {"lr_rejected", r.match.lr_rejected},
                {"edge_rejected", r.match.edge_rejected},
                {"weak_rejected", r.match.weak_rejected},
                {"step_rejected", r.match.step_rejected},
                {"flagged_rejected", r.match.flagged_rejected},
                {"slanted", r.match.slanted},
                {"filled", r.match.filled},
                {"plane_window", r.match.plane_window},
                {"noisy_rejected", r.match.noisy_rejected},
                {"speckle_removed", r.speckle_removed}};
  j["mesh"] = {{"vertices", r.mesh_vertices}, {"faces", r.mesh_faces}};
  const WorkpieceStats& w = r.workpiece;
  j["segmentation"] = {{"regions", w.segmentation.regions},
                       {"labelled_pixels", w.segmentation.labelled_pixels},
                       {"planes", w.planes},
                       {"cylinders", w.cylinders},
                       {"quadrics", w.quadrics},
                       {"unfitted", w.unfitted}};
  j["primitives"] = PrimitivesJson(in.primitives);
  const SeamExtractStats& s = r.seams;
  j["seam_stats"] = {{"left_pieces", s.left.pieces},
                     {"right_pieces", s.right.pieces},
                     {"matched_pieces", s.match.matched_pieces},
                     {"matched_rows", s.match.rows},
                     {"off_surface_rejected", s.surface.rejected},
                     {"no_surface", s.surface.no_surface},
                     {"dropped_short", s.dropped_short},
                     {"dropped_duplicate", s.dropped_duplicate},
                     {"overflow", s.overflow}};
  j["seams"] = SeamsJson(*in.seams);
  if (in.fit_up && in.fit_up->taught_points > 0) j["fit_up"] = FitUpJson(r.fit_up, *in.fit_up);
  j["units"] = {{"points", "mm, robot base frame"}, {"timings", "ms"}, {"angles", "degrees"}};
  return j;
}

namespace {
Json Vec(const Eigen::Vector3d& v) {
  return Json::array({v.x(), v.y(), v.z()});
}
// NaN (not measured) as null.
Json Num(double v) {
  return std::isfinite(v) ? Json(v) : Json(nullptr);
}
}  // namespace

Json SeamsJson(const SeamSet& seams) {
  Json all = Json::array();
  for (const Seam& s : seams.seams()) {
    Json j;
    j["type"] = SeamTypeName(s.type);
    j["length_mm"] = s.length_mm;
    j["quality"] = s.quality;
    j["surface_a"] = s.surface_a;
    j["surface_b"] = s.surface_b;
    j["source_points"] = s.source_points;
    j["fit_rms_mm"] = s.fit_rms_mm;
    j["degree"] = BSplineCurve::kDegree;
    j["knots"] = Json(std::vector<double>(s.curve.knots, s.curve.knots + s.curve.knot_count()));
    Json cp = Json::array();
    for (int i = 0; i < s.curve.count; ++i) cp.push_back(Vec(s.curve.control[i]));
    j["control_points_mm"] = cp;
    Json pts = Json::array();
    for (const SeamPathPoint& p : seams.points(s)) {
      pts.push_back({{"s_mm", p.s_mm},
                     {"position_mm", Vec(p.position_mm)},
                     {"tangent", Vec(p.tangent)},
                     {"normal_a", Vec(p.normal_a)},
                     {"normal_b", Vec(p.normal_b)},
                     {"gap_mm", Num(p.gap_mm)},
                     {"mismatch_mm", Num(p.mismatch_mm)},
                     {"quality", p.quality}});
    }
    j["points"] = pts;
    all.push_back(j);
  }
  return all;
}

Json FitUpJson(const FitUpReport& f, const FitUpConfig& job) {
  Json j;
  j["taught_seam"] = job.taught_file;
  j["checked"] = f.checked;
  j["go"] = f.go;
  j["reason"] = f.reason;
  if (!f.checked) return j;
  const Eigen::Quaterniond q(f.offset.transform.linear());
  j["seam"] = f.seam;
  j["translation_mm"] = Vec(f.offset.translation_mm);
  j["rotation_deg"] = f.offset.rotation_deg;
  j["rotation_axis"] = Vec(f.offset.rotation_axis);
  j["rotation_quaternion_wxyz"] = {q.w(), q.x(), q.y(), q.z()};
  j["max_deviation_mm"] = f.offset.max_deviation_mm;
  j["max_offset_mm"] = f.offset.max_offset_mm;
  j["rms_mm"] = f.offset.rms_mm;
  j["straight"] = f.offset.straight;
  j["gap_mm"] = {f.gap_min_mm, f.gap_max_mm};
  j["max_mismatch_mm"] = f.mismatch_max_mm;
  j["tolerances"] = {{"gap_mm", {job.min_gap_mm, job.max_gap_mm}},
                     {"max_mismatch_mm", job.max_mismatch_mm},
                     {"max_deviation_mm", job.max_deviation_mm}};
  return j;
}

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
