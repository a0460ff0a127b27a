// The null backend: devices that are not there answer, they do not crash.
#include <gtest/gtest.h>

#include "hal/mock/mock_clock.h"
#include "hal/null/null_devices.h"

namespace seamhead::test_null {
namespace {

TEST(NullBackend, AnswersWithoutDevices) {
  mock::ManualClock clock;
  hal::NullCamera cam(64, 32);
  EXPECT_EQ(cam.Acquire(clock.DeadlineIn(1)).status().code(), Code::kFailedPrecondition) << "not started";
  ASSERT_TRUE(cam.Start().ok());
  EXPECT_EQ(cam.Acquire(clock.DeadlineIn(1)).status().code(), Code::kUnavailable);
  EXPECT_EQ(cam.Flush(), 0);
  hal::NullProjector proj;
  EXPECT_EQ(proj.capacity(), 0);
  EXPECT_TRUE(proj.Select(hal::Illumination::kUniform).ok());
  EXPECT_TRUE(proj.WaitReady(clock.DeadlineIn(1)).ok());
  hal::NullDigitalOut out;
  EXPECT_TRUE(out.Pulse(clock, 5).ok());
  EXPECT_EQ(out.Pulse(clock, 0).code(), Code::kOutOfRange) << "a pulse has a width";
  hal::NullDigitalIn in(clock);
  const hal::TimeNs t0 = clock.Now();
  EXPECT_EQ(in.WaitEdge(t0 + 7 * hal::kNsPerMs).status().code(), Code::kDeadlineExceeded);
  EXPECT_EQ(clock.Now() - t0, 7 * hal::kNsPerMs) << "waited on the clock until the deadline";
}

}  // namespace
}  // namespace seamhead::test_null
