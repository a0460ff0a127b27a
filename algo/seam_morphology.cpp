#include "algo/seam_morphology.h"

#include <algorithm>
#include <cstring>

namespace seamhead {

namespace {

template <bool kMax>
inline std::uint8_t Pick(std::uint8_t a, std::uint8_t b) {
  if constexpr (kMax)
    return a > b ? a : b;
  else
    return a < b ? a : b;
}

// out[x] = pick(out[x], in[x]) over n bytes, 16 at a time (GCC vector extensions: SSE2 on x86-64, NEON on
// AArch64, plain code elsewhere).
using Bytes16 = std::uint8_t __attribute__((vector_size(16)));

template <bool kMax>
inline void Combine(std::uint8_t* __restrict out, const std::uint8_t* __restrict in, int n) {
  int x = 0;
  for (; x + 16 <= n; x += 16) {
    Bytes16 a, b;
    std::memcpy(&a, out + x, 16);
    std::memcpy(&b, in + x, 16);
    const Bytes16 r = kMax ? (a > b ? a : b) : (a < b ? a : b);
    std::memcpy(out + x, &r, 16);
  }
  for (; x < n; ++x) out[x] = Pick<kMax>(out[x], in[x]);
}

}  // namespace

Status ValidateStructuringElement(const StructuringElement& se) {
  if (se.width < 1 || se.width > 255 || se.height < 1 || se.height > 255)
    return Status::Error(Code::kOutOfRange, "morphology: structuring element %dx%d outside [1, 255]",
                         se.width, se.height);
  return Status::Ok();
}

Status Morphology::Configure(int width, int height) {
  if (width <= 0 || height <= 0 || width > 1 << 14 || height > 1 << 14)
    return Status::Error(Code::kInvalidArgument, "morphology: image size %dx%d", width, height);
  width_ = width;
  height_ = height;
  line_ = std::make_unique<std::uint8_t[]>(static_cast<std::size_t>(width) + 256);
  rows_.Allocate(width, height);
  closed_.Allocate(width, height);
  return Status::Ok();
}

Status Morphology::Check(Gray8 src, const StructuringElement& se, MutableGray8 dst) const {
  if (!line_) return Status::Error(Code::kFailedPrecondition, "morphology: not configured");
  SH_TRY(ValidateStructuringElement(se));
  if (src.empty() || dst.empty()) return Status::Error(Code::kInvalidArgument, "morphology: empty image");
  if (src.width != dst.width || src.height != dst.height)
    return Status::Error(Code::kInvalidArgument, "morphology: source %dx%d, destination %dx%d", src.width,
                         src.height, dst.width, dst.height);
  if (src.width > width_ || src.height > height_)
    return Status::Error(Code::kInvalidArgument, "morphology: image %dx%d larger than the configured %dx%d",
                         src.width, src.height, width_, height_);
  if (src.data == dst.data) return Status::Error(Code::kInvalidArgument, "morphology: in-place call");
  return Status::Ok();
}

template <bool kMax>
void Morphology::Apply(Gray8 src, const StructuringElement& se, MutableGray8 dst) {
  const int w = src.width, h = src.height;
  const std::uint8_t neutral = kMax ? 0 : 255;
  const int ax = se.width / 2, ay = se.height / 2;
  // Row pass into rows_: padded line, then the window as se.width shifted combinations.
  MutableGray8 tmp{rows_.data(), w, h, w};
  std::uint8_t* line = line_.get();
  for (int y = 0; y < h; ++y) {
    const std::uint8_t* s = src.row(y);
    std::uint8_t* t = tmp.row(y);
    if (se.width == 1) {
      std::memcpy(t, s, w);
      continue;
    }
    std::memset(line, neutral, ax);
    std::memcpy(line + ax, s, w);
    std::memset(line + ax + w, neutral, se.width - 1 - ax);
    std::memcpy(t, line, w);
    for (int k = 1; k < se.width; ++k) Combine<kMax>(t, line + k, w);
  }
  // Column pass: rows outside the image are neutral, i.e. left out.
  for (int y = 0; y < h; ++y) {
    const int y0 = std::max(0, y - ay), y1 = std::min(h - 1, y - ay + se.height - 1);
    std::uint8_t* d = dst.row(y);
    std::memcpy(d, tmp.row(y0), w);
    for (int yy = y0 + 1; yy <= y1; ++yy) Combine<kMax>(d, tmp.row(yy), w);
  }
}

Status Morphology::Dilate(Gray8 src, const StructuringElement& se, MutableGray8 dst) {
  SH_TRY(Check(src, se, dst));
  Apply<true>(src, se, dst);
  return Status::Ok();
}

Status Morphology::Erode(Gray8 src, const StructuringElement& se, MutableGray8 dst) {
  SH_TRY(Check(src, se, dst));
  Apply<false>(src, se, dst);
  return Status::Ok();
}

Status Morphology::Close(Gray8 src, const StructuringElement& se, MutableGray8 dst) {
  SH_TRY(Check(src, se, dst));
  MutableGray8 dilated{closed_.data(), src.width, src.height, src.width};
  if (dilated.data == dst.data) return Status::Error(Code::kInvalidArgument, "morphology: in-place call");
  Apply<true>(src, se, dilated);
  Apply<false>(dilated, se, dst);
  return Status::Ok();
}

Status Morphology::BottomHat(Gray8 src, const StructuringElement& se, MutableGray8 dst) {
  SH_TRY(Check(src, se, dst));
  MutableGray8 dilated{closed_.data(), src.width, src.height, src.width};
  Apply<true>(src, se, dilated);
  Apply<false>(dilated, se, dst);  // the closing, in dst
  for (int y = 0; y < src.height; ++y) {
    const std::uint8_t* s = src.row(y);
    std::uint8_t* d = dst.row(y);
    for (int x = 0; x < src.width; ++x) d[x] = d[x] > s[x] ? static_cast<std::uint8_t>(d[x] - s[x]) : 0;
  }
  return Status::Ok();
}

}  // namespace seamhead
