// Pattern sequences (algo/patterns.h): every type's frames, values and
// spectrum; the repeat distance of each type and the alias check built on it.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include "algo/core/image.h"
#include "algo/patterns.h"

namespace seamhead::test_patterns {
namespace {

bool Contains(const char* s, const char* part) {
  return std::string(s).find(part) != std::string::npos;
}

// All frames of a sequence, `width` x 2 px.
std::vector<Image<std::uint8_t>> RenderAll(const PatternConfig& c, int width) {
  std::vector<Image<std::uint8_t>> img(PatternFrameCount(c));
  for (int i = 0; i < PatternFrameCount(c); ++i) {
    img[i].Allocate(width, 2);
    const Status s = RenderPatternFrame(c, i, img[i].view());
    EXPECT_TRUE(s.ok()) << s.message();
  }
  return img;
}

// Columns x (1 .. width-1) where a saw-tooth ramp frame falls: its wraps.
std::vector<int> Wraps(const Image<std::uint8_t>& ramp) {
  std::vector<int> w;
  for (int x = 1; x < ramp.view().width; ++x)
    if (ramp.view().at(x, 0) < ramp.view().at(x - 1, 0)) w.push_back(x);
  return w;
}

PatternConfig Sinusoid(std::vector<double> periods, int shifts) {
  PatternConfig c;
  c.type = PatternType::kSinusoid;
  c.num_periods = static_cast<int>(periods.size());
  for (std::size_t k = 0; k < periods.size(); ++k) c.periods_px[k] = periods[k];
  c.shifts = shifts;
  return c;
}

PatternConfig Random(int frames, std::uint32_t seed) {
  PatternConfig c;
  c.type = PatternType::kRandom;
  c.frames = frames;
  c.seed = seed;
  return c;
}

TEST(Sawtooth, RampInverseAndHalvingPeriods) {
  PatternConfig c;  // the default: 4 levels, 128 px, ratio 2
  ASSERT_EQ(PatternFrameCount(c), 8);
  const auto img = RenderAll(c, 512);
  for (int level = 0; level < 4; ++level) {
    const int period = 128 >> level;
    const auto ramp = img[2 * level].view(), inv = img[2 * level + 1].view();
    for (int x = 0; x < 512; ++x) {
      // Inverse is 255 - ramp; every row is the same (stripes across x).
      EXPECT_EQ(ramp.at(x, 0) + inv.at(x, 0), 255);
      EXPECT_EQ(ramp.at(x, 1), ramp.at(x, 0));
      // Ramp rises within a period and wraps at its end.
      if (x % period != 0) {
        EXPECT_GE(ramp.at(x, 0), ramp.at(x - 1, 0));
      } else if (x > 0) {
        EXPECT_LT(ramp.at(x, 0), ramp.at(x - 1, 0));
      }
    }
    // Full swing in every period.
    EXPECT_LE(ramp.at(0, 0), 255 / period + 1);
    EXPECT_GE(ramp.at(period - 1, 0), 255 - 255 / period - 1);
  }
}

// The default configuration renders exactly the sequence of the saw-tooth-only
// code it replaced (scans with an unchanged scan.yaml stay bit-identical).
TEST(Sawtooth, DefaultIsTheSequenceItAlwaysWas) {
  const PatternConfig c;
  const auto img = RenderAll(c, 1280);
  for (int i = 0; i < 8; ++i) {
    const double period = 128 / std::ldexp(1.0, i / 2);
    for (int x = 0; x < 1280; ++x) {
      const int v = static_cast<int>(std::lround(std::fmod((x + 0.5) / period, 1.0) * 255.0));
      ASSERT_EQ(img[i].view().at(x, 0), i % 2 ? 255 - v : v) << "frame " << i << " column " << x;
    }
  }
}

TEST(Sawtooth, PhaseOffsetsMoveTheWrapsApart) {
  PatternConfig plain;
  PatternConfig staggered;
  staggered.phase_offsets = StaggeredPhaseOffsets(4, 2);
  EXPECT_EQ(staggered.phase_offsets[0], 0);
  for (int k = 1; k < 4; ++k) EXPECT_DOUBLE_EQ(staggered.phase_offsets[k], 0.5) << "level " << k;
  const auto a = RenderAll(plain, 1024), b = RenderAll(staggered, 1024);
  // Without offsets every wrap of a coarser level is a wrap of each finer one.
  const std::vector<int> finest = Wraps(a[6]);
  for (int level = 0; level < 3; ++level)
    for (int x : Wraps(a[2 * level])) EXPECT_TRUE(std::count(finest.begin(), finest.end(), x) == 1) << x;
  // With them no two levels wrap within 8 px (half the finest period) of each other.
  for (int i = 0; i < 4; ++i)
    for (int j = i + 1; j < 4; ++j)
      for (int x : Wraps(b[2 * i]))
        for (int y : Wraps(b[2 * j])) EXPECT_GE(std::abs(x - y), 8) << "levels " << i << ", " << j;
  // An explicit offset shifts the level by that fraction of its period.
  PatternConfig shifted;
  shifted.phase_offsets = {0, 0.25, 0, 0};
  const auto s = RenderAll(shifted, 1024);
  for (int x = 0; x + 16 < 1024; ++x) EXPECT_EQ(s[2].view().at(x, 0), a[2].view().at(x + 16, 0)) << x;
}

TEST(Sawtooth, StaggeredOffsetsForOtherRatiosSpreadTheWraps) {
  // Ratio 3: the wraps of level 1 fall on a third of level 2's period, so
  // level 2 goes to the middle of the larger gap.
  const auto o = StaggeredPhaseOffsets(3, 3);
  EXPECT_DOUBLE_EQ(o[1], 0.5);
  EXPECT_DOUBLE_EQ(o[2], 0.25);  // wraps at 3/4 of its period, a quarter period from either
  EXPECT_EQ(StaggeredPhaseOffsets(1, 2)[0], 0);
}

TEST(Sawtooth, NonPowerOfTwoPeriodRatio) {
  PatternConfig c;
  c.period_ratio = 2.3;
  ASSERT_TRUE(ValidatePatterns(c).ok());
  EXPECT_NEAR(PatternPeriod(c, 3), 128 / (2.3 * 2.3 * 2.3), 1e-12);
  const auto img = RenderAll(c, 1024);
  for (int level = 0; level < 4; ++level) {
    const std::vector<int> w = Wraps(img[2 * level]);
    ASSERT_GE(w.size(), 2u);
    const double spacing = static_cast<double>(w.back() - w.front()) / (w.size() - 1);
    EXPECT_NEAR(spacing, PatternPeriod(c, level), 1.0) << "level " << level;
  }
  c.period_ratio = 3.5;  // finest 128 / 3.5^3 = 3 px
  EXPECT_TRUE(Contains(ValidatePatterns(c).message(), "patterns.coarsest_period_px"));
  c.period_ratio = 1;
  EXPECT_TRUE(Contains(ValidatePatterns(c).message(), "patterns.period_ratio"));
}

TEST(Sawtooth, RejectsBadConfiguration) {
  Image<std::uint8_t> img;
  img.Allocate(64, 2);
  PatternConfig c;
  c.levels = 0;
  EXPECT_EQ(RenderPatternFrame(c, 0, img.view()).code(), Code::kOutOfRange);
  c.levels = 6;
  c.coarsest_period_px = 64;  // finest 2 px
  EXPECT_EQ(RenderPatternFrame(c, 0, img.view()).code(), Code::kOutOfRange);
  EXPECT_TRUE(Contains(ValidatePatterns(c).message(), "coarsest_period_px")) << ValidatePatterns(c).message();
  c = PatternConfig();
  EXPECT_EQ(RenderPatternFrame(c, 8, img.view()).code(), Code::kOutOfRange);
  c.phase_offsets[2] = 1.0;
  EXPECT_TRUE(Contains(ValidatePatterns(c).message(), "patterns.phase_offsets[2]"));
  c = PatternConfig();
  c.image_px_per_projector_px = 0;
  EXPECT_TRUE(Contains(ValidatePatterns(c).message(), "patterns.image_px_per_projector_px"));
}

TEST(Sinusoid, FramesRangeAndPhaseShifts) {
  const PatternConfig c = Sinusoid({128, 37.3, 14.1}, 4);
  ASSERT_TRUE(ValidatePatterns(c).ok());
  ASSERT_EQ(PatternFrameCount(c), 12);
  const auto img = RenderAll(c, 1280);
  int lo = 255, hi = 0;
  for (const auto& f : img)
    for (int x = 0; x < 1280; ++x) {
      lo = std::min<int>(lo, f.view().at(x, 0));
      hi = std::max<int>(hi, f.view().at(x, 0));
      EXPECT_EQ(f.view().at(x, 1), f.view().at(x, 0));
    }
  EXPECT_EQ(lo, 3);  // full swing with a small margin: 127.5 +- 125
  EXPECT_GE(hi, 252);
  EXPECT_LE(hi, 253);
  // The shifts of one period are steps of 1/shifts period: their first
  // Fourier coefficient over j has the column's phase 2 pi x / P.
  for (int k = 0; k < 3; ++k) {
    const double period = PatternPeriod(c, k);
    for (int x = 0; x < 1280; x += 7) {
      std::complex<double> z = 0;
      for (int j = 0; j < 4; ++j)
        z += static_cast<double>(img[4 * k + j].view().at(x, 0)) *
             std::polar(1.0, 2 * std::numbers::pi * j / 4);
      const double want = 2 * std::numbers::pi * (x + 0.5) / period;
      EXPECT_NEAR(std::abs(std::remainder(std::arg(z) - want, 2 * std::numbers::pi)), 0, 0.02)
          << "period " << period << " column " << x;
      EXPECT_NEAR(std::abs(z), 2 * 125, 2);
    }
  }
}

TEST(Sinusoid, PeriodsFromLevelsAndBadConfiguration) {
  PatternConfig c;
  c.type = PatternType::kSinusoid;
  c.levels = 3;
  c.period_ratio = 3;
  c.shifts = 3;
  ASSERT_EQ(PatternPeriodCount(c), 3);
  EXPECT_EQ(PatternFrameCount(c), 9);
  EXPECT_DOUBLE_EQ(PatternPeriod(c, 2), 128.0 / 9);
  c.shifts = 2;
  EXPECT_TRUE(Contains(ValidatePatterns(c).message(), "patterns.shifts"));
  c.shifts = 3;
  c.amplitude_dn = 0;
  EXPECT_TRUE(Contains(ValidatePatterns(c).message(), "patterns.amplitude_dn"));
  c.amplitude_dn = 60;  // a smaller swing: 127.5 +- 60
  const auto img = RenderAll(c, 256);
  int lo = 255, hi = 0;
  for (const auto& f : img)
    for (int x = 0; x < 256; ++x) {
      lo = std::min<int>(lo, f.view().at(x, 0));
      hi = std::max<int>(hi, f.view().at(x, 0));
    }
  EXPECT_GE(lo, 67);
  EXPECT_LE(hi, 188);
  PatternConfig many = Sinusoid({128, 64, 32, 16, 8, 6, 5, 4, 4}, 4);  // 36 frames
  EXPECT_TRUE(Contains(ValidatePatterns(many).message(), "more than 32")) << ValidatePatterns(many).message();
  PatternConfig fine = Sinusoid({128, 3}, 4);
  EXPECT_TRUE(Contains(ValidatePatterns(fine).message(), "patterns.periods_px[1]"));
}

TEST(RandomStripes, FramesRangeAndSeed) {
  const PatternConfig c = Random(12, 10);
  ASSERT_EQ(PatternFrameCount(c), 12);
  const auto a = RenderAll(c, 1280), b = RenderAll(c, 1280), other = RenderAll(Random(12, 11), 1280);
  int differ = 0;
  for (int i = 0; i < 12; ++i) {
    int zeros = 0, full = 0;
    for (int x = 0; x < 1280; ++x) {
      const int v = a[i].view().at(x, 0);
      zeros += v == 0;
      full += v == 255;
      ASSERT_EQ(v, b[i].view().at(x, 0)) << "the same seed gives the same stripes";
      EXPECT_EQ(a[i].view().at(x, 1), v);
      differ += v != other[i].view().at(x, 0);
    }
    // Stretched between the 1st and 99th percentile: about 1 % clipped at each end.
    EXPECT_GE(zeros, 8) << "frame " << i;
    EXPECT_LE(zeros, 30) << "frame " << i;
    EXPECT_GE(full, 8) << "frame " << i;
    EXPECT_LE(full, 30) << "frame " << i;
  }
  EXPECT_GT(differ, 12 * 1280 * 9 / 10) << "another seed gives other stripes";
  PatternConfig bad = Random(1, 1);
  EXPECT_TRUE(Contains(ValidatePatterns(bad).message(), "patterns.frames"));
  bad = Random(33, 1);
  EXPECT_TRUE(Contains(ValidatePatterns(bad).message(), "patterns.frames"));
  bad = Random(10, 1);
  bad.min_period_px = 3;
  EXPECT_TRUE(Contains(ValidatePatterns(bad).message(), "patterns.min_period_px"));
}

TEST(RandomStripes, NoSignalAtPeriodsShorterThanTheCutoff) {
  for (double min_period : {8.0, 16.0}) {
    PatternConfig c = Random(10, 3);
    c.min_period_px = min_period;
    constexpr int kN = 1024;
    const auto img = RenderAll(c, kN);
    std::vector<std::complex<double>> twiddle(kN);  // exp(-2 pi i m / N)
    for (int m = 0; m < kN; ++m) twiddle[m] = std::polar(1.0, -2 * std::numbers::pi * m / kN);
    for (int i = 0; i < 10; ++i) {
      // DFT along the row (Hann window: no leakage from the row's ends):
      // energy at frequencies above 1 / min_period (periods shorter than it)
      // against all energy but the mean.
      double mean = 0;
      for (int x = 0; x < kN; ++x) mean += img[i].view().at(x, 0);
      mean /= kN;
      std::vector<double> row(kN);
      for (int x = 0; x < kN; ++x) row[x] = (img[i].view().at(x, 0) - mean) * (0.5 - 0.5 * twiddle[x].real());
      double total = 0, above = 0;
      for (int f = 1; f <= kN / 2; ++f) {
        std::complex<double> z = 0;
        for (int x = 0; x < kN; ++x) z += row[x] * twiddle[(f * x) % kN];
        const double e = std::norm(z);
        total += e;
        if (f > kN / min_period) above += e;
      }
      EXPECT_LT(above / total, 1e-3) << "min_period " << min_period << " frame " << i;
    }
  }
}

TEST(PatternRepeat, SawtoothRepeatsJustBeforeItsCoarsestPeriod) {
  // The codes repeat exactly after the coarsest period (ratio 2); the
  // similarity passes 0.9 a few px before.
  for (double coarsest : {128.0, 64.0, 32.0}) {
    PatternConfig c;
    c.coarsest_period_px = coarsest;
    for (int window : {0, 1}) {
      Result<double> r = PatternRepeatDistance(c, 1280, kPatternRepeatSimilarity, 0, window);
      ASSERT_TRUE(r.ok()) << r.status().message();
      EXPECT_LE(*r, coarsest) << coarsest << ", window " << window;
      EXPECT_GE(*r, coarsest - 6) << coarsest << ", window " << window;
    }
  }
  PatternConfig c;
  EXPECT_EQ(*PatternRepeatDistance(c, 1280), 123);
  EXPECT_EQ(*PatternRepeatDistance(c, 1280, 0.99), 127);
  // A projector narrower than the period shows no repeat at all.
  EXPECT_EQ(*PatternRepeatDistance(c, 100), std::numeric_limits<double>::infinity());
  EXPECT_EQ(PatternRepeatDistance(c, 0).status().code(), Code::kOutOfRange);
}

TEST(PatternRepeat, SinusoidsRepeatWhereAllPeriodsRealign) {
  // For equal amplitudes the similarity of columns s apart is the mean of
  // cos(2 pi s / P_k), the same for every column.
  for (const std::vector<double>& periods :
       std::vector<std::vector<double>>{{128, 37.3, 14.1}, {128, 19.7}, {60}}) {
    const PatternConfig c = Sinusoid(periods, 4);
    int expect = 0;
    bool left_peak = false;
    for (int s = 1; s < 1280 && expect == 0; ++s) {
      double m = 0;
      for (double p : periods) m += std::cos(2 * std::numbers::pi * s / p);
      m /= periods.size();
      if (m < kPatternPeakEndSimilarity)
        left_peak = true;
      else if (left_peak && m >= kPatternRepeatSimilarity)
        expect = s;
    }
    Result<double> r = PatternRepeatDistance(c, 1280);
    ASSERT_TRUE(r.ok()) << r.status().message();
    EXPECT_NEAR(*r, expect, 1) << "periods[0] " << periods[0];
  }
  EXPECT_EQ(*PatternRepeatDistance(Sinusoid({128, 37.3, 14.1}, 4), 1280), 113);
}

TEST(PatternRepeat, RandomStripesOfTheShippedSeedNeverRepeat) {
  // config/scan-random.yaml: 12 frames, seed 10, on the simulated 1280 px projector.
  for (int window : {0, 1})
    EXPECT_EQ(*PatternRepeatDistance(Random(12, 10), 1280, kPatternRepeatSimilarity, 0, window),
              std::numeric_limits<double>::infinity());
  // Few frames: the codes of some far-apart columns look alike.
  Result<double> r = PatternRepeatDistance(Random(4, 1), 1280);
  ASSERT_TRUE(r.ok());
  EXPECT_LT(*r, 100);
}

TEST(PatternAlias, DefaultSawtoothPassesTheDefaultRangeACoarse32DoesNot) {
  // The simulated rig: 520..700 mm need 127 disparities, window radius 2.
  PatternConfig c;
  EXPECT_TRUE(CheckPatternAlias(c, 1280, 127, 2, 520, 700).ok()) << "123 x 1.25 = 154 px > 127";
  c.image_px_per_projector_px = 1.45;
  EXPECT_TRUE(CheckPatternAlias(c, 1280, 127, 2, 520, 700).ok());
  c.coarsest_period_px = 32;
  const Status s = CheckPatternAlias(c, 1280, 127, 2, 520, 700);
  EXPECT_EQ(s.code(), Code::kOutOfRange);
  EXPECT_TRUE(Contains(s.message(), "working range [520, 700] mm")) << s.message();
  EXPECT_TRUE(Contains(s.message(), "needs 127 disparities")) << s.message();
  EXPECT_TRUE(Contains(s.message(), "repeat after 45 px (31 projector px x 1.45)")) << s.message();
  EXPECT_TRUE(Contains(s.message(), "change patterns.coarsest_period_px")) << s.message();
  EXPECT_EQ(std::string(s.message()).find('\n'), std::string::npos);
  // A head that sees the stripes larger (a larger ratio) passes.
  c.image_px_per_projector_px = 4.5;
  EXPECT_TRUE(CheckPatternAlias(c, 1280, 127, 2, 520, 700).ok());
  // A narrower range passes too: 31 x 1.45 = 45 px > 40 disparities.
  c.image_px_per_projector_px = 1.45;
  EXPECT_TRUE(CheckPatternAlias(c, 1280, 40, 2, 580, 640).ok());
}

TEST(PatternAlias, NamesTheKeyOfEachType) {
  Status s = CheckPatternAlias(Sinusoid({40, 13}, 3), 1280, 127, 2, 520, 700);
  EXPECT_TRUE(Contains(s.message(), "change patterns.periods_px")) << s.message();
  s = CheckPatternAlias(Random(4, 1), 1280, 127, 2, 520, 700);
  EXPECT_TRUE(Contains(s.message(), "change patterns.seed")) << s.message();
  // The shipped sinusoids and random stripes pass on the simulated rig.
  PatternConfig sin = Sinusoid({128, 37.3, 14.1}, 4), rnd = Random(12, 10);
  sin.image_px_per_projector_px = rnd.image_px_per_projector_px = 1.45;
  EXPECT_TRUE(CheckPatternAlias(sin, 1280, 127, 2, 520, 700).ok());
  EXPECT_TRUE(CheckPatternAlias(rnd, 1280, 127, 2, 520, 700).ok());
  // A projector of unknown width is checked at the widest the head supports.
  PatternConfig c;
  c.coarsest_period_px = 32;
  EXPECT_EQ(CheckPatternAlias(c, 0, 127, 2, 520, 700).code(), Code::kOutOfRange);
}

TEST(PatternType, NamesRoundTrip) {
  for (PatternType t : {PatternType::kSawtooth, PatternType::kSinusoid, PatternType::kRandom}) {
    PatternType back = PatternType::kSawtooth;
    ASSERT_TRUE(ParsePatternType(PatternTypeName(t), &back));
    EXPECT_EQ(back, t);
  }
  PatternType t;
  EXPECT_FALSE(ParsePatternType("zigzag", &t));
}

}  // namespace
}  // namespace seamhead::test_patterns
