#include "firmware/result/ply.h"

#include <cerrno>
#include <cstdarg>
#include <cstdio>
#include <cstring>

namespace seamhead::fw {

namespace {
Status WriteBytes(const std::string& path, const std::string& bytes) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f)
    return Status::Error(Code::kUnavailable, "%s: cannot write: %s", path.c_str(), std::strerror(errno));
  const bool ok = std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size();
  if (std::fclose(f) != 0 || !ok) return Status::Error(Code::kDataLoss, "%s: write failed", path.c_str());
  return Status::Ok();
}

std::string Header(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
std::string Header(const char* fmt, ...) {
  char buf[512];
  va_list args;
  va_start(args, fmt);
  const int n = std::vsnprintf(buf, sizeof buf, fmt, args);
  va_end(args);
  return std::string(buf, static_cast<std::size_t>(n));
}
}  // namespace

std::string PlyBytes(const PointBuffer& p) {
  std::string out = Header(
      "ply\nformat binary_little_endian 1.0\ncomment seamhead point cloud, robot frame, mm\n"
      "element vertex %d\nproperty float x\nproperty float y\nproperty float z\n"
      "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n",
      p.count);
  const std::size_t head = out.size();
  out.resize(head + static_cast<std::size_t>(p.count) * 15);
  for (int i = 0; i < p.count; ++i) {
    char* r = &out[head + static_cast<std::size_t>(i) * 15];
    std::memcpy(r, &p.xyz[3 * i], 12);
    r[12] = r[13] = r[14] = static_cast<char>(p.gray ? p.gray[i] : 200);
  }
  return out;
}

std::string MeshPlyBytes(const GridMesher& mesh) {
  std::string out = Header(
      "ply\nformat binary_little_endian 1.0\ncomment seamhead mesh, robot frame, mm\n"
      "element vertex %d\nproperty float x\nproperty float y\nproperty float z\n"
      "element face %d\nproperty list uchar int vertex_indices\nend_header\n",
      mesh.vertex_count(), mesh.face_count());
  const std::size_t head = out.size(), nv = static_cast<std::size_t>(mesh.vertex_count());
  out.resize(head + 12 * nv + static_cast<std::size_t>(mesh.face_count()) * 13);
  if (nv) std::memcpy(&out[head], mesh.vertices(), 12 * nv);
  for (int i = 0; i < mesh.face_count(); ++i) {
    char* r = &out[head + 12 * nv + static_cast<std::size_t>(i) * 13];
    r[0] = 3;
    std::memcpy(r + 1, mesh.faces() + 3 * i, 12);
  }
  return out;
}

Status WritePly(const std::string& path, const PointBuffer& points) { return WriteBytes(path, PlyBytes(points)); }

Status WriteMeshPly(const std::string& path, const GridMesher& mesh) { return WriteBytes(path, MeshPlyBytes(mesh)); }

}  // namespace seamhead::fw
