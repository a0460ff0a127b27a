// Speckle filter: small disparity islands go, large regions and slopes stay;
// compared with OpenCV's filterSpeckles on the same map.
#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>

#include "algo/speckle.h"
#include "algo/sssd.h"

namespace seamhead::test_speckle {
namespace {

constexpr int kW = 80, kH = 60;

TEST(Speckle, RemovesSmallIslandsKeepsRegionsAndSlopes) {
  Image<float> d;
  d.Allocate(kW, kH);
  d.Fill(kInvalidDisparity);
  // A large slanted region (steps of 0.05 px per column: one region).
  for (int y = 5; y < 50; ++y)
    for (int x = 5; x < 60; ++x) d.view().at(x, y) = 30.0f + 0.05f * x;
  // A 3x3 island of a different disparity inside it, and a lone pixel outside.
  for (int y = 20; y < 23; ++y)
    for (int x = 20; x < 23; ++x) d.view().at(x, y) = 60.0f;
  d.view().at(70, 55) = 12.0f;
  SpeckleFilter f;
  ASSERT_TRUE(f.Configure(kW, kH).ok());
  int removed = -1;
  ASSERT_TRUE(f.Apply(d.view(), 16, 1.0f, &removed).ok());
  EXPECT_EQ(removed, 10);
  EXPECT_FALSE(IsValidDisparity(d.view().at(21, 21))) << "the island is removed";
  EXPECT_FALSE(IsValidDisparity(d.view().at(70, 55))) << "the lone pixel is removed";
  EXPECT_TRUE(IsValidDisparity(d.view().at(40, 40))) << "the large region stays";
  EXPECT_FLOAT_EQ(d.view().at(59, 49), 30.0f + 0.05f * 59);
}

TEST(Speckle, AgreesWithOpenCvFilterSpeckles) {
  // Random disparities in blocks: both filters must invalidate the same pixels.
  cv::Mat ref(kH, kW, CV_16SC1);
  Image<float> d;
  d.Allocate(kW, kH);
  cv::RNG rng(5);
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const int block = (x / 7 + (y / 5) * 13) % 9;
      int v = block == 0 ? -1 : 20 + block * 3 + (rng.uniform(0, 10) == 0 ? 9 : 0);
      ref.at<short>(y, x) = static_cast<short>(v < 0 ? -16 : v * 16);
      d.view().at(x, y) = v < 0 ? kInvalidDisparity : static_cast<float>(v);
    }
  const int min_region = 12;
  cv::filterSpeckles(ref, -16, min_region, 16);  // maxDiff 1 px in the x16 format
  SpeckleFilter f;
  ASSERT_TRUE(f.Configure(kW, kH).ok());
  int removed = 0;
  ASSERT_TRUE(f.Apply(d.view(), min_region + 1, 1.0f, &removed).ok());
  int differ = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) differ += (ref.at<short>(y, x) == -16) != !IsValidDisparity(d.view().at(x, y));
  EXPECT_GT(removed, 0);
  EXPECT_EQ(differ, 0);
}

TEST(Speckle, RefusesAMapOfTheWrongSize) {
  SpeckleFilter f;
  Image<float> d;
  d.Allocate(10, 10);
  EXPECT_EQ(f.Apply(d.view(), 4, 1, nullptr).code(), Code::kFailedPrecondition);
  ASSERT_TRUE(f.Configure(kW, kH).ok());
  EXPECT_EQ(f.Apply(d.view(), 4, 1, nullptr).code(), Code::kInvalidArgument);
}

}  // namespace
}  // namespace seamhead::test_speckle
