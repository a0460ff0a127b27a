#include "firmware/config/config_files.h"

#include <algorithm>
#include <cmath>
#include <memory>

#include "algo/geometry.h"
#include "config/limits.h"
#include "firmware/config/seam_file.h"
#include "hal/digital_io.h"

namespace seamhead::fw {
namespace {

// A 4x4 rigid transform: rotation block, translation, last row 0 0 0 1.
Result<Eigen::Matrix4d> ReadRigid(const YamlNode& root, const char* key) {
  SH_ASSIGN_OR_RETURN(Eigen::MatrixXd X, root.Matrix(key, 4, 4));
  if (!IsRigid(Eigen::Matrix4d(X)))
    return root.Error(key, "is not a rigid transform (rotation + translation, last row 0 0 0 1)");
  return Eigen::Matrix4d(X);
}

}  // namespace

Result<ScanConfig> LoadScanConfig(const std::string& path) {
  SH_ASSIGN_OR_RETURN(YamlFile file, YamlFile::Load(path));
  return ReadScanConfig(file.root(), path);
}

Result<ScanConfig> ReadScanConfig(const YamlNode& root, const std::string& path) {
  ScanConfig c;
  if (root.Has("patterns")) {
    SH_ASSIGN_OR_RETURN(YamlNode p, root.Child("patterns"));
    PatternConfig& pc = c.patterns;
    if (p.Has("type")) {
      SH_ASSIGN_OR_RETURN(std::string type, p.String("type"));
      if (!ParsePatternType(type.c_str(), &pc.type))
        return p.Error("type", "must be sawtooth, sinusoid or random");
    }
    SH_ASSIGN_OR_RETURN(pc.levels, p.Integer("levels", pc.levels));
    SH_ASSIGN_OR_RETURN(pc.coarsest_period_px, p.Number("coarsest_period_px", pc.coarsest_period_px));
    SH_ASSIGN_OR_RETURN(pc.period_ratio, p.Number("period_ratio", pc.period_ratio));
    if (pc.levels < 1 || pc.levels > limits::kMaxPatternLevels)
      return p.Error("levels", "must be within 1..10");
    if (!(pc.period_ratio > 1)) return p.Error("period_ratio", "must be greater than 1");
    // Saw-tooth phase offsets: true (staggered wraps), false (none) or one
    // fraction of the level's period per level.
    if (p.Has("phase_offsets")) {
      SH_ASSIGN_OR_RETURN(YamlNode o, p.Child("phase_offsets"));
      if (o.IsSequence()) {
        SH_ASSIGN_OR_RETURN(std::vector<double> v, p.Numbers("phase_offsets", pc.levels));
        for (int k = 0; k < pc.levels; ++k) {
          if (!(v[k] >= 0 && v[k] < 1)) return p.Error("phase_offsets", "entries must be within [0, 1)");
          pc.phase_offsets[k] = v[k];
        }
      } else {
        SH_ASSIGN_OR_RETURN(bool staggered, p.Boolean("phase_offsets", false));
        if (staggered) pc.phase_offsets = StaggeredPhaseOffsets(pc.levels, pc.period_ratio);
      }
    }
    if (p.Has("periods_px")) {
      SH_ASSIGN_OR_RETURN(YamlNode o, p.Child("periods_px"));
      if (!o.IsSequence() || o.size() < 1 || o.size() > limits::kMaxPatternLevels)
        return p.Error("periods_px", "must be a list of 1..10 periods (projector px)");
      SH_ASSIGN_OR_RETURN(std::vector<double> v, p.Numbers("periods_px", o.size()));
      for (int k = 0; k < o.size(); ++k) {
        if (!(v[k] >= 4)) return p.Error("periods_px", "entries must be at least 4 px");
        pc.periods_px[k] = v[k];
      }
      pc.num_periods = o.size();
    }
    SH_ASSIGN_OR_RETURN(pc.shifts, p.Integer("shifts", pc.shifts));
    SH_ASSIGN_OR_RETURN(pc.amplitude_dn, p.Number("amplitude_dn", pc.amplitude_dn));
    SH_ASSIGN_OR_RETURN(pc.frames, p.Integer("frames", pc.frames));
    SH_ASSIGN_OR_RETURN(int seed, p.Integer("seed", static_cast<int>(pc.seed)));
    if (seed < 0) return p.Error("seed", "must be 0 or positive");
    pc.seed = static_cast<std::uint32_t>(seed);
    SH_ASSIGN_OR_RETURN(pc.min_period_px, p.Number("min_period_px", pc.min_period_px));
    SH_ASSIGN_OR_RETURN(pc.image_px_per_projector_px,
                        p.Number("image_px_per_projector_px", pc.image_px_per_projector_px));
    if (!(pc.image_px_per_projector_px > 0)) return p.Error("image_px_per_projector_px", "must be positive");
    if (Status s = ValidatePatterns(pc); !s.ok()) return s.WithContext("%s: ", path.c_str());
  }
  if (root.Has("capture")) {
    SH_ASSIGN_OR_RETURN(YamlNode p, root.Child("capture"));
    SH_ASSIGN_OR_RETURN(c.capture_uniform, p.Boolean("uniform", c.capture_uniform));
    SH_ASSIGN_OR_RETURN(c.capture_dark, p.Boolean("dark", c.capture_dark));
    SH_ASSIGN_OR_RETURN(c.frame_timeout_ms, p.Integer("frame_timeout_ms", c.frame_timeout_ms));
    if (c.frame_timeout_ms <= 0) return p.Error("frame_timeout_ms", "must be positive");
    SH_ASSIGN_OR_RETURN(int pulse, p.Integer("trigger_pulse_us", static_cast<int>(c.trigger_pulse_us)));
    if (pulse < 1 || pulse > static_cast<int>(hal::DigitalOut::kMaxPulseUs))
      return p.Error("trigger_pulse_us", "must be within 1..1000000");
    c.trigger_pulse_us = static_cast<std::uint32_t>(pulse);
  }
  if (root.Has("matcher")) {
    SH_ASSIGN_OR_RETURN(YamlNode p, root.Child("matcher"));
    SssdConfig& m = c.matcher;
    SH_ASSIGN_OR_RETURN(m.window_radius, p.Integer("window_radius", m.window_radius));
    SH_ASSIGN_OR_RETURN(m.min_swing_dn, p.Integer("min_swing_dn", m.min_swing_dn));
    SH_ASSIGN_OR_RETURN(m.saturation_dn, p.Integer("saturation_dn", m.saturation_dn));
    SH_ASSIGN_OR_RETURN(m.lr_tolerance_px, p.Integer("lr_tolerance_px", m.lr_tolerance_px));
    SH_ASSIGN_OR_RETURN(m.min_correlation, p.Number("min_correlation", m.min_correlation));
    SH_ASSIGN_OR_RETURN(m.uniqueness_percent, p.Number("uniqueness_percent", m.uniqueness_percent));
    SH_ASSIGN_OR_RETURN(m.normalize_radius, p.Integer("normalize_radius", m.normalize_radius));
    SH_ASSIGN_OR_RETURN(m.min_centre_correlation, p.Number("min_centre_correlation", m.min_centre_correlation));
    if (m.min_centre_correlation < -1 || m.min_centre_correlation > 1)
      return p.Error("min_centre_correlation", "must be within -1..1");
    SH_ASSIGN_OR_RETURN(m.max_window_step_px, p.Number("max_window_step_px", m.max_window_step_px));
    SH_ASSIGN_OR_RETURN(m.max_flagged_near, p.Integer("max_flagged_near", m.max_flagged_near));
    SH_ASSIGN_OR_RETURN(m.max_clipped_fraction, p.Number("max_clipped_fraction", m.max_clipped_fraction));
    if (m.max_clipped_fraction < 0 || m.max_clipped_fraction >= 1)
      return p.Error("max_clipped_fraction", "must be within 0..1 (below 1)");
    if (m.max_flagged_near < 0) return p.Error("max_flagged_near", "must be >= 0");
    if (m.max_window_step_px < 0) return p.Error("max_window_step_px", "must be >= 0 (0: off)");
    SH_ASSIGN_OR_RETURN(m.slant_min_slope, p.Number("slant_min_slope", m.slant_min_slope));
    if (m.slant_min_slope < 0) return p.Error("slant_min_slope", "must be >= 0 (0: off)");
    SH_ASSIGN_OR_RETURN(m.plane_window_radius, p.Integer("plane_window_radius", m.plane_window_radius));
    if (m.plane_window_radius < 0 || m.plane_window_radius > limits::kMaxWindowRadius)
      return p.Error("plane_window_radius", "must be within 0..5 (0, or not above window_radius: off)");
    SH_ASSIGN_OR_RETURN(m.max_disparity_sigma_px, p.Number("max_disparity_sigma_px", m.max_disparity_sigma_px));
    if (m.max_disparity_sigma_px < 0) return p.Error("max_disparity_sigma_px", "must be >= 0 (0: off)");
    SH_ASSIGN_OR_RETURN(m.fill_min_centre_correlation,
                        p.Number("fill_min_centre_correlation", m.fill_min_centre_correlation));
    if (m.fill_min_centre_correlation < 0 || m.fill_min_centre_correlation > 1)
      return p.Error("fill_min_centre_correlation", "must be within 0..1 (0: off)");
    std::string subpixel = "symmetric_gradient";
    if (p.Has("subpixel")) {
      SH_ASSIGN_OR_RETURN(subpixel, p.String("subpixel"));
    }
    if (subpixel == "symmetric_gradient")
      m.subpixel = SubpixelMethod::kSymmetricGradient;
    else if (subpixel == "parabola")
      m.subpixel = SubpixelMethod::kParabola;
    else
      return p.Error("subpixel", "must be symmetric_gradient or parabola");
    if (m.normalize_radius < -1 || m.normalize_radius > limits::kMaxWindowRadius)
      return p.Error("normalize_radius", "must be -1 (per pixel) or within 0..5");
    if (m.min_correlation < -1 || m.min_correlation > 1)
      return p.Error("min_correlation", "must be within -1..1");
    if (m.uniqueness_percent < 0 || m.uniqueness_percent > 100)
      return p.Error("uniqueness_percent", "must be within 0..100");
    if (m.window_radius < 0 || m.window_radius > limits::kMaxWindowRadius)
      return p.Error("window_radius", "must be within 0..5");
    if (m.saturation_dn < 1 || m.saturation_dn > 256)
      return p.Error("saturation_dn", "must be within 1..256");
  }
  if (root.Has("working_range_mm")) {
    SH_ASSIGN_OR_RETURN(std::vector<double> r, root.Numbers("working_range_mm", 2));
    c.near_mm = r[0];
    c.far_mm = r[1];
    if (!(r[0] > 0 && r[1] > r[0]))
      return root.Error("working_range_mm", "must be [near, far] with 0 < near < far");
  }
  if (root.Has("filter")) {
    SH_ASSIGN_OR_RETURN(YamlNode p, root.Child("filter"));
    SH_ASSIGN_OR_RETURN(c.speckle_min_region_px, p.Integer("speckle_min_region_px", c.speckle_min_region_px));
    SH_ASSIGN_OR_RETURN(c.speckle_max_step_px, p.Number("speckle_max_step_px", c.speckle_max_step_px));
    if (c.speckle_min_region_px < 0) return p.Error("speckle_min_region_px", "must be 0 (off) or positive");
    if (c.speckle_max_step_px <= 0) return p.Error("speckle_max_step_px", "must be positive");
  }
  if (root.Has("smoothing")) {
    SH_ASSIGN_OR_RETURN(YamlNode p, root.Child("smoothing"));
    DiffusionConfig& d = c.smoothing;
    SH_ASSIGN_OR_RETURN(d.enabled, p.Boolean("enabled", d.enabled));
    SH_ASSIGN_OR_RETURN(d.iterations, p.Integer("iterations", d.iterations));
    SH_ASSIGN_OR_RETURN(double k, p.Number("k_px", d.k_px));
    SH_ASSIGN_OR_RETURN(double lambda, p.Number("lambda", d.lambda));
    SH_ASSIGN_OR_RETURN(double step, p.Number("max_step_px", d.max_step_px));
    d.k_px = static_cast<float>(k);
    d.lambda = static_cast<float>(lambda);
    d.max_step_px = static_cast<float>(step);
    if (Status s = ValidateDiffusionConfig(d); !s.ok()) return p.Error(nullptr, s.message());
  }
  if (root.Has("mesh")) {
    SH_ASSIGN_OR_RETURN(YamlNode p, root.Child("mesh"));
    SH_ASSIGN_OR_RETURN(c.mesh_enabled, p.Boolean("enabled", c.mesh_enabled));
    SH_ASSIGN_OR_RETURN(c.mesh.step, p.Integer("step", c.mesh.step));
    SH_ASSIGN_OR_RETURN(double jump, p.Number("max_jump_mm", c.mesh.max_jump_mm));
    c.mesh.max_jump_mm = static_cast<float>(jump);
    if (Status s = ValidateMeshConfig(c.mesh); !s.ok()) return p.Error(nullptr, s.message());
  }
  if (root.Has("workpiece")) {
    SH_ASSIGN_OR_RETURN(YamlNode p, root.Child("workpiece"));
    WorkpieceConfig& w = c.workpiece;
    SegmentationConfig& g = w.segmentation;
    SH_ASSIGN_OR_RETURN(c.workpiece_enabled, p.Boolean("enabled", c.workpiece_enabled));
    SH_ASSIGN_OR_RETURN(g.step, p.Integer("step", g.step));
    SH_ASSIGN_OR_RETURN(double angle, p.Number("max_angle_deg", g.max_angle_deg));
    SH_ASSIGN_OR_RETURN(double dist, p.Number("max_distance_mm", g.max_distance_mm));
    SH_ASSIGN_OR_RETURN(double jump, p.Number("max_jump_mm", g.max_jump_mm));
    g.max_angle_deg = static_cast<float>(angle);
    g.max_distance_mm = static_cast<float>(dist);
    g.max_jump_mm = static_cast<float>(jump);
    SH_ASSIGN_OR_RETURN(w.min_region_pixels, p.Integer("min_region_pixels", w.min_region_pixels));
    SH_ASSIGN_OR_RETURN(w.plane_max_rms_mm, p.Number("plane_max_rms_mm", w.plane_max_rms_mm));
    SH_ASSIGN_OR_RETURN(w.cylinder_max_rms_mm, p.Number("cylinder_max_rms_mm", w.cylinder_max_rms_mm));
    if (Status s = ValidateWorkpieceConfig(w); !s.ok()) return p.Error(nullptr, s.message());
  }
  if (root.Has("seams")) {
    SH_ASSIGN_OR_RETURN(YamlNode p, root.Child("seams"));
    SeamExtractConfig& e = c.seams;
    SH_ASSIGN_OR_RETURN(c.seams_enabled, p.Boolean("enabled", c.seams_enabled));
    SH_ASSIGN_OR_RETURN(e.butt, p.Boolean("butt", e.butt));
    SH_ASSIGN_OR_RETURN(e.gapless, p.Boolean("gapless", e.gapless));
    SH_ASSIGN_OR_RETURN(e.spacing_mm, p.Number("spacing_mm", e.spacing_mm));
    SH_ASSIGN_OR_RETURN(e.min_length_mm, p.Number("min_length_mm", e.min_length_mm));
    SH_ASSIGN_OR_RETURN(e.features.min_width_px, p.Number("min_gap_px", e.features.min_width_px));
    SH_ASSIGN_OR_RETURN(e.features.max_width_px, p.Number("max_gap_px", e.features.max_width_px));
    SH_ASSIGN_OR_RETURN(e.features.min_contrast, p.Integer("min_contrast_dn", e.features.min_contrast));
    SH_ASSIGN_OR_RETURN(e.surface.tolerance_mm, p.Number("surface_tolerance_mm", e.surface.tolerance_mm));
    SH_ASSIGN_OR_RETURN(e.curve.smoothing_mm, p.Number("smoothing_mm", e.curve.smoothing_mm));
    SH_ASSIGN_OR_RETURN(e.curve.control_spacing_mm, p.Number("control_spacing_mm", e.curve.control_spacing_mm));
    if (e.features.max_width_px >= e.features.bottom_hat.width)
      e.features.bottom_hat.width = e.features.bottom_hat.height = 2 * static_cast<int>(e.features.max_width_px) + 3;
    if (Status s = ValidateSeamExtractConfig(e); !s.ok()) return p.Error(nullptr, s.message());
  }
  if (root.Has("job")) {
    SH_ASSIGN_OR_RETURN(YamlNode p, root.Child("job"));
    FitUpConfig& f = c.fit_up;
    if (p.Has("taught_seam")) {
      SH_ASSIGN_OR_RETURN(std::string file, p.String("taught_seam"));
      // Relative to the folder of the scan configuration.
      if (!file.empty() && file[0] != '/') {
        const std::size_t slash = path.find_last_of('/');
        if (slash != std::string::npos) file = path.substr(0, slash + 1) + file;
      }
      Result<std::vector<Eigen::Vector3d>> taught = LoadSeamPoints(file);
      if (!taught.ok()) return p.Error("taught_seam", taught.status().message());
      std::shared_ptr<Eigen::Vector3d[]> pts(new Eigen::Vector3d[taught.value().size()]);
      std::copy(taught.value().begin(), taught.value().end(), pts.get());
      f.taught_mm = pts;
      f.taught_points = static_cast<int>(taught.value().size());
      f.taught_file = file;
    }
    if (p.Has("gap_mm")) {
      SH_ASSIGN_OR_RETURN(std::vector<double> g, p.Numbers("gap_mm", 2));
      if (!(g[0] >= 0 && g[1] > g[0])) return p.Error("gap_mm", "must be [min, max] with 0 <= min < max");
      f.min_gap_mm = g[0];
      f.max_gap_mm = g[1];
    }
    SH_ASSIGN_OR_RETURN(f.max_mismatch_mm, p.Number("max_mismatch_mm", f.max_mismatch_mm));
    SH_ASSIGN_OR_RETURN(f.max_deviation_mm, p.Number("max_deviation_mm", f.max_deviation_mm));
    if (!(f.max_mismatch_mm >= 0)) return p.Error("max_mismatch_mm", "must not be negative");
    if (!(f.max_deviation_mm > 0)) return p.Error("max_deviation_mm", "must be positive");
  }
  if (root.Has("rectify")) {
    SH_ASSIGN_OR_RETURN(YamlNode p, root.Child("rectify"));
    SH_ASSIGN_OR_RETURN(c.rectify_alpha, p.Number("alpha", c.rectify_alpha));
    if (c.rectify_alpha < -1 || c.rectify_alpha > 1) return p.Error("alpha", "must be -1 or within 0..1");
  }
  return c;
}

Result<StereoCalibration> LoadCalibration(const std::string& path) {
  SH_ASSIGN_OR_RETURN(YamlFile file, YamlFile::Load(path));
  const YamlNode root = file.root();
  StereoCalibration c;
  SH_ASSIGN_OR_RETURN(c.width, root.Integer("image_width"));
  SH_ASSIGN_OR_RETURN(c.height, root.Integer("image_height"));
  if (c.width < 16 || c.height < 16 || c.width > limits::kMaxImageWidth || c.height > limits::kMaxImageHeight)
    return root.Error("image_width", "gives an image size outside 16..2048 px");
  CameraModel* cams[2] = {&c.left, &c.right};
  const char* mk[2] = {"M1", "M2"};
  const char* dk[2] = {"D1", "D2"};
  for (int i = 0; i < 2; ++i) {
    SH_ASSIGN_OR_RETURN(Eigen::MatrixXd M, root.Matrix(mk[i], 3, 3));
    if (M(0, 0) <= 0 || M(1, 1) <= 0 || M(2, 2) != 1.0)
      return root.Error(mk[i], "is not a camera matrix (fx, fy > 0, last row 0 0 1)");
    CameraModel& m = *cams[i];
    m.width = c.width;
    m.height = c.height;
    m.fx = M(0, 0);
    m.fy = M(1, 1);
    m.cx = M(0, 2);
    m.cy = M(1, 2);
    // D may be 1x4, 1x5, 5x1 ...: accept 5 coefficients in any vector shape.
    SH_ASSIGN_OR_RETURN(YamlNode dn, root.Child(dk[i]));
    SH_ASSIGN_OR_RETURN(int rows, dn.Integer("rows"));
    SH_ASSIGN_OR_RETURN(int cols, dn.Integer("cols"));
    if (rows * cols < 4 || rows * cols > 14 || (rows != 1 && cols != 1))
      return root.Error(dk[i], "must be a vector of 4, 5 or more distortion coefficients");
    SH_ASSIGN_OR_RETURN(std::vector<double> d, dn.Numbers("data", rows * cols));
    if (rows * cols > 5) {
      for (int k = 5; k < rows * cols; ++k)
        if (d[k] != 0) return root.Error(dk[i], "uses rational/prism terms, which are not supported");
    }
    m.k1 = d[0];
    m.k2 = d[1];
    m.p1 = d[2];
    m.p2 = d[3];
    m.k3 = rows * cols >= 5 ? d[4] : 0;
  }
  SH_ASSIGN_OR_RETURN(Eigen::MatrixXd R, root.Matrix("R", 3, 3));
  if (!IsRotation(R)) return root.Error("R", "is not a rotation matrix");
  c.R = R;
  SH_ASSIGN_OR_RETURN(Eigen::MatrixXd T, root.Matrix("T", 3, 1));
  c.T = T;
  if (c.T.norm() < 1.0) return root.Error("T", "is shorter than 1 mm: T must be in mm");
  if (root.Has("T_robot_cam")) {
    SH_ASSIGN_OR_RETURN(c.robot_from_cam, ReadRigid(root, "T_robot_cam"));
  }
  if (root.Has("T_flange_cam")) {
    SH_ASSIGN_OR_RETURN(c.flange_from_cam, ReadRigid(root, "T_flange_cam"));
    c.has_flange_from_cam = true;
  }
  return c;
}

}  // namespace seamhead::fw
