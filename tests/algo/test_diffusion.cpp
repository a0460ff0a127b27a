// Perona–Malik diffusion of disparity: smooths a noisy plane and a noisy cylinder, keeps a depth step
// sharp, never touches invalid pixels, and validates its configuration.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "algo/diffusion.h"
#include "algo/sssd.h"
#include "synthetic_scene.h"

namespace seamhead::test_diffusion {
namespace {

constexpr int kW = 1280, kH = 1024;

DiffusionConfig On() {
  DiffusionConfig c;
  c.enabled = true;
  c.iterations = 10;
  c.k_px = 0.5f;
  c.lambda = 0.2f;
  c.max_step_px = 1.0f;
  return c;
}

// rms of (a - truth) over valid pixels passing `use`.
template <typename Use>
double Rms(const std::vector<float>& a, const std::vector<float>& truth, Use use) {
  double s2 = 0;
  long n = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * kW + x;
      if (!IsValidDisparity(a[i]) || !use(x, y)) continue;
      s2 += (a[i] - truth[i]) * (a[i] - truth[i]);
      ++n;
    }
  return std::sqrt(s2 / std::max(n, 1L));
}

// Mean over rows of the 10-90 % rise distance of the step at x = 640: from the last sample below 10 %
// to the first above 90 % of the local step (1 px for an ideal sampled step).
double StepWidth(const std::vector<float>& d, const std::vector<float>& truth) {
  double sum = 0;
  int rows = 0;
  for (int y = 100; y < kH - 100; y += 7) {
    const float* r = d.data() + static_cast<std::size_t>(y) * kW;
    const float* t = truth.data() + static_cast<std::size_t>(y) * kW;
    const float lo = t[630], hi = t[650];
    int last_low = -1, first_high = -1;
    bool bad = false;
    for (int x = 630; x <= 650; ++x) {
      if (!IsValidDisparity(r[x])) {
        bad = true;
        break;
      }
      const float f = (r[x] - (lo + (t[x] - t[630]) * (x < 640))) / (hi - lo);  // rough, plane slope is tiny
      if (f < 0.1f) last_low = x;
      if (f > 0.9f && first_high < 0) first_high = x;
    }
    if (bad || last_low < 0 || first_high < 0) continue;
    sum += first_high - last_low;
    ++rows;
  }
  return sum / std::max(rows, 1);
}

TEST(Diffusion, SmoothsPlaneAndKeepsDepthStepSharp) {
  std::vector<float> truth(static_cast<std::size_t>(kW) * kH), d(truth.size());
  std::mt19937 rng(3);
  std::normal_distribution<float> g(0, 0.1f);
  std::uniform_real_distribution<float> u(0, 1);
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * kW + x;
      truth[i] = (x < 640 ? 180.0f : 190.0f) + 0.02f * x + 0.01f * y;  // a 10 px depth step
      d[i] = truth[i] + g(rng);
      if (u(rng) < 0.03f || (x > 300 && x < 350 && y > 300 && y < 350)) d[i] = kInvalidDisparity;
    }
  const std::vector<float> before = d;
  DisparityDiffusion diff;
  ASSERT_TRUE(diff.Configure(kW, kH).ok());
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_TRUE(diff.Apply({d.data(), kW, kH, kW}, On()).ok());
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  auto away = [](int x, int) { return std::abs(x - 640) > 3; };
  const double rms0 = Rms(before, truth, away), rms1 = Rms(d, truth, away);
  const double w0 = StepWidth(before, truth), w1 = StepWidth(d, truth);
  std::printf(
      "diffusion 1280x1024, 10 iterations: %.1f ms; plane rms %.4f -> %.4f px; step width %.2f -> %.2f px\n",
      ms, rms0, rms1, w0, w1);
  EXPECT_LT(rms1, 0.35 * rms0);
  EXPECT_LE(w1, w0 + 0.05);
  EXPECT_LE(w1, 1.1);
  for (std::size_t i = 0; i < d.size(); ++i) {
    ASSERT_EQ(IsValidDisparity(before[i]), IsValidDisparity(d[i])) << i;
    if (!IsValidDisparity(before[i])) {
      ASSERT_EQ(d[i], kInvalidDisparity);
    }
    ASSERT_FALSE(std::isnan(d[i]));
  }
}

TEST(Diffusion, SmoothsCylinderWithoutFlatteningIt) {
  // A pipe (r 40 mm) on a table seen from 500 mm, disparity f B / Z with f 1400 px, B 100 mm.
  const test::Camera cam =
      test::Camera::LookAt({0, -60, 500}, {0, 0, 0}, kW, kH, 1400, Eigen::Vector3d::UnitY());
  std::vector<test::Shape> shapes = {test::Shape::Plane({0, 0, 0}, {0, 0, 1}),
                                     test::Shape::Cylinder({0, 0, 40}, {0, 1, 0}, 40, 400)};
  const test::Rendered r = test::Render(shapes, cam);
  std::vector<float> truth(r.depth.size()), d(r.depth.size());
  std::mt19937 rng(4);
  std::normal_distribution<float> g(0, 0.1f);
  for (std::size_t i = 0; i < truth.size(); ++i) {
    truth[i] = std::isnan(r.depth[i]) ? kInvalidDisparity : static_cast<float>(1400.0 * 100.0 / r.depth[i]);
    d[i] = IsValidDisparity(truth[i]) ? truth[i] + g(rng) : kInvalidDisparity;
  }
  const std::vector<float> before = d;
  DisparityDiffusion diff;
  ASSERT_TRUE(diff.Configure(kW, kH).ok());
  ASSERT_TRUE(diff.Apply({d.data(), kW, kH, kW}, On()).ok());
  // Cylinder pixels whose 5x5 neighbourhood is on the cylinder too (no silhouette).
  auto on_pipe = [&](int x, int y) {
    if (x < 2 || y < 2 || x >= kW - 2 || y >= kH - 2) return false;
    for (int j = -2; j <= 2; ++j)
      for (int i = -2; i <= 2; ++i)
        if (r.shape[static_cast<std::size_t>(y + j) * kW + x + i] != 1) return false;
    return true;
  };
  double bias = 0;
  long n = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x)
      if (on_pipe(x, y)) {
        bias += d[static_cast<std::size_t>(y) * kW + x] - truth[static_cast<std::size_t>(y) * kW + x];
        ++n;
      }
  bias /= std::max(n, 1L);
  const double rms0 = Rms(before, truth, on_pipe), rms1 = Rms(d, truth, on_pipe);
  std::printf("diffusion on a pipe: rms %.4f -> %.4f px, mean bias %+.4f px over %ld px\n", rms0, rms1, bias,
              n);
  EXPECT_LT(rms1, 0.5 * rms0);
  EXPECT_LT(std::fabs(bias), 0.01);
}

TEST(Diffusion, InvalidNeighboursGiveNoFlux) {
  const int w = 64, h = 48;
  std::vector<float> d(static_cast<std::size_t>(w) * h, 50.0f);
  for (int x = 0; x < w; ++x) d[20 * w + x] = kInvalidDisparity;  // an invalid row through a flat field
  d[10 * w + 10] = 60.0f;                                         // a spike beyond max_step: isolated
  DisparityDiffusion diff;
  ASSERT_TRUE(diff.Configure(w, h).ok());
  ASSERT_TRUE(diff.Apply({d.data(), w, h, w}, On()).ok());
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const float v = d[static_cast<std::size_t>(y) * w + x];
      const float expected = y == 20 ? kInvalidDisparity : (y == 10 && x == 10) ? 60.0f : 50.0f;
      EXPECT_EQ(v, expected) << x << "," << y;
    }
}

TEST(Diffusion, ConfigurationAndSizeErrors) {
  DisparityDiffusion diff;
  std::vector<float> d(100, 1.0f);
  EXPECT_EQ(diff.Apply({d.data(), 10, 10, 10}, On()).code(), Code::kFailedPrecondition);
  ASSERT_TRUE(diff.Configure(10, 10).ok());
  EXPECT_EQ(diff.Apply({d.data(), 10, 9, 10}, On()).code(), Code::kInvalidArgument);
  DiffusionConfig c = On();
  c.lambda = 0.3f;
  const Status s = diff.Apply({d.data(), 10, 10, 10}, c);
  EXPECT_EQ(s.code(), Code::kOutOfRange);
  EXPECT_NE(std::string(s.message()).find("lambda"), std::string::npos) << s.message();
  c = On();
  c.iterations = 0;
  EXPECT_EQ(ValidateDiffusionConfig(c).code(), Code::kOutOfRange);
  c = On();
  c.k_px = 0;
  EXPECT_EQ(ValidateDiffusionConfig(c).code(), Code::kOutOfRange);
  c.enabled = false;  // off: nothing is checked or changed
  d[5] = 3.0f;
  EXPECT_TRUE(diff.Apply({d.data(), 10, 10, 10}, c).ok());
  EXPECT_EQ(d[5], 3.0f);
}

}  // namespace
}  // namespace seamhead::test_diffusion
