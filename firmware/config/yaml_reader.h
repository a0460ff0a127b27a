// Reading YAML configuration with errors as values: every failure names the
// file, the key path and, where yaml-cpp knows it, the line. Start-up only
// (allocates); yaml-cpp's exceptions stop at this boundary.
#pragma once

#include <yaml-cpp/yaml.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "algo/core/status.h"

namespace seamhead::fw {

class YamlFile;

// A node with the file and key path it came from.
class YamlNode {
 public:
  YamlNode(const YamlFile* file, YAML::Node node, std::string path)
      : file_(file), node_(std::move(node)), path_(std::move(path)) {}

  bool Has(const char* key) const;
  Result<YamlNode> Child(const char* key) const;
  Result<double> Number(const char* key) const;
  Result<double> Number(const char* key, double fallback) const;
  Result<int> Integer(const char* key) const;
  Result<int> Integer(const char* key, int fallback) const;
  Result<bool> Boolean(const char* key, bool fallback) const;
  Result<std::string> String(const char* key) const;
  // This node itself as a string (a list item).
  Result<std::string> AsString() const;
  // A flow or block sequence of exactly n numbers.
  Result<std::vector<double>> Numbers(const char* key, int n) const;
  // OpenCV FileStorage matrix (!!opencv-matrix: rows, cols, dt, data).
  Result<Eigen::MatrixXd> Matrix(const char* key, int rows, int cols) const;
  // position_mm: [x,y,z] and rotation_deg: [rx,ry,rz] (R = Rz*Ry*Rx).
  Result<Eigen::Isometry3d> Pose() const;

  bool IsSequence() const { return node_.IsSequence(); }
  bool IsMap() const { return node_.IsMap(); }
  int size() const { return static_cast<int>(node_.size()); }
  YamlNode At(int i) const;
  const std::string& path() const { return path_; }
  Status Error(const char* key, const char* what) const;

 private:
  const YamlFile* file_;
  YAML::Node node_;
  std::string path_;
};

class YamlFile {
 public:
  // kNotFound if missing, kInvalidArgument with file:line if not valid YAML.
  static Result<YamlFile> Load(const std::string& filename);
  YamlNode root() const { return YamlNode(this, root_, ""); }
  const std::string& name() const { return name_; }

 private:
  std::string name_;
  YAML::Node root_;
};

}  // namespace seamhead::fw
