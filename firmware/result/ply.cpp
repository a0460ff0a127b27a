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

}  // namespace seamhead::fw
