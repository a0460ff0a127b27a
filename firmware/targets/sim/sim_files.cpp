#include "firmware/targets/sim/sim_files.h"

#include <cmath>

#include "algo/geometry.h"
#include "config/limits.h"
#include "firmware/config/yaml_reader.h"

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
    rig.head_from_right.linear() = rig.head_from_right.linear() * RotationFromRpyDeg(e[0], e[1], e[2]);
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

}  // namespace seamhead::fw
