#include "firmware/config/yaml_reader.h"

#include "algo/geometry.h"

#include <cmath>
#include <fstream>
#include <sstream>

namespace seamhead::fw {
namespace {

std::string Join(const std::string& path, const char* key) {
  return path.empty() ? std::string(key) : path + "." + key;
}

template <typename T>
bool Convert(const YAML::Node& n, T* out) {
  if (!n.IsScalar()) return false;
  try {
    *out = n.as<T>();
    return true;
  } catch (const YAML::Exception&) {
    return false;
  }
}

}  // namespace

Result<YamlFile> YamlFile::Load(const std::string& filename) {
  std::ifstream in(filename);
  if (!in) return Status::Error(Code::kNotFound, "%s: cannot open file", filename.c_str());
  std::stringstream ss;
  ss << in.rdbuf();
  std::string text = ss.str();
  // OpenCV writes a non-standard "%YAML:1.0" directive; drop it.
  if (text.rfind("%YAML:", 0) == 0) text = text.substr(text.find('\n') + 1);
  YamlFile f;
  f.name_ = filename;
  try {
    f.root_ = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    return Status::Error(Code::kInvalidArgument, "%s:%d: corrupt YAML: %s", filename.c_str(), e.mark.line + 1,
                         e.msg.c_str());
  }
  if (!f.root_.IsMap())
    return Status::Error(Code::kInvalidArgument, "%s: top level is not a mapping of keys", filename.c_str());
  return f;
}

Status YamlNode::Error(const char* key, const char* what) const {
  const std::string k = key ? Join(path_, key) : path_;
  const YAML::Node n = key && node_.IsMap() && node_[key] ? node_[key] : node_;
  const int line = n.Mark().line >= 0 ? n.Mark().line + 1 : 0;
  if (line > 0)
    return Status::Error(Code::kInvalidArgument, "%s:%d: key '%s' %s", file_->name().c_str(), line, k.c_str(),
                         what);
  return Status::Error(Code::kInvalidArgument, "%s: key '%s' %s", file_->name().c_str(), k.c_str(), what);
}

bool YamlNode::Has(const char* key) const {
  return node_.IsMap() && node_[key];
}

Result<YamlNode> YamlNode::Child(const char* key) const {
  if (!Has(key)) return Error(key, "is missing");
  return YamlNode(file_, node_[key], Join(path_, key));
}

YamlNode YamlNode::At(int i) const {
  return YamlNode(file_, node_[i], path_ + "[" + std::to_string(i) + "]");
}

Result<double> YamlNode::Number(const char* key) const {
  if (!Has(key)) return Error(key, "is missing");
  double v = 0;
  if (!Convert(node_[key], &v) || !std::isfinite(v)) return Error(key, "is not a number");
  return v;
}

Result<double> YamlNode::Number(const char* key, double fallback) const {
  if (!Has(key)) return fallback;
  return Number(key);
}

Result<int> YamlNode::Integer(const char* key) const {
  if (!Has(key)) return Error(key, "is missing");
  int v = 0;
  if (!Convert(node_[key], &v)) return Error(key, "is not an integer");
  return v;
}

Result<int> YamlNode::Integer(const char* key, int fallback) const {
  if (!Has(key)) return fallback;
  return Integer(key);
}

Result<bool> YamlNode::Boolean(const char* key, bool fallback) const {
  if (!Has(key)) return fallback;
  bool v = false;
  if (!Convert(node_[key], &v)) return Error(key, "is not true/false");
  return v;
}

Result<std::string> YamlNode::String(const char* key) const {
  if (!Has(key)) return Error(key, "is missing");
  std::string v;
  if (!Convert(node_[key], &v)) return Error(key, "is not a string");
  return v;
}

Result<std::string> YamlNode::AsString() const {
  std::string v;
  if (!node_.IsScalar() || !Convert(node_, &v)) return Error(nullptr, "is not a string");
  return v;
}

Result<std::vector<double>> YamlNode::Numbers(const char* key, int n) const {
  if (!Has(key)) return Error(key, "is missing");
  const YAML::Node s = node_[key];
  if (!s.IsSequence() || static_cast<int>(s.size()) != n) {
    char what[64];
    std::snprintf(what, sizeof what, "must be a list of %d numbers", n);
    return Error(key, what);
  }
  std::vector<double> out(n);
  for (int i = 0; i < n; ++i)
    if (!Convert(s[i], &out[i]) || !std::isfinite(out[i]))
      return Error(key, "has an entry that is not a number");
  return out;
}

Result<Eigen::MatrixXd> YamlNode::Matrix(const char* key, int rows, int cols) const {
  SH_ASSIGN_OR_RETURN(YamlNode m, Child(key));
  SH_ASSIGN_OR_RETURN(int r, m.Integer("rows"));
  SH_ASSIGN_OR_RETURN(int c, m.Integer("cols"));
  if (r != rows || c != cols) {
    char what[96];
    std::snprintf(what, sizeof what, "is %dx%d, expected %dx%d", r, c, rows, cols);
    return Error(key, what);
  }
  SH_ASSIGN_OR_RETURN(std::vector<double> data, m.Numbers("data", rows * cols));
  Eigen::MatrixXd out(rows, cols);
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) out(i, j) = data[i * cols + j];
  return out;
}

Result<Eigen::Isometry3d> YamlNode::Pose() const {
  SH_ASSIGN_OR_RETURN(std::vector<double> p, Numbers("position_mm", 3));
  std::vector<double> r = {0, 0, 0};
  if (Has("rotation_deg")) {
    SH_ASSIGN_OR_RETURN(r, Numbers("rotation_deg", 3));
  }
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = RotationFromRpyDeg(r[0], r[1], r[2]);
  T.translation() = Eigen::Vector3d(p[0], p[1], p[2]);
  return T;
}

}  // namespace seamhead::fw
