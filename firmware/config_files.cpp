#include "firmware/config_files.h"

#include <cmath>
#include <cstdio>
#include <fstream>

#include "firmware/yaml_reader.h"

namespace seamhead::fw {
namespace {

Result<CameraModel> ReadCamera(const YamlNode& n, int width, int height) {
  CameraModel c;
  c.width = width;
  c.height = height;
  SH_ASSIGN_OR_RETURN(c.fx, n.Number("fx"));
  SH_ASSIGN_OR_RETURN(c.fy, n.Number("fy"));
  SH_ASSIGN_OR_RETURN(c.cx, n.Number("cx"));
  SH_ASSIGN_OR_RETURN(c.cy, n.Number("cy"));
  if (c.fx <= 0 || c.fy <= 0) return n.Error("fx", "must be positive");
  if (n.Has("dist")) {
    SH_ASSIGN_OR_RETURN(std::vector<double> d, n.Numbers("dist", 5));
    c.k1 = d[0];
    c.k2 = d[1];
    c.p1 = d[2];
    c.p2 = d[3];
    c.k3 = d[4];
  }
  return c;
}

Result<sim::Material> ReadMaterial(const YamlNode& obj) {
  sim::Material m;
  if (!obj.Has("material")) return m;
  SH_ASSIGN_OR_RETURN(YamlNode n, obj.Child("material"));
  SH_ASSIGN_OR_RETURN(m.albedo, n.Number("albedo", m.albedo));
  SH_ASSIGN_OR_RETURN(m.specular, n.Number("specular", m.specular));
  SH_ASSIGN_OR_RETURN(m.shininess, n.Number("shininess", m.shininess));
  if (m.albedo < 0 || m.albedo > 1) return n.Error("albedo", "must be within 0..1");
  if (m.specular < 0 || m.specular > 1) return n.Error("specular", "must be within 0..1");
  if (m.shininess < 1) return n.Error("shininess", "must be at least 1");
  SH_ASSIGN_OR_RETURN(m.checker_mm, n.Number("checker_mm", 0.0));
  SH_ASSIGN_OR_RETURN(m.checker_cols, n.Integer("checker_cols", 0));
  SH_ASSIGN_OR_RETURN(m.checker_rows, n.Integer("checker_rows", 0));
  SH_ASSIGN_OR_RETURN(m.dark_albedo, n.Number("dark_albedo", m.dark_albedo));
  if (m.checker_mm < 0 || m.checker_cols < 0 || m.checker_rows < 0)
    return n.Error("checker_mm", "and checker_cols/rows must not be negative");
  return m;
}

bool IsRotation(const Eigen::Matrix3d& R) {
  return (R * R.transpose() - Eigen::Matrix3d::Identity()).norm() <= 1e-6 && R.determinant() > 0;
}

// A 4x4 rigid transform: rotation block, translation, last row 0 0 0 1.
Result<Eigen::Matrix4d> ReadRigid(const YamlNode& root, const char* key) {
  SH_ASSIGN_OR_RETURN(Eigen::MatrixXd X, root.Matrix(key, 4, 4));
  if (!IsRotation(X.topLeftCorner<3, 3>()) || X(3, 0) != 0 || X(3, 1) != 0 || X(3, 2) != 0 || X(3, 3) != 1)
    return root.Error(key, "is not a rigid transform (rotation + translation, last row 0 0 0 1)");
  return Eigen::Matrix4d(X);
}

void WriteMatrix(std::FILE* f, const char* name, const Eigen::MatrixXd& m) {
  std::fprintf(f, "%s: !!opencv-matrix\n   rows: %d\n   cols: %d\n   dt: d\n   data: [ ", name,
               static_cast<int>(m.rows()), static_cast<int>(m.cols()));
  for (int i = 0; i < m.rows(); ++i)
    for (int j = 0; j < m.cols(); ++j)
      std::fprintf(f, "%.17g%s", m(i, j), (i == m.rows() - 1 && j == m.cols() - 1) ? " ]\n" : ", ");
}

Result<hal::Illumination> ParseRole(const YamlNode& frame) {
  SH_ASSIGN_OR_RETURN(std::string role, frame.String("role"));
  if (role == "pattern") return hal::Illumination::kPattern;
  if (role == "uniform") return hal::Illumination::kUniform;
  if (role == "dark") return hal::Illumination::kDark;
  return frame.Error("role", ("is '" + role + "', must be pattern, uniform or dark").c_str());
}

}  // namespace

Result<sim::RigConfig> LoadRig(const std::string& path) {
  SH_ASSIGN_OR_RETURN(YamlFile file, YamlFile::Load(path));
  const YamlNode root = file.root();
  sim::RigConfig rig;
  SH_ASSIGN_OR_RETURN(YamlNode cams, root.Child("cameras"));
  SH_ASSIGN_OR_RETURN(int w, cams.Integer("width"));
  SH_ASSIGN_OR_RETURN(int h, cams.Integer("height"));
  if (w < 64 || h < 64 || w > limits::kMaxImageWidth || h > limits::kMaxImageHeight)
    return cams.Error("width", "gives an image size outside 64..2048 px");
  SH_ASSIGN_OR_RETURN(YamlNode l, cams.Child("left"));
  SH_ASSIGN_OR_RETURN(YamlNode r, cams.Child("right"));
  SH_ASSIGN_OR_RETURN(rig.left, ReadCamera(l, w, h));
  SH_ASSIGN_OR_RETURN(rig.right, ReadCamera(r, w, h));
  SH_ASSIGN_OR_RETURN(double baseline, cams.Number("baseline_mm"));
  SH_ASSIGN_OR_RETURN(double verge, cams.Number("vergence_deg", 0.0));
  if (baseline <= 0) return cams.Error("baseline_mm", "must be positive");
  const double half = 0.5 * verge * M_PI / 180.0;
  rig.head_from_left.translation() = Eigen::Vector3d(-0.5 * baseline, 0, 0);
  rig.head_from_left.linear() = Eigen::AngleAxisd(half, Eigen::Vector3d::UnitY()).toRotationMatrix();
  rig.head_from_right.translation() = Eigen::Vector3d(0.5 * baseline, 0, 0);
  rig.head_from_right.linear() = Eigen::AngleAxisd(-half, Eigen::Vector3d::UnitY()).toRotationMatrix();
  if (cams.Has("right_extra_rotation_deg")) {  // assembly tolerance of the right camera
    SH_ASSIGN_OR_RETURN(std::vector<double> e, cams.Numbers("right_extra_rotation_deg", 3));
    const double k = M_PI / 180.0;
    rig.head_from_right.linear() =
        rig.head_from_right.linear() * (Eigen::AngleAxisd(e[2] * k, Eigen::Vector3d::UnitZ()) *
                                        Eigen::AngleAxisd(e[1] * k, Eigen::Vector3d::UnitY()) *
                                        Eigen::AngleAxisd(e[0] * k, Eigen::Vector3d::UnitX()))
                                           .toRotationMatrix();
  }

  SH_ASSIGN_OR_RETURN(YamlNode p, root.Child("projector"));
  sim::ProjectorModel& pm = rig.projector;
  SH_ASSIGN_OR_RETURN(pm.width, p.Integer("width"));
  SH_ASSIGN_OR_RETURN(pm.height, p.Integer("height"));
  SH_ASSIGN_OR_RETURN(pm.fx, p.Number("fx"));
  SH_ASSIGN_OR_RETURN(pm.fy, p.Number("fy"));
  SH_ASSIGN_OR_RETURN(pm.cx, p.Number("cx"));
  SH_ASSIGN_OR_RETURN(pm.cy, p.Number("cy"));
  SH_ASSIGN_OR_RETURN(pm.gamma, p.Number("gamma", pm.gamma));
  SH_ASSIGN_OR_RETURN(pm.blur_sigma_px, p.Number("blur_sigma_px", pm.blur_sigma_px));
  SH_ASSIGN_OR_RETURN(pm.black_level, p.Number("black_level", pm.black_level));
  if (pm.width < 16 || pm.height < 16 || pm.width > limits::kMaxProjectorWidth ||
      pm.height > limits::kMaxProjectorHeight)
    return p.Error("width", "gives a projector size outside 16..4096 px");
  SH_ASSIGN_OR_RETURN(rig.head_from_projector, p.Pose());

  if (root.Has("radiometry")) {
    SH_ASSIGN_OR_RETURN(YamlNode n, root.Child("radiometry"));
    sim::Radiometry& rd = rig.radiometry;
    SH_ASSIGN_OR_RETURN(rd.gain_dn, n.Number("gain_dn", rd.gain_dn));
    SH_ASSIGN_OR_RETURN(rd.reference_mm, n.Number("reference_mm", rd.reference_mm));
    SH_ASSIGN_OR_RETURN(rd.ambient, n.Number("ambient", rd.ambient));
    SH_ASSIGN_OR_RETURN(rd.dark_dn, n.Number("dark_dn", rd.dark_dn));
    SH_ASSIGN_OR_RETURN(rd.read_noise_dn, n.Number("read_noise_dn", rd.read_noise_dn));
    SH_ASSIGN_OR_RETURN(rd.electrons_per_dn, n.Number("electrons_per_dn", rd.electrons_per_dn));
    SH_ASSIGN_OR_RETURN(rd.blur_sigma_px, n.Number("blur_sigma_px", rd.blur_sigma_px));
    SH_ASSIGN_OR_RETURN(rd.frame_period_ms, n.Number("frame_period_ms", rd.frame_period_ms));
    if (rd.electrons_per_dn <= 0) return n.Error("electrons_per_dn", "must be positive");
  }
  SH_ASSIGN_OR_RETURN(YamlNode mount, root.Child("mount"));
  SH_ASSIGN_OR_RETURN(rig.robot_from_head, mount.Pose());
  if (root.Has("tool_mount")) {  // the head on a robot flange: head frame in the flange frame
    SH_ASSIGN_OR_RETURN(YamlNode tool, root.Child("tool_mount"));
    SH_ASSIGN_OR_RETURN(rig.flange_from_head, tool.Pose());
  }
  SH_ASSIGN_OR_RETURN(int seed, root.Integer("noise_seed", 1));
  rig.noise_seed = static_cast<unsigned>(seed);
  return rig;
}

Result<sim::Scene> LoadScene(const std::string& path) {
  SH_ASSIGN_OR_RETURN(YamlFile file, YamlFile::Load(path));
  const YamlNode root = file.root();
  SH_ASSIGN_OR_RETURN(YamlNode objects, root.Child("objects"));
  if (!objects.IsSequence() || objects.size() == 0)
    return objects.Error(nullptr, "must be a non-empty list of objects");
  sim::Scene scene;
  for (int i = 0; i < objects.size(); ++i) {
    const YamlNode o = objects.At(i);
    sim::Primitive prim;
    SH_ASSIGN_OR_RETURN(std::string type, o.String("type"));
    SH_ASSIGN_OR_RETURN(prim.pose, o.Pose());
    SH_ASSIGN_OR_RETURN(prim.material, ReadMaterial(o));
    if (prim.material.checker_mm > 0 && type != "plane")
      return o.Error("material", "has a checker, which only planes can carry");
    if (type == "plane") {
      prim.type = sim::Primitive::Type::kPlane;
      if (o.Has("size_mm")) {
        SH_ASSIGN_OR_RETURN(std::vector<double> s, o.Numbers("size_mm", 2));
        prim.size = Eigen::Vector3d(s[0], s[1], 0);
      }
    } else if (type == "box") {
      prim.type = sim::Primitive::Type::kBox;
      SH_ASSIGN_OR_RETURN(std::vector<double> s, o.Numbers("size_mm", 3));
      prim.size = Eigen::Vector3d(s[0], s[1], s[2]);
      if (prim.size.minCoeff() <= 0) return o.Error("size_mm", "must be positive");
    } else if (type == "cylinder") {
      prim.type = sim::Primitive::Type::kCylinder;
      SH_ASSIGN_OR_RETURN(double r, o.Number("radius_mm"));
      SH_ASSIGN_OR_RETURN(double len, o.Number("length_mm"));
      if (r <= 0 || len <= 0) return o.Error("radius_mm", "and length_mm must be positive");
      prim.size = Eigen::Vector3d(r, r, len);
    } else {
      return o.Error("type", ("is '" + type + "', must be plane, box or cylinder").c_str());
    }
    SH_TRY(scene.Add(prim).WithContext("%s: ", path.c_str()));
  }
  return scene;
}

Result<ScanConfig> LoadScanConfig(const std::string& path) {
  SH_ASSIGN_OR_RETURN(YamlFile file, YamlFile::Load(path));
  const YamlNode root = file.root();
  ScanConfig c;
  if (root.Has("patterns")) {
    SH_ASSIGN_OR_RETURN(YamlNode p, root.Child("patterns"));
    SH_ASSIGN_OR_RETURN(c.patterns.levels, p.Integer("levels", c.patterns.levels));
    SH_ASSIGN_OR_RETURN(c.patterns.coarsest_period_px,
                        p.Number("coarsest_period_px", c.patterns.coarsest_period_px));
    if (Status s = ValidateSawtooth(c.patterns); !s.ok()) return s.WithContext("%s: ", path.c_str());
  }
  if (root.Has("capture")) {
    SH_ASSIGN_OR_RETURN(YamlNode p, root.Child("capture"));
    SH_ASSIGN_OR_RETURN(c.capture_uniform, p.Boolean("uniform", c.capture_uniform));
    SH_ASSIGN_OR_RETURN(c.capture_dark, p.Boolean("dark", c.capture_dark));
    SH_ASSIGN_OR_RETURN(c.frame_timeout_ms, p.Integer("frame_timeout_ms", c.frame_timeout_ms));
    if (c.frame_timeout_ms <= 0) return p.Error("frame_timeout_ms", "must be positive");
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
  if (root.Has("rectify")) {
    SH_ASSIGN_OR_RETURN(YamlNode p, root.Child("rectify"));
    SH_ASSIGN_OR_RETURN(c.rectify_alpha, p.Number("alpha", c.rectify_alpha));
    if (c.rectify_alpha < -1 || c.rectify_alpha > 1) return p.Error("alpha", "must be -1 or within 0..1");
  }
  return c;
}

StereoCalibration TrueCalibration(const sim::RigConfig& rig) {
  StereoCalibration c;
  c.width = rig.left.width;
  c.height = rig.left.height;
  c.left = rig.left;
  c.right = rig.right;
  const Eigen::Isometry3d right_from_left = rig.head_from_right.inverse() * rig.head_from_left;
  c.R = right_from_left.linear();
  c.T = right_from_left.translation();
  c.robot_from_cam = (rig.robot_from_head * rig.head_from_left).matrix();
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

Status SaveCalibration(const std::string& path, const StereoCalibration& c, const Rectification* rect) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) return Status::Error(Code::kUnavailable, "%s: cannot write", path.c_str());
  std::fprintf(f, "%%YAML:1.0\n---\nimage_width: %d\nimage_height: %d\n", c.width, c.height);
  const CameraModel* cams[2] = {&c.left, &c.right};
  for (int i = 0; i < 2; ++i) {
    WriteMatrix(f, i == 0 ? "M1" : "M2", cams[i]->K());
    Eigen::MatrixXd D(1, 5);
    D << cams[i]->k1, cams[i]->k2, cams[i]->p1, cams[i]->p2, cams[i]->k3;
    WriteMatrix(f, i == 0 ? "D1" : "D2", D);
  }
  WriteMatrix(f, "R", c.R);
  WriteMatrix(f, "T", c.T);
  WriteMatrix(f, "T_robot_cam", c.robot_from_cam);
  if (c.has_flange_from_cam) WriteMatrix(f, "T_flange_cam", c.flange_from_cam);
  if (rect) {
    WriteMatrix(f, "R1", rect->R1);
    WriteMatrix(f, "R2", rect->R2);
    WriteMatrix(f, "P1", rect->P1);
    WriteMatrix(f, "P2", rect->P2);
    WriteMatrix(f, "Q", rect->Q);
  }
  const bool ok = std::fclose(f) == 0;
  return ok ? Status::Ok() : Status::Error(Code::kDataLoss, "%s: write failed", path.c_str());
}

Result<CaptureManifest> LoadCaptureManifest(const std::string& path) {
  SH_ASSIGN_OR_RETURN(YamlFile file, YamlFile::Load(path));
  const YamlNode root = file.root();
  CaptureManifest m;
  SH_ASSIGN_OR_RETURN(YamlNode frames, root.Child("frames"));
  if (!frames.IsSequence() || frames.size() == 0) return frames.Error(nullptr, "must be a non-empty list");
  if (frames.size() > limits::kMaxFramesPerScan)
    return frames.Error(nullptr, "has more frames than a scan holds (36)");
  for (int i = 0; i < frames.size(); ++i) {
    const YamlNode fr = frames.At(i);
    CaptureFrame cf;
    const bool has_l = fr.Has("left"), has_r = fr.Has("right");
    if (has_l != has_r)
      return fr.Error(nullptr, has_l
                                   ? "has a left image but no right one: left and right frame counts differ"
                                   : "has a right image but no left one: left and right frame counts differ");
    SH_ASSIGN_OR_RETURN(cf.left, fr.String("left"));
    SH_ASSIGN_OR_RETURN(cf.right, fr.String("right"));
    SH_ASSIGN_OR_RETURN(cf.role, ParseRole(fr));
    m.frames.push_back(cf);
  }
  if (root.Has("working_range_mm")) {
    SH_ASSIGN_OR_RETURN(std::vector<double> r, root.Numbers("working_range_mm", 2));
    if (!(r[0] > 0 && r[1] > r[0]))
      return root.Error("working_range_mm", "must be [near, far] with 0 < near < far");
    m.has_working_range = true;
    m.near_mm = r[0];
    m.far_mm = r[1];
  }
  return m;
}

Status SaveCaptureManifest(const std::string& path, const CaptureManifest& m) {
  std::ofstream out(path);
  if (!out) return Status::Error(Code::kUnavailable, "%s: cannot write", path.c_str());
  out << "# seamhead capture manifest, see docs/capture-format.md\n";
  if (m.has_working_range) out << "working_range_mm: [" << m.near_mm << ", " << m.far_mm << "]\n";
  out << "frames:\n";
  for (const CaptureFrame& f : m.frames)
    out << "  - {left: " << f.left << ", right: " << f.right << ", role: " << RoleName(f.role) << "}\n";
  out.close();
  if (!out) return Status::Error(Code::kDataLoss, "%s: write failed", path.c_str());
  return Status::Ok();
}

}  // namespace seamhead::fw
