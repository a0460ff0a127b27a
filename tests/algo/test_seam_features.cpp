// Seam features in 2-D: the in-house bottom-hat and Canny against OpenCV's (cv::morphologyEx
// MORPH_BLACKHAT / MORPH_CLOSE, cv::Canny) on 1280x1024 synthetic images — a dark curved gap of 3-6 px
// on a noisy textured background — and the seam tracer on an S-shaped seam with known centre and width.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "algo/random.h"
#include "algo/seam_canny.h"
#include "algo/seam_features.h"
#include "algo/seam_morphology.h"
#include "algo/seam_spline.h"

namespace seamhead::test_seam_features {
namespace {

constexpr int kW = 1280, kH = 1024;

// The true seam: centre x(y) (an S over the rows) and the gap width across the seam (3 -> 6 px).
struct TrueSeam {
  double amplitude = 120, period = 800, x0 = 640;
  int first_row = 40, last_row = 984;
  int hidden_from = -1, hidden_to = -1;  // rows where the gap is not visible (a shadow, an obstacle)
  double gap_level = 35;                 // gray level inside the gap
  double Centre(double y) const { return x0 + amplitude * std::sin(2 * M_PI * (y - 100) / period); }
  double Slope(double y) const {
    return amplitude * 2 * M_PI / period * std::cos(2 * M_PI * (y - 100) / period);
  }
  double Width(double y) const { return 3 + 3 * y / kH; }
};

struct Synthetic {
  std::vector<std::uint8_t> pixels;
  cv::Mat mat() { return cv::Mat(kH, kW, CV_8UC1, pixels.data()); }
  Gray8 view() const { return {pixels.data(), kW, kH, kW}; }
};

// Textured, noisy steel-like background (low-frequency shading + fine texture + Gaussian noise, sigma
// `noise`); with `seam`, a dark gap rendered with 4x4 supersampling.
Synthetic Render(const TrueSeam* seam, double noise, std::uint32_t seed) {
  Synthetic s;
  s.pixels.resize(static_cast<std::size_t>(kW) * kH);
  Lcg rng(seed);
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const double bg = 150 + 25 * std::sin(x * 0.011 + 0.4) * std::cos(y * 0.007) +
                        8 * std::sin(x * 0.37 + y * 0.23) + 5 * std::sin(x * 0.9 - y * 1.3);
      double f = 0;
      if (seam && y >= seam->first_row && y <= seam->last_row &&
          (y < seam->hidden_from || y > seam->hidden_to)) {
        for (int sy = 0; sy < 4; ++sy) {
          const double yy = y - 0.375 + 0.25 * sy;
          const double half = 0.5 * seam->Width(yy) * std::sqrt(1 + seam->Slope(yy) * seam->Slope(yy));
          const double c = seam->Centre(yy);
          for (int sx = 0; sx < 4; ++sx) f += std::abs(x - 0.375 + 0.25 * sx - c) <= half ? 1.0 / 16 : 0.0;
        }
      }
      const double v = bg * (1 - f) + (seam ? seam->gap_level : 0) * f + noise * rng.Gaussian();
      s.pixels[static_cast<std::size_t>(y) * kW + x] =
          static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L));
    }
  return s;
}

cv::Mat Mat(std::vector<std::uint8_t>& v) {
  return cv::Mat(kH, kW, CV_8UC1, v.data());
}

int CountDifferent(const cv::Mat& a, const cv::Mat& b) {
  return cv::countNonZero(a != b);
}

// Fraction of the edge pixels of `a` that have an edge of `b` within 1 px (8-neighbourhood).
double WithinOnePixel(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat grown;
  cv::dilate(b, grown, cv::Mat::ones(3, 3, CV_8U));
  const int na = cv::countNonZero(a);
  return na == 0 ? 1.0 : static_cast<double>(cv::countNonZero(a & grown)) / na;
}

TEST(SeamMorphology, BottomHatAndClosingAreOpenCVsPixelForPixel) {
  const TrueSeam seam;
  Synthetic img = Render(&seam, 6, 11);
  Morphology morph;
  ASSERT_TRUE(morph.Configure(kW, kH).ok());
  std::vector<std::uint8_t> ours(img.pixels.size());
  const StructuringElement elements[] = {{15, 15}, {7, 7}, {16, 10}, {1, 21}, {21, 1}, {2, 2}, {1, 1}};
  for (const StructuringElement& se : elements) {
    const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(se.width, se.height));
    cv::Mat ref;
    ASSERT_TRUE(morph.BottomHat(img.view(), se, {ours.data(), kW, kH, kW}).ok());
    cv::morphologyEx(img.mat(), ref, cv::MORPH_BLACKHAT, kernel);
    EXPECT_EQ(CountDifferent(Mat(ours), ref), 0) << "bottom-hat " << se.width << "x" << se.height;
    ASSERT_TRUE(morph.Close(img.view(), se, {ours.data(), kW, kH, kW}).ok());
    cv::morphologyEx(img.mat(), ref, cv::MORPH_CLOSE, kernel);
    EXPECT_EQ(CountDifferent(Mat(ours), ref), 0) << "closing " << se.width << "x" << se.height;
    ASSERT_TRUE(morph.Erode(img.view(), se, {ours.data(), kW, kH, kW}).ok());
    cv::erode(img.mat(), ref, kernel);
    EXPECT_EQ(CountDifferent(Mat(ours), ref), 0) << "erosion " << se.width << "x" << se.height;
  }
  // A binary edge map closes like OpenCV's too.
  cv::Mat edges, ref;
  cv::Canny(img.mat(), edges, 60, 150);
  ASSERT_TRUE(morph.Close({edges.data, kW, kH, kW}, {1, 3}, {ours.data(), kW, kH, kW}).ok());
  cv::morphologyEx(edges, ref, cv::MORPH_CLOSE, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(1, 3)));
  EXPECT_EQ(CountDifferent(Mat(ours), ref), 0);
}

TEST(SeamMorphology, RefusesBadElementsSizesAndInPlaceCalls) {
  Morphology morph;
  std::vector<std::uint8_t> a(64), b(64);
  EXPECT_EQ(morph.BottomHat({a.data(), 8, 8, 8}, {3, 3}, {b.data(), 8, 8, 8}).code(),
            Code::kFailedPrecondition);
  ASSERT_TRUE(morph.Configure(8, 8).ok());
  const Status s = morph.BottomHat({a.data(), 8, 8, 8}, {0, 3}, {b.data(), 8, 8, 8});
  EXPECT_EQ(s.code(), Code::kOutOfRange);
  EXPECT_STREQ(s.message(), "morphology: structuring element 0x3 outside [1, 255]");
  EXPECT_EQ(morph.Dilate({a.data(), 8, 8, 8}, {3, 3}, {b.data(), 4, 8, 4}).code(), Code::kInvalidArgument);
  EXPECT_EQ(morph.Dilate({a.data(), 8, 8, 8}, {3, 3}, {a.data(), 8, 8, 8}).code(), Code::kInvalidArgument);
  std::vector<std::uint8_t> big(16 * 16), big2(16 * 16);
  EXPECT_EQ(morph.Dilate({big.data(), 16, 16, 16}, {3, 3}, {big2.data(), 16, 16, 16}).code(),
            Code::kInvalidArgument);
}

TEST(SeamCanny, SobelEdgeMapsAreOpenCVsBitForBit) {
  const TrueSeam seam;
  Synthetic img = Render(&seam, 6, 12);
  Morphology morph;
  ASSERT_TRUE(morph.Configure(kW, kH).ok());
  std::vector<std::uint8_t> bh(img.pixels.size()), ours(img.pixels.size());
  ASSERT_TRUE(morph.BottomHat(img.view(), {15, 15}, {bh.data(), kW, kH, kW}).ok());
  CannyDetector canny;
  ASSERT_TRUE(canny.Configure(kW, kH).ok());
  struct Case {
    std::vector<std::uint8_t>* image;
    double low, high;
    bool l2;
  };
  const Case cases[] = {
      {&img.pixels, 60, 150, false}, {&img.pixels, 150, 60, true}, {&bh, 40, 100, false},
      {&bh, 20, 60, true},           {&bh, 0, 0, false},           {&img.pixels, 200, 400, false}};
  for (const Case& c : cases) {
    CannyConfig cc;
    cc.low = c.low;
    cc.high = c.high;
    cc.l2_gradient = c.l2;
    const Result<int> n = canny.Detect({c.image->data(), kW, kH, kW}, cc, {ours.data(), kW, kH, kW});
    ASSERT_TRUE(n.ok()) << n.status().message();
    cv::Mat ref;
    cv::Canny(Mat(*c.image), ref, c.low, c.high, 3, c.l2);
    const int different = CountDifferent(Mat(ours), ref);
    EXPECT_EQ(different, 0) << c.low << "/" << c.high << (c.l2 ? " L2" : " L1");
    EXPECT_EQ(*n, cv::countNonZero(ref));
    std::printf("canny %s %g/%g %s: %d edge pixels, %d differ from cv::Canny\n",
                c.image == &bh ? "bottom-hat" : "image", c.low, c.high, c.l2 ? "L2" : "L1", *n, different);
  }
}

TEST(SeamCanny, GaussianGradientsAgreeWithGaussianBlurThenCanny) {
  const TrueSeam seam;
  Synthetic img = Render(&seam, 8, 13);
  CannyDetector canny;
  ASSERT_TRUE(canny.Configure(kW, kH).ok());
  std::vector<std::uint8_t> ours(img.pixels.size());
  for (const double sigma : {0.8, 1.0, 1.4, 2.0}) {
    CannyConfig cc;
    cc.low = 30;
    cc.high = 80;
    cc.sigma = sigma;
    ASSERT_TRUE(canny.Detect(img.view(), cc, {ours.data(), kW, kH, kW}).ok());
    cv::Mat blurred, ref;
    cv::GaussianBlur(img.mat(), blurred, cv::Size(0, 0), sigma);
    cv::Canny(blurred, ref, cc.low, cc.high);
    const int blur_diff = cv::countNonZero(
        blurred != cv::Mat(kH, kW, CV_8UC1, const_cast<std::uint8_t*>(canny.smoothed().data)));
    const double a = WithinOnePixel(Mat(ours), ref), b = WithinOnePixel(ref, Mat(ours));
    const double same =
        1.0 - static_cast<double>(CountDifferent(Mat(ours), ref)) / std::max(1, cv::countNonZero(ref));
    std::printf(
        "canny sigma %.1f: %d of %d smoothed pixels differ from cv::GaussianBlur; edges within 1 px: "
        "%.4f (ours in OpenCV's), %.4f (OpenCV's in ours); identical-pixel ratio %.4f\n",
        sigma, blur_diff, kW * kH, a, b, same);
    EXPECT_GE(a, 0.99);
    EXPECT_GE(b, 0.99);
  }
}

TEST(SeamCanny, RefusesBadConfigurationAndSizes) {
  CannyDetector canny;
  std::vector<std::uint8_t> a(100), b(100);
  EXPECT_EQ(canny.Detect({a.data(), 10, 10, 10}, {}, {b.data(), 10, 10, 10}).status().code(),
            Code::kFailedPrecondition);
  ASSERT_TRUE(canny.Configure(10, 10).ok());
  CannyConfig bad;
  bad.sigma = 9;
  const Status s = canny.Detect({a.data(), 10, 10, 10}, bad, {b.data(), 10, 10, 10}).status();
  EXPECT_EQ(s.code(), Code::kOutOfRange);
  EXPECT_STREQ(s.message(), "canny: sigma 9 px, need 0 or [0.3, 5]");
  bad = {};
  bad.low = NAN;
  EXPECT_EQ(canny.Detect({a.data(), 10, 10, 10}, bad, {b.data(), 10, 10, 10}).status().code(),
            Code::kOutOfRange);
  EXPECT_EQ(canny.Detect({a.data(), 10, 10, 10}, {}, {b.data(), 5, 10, 5}).status().code(),
            Code::kInvalidArgument);
}

TEST(SeamSpline, InterpolatesSmoothsAndTendsToTheRegressionLine) {
  SmoothingSpline sp;
  ASSERT_TRUE(sp.Configure(500).ok());
  std::vector<double> t, y, w;
  Lcg rng(3);
  for (int i = 0; i < 400; ++i) {
    t.push_back(i + 0.3 * (i % 3));
    y.push_back(10 * std::sin(t.back() / 40.0) + 0.3 * rng.Gaussian());
    w.push_back(1.0);
  }
  // s = 0 interpolates.
  ASSERT_TRUE(sp.Fit(t.data(), y.data(), nullptr, 400, 0).ok());
  double worst = 0;
  for (int i = 0; i < 400; ++i) worst = std::max(worst, std::abs(sp.Eval(t[i]) - y[i]));
  EXPECT_LT(worst, 1e-9);
  // Moderate smoothing recovers the sine well below the noise; the slope too.
  ASSERT_TRUE(sp.Fit(t.data(), y.data(), w.data(), 400, 6).ok());
  double rms = 0, slope_err = 0;
  for (int i = 20; i < 380; ++i) {
    double d;
    const double v = sp.Eval(i, &d);
    rms += std::pow(v - 10 * std::sin(i / 40.0), 2);
    slope_err = std::max(slope_err, std::abs(d - 0.25 * std::cos(i / 40.0)));
  }
  rms = std::sqrt(rms / 360);
  std::printf("smoothing spline: value rms %.3f (noise 0.3), slope max error %.4f\n", rms, slope_err);
  EXPECT_LT(rms, 0.1);
  EXPECT_LT(slope_err, 0.03);
  // Very strong smoothing: the least-squares line.
  std::vector<double> line;
  for (int i = 0; i < 400; ++i) line.push_back(2 + 0.5 * t[i] + (i % 2 ? 1 : -1));
  ASSERT_TRUE(sp.Fit(t.data(), line.data(), nullptr, 400, 1e4).ok());
  EXPECT_NEAR(sp.Eval(100), 52, 0.02);
  double slope;
  sp.Eval(3000, &slope);
  EXPECT_NEAR(slope, 0.5, 1e-3);
  // Degenerate input.
  EXPECT_EQ(sp.Fit(t.data(), y.data(), nullptr, 1, 1).code(), Code::kInvalidArgument);
  std::vector<double> dup = {0, 1, 1, 2};
  const Status s = sp.Fit(dup.data(), y.data(), nullptr, 4, 1);
  EXPECT_EQ(s.code(), Code::kInvalidArgument);
  EXPECT_STREQ(s.message(), "smoothing spline: t not increasing at point 2 (1 after 1)");
  EXPECT_EQ(sp.Fit(t.data(), y.data(), nullptr, 501, 1).code(), Code::kResourceExhausted);
}

TEST(SeamFeatures, TracesAnSShapedSeamToSubpixelCentreAndWidth) {
  const TrueSeam seam;
  Synthetic img = Render(&seam, 6, 21);
  SeamDetector2D detector;
  ASSERT_TRUE(detector.Configure(kW, kH, SeamFeatureConfig{}).ok());
  SeamPieces2D pieces;
  ASSERT_TRUE(pieces.Configure().ok());
  SeamDetectStats stats;
  const Status st = detector.Detect(img.view(), &pieces, &stats);
  ASSERT_TRUE(st.ok()) << st.message();
  std::printf("seam: %d edge px, %d pairs, %d traces (%d short), %d outliers, %d pieces\n", stats.edge_pixels,
              stats.candidates, stats.traces, stats.short_traces, stats.outliers, stats.pieces);
  for (const SeamPiece2D& q : pieces.pieces())
    std::printf("  piece rows %d..%d, %d measured, quality %.2f, rms %.3f px, centre %.1f\n", q.first_row,
                q.first_row + q.count - 1, q.measured, q.quality, q.rms_px, pieces.samples(q)[0].centre_x);
  ASSERT_EQ(pieces.pieces().size(), 1u);
  const SeamPiece2D& p = pieces.pieces()[0];
  EXPECT_LE(p.first_row, seam.first_row + 3);
  EXPECT_GE(p.first_row + p.count - 1, seam.last_row - 3);
  double c2 = 0, cmax = 0, wsum = 0, wmax = 0, lmax = 0;
  int n = 0;
  for (const SeamSample2D& s : pieces.samples(p)) {
    if (s.y < seam.first_row + 5 || s.y > seam.last_row - 5) continue;
    const double ec = s.centre_x - seam.Centre(s.y), ew = s.width_px - seam.Width(s.y);
    const double el =
        s.left_x - (seam.Centre(s.y) - 0.5 * seam.Width(s.y) * std::sqrt(1 + std::pow(seam.Slope(s.y), 2)));
    c2 += ec * ec;
    cmax = std::max(cmax, std::abs(ec));
    wsum += ew;
    wmax = std::max(wmax, std::abs(ew));
    lmax = std::max(lmax, std::abs(el));
    ++n;
    EXPECT_TRUE(std::isfinite(s.centre_x) && std::isfinite(s.width_px) && s.quality >= 0 && s.quality <= 1);
  }
  std::printf(
      "seam: %d rows, centre rms %.3f px max %.3f px, width mean error %+.3f px max %.3f px, "
      "left edge max %.3f px, quality %.2f, edge rms %.3f px, %d rows measured\n",
      n, std::sqrt(c2 / n), cmax, wsum / n, wmax, lmax, p.quality, p.rms_px, p.measured);
  EXPECT_LT(std::sqrt(c2 / n), 0.15);
  EXPECT_LT(cmax, 0.5);
  EXPECT_LT(std::abs(wsum / n), 0.25);
  EXPECT_LT(wmax, 0.8);
}

TEST(SeamFeatures, ANoisierFainterSeamInterruptedByAShadowGivesTwoPieces) {
  TrueSeam seam;
  seam.hidden_from = 430;
  seam.hidden_to = 520;
  seam.gap_level = 80;
  Synthetic img = Render(&seam, 12, 22);
  SeamDetector2D detector;
  ASSERT_TRUE(detector.Configure(kW, kH, SeamFeatureConfig{}).ok());
  SeamPieces2D pieces;
  ASSERT_TRUE(pieces.Configure().ok());
  SeamDetectStats stats;
  ASSERT_TRUE(detector.Detect(img.view(), &pieces, &stats).ok());
  for (const SeamPiece2D& q : pieces.pieces())
    std::printf("  piece rows %d..%d, %d measured, quality %.2f, rms %.3f px\n", q.first_row,
                q.first_row + q.count - 1, q.measured, q.quality, q.rms_px);
  ASSERT_EQ(pieces.pieces().size(), 2u);
  const SeamPiece2D &a = pieces.pieces()[0], &b = pieces.pieces()[1];
  EXPECT_LE(a.first_row + a.count - 1, seam.hidden_from);  // not bridged across the shadow
  EXPECT_GE(b.first_row, seam.hidden_to);
  double c2 = 0, w = 0;
  int n = 0;
  for (const SeamPiece2D& p : pieces.pieces())
    for (const SeamSample2D& s : pieces.samples(p)) {
      if (s.y < seam.first_row + 5 || s.y > seam.last_row - 5) continue;
      c2 += std::pow(s.centre_x - seam.Centre(s.y), 2);
      w += s.width_px - seam.Width(s.y);
      ++n;
    }
  std::printf(
      "seam, noise 12, contrast 70, shadow rows %d..%d: pieces rows %d..%d and %d..%d, centre rms %.3f px, "
      "width mean error %+.3f px\n",
      seam.hidden_from, seam.hidden_to, a.first_row, a.first_row + a.count - 1, b.first_row,
      b.first_row + b.count - 1, std::sqrt(c2 / n), w / n);
  EXPECT_GE(a.count + b.count,
            (seam.last_row - seam.first_row + 1) - (seam.hidden_to - seam.hidden_from + 1) - 12);
  EXPECT_LT(std::sqrt(c2 / n), 0.3);
  EXPECT_LT(std::abs(w / n), 0.3);
}

TEST(SeamFeatures, NoSeamNoPiece) {
  // Texture and noise only; then dark areas that are no seam: a wide band, isolated dots, a single edge.
  Synthetic plain = Render(nullptr, 8, 31);
  SeamDetector2D detector;
  ASSERT_TRUE(detector.Configure(kW, kH, SeamFeatureConfig{}).ok());
  SeamPieces2D pieces;
  ASSERT_TRUE(pieces.Configure().ok());
  SeamDetectStats stats;
  ASSERT_TRUE(detector.Detect(plain.view(), &pieces, &stats).ok());
  EXPECT_EQ(pieces.pieces().size(), 0u) << stats.candidates << " pairs, " << stats.traces << " traces";
  Synthetic other = Render(nullptr, 6, 32);
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      std::uint8_t& v = other.pixels[static_cast<std::size_t>(y) * kW + x];
      if (x >= 300 && x < 325) v = 30;                                   // 25 px wide dark band
      if (x >= 800) v = static_cast<std::uint8_t>(std::max(0, v - 90));  // a step: one edge only
      if ((x - 600) % 40 < 4 && (y % 40) < 4) v = 30;                    // 4x4 dots
    }
  ASSERT_TRUE(detector.Detect(other.view(), &pieces, &stats).ok());
  EXPECT_EQ(pieces.pieces().size(), 0u) << stats.candidates << " pairs, " << stats.traces << " traces";
}

TEST(SeamFeatures, RefusesBadConfigurationAndImages) {
  SeamDetector2D detector;
  SeamPieces2D pieces;
  ASSERT_TRUE(pieces.Configure(100).ok());
  std::vector<std::uint8_t> img(64 * 64, 128);
  EXPECT_EQ(detector.Detect({img.data(), 64, 64, 64}, &pieces).code(), Code::kFailedPrecondition);
  SeamFeatureConfig c;
  c.max_width_px = 20;
  Status s = detector.Configure(64, 64, c);
  EXPECT_EQ(s.code(), Code::kOutOfRange);
  EXPECT_STREQ(s.message(), "seam: bottom-hat element 15x15 must be wider than the widest gap (20 px)");
  c = {};
  c.min_rows = 100;
  EXPECT_EQ(detector.Configure(64, 64, c).code(), Code::kOutOfRange);
  ASSERT_TRUE(detector.Configure(64, 64, SeamFeatureConfig{}).ok());
  s = detector.Detect({img.data(), 32, 64, 32}, &pieces);
  EXPECT_EQ(s.code(), Code::kInvalidArgument);
  EXPECT_STREQ(s.message(), "seam: image 32x64, configured 64x64");
  SeamPieces2D unconfigured;
  EXPECT_EQ(detector.Detect({img.data(), 64, 64, 64}, &unconfigured).code(), Code::kInvalidArgument);
  ASSERT_TRUE(detector.Detect({img.data(), 64, 64, 64}, &pieces).ok());  // flat image: no seam, no error
  EXPECT_TRUE(pieces.pieces().empty());
}

}  // namespace
}  // namespace seamhead::test_seam_features
