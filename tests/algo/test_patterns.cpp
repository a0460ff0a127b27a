#include <gtest/gtest.h>

#include <cmath>

#include "algo/core/image.h"
#include "algo/patterns.h"

namespace seamhead {
namespace {

TEST(Sawtooth, RampInverseAndHalvingPeriods) {
  SawtoothConfig c{4, 128};
  ASSERT_EQ(SawtoothFrameCount(c), 8);
  Image<std::uint8_t> img[8];
  for (int i = 0; i < 8; ++i) {
    img[i].Allocate(512, 4);
    ASSERT_TRUE(RenderSawtoothFrame(c, i, img[i].view()).ok());
  }
  for (int level = 0; level < 4; ++level) {
    const int period = 128 >> level;
    const auto ramp = img[2 * level].view(), inv = img[2 * level + 1].view();
    for (int x = 0; x < 512; ++x) {
      // Inverse is 255 - ramp; every row is the same (stripes across x).
      EXPECT_EQ(ramp.at(x, 0) + inv.at(x, 0), 255);
      EXPECT_EQ(ramp.at(x, 3), ramp.at(x, 0));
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

TEST(Sawtooth, RejectsBadConfiguration) {
  Image<std::uint8_t> img;
  img.Allocate(64, 2);
  EXPECT_EQ(RenderSawtoothFrame({0, 128}, 0, img.view()).code(), Code::kOutOfRange);
  EXPECT_EQ(RenderSawtoothFrame({6, 64}, 0, img.view()).code(), Code::kOutOfRange);  // finest 2 px
  EXPECT_EQ(RenderSawtoothFrame({4, 128}, 8, img.view()).code(), Code::kOutOfRange);
  const Status s = ValidateSawtooth({6, 64});
  EXPECT_NE(std::string(s.message()).find("coarsest_period_px"), std::string::npos) << s.message();
}

}  // namespace
}  // namespace seamhead
