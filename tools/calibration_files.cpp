#include "tools/calibration_files.h"

#include <cstdio>
#include <fstream>

#include "config/limits.h"
#include "firmware/config/yaml_reader.h"

namespace seamhead::tools {
namespace {

void WriteMatrix(std::FILE* f, const char* name, const Eigen::MatrixXd& m) {
  std::fprintf(f, "%s: !!opencv-matrix\n   rows: %d\n   cols: %d\n   dt: d\n   data: [ ", name,
               static_cast<int>(m.rows()), static_cast<int>(m.cols()));
  for (int i = 0; i < m.rows(); ++i)
    for (int j = 0; j < m.cols(); ++j)
      std::fprintf(f, "%.17g%s", m(i, j), (i == m.rows() - 1 && j == m.cols() - 1) ? " ]\n" : ", ");
}

Result<hal::Illumination> ParseRole(const fw::YamlNode& frame) {
  SH_ASSIGN_OR_RETURN(std::string role, frame.String("role"));
  if (role == "pattern") return hal::Illumination::kPattern;
  if (role == "uniform") return hal::Illumination::kUniform;
  if (role == "dark") return hal::Illumination::kDark;
  return frame.Error("role", ("is '" + role + "', must be pattern, uniform or dark").c_str());
}

}  // namespace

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
  SH_ASSIGN_OR_RETURN(fw::YamlFile file, fw::YamlFile::Load(path));
  const fw::YamlNode root = file.root();
  CaptureManifest m;
  SH_ASSIGN_OR_RETURN(fw::YamlNode frames, root.Child("frames"));
  if (!frames.IsSequence() || frames.size() == 0) return frames.Error(nullptr, "must be a non-empty list");
  if (frames.size() > limits::kMaxFramesPerScan)
    return frames.Error(nullptr, "has more frames than a scan holds (36)");
  for (int i = 0; i < frames.size(); ++i) {
    const fw::YamlNode fr = frames.At(i);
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
    out << "  - {left: " << f.left << ", right: " << f.right << ", role: " << hal::IlluminationName(f.role) << "}\n";
  out.close();
  if (!out) return Status::Error(Code::kDataLoss, "%s: write failed", path.c_str());
  return Status::Ok();
}

}  // namespace seamhead::tools
