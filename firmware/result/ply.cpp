#include "firmware/result/ply.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <vector>

namespace seamhead::fw {

Status WritePly(const std::string& path, const PointBuffer& p) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f)
    return Status::Error(Code::kUnavailable, "%s: cannot write: %s", path.c_str(), std::strerror(errno));
  std::fprintf(f,
               "ply\nformat binary_little_endian 1.0\ncomment seamhead point cloud, robot frame, mm\n"
               "element vertex %d\nproperty float x\nproperty float y\nproperty float z\n"
               "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n",
               p.count);
  std::vector<unsigned char> rec(static_cast<std::size_t>(p.count) * 15);
  for (int i = 0; i < p.count; ++i) {
    unsigned char* r = &rec[static_cast<std::size_t>(i) * 15];
    std::memcpy(r, &p.xyz[3 * i], 12);
    r[12] = r[13] = r[14] = p.gray ? p.gray[i] : 200;
  }
  const bool ok = std::fwrite(rec.data(), 1, rec.size(), f) == rec.size();
  if (std::fclose(f) != 0 || !ok) return Status::Error(Code::kDataLoss, "%s: write failed", path.c_str());
  return Status::Ok();
}

Status WriteMeshPly(const std::string& path, const GridMesher& mesh) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f)
    return Status::Error(Code::kUnavailable, "%s: cannot write: %s", path.c_str(), std::strerror(errno));
  std::fprintf(f,
               "ply\nformat binary_little_endian 1.0\ncomment seamhead mesh, robot frame, mm\n"
               "element vertex %d\nproperty float x\nproperty float y\nproperty float z\n"
               "element face %d\nproperty list uchar int vertex_indices\nend_header\n",
               mesh.vertex_count(), mesh.face_count());
  const std::size_t nv = static_cast<std::size_t>(mesh.vertex_count());
  bool ok = std::fwrite(mesh.vertices(), sizeof(float), 3 * nv, f) == 3 * nv;
  std::vector<unsigned char> rec(static_cast<std::size_t>(mesh.face_count()) * 13);
  for (int i = 0; i < mesh.face_count(); ++i) {
    unsigned char* r = &rec[static_cast<std::size_t>(i) * 13];
    r[0] = 3;
    std::memcpy(r + 1, mesh.faces() + 3 * i, 12);
  }
  ok &= std::fwrite(rec.data(), 1, rec.size(), f) == rec.size();
  if (std::fclose(f) != 0 || !ok) return Status::Error(Code::kDataLoss, "%s: write failed", path.c_str());
  return Status::Ok();
}

}  // namespace seamhead::fw
