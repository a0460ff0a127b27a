// GPIO lines and the DLP projector against a fake libgpiod: chip / line
// lookup and their errors, active-low, recorded pulses, debounce of a
// bouncing input, timeouts, and the projector's advance / strobe handshake.
#include <gtest/gtest.h>

#include <string>

#include "hal/linux/gpio_projector.h"
#include "hal/linux/gpiod_line.h"
#include "tests/hal/linux/fake_gpiod.h"
#include "tests/support/test_util.h"

namespace seamhead {
namespace {

using linux_hal::GpioIn;
using linux_hal::GpioLineConfig;
using linux_hal::GpioOut;
using testing::FakeGpiod;
using testing::ManualClock;

constexpr hal::TimeNs kUs = hal::kNsPerUs;
constexpr hal::TimeNs kMs = hal::kNsPerMs;

using test::Contains;

struct Board {
  ManualClock clock;
  FakeGpiod gpio{clock};
  Board() {
    FakeGpiod::Chip& c = gpio.AddChip("gpiochip0", "9030000.pl061", 8);
    c.lines[5].name = "CAM_TRIG";
  }
  GpioLineConfig Line(int offset, bool active_low = false) {
    GpioLineConfig c;
    c.chip = "gpiochip0";
    c.offset = offset;
    c.active_low = active_low;
    return c;
  }
};

TEST(GpioOut, FindsChipByNamePathOrLabelAndLineByOffsetOrName) {
  Board b;
  GpioLineConfig c = b.Line(2);
  for (const char* chip : {"gpiochip0", "/dev/gpiochip0", "9030000.pl061"}) {
    c.chip = chip;
    GpioOut out(c, "trigger", b.gpio);
    ASSERT_TRUE(out.Open().ok()) << chip;
    EXPECT_EQ(b.gpio.line(0, 2).consumer, "seamhead-trigger");
  }
  EXPECT_TRUE(b.gpio.line(0, 2).consumer.empty());  // released when closed
  c.offset = -1;
  c.name = "CAM_TRIG";
  GpioOut named(c, "trigger", b.gpio);
  ASSERT_TRUE(named.Open().ok());
  EXPECT_STREQ(named.describe(), "trigger (9030000.pl061 line 5)");
  EXPECT_TRUE(b.gpio.line(0, 5).output);
}

TEST(GpioOut, WrongChipMissingLineAndBusyLineAreOneClearLine) {
  Board b;
  GpioLineConfig c = b.Line(3);
  c.chip = "gpiochip7";
  Status st = GpioOut(c, "trigger", b.gpio).Open();
  EXPECT_EQ(st.code(), Code::kNotFound);
  EXPECT_TRUE(Contains(st, "gpio: trigger: cannot open chip name 'gpiochip7'")) << st.message();
  st = GpioOut(b.Line(8), "trigger", b.gpio).Open();
  EXPECT_TRUE(Contains(st, "chip gpiochip0 has 8 lines, no line 8")) << st.message();
  c = b.Line(-1);
  c.name = "NOPE";
  st = GpioOut(c, "trigger", b.gpio).Open();
  EXPECT_EQ(st.code(), Code::kNotFound);
  EXPECT_TRUE(Contains(st, "trigger (gpiochip0 line 'NOPE'): no such line")) << st.message();
  GpioOut first(b.Line(1), "trigger", b.gpio);
  ASSERT_TRUE(first.Open().ok());
  st = GpioOut(b.Line(1), "pattern_advance", b.gpio).Open();
  EXPECT_EQ(st.code(), Code::kUnavailable);
  EXPECT_TRUE(
      Contains(st,
               "pattern_advance (gpiochip0 line 1): request as output failed: Device or resource busy "
               "(used by 'seamhead-trigger')"))
      << st.message();
}

TEST(GpioOut, ActiveLowInvertsThePhysicalLevel) {
  Board b;
  GpioOut out(b.Line(0, true), "trigger", b.gpio);
  ASSERT_TRUE(out.Open().ok());
  EXPECT_TRUE(b.gpio.line(0, 0).physical);  // inactive = high
  ASSERT_TRUE(out.SetState(true).ok());
  EXPECT_FALSE(b.gpio.line(0, 0).physical);
  EXPECT_TRUE(*out.GetState());
}

TEST(GpioOut, PulseIsRecordedWithItsWidth) {
  Board b;
  GpioOut out(b.Line(0), "trigger", b.gpio);
  ASSERT_TRUE(out.Open().ok());
  const hal::TimeNs t0 = b.clock.Now();
  ASSERT_TRUE(out.Pulse(b.clock, 50).ok());
  const auto& h = b.gpio.line(0, 0).history;  // initial low, high, low
  ASSERT_EQ(h.size(), 3u);
  EXPECT_TRUE(h[1].physical);
  EXPECT_EQ(h[1].at, t0);
  EXPECT_FALSE(h[2].physical);
  EXPECT_EQ(h[2].at, t0 + 50 * kUs);
  EXPECT_EQ(out.Pulse(b.clock, 0).code(), Code::kOutOfRange);
  GpioOut closed(b.Line(1), "x", b.gpio);
  EXPECT_EQ(closed.SetState(true).code(), Code::kFailedPrecondition);
}

TEST(GpioIn, DebounceDropsBounceEdgesAfterTheAcceptedOne) {
  Board b;
  GpioIn in(b.Line(3), 1000, "scan_request", b.clock, b.gpio);
  ASSERT_TRUE(in.Open().ok());
  const hal::TimeNs t0 = b.clock.Now() + 5 * kMs;
  // A contact closing with bounce, then opening cleanly 20 ms later with bounce too.
  b.gpio.Drive(0, 3, true, t0);
  b.gpio.Drive(0, 3, false, t0 + 200 * kUs);
  b.gpio.Drive(0, 3, true, t0 + 400 * kUs);
  b.gpio.Drive(0, 3, false, t0 + 20 * kMs);
  b.gpio.Drive(0, 3, true, t0 + 20 * kMs + 300 * kUs);
  b.gpio.Drive(0, 3, false, t0 + 20 * kMs + 600 * kUs);
  Result<hal::Edge> e = in.WaitEdge(b.clock.DeadlineIn(100));
  ASSERT_TRUE(e.ok()) << e.status().message();
  EXPECT_TRUE(e->rising);
  EXPECT_EQ(e->timestamp_ns, t0);
  e = in.WaitEdge(b.clock.DeadlineIn(100));
  ASSERT_TRUE(e.ok()) << e.status().message();
  EXPECT_FALSE(e->rising);
  EXPECT_EQ(e->timestamp_ns, t0 + 20 * kMs);
  EXPECT_EQ(in.bounces(), 2u);
  e = in.WaitEdge(b.clock.DeadlineIn(100));
  EXPECT_EQ(e.status().code(), Code::kDeadlineExceeded);
  EXPECT_EQ(in.bounces(), 4u);
  EXPECT_FALSE(*in.GetState());
}

TEST(GpioIn, ActiveLowTurnsAFallingWireIntoARisingEdge) {
  Board b;
  b.gpio.line(0, 4).physical = true;  // pulled up, idle
  GpioIn in(b.Line(4, true), 0, "scan_request", b.clock, b.gpio);
  ASSERT_TRUE(in.Open().ok());
  EXPECT_FALSE(*in.GetState());
  b.gpio.Drive(0, 4, false, b.clock.Now() + kMs);
  Result<hal::Edge> e = in.WaitEdge(b.clock.DeadlineIn(10));
  ASSERT_TRUE(e.ok());
  EXPECT_TRUE(e->rising);
  EXPECT_TRUE(*in.GetState());
}

TEST(GpioIn, TimeoutIsExactAndErrorsAreReported) {
  Board b;
  GpioIn in(b.Line(3), 1000, "scan_request", b.clock, b.gpio);
  EXPECT_EQ(in.WaitEdge(b.clock.DeadlineIn(10)).status().code(), Code::kFailedPrecondition);
  ASSERT_TRUE(in.Open().ok());
  const hal::TimeNs deadline = b.clock.DeadlineIn(300);
  Result<hal::Edge> e = in.WaitEdge(deadline);
  EXPECT_EQ(e.status().code(), Code::kDeadlineExceeded);
  EXPECT_EQ(b.clock.Now(), deadline);
  EXPECT_TRUE(Contains(e.status(), "gpio: scan_request (gpiochip0 line 3): no edge within 300 ms"))
      << e.status().message();
  b.gpio.line(0, 3).wait_fail = 1;
  e = in.WaitEdge(b.clock.DeadlineIn(300));
  EXPECT_EQ(e.status().code(), Code::kUnavailable);
  EXPECT_TRUE(Contains(e.status(), "event wait failed: Input/output error")) << e.status().message();
}

// The DLP: advance on line 1, strobe back on line 2 (150 us after each advance edge).
struct Dlp {
  Board b;
  GpioOut advance{b.Line(1), "pattern_advance", b.gpio};
  GpioIn strobe{b.Line(2), 0, "strobe", b.clock, b.gpio};
  linux_hal::GpioProjectorConfig config;
  Image<std::uint8_t> image;
  std::vector<Gray8> patterns;
  Dlp() {
    b.gpio.line(0, 1).loop_to = 2;
    b.gpio.line(0, 1).loop_delay = 150 * kUs;
    config.width = 16;
    config.height = 8;
    config.capacity = 4;
    config.advance_pulse_us = 20;
    image.Allocate(16, 8);
    patterns.assign(3, image.view());
    EXPECT_TRUE(advance.Open().ok());
    EXPECT_TRUE(strobe.Open().ok());
  }
  int pulses() const {
    int n = 0;
    for (const auto& c : const_cast<Board&>(b).gpio.line(0, 1).history) n += c.physical;
    return n;
  }
};

TEST(GpioProjector, LoadPatternsOnlyChecksTheCountAgainstCapacity) {
  Dlp d;
  linux_hal::GpioProjector p(d.config, d.advance, d.strobe, d.b.clock);
  EXPECT_EQ(p.Select(hal::Illumination::kPattern, 0).code(), Code::kFailedPrecondition);
  std::vector<Gray8> five(5, d.image.view());
  EXPECT_EQ(p.LoadPatterns(five).code(), Code::kResourceExhausted);
  ASSERT_TRUE(p.LoadPatterns(d.patterns).ok());
  EXPECT_EQ(p.slots(), 3);
  EXPECT_EQ(d.pulses(), 0);  // nothing is sent to the projector
}

TEST(GpioProjector, SelectPulsesTheAdvanceAndWaitReadyTakesTheStrobe) {
  Dlp d;
  d.config.sequence = {{hal::Illumination::kUniform, 0},
                       {hal::Illumination::kDark, 0},
                       {hal::Illumination::kPattern, 0},
                       {hal::Illumination::kPattern, 1},
                       {hal::Illumination::kPattern, 2}};
  linux_hal::GpioProjector p(d.config, d.advance, d.strobe, d.b.clock);
  ASSERT_TRUE(p.LoadPatterns(d.patterns).ok());
  for (int scan = 0; scan < 2; ++scan) {  // the sequence wraps for the next scan
    ASSERT_TRUE(p.Select(hal::Illumination::kUniform).ok());
    ASSERT_TRUE(p.WaitReady(d.b.clock.DeadlineIn(10)).ok());
    ASSERT_TRUE(p.Select(hal::Illumination::kDark).ok());
    ASSERT_TRUE(p.WaitReady(d.b.clock.DeadlineIn(10)).ok());
    for (int i = 0; i < 3; ++i) {
      const hal::TimeNs t = d.b.clock.Now();
      ASSERT_TRUE(p.Select(hal::Illumination::kPattern, i).ok());
      ASSERT_TRUE(p.WaitReady(d.b.clock.DeadlineIn(10)).ok());
      EXPECT_EQ(d.b.clock.Now(), t + 150 * kUs);  // the strobe, 150 us after the advance edge
      EXPECT_EQ(p.position(), 2 + i);
    }
  }
  EXPECT_EQ(d.pulses(), 10);
  // Re-selecting what is shown pulses nothing; skipping ahead is refused.
  ASSERT_TRUE(p.Select(hal::Illumination::kPattern, 2).ok());
  EXPECT_EQ(d.pulses(), 10);
  const Status st = p.Select(hal::Illumination::kPattern, 1);
  EXPECT_EQ(st.code(), Code::kFailedPrecondition);
  EXPECT_TRUE(Contains(st, "shows uniform 0 next (slot 0 of 5)")) << st.message();
  EXPECT_EQ(p.Select(hal::Illumination::kPattern, 3).code(), Code::kOutOfRange);
}

TEST(GpioProjector, StaleStrobeIsSkippedAndAMissingOneTimesOut) {
  Dlp d;
  d.b.gpio.line(0, 1).loop_to = -1;  // the projector does not answer
  linux_hal::GpioProjector p(d.config, d.advance, d.strobe, d.b.clock);
  ASSERT_TRUE(p.LoadPatterns(d.patterns).ok());
  d.b.gpio.Drive(0, 2, true, d.b.clock.Now() - kMs);  // an edge from before the advance
  d.b.gpio.Drive(0, 2, false, d.b.clock.Now() - kMs / 2);
  ASSERT_TRUE(p.Select(hal::Illumination::kPattern, 0).ok());
  const hal::TimeNs deadline = d.b.clock.DeadlineIn(40);
  const Status st = p.WaitReady(deadline);
  EXPECT_EQ(st.code(), Code::kDeadlineExceeded);
  EXPECT_TRUE(Contains(st, "no strobe edge within 40 ms after advancing to slot 0")) << st.message();
  EXPECT_EQ(d.b.clock.Now(), deadline);
}

}  // namespace
}  // namespace seamhead
