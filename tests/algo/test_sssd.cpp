// Spacetime matcher on synthetic sequences with exactly known disparity.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <cstring>
#include <random>
#include <set>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "algo/core/executor.h"
#include "algo/sssd.h"
#include "config/limits.h"

namespace seamhead::test_sssd {
namespace {

constexpr int kW = 320, kH = 96;

// A band-limited random texture per frame: sum of sinusoids along x, slowly
// varying along y. Continuous in x, so any subpixel shift is exact.
struct Texture {
  struct Wave {
    double kx, ky, phase, amp;
  };
  std::vector<std::vector<Wave>> frames;
  Texture(int n, unsigned seed, double min_period = 6, double max_period = 120) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(0, 1);
    frames.resize(n);
    for (auto& f : frames)
      for (int k = 0; k < 6; ++k)
        f.push_back({2 * M_PI / (min_period + (max_period - min_period) * u(rng)),
                     2 * M_PI / (200 + 400 * u(rng)), 2 * M_PI * u(rng), 0.5 + u(rng)});
  }
  double operator()(int t, double x, double y) const {
    double s = 0, a = 0;
    for (const Wave& w : frames[t]) {
      s += w.amp * std::sin(w.kx * x + w.ky * y + w.phase);
      a += w.amp;
    }
    return 128 + 90 * s / a;
  }
};

struct Sequence {
  int n;
  std::vector<std::vector<std::uint8_t>> left, right;
  std::vector<Gray8> lv, rv;
  explicit Sequence(int frames) : n(frames), left(frames, std::vector<std::uint8_t>(kW * kH)), right(left) {}
  void Views() {
    lv.clear();
    rv.clear();
    for (int t = 0; t < n; ++t) {
      lv.push_back({left[t].data(), kW, kH, kW});
      rv.push_back({right[t].data(), kW, kH, kW});
    }
  }
  // left(x) = f(x), right(x) = gain * f(x + d) + offset
  void Fill(const std::function<double(int, double, double)>& f, double d, double gain = 1,
            double offset = 0) {
    std::mt19937 rng(3);
    std::normal_distribution<double> noise(0, 1.0);
    for (int t = 0; t < n; ++t)
      for (int y = 0; y < kH; ++y)
        for (int x = 0; x < kW; ++x) {
          left[t][y * kW + x] =
              static_cast<std::uint8_t>(std::clamp(std::lround(f(t, x, y) + noise(rng)), 0L, 255L));
          right[t][y * kW + x] = static_cast<std::uint8_t>(
              std::clamp(std::lround(gain * f(t, x + d, y) + offset + noise(rng)), 0L, 255L));
        }
    Views();
  }
};

struct MatchRun {
  std::vector<float> disp = std::vector<float>(kW * kH);
  std::vector<std::uint8_t> why = std::vector<std::uint8_t>(kW * kH);  // SssdMatcher::reasons()
  MatchStats stats;
  Status status;
  int Count(Rejection r) const { return static_cast<int>(std::count(why.begin(), why.end(), static_cast<std::uint8_t>(r))); }
};

// Every match: a pixel has a disparity exactly where its reason is kNone, and
// each reason is counted in its MatchStats field (exactly when the fill, which
// measures rejected pixels again, measured none).
void CheckReasons(const MatchRun& r) {
  int mismatched = 0;
  for (int i = 0; i < kW * kH; ++i) mismatched += IsValidDisparity(r.disp[i]) != (r.why[i] == 0);
  EXPECT_EQ(mismatched, 0) << "pixels whose reason disagrees with their disparity";
  const MatchStats& st = r.stats;
  EXPECT_EQ(r.Count(Rejection::kNone), st.valid);
  const std::pair<Rejection, int> counted[] = {
      {Rejection::kUnlit, st.unlit},         {Rejection::kSaturated, st.saturated},
      {Rejection::kRangeEdge, st.edge_rejected}, {Rejection::kLeftRight, st.lr_rejected},
      {Rejection::kFlagged, st.flagged_rejected}, {Rejection::kStep, st.step_rejected},
      {Rejection::kNoisy, st.noisy_rejected}};
  for (const auto& [reason, stat] : counted) {
    // Unlit and saturated pixels of the border columns are counted, but their reason is kNoWindow.
    if (st.filled == 0 && reason != Rejection::kUnlit && reason != Rejection::kSaturated)
      EXPECT_EQ(r.Count(reason), stat) << "reason " << static_cast<int>(reason);
    else
      EXPECT_LE(r.Count(reason), stat) << "reason " << static_cast<int>(reason);
  }
  const int weak = r.Count(Rejection::kWeak) + r.Count(Rejection::kCentre);
  if (st.filled == 0)
    EXPECT_EQ(weak, st.weak_rejected);
  else
    EXPECT_LE(weak, st.weak_rejected);
  // The fill measures rejected pixels again: the counts fall short of the stats by at most what it filled.
  int short_by = st.weak_rejected - weak;
  for (const auto& [reason, stat] : counted)
    if (reason != Rejection::kUnlit && reason != Rejection::kSaturated) short_by += stat - r.Count(reason);
  EXPECT_LE(short_by, st.filled);
}

// One match in `bands` bands on `ex` (nullptr: serially), its reasons copied and checked.
MatchRun MatchWith(Sequence& s, SssdConfig c, int bands, Executor* ex) {
  SssdMatcher m;
  MatchRun r;
  r.status = m.Configure(kW, kH, s.n, c, bands);
  if (!r.status.ok()) return r;
  EXPECT_EQ(m.kernel() == SssdKernel::kAuto, false);
  r.status = m.Match(s.lv, s.rv, {r.disp.data(), kW, kH, kW}, &r.stats, ex);
  const ImageView<const std::uint8_t> why = m.reasons();
  for (int y = 0; y < kH; ++y) std::copy(why.row(y), why.row(y) + kW, r.why.begin() + y * kW);
  if (r.status.ok()) CheckReasons(r);
  return r;
}

MatchRun Match(Sequence& s, SssdConfig c) { return MatchWith(s, c, 1, nullptr); }

// Fraction of interior pixels valid, and the largest |error| among them.
void Check(const MatchRun& r, double truth, double* valid, double* max_err, double* rms) {
  int n = 0, ok = 0;
  double worst = 0, s2 = 0;
  for (int y = 4; y < kH - 4; ++y)
    for (int x = 80; x < kW - 8; ++x) {
      ++n;
      const float d = r.disp[y * kW + x];
      if (!IsValidDisparity(d)) continue;
      ++ok;
      worst = std::max(worst, std::abs(d - truth));
      s2 += (d - truth) * (d - truth);
    }
  *valid = static_cast<double>(ok) / n;
  *max_err = worst;
  *rms = ok ? std::sqrt(s2 / ok) : 1e9;
}

// Valid fraction and RMS error over x in [x0, x1), y in [y0, y1) against
// a true disparity that depends on x.
void RegionStats(const MatchRun& r, int x0, int x1, int y0, int y1, const std::function<double(int, int)>& truth,
                 double* valid, double* rms) {
  int n = 0, ok = 0;
  double s2 = 0;
  for (int y = y0; y < y1; ++y)
    for (int x = x0; x < x1; ++x) {
      ++n;
      const float d = r.disp[y * kW + x];
      if (!IsValidDisparity(d)) continue;
      ++ok;
      s2 += (d - truth(x, y)) * (d - truth(x, y));
    }
  *valid = static_cast<double>(ok) / n;
  *rms = std::sqrt(s2 / std::max(ok, 1));
}

TEST(Sssd, EveryRejectionHasItsOwnName) {
  std::set<std::string> names;
  for (int i = 0; i < kRejectionCount; ++i) {
    const std::string name = RejectionName(static_cast<Rejection>(i));
    EXPECT_NE(name, "unknown") << "code " << i;
    EXPECT_TRUE(names.insert(name).second) << "code " << i << " shares the name " << name;
  }
  EXPECT_STREQ(RejectionName(Rejection::kNone), "none");
  EXPECT_STREQ(RejectionName(Rejection::kLeftRight), "lr");
  EXPECT_STREQ(RejectionName(static_cast<Rejection>(kRejectionCount)), "unknown");
}

TEST(Sssd, RecoversSubpixelDisparityOfRandomTexture) {
  // Noise sigma 1 DN in both images. The Cramer-Rao bound for this texture
  // and a 5x5x8 window is about 0.04 px; the parabola reaches it at half
  // pixels and about 1.7x of it at whole pixels.
  Texture tex(8, 1);
  for (double d : {20.0, 20.25, 20.5, 31.8}) {
    Sequence s(8);
    s.Fill([&](int t, double x, double y) { return tex(t, x, y); }, d);
    SssdConfig c;
    c.min_disparity = 10;
    c.num_disparities = 40;
    const MatchRun r = Match(s, c);
    ASSERT_TRUE(r.status.ok()) << r.status.message();
    double valid, worst, rms;
    Check(r, d, &valid, &worst, &rms);
    EXPECT_GT(valid, 0.98) << "d=" << d;
    EXPECT_LT(rms, 0.08) << "d=" << d;
    EXPECT_LT(worst, 0.5) << "d=" << d;
  }
}

TEST(Sssd, NormalizationCancelsGainAndOffsetBetweenCameras) {
  Texture tex(8, 2);
  Sequence s(8);
  s.Fill([&](int t, double x, double y) { return 0.8 * (tex(t, x, y) - 128) + 128; }, 17.4, 0.55, 35);
  SssdConfig c;
  c.min_disparity = 0;
  c.num_disparities = 48;
  const MatchRun r = Match(s, c);
  ASSERT_TRUE(r.status.ok());
  double valid, worst, rms;
  Check(r, 17.4, &valid, &worst, &rms);
  EXPECT_GT(valid, 0.98);
  EXPECT_LT(rms, 0.09);
}

TEST(Sssd, NegativeDisparitiesOfVergedRigs) {
  Texture tex(8, 3);
  Sequence s(8);
  s.Fill([&](int t, double x, double y) { return tex(t, x, y); }, -12.6);
  SssdConfig c;
  c.min_disparity = -30;
  c.num_disparities = 40;
  const MatchRun r = Match(s, c);
  ASSERT_TRUE(r.status.ok());
  double valid, rms;
  // Interior check region must be fully matchable: right x = x + 12.6.
  RegionStats(r, 8, kW - 30, 4, kH - 4, [](int, int) { return -12.6; }, &valid, &rms);
  EXPECT_GT(valid, 0.98);
  EXPECT_LT(rms, 0.08);
}

TEST(Sssd, WorksForPhaseShiftAndBinaryStripePatterns) {
  // Phase-shifted sinusoids at three periods: nothing saw-tooth about them.
  auto phase = [](int t, double x, double) {
    const double periods[3] = {97.0, 31.0, 11.0};
    const int level = t / 4, step = t % 4;
    return 128 + 100 * std::cos(2 * M_PI * x / periods[level] + step * M_PI / 2);
  };
  // Random binary stripes (smoothed by a small "optical" blur).
  std::mt19937 rng(11);
  std::vector<std::vector<int>> bits(10, std::vector<int>(2000));
  for (auto& b : bits)
    for (auto& v : b) v = static_cast<int>(rng() & 1);
  auto stripes = [&](int t, double x, double) {
    const double u = (x + 500) / 3.0;  // stripes 3 px wide
    double acc = 0, wsum = 0;
    for (int k = -6; k <= 6; ++k) {
      const double xs = u + k * 0.125;
      const double w = std::exp(-0.5 * (k * 0.125 * 3) * (k * 0.125 * 3) / (0.9 * 0.9));
      acc += w * bits[t][static_cast<int>(std::floor(xs))];
      wsum += w;
    }
    return 40 + 170 * acc / wsum;
  };
  struct Case {
    const char* name;
    std::function<double(int, double, double)> f;
    int frames;
    double tol;
  };
  for (const Case& k : {Case{"phase shift", phase, 12, 0.05}, Case{"binary stripes", stripes, 10, 0.2}}) {
    Sequence s(k.frames);
    s.Fill(k.f, 23.3);
    SssdConfig c;
    c.min_disparity = 5;
    c.num_disparities = 40;
    const MatchRun r = Match(s, c);
    ASSERT_TRUE(r.status.ok());
    double valid, worst, rms;
    Check(r, 23.3, &valid, &worst, &rms);
    EXPECT_GT(valid, 0.9) << k.name;
    EXPECT_LT(rms, k.tol) << k.name;
  }
}

TEST(Sssd, RejectsUnlitAndSaturatedPixels) {
  Texture tex(8, 4);
  Sequence s(8);
  s.Fill(
      [&](int t, double x, double y) {
        if (x >= 150 && x < 190) return 60.0;                               // shadow: no temporal swing
        if (x >= 230 && x < 260) return t % 3 == 0 ? 255.0 : tex(t, x, y);  // clipped highlights
        return tex(t, x, y);
      },
      0.0);
  SssdConfig c;
  c.min_disparity = -10;
  c.num_disparities = 30;
  const MatchRun r = Match(s, c);
  ASSERT_TRUE(r.status.ok());
  for (int y = 4; y < kH - 4; ++y) {
    for (int x = 152; x < 188; ++x) EXPECT_FALSE(IsValidDisparity(r.disp[y * kW + x])) << x << "," << y;
    for (int x = 232; x < 258; ++x) EXPECT_FALSE(IsValidDisparity(r.disp[y * kW + x])) << x << "," << y;
  }
  EXPECT_GT(r.stats.unlit, 40 * 80);
  EXPECT_GT(r.stats.saturated, 30 * 80);
  for (int y = 4; y < kH - 4; ++y) {
    EXPECT_EQ(r.why[y * kW + 170], static_cast<std::uint8_t>(Rejection::kUnlit)) << y;
    EXPECT_EQ(r.why[y * kW + 245], static_cast<std::uint8_t>(Rejection::kSaturated)) << y;
  }
}

TEST(Sssd, LeftRightCheckRemovesOccludedBackground) {
  // Foreground band at disparity 30 in front of background at 10.
  Texture bg(8, 5), fg(8, 6);
  const int f0 = 150, f1 = 210;
  Sequence s(8);
  for (int t = 0; t < 8; ++t)
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x) {
        const double l = (x >= f0 && x < f1) ? fg(t, x, y) : bg(t, x, y);
        const double xr_fg = x + 30;  // right pixel x sees left foreground at x + 30
        const double r = (xr_fg >= f0 && xr_fg < f1) ? fg(t, xr_fg, y) : bg(t, x + 10, y);
        s.left[t][y * kW + x] = static_cast<std::uint8_t>(std::lround(l));
        s.right[t][y * kW + x] = static_cast<std::uint8_t>(std::lround(r));
      }
  s.Views();
  SssdConfig c;
  c.min_disparity = 0;
  c.num_disparities = 40;
  const MatchRun r = Match(s, c);
  ASSERT_TRUE(r.status.ok());
  // Left background pixels x in [f1, f1 + 20) have their match hidden behind
  // the foreground in the right image.
  int occluded = 0, wrongly_valid = 0, fg_ok = 0, fg_n = 0;
  for (int y = 4; y < kH - 4; ++y) {
    for (int x = f1 + 3; x < f1 + 17; ++x) {
      ++occluded;
      const float d = r.disp[y * kW + x];
      if (IsValidDisparity(d) && std::abs(d - 10) > 0.5) ++wrongly_valid;
    }
    for (int x = f0 + 3; x < f1 - 3; ++x) {
      ++fg_n;
      fg_ok += IsValidDisparity(r.disp[y * kW + x]) && std::abs(r.disp[y * kW + x] - 30) < 0.25;
    }
  }
  EXPECT_LT(wrongly_valid, occluded / 20) << "occluded pixels given a wrong disparity";
  EXPECT_GT(fg_ok, fg_n * 90 / 100);
  EXPECT_GT(r.stats.lr_rejected + r.stats.weak_rejected, 0);
  EXPECT_GT(r.Count(Rejection::kLeftRight), 0) << "the occluded band says why it has no disparity";
}

TEST(Sssd, RefusesMismatchedInputs) {
  Texture tex(4, 7);
  Sequence s(4);
  s.Fill([&](int t, double x, double y) { return tex(t, x, y); }, 5);
  SssdMatcher m;
  SssdConfig c;
  c.num_disparities = 20;
  ASSERT_TRUE(m.Configure(kW, kH, 4, c).ok());
  std::vector<float> d(kW * kH);
  std::vector<Gray8> three(s.rv.begin(), s.rv.begin() + 3);
  const Status st = m.Match(s.lv, three, {d.data(), kW, kH, kW}, nullptr);
  EXPECT_EQ(st.code(), Code::kInvalidArgument);
  EXPECT_NE(std::string(st.message()).find("4 left frames but 3 right"), std::string::npos) << st.message();
  std::vector<Gray8> small = s.rv;
  small[2].width = kW - 1;
  EXPECT_EQ(m.Match(s.lv, small, {d.data(), kW, kH, kW}, nullptr).code(), Code::kInvalidArgument);
  EXPECT_EQ(m.Configure(kW, kH, 4, SssdConfig{9, 0, 20}).code(), Code::kOutOfRange);  // window too big
  EXPECT_EQ(m.Configure(kW, kH, limits::kMaxPatternFrames + 1, c).code(), Code::kOutOfRange);
  SssdConfig pw = c;
  for (int radius : {-1, limits::kMaxWindowRadius + 1}) {
    pw.plane_window_radius = radius;
    const Status bad = m.Configure(kW, kH, 4, pw);
    EXPECT_EQ(bad.code(), Code::kOutOfRange) << radius;
    EXPECT_NE(std::string(bad.message()).find("matcher.plane_window_radius"), std::string::npos) << bad.message();
  }
  // A plane window not above the matching window is off, not an error (the
  // default 4 with window_radius 4 or 5).
  pw.plane_window_radius = 4;
  for (int r : {4, 5}) {
    pw.window_radius = r;
    EXPECT_TRUE(m.Configure(kW, kH, 4, pw).ok()) << "window_radius " << r;
  }
}

// The kernels and the banded, threaded matcher must give the same disparity
// to the bit: the scalar kernel is what a head without SSE2/AVX2 (an ARM
// head) runs, and it is forced here on x86.
struct TwoThreads final : Executor {
  void Run(int count, void (*fn)(void*, int), void* ctx) override {
    std::thread t([&] {
      for (int i = 1; i < count; i += 2) fn(ctx, i);
    });
    for (int i = 0; i < count; i += 2) fn(ctx, i);
    t.join();
  }
  int concurrency() const override { return 2; }
};

bool SameBits(const MatchRun& a, const MatchRun& b, int* differing) {
  *differing = 0;
  for (std::size_t i = 0; i < a.disp.size(); ++i) *differing += std::memcmp(&a.disp[i], &b.disp[i], 4) != 0;
  return *differing == 0 && a.why == b.why && a.stats.valid == b.stats.valid &&
         a.stats.lr_rejected == b.stats.lr_rejected;
}

// A highlight: frame 2 clipped in a 30 x 30 px block of the left image at
// (x0, y0), frame 5 in a block of the right image at (xr, y0).
void ClipBlocks(Sequence& s, int x0, int y0, int xr) {
  for (int y = y0; y < y0 + 30; ++y)
    for (int x = 0; x < 30; ++x) {
      s.left[2][y * kW + x0 + x] = 255;
      s.right[5][y * kW + xr + x] = 255;
    }
  s.Views();
}

TEST(Sssd, EveryKernelGivesTheSameDisparityBitForBit) {
  Texture tex(8, 11);
  Sequence s(8);
  s.Fill([&](int t, double x, double y) { return tex(t, x, y); }, 23.37, 0.9, 6);
  ClipBlocks(s, 150, 30, 110);  // the clipped pairs' cost correction and renormalization too
  SssdConfig c;
  c.min_disparity = 5;
  c.num_disparities = 48;
  c.kernel = SssdKernel::kScalar;
  const MatchRun scalar = MatchWith(s, c, 1, nullptr);
  ASSERT_TRUE(scalar.status.ok()) << scalar.status.message();
  ASSERT_GT(scalar.stats.valid, kW * kH / 2);
  for (SssdKernel k : {SssdKernel::kSse2, SssdKernel::kAvx2, SssdKernel::kAuto}) {
    c.kernel = k;
    const MatchRun other = MatchWith(s, c, 1, nullptr);
    if (other.status.code() == Code::kUnavailable) {
      std::printf("kernel %s not on this CPU: %s\n", SssdKernelName(k), other.status.message());
      continue;
    }
    ASSERT_TRUE(other.status.ok()) << other.status.message();
    int differing = 0;
    EXPECT_TRUE(SameBits(scalar, other, &differing))
        << SssdKernelName(k) << " differs from the scalar kernel at " << differing << " pixels";
  }
}

TEST(Sssd, ThreadedBandsGiveTheSameDisparityAsOneThread) {
  Texture tex(8, 12);
  Sequence s(8);
  s.Fill([&](int t, double x, double y) { return tex(t, x, y); }, 19.61);
  ClipBlocks(s, 150, 30, 110);  // across band borders
  SssdConfig c;
  c.min_disparity = 5;
  c.num_disparities = 40;
  const MatchRun one = MatchWith(s, c, 1, nullptr);
  ASSERT_TRUE(one.status.ok()) << one.status.message();
  TwoThreads two;
  for (int bands : {2, 5, 8}) {
    const MatchRun many = MatchWith(s, c, bands, &two);
    ASSERT_TRUE(many.status.ok()) << many.status.message();
    int differing = 0;
    EXPECT_TRUE(SameBits(one, many, &differing)) << bands << " bands on 2 threads: " << differing << " pixels differ";
  }
}

}  // namespace
}  // namespace seamhead::test_sssd

namespace seamhead::test_sssd {
namespace {

// Dual saw-tooth ramps (5 periods, rising and falling: the head's patterns)
// with sharp wraps on a surface whose right pixel (x, y) sees the left's
// left_x(x, y), each pixel the mean over its footprint, Gaussian noise of
// noise_dn DN.
Sequence RenderSawTooth(const std::function<double(double, int)>& left_x, unsigned seed, double noise_dn) {
  const double periods[5] = {11.6, 23.2, 46.4, 92.8, 185.6};
  auto f = [&](int t, double x) {
    // The wrap falls over 1.5 px, about one projector pixel seen by the camera.
    const double p = periods[t / 2], fall = 1.5 / p;
    const double ph = x / p + 0.37 * t, u = ph - std::floor(ph);
    const double saw = u < 1 - fall ? u / (1 - fall) : (1 - u) / fall;
    return 40 + 170 * (t % 2 == 0 ? saw : 1 - saw);
  };
  Sequence seq(10);
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0, noise_dn);
  constexpr int kSub = 16;
  for (int t = 0; t < 10; ++t)
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x) {
        double l = 0, r = 0;
        for (int k = 0; k < kSub; ++k) {
          const double o = (k + 0.5) / kSub - 0.5;
          l += f(t, x + o);
          r += f(t, left_x(x + o, y));
        }
        seq.left[t][y * kW + x] = static_cast<std::uint8_t>(std::clamp(std::lround(l / kSub + noise(rng)), 0L, 255L));
        seq.right[t][y * kW + x] = static_cast<std::uint8_t>(std::clamp(std::lround(r / kSub + noise(rng)), 0L, 255L));
      }
  seq.Views();
  return seq;
}

// A plane slanted in x: disparity d0 + s x at left pixel x (and sy y), noise 1 DN.
Sequence SlantedSawTooth(double d0, double s, double sy = 0) {
  // Right x sees the left's (x + d0 + sy y) / (1 - s).
  return RenderSawTooth([&](double x, int y) { return (x + d0 + sy * y) / (1 - s); }, 11, 1.0);
}

// The sequence matched with the slanted window off, then on (slant_min_slope =
// slope): valid fraction and RMS over columns x0 .. kW - 8, and slanted counts.
struct SlantOffOn {
  double valid[2] = {}, rms[2] = {};
  int slanted[2] = {};
};

SlantOffOn MatchSlantOffOn(Sequence& seq, int num_disparities, double slope, int x0,
                           const std::function<double(int, int)>& truth) {
  SlantOffOn o;
  for (int on = 0; on < 2; ++on) {
    SssdConfig c;
    c.min_disparity = 0;
    c.num_disparities = num_disparities;
    c.slant_min_slope = on ? slope : 0.0;
    const MatchRun r = Match(seq, c);
    EXPECT_TRUE(r.status.ok()) << r.status.message();
    RegionStats(r, x0, kW - 8, 6, kH - 6, truth, &o.valid[on], &o.rms[on]);
    o.slanted[on] = r.stats.slanted;
  }
  return o;
}

TEST(Sssd, SlantedWindowRemovesTheBiasOfSteepSurfaces) {
  // 0.2 px per px: a plate at 45 degrees at 600 mm on the head's rig. One
  // shift for the whole 5x5 window is biased where a wrap crosses it.
  const double d0 = 4, s = 0.2;
  Sequence seq = SlantedSawTooth(d0, s);
  const SlantOffOn o = MatchSlantOffOn(seq, 80, 0.05, 40, [&](int x, int) { return d0 + s * x; });
  const double* rms = o.rms;
  const double* valid = o.valid;
  const int* slanted = o.slanted;
  RecordProperty("rms_fronto_parallel_px", std::to_string(rms[0]));
  RecordProperty("rms_slanted_px", std::to_string(rms[1]));
  std::printf("slanted plane 0.2 px/px: RMS %.4f px with one shift per window, %.4f px slanted (valid %.3f, %.3f)\n",
              rms[0], rms[1], valid[0], valid[1]);
  EXPECT_EQ(slanted[0], 0);
  EXPECT_GT(slanted[1], (kH - 12) * (kW - 48) * 9 / 10);
  EXPECT_GT(valid[1], 0.95);
  EXPECT_LT(rms[1], 0.06);
  EXPECT_LT(rms[1], 0.6 * rms[0]);
}

TEST(Sssd, SlantedWindowMeasuresFacesSteepDownTheColumns) {
  // 0.82 px per px down the columns: the fixture's -y face, seen from above at
  // a grazing angle. One shift for the whole window misses its outer rows by
  // 1.6 px; the slanted window shifts each row. Only the slope across the rows
  // divides (1 / (1 - sx)), so a steep slope down the columns is measured.
  const double d0 = 4, sy = 0.82;
  Sequence seq = SlantedSawTooth(d0, 0.0, sy);
  const SlantOffOn o = MatchSlantOffOn(seq, 96, 0.1, 100, [&](int, int y) { return d0 + sy * y; });
  const double* rms = o.rms;
  const double* valid = o.valid;
  std::printf("plane 0.82 px/px down the columns: one shift per window valid %.3f RMS %.4f px, slanted valid "
              "%.3f RMS %.4f px\n", valid[0], rms[0], valid[1], rms[1]);
  EXPECT_GT(valid[1], 0.9);
  EXPECT_GT(valid[1], valid[0]);
  EXPECT_LT(rms[1], 0.08);
}

TEST(Sssd, FillMeasuresTheImageBorderFromTheNeighboursPlane) {
  // The first pass cannot centre a window within window_radius of the border;
  // the fill places it inside the image and continues the plane outward.
  const double d0 = 4, s = 0.2;
  Sequence seq = SlantedSawTooth(d0, s);
  int border_valid[2] = {}, border_n = 0, border_bad = 0;
  for (int on = 0; on < 2; ++on) {
    SssdConfig c;
    c.min_disparity = 0;
    c.num_disparities = 80;
    c.fill_min_centre_correlation = on ? 0.9 : 0.0;
    const MatchRun r = Match(seq, c);
    ASSERT_TRUE(r.status.ok()) << r.status.message();
    if (on) EXPECT_GT(r.stats.filled, 0);
    else EXPECT_EQ(r.stats.filled, 0);
    for (int y = 0; y < kH; ++y)
      for (int x = 40; x < kW - 8; ++x) {
        if (y >= c.window_radius && y < kH - c.window_radius) continue;  // the top and bottom rows
        border_n += on;
        const float d = r.disp[y * kW + x];
        if (!IsValidDisparity(d)) continue;
        ++border_valid[on];
        if (on && std::abs(d - (d0 + s * x)) > 0.5) ++border_bad;
      }
  }
  EXPECT_EQ(border_valid[0], 0);
  EXPECT_GT(border_valid[1], border_n * 9 / 10);
  EXPECT_EQ(border_bad, 0);
}

TEST(Sssd, TooNoisyDisparitiesAreRejectedNotGuessed) {
  // A dim texture (a fifth of the contrast) under 1 DN noise against the
  // same texture at full contrast: the estimated deviation rejects most of
  // the dim one's points and none of the bright one's; what the dim one keeps
  // is no worse than the estimate allows.
  Texture tex(8, 21);
  int noisy[2] = {}, valid[2] = {};
  double rms[2] = {};
  for (int dim = 0; dim < 2; ++dim) {
    Sequence seq(8);
    const double k = dim ? 0.2 : 1.0;
    seq.Fill([&](int t, double x, double y) { return 128 + k * (tex(t, x, y) - 128); }, 20.4);
    SssdConfig c;
    c.min_disparity = 10;
    c.num_disparities = 40;
    const MatchRun r = Match(seq, c);
    ASSERT_TRUE(r.status.ok()) << r.status.message();
    double v, worst;
    Check(r, 20.4, &v, &worst, &rms[dim]);
    noisy[dim] = r.stats.noisy_rejected;
    valid[dim] = r.stats.valid;
  }
  EXPECT_EQ(noisy[0], 0);
  EXPECT_GT(noisy[1], valid[1]) << "the dim texture's points are mostly too noisy";
  EXPECT_LT(rms[1], 2.5 * 0.09);
  EXPECT_LT(rms[0], 0.08);
}

TEST(Sssd, PixelsClippedInSomeFramesAreMatchedOnTheOthers) {
  // A highlight clips one frame of eight in a 30 x 30 px block of the left
  // image, another frame in a block of the right: matched on the frames in
  // which neither clips, as exactly as their neighbours; with
  // max_clipped_fraction 0 the blocks are rejected as saturated.
  Texture tex(8, 31);
  Sequence seq(8);
  seq.Fill([&](int t, double x, double y) { return tex(t, x, y); }, 20.6);
  ClipBlocks(seq, 150, 30, 190);  // right pixel x + 40 is seen by left x + 60
  int valid[2] = {}, n = 0, partly = 0, n_out = 0;
  double worst = 0, s2 = 0, s2_out = 0;
  for (int on = 0; on < 2; ++on) {
    SssdConfig c;
    c.min_disparity = 10;
    c.num_disparities = 40;
    c.max_clipped_fraction = on ? 0.25 : 0.0;
    const MatchRun r = Match(seq, c);
    ASSERT_TRUE(r.status.ok()) << r.status.message();
    if (on) partly = r.stats.partly_clipped;
    for (int y = 32; y < 58; ++y)
      for (int x : {152, 160, 170, 177, 212, 220, 230, 237}) {  // inside both blocks
        n += on;
        const float d = r.disp[y * kW + x];
        if (!IsValidDisparity(d)) continue;
        ++valid[on];
        if (!on) continue;
        worst = std::max(worst, std::abs(d - 20.6));
        s2 += (d - 20.6) * (d - 20.6);
      }
    for (int y = 32; y < 58 && on; ++y)
      for (int x : {100, 110, 120, 130, 260, 270, 280, 290}) {  // the same texture, nothing clipped
        const float d = r.disp[y * kW + x];
        if (!IsValidDisparity(d)) continue;
        ++n_out;
        s2_out += (d - 20.6) * (d - 20.6);
      }
  }
  const double rms = std::sqrt(s2 / std::max(valid[1], 1)), rms_out = std::sqrt(s2_out / std::max(n_out, 1));
  std::printf("clipped blocks: valid %d of %d, RMS %.4f px, worst %.3f px; unclipped: RMS %.4f px\n", valid[1], n,
              rms, worst, rms_out);
  EXPECT_EQ(partly, 900);
  EXPECT_LT(valid[0], n / 10);
  EXPECT_GT(valid[1], n * 95 / 100);
  // Normalized again over the frames both keep (6 of 8 here), the blocks come
  // within twice the noise of the rest; each image's own normalization over
  // its unclipped frames alone left 0.09 px RMS, 0.29 px at worst.
  EXPECT_LT(worst, 0.2);
  EXPECT_LT(rms, 2 * rms_out + 0.01);
}

TEST(Sssd, SlantedWindowLeavesFrontoParallelSurfacesAlone) {
  Sequence seq = SlantedSawTooth(25.3, 0.0);
  SssdConfig c;
  c.min_disparity = 0;
  c.num_disparities = 60;
  const MatchRun r = Match(seq, c);
  ASSERT_TRUE(r.status.ok()) << r.status.message();
  EXPECT_LT(r.stats.slanted, r.stats.valid / 100);  // noise alone does not reach 0.05 px per px
  double valid, worst, rms;
  Check(r, 25.3, &valid, &worst, &rms);
  EXPECT_GT(valid, 0.95);
  EXPECT_LT(rms, 0.08);
}

// The sequence matched with the plane window off (run[0]) and at radius 4 (run[1]).
void MatchPlaneWindowOffOn(Sequence& seq, int num_disparities, MatchRun run[2]) {
  for (int on = 0; on < 2; ++on) {
    SssdConfig c;
    c.min_disparity = 0;
    c.num_disparities = num_disparities;
    c.plane_window_radius = on ? 4 : 0;
    run[on] = Match(seq, c);
    EXPECT_TRUE(run[on].status.ok()) << run[on].status.message();
  }
}

TEST(Sssd, PlaneWindowLowersTheNoiseOfSmoothSurfacesAndStopsAtDepthSteps) {
  // Background at 6.3 px left of x = 160, a foreground face at 14.7 px right
  // of it (a depth step), saw-tooth frames with 3 DN of noise.
  const double d_bg = 6.3, d_fg = 14.7;
  const int step_x = 160;
  // In the right image the foreground hides what lies behind it.
  Sequence seq = RenderSawTooth([&](double xr, int) { return xr + (xr + d_fg >= step_x ? d_fg : d_bg); }, 17, 3.0);
  MatchRun run[2];
  MatchPlaneWindowOffOn(seq, 40, run);
  ASSERT_TRUE(run[0].status.ok() && run[1].status.ok());
  EXPECT_EQ(run[0].stats.plane_window, 0);
  EXPECT_EQ(run[0].why, run[1].why) << "the larger window removes no point (nor adds one: none is too noisy here)";
  // Truth and noise per interior column: the frames are the same in every
  // row, so the saw-tooth's own subpixel error is too; the spread across the
  // rows of a column is the noise.
  double se[2] = {}, spread[2] = {}, n = 0, m = 0;
  int near_step = 0, moved_near_step = 0;
  for (int x = 16; x < kW - 16; ++x) {
    const bool near = std::abs(x - step_x) <= 4;  // the 9x9 window holds both sides
    const bool interior = std::abs(x - step_x) >= 24;  // beyond the occluded band and both windows' reach
    double sum[2] = {}, sum2[2] = {};
    int count = 0;
    for (int y = 8; y < kH - 8; ++y) {
      const std::size_t i = static_cast<std::size_t>(y) * kW + x;
      if (!IsValidDisparity(run[0].disp[i])) continue;
      if (near) {
        ++near_step;
        moved_near_step += std::memcmp(&run[0].disp[i], &run[1].disp[i], sizeof(float)) != 0;
      }
      if (!interior) continue;
      const double truth = x < step_x ? d_bg : d_fg;
      ++count;
      for (int on = 0; on < 2; ++on) {
        const double e = run[on].disp[i] - truth;
        se[on] += e * e;
        sum[on] += e;
        sum2[on] += e * e;
      }
    }
    if (count < 2) continue;
    for (int on = 0; on < 2; ++on) spread[on] += sum2[on] - sum[on] * sum[on] / count;
    n += count;
    m += count - 1;
  }
  ASSERT_GT(m, 0);
  const double rms_off = std::sqrt(se[0] / n), rms_on = std::sqrt(se[1] / n);
  const double noise_off = std::sqrt(spread[0] / m), noise_on = std::sqrt(spread[1] / m);
  std::printf("plane window: RMS %.4f px, noise %.4f px with 5x5; %.4f px, noise %.4f px with 9x9 (%.0f interior "
              "pixels; %d measured again); %d of %d valid pixels within 4 px of the step moved\n",
              rms_off, noise_off, rms_on, noise_on, n, run[1].stats.plane_window, moved_near_step, near_step);
  EXPECT_GT(run[1].stats.plane_window, static_cast<int>(0.9 * n));
  EXPECT_LT(noise_on, 0.7 * noise_off);
  EXPECT_LT(rms_on, rms_off);
  EXPECT_GT(near_step, 0);
  EXPECT_EQ(moved_near_step, 0) << "a window across the step is not one plane";
}

TEST(Sssd, PlaneWindowColumnSumsAgreeWithTheExactPath) {
  // A plane of 0.03 px/px: the one-shift 9x9 window nearly everywhere. Blocks
  // clipped in one frame and saturated patches in both images send the
  // windows near them to GradientSums' exact path; the others sum their row's
  // cached columns. With 10 frames and with 9 (a padded frame slot).
  Sequence seq = SlantedSawTooth(12.3, 0.03);
  ClipBlocks(seq, 150, 30, 110);
  for (int t = 0; t < seq.n; ++t)
    for (int y = 60; y < 63; ++y)
      for (int x = 240; x < 243; ++x) {
        seq.left[t][y * kW + x] = 255;
        seq.right[t][(y + 10) * kW + x - 40] = 255;
      }
  for (int frames : {10, 9}) {
    seq.n = frames;
    seq.Views();
    SssdConfig c;
    c.min_disparity = 0;
    c.num_disparities = 40;
    c.plane_window_radius = 4;
    MatchRun run[2];
    int used[2] = {};
    for (int columns = 0; columns < 2; ++columns) {
      SssdMatcher m;
      ASSERT_TRUE(m.Configure(kW, kH, seq.n, c).ok());
      m.SetWindowColumnsForTesting(columns == 1);
      run[columns].status = m.Match(seq.lv, seq.rv, {run[columns].disp.data(), kW, kH, kW}, &run[columns].stats);
      ASSERT_TRUE(run[columns].status.ok()) << run[columns].status.message();
      used[columns] = m.WindowColumnsUsedForTesting();
    }
    EXPECT_GT(run[1].stats.plane_window, 10000) << frames << " frames";
    EXPECT_EQ(run[0].stats.plane_window, run[1].stats.plane_window) << frames << " frames";
    EXPECT_GT(run[1].stats.partly_clipped, 0);
    EXPECT_EQ(used[0], 0);
    // Both paths ran: most windows from the columns, those near the patches exactly.
    EXPECT_GT(used[1], run[1].stats.plane_window / 2) << frames << " frames";
    EXPECT_LT(used[1], run[1].stats.plane_window) << frames << " frames";
    int compared = 0;
    double worst = 0;
    for (int i = 0; i < kW * kH; ++i) {
      ASSERT_EQ(IsValidDisparity(run[0].disp[i]), IsValidDisparity(run[1].disp[i])) << "pixel " << i;
      if (!IsValidDisparity(run[0].disp[i])) continue;
      ++compared;
      worst = std::max(worst, static_cast<double>(std::abs(run[0].disp[i] - run[1].disp[i])));
    }
    std::printf("plane window, %d frames: %d pixels measured again, %d of them from cached columns; %d compared, "
                "largest difference %.2g px\n",
                frames, run[1].stats.plane_window, used[1], compared, worst);
    // The sums are of integer products; here they stay exact in float, so the
    // two agree bit for bit (a 1 % error in the columns' res g moved 0.007 px).
    EXPECT_LE(worst, 1e-4) << "the columns' sums are the window's, up to float rounding";
  }
}

TEST(Sssd, PlaneWindowMeasuresAgainWhatTheNoiseGuardRejected) {
  // A 0.03 px/px plane under 4 DN of noise, the noise guard at 0.03 px: many
  // 5x5 measurements are too noisy. The 9x9 window measures most of them
  // within the guard's deviation, and they are as accurate as the rest.
  Sequence seq = RenderSawTooth([](double x, int) { return (x + 12.3) / (1 - 0.03); }, 23, 4.0);
  const auto truth = [](int x) { return (12.3 + 0.03 * x); };
  MatchRun run[2];
  for (int on = 0; on < 2; ++on) {
    SssdConfig c;
    c.min_disparity = 0;
    c.num_disparities = 40;
    c.max_disparity_sigma_px = 0.03;
    c.plane_window_radius = on ? 4 : 0;
    run[on] = Match(seq, c);  // checks every reason against its count
    ASSERT_TRUE(run[on].status.ok()) << run[on].status.message();
  }
  const int rejected = run[0].stats.noisy_rejected, left = run[1].stats.noisy_rejected;
  double se_back = 0, se_kept = 0;
  int back = 0, kept = 0;
  for (int y = 8; y < kH - 8; ++y)
    for (int x = 16; x < kW - 16; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * kW + x;
      if (!IsValidDisparity(run[1].disp[i])) continue;
      const double e = run[1].disp[i] - truth(x);
      if (IsValidDisparity(run[0].disp[i])) {
        se_kept += e * e;
        ++kept;
      } else if (run[0].why[i] == static_cast<std::uint8_t>(Rejection::kNoisy)) {
        se_back += e * e;
        ++back;
      }
    }
  const double rms_back = back ? std::sqrt(se_back / back) : 1e9, rms_kept = kept ? std::sqrt(se_kept / kept) : 1e9;
  std::printf("noise guard: %d rejected with 5x5, %d left with 9x9; %d interior ones back at %.4f px RMS, the others "
              "%.4f px\n", rejected, left, back, rms_back, rms_kept);
  EXPECT_GT(rejected, 2000);
  EXPECT_LT(left, rejected / 2);
  EXPECT_GT(back, 1000);
  EXPECT_LT(rms_back, 1.5 * rms_kept);
  // Nothing else changes: every pixel valid without the larger window stays valid.
  for (int i = 0; i < kW * kH; ++i)
    if (IsValidDisparity(run[0].disp[i])) ASSERT_TRUE(IsValidDisparity(run[1].disp[i])) << "pixel " << i;
}

TEST(Sssd, PlaneWindowLeavesSmallStepsAlone) {
  // A 1.2 px step, below the depth-edge guard (2 px), with the nearer face on
  // the left: no occluded band, both sides valid up to the edge. The 9x9
  // windows that hold both sides are not one plane and keep the 5x5 values.
  const double d_fg = 8.0, d_bg = 6.8;
  const int step_x = 160;
  Sequence seq = RenderSawTooth([&](double xr, int) { return xr + d_fg < step_x ? xr + d_fg : xr + d_bg; }, 29, 1.0);
  MatchRun run[2];
  MatchPlaneWindowOffOn(seq, 40, run);
  ASSERT_TRUE(run[0].status.ok() && run[1].status.ok());
  int near_step = 0, moved = 0, far = 0, far_moved = 0;
  double near_se[2] = {};
  for (int y = 8; y < kH - 8; ++y)
    for (int x = step_x - 4; x <= step_x + 3; ++x) {  // the 9x9 windows holding both sides
      const std::size_t i = static_cast<std::size_t>(y) * kW + x;
      if (!IsValidDisparity(run[0].disp[i])) continue;
      ++near_step;
      moved += std::memcmp(&run[0].disp[i], &run[1].disp[i], sizeof(float)) != 0;
      const double truth = x < step_x ? d_fg : d_bg;
      for (int on = 0; on < 2; ++on) near_se[on] += (run[on].disp[i] - truth) * (run[on].disp[i] - truth);
    }
  for (int y = 8; y < kH - 8; ++y)
    for (int x = 40; x < 120; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * kW + x;
      ++far;
      far_moved += std::memcmp(&run[0].disp[i], &run[1].disp[i], sizeof(float)) != 0;
    }
  std::printf("1.2 px step: %d of %d valid pixels within 4 px moved (RMS there %.4f px with 5x5, %.4f px after); "
              "%d of %d far from it\n", moved, near_step, std::sqrt(near_se[0] / std::max(near_step, 1)),
              std::sqrt(near_se[1] / std::max(near_step, 1)), far_moved, far);
  EXPECT_GT(near_step, (kH - 16) * 6);  // both sides measured up to the edge
  EXPECT_EQ(moved, 0);
  EXPECT_GT(far_moved, far * 9 / 10);  // the same surface away from the step is measured again
}

TEST(Sssd, PlaneWindowSubtractsTheBiasOfCurvedSurfaces) {
  // A surface curved across the rows, d(x) = 10 + a (x - 160)^2 (a pipe seen
  // side on), slopes up to 0.4 px/px. One shift or one plane over a 9x9
  // window measures its mean disparity, a m2 = 0.0133 px above the centre's
  // (m2 = 20/3, the mean of u^2); over the 5x5 window 0.004 px.
  const double a = 0.002, xc = 160;
  auto truth = [&](double x) { return 10 + a * (x - xc) * (x - xc); };
  // The left x a right x sees: x - d(x) = xr (monotonic for x < 410), by Newton.
  auto left_of = [&](double xr) {
    double x = xr + truth(xr);
    for (int k = 0; k < 20; ++k) x -= (x - truth(x) - xr) / (1 - 2 * a * (x - xc));
    return x;
  };
  Sequence seq = RenderSawTooth([&](double xr, int) { return left_of(xr); }, 23, 1.0);
  MatchRun run[2];
  MatchPlaneWindowOffOn(seq, 80, run);
  ASSERT_TRUE(run[0].status.ok() && run[1].status.ok());
  const int measured_again = run[1].stats.plane_window;
  double mean[2] = {}, rms[2] = {};
  int n[2] = {};
  for (int on = 0; on < 2; ++on) {
    const MatchRun& r = run[on];
    for (int y = 16; y < kH - 16; ++y)
      for (int x = 80; x < 240; ++x) {  // slopes within 0.32 px/px
        const float d = r.disp[static_cast<std::size_t>(y) * kW + x];
        if (!IsValidDisparity(d)) continue;
        const double e = d - truth(x);
        mean[on] += e;
        rms[on] += e * e;
        ++n[on];
      }
  }
  ASSERT_GT(n[0], 0);
  ASSERT_EQ(n[0], n[1]);
  for (int on = 0; on < 2; ++on) {
    mean[on] /= n[on];
    rms[on] = std::sqrt(rms[on] / n[on]);
  }
  std::printf("curved surface (%.4f px bias of a 9x9 window uncorrected): 5x5 mean %+.4f RMS %.4f px; 9x9 mean "
              "%+.4f RMS %.4f px (%d measured again)\n",
              a * 20.0 / 3.0, mean[0], rms[0], mean[1], rms[1], measured_again);
  EXPECT_GT(measured_again, n[1] / 2);
  EXPECT_LT(std::abs(mean[1]), 0.4 * a * 20.0 / 3.0) << "the curvature's bias is subtracted";
  EXPECT_LT(rms[1], 1.05 * rms[0]);
}

}  // namespace
}  // namespace seamhead::test_sssd
