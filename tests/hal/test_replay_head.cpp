// The replay head: lends the recorded frames in order, one per trigger,
// checks the selected role against the recorded one, replays from the start
// after Flush(), and never hands out a frame twice without a release.
#include <gtest/gtest.h>

#include <vector>

#include "hal/mock/mock_clock.h"
#include "hal/replay/replay_head.h"
#include "test_util.h"

namespace seamhead::test_replay_head {
namespace {

using test::Contains;

struct Recorded {
  replay::ReplayHead head;
  mock::ManualClock clock;
  Recorded() {
    const std::vector<hal::Illumination> roles = {hal::Illumination::kPattern, hal::Illumination::kPattern,
                                                  hal::Illumination::kUniform};
    EXPECT_TRUE(head.Configure(16, 8, roles).ok());
    for (int i = 0; i < 3; ++i)
      for (int cam = 0; cam < 2; ++cam)
        for (int y = 0; y < 8; ++y)
          for (int x = 0; x < 16; ++x) head.frame(i, cam).at(x, y) = static_cast<std::uint8_t>(10 * i + cam);
    EXPECT_TRUE(head.camera().Start().ok());
  }
  Result<hal::StereoFrame> Next(hal::Illumination what, int index = 0) {
    SH_TRY(head.projector().Select(what, index));
    SH_TRY(head.camera_trigger().Pulse(clock, 10));
    return head.camera().Acquire(clock.DeadlineIn(5));
  }
};

TEST(ReplayHead, LendsTheRecordedFramesInOrderWithoutCopying) {
  Recorded r;
  for (int i = 0; i < 3; ++i) {
    auto f = r.Next(i < 2 ? hal::Illumination::kPattern : hal::Illumination::kUniform, i);
    ASSERT_TRUE(f.ok()) << f.status().message();
    EXPECT_EQ(f->info.sequence, static_cast<std::uint32_t>(i));
    EXPECT_EQ(f->left.at(3, 3), 10 * i);
    EXPECT_EQ(f->right.at(3, 3), 10 * i + 1);
    EXPECT_EQ(f->left.data, r.head.frame(i, 0).data) << "the frame is lent, not copied";
    ASSERT_TRUE(r.head.camera().Release(*f).ok());
  }
  auto past = r.Next(hal::Illumination::kPattern);
  EXPECT_EQ(past.status().code(), Code::kOutOfRange);
  EXPECT_TRUE(Contains(past.status().message(), "trigger 3 but the capture has 3 frames"));
}

TEST(ReplayHead, RefusesARoleThatDiffersFromTheRecording) {
  Recorded r;
  auto f = r.Next(hal::Illumination::kDark);
  ASSERT_FALSE(f.ok());
  EXPECT_TRUE(Contains(f.status().message(), "frame 0 was recorded as 'pattern' but the scan asks for 'dark'"))
      << f.status().message();
}

TEST(ReplayHead, OneFrameLentAtATimeAndFlushReplaysFromTheStart) {
  Recorded r;
  auto a = r.Next(hal::Illumination::kPattern, 0);
  ASSERT_TRUE(a.ok());
  auto b = r.Next(hal::Illumination::kPattern, 1);
  EXPECT_EQ(b.status().code(), Code::kFailedPrecondition) << "frame 0 is still lent";
  ASSERT_TRUE(r.head.camera().Release(*a).ok());
  EXPECT_FALSE(r.head.camera().Release(*a).ok()) << "a frame is given back once";
  EXPECT_EQ(r.head.camera().Flush(), 1) << "frame 1 was exposed, never taken";
  auto again = r.Next(hal::Illumination::kPattern, 0);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->info.sequence, 0u);
  // No trigger: the deadline passes.
  ASSERT_TRUE(r.head.camera().Release(*again).ok());
  EXPECT_EQ(r.head.camera().Acquire(r.clock.DeadlineIn(5)).status().code(), Code::kDeadlineExceeded);
  EXPECT_EQ(r.head.camera().counters().timeouts, 1u);
}

}  // namespace
}  // namespace seamhead::test_replay_head
