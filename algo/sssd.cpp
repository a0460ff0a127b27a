#include "algo/sssd.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstring>

#include "config/limits.h"

namespace seamhead {
namespace {

constexpr float kNormScale = 64.0f;  // normalized intensity unit: 1 sigma = 64
constexpr std::int32_t kInfCost = INT32_MAX;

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
    for (int dy = -r; dy <= r; ++dy) {
      const std::int32_t* src = tmp + static_cast<std::size_t>(y + dy) * w;
      for (int x = 0; x < w; ++x) dst[x] += src[x];
    }
  }
}

}  // namespace

Status SssdMatcher::Configure(int width, int height, int max_frames, const SssdConfig& c) {
  if (width < 16 || height < 16 || width > limits::kMaxImageWidth ||
      height > limits::kMaxImageHeight)
    return Status::Error(Code::kOutOfRange, "matcher: image %dx%d outside 16..%dx%d", width,
                         height, limits::kMaxImageWidth, limits::kMaxImageHeight);
  if (max_frames < 2 || max_frames > limits::kMaxPatternFrames)
    return Status::Error(Code::kOutOfRange, "matcher: %d frames, need 2..%d", max_frames,
                         limits::kMaxPatternFrames);
  if (c.window_radius < 0 || c.window_radius > limits::kMaxWindowRadius)
    return Status::Error(Code::kOutOfRange, "matcher.window_radius = %d, must be 0..%d",
                         c.window_radius, limits::kMaxWindowRadius);
  if (c.num_disparities < 3 || c.num_disparities > limits::kMaxDisparities)
    return Status::Error(Code::kOutOfRange, "matcher: %d disparities, must be 3..%d",
                         c.num_disparities, limits::kMaxDisparities);
  if (c.min_disparity <= -width || c.min_disparity >= width)
    return Status::Error(Code::kOutOfRange, "matcher: min disparity %d outside +-width",
                         c.min_disparity);
  config_ = c;
  width_ = width;
  height_ = height;
  max_frames_ = max_frames;
  const int d = c.num_disparities;
  margin_ = std::max(0, -c.min_disparity) + 1;
  rrow_ = margin_ + width + std::max(0, c.min_disparity + d) + 1;
  const std::size_t px = static_cast<std::size_t>(width) * height;
  nl_ = std::make_unique<std::int16_t[]>(px * max_frames);
  nr_ = std::make_unique<std::int16_t[]>(static_cast<std::size_t>(rrow_) * height * max_frames);
  el_ = std::make_unique<std::int32_t[]>(px);
  er_ = std::make_unique<std::int32_t[]>(px);
  elw_ = std::make_unique<std::int32_t[]>(px);
  erw_ = std::make_unique<std::int32_t[]>(px);
  tmp_ = std::make_unique<std::int32_t[]>(px);
  var_ = std::make_unique<float[]>(px);
  varw_ = std::make_unique<float[]>(px);
  fmean_ = std::make_unique<float[]>(px);
  flag_l_ = std::make_unique<std::uint8_t[]>(px);
  flag_r_ = std::make_unique<std::uint8_t[]>(px);
  const int rows = 2 * c.window_radius + 1;
  ring_ = std::make_unique<std::int32_t[]>(static_cast<std::size_t>(rows) * width * d);
  colsum_ = std::make_unique<std::int32_t[]>(static_cast<std::size_t>(width) * d);
  acc_ = std::make_unique<std::int32_t[]>(d);
  cost_ = std::make_unique<std::int32_t[]>(d);
  rbest_ = std::make_unique<std::int32_t[]>(width);
  rdisp_ = std::make_unique<std::int32_t[]>(width);
  ldisp_ = std::make_unique<std::int32_t[]>(width);
  return Status::Ok();
}

void SssdMatcher::Normalize(std::span<const Gray8> frames, bool right, MatchStats* stats) {
  const int n = frames_;
  const int w = width_, h = height_;
  std::uint8_t* flags = right ? flag_r_.get() : flag_l_.get();
  std::int32_t* energy = right ? er_.get() : el_.get();
  float* var = var_.get();
  float* mean = fmean_.get();
  // Pass 1: temporal mean, variance and validity of every pixel.
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      int sum = 0, sum2 = 0, lo = 255, hi = 0;
      for (int t = 0; t < n; ++t) {
        const int v = frames[t].row(y)[x];
        sum += v;
        sum2 += v * v;
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
      const std::size_t p = static_cast<std::size_t>(y) * w + x;
      std::uint8_t flag = 0;
      if (hi >= config_.saturation_dn) flag = 2;
      else if (hi - lo < config_.min_swing_dn) flag = 1;
      flags[p] = flag;
      mean[p] = static_cast<float>(sum) / n;
      var[p] = flag == 0 ? std::max(0.0f, static_cast<float>(sum2) / n - mean[p] * mean[p]) : 0.0f;
      if (stats && !right) {
        if (flag == 1) ++stats->unlit;
        if (flag == 2) ++stats->saturated;
      }
    }
  }
  // Pass 2: the deviation that normalizes each pixel.
  const int k = config_.normalize_radius;
  float* dev = varw_.get();
  if (k < 0) {
    for (std::size_t p = 0, np = static_cast<std::size_t>(w) * h; p < np; ++p) dev[p] = var[p];
  } else {
    // Mean variance over the valid pixels of the (2k+1)^2 neighbourhood.
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        const std::size_t p = static_cast<std::size_t>(y) * w + x;
        if (flags[p] != 0) {
          dev[p] = 0;
          continue;
        }
        float s = 0;
        int c = 0;
        for (int yy = std::max(0, y - k); yy <= std::min(h - 1, y + k); ++yy) {
          const std::size_t row = static_cast<std::size_t>(yy) * w;
          for (int xx = std::max(0, x - k); xx <= std::min(w - 1, x + k); ++xx) {
            if (flags[row + xx] != 0) continue;
            s += var[row + xx];
            ++c;
          }
        }
        dev[p] = s / c;
      }
    }
  }
  // Pass 3: normalized values in fixed point.
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const std::size_t p = static_cast<std::size_t>(y) * w + x;
      const float scale = (flags[p] == 0 && dev[p] > 0.0f) ? kNormScale / std::sqrt(dev[p]) : 0.0f;
      std::int32_t e = 0;
      for (int t = 0; t < n; ++t) {
        const float v = (frames[t].row(y)[x] - mean[p]) * scale;
        const std::int16_t q = static_cast<std::int16_t>(std::clamp(std::lround(v), -32000L, 32000L));
        e += static_cast<std::int32_t>(q) * q;
        if (right) {
          nr_[(static_cast<std::size_t>(t) * h + y) * rrow_ + margin_ + (w - 1 - x)] = q;
        } else {
          nl_[p * n + t] = q;
        }
      }
      energy[p] = e;
    }
  }
}

// Per-pixel correlation sum_t nL(x,y,t) * nR(x-d,y,t) for every x and d of row y.
void SssdMatcher::CorrelateRow(int y, std::int32_t* out) const {
  const int n = frames_, w = width_, nd = config_.num_disparities;
  for (int x = 0; x < w; ++x) {
    std::int32_t* c = out + static_cast<std::size_t>(x) * nd;
    for (int i = 0; i < nd; ++i) c[i] = 0;
    const std::int16_t* a = &nl_[(static_cast<std::size_t>(y) * w + x) * n];
    const int base = margin_ + (w - 1 - x) + config_.min_disparity;
    for (int t = 0; t < n; ++t) {
      const std::int32_t at = a[t];
      if (at == 0) continue;
      const std::int16_t* r = &nr_[(static_cast<std::size_t>(t) * height_ + y) * rrow_ + base];
      for (int i = 0; i < nd; ++i) c[i] += at * static_cast<std::int32_t>(r[i]);
    }
  }
}

Status SssdMatcher::Match(std::span<const Gray8> left, std::span<const Gray8> right,
                          ImageView<float> disparity, MatchStats* stats) {
  if (!nl_) return Status::Error(Code::kFailedPrecondition, "matcher not configured");
  if (left.size() != right.size())
    return Status::Error(Code::kInvalidArgument, "matcher: %zu left frames but %zu right",
                         left.size(), right.size());
  if (left.size() < 2 || static_cast<int>(left.size()) > max_frames_)
    return Status::Error(Code::kOutOfRange, "matcher: %zu frames, configured for 2..%d",
                         left.size(), max_frames_);
  for (std::size_t t = 0; t < left.size(); ++t) {
    if (left[t].width != width_ || left[t].height != height_ || right[t].width != width_ ||
        right[t].height != height_)
      return Status::Error(Code::kInvalidArgument, "matcher: frame %zu is not %dx%d", t, width_,
                           height_);
  }
  if (disparity.width != width_ || disparity.height != height_)
    return Status::Error(Code::kInvalidArgument, "matcher: disparity image is not %dx%d", width_,
                         height_);
  MatchStats local;
  MatchStats& st = stats ? *stats : local;
  st = MatchStats{};
  frames_ = static_cast<int>(left.size());
  const int w = width_, h = height_, r = config_.window_radius, nd = config_.num_disparities;
  const int dmin = config_.min_disparity;

  std::memset(nr_.get(), 0, sizeof(std::int16_t) * static_cast<std::size_t>(rrow_) * h * frames_);
  Normalize(left, false, &st);
  Normalize(right, true, &st);
  BoxSum(el_.get(), tmp_.get(), elw_.get(), w, h, r);
  BoxSum(er_.get(), tmp_.get(), erw_.get(), w, h, r);

  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) disparity.row(y)[x] = kInvalidDisparity;

  const int rows = 2 * r + 1;
  const std::size_t row_elems = static_cast<std::size_t>(w) * nd;
  std::int32_t* colsum = colsum_.get();
  std::memset(colsum, 0, sizeof(std::int32_t) * row_elems);
  std::int32_t* acc = acc_.get();
  std::int32_t* cost = cost_.get();

  for (int yin = 0; yin < h; ++yin) {
    std::int32_t* slot = ring_.get() + static_cast<std::size_t>(yin % rows) * row_elems;
    if (yin >= rows)
      for (std::size_t i = 0; i < row_elems; ++i) colsum[i] -= slot[i];
    CorrelateRow(yin, slot);
    for (std::size_t i = 0; i < row_elems; ++i) colsum[i] += slot[i];
    if (yin < 2 * r) continue;
    const int y = yin - r;  // output row: window rows y-r .. y+r are summed

    const std::int32_t* elw = elw_.get() + static_cast<std::size_t>(y) * w;
    const std::int32_t* erw = erw_.get() + static_cast<std::size_t>(y) * w;
    const std::uint8_t* fl = flag_l_.get() + static_cast<std::size_t>(y) * w;
    const std::uint8_t* fr = flag_r_.get() + static_cast<std::size_t>(y) * w;
    for (int x = 0; x < w; ++x) {
      rbest_[x] = kInfCost;
      rdisp_[x] = -1;
      ldisp_[x] = -1;
    }
    for (int i = 0; i < nd; ++i) acc[i] = 0;
    for (int x = 0; x < 2 * r; ++x)
      for (int i = 0; i < nd; ++i) acc[i] += colsum[static_cast<std::size_t>(x) * nd + i];
    float* out = disparity.row(y);
    for (int x = r; x + r < w; ++x) {
      const std::int32_t* add = colsum + static_cast<std::size_t>(x + r) * nd;
      for (int i = 0; i < nd; ++i) acc[i] += add[i];
      // Costs for every disparity; right positions outside the matchable
      // band are infinite.
      int best = -1;
      std::int32_t best_cost = kInfCost;
      for (int i = 0; i < nd; ++i) {
        const int xr = x - (dmin + i);
        if (xr < r || xr + r >= w) {
          cost[i] = kInfCost;
          continue;
        }
        const std::int32_t c = elw[x] + erw[xr] - 2 * acc[i];
        cost[i] = c;
        if (c < best_cost) {
          best_cost = c;
          best = i;
        }
        if (c < rbest_[xr]) {
          rbest_[xr] = c;
          rdisp_[xr] = i;
        }
      }
      const std::int32_t* sub = colsum + static_cast<std::size_t>(x - r) * nd;
      for (int i = 0; i < nd; ++i) acc[i] -= sub[i];
      ldisp_[x] = best;
      if (fl[x] != 0 || best < 0) continue;
      if (best == 0 || best == nd - 1 || cost[best - 1] == kInfCost ||
          cost[best + 1] == kInfCost) {
        ++st.edge_rejected;
        ldisp_[x] = -1;
        continue;
      }
      // Quality: correlation of the best match, and uniqueness against every
      // candidate not adjacent to it.
      const double energy = static_cast<double>(elw[x]) + erw[x - (dmin + best)];
      std::int32_t second = kInfCost;
      for (int i = 0; i < nd; ++i)
        if ((i < best - 1 || i > best + 1) && cost[i] < second) second = cost[i];
      if (energy <= 0 || 1.0 - best_cost / energy < config_.min_correlation ||
          (second != kInfCost && second - best_cost < 0.01 * config_.uniqueness_percent * energy)) {
        ++st.weak_rejected;
        ldisp_[x] = -1;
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
      const int xr = x - (dmin + ldisp_[x]);
      const bool right_ok = xr >= 0 && xr < w && fr[xr] == 0 && rdisp_[xr] >= 0;
      if (!right_ok || std::abs(rdisp_[xr] - ldisp_[x]) > config_.lr_tolerance_px) {
        out[x] = kInvalidDisparity;
        ++st.lr_rejected;
        continue;
      }
      ++st.valid;
    }
  }
  return Status::Ok();
}

}  // namespace seamhead
