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

static_assert(limits::kMaxPatternFrames <= 32, "SssdMatcher::clip_ holds one bit per frame");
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

const char* RejectionName(Rejection reason) {
  switch (reason) {
    case Rejection::kNone:
      return "none";
    case Rejection::kUnlit:
      return "unlit";
    case Rejection::kSaturated:
      return "saturated";
    case Rejection::kNoWindow:
      return "no-window";
    case Rejection::kRangeEdge:
      return "range-edge";
    case Rejection::kWeak:
      return "weak";
    case Rejection::kLeftRight:
      return "lr";
    case Rejection::kFlagged:
      return "flagged";
    case Rejection::kCentre:
      return "centre";
    case Rejection::kStep:
      return "step";
    case Rejection::kNoisy:
      return "noisy";
  }
  return "unknown";
}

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
  if (!(c.slant_min_slope >= 0))
    return Status::Error(Code::kOutOfRange, "matcher.slant_min_slope = %g, must be >= 0 (0: off)",
                         c.slant_min_slope);
  if (!(c.max_disparity_sigma_px >= 0))
    return Status::Error(Code::kOutOfRange, "matcher.max_disparity_sigma_px = %g, must be >= 0 (0: off)",
                         c.max_disparity_sigma_px);
  if (!(c.fill_min_centre_correlation >= 0 && c.fill_min_centre_correlation <= 1))
    return Status::Error(Code::kOutOfRange, "matcher.fill_min_centre_correlation = %g, must be 0..1 (0: off)",
                         c.fill_min_centre_correlation);
  if (!(c.max_clipped_fraction >= 0 && c.max_clipped_fraction < 1))
    return Status::Error(Code::kOutOfRange, "matcher.max_clipped_fraction = %g, must be 0..1 (below 1)",
                         c.max_clipped_fraction);
  if (c.max_flagged_near < 0)
    return Status::Error(Code::kOutOfRange, "matcher.max_flagged_near = %d, must be >= 0", c.max_flagged_near);
  if (c.plane_window_radius < 0 || c.plane_window_radius > limits::kMaxWindowRadius)
    return Status::Error(Code::kOutOfRange, "matcher.plane_window_radius = %d, must be 0..%d (0: off)",
                         c.plane_window_radius, limits::kMaxWindowRadius);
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
    clip_[cam] = std::make_unique<std::uint32_t[]>(px);
    var_[cam] = std::make_unique<float[]>(px);
    mean_[cam] = std::make_unique<float[]>(px);
    tmpf_[cam] = std::make_unique<float[]>(px);
    tmpi_[cam] = std::make_unique<std::int32_t[]>(px);
    rowbuf_[cam] = std::make_unique<std::int32_t[]>(4 * static_cast<std::size_t>(width));
    rowf_[cam] = std::make_unique<float[]>(width);
  }
  erw_rev_ = std::make_unique<std::int32_t[]>(px);
  reason_ = std::make_unique<std::uint8_t[]>(px);
  step_mask_.reset();
  pass1_.reset();
  cand_.reset();
  sigma_.reset();
  nrl_.reset();
  for (auto& n : near_flagged_) n.reset();
  for (auto& n : near_clip_) n.reset();
  if (c.max_window_step_px > 0) step_mask_ = std::make_unique<std::uint8_t[]>(px);
  if (c.subpixel == SubpixelMethod::kSymmetricGradient) {
    nrl_ = std::make_unique<std::int16_t[]>(px * 2 * max_pairs);
    for (int cam = 0; cam < 2; ++cam) {
      near_flagged_[cam] = std::make_unique<std::uint8_t[]>(px);
      near_clip_[cam] = std::make_unique<std::uint8_t[]>(px);
    }
    sigma_ = std::make_unique<float[]>(px);
    if (c.slant_min_slope > 0) {
      pass1_ = std::make_unique<float[]>(px);
      cand_ = std::make_unique<float[]>(px);
    }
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
    if (pass1_ && c.plane_window_radius > c.window_radius) {
      band.col_rg = std::make_unique<float[]>(width);
      band.col_gg = std::make_unique<float[]>(width);
      band.col_base = std::make_unique<std::int32_t[]>(width);
      band.col_any = std::make_unique<std::uint32_t[]>(width);
    }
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

void SssdMatcher::SlantTask(void* self, int band) {
  SssdMatcher* m = static_cast<SssdMatcher*>(self);
  m->RefineSlantedBand(m->bands_[band]);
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
  const bool symmetric = config_.subpixel == SubpixelMethod::kSymmetricGradient;
  const int max_clipped = static_cast<int>(config_.max_clipped_fraction * n);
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
    std::uint32_t* clip = clip_[cam].get() + row;
    const int sat = config_.saturation_dn;
    for (int x = 0; x < w; ++x) clip[x] = 0;
    for (int x = 0; x < w; ++x) {
      if (hi[x] < sat) continue;
      // Clipped in some frames: which, and the statistics of the others.
      std::int32_t s = 0, s2 = 0, l = 255, u = 0, m = 0;
      for (int t = 0; t < n; ++t) {
        const std::int32_t v = frames[t].row(y)[x];
        if (v >= sat) {
          clip[x] |= 1u << t;
          continue;
        }
        s += v;
        s2 += v * v;
        l = std::min(l, v);
        u = std::max(u, v);
        ++m;
      }
      if (symmetric && m >= n - max_clipped && m > 0) {  // matched on its unclipped frames
        sum[x] = s * n / m;  // scaled to n frames: the mean and variance below are those of the m
        sum2[x] = static_cast<std::int32_t>(static_cast<std::int64_t>(s2) * n / m);
        lo[x] = l;
        hi[x] = u;
      }
    }
    const float inv_n = 1.0f / n;
    for (int x = 0; x < w; ++x) {
      std::uint8_t flag = 0;
      if (hi[x] >= sat)
        flag = 2;
      else if (hi[x] - lo[x] < config_.min_swing_dn)
        flag = 1;
      flags[row + x] = flag;
      if (flag != 0) clip[x] = 0;  // only matched pixels carry a clip mask
      st.partly_clipped += flag == 0 && clip[x] != 0;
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
      if (t < n) {  // a clipped sample takes part in nothing: 0, as if the frame were absent
        const std::uint32_t* clip = clip_[cam].get() + row;
        for (int x = 0; x < w; ++x)
          if ((clip[x] >> t) & 1u) {
            const std::int32_t q = dst[x * step];
            energy[row + x] -= q * q;
            dst[x * step] = 0;
          }
      }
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
    // Both counts at once: flagged + 1024 x partly clipped (at most 255 each per box).
    const std::uint32_t* clip = clip_[cam].get();
    for (std::size_t i = 0, n = static_cast<std::size_t>(w) * h; i < n; ++i)
      cnt[i] = (flags[i] != 0) + (clip[i] != 0 ? 1024 : 0);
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
    std::uint8_t* clipped = near_clip_[cam].get();
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        int s = 0;
        for (int yy = std::max(0, y - r); yy <= std::min(h - 1, y + r); ++yy) s += box[static_cast<std::size_t>(yy) * w + x];
        clean[static_cast<std::size_t>(y) * w + x] = static_cast<std::uint8_t>(std::min(s % 1024, 255));
        clipped[static_cast<std::size_t>(y) * w + x] = static_cast<std::uint8_t>(std::min(s / 1024, 255));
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
  ClippedPairs(y_add, 1, colsum);
  if (y_sub >= 0) ClippedPairs(y_sub, -1, colsum);
}

// The cost is E_L + E_R - 2 C, and a clipped sample is 0 in its own image: the
// product in C and its own energy are gone, but the other image's sample still
// counts in that image's energy. Unpaired, it penalizes every candidate pair
// that holds the clipped pixel, and by different amounts, so the right image's
// own best match (the left-right check) turns away from the left's clipped
// pixels (box top: 2 372 of its 3 408 left-right rejections were clipped in
// some frame). Adding half the other sample's square to C for each such pair
// leaves the cost of exactly the frames in which neither pixel clips.
void SssdMatcher::ClippedPairs(int y, int sign, std::int32_t* colsum) const {
  const int w = width_, fp = 2 * pairs_, dmin = config_.min_disparity, nd = nd_pad_;
  const std::size_t row = static_cast<std::size_t>(y) * w;
  const std::uint32_t* cl = clip_[0].get() + row;
  const std::uint32_t* cr = clip_[1].get() + row;
  const std::uint8_t* fl = flag_[0].get() + row;
  for (int x = 0; x < w; ++x) {  // left pixel clipped: the right samples of its frames at every candidate
    if (cl[x] == 0 || fl[x] != 0) continue;
    std::int32_t* cs = colsum + static_cast<std::size_t>(x) * nd;
    const std::size_t base = static_cast<std::size_t>(margin_ + (w - 1 - x) + dmin);
    for (std::uint32_t m = cl[x]; m != 0; m &= m - 1) {
      const int t = __builtin_ctz(m);
      const std::int16_t* q = &nr_[((static_cast<std::size_t>(t / 2) * height_ + y) * rrow_ + base) * 2 + (t & 1)];
      for (int i = 0; i < nd; ++i) cs[i] += sign * ((q[2 * i] * q[2 * i]) >> 1);
    }
  }
  for (int xr = 0; xr < w; ++xr) {  // right pixel clipped: the left samples of its frames, x = xr + d
    if (cr[xr] == 0) continue;
    const int i0 = std::max(0, -xr - dmin), i1 = std::min(nd - 1, w - 1 - xr - dmin);
    for (int i = i0; i <= i1; ++i) {
      const int x = xr + dmin + i;
      if (fl[x] != 0) continue;  // a flagged left pixel adds nothing to its column
      const std::int16_t* l = &nl_[(row + x) * fp];
      std::int32_t c = 0;
      for (std::uint32_t m = cr[xr]; m != 0; m &= m - 1) {
        const int t = __builtin_ctz(m);
        c += (l[t] * l[t]) >> 1;
      }
      colsum[static_cast<std::size_t>(x) * nd + i] += sign * c;
    }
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
    std::uint8_t* why = reason_.get() + static_cast<std::size_t>(y) * w;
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
      static_assert(static_cast<int>(Rejection::kUnlit) == 1 && static_cast<int>(Rejection::kSaturated) == 2,
                    "the flag codes of Normalize() are the reasons");
      if (fl[x] != 0) why[x] = fl[x];
      if (fl[x] != 0 || best < 0) continue;
      ldisp[x] = best;
      if (best == i0 || best == i1) {
        why[x] = static_cast<std::uint8_t>(Rejection::kRangeEdge);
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
        why[x] = static_cast<std::uint8_t>(Rejection::kWeak);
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
        why[x] = static_cast<std::uint8_t>(Rejection::kLeftRight);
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
        why[x] = static_cast<std::uint8_t>(Rejection::kFlagged);
        ++st.flagged_rejected;
        continue;
      }
      if (config_.subpixel == SubpixelMethod::kSymmetricGradient) {
        // A refinement that leaves the integer winner by more than a pixel, or
        // finds no gradient, is evidence of a bad match: rejected, not kept
        // at the parabola's biased value.
        float refined, sigma = 0;
        const bool refined_ok = RefineSymmetric(x, y, dmin + ldisp[x], &refined, &sigma);
        if (!refined_ok || CentreCorrelation(x, y, refined) < config_.min_centre_correlation) {
          if (cand_) cand_[static_cast<std::size_t>(y) * w + x] = refined_ok ? refined : out[x];
          // The window matched, the pixel itself does not: the window straddles
          // a depth edge and its other part decided.
          out[x] = kInvalidDisparity;
          why[x] = static_cast<std::uint8_t>(Rejection::kCentre);
          ++st.weak_rejected;
          continue;
        }
        out[x] = refined;
        sigma_[static_cast<std::size_t>(y) * w + x] = sigma;
      }
      why[x] = static_cast<std::uint8_t>(Rejection::kNone);
      ++st.valid;
    }
  }
}

namespace {

// Partial sums of res g, g g and res res over n contiguous samples of a
// window row, res = l - q, g = l[+fp] - l[-fp] + q[+fp] - q[-fp]: sample i
// goes to lane i % 8 of acc[0..7] (res g), acc[8..15] (g g) and acc[16..23]
// (res res), in the same order in both kernels, so they agree bit for bit.
void RowGradientSumsScalar(const std::int16_t* l, const std::int16_t* q, int n, int fp, float* acc) {
  for (int i = 0; i < n; ++i) {
    const float g = static_cast<float>(l[i + fp] - l[i - fp] + q[i + fp] - q[i - fp]);
    const float res = static_cast<float>(l[i] - q[i]);
    acc[i % 8] += res * g;
    acc[8 + i % 8] += g * g;
    acc[16 + i % 8] += res * res;
  }
}

#if defined(__x86_64__)
__attribute__((target("avx2"))) inline __m256i Load8(const std::int16_t* p) {
  return _mm256_cvtepi16_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p)));
}

__attribute__((target("avx2"))) void RowGradientSumsAvx2(const std::int16_t* l, const std::int16_t* q, int n,
                                                         int fp, float* acc) {
  __m256 a = _mm256_loadu_ps(acc), b = _mm256_loadu_ps(acc + 8), c = _mm256_loadu_ps(acc + 16);
  const auto load = Load8;
  int i = 0;
  for (; i + 8 <= n; i += 8) {
    const __m256i gi = _mm256_add_epi32(_mm256_sub_epi32(load(l + i + fp), load(l + i - fp)),
                                        _mm256_sub_epi32(load(q + i + fp), load(q + i - fp)));
    const __m256 g = _mm256_cvtepi32_ps(gi);
    const __m256 res = _mm256_cvtepi32_ps(_mm256_sub_epi32(load(l + i), load(q + i)));
    a = _mm256_add_ps(a, _mm256_mul_ps(res, g));
    b = _mm256_add_ps(b, _mm256_mul_ps(g, g));
    c = _mm256_add_ps(c, _mm256_mul_ps(res, res));
  }
  _mm256_storeu_ps(acc, a);
  _mm256_storeu_ps(acc + 8, b);
  _mm256_storeu_ps(acc + 16, c);
  RowGradientSumsScalar(l + i, q + i, n - i, fp, acc);  // i % 8 == 0: the lanes line up
}
#endif

// One pixel's samples over the frames it shares with its partner, brought to
// zero mean and kNormScale per deviation again: value' = (value - mean) * k.
// Refused with fewer than three frames in four of `frames` (as the centre
// check), or a deviation below a quarter of the normalized unit there (nearly
// flat: the gain would amplify its noise more than 4x).
struct Renorm {
  float s = 0, s2 = 0;
  int n = 0;
  float mean = 0, k = 0;
  void Add(float v) {
    s += v;
    s2 += v * v;
    ++n;
  }
  bool Finish(int frames) {
    if (n < 2 || 4 * n < 3 * frames) return false;
    mean = s / n;
    const float var = s2 / n - mean * mean;
    if (!(var >= (kNormScale / 4) * (kNormScale / 4))) return false;
    k = kNormScale / std::sqrt(var);
    return true;
  }
  float operator()(float v) const { return (v - mean) * k; }
};

}  // namespace

// Standard deviation of a Gauss-Newton disparity from the residual left at
// the solution: var = scale * s2 / sum(g g), s2 = the residual variance per
// sample (scale: the square of the gradient's unit in px, 16 for 4x central
// differences).
float SssdMatcher::DisparitySigma(const GnSums& g, double scale) {
  if (!(g.gg > 0) || g.n < 2) return 1e9f;
  const double s2 = std::max(0.0, g.rr - g.rg * g.rg / g.gg) / (g.n - 1);
  return static_cast<float>(std::sqrt(scale * s2 / g.gg));
}

void SssdMatcher::GradientSums(int x, int y, int d, GnSums* out, int radius) const {
  const int w = width_, h = height_, r = radius < 0 ? config_.window_radius : radius, fp = 2 * pairs_, n = frames_;
  float rg = 0, gg = 0, rr = 0;
  int count = 0;
  const int xr = x - d;
  bool clean = x - r - 1 >= 0 && x + r + 1 < w && xr - r - 1 >= 0 && xr + r + 1 < w;
  if (clean && r == config_.window_radius) {
    const std::size_t i = static_cast<std::size_t>(y) * w;
    clean = near_flagged_[0][i + x] == 0 && near_flagged_[1][i + xr] == 0 && near_clip_[0][i + x] == 0 &&
            near_clip_[1][i + xr] == 0;
  } else if (clean) {  // a larger window (plane_window_radius): its rows, one column more each side
    for (int yy = y - r; yy <= y + r && clean; ++yy) {
      const std::size_t i = static_cast<std::size_t>(yy) * w;
      const std::uint8_t *fl = flag_[0].get() + i, *fr = flag_[1].get() + i;
      const std::uint32_t *cl = clip_[0].get() + i, *cr = clip_[1].get() + i;
      std::uint32_t any = 0;
      for (int k = -r - 1; k <= r + 1; ++k) any |= fl[x + k] | fr[xr + k] | cl[x + k] | cr[xr + k];
      clean = any == 0;
    }
  }
  if (clean) {
    // No flagged pixel near either window: whole window rows at once.
    float acc[24] = {};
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
      rr += acc[16 + k];
    }
    *out = GnSums{rg, gg, rr, (2 * r + 1) * (2 * r + 1) * n};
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
      // Frames clipped in any of the six pixels are left out of both images' sums.
      const std::uint32_t* cl = clip_[0].get() + static_cast<std::size_t>(yy) * w;
      const std::uint32_t* cr = clip_[1].get() + static_cast<std::size_t>(yy) * w;
      const std::uint32_t skip = cl[xl - 1] | cl[xl] | cl[xl + 1] | cr[xr - 1] | cr[xr] | cr[xr + 1];
      const std::int16_t* l = &nl_[(static_cast<std::size_t>(yy) * w + xl) * fp];
      const std::size_t k = static_cast<std::size_t>(margin_ + (w - 1 - xr));  // reversed: x + 1 is k - 1
      auto right = [&](int t) {
        return &nr_[((static_cast<std::size_t>(t / 2) * h + yy) * rrow_ + k) * 2 + (t & 1)];
      };
      if (skip == 0) {
        for (int t = 0; t < n; ++t) {
          const std::int16_t* q = right(t);
          // g = 4 x the mean of both central differences; res = nL - nR.
          const float g = static_cast<float>(l[t + fp] - l[t - fp] + q[-2] - q[2]);
          const float res = static_cast<float>(l[t] - q[0]);
          rg += res * g;
          gg += g * g;
          rr += res * res;
        }
        count += n;
        continue;
      }
      // Some frames left out: each image was normalized over its own unclipped
      // frames, so over the frames both keep they differ in offset and scale
      // (one bright frame clipped in one image: 0.23 px RMS on the box's
      // highlight). Normalized again over the common frames, as a temporal
      // ZNCC would, they agree (0.05 px, as unclipped pixels).
      // The gradient is centred too: the derivative of the zero-mean signals.
      Renorm a, b;
      float sdl = 0, sdq = 0;
      for (int t = 0; t < n; ++t)
        if (!((skip >> t) & 1u)) {
          const std::int16_t* q = right(t);
          a.Add(l[t]);
          b.Add(q[0]);
          sdl += static_cast<float>(l[t + fp] - l[t - fp]);
          sdq += static_cast<float>(q[-2] - q[2]);
        }
      if (!a.Finish(n) || !b.Finish(n)) continue;
      const float gmean = (a.k * sdl + b.k * sdq) / static_cast<float>(a.n);
      for (int t = 0; t < n; ++t) {
        if ((skip >> t) & 1u) continue;
        const std::int16_t* q = right(t);
        const float g =
            a.k * static_cast<float>(l[t + fp] - l[t - fp]) + b.k * static_cast<float>(q[-2] - q[2]) - gmean;
        const float res = a(l[t]) - b(q[0]);
        rg += res * g;
        gg += g * g;
        rr += res * res;
        ++count;
      }
      count -= 2;  // offset and gain are fitted
    }
  }
  *out = GnSums{rg, gg, rr, count};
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
        reason_[static_cast<std::size_t>(y) * w + x] = static_cast<std::uint8_t>(Rejection::kStep);
        ++rejected;
      }
    }
  return rejected;
}

bool SssdMatcher::LocalSlope(int x, int y, float dc, float* sx_out, float* sy_out) const {
  const int w = width_, h = height_, R = config_.window_radius + 1;
  const float* p = pass1_.get();
  // Least-squares plane d = a + sx u + sy v over the valid neighbours in a
  // (2R+1)^2 square that lie on the pixel's surface (within 0.5 px plus 0.75
  // px per px of distance: slopes up to about 3/4 px per px, no depth steps).
  double n = 0, su = 0, sv = 0, suu = 0, suv = 0, svv = 0, sd = 0, sud = 0, svd = 0;
  for (int v = -R; v <= R; ++v) {
    const int yy = y + v;
    if (yy < 0 || yy >= h) continue;
    const float* row = p + static_cast<std::size_t>(yy) * w;
    for (int u = -R; u <= R; ++u) {
      const int xx = x + u;
      if (xx < 0 || xx >= w || !IsValidDisparity(row[xx])) continue;
      const float dd = row[xx] - dc;
      if (std::abs(dd) > 0.5f + 0.75f * static_cast<float>(std::max(std::abs(u), std::abs(v)))) continue;
      n += 1;
      su += u;
      sv += v;
      suu += u * u;
      suv += u * v;
      svv += v * v;
      sd += dd;
      sud += u * dd;
      svd += v * dd;
    }
  }
  const int side = 2 * R + 1;
  if (n < 0.5 * side * side) return false;
  // Normal equations [n su sv; su suu suv; sv suv svv] (a, sx, sy) = (sd, sud, svd), by Cramer.
  const double m00 = n, m01 = su, m02 = sv, m11 = suu, m12 = suv, m22 = svv;
  const double c00 = m11 * m22 - m12 * m12, c01 = m02 * m12 - m01 * m22, c02 = m01 * m12 - m02 * m11;
  const double det = m00 * c00 + m01 * c01 + m02 * c02;
  if (!(det > 1e-9 * n * n * n)) return false;
  const double c11 = m00 * m22 - m02 * m02, c12 = m01 * m02 - m00 * m12, c22 = m00 * m11 - m01 * m01;
  *sx_out = static_cast<float>((c01 * sd + c11 * sud + c12 * svd) / det);
  *sy_out = static_cast<float>((c02 * sd + c12 * sud + c22 * svd) / det);
  return true;
}

// Its loops over frames vectorize; AVX2, where the CPU has it, takes twice the
// frames per instruction. Both clones do the same operations per frame in the
// same order (no FMA, no reassociation): the same bits.
SH_CLONES bool SssdMatcher::RefineSlanted(int x, int y, float sx, float sy, float* d_io, float* window_corr,
                                float* sigma, int radius, int iterations) const {
  const int w = width_, h = height_, r = radius < 0 ? config_.window_radius : radius, fp = 2 * pairs_, n = frames_;
  const std::uint8_t* flags_l = flag_[0].get();
  const std::uint8_t* flags_r = flag_[1].get();
  const std::uint32_t* clip_l = clip_[0].get();
  const std::uint32_t* clip_r = clip_[1].get();
  // In the right image the slanted surface is stretched by 1 / (1 - sx):
  // the left's gradient, divided by that, estimates the right's, and the mean
  // of both is the symmetric gradient (as in RefineSymmetric).
  // Only sx enters a divisor. A steep sy just shifts the window's rows: a face seen from above at a
  // grazing angle (the fixture's -y face, about 0.82 px/px) is measured; LocalSlope's surface test
  // (0.5 + 0.75 px per px of distance) passes slopes up to about 1.25 px/px at the default window.
  if (!(std::abs(sx) <= 0.75f && std::abs(sy) <= 1.5f)) return false;
  const float lscale = 0.5f / (1.0f - sx);
  float d = *d_io;
  for (int iter = 0; iter < iterations; ++iter) {
    // Per-frame partial sums: the loop over frames vectorizes.
    float rgt[limits::kMaxPatternFrames + 1] = {}, ggt[limits::kMaxPatternFrames + 1] = {};
    float rrt[limits::kMaxPatternFrames + 1] = {}, et[limits::kMaxPatternFrames + 1] = {};
    int used = 0, samples = 0;
    float crg = 0, cgg = 0, crr = 0, ce = 0;  // pixels with frames left out
    for (int v = -r; v <= r; ++v) {
      const int yy = y + v;
      if (yy < 0 || yy >= h) continue;
      const std::size_t row = static_cast<std::size_t>(yy) * w;
      for (int u = -r; u <= r; ++u) {
        const int xl = x + u;
        const float pos = static_cast<float>(xl) - (d + sx * u + sy * v);
        const int x0 = static_cast<int>(std::floor(pos));
        if (xl < 1 || xl + 1 >= w || x0 < 1 || x0 + 2 >= w) continue;
        if ((flags_l[row + xl - 1] | flags_l[row + xl] | flags_l[row + xl + 1] | flags_r[row + x0 - 1] |
             flags_r[row + x0] | flags_r[row + x0 + 1] | flags_r[row + x0 + 2]) != 0)
          continue;
        ++used;
        const float f = pos - static_cast<float>(x0), g0 = 1.0f - f;
        const std::int16_t* __restrict l = &nl_[(row + xl) * fp];
        const std::int16_t* __restrict q = &nrl_[(row + x0) * fp];
        const std::uint32_t skip = clip_l[row + xl - 1] | clip_l[row + xl] | clip_l[row + xl + 1] |
                                   clip_r[row + x0 - 1] | clip_r[row + x0] | clip_r[row + x0 + 1] |
                                   clip_r[row + x0 + 2];
        samples += n - __builtin_popcount(skip);  // clip bits exist for frames < n only
        if (skip != 0) {
          // Normalized again over the common frames (see GradientSums), in
          // sums of their own: the per-frame sums below skip this pixel.
          Renorm a, b;
          float sgr = 0, sgl = 0;
          for (int t = 0; t < n; ++t)
            if (!((skip >> t) & 1u)) {
              const float qm = q[t - fp], q0 = q[t], q1 = q[t + fp], q2 = q[t + 2 * fp];
              a.Add(l[t]);
              b.Add(q0 + f * (q1 - q0));
              sgr += 0.5f * (g0 * (q1 - qm) + f * (q2 - q0));
              sgl += static_cast<float>(l[t + fp] - l[t - fp]);
            }
          if (!a.Finish(n) || !b.Finish(n)) {
            samples -= n - __builtin_popcount(skip);
            --used;
            continue;
          }
          const float gmean = (0.5f * b.k * sgr + lscale * 0.5f * a.k * sgl) / static_cast<float>(a.n);
          for (int t = 0; t < n; ++t) {
            if ((skip >> t) & 1u) continue;
            const float qm = q[t - fp], q0 = q[t], q1 = q[t + fp], q2 = q[t + 2 * fp];
            const float gr = 0.5f * (g0 * (q1 - qm) + f * (q2 - q0));
            const float g =
                0.5f * b.k * gr + lscale * 0.5f * a.k * static_cast<float>(l[t + fp] - l[t - fp]) - gmean;
            const float res = a(l[t]) - b(q0 + f * (q1 - q0));
            crg += res * g;
            cgg += g * g;
            crr += res * res;
            ce += a(l[t]) * a(l[t]) + b(q0 + f * (q1 - q0)) * b(q0 + f * (q1 - q0));
          }
          samples -= 2;  // offset and gain are fitted
          continue;
        }
        for (int t = 0; t < n; ++t) {
          const float qm = q[t - fp], q0 = q[t], q1 = q[t + fp], q2 = q[t + 2 * fp];
          const float rv = q0 + f * (q1 - q0);
          // Interpolated central differences (half of each: derivatives per px).
          const float gr = 0.5f * (g0 * (q1 - qm) + f * (q2 - q0));
          const float g = 0.5f * gr + lscale * 0.5f * static_cast<float>(l[t + fp] - l[t - fp]);
          const float res = static_cast<float>(l[t]) - rv;
          rgt[t] += res * g;
          ggt[t] += g * g;
          rrt[t] += res * res;
          et[t] += static_cast<float>(l[t]) * static_cast<float>(l[t]) + rv * rv;
        }
      }
    }
    float rg = crg, gg = cgg, rr = crr, e = ce;
    for (int t = 0; t < n; ++t) {
      rg += rgt[t];
      gg += ggt[t];
      rr += rrt[t];
      e += et[t];
    }
    if (!(gg > 0) || 2 * used < (2 * r + 1) * (2 * r + 1)) return false;  // at least half the window
    if (window_corr) *window_corr = e > 0 ? 1.0f - rr / e : -1.0f;  // 1 - C / (E_L + E_R) before this step
    *sigma = DisparitySigma(GnSums{rg, gg, rr, samples}, 1.0);
    // A larger disparity samples the right image further left: the residual
    // grows by delta g, and is zero at delta = -sum(res g) / sum(g g).
    const float delta = -rg / gg;
    d += std::clamp(delta, -0.5f, 0.5f);
    if (std::abs(delta) < 0.01f) break;
  }
  *d_io = d;
  return true;
}

void SssdMatcher::PlaneWindowTask(void* self, int band) {
  auto* m = static_cast<SssdMatcher*>(self);
  m->PlaneWindowBand(m->bands_[band]);
}

bool SssdMatcher::WindowColumnSums(Band& band, int x, int y, int d, int r, GnSums* out) const {
  const int w = width_, fp = 2 * pairs_;
  const int xr = x - d;
  // GradientSums' clean window: its rows, one column more each side, in both images.
  if (x - r - 1 < 0 || x + r + 1 >= w || xr - r - 1 < 0 || xr + r + 1 >= w) return false;
  std::uint32_t any = 0;
  for (int xc = x - r - 1; xc <= x + r + 1; ++xc) {
    if (band.col_base[xc] != d) {
      // The column's 2r+1 pixels: sums of res g and g g over their frames as
      // RowGradientSums takes them, and whether any is flagged or clipped.
      std::uint32_t flagged = 0;
      float rg = 0, gg = 0;
      const int xq = xc - d;
      const bool inside = xc >= 1 && xc + 1 < w && xq >= 1 && xq + 1 < w;  // its central differences
      for (int yy = y - r; yy <= y + r; ++yy) {
        const std::size_t row = static_cast<std::size_t>(yy) * w;
        flagged |= flag_[0][row + xc] | flag_[1][row + xq] | clip_[0][row + xc] | clip_[1][row + xq];
        if (!inside) continue;
        const std::int16_t* l = &nl_[(row + xc) * fp];
        const std::int16_t* q = &nrl_[(row + xq) * fp];
        for (int i = 0; i < fp; ++i) {
          const float g = static_cast<float>(l[i + fp] - l[i - fp] + q[i + fp] - q[i - fp]);
          const float res = static_cast<float>(l[i] - q[i]);
          rg += res * g;
          gg += g * g;
        }
      }
      band.col_rg[xc] = rg;
      band.col_gg[xc] = gg;
      band.col_any[xc] = flagged;
      band.col_base[xc] = d;
    }
    any |= band.col_any[xc];
  }
  if (any != 0) return false;
  float rg = 0, gg = 0;
  for (int xc = x - r; xc <= x + r; ++xc) {
    rg += band.col_rg[xc];
    gg += band.col_gg[xc];
  }
  *out = GnSums{rg, gg, 0, (2 * r + 1) * (2 * r + 1) * frames_};
  return true;
}

void SssdMatcher::PlaneWindowBand(Band& band) {
  const int w = width_, h = height_, R = config_.plane_window_radius;
  constexpr int kMaxGrid = 2 * limits::kMaxWindowRadius + 1;
  // Every pixel of the larger window within this of the pixel's local plane:
  // one smooth surface, no depth edge, no outlier (the first pass's noise is
  // about 0.06 px). 0.5 px let the blurred first pass across a 1.2 px step,
  // below the depth-edge guard, pass as a plane, and the 9x9 window smeared
  // it: 0.25 -> 0.33 px RMS there (`Sssd.PlaneWindowLeavesSmallStepsAlone`).
  constexpr float kOnPlanePx = 0.25f;
  // The curvature grid's points, from its fitted quadric (they are 3 px apart:
  // a step shows as a jump, not a blur).
  constexpr float kOnQuadricPx = 0.5f;
  // The slanted window starts from its 5x5 solution; one Gauss-Newton step
  // is not enough on the synthetic 0.2 and 0.82 px/px planes (0.021 -> 0.025
  // px RMS): up to three, as in the first pass.
  constexpr int kSlantedSteps = 3;
  const float* p = pass1_.get();  // the map before this pass; it writes out_ only
  const float min_slope = static_cast<float>(config_.slant_min_slope);
  const float m2 = static_cast<float>(R * (R + 1)) / 3.0f;  // the mean of u^2 over -R..R
  float q_norm = 0;                                         // sum over the window of (u^2 - m2)^2
  for (int v = -R; v <= R; ++v)
    for (int u = -R; u <= R; ++u)
      q_norm += (static_cast<float>(u * u) - m2) * (static_cast<float>(u * u) - m2);
  constexpr int G = 3;  // the curvature grid's step, px
  const int side = 2 * R + 1;
  float ulin[kMaxGrid], uquad[kMaxGrid];  // u and u^2 - m2 per grid column
  for (int i = 0; i < side; ++i) {
    ulin[i] = static_cast<float>(i - R);
    uquad[i] = ulin[i] * ulin[i] - m2;
  }
  int refined = 0, recovered = 0;
  const float max_sigma = static_cast<float>(config_.max_disparity_sigma_px);
  band.columns_used = 0;
  for (int y = std::max(band.y0, R); y < std::min(band.y1, h - R); ++y) {
    float* out = out_.row(y);
    std::fill(band.col_base.get(), band.col_base.get() + w, kNoColumn);  // the row's columns are new
    for (int x = R + 2; x < w - R - 2; ++x) {
      const float d0 = p[static_cast<std::size_t>(y) * w + x];
      if (!IsValidDisparity(d0)) continue;
      // The window's plane from the differences across it, edge to edge in
      // every row and column (their noise is about 0.01 px/px at R = 4).
      // Where the window is slanted, LocalSlope's 7x7 fit replaces it, the
      // slope the first pass's slanted window held.
      const float* c = p + static_cast<std::size_t>(y) * w + x;
      const std::ptrdiff_t wr = w;
      float sx = 0, sy = 0;
      bool on_plane = true;
      for (int k = -R; k <= R && on_plane; ++k) {
        const float a = c[k * wr - R], b = c[k * wr + R], e = c[k - R * wr], f = c[k + R * wr];
        on_plane = IsValidDisparity(a) && IsValidDisparity(b) && IsValidDisparity(e) && IsValidDisparity(f);
        sx += b - a;
        sy += f - e;
      }
      if (!on_plane) continue;
      sx /= static_cast<float>(2 * R * (2 * R + 1));
      sy /= static_cast<float>(2 * R * (2 * R + 1));
      // Row by row, without a branch inside a row (it vectorizes). An invalid
      // value (kInvalidDisparity) is never within kOnPlanePx of a plane through
      // the valid d0 with slopes from valid values: the test covers it.
      for (int v = -R; v <= R && on_plane; ++v) {
        const float* row = c + v * wr;
        const float at = d0 + sy * static_cast<float>(v);
        bool ok = true;
        for (int u = -R; u <= R; ++u) ok &= std::abs(row[u] - (at + sx * static_cast<float>(u))) <= kOnPlanePx;
        on_plane = ok;
      }
      if (!on_plane) continue;
      // The surface's curvature, d = ... + a u^2 + b v^2, by least squares on
      // a grid of every third pixel over three times the window (the terms
      // separate on a full square grid): the first pass's noise is correlated
      // over its 5x5 windows, so the window's own pixels estimate it poorly
      // (every pixel of the 9x9: the plate 0.044 -> 0.059 mm RMS; every third
      // of 25x25: 0.045 mm). Where that grid leaves the image or a valid
      // surface, or a grid point lies more than kOnQuadricPx off the fitted
      // quadric (a step, an outlier), no correction. Each grid row's sums
      // first (without a branch: they vectorize), then the rows' terms.
      float s0 = 0, su = 0, sv = 0, qu = 0, qv = 0, quv = 0;
      bool curved_ok = !(y < G * R || y >= h - G * R || x < G * R || x >= w - G * R);
      float grid[kMaxGrid * kMaxGrid];
      for (int v = -R; v <= R && curved_ok; ++v) {
        const float* row = c + G * v * wr;
        float* g = grid + (v + R) * side;
        bool valid = true;
        for (int u = -R; u <= R; ++u) {
          valid &= IsValidDisparity(row[G * u]);
          g[u + R] = row[G * u] - d0;
        }
        curved_ok = valid;
      }
      if (curved_ok) {
        for (int v = -R; v <= R; ++v) {
          const float* g = grid + (v + R) * side;
          float r0 = 0, r1 = 0, r2 = 0;
          for (int i = 0; i < side; ++i) {
            r0 += g[i];
            r1 += ulin[i] * g[i];
            r2 += uquad[i] * g[i];
          }
          const float fv = static_cast<float>(v);
          s0 += r0;
          su += r1;
          sv += fv * r0;
          qu += r2;
          qv += (fv * fv - m2) * r0;
          quv += fv * r1;
        }
        // the six terms separate on the full square grid
        const float n_grid = static_cast<float>(side * side), l_norm = n_grid * m2;
        const float c0 = s0 / n_grid, cu = su / l_norm, cv = sv / l_norm, cuu = qu / q_norm, cvv = qv / q_norm,
                    cuv = quv / (l_norm * m2);
        for (int v = -R; v <= R && curved_ok; ++v) {
          const float fv = static_cast<float>(v);
          const float at = c0 + cv * fv + cvv * (fv * fv - m2), slope = cu + cuv * fv;
          const float* g = grid + (v + R) * side;
          bool ok = true;
          for (int i = 0; i < side; ++i) ok &= std::abs(g[i] - (at + slope * ulin[i] + cuu * uquad[i])) <= kOnQuadricPx;
          curved_ok = ok;
        }
      }
      // One shift (or one plane) over a curved window measures the window's
      // mean disparity, which lies off the centre's by the mean of the
      // quadratic terms, m2 (a + b): 3.3x the 5x5 window's at R = 4 (the
      // saddle's branch pipe: mean -0.008 -> -0.023 mm uncorrected, -0.010 mm
      // corrected). Subtracted.
      const float curvature_bias = curved_ok ? m2 * (qu + qv) / (G * G * q_norm) : 0.0f;  // a, b per px^2
      float d = d0;
      const std::size_t idx = static_cast<std::size_t>(y) * w + x;
      const bool noisy = reason_[idx] == static_cast<std::uint8_t>(Rejection::kNoisy);
      if (std::max(std::abs(sx), std::abs(sy)) >= min_slope) {
        // Slanted: the slanted window, as the first pass measured it, larger.
        float sigma;
        if (!LocalSlope(x, y, d0, &sx, &sy) ||
            !RefineSlanted(x, y, sx, sy, &d, nullptr, &sigma, R, kSlantedSteps))
          continue;
        if (noisy && !(sigma <= max_sigma)) continue;
      } else {
        // The one-shift symmetric step of RefineSymmetric over the larger window:
        // from the row's cached window columns where no pixel near the window
        // is flagged or clipped, else GradientSums' exact path. A pixel too
        // noisy for the 5x5 window takes the exact path, which sums res res
        // too, for the 9x9 window's own deviation estimate.
        const int base = static_cast<int>(std::lround(d0));
        GnSums g;
        if (!noisy && window_columns_ && WindowColumnSums(band, x, y, base, R, &g))
          ++band.columns_used;
        else
          GradientSums(x, y, base, &g, R);
        if (!(g.gg > 0)) continue;
        const double delta = -4.0 * g.rg / g.gg;
        if (std::abs(delta) > 0.75) continue;
        if (noisy && !(DisparitySigma(g, 16.0) <= max_sigma)) continue;
        d = static_cast<float>(base + delta);
      }
      d -= curvature_bias;
      // A larger window of the same surface moves a measurement by its noise,
      // not by half a pixel: anything more keeps the first value.
      if (std::abs(d - d0) > 0.5f) continue;
      out[x] = d;
      ++refined;
      if (noisy) {
        reason_[idx] = static_cast<std::uint8_t>(Rejection::kNone);
        ++recovered;
      }
    }
  }
  band.stats.plane_window = refined;
  band.noisy_recovered = recovered;
}

void SssdMatcher::FillTask(void* self, int band) {
  SssdMatcher* m = static_cast<SssdMatcher*>(self);
  m->FillBand(m->bands_[band], band == 0, band == m->band_count_ - 1);
}

void SssdMatcher::FillBand(Band& band, bool first, bool last) {
  const int w = width_, h = height_, r = config_.window_radius, reach = r + 1, far = 4 * reach;
  const float min_centre = static_cast<float>(config_.fill_min_centre_correlation);
  const float max_spread = static_cast<float>(std::max(1.0, config_.max_window_step_px));
  const float max_sigma = config_.max_disparity_sigma_px > 0 ? static_cast<float>(config_.max_disparity_sigma_px) : 1e30f;
  const std::uint8_t* flags_l = flag_[0].get();
  const std::uint8_t* flags_r = flag_[1].get();
  const float* snap = pass1_.get();  // the guarded map; this pass writes out_ only
  int filled = 0;
  const int y_begin = first ? 0 : band.y0, y_end = last ? h : band.y1;
  static constexpr int kDir[8][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}, {1, 1}, {-1, -1}, {1, -1}, {-1, 1}};
  struct Proposal {
    int qx, qy;
    float sx, sy, pred;
  };
  for (int y = y_begin; y < y_end; ++y) {
    const float* srow = snap + static_cast<std::size_t>(y) * w;
    const float* sg = sigma_.get() + static_cast<std::size_t>(y) * w;
    float* out = out_.row(y);
    for (int x = 0; x < w; ++x) {
      // Unlit and saturated pixels have nothing to match (partly clipped ones
      // are not flagged: CentreCorrelation leaves their clipped frames out);
      // those the noise guard rejected were measured and found too noisy.
      if (IsValidDisparity(srow[x]) || flags_l[static_cast<std::size_t>(y) * w + x] != 0 || sg[x] > max_sigma)
        continue;
      // Proposals: the nearest valid pixel in each of 8 directions within
      // reach, continued to (x, y) along its local plane.
      // A direction is closed when it finds a valid pixel within 4x reach
      // (nearer ones propose, farther ones only join the spread check), a
      // saturated pixel within reach (a highlight, not a depth edge) or the
      // image's border. Every direction must be (a hole among measured
      // pixels of one surface), unless the pixel lies where no window fits
      // (within the window radius of either image's border): not at the end
      // of a band of invalid pixels that may hide a depth edge.
      Proposal props[8];
      int np = 0;
      float lo = 1e30f, hi = -1e30f;  // the spread of the surfaces around
      bool enclosed = true;
      for (const auto& dir : kDir) {
        bool closed = false;
        for (int k = 1; k <= far; ++k) {
          const int xx = x + k * dir[0], yy = y + k * dir[1];
          if (xx < 0 || xx >= w || yy < 0 || yy >= h) {
            closed = true;
            break;
          }
          const float dv = snap[static_cast<std::size_t>(yy) * w + xx];
          if (IsValidDisparity(dv)) {
            closed = true;
            float sx = 0, sy = 0;
            if (!LocalSlope(xx, yy, dv, &sx, &sy)) sx = sy = 0;
            const float e = dv + sx * static_cast<float>(x - xx) + sy * static_cast<float>(y - yy);
            lo = std::min(lo, e);
            hi = std::max(hi, e);
            if (k <= reach) props[np++] = Proposal{xx, yy, sx, sy, e};  // near enough to propose
            break;
          }
          if (k <= reach && flags_l[static_cast<std::size_t>(yy) * w + xx] == 2) {
            closed = true;
            break;
          }
        }
        enclosed &= closed;
      }
      // Neighbours on two surfaces: the pixel lies at a depth edge, where it
      // sees both, and its temporal code can match either (points on one
      // projector plane share it). Left invalid.
      if (np == 0 || hi - lo > max_spread) continue;
      auto no_window = [&](float d) {
        const float xr = static_cast<float>(x) - d;
        return x < r || x >= w - r || y < r || y >= h - r || xr < r + 1 || xr > w - r - 2;
      };
      if (!enclosed && !no_window(lo) && !no_window(hi)) continue;
      float best_corr = min_centre, best_d = kInvalidDisparity;
      for (int i = 0; i < np; ++i) {
        const Proposal& pr = props[i];
        const float sx = pr.sx, sy = pr.sy, pred = pr.pred;
        // The window sits on the neighbour's side (its centre up to r px
        // toward it), inside both images.
        int cx = std::clamp(x + std::clamp(pr.qx - x, -r, r), r + 1, w - r - 2);
        const int cy = std::clamp(y + std::clamp(pr.qy - y, -r, r), r, h - r - 1);
        // Next to the right image's border, up to 2r px further in, so that
        // its window there fits too.
        const float xr_pred = static_cast<float>(x) - pred;
        if (xr_pred < r + 1) cx = std::min(std::max(cx, x + static_cast<int>(std::ceil(r + 1 - xr_pred))), x + 2 * r);
        if (xr_pred > w - r - 2) cx = std::max(std::min(cx, x - static_cast<int>(std::ceil(xr_pred - (w - r - 2)))), x - 2 * r);
        cx = std::clamp(cx, r + 1, w - r - 2);
        const float dc0 = pred + sx * static_cast<float>(cx - x) + sy * static_cast<float>(cy - y);
        if (cx - dc0 < r + 1 || cx - dc0 > w - r - 2) continue;
        float dc = dc0, corr, sigma;
        if (!RefineSlanted(cx, cy, sx, sy, &dc, &corr, &sigma) || corr < config_.min_correlation ||
            sigma > max_sigma)
          continue;
        const float d = dc + sx * static_cast<float>(x - cx) + sy * static_cast<float>(y - cy);
        if (std::abs(d - pred) > 0.5f) continue;
        const int xr0 = static_cast<int>(std::floor(static_cast<float>(x) - d));
        if (xr0 < 0 || xr0 + 1 >= w) continue;
        const std::uint8_t fr = flags_r[static_cast<std::size_t>(y) * w + xr0] |
                                flags_r[static_cast<std::size_t>(y) * w + xr0 + 1];
        if (fr != 0) continue;  // its match is unlit or saturated in the right image
        auto corr_at = [&](float dd) { return static_cast<float>(CentreCorrelation(x, y, dd)); };
        const float centre = corr_at(d);
        // The pixel's own correlation must peak there, not a pixel either
        // side: in a slit or beside a step the neighbours' plane is near, not
        // right, and a saw-tooth code a pixel or two off still correlates well.
        if (centre <= best_corr || corr_at(d - 1.0f) >= centre || corr_at(d + 1.0f) >= centre) continue;
        best_corr = centre;
        best_d = d;
      }
      if (!IsValidDisparity(best_d) || (!enclosed && !no_window(best_d))) continue;
      out[x] = best_d;
      reason_[static_cast<std::size_t>(y) * w + x] = static_cast<std::uint8_t>(Rejection::kNone);
      ++filled;
    }
  }
  band.stats.filled = filled;
}

void SssdMatcher::RefineSlantedBand(Band& band) {
  const int w = width_;
  const float min_slope = static_cast<float>(config_.slant_min_slope);
  const int quick = config_.window_radius + 1;
  const float quick_limit = 0.8f * min_slope * 2 * quick;  // 0.8 of the slope over 2 quick px
  int slanted = 0, recovered = 0;
  for (int y = band.y0; y < band.y1; ++y) {
    const float* p = pass1_.get() + static_cast<std::size_t>(y) * w;
    const float* cand = cand_.get() + static_cast<std::size_t>(y) * w;
    float* out = out_.row(y);
    for (int x = 0; x < w; ++x) {
      // Valid pixels, and those whose window matched but whose one-shift
      // refinement or centre check failed: on a slanted surface that is the
      // slant's doing, and the slanted window may measure them.
      const bool valid = IsValidDisparity(p[x]);
      if (!valid && !IsValidDisparity(cand[x])) continue;
      const float d0 = valid ? p[x] : cand[x];
      if (x >= quick && x + quick < w && y >= quick && y + quick < height_) {
        // Most pixels are far from slanted: differences across +-(r + 1) px
        // say so without the plane fit (their noise is about 0.015 px/px).
        const float xm = p[x - quick], xp = p[x + quick];
        const float ym = p[x - static_cast<std::ptrdiff_t>(quick) * w], yp = p[x + static_cast<std::ptrdiff_t>(quick) * w];
        if (IsValidDisparity(xm) && IsValidDisparity(xp) && IsValidDisparity(ym) && IsValidDisparity(yp) &&
            std::abs(xp - xm) < quick_limit && std::abs(yp - ym) < quick_limit)
          continue;
      }
      float sx, sy;
      if (!LocalSlope(x, y, d0, &sx, &sy) || std::max(std::abs(sx), std::abs(sy)) < min_slope) continue;
      float d = d0, sigma;
      if (!RefineSlanted(x, y, sx, sy, &d, nullptr, &sigma) || std::abs(d - d0) > 1.0f) continue;  // keeps the first pass
      if (!valid && CentreCorrelation(x, y, d) < config_.min_centre_correlation) continue;
      out[x] = d;
      sigma_[static_cast<std::size_t>(y) * w + x] = sigma;
      reason_[static_cast<std::size_t>(y) * w + x] = static_cast<std::uint8_t>(Rejection::kNone);
      ++slanted;
      recovered += !valid;
    }
  }
  band.stats.slanted = slanted;
  band.stats.valid += recovered;
  band.stats.weak_rejected -= recovered;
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
  const std::uint32_t skip = clip_[0][row + x] | clip_[1][row + x0] | clip_[1][row + x0 + 1];
  if (4 * (n - __builtin_popcount(skip)) < 3 * n) return -1.0;  // at least three frames in four, as unclipped
  float lr = 0, ll = 0, rr = 0, sa = 0, sb = 0;
  int used = 0;
  for (int t = 0; t < n; ++t) {
    if ((skip >> t) & 1u) continue;  // frames clipped in either image say nothing
    const float a = l[t], b = (1 - f) * q0[t] + f * q1[t];
    lr += a * b;
    ll += a * a;
    rr += b * b;
    sa += a;
    sb += b;
    ++used;
  }
  if (skip != 0) {  // zero mean over the common frames (see GradientSums)
    lr -= sa * sb / used;
    ll -= sa * sa / used;
    rr -= sb * sb / used;
  }
  // Nearly flat over its frames (below 1 unit per frame, rounding's size): nothing to correlate.
  if (!(ll > used && rr > used)) return -1.0;
  return std::clamp(lr / std::sqrt(static_cast<double>(ll) * rr), -1.0, 1.0);
}

bool SssdMatcher::RefineSymmetric(int x, int y, int d, float* disparity, float* sigma) const {
  const int dmin = config_.min_disparity, dmax = dmin + config_.num_disparities - 1;
  for (int attempt = 0; attempt < 2; ++attempt) {
    GnSums g;
    GradientSums(x, y, d, &g);
    if (!(g.gg > 0)) return false;
    // r(delta) = res + delta g / 4 is zero at delta = -4 sum(res g) / sum(g g).
    const double delta = -4.0 * g.rg / g.gg;
    if (std::abs(delta) <= 0.5 || (attempt == 1 && std::abs(delta) <= 0.75)) {
      *disparity = static_cast<float>(d + delta);
      *sigma = DisparitySigma(g, 16.0);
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
  std::memset(reason_.get(), static_cast<int>(Rejection::kNoWindow), static_cast<std::size_t>(width_) * height_);
  if (cand_) std::fill(cand_.get(), cand_.get() + static_cast<std::size_t>(width_) * height_, kInvalidDisparity);
  if (sigma_) std::fill(sigma_.get(), sigma_.get() + static_cast<std::size_t>(width_) * height_, 0.0f);
  ex.Run(band_count_, BandTask, this);
  for (int b = 0; b < band_count_; ++b) bands_[b].stats.slanted = 0;
  if (pass1_) {
    for (int y = 0; y < height_; ++y)
      std::memcpy(pass1_.get() + static_cast<std::size_t>(y) * width_, disparity.row(y), sizeof(float) * width_);
    ex.Run(band_count_, SlantTask, this);
  }

  MatchStats total;
  if (config_.max_window_step_px > 0) total.step_rejected = RejectStepWindows();
  if (sigma_ && config_.max_disparity_sigma_px > 0) {
    // Too noisy to be a measurement (dark, low-contrast, defocused): invalid,
    // not guessed. After the depth-edge guard, whose jumps need every pixel.
    const float max_sigma = static_cast<float>(config_.max_disparity_sigma_px);
    // Their values are kept (in cand_, free after the slanted pass): the plane
    // window may measure them again with its larger window (PlaneWindowBand).
    const bool keep = cand_ && config_.plane_window_radius > config_.window_radius;
    if (keep) std::fill(cand_.get(), cand_.get() + static_cast<std::size_t>(width_) * height_, kInvalidDisparity);
    for (int y = 0; y < height_; ++y) {
      float* row = disparity.row(y);
      const float* sg = sigma_.get() + static_cast<std::size_t>(y) * width_;
      for (int x = 0; x < width_; ++x)
        if (IsValidDisparity(row[x]) && sg[x] > max_sigma) {
          if (keep) cand_[static_cast<std::size_t>(y) * width_ + x] = row[x];
          row[x] = kInvalidDisparity;
          reason_[static_cast<std::size_t>(y) * width_ + x] = static_cast<std::uint8_t>(Rejection::kNoisy);
          ++total.noisy_rejected;
        }
    }
  }
  for (int b = 0; b < band_count_; ++b) bands_[b].stats.filled = 0;
  if (pass1_ && config_.fill_min_centre_correlation > 0) {
    for (int y = 0; y < height_; ++y)
      std::memcpy(pass1_.get() + static_cast<std::size_t>(y) * width_, disparity.row(y), sizeof(float) * width_);
    ex.Run(band_count_, FillTask, this);
  }
  for (int b = 0; b < band_count_; ++b) {
    bands_[b].stats.plane_window = 0;
    bands_[b].columns_used = 0;
  }
  if (pass1_ && config_.plane_window_radius > config_.window_radius) {  // not above it: off
    // Last: every measurement, filled ones too, may be measured again; none is
    // removed, and a pixel the noise guard rejected is added back when the
    // larger window measures it within max_disparity_sigma_px.
    for (int y = 0; y < height_; ++y)
      std::memcpy(pass1_.get() + static_cast<std::size_t>(y) * width_, disparity.row(y), sizeof(float) * width_);
    // The noise guard's rejections take part with their values: as neighbours
    // in the plane and curvature tests, and to be measured again themselves.
    if (cand_ && sigma_ && config_.max_disparity_sigma_px > 0) {
      const std::size_t px = static_cast<std::size_t>(width_) * height_;
      for (std::size_t i = 0; i < px; ++i)
        if (reason_[i] == static_cast<std::uint8_t>(Rejection::kNoisy) && IsValidDisparity(cand_[i])) pass1_[i] = cand_[i];
    }
    ex.Run(band_count_, PlaneWindowTask, this);
    for (int b = 0; b < band_count_; ++b) total.noisy_rejected -= bands_[b].noisy_recovered;
  }
  total.unlit = prep_stats_[0].unlit;
  total.partly_clipped = prep_stats_[0].partly_clipped;
  total.saturated = prep_stats_[0].saturated;
  for (int b = 0; b < band_count_; ++b) {
    const MatchStats& s = bands_[b].stats;
    total.valid += s.valid;
    total.lr_rejected += s.lr_rejected;
    total.edge_rejected += s.edge_rejected;
    total.weak_rejected += s.weak_rejected;
    total.flagged_rejected += s.flagged_rejected;
    total.slanted += s.slanted;
    total.filled += s.filled;
    total.plane_window += s.plane_window;
  }
  window_columns_used_ = 0;
  for (int b = 0; b < band_count_; ++b) window_columns_used_ += bands_[b].columns_used;
  total.valid -= total.step_rejected + total.noisy_rejected;  // both come after the bands, on valid pixels
  total.valid += total.filled;
  if (stats) *stats = total;
  return Status::Ok();
}

}  // namespace seamhead
