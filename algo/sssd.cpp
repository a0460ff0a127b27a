#include "algo/sssd.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstring>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include "algo/core/clones.h"
#include "config/limits.h"


namespace seamhead {
namespace {

constexpr float kNormScale = 64.0f;  // normalized intensity unit: 1 deviation = 64
constexpr std::int32_t kInfCost = INT32_MAX;

// Vertical window update of one pixel's correlations, for i in [0, n), n % 16 == 0:
//   c[i] += sum_p a[2p] r[p][2i] + a[2p+1] r[p][2i+1]            (row entering the window)
//         - sum_p s[2p] q[p][2i] + s[2p+1] q[p][2i+1]            (row leaving it; s may be null)
// The leaving row is recomputed rather than stored: cheaper than streaming a
// ring of (2r+1) rows of W x D correlations through the cache.
using UpdateFn = void (*)(const std::int16_t* a, const std::int16_t* const* r, const std::int16_t* s,
                          const std::int16_t* const* q, int pairs, int n, std::int32_t* c);

void UpdateScalar(const std::int16_t* a, const std::int16_t* const* r, const std::int16_t* s,
                                   const std::int16_t* const* q, int pairs, int n, std::int32_t* c) {
  for (int p = 0; p < pairs; ++p) {
    const std::int32_t a0 = a[2 * p], a1 = a[2 * p + 1];
    const std::int16_t* rp = r[p];
    for (int i = 0; i < n; ++i) c[i] += a0 * rp[2 * i] + a1 * rp[2 * i + 1];
    if (!s) continue;
    const std::int32_t s0 = s[2 * p], s1 = s[2 * p + 1];
    const std::int16_t* qp = q[p];
    for (int i = 0; i < n; ++i) c[i] -= s0 * qp[2 * i] + s1 * qp[2 * i + 1];
  }
}

#if defined(__x86_64__)
void UpdateSse2(const std::int16_t* a, const std::int16_t* const* r, const std::int16_t* s,
                const std::int16_t* const* q, int pairs, int n, std::int32_t* c) {
  for (int i = 0; i < n; i += 4) {
    __m128i acc = _mm_loadu_si128(reinterpret_cast<const __m128i*>(c + i));
    for (int p = 0; p < pairs; ++p) {
      std::int32_t pair;
      std::memcpy(&pair, a + 2 * p, sizeof pair);
      acc = _mm_add_epi32(acc, _mm_madd_epi16(_mm_set1_epi32(pair),
                                              _mm_loadu_si128(reinterpret_cast<const __m128i*>(r[p] + 2 * i))));
      if (!s) continue;
      std::memcpy(&pair, s + 2 * p, sizeof pair);
      acc = _mm_sub_epi32(acc, _mm_madd_epi16(_mm_set1_epi32(pair),
                                              _mm_loadu_si128(reinterpret_cast<const __m128i*>(q[p] + 2 * i))));
    }
    _mm_storeu_si128(reinterpret_cast<__m128i*>(c + i), acc);
  }
}

__attribute__((target("avx2"))) void UpdateAvx2(const std::int16_t* a, const std::int16_t* const* r,
                                                const std::int16_t* s, const std::int16_t* const* q, int pairs,
                                                int n, std::int32_t* c) {
  for (int i = 0; i < n; i += 16) {
    __m256i acc0 = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(c + i));
    __m256i acc1 = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(c + i + 8));
    for (int p = 0; p < pairs; ++p) {
      std::int32_t pair;
      std::memcpy(&pair, a + 2 * p, sizeof pair);
      __m256i v = _mm256_set1_epi32(pair);
      const std::int16_t* rp = r[p] + 2 * i;
      acc0 = _mm256_add_epi32(acc0, _mm256_madd_epi16(v, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(rp))));
      acc1 = _mm256_add_epi32(acc1,
                              _mm256_madd_epi16(v, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(rp + 16))));
      if (!s) continue;
      std::memcpy(&pair, s + 2 * p, sizeof pair);
      v = _mm256_set1_epi32(pair);
      const std::int16_t* qp = q[p] + 2 * i;
      acc0 = _mm256_sub_epi32(acc0, _mm256_madd_epi16(v, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(qp))));
      acc1 = _mm256_sub_epi32(acc1,
                              _mm256_madd_epi16(v, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(qp + 16))));
    }
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(c + i), acc0);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(c + i + 8), acc1);
  }
}
#endif

bool HasKernel(SssdKernel k) {
#if defined(__x86_64__)
  __builtin_cpu_init();
  if (k == SssdKernel::kAvx2) return __builtin_cpu_supports("avx2");
  return true;  // SSE2 is part of x86-64
#else
  return k == SssdKernel::kScalar;
#endif
}

UpdateFn KernelFn(SssdKernel k) {
  switch (k) {
#if defined(__x86_64__)
    case SssdKernel::kAvx2:
      return UpdateAvx2;
    case SssdKernel::kSse2:
      return UpdateSse2;
#endif
    default:
      return UpdateScalar;
  }
}

SH_CLONES void RowStats(const std::uint8_t* __restrict v, std::int32_t* __restrict sum,
                        std::int32_t* __restrict sum2, std::int32_t* __restrict lo,
                        std::int32_t* __restrict hi, int w) {
  for (int x = 0; x < w; ++x) {
    const std::int32_t a = v[x];
    sum[x] += a;
    sum2[x] += a * a;
    lo[x] = std::min(lo[x], a);
    hi[x] = std::max(hi[x], a);
  }
}

// q = round((v - mean) * scale) * on, written with a stride; energy += q^2.
void NormalizeRow(const std::uint8_t* __restrict v, const float* __restrict mean,
                  const float* __restrict scale, float on, std::int16_t* __restrict dst, std::ptrdiff_t step,
                  std::int32_t* __restrict energy, int w) {
  for (int x = 0; x < w; ++x) {
    float f = (static_cast<float>(v[x]) - mean[x]) * scale[x] * on;
    f = std::clamp(f, -32000.0f, 32000.0f);
    const std::int32_t q = static_cast<std::int32_t>(f + (f >= 0.0f ? 0.5f : -0.5f));
    dst[x * step] = static_cast<std::int16_t>(q);
    energy[x] += q * q;
  }
}

SH_CLONES void Sub(std::int32_t* __restrict acc, const std::int32_t* __restrict sub, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) acc[i] -= sub[i];
}

SH_CLONES void Add(std::int32_t* __restrict acc, const std::int32_t* __restrict add, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) acc[i] += add[i];
}

// cost[i] = e + er[i] - 2 acc[i]; returns the minimum.
SH_CLONES std::int32_t Costs(std::int32_t e, const std::int32_t* __restrict er,
                             const std::int32_t* __restrict acc, std::int32_t* __restrict cost, int n) {
  std::int32_t best = kInfCost;
  for (int i = 0; i < n; ++i) {
    const std::int32_t c = e + er[i] - 2 * acc[i];
    cost[i] = c;
    best = std::min(best, c);
  }
  return best;
}

// Right-image winner take all, reversed index: rb[i] = min(rb[i], cost[i]).
SH_CLONES void RightBest(const std::int32_t* __restrict cost, std::int32_t* __restrict rb,
                         std::int32_t* __restrict rd, int first, int n) {
  for (int i = 0; i < n; ++i) {
    const bool better = cost[i] < rb[i];
    rb[i] = better ? cost[i] : rb[i];
    rd[i] = better ? first + i : rd[i];
  }
}

// Separable box sum of radius r over an int32 image; pixels closer than r to
// the border get 0 (they are never matched).
void BoxSum(const std::int32_t* in, std::int32_t* tmp, std::int32_t* out, int w, int h, int r) {
  for (int y = 0; y < h; ++y) {
    const std::int32_t* src = in + static_cast<std::size_t>(y) * w;
    std::int32_t* dst = tmp + static_cast<std::size_t>(y) * w;
    std::int32_t s = 0;
    for (int x = 0; x < std::min(w, 2 * r + 1); ++x) s += src[x];
    for (int x = 0; x < w; ++x) dst[x] = 0;
    for (int x = r; x + r < w; ++x) {
      dst[x] = s;
      if (x + r + 1 < w) s += src[x + r + 1] - src[x - r];
    }
  }
  for (std::size_t i = 0, n = static_cast<std::size_t>(w) * h; i < n; ++i) out[i] = 0;
  for (int y = r; y + r < h; ++y) {
    std::int32_t* dst = out + static_cast<std::size_t>(y) * w;
    for (int dy = -r; dy <= r; ++dy) Add(dst, tmp + static_cast<std::size_t>(y + dy) * w, w);
  }
}

}  // namespace

const char* SssdKernelName(SssdKernel k) {
  switch (k) {
    case SssdKernel::kAuto:
      return "auto";
    case SssdKernel::kScalar:
      return "scalar";
    case SssdKernel::kSse2:
      return "sse2";
    case SssdKernel::kAvx2:
      return "avx2";
  }
  return "?";
}

Status SssdMatcher::Configure(int width, int height, int max_frames, const SssdConfig& c, int bands) {
  SssdKernel kernel = c.kernel;
  if (kernel == SssdKernel::kAuto)
    kernel = HasKernel(SssdKernel::kAvx2) ? SssdKernel::kAvx2
             : HasKernel(SssdKernel::kSse2) ? SssdKernel::kSse2
                                            : SssdKernel::kScalar;
  if (!HasKernel(kernel))
    return Status::Error(Code::kUnavailable, "matcher: the %s kernel is not available on this CPU",
                         SssdKernelName(kernel));
  if (width < 16 || height < 16 || width > limits::kMaxImageWidth || height > limits::kMaxImageHeight)
    return Status::Error(Code::kOutOfRange, "matcher: image %dx%d outside 16..%dx%d", width, height,
                         limits::kMaxImageWidth, limits::kMaxImageHeight);
  if (max_frames < 2 || max_frames > limits::kMaxPatternFrames)
    return Status::Error(Code::kOutOfRange, "matcher: %d frames, need 2..%d", max_frames,
                         limits::kMaxPatternFrames);
  if (c.window_radius < 0 || c.window_radius > limits::kMaxWindowRadius)
    return Status::Error(Code::kOutOfRange, "matcher.window_radius = %d, must be 0..%d", c.window_radius,
                         limits::kMaxWindowRadius);
  if (c.num_disparities < 3 || c.num_disparities > limits::kMaxDisparities)
    return Status::Error(Code::kOutOfRange, "matcher: %d disparities, must be 3..%d", c.num_disparities,
                         limits::kMaxDisparities);
  if (c.min_disparity <= -width || c.min_disparity >= width)
    return Status::Error(Code::kOutOfRange, "matcher: min disparity %d outside +-width", c.min_disparity);
  if (c.normalize_radius > limits::kMaxWindowRadius)
    return Status::Error(Code::kOutOfRange, "matcher.normalize_radius = %d, must be -1..%d",
                         c.normalize_radius, limits::kMaxWindowRadius);
  if (c.min_centre_correlation < -1 || c.min_centre_correlation > 1)
    return Status::Error(Code::kOutOfRange, "matcher.min_centre_correlation = %g, must be -1..1",
                         c.min_centre_correlation);
  if (!(c.max_window_step_px >= 0))
    return Status::Error(Code::kOutOfRange, "matcher.max_window_step_px = %g, must be >= 0 (0: off)",
                         c.max_window_step_px);
  if (c.max_flagged_near < 0)
    return Status::Error(Code::kOutOfRange, "matcher.max_flagged_near = %d, must be >= 0", c.max_flagged_near);
  if (bands < 1 || bands > 64)
    return Status::Error(Code::kOutOfRange, "matcher: %d bands, must be 1..64", bands);
  config_ = c;
  kernel_ = kernel;
  update_ = KernelFn(kernel);
  width_ = width;
  height_ = height;
  max_frames_ = max_frames;
  const int max_pairs = (max_frames + 1) / 2;
  nd_pad_ = (c.num_disparities + 15) / 16 * 16;
  margin_ = std::max(0, -c.min_disparity) + 1;
  rrow_ = margin_ + width + std::max(0, c.min_disparity + nd_pad_) + 1;
  const std::size_t px = static_cast<std::size_t>(width) * height;
  nl_ = std::make_unique<std::int16_t[]>(px * 2 * max_pairs);
  nr_ = std::make_unique<std::int16_t[]>(static_cast<std::size_t>(rrow_) * 2 * height * max_pairs);
  for (int cam = 0; cam < 2; ++cam) {
    energy_[cam] = std::make_unique<std::int32_t[]>(px);
    energy_w_[cam] = std::make_unique<std::int32_t[]>(px);
    flag_[cam] = std::make_unique<std::uint8_t[]>(px);
    var_[cam] = std::make_unique<float[]>(px);
    mean_[cam] = std::make_unique<float[]>(px);
    tmpf_[cam] = std::make_unique<float[]>(px);
    tmpi_[cam] = std::make_unique<std::int32_t[]>(px);
    rowbuf_[cam] = std::make_unique<std::int32_t[]>(4 * static_cast<std::size_t>(width));
    rowf_[cam] = std::make_unique<float[]>(width);
  }
  erw_rev_ = std::make_unique<std::int32_t[]>(px);
  step_mask_.reset();
  nrl_.reset();
  for (auto& n : near_flagged_) n.reset();
  if (c.max_window_step_px > 0) step_mask_ = std::make_unique<std::uint8_t[]>(px);
  if (c.subpixel == SubpixelMethod::kSymmetricGradient) {
    nrl_ = std::make_unique<std::int16_t[]>(px * 2 * max_pairs);
    for (int cam = 0; cam < 2; ++cam) near_flagged_[cam] = std::make_unique<std::uint8_t[]>(px);
  }
  zeros_ = std::make_unique<std::int16_t[]>(2 * max_pairs);
  const int out_rows = std::max(1, height - 2 * c.window_radius);
  band_count_ = std::min(bands, out_rows);
  bands_ = std::make_unique<Band[]>(band_count_);
  for (int b = 0; b < band_count_; ++b) {
    Band& band = bands_[b];
    band.y0 = c.window_radius + out_rows * b / band_count_;
    band.y1 = c.window_radius + out_rows * (b + 1) / band_count_;
    band.colsum = std::make_unique<std::int32_t[]>(static_cast<std::size_t>(width) * nd_pad_);
    band.acc = std::make_unique<std::int32_t[]>(nd_pad_);
    band.cost = std::make_unique<std::int32_t[]>(nd_pad_);
    band.rbest = std::make_unique<std::int32_t[]>(width);
    band.rdisp = std::make_unique<std::int32_t[]>(width);
    band.ldisp = std::make_unique<std::int32_t[]>(width);
  }
  return Status::Ok();
}

void SssdMatcher::NormalizeTask(void* self, int camera) {
  static_cast<SssdMatcher*>(self)->Normalize(camera);
}
void SssdMatcher::BandTask(void* self, int band) {
  SssdMatcher* m = static_cast<SssdMatcher*>(self);
  m->MatchBand(m->bands_[band]);
}

void SssdMatcher::Normalize(int cam) {
  const std::span<const Gray8> frames = in_[cam];
  const int n = frames_, fp = 2 * pairs_;
  const int w = width_, h = height_;
  std::uint8_t* flags = flag_[cam].get();
  float* var = var_[cam].get();
  float* mean = mean_[cam].get();
  MatchStats& st = prep_stats_[cam];
  st = MatchStats{};
  // Pass 1: temporal mean, variance and validity of every pixel, a row at a
  // time with frames in the outer loop so the inner loops vectorize.
  std::int32_t* sum = rowbuf_[cam].get();
  std::int32_t* sum2 = sum + w;
  std::int32_t* lo = sum2 + w;
  std::int32_t* hi = lo + w;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      sum[x] = sum2[x] = 0;
      lo[x] = 255;
      hi[x] = 0;
    }
    for (int t = 0; t < n; ++t) RowStats(frames[t].row(y), sum, sum2, lo, hi, w);
    const std::size_t row = static_cast<std::size_t>(y) * w;
    const float inv_n = 1.0f / n;
    for (int x = 0; x < w; ++x) {
      std::uint8_t flag = 0;
      if (hi[x] >= config_.saturation_dn)
        flag = 2;
      else if (hi[x] - lo[x] < config_.min_swing_dn)
        flag = 1;
      flags[row + x] = flag;
      const float m = static_cast<float>(sum[x]) * inv_n;
      mean[row + x] = m;
      var[row + x] = flag == 0 ? std::max(0.0f, static_cast<float>(sum2[x]) * inv_n - m * m) : 0.0f;
      st.unlit += flag == 1;
      st.saturated += flag == 2;
    }
  }
  // Pass 2: the deviation that normalizes each pixel: its own, or the mean
  // variance over the valid pixels of its (2k+1)^2 neighbourhood (separable).
  const int k = config_.normalize_radius;
  if (k >= 0) {
    float* hs = tmpf_[cam].get();
    std::int32_t* hc = tmpi_[cam].get();
    for (int y = 0; y < h; ++y) {
      const std::size_t row = static_cast<std::size_t>(y) * w;
      for (int x = 0; x < w; ++x) {
        float s = 0;
        int c = 0;
        for (int xx = std::max(0, x - k); xx <= std::min(w - 1, x + k); ++xx) {
          s += var[row + xx];
          c += flags[row + xx] == 0;
        }
        hs[row + x] = s;
        hc[row + x] = c;
      }
    }
    float* vs = rowf_[cam].get();
    std::int32_t* vc = rowbuf_[cam].get();  // pass 1 is done with it
    for (int y = 0; y < h; ++y) {
      const std::size_t row = static_cast<std::size_t>(y) * w;
      for (int x = 0; x < w; ++x) {
        vs[x] = 0;
        vc[x] = 0;
      }
      for (int yy = std::max(0, y - k); yy <= std::min(h - 1, y + k); ++yy) {
        const float* hsr = hs + static_cast<std::size_t>(yy) * w;
        const std::int32_t* hcr = hc + static_cast<std::size_t>(yy) * w;
        for (int x = 0; x < w; ++x) {
          vs[x] += hsr[x];
          vc[x] += hcr[x];
        }
      }
      for (int x = 0; x < w; ++x)
        var[row + x] = flags[row + x] == 0 && vc[x] > 0 ? vs[x] / static_cast<float>(vc[x]) : 0.0f;
    }
  }
  // Pass 3: normalized values in fixed point, and their energy.
  std::int32_t* energy = energy_[cam].get();
  float* scale = tmpf_[cam].get();  // one row of scales (pass 2 is done with it)
  for (int y = 0; y < h; ++y) {
    const std::size_t row = static_cast<std::size_t>(y) * w;
    for (int x = 0; x < w; ++x) {
      scale[x] = (flags[row + x] == 0 && var[row + x] > 0.0f) ? kNormScale / std::sqrt(var[row + x]) : 0.0f;
      energy[row + x] = 0;
    }
    for (int t = 0; t < fp; ++t) {
      const std::uint8_t* src = frames[t < n ? t : 0].row(y);
      const float on = t < n ? 1.0f : 0.0f;
      std::int16_t* dst;
      std::ptrdiff_t step;
      if (cam == 1) {  // reversed row of pair plane t/2, element (t & 1) of each pair
        dst = &nr_[((static_cast<std::size_t>(t / 2) * h + y) * rrow_ + margin_ + (w - 1)) * 2 + (t & 1)];
        step = -2;
      } else {
        dst = &nl_[row * fp + t];
        step = fp;
      }
      NormalizeRow(src, mean + row, scale, on, dst, step, energy + row, w);
    }
  }
  BoxSum(energy, tmpi_[cam].get(), energy_w_[cam].get(), w, h, config_.window_radius);
  if (config_.subpixel == SubpixelMethod::kSymmetricGradient) {
    if (cam == 1) {  // the right values in the left's layout, for contiguous window rows
      for (int y = 0; y < h; ++y)
        for (int t = 0; t < fp; ++t) {
          const std::int16_t* src =
              &nr_[((static_cast<std::size_t>(t / 2) * h + y) * rrow_ + margin_ + (w - 1)) * 2 + (t & 1)];
          std::int16_t* dst = &nrl_[static_cast<std::size_t>(y) * w * fp + t];
          for (int x = 0; x < w; ++x) dst[static_cast<std::size_t>(x) * fp] = src[-2 * x];
        }
    }
    // near = flagged pixels in the window's rows and one column more on each
    // side (inside the image), at most 255.
    std::int32_t* cnt = tmpi_[cam].get();
    for (std::size_t i = 0, n = static_cast<std::size_t>(w) * h; i < n; ++i) cnt[i] = flags[i] != 0;
    std::int32_t* box = energy;  // pass 3's energies are boxed already; reuse the buffer
    const int r = config_.window_radius;
    for (int y = 0; y < h; ++y) {  // horizontal counts over x - r - 1 .. x + r + 1
      std::int32_t* b = box + static_cast<std::size_t>(y) * w;
      const std::int32_t* c = cnt + static_cast<std::size_t>(y) * w;
      for (int x = 0; x < w; ++x) {
        int s = 0;
        for (int xx = std::max(0, x - r - 1); xx <= std::min(w - 1, x + r + 1); ++xx) s += c[xx];
        b[x] = s;
      }
    }
    std::uint8_t* clean = near_flagged_[cam].get();
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        int s = 0;
        for (int yy = std::max(0, y - r); yy <= std::min(h - 1, y + r); ++yy) s += box[static_cast<std::size_t>(yy) * w + x];
        clean[static_cast<std::size_t>(y) * w + x] = static_cast<std::uint8_t>(std::min(s, 255));
      }
  }
  if (cam == 1) {
    const std::int32_t* erw = energy_w_[1].get();
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        erw_rev_[static_cast<std::size_t>(y) * w + (w - 1 - x)] = erw[static_cast<std::size_t>(y) * w + x];
  }
}

// Adds the per-pixel correlations sum_t nL(x,y,t) * nR(x-d,y,t) of row
// y_add to the vertical window sums, and subtracts those of row y_sub (< 0: none).
void SssdMatcher::UpdateColumns(int y_add, int y_sub, std::int32_t* colsum) const {
  const int w = width_, fp = 2 * pairs_;
  const std::uint8_t* fa = flag_[0].get() + static_cast<std::size_t>(y_add) * w;
  const std::uint8_t* fs = y_sub >= 0 ? flag_[0].get() + static_cast<std::size_t>(y_sub) * w : nullptr;
  const std::int16_t* ra[limits::kMaxPatternFrames / 2 + 1];
  const std::int16_t* rs[limits::kMaxPatternFrames / 2 + 1];
  for (int x = 0; x < w; ++x) {
    const bool add = fa[x] == 0, sub = fs && fs[x] == 0;
    if (!add && !sub) continue;  // invalid pixels carry zeros
    const int base = margin_ + (w - 1 - x) + config_.min_disparity;
    const std::int16_t* a = add ? &nl_[(static_cast<std::size_t>(y_add) * w + x) * fp] : zeros_.get();
    const std::int16_t* s = sub ? &nl_[(static_cast<std::size_t>(y_sub) * w + x) * fp] : nullptr;
    for (int p = 0; p < pairs_; ++p) {
      ra[p] = &nr_[((static_cast<std::size_t>(p) * height_ + y_add) * rrow_ + base) * 2];
      if (sub) rs[p] = &nr_[((static_cast<std::size_t>(p) * height_ + y_sub) * rrow_ + base) * 2];
    }
    update_(a, ra, s, rs, pairs_, nd_pad_, colsum + static_cast<std::size_t>(x) * nd_pad_);
  }
}

void SssdMatcher::MatchBand(Band& band) {
  const int w = width_, h = height_, r = config_.window_radius, nd = config_.num_disparities;
  const int dmin = config_.min_disparity;
  const int rows = 2 * r + 1;
  const std::size_t row_elems = static_cast<std::size_t>(w) * nd_pad_;
  std::int32_t* colsum = band.colsum.get();
  std::int32_t* acc = band.acc.get();
  std::int32_t* cost = band.cost.get();
  std::int32_t* rbest = band.rbest.get();
  std::int32_t* rdisp = band.rdisp.get();
  std::int32_t* ldisp = band.ldisp.get();
  MatchStats& st = band.stats;
  st = MatchStats{};
  std::memset(colsum, 0, sizeof(std::int32_t) * row_elems);
  const int first_in = band.y0 - r;
  for (int yin = first_in; yin < band.y1 + r && yin < h; ++yin) {
    const int count = yin - first_in;
    // The row entering the window replaces the one leaving it.
    UpdateColumns(yin, count >= rows ? yin - rows : -1, colsum);
    if (count < 2 * r) continue;
    const int y = yin - r;  // output row: window rows y-r .. y+r are summed

    const std::int32_t* elw = energy_w_[0].get() + static_cast<std::size_t>(y) * w;
    const std::int32_t* erw_rev = erw_rev_.get() + static_cast<std::size_t>(y) * w;
    const std::uint8_t* fl = flag_[0].get() + static_cast<std::size_t>(y) * w;
    const std::uint8_t* fr = flag_[1].get() + static_cast<std::size_t>(y) * w;
    for (int x = 0; x < w; ++x) {
      rbest[x] = kInfCost;
      rdisp[x] = -1;
      ldisp[x] = -1;
    }
    std::memset(acc, 0, sizeof(std::int32_t) * nd_pad_);
    for (int x = 0; x < 2 * r; ++x) Add(acc, colsum + static_cast<std::size_t>(x) * nd_pad_, nd_pad_);
    float* out = out_.row(y);
    for (int x = r; x + r < w; ++x) {
      Add(acc, colsum + static_cast<std::size_t>(x + r) * nd_pad_, nd_pad_);
      // Candidates whose right pixel x - d has a whole window inside the image.
      const int i0 = std::max(0, x - dmin - (w - 1 - r));
      const int i1 = std::min(nd - 1, x - dmin - r);
      const int kbase = (w - 1 - x) + dmin;  // reversed right index of candidate 0
      int best = -1;
      std::int32_t best_cost = kInfCost;
      if (i0 <= i1) {
        best_cost = Costs(elw[x], erw_rev + kbase + i0, acc + i0, cost + i0, i1 - i0 + 1);
        for (int i = i0; i <= i1; ++i)
          if (cost[i] == best_cost) {
            best = i;
            break;
          }
        RightBest(cost + i0, rbest + kbase + i0, rdisp + kbase + i0, i0, i1 - i0 + 1);
      }
      Sub(acc, colsum + static_cast<std::size_t>(x - r) * nd_pad_, nd_pad_);
      if (fl[x] != 0 || best < 0) continue;
      ldisp[x] = best;
      if (best == i0 || best == i1) {
        ++st.edge_rejected;
        ldisp[x] = -1;
        continue;
      }
      // Quality: correlation of the best match, and (optionally) uniqueness
      // against every candidate not adjacent to it.
      const double energy = static_cast<double>(elw[x]) + erw_rev[kbase + best];
      bool weak = energy <= 0 || 1.0 - best_cost / energy < config_.min_correlation;
      if (!weak && config_.uniqueness_percent > 0) {
        std::int32_t second = kInfCost;
        for (int i = i0; i <= i1; ++i)
          if ((i < best - 1 || i > best + 1) && cost[i] < second) second = cost[i];
        weak = second != kInfCost && second - best_cost < 0.01 * config_.uniqueness_percent * energy;
      }
      if (weak) {
        ++st.weak_rejected;
        ldisp[x] = -1;
        continue;
      }
      const double cm = cost[best - 1], c0 = cost[best], cp = cost[best + 1];
      const double denom = cm - 2 * c0 + cp;
      const double delta = denom > 0 ? 0.5 * (cm - cp) / denom : 0.0;
      out[x] = static_cast<float>(dmin + best + std::clamp(delta, -0.5, 0.5));
    }
    // Left-right consistency: the right pixel's own best match must point back.
    for (int x = r; x + r < w; ++x) {
      if (!IsValidDisparity(out[x])) continue;
      const int xr = x - (dmin + ldisp[x]);
      const int k = w - 1 - xr;
      const bool right_ok = xr >= 0 && xr < w && fr[xr] == 0 && rdisp[k] >= 0;
      if (!right_ok || std::abs(rdisp[k] - ldisp[x]) > config_.lr_tolerance_px) {
        out[x] = kInvalidDisparity;
        ++st.lr_rejected;
        continue;
      }
      if (near_flagged_[0] && near_flagged_[0][static_cast<std::size_t>(y) * w + x] +
                                      near_flagged_[1][static_cast<std::size_t>(y) * w + xr] >
                                  config_.max_flagged_near) {
        // Unlit or saturated pixels in either window carry zeros against real
        // values in the other image: the cost is biased, by whole pixels next
        // to a highlight clipped in one camera only.
        out[x] = kInvalidDisparity;
        ++st.flagged_rejected;
        continue;
      }
      if (config_.subpixel == SubpixelMethod::kSymmetricGradient) {
        // A refinement that leaves the integer winner by more than a pixel, or
        // finds no gradient, is evidence of a bad match: rejected, not kept
        // at the parabola's biased value.
        float refined;
        if (!RefineSymmetric(x, y, dmin + ldisp[x], &refined) ||
            CentreCorrelation(x, y, refined) < config_.min_centre_correlation) {
          // The window matched, the pixel itself does not: the window straddles
          // a depth edge and its other part decided.
          out[x] = kInvalidDisparity;
          ++st.weak_rejected;
          continue;
        }
        out[x] = refined;
      }
      ++st.valid;
    }
  }
}

namespace {

// Partial sums of res g and g g over n contiguous samples of a window row,
// res = l - q, g = l[+fp] - l[-fp] + q[+fp] - q[-fp]: sample i goes to lane
// i % 8 of acc[0..7] (res g) and acc[8..15] (g g), in the same order in both
// kernels, so they agree bit for bit.
void RowGradientSumsScalar(const std::int16_t* l, const std::int16_t* q, int n, int fp, float* acc) {
  for (int i = 0; i < n; ++i) {
    const float g = static_cast<float>(l[i + fp] - l[i - fp] + q[i + fp] - q[i - fp]);
    const float res = static_cast<float>(l[i] - q[i]);
    acc[i % 8] += res * g;
    acc[8 + i % 8] += g * g;
  }
}

#if defined(__x86_64__)
__attribute__((target("avx2"))) inline __m256i Load8(const std::int16_t* p) {
  return _mm256_cvtepi16_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p)));
}

__attribute__((target("avx2"))) void RowGradientSumsAvx2(const std::int16_t* l, const std::int16_t* q, int n,
                                                         int fp, float* acc) {
  __m256 a = _mm256_loadu_ps(acc), b = _mm256_loadu_ps(acc + 8);
  const auto load = Load8;
  int i = 0;
  for (; i + 8 <= n; i += 8) {
    const __m256i gi = _mm256_add_epi32(_mm256_sub_epi32(load(l + i + fp), load(l + i - fp)),
                                        _mm256_sub_epi32(load(q + i + fp), load(q + i - fp)));
    const __m256 g = _mm256_cvtepi32_ps(gi);
    const __m256 res = _mm256_cvtepi32_ps(_mm256_sub_epi32(load(l + i), load(q + i)));
    a = _mm256_add_ps(a, _mm256_mul_ps(res, g));
    b = _mm256_add_ps(b, _mm256_mul_ps(g, g));
  }
  _mm256_storeu_ps(acc, a);
  _mm256_storeu_ps(acc + 8, b);
  RowGradientSumsScalar(l + i, q + i, n - i, fp, acc);  // i % 8 == 0: the lanes line up
}
#endif

}  // namespace

void SssdMatcher::GradientSums(int x, int y, int d, double* rg_out, double* gg_out) const {
  const int w = width_, h = height_, r = config_.window_radius, fp = 2 * pairs_, n = frames_;
  float rg = 0, gg = 0;
  const int xr = x - d;
  if (x - r - 1 >= 0 && x + r + 1 < w && xr - r - 1 >= 0 && xr + r + 1 < w &&
      near_flagged_[0][static_cast<std::size_t>(y) * w + x] == 0 &&
      near_flagged_[1][static_cast<std::size_t>(y) * w + xr] == 0) {
    // No flagged pixel near either window: whole window rows at once.
    float acc[16] = {};
    for (int yy = y - r; yy <= y + r; ++yy) {
      const std::size_t row = static_cast<std::size_t>(yy) * w;
      const std::int16_t* l = &nl_[(row + x - r) * fp];
      const std::int16_t* q = &nrl_[(row + xr - r) * fp];
#if defined(__x86_64__)
      if (kernel_ == SssdKernel::kAvx2) {
        RowGradientSumsAvx2(l, q, (2 * r + 1) * fp, fp, acc);
        continue;
      }
#endif
      RowGradientSumsScalar(l, q, (2 * r + 1) * fp, fp, acc);
    }
    for (int k = 0; k < 8; ++k) {
      rg += acc[k];
      gg += acc[8 + k];
    }
    *rg_out = rg;
    *gg_out = gg;
    return;
  }
  for (int yy = y - r; yy <= y + r; ++yy) {
    const std::uint8_t* fl = flag_[0].get() + static_cast<std::size_t>(yy) * w;
    const std::uint8_t* fr = flag_[1].get() + static_cast<std::size_t>(yy) * w;
    for (int xl = x - r; xl <= x + r; ++xl) {
      const int xr = xl - d;
      if (xl < 1 || xl + 1 >= w || xr < 1 || xr + 1 >= w) continue;
      // Central differences need valid neighbours in both images.
      if ((fl[xl - 1] | fl[xl] | fl[xl + 1] | fr[xr - 1] | fr[xr] | fr[xr + 1]) != 0) continue;
      const std::int16_t* l = &nl_[(static_cast<std::size_t>(yy) * w + xl) * fp];
      const std::size_t k = static_cast<std::size_t>(margin_ + (w - 1 - xr));  // reversed: x + 1 is k - 1
      for (int t = 0; t < n; ++t) {
        const std::int16_t* q = &nr_[((static_cast<std::size_t>(t / 2) * h + yy) * rrow_ + k) * 2 + (t & 1)];
        // g = 4 x the mean of both central differences; res = nL - nR.
        const float g = static_cast<float>(l[t + fp] - l[t - fp] + q[-2] - q[2]);
        const float res = static_cast<float>(l[t] - q[0]);
        rg += res * g;
        gg += g * g;
      }
    }
  }
  *rg_out = rg;
  *gg_out = gg;
}

int SssdMatcher::RejectStepWindows() {
  const int w = width_, h = height_, r = config_.window_radius;
  const float step = static_cast<float>(config_.max_window_step_px);
  // Pass 1: of every pair of valid neighbours along a row or a column (the
  // next valid pixel, up to 2r+1 px on across invalid ones: an occlusion
  // band) whose disparities differ by more than the step times their
  // distance, the far one (smaller disparity). Windows of the background
  // beside a foreground edge are the ones the foreground's texture pulls
  // over; the foreground keeps its edge, so fitted extents do not shrink. A
  // slanted surface changes by a fraction of a pixel per pixel: not marked.
  std::uint8_t* jump = step_mask_.get();
  std::memset(jump, 0, static_cast<std::size_t>(w) * h);
  const int reach = 2 * r + 1;
  for (int y = 0; y < h; ++y) {
    const float* row = out_.row(y);
    for (int x = 0; x < w; ++x) {
      const float d = row[x];
      if (!IsValidDisparity(d)) continue;
      for (int k = 1; k <= reach && x + k < w; ++k) {
        if (!IsValidDisparity(row[x + k])) continue;
        if (std::abs(row[x + k] - d) > step * k)  // mark the far side
          jump[static_cast<std::size_t>(y) * w + (row[x + k] < d ? x + k : x)] = 1;
        break;
      }
      for (int k = 1; k <= reach && y + k < h; ++k) {
        const float e = out_.row(y + k)[x];
        if (!IsValidDisparity(e)) continue;
        if (std::abs(e - d) > step * k)
          jump[static_cast<std::size_t>(e < d ? y + k : y) * w + x] = 1;
        break;
      }
    }
  }
  // Pass 2: a valid pixel whose window holds a marked one straddles a depth edge.
  int rejected = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      if (!IsValidDisparity(out_.row(y)[x])) continue;
      bool straddles = false;
      for (int yy = std::max(0, y - r); yy <= std::min(h - 1, y + r) && !straddles; ++yy) {
        const std::uint8_t* j = jump + static_cast<std::size_t>(yy) * w;
        for (int xx = std::max(0, x - r); xx <= std::min(w - 1, x + r) && !straddles; ++xx) straddles = j[xx] != 0;
      }
      if (straddles) {
        out_.row(y)[x] = kInvalidDisparity;
        ++rejected;
      }
    }
  return rejected;
}

double SssdMatcher::CentreCorrelation(int x, int y, float disparity) const {
  const int w = width_, fp = 2 * pairs_, n = frames_;
  const double xr = x - static_cast<double>(disparity);
  const int x0 = static_cast<int>(std::floor(xr));
  if (x0 < 0 || x0 + 1 >= w) return -1.0;
  const float f = static_cast<float>(xr - x0);
  const std::size_t row = static_cast<std::size_t>(y) * w;
  const std::int16_t* l = &nl_[(row + x) * fp];
  const std::int16_t* q0 = &nrl_[(row + x0) * fp];
  const std::int16_t* q1 = q0 + fp;
  float lr = 0, ll = 0, rr = 0;
  for (int t = 0; t < n; ++t) {
    const float a = l[t], b = (1 - f) * q0[t] + f * q1[t];
    lr += a * b;
    ll += a * a;
    rr += b * b;
  }
  return ll > 0 && rr > 0 ? lr / std::sqrt(static_cast<double>(ll) * rr) : -1.0;
}

bool SssdMatcher::RefineSymmetric(int x, int y, int d, float* disparity) const {
  const int dmin = config_.min_disparity, dmax = dmin + config_.num_disparities - 1;
  for (int attempt = 0; attempt < 2; ++attempt) {
    double rg, gg;
    GradientSums(x, y, d, &rg, &gg);
    if (!(gg > 0)) return false;
    // r(delta) = res + delta g / 4 is zero at delta = -4 sum(res g) / sum(g g).
    const double delta = -4.0 * rg / gg;
    if (std::abs(delta) <= 0.5 || (attempt == 1 && std::abs(delta) <= 0.75)) {
      *disparity = static_cast<float>(d + delta);
      return true;
    }
    if (attempt == 1 || std::abs(delta) > 1.5) return false;
    d += delta > 0 ? 1 : -1;  // the match lies nearer the next integer: solve again there
    if (d <= dmin || d >= dmax) return false;
  }
  return false;
}

Status SssdMatcher::Match(std::span<const Gray8> left, std::span<const Gray8> right,
                          ImageView<float> disparity, MatchStats* stats, Executor* executor) {
  if (!nl_) return Status::Error(Code::kFailedPrecondition, "matcher not configured");
  if (left.size() != right.size())
    return Status::Error(Code::kInvalidArgument, "matcher: %zu left frames but %zu right", left.size(),
                         right.size());
  if (left.size() < 2 || static_cast<int>(left.size()) > max_frames_)
    return Status::Error(Code::kOutOfRange, "matcher: %zu frames, configured for 2..%d", left.size(),
                         max_frames_);
  for (std::size_t t = 0; t < left.size(); ++t) {
    if (left[t].width != width_ || left[t].height != height_ || right[t].width != width_ ||
        right[t].height != height_)
      return Status::Error(Code::kInvalidArgument, "matcher: frame %zu is not %dx%d", t, width_, height_);
  }
  if (disparity.width != width_ || disparity.height != height_)
    return Status::Error(Code::kInvalidArgument, "matcher: disparity image is not %dx%d", width_, height_);
  SerialExecutor serial;
  Executor& ex = executor ? *executor : serial;
  frames_ = static_cast<int>(left.size());
  pairs_ = (frames_ + 1) / 2;
  in_[0] = left;
  in_[1] = right;
  out_ = disparity;
  std::memset(nr_.get(), 0, sizeof(std::int16_t) * static_cast<std::size_t>(rrow_) * 2 * height_ * pairs_);
  ex.Run(2, NormalizeTask, this);

  for (int y = 0; y < height_; ++y)
    for (int x = 0; x < width_; ++x) disparity.row(y)[x] = kInvalidDisparity;
  ex.Run(band_count_, BandTask, this);

  MatchStats total;
  if (config_.max_window_step_px > 0) total.step_rejected = RejectStepWindows();
  total.unlit = prep_stats_[0].unlit;
  total.saturated = prep_stats_[0].saturated;
  for (int b = 0; b < band_count_; ++b) {
    const MatchStats& s = bands_[b].stats;
    total.valid += s.valid;
    total.lr_rejected += s.lr_rejected;
    total.edge_rejected += s.edge_rejected;
    total.weak_rejected += s.weak_rejected;
    total.flagged_rejected += s.flagged_rejected;
  }
  total.valid -= total.step_rejected;
  if (stats) *stats = total;
  return Status::Ok();
}

}  // namespace seamhead
