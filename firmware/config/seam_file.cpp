#include "firmware/config/seam_file.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "config/limits.h"

namespace seamhead::fw {

Result<std::vector<Eigen::Vector3d>> LoadSeamPoints(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "r");
  if (!f) return Status::Error(Code::kNotFound, "%s: cannot open: %s", path.c_str(), std::strerror(errno));
  std::vector<Eigen::Vector3d> points;
  char line[512];
  int number = 0;
  Status error = Status::Ok();
  while (std::fgets(line, sizeof line, f)) {
    ++number;
    const std::size_t len = std::strlen(line);
    if (len == sizeof line - 1 && line[len - 1] != '\n') {
      error = Status::Error(Code::kInvalidArgument, "%s:%d: line longer than %d characters", path.c_str(), number,
                            static_cast<int>(sizeof line - 2));
      break;
    }
    const char* p = line;
    while (*p == ' ' || *p == '\t') ++p;
    if (*p == '#' || *p == '\n' || *p == '\r' || *p == '\0') continue;
    double v[3];
    bool ok = true;
    for (int k = 0; k < 3 && ok; ++k) {
      char* end = nullptr;
      v[k] = std::strtod(p, &end);
      ok = end != p && std::isfinite(v[k]);
      p = end;
      while (*p == ' ' || *p == '\t') ++p;
      if (k < 2) {
        if (*p != ',') ok = false;
        ++p;
      }
    }
    while (ok && (*p == ' ' || *p == '\t' || *p == '\r' || *p == '\n')) ++p;
    if (!ok || *p != '\0') {
      error = Status::Error(Code::kInvalidArgument, "%s:%d: expected three finite numbers x_mm,y_mm,z_mm",
                            path.c_str(), number);
      break;
    }
    if (static_cast<int>(points.size()) >= limits::kMaxSeamPathPoints) {
      error = Status::Error(Code::kResourceExhausted, "%s:%d: more than %d seam points", path.c_str(), number,
                            limits::kMaxSeamPathPoints);
      break;
    }
    points.emplace_back(v[0], v[1], v[2]);
  }
  if (error.ok() && std::ferror(f)) error = Status::Error(Code::kDataLoss, "%s: read failed", path.c_str());
  std::fclose(f);
  if (!error.ok()) return error;
  if (points.size() < 5)
    return Status::Error(Code::kInvalidArgument, "%s: %d seam points, need at least 5", path.c_str(),
                         static_cast<int>(points.size()));
  return points;
}

Status WriteSeamPoints(const std::string& path, const SeamSet& seams, const Seam& seam) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) return Status::Error(Code::kUnavailable, "%s: cannot write: %s", path.c_str(), std::strerror(errno));
  bool ok = std::fprintf(f, "# seamhead seam path (%s, %.1f mm): x_mm,y_mm,z_mm, robot base frame\n",
                         SeamTypeName(seam.type), seam.length_mm) > 0;
  for (const SeamPathPoint& p : seams.points(seam))
    ok = ok && std::fprintf(f, "%.4f,%.4f,%.4f\n", p.position_mm.x(), p.position_mm.y(), p.position_mm.z()) > 0;
  if (std::fclose(f) != 0 || !ok) return Status::Error(Code::kDataLoss, "%s: write failed", path.c_str());
  return Status::Ok();
}

Status WriteSeamFiles(const std::string& dir, const SeamSet& seams) {
  int i = 0;
  for (const Seam& s : seams.seams()) SH_TRY(WriteSeamPoints(dir + "/seam_" + std::to_string(i++) + ".csv", seams, s));
  return Status::Ok();
}

}  // namespace seamhead::fw
