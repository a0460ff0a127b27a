#include "firmware/targets/sim/sim_files.h"

#include <algorithm>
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

// The optional `extra_dist:` of a camera: the true lens's terms beyond the 5-coefficient model.
Result<sim::ExtraDistortion> ReadExtraDistortion(const YamlNode& cam) {
  sim::ExtraDistortion e;
  if (!cam.Has("extra_dist")) return e;
  SH_ASSIGN_OR_RETURN(YamlNode n, cam.Child("extra_dist"));
  if (!n.IsMap()) return n.Error(nullptr, "must be a mapping of k4, s1, s2, s3, s4");
  SH_ASSIGN_OR_RETURN(e.k4, n.Number("k4", 0.0));
  SH_ASSIGN_OR_RETURN(e.s1, n.Number("s1", 0.0));
  SH_ASSIGN_OR_RETURN(e.s2, n.Number("s2", 0.0));
  SH_ASSIGN_OR_RETURN(e.s3, n.Number("s3", 0.0));
  SH_ASSIGN_OR_RETURN(e.s4, n.Number("s4", 0.0));
  return e;
}

// `focus_mm` and `defocus_px_mm` of the projector or the camera (radiometry).
Result<sim::Defocus> ReadDefocus(const YamlNode& n) {
  sim::Defocus d;
  SH_ASSIGN_OR_RETURN(d.defocus_px_mm, n.Number("defocus_px_mm", 0.0));
  SH_ASSIGN_OR_RETURN(d.focus_mm, n.Number("focus_mm", 0.0));
  if (d.defocus_px_mm < 0) return n.Error("defocus_px_mm", "must not be negative");
  if (d.on() && !(d.focus_mm > 0)) return n.Error("focus_mm", "must be positive when defocus_px_mm is set");
  return d;
}

// The optional top-level `environment:` of a scene (sim::Environment).
Result<sim::Environment> ReadEnvironment(const YamlNode& root) {
  sim::Environment e;
  if (!root.Has("environment")) return e;
  SH_ASSIGN_OR_RETURN(YamlNode n, root.Child("environment"));
  if (!n.IsMap()) return n.Error(nullptr, "must be a mapping of ambient, glow");
  if (n.Has("ambient")) {
    SH_ASSIGN_OR_RETURN(e.ambient, n.Number("ambient"));
    if (!(*e.ambient >= 0)) return n.Error("ambient", "must not be negative");
  }
  if (n.Has("glow")) {
    SH_ASSIGN_OR_RETURN(YamlNode g, n.Child("glow"));
    SH_ASSIGN_OR_RETURN(std::vector<double> p, g.Numbers("position_mm", 3));
    SH_ASSIGN_OR_RETURN(e.glow_power, g.Number("power"));
    if (!(e.glow_power >= 0)) return g.Error("power", "must not be negative");
    e.glow = true;
    e.glow_position_mm = Eigen::Vector3d(p[0], p[1], p[2]);
  }
  return e;
}

// The optional top-level `interreflection:` of a scene (sim::Interreflection).
Result<sim::Interreflection> ReadInterreflection(const YamlNode& root) {
  sim::Interreflection r;
  if (!root.Has("interreflection")) return r;
  SH_ASSIGN_OR_RETURN(YamlNode n, root.Child("interreflection"));
  if (!n.IsMap()) return n.Error(nullptr, "must be a mapping of diffuse_samples, glossy_samples, seed");
  SH_ASSIGN_OR_RETURN(r.diffuse_samples, n.Integer("diffuse_samples", 0));
  SH_ASSIGN_OR_RETURN(r.glossy_samples, n.Integer("glossy_samples", 0));
  SH_ASSIGN_OR_RETURN(int seed, n.Integer("seed", 1));
  if (r.diffuse_samples < 0 || r.diffuse_samples > sim::Interreflection::kMaxDiffuseSamples)
    return n.Error("diffuse_samples",
                   ("must be within 0.." + std::to_string(sim::Interreflection::kMaxDiffuseSamples)).c_str());
  if (r.glossy_samples < 0 || r.glossy_samples > sim::Interreflection::kMaxGlossySamples)
    return n.Error("glossy_samples",
                   ("must be within 0.." + std::to_string(sim::Interreflection::kMaxGlossySamples)).c_str());
  r.seed = static_cast<unsigned>(seed);
  return r;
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

// The optional `gap:` of a plane or cylinder (sim::Gap).
Result<sim::Gap> ReadGap(const YamlNode& obj, sim::Primitive::Type type, const sim::Primitive& prim) {
  sim::Gap g;
  if (!obj.Has("gap")) return g;
  SH_ASSIGN_OR_RETURN(YamlNode n, obj.Child("gap"));
  if (!n.IsMap()) return n.Error(nullptr, "must be a mapping of gap keys");
  if (type == sim::Primitive::Type::kBox)
    return obj.Error("gap", "is given for a box; only planes and cylinders have gaps");
  g.enabled = true;
  if (n.Has("width_mm")) {
    if (n.Has("width_start_mm") || n.Has("width_end_mm"))
      return n.Error("width_mm", "and width_start_mm/width_end_mm exclude each other");
    SH_ASSIGN_OR_RETURN(g.width_start_mm, n.Number("width_mm"));
    g.width_end_mm = g.width_start_mm;
  } else {
    SH_ASSIGN_OR_RETURN(g.width_start_mm, n.Number("width_start_mm"));
    SH_ASSIGN_OR_RETURN(g.width_end_mm, n.Number("width_end_mm", g.width_start_mm));
  }
  if (g.width_start_mm <= 0 || g.width_start_mm > 20)
    return n.Error(n.Has("width_mm") ? "width_mm" : "width_start_mm", "must be within (0, 20] mm");
  if (g.width_end_mm <= 0 || g.width_end_mm > 20) return n.Error("width_end_mm", "must be within (0, 20] mm");
  if (type == sim::Primitive::Type::kCylinder) {
    if (n.Has("width_end_mm"))
      return n.Error("width_end_mm", "is for planes; a cylinder's ring has one width");
    for (const char* k : {"offset_mm", "amplitude_mm", "period_mm", "phase_deg"})
      if (n.Has(k)) return n.Error(k, "is for planes; a cylinder's ring takes z_mm and width_mm");
    SH_ASSIGN_OR_RETURN(g.z_mm, n.Number("z_mm", 0.0));
    if (std::abs(g.z_mm) + 0.5 * g.width_start_mm >= 0.5 * prim.size.z())
      return n.Error("z_mm", "puts the ring outside the cylinder's length");
    return g;
  }
  if (n.Has("z_mm"))
    return n.Error("z_mm", "is for cylinders; a plane's gap takes offset_mm, amplitude_mm, period_mm");
  if (prim.size.x() <= 0 || prim.size.y() <= 0) return obj.Error("gap", "needs a bounded plane (size_mm)");
  SH_ASSIGN_OR_RETURN(g.offset_mm, n.Number("offset_mm", 0.0));
  SH_ASSIGN_OR_RETURN(g.amplitude_mm, n.Number("amplitude_mm", 0.0));
  SH_ASSIGN_OR_RETURN(double phase_deg, n.Number("phase_deg", 0.0));
  g.phase_rad = phase_deg * M_PI / 180.0;
  if (g.amplitude_mm < 0) return n.Error("amplitude_mm", "must not be negative");
  if (std::abs(g.offset_mm) + g.amplitude_mm >= 0.5 * prim.size.x())
    return n.Error("amplitude_mm", "and offset_mm put the gap outside the plane");
  if (g.amplitude_mm > 0) {
    SH_ASSIGN_OR_RETURN(g.period_mm, n.Number("period_mm"));
    if (g.period_mm <= 0) return n.Error("period_mm", "must be positive");
    const double k = 2 * M_PI / g.period_mm;
    if (g.amplitude_mm * k * k * (0.5 * std::max(g.width_start_mm, g.width_end_mm) + 2.0) > 0.5)
      return n.Error("period_mm", "bends the gap curve tighter than its width allows");
  }
  return g;
}

// One entry of the top-level `seams:` list (sim::SeamTruth).
Result<sim::SeamTruth> ReadSeam(const YamlNode& n, const sim::Scene& scene) {
  sim::SeamTruth s;
  SH_ASSIGN_OR_RETURN(std::string type, n.String("type"));
  if (type == "butt") {
    s.type = sim::SeamTruth::Type::kButt;
  } else if (type == "fillet") {
    s.type = sim::SeamTruth::Type::kFillet;
  } else if (type == "lap") {
    s.type = sim::SeamTruth::Type::kLap;
  } else if (type == "saddle") {
    s.type = sim::SeamTruth::Type::kSaddle;
  } else {
    return n.Error("type", ("is '" + type + "', must be butt, fillet, lap or saddle").c_str());
  }
  const int sources = n.Has("gap_of") + n.Has("line") + n.Has("intersection");
  if (sources != 1) return n.Error(nullptr, "needs exactly one of gap_of, line, intersection");
  const auto object = [&](const char* key, double v) -> Result<int> {
    if (v != std::floor(v) || v < 0 || v >= scene.size())
      return n.Error(key, "must name an object: an index into objects (from 0)");
    return static_cast<int>(v);
  };
  if (n.Has("gap_of")) {
    s.source = sim::SeamTruth::Source::kGapOf;
    SH_ASSIGN_OR_RETURN(double v, n.Number("gap_of"));
    SH_ASSIGN_OR_RETURN(s.object, object("gap_of", v));
    if (!scene.object(s.object).gap.enabled) return n.Error("gap_of", "names an object without a gap");
  } else if (n.Has("line")) {
    s.source = sim::SeamTruth::Source::kLine;
    SH_ASSIGN_OR_RETURN(YamlNode l, n.Child("line"));
    SH_ASSIGN_OR_RETURN(std::vector<double> a, l.Numbers("from_mm", 3));
    SH_ASSIGN_OR_RETURN(std::vector<double> b, l.Numbers("to_mm", 3));
    s.from_mm = Eigen::Vector3d(a[0], a[1], a[2]);
    s.to_mm = Eigen::Vector3d(b[0], b[1], b[2]);
    if ((s.to_mm - s.from_mm).norm() < 1.0) return l.Error("to_mm", "must lie at least 1 mm from from_mm");
  } else {
    s.source = sim::SeamTruth::Source::kIntersection;
    SH_ASSIGN_OR_RETURN(std::vector<double> ij, n.Numbers("intersection", 2));
    SH_ASSIGN_OR_RETURN(s.object, object("intersection", ij[0]));
    SH_ASSIGN_OR_RETURN(s.other, object("intersection", ij[1]));
    if (s.object == s.other || scene.object(s.object).type != sim::Primitive::Type::kCylinder ||
        scene.object(s.other).type != sim::Primitive::Type::kCylinder)
      return n.Error("intersection", "must name two different cylinders");
  }
  return s;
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
  SH_ASSIGN_OR_RETURN(rig.left_extra, ReadExtraDistortion(l));
  SH_ASSIGN_OR_RETURN(rig.right_extra, ReadExtraDistortion(r));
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
  SH_ASSIGN_OR_RETURN(pm.defocus, ReadDefocus(p));
  if (!(pm.gamma > 0)) return p.Error("gamma", "must be positive");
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
    SH_ASSIGN_OR_RETURN(rd.defocus, ReadDefocus(n));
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
  // The whole workpiece moved (a scene placed elsewhere, e.g. the same part clamped with an offset):
  // every object's pose and every true seam are mapped by it.
  Eigen::Isometry3d moved = Eigen::Isometry3d::Identity();
  if (root.Has("transform")) {
    SH_ASSIGN_OR_RETURN(YamlNode t, root.Child("transform"));
    SH_ASSIGN_OR_RETURN(moved, t.Pose());
  }
  sim::Scene scene;
  for (int i = 0; i < objects.size(); ++i) {
    const YamlNode o = objects.At(i);
    sim::Primitive prim;
    SH_ASSIGN_OR_RETURN(std::string type, o.String("type"));
    SH_ASSIGN_OR_RETURN(prim.pose, o.Pose());
    prim.pose = moved * prim.pose;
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
    SH_ASSIGN_OR_RETURN(prim.gap, ReadGap(o, prim.type, prim));
    SH_TRY(scene.Add(prim).WithContext("%s: ", path.c_str()));
  }
  if (root.Has("seams")) {  // the true weld seams, for the ground-truth report
    SH_ASSIGN_OR_RETURN(YamlNode seams, root.Child("seams"));
    if (!seams.IsSequence()) return seams.Error(nullptr, "must be a list of seams");
    if (seams.size() > sim::Scene::kMaxSeams)
      return seams.Error(nullptr,
                         ("has more than " + std::to_string(sim::Scene::kMaxSeams) + " seams").c_str());
    for (int i = 0; i < seams.size(); ++i) {
      SH_ASSIGN_OR_RETURN(sim::SeamTruth s, ReadSeam(seams.At(i), scene));
      s.from_mm = moved * s.from_mm;
      s.to_mm = moved * s.to_mm;
      SH_TRY(scene.AddSeam(s).WithContext("%s: ", path.c_str()));
    }
  }
  SH_ASSIGN_OR_RETURN(const sim::Environment environment, ReadEnvironment(root));
  SH_TRY(scene.SetEnvironment(environment).WithContext("%s: ", path.c_str()));
  SH_ASSIGN_OR_RETURN(const sim::Interreflection interreflection, ReadInterreflection(root));
  SH_TRY(scene.SetInterreflection(interreflection).WithContext("%s: ", path.c_str()));
  return scene;
}

}  // namespace seamhead::fw
