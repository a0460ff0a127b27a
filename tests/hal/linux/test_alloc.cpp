// After Start() / Open(), the scan-path calls of the Linux backends allocate
// nothing: Acquire / Release / Flush (with timeouts, restart and reopen),
// SetState / Pulse, WaitEdge (with bounce), Select / WaitReady. Global
// operator new is replaced here and counts only inside the measured window,
// never inside the fakes (AllocPause).
#include <gtest/gtest.h>

#include <cstdlib>
#include <new>

#include "hal/linux/gpio_projector.h"
#include "hal/linux/gpiod_line.h"
#include "hal/linux/v4l2_camera.h"
#include "tests/hal/linux/alloc_probe.h"
#include "tests/hal/linux/fake_gpiod.h"
#include "tests/hal/linux/fake_v4l2_kernel.h"

namespace {
void* Counted(std::size_t n) {
  if (seamhead::testing::alloc_counting && seamhead::testing::alloc_paused == 0)
    ++seamhead::testing::alloc_count;
  void* p = std::malloc(n ? n : 1);
  if (!p) throw std::bad_alloc();
  return p;
}
}  // namespace

void* operator new(std::size_t n) {
  return Counted(n);
}
void* operator new[](std::size_t n) {
  return Counted(n);
}
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  return std::malloc(n ? n : 1);
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  return std::malloc(n ? n : 1);
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete[](void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::size_t) noexcept {
  std::free(p);
}

namespace seamhead {
namespace {

using testing::alloc_count;
using testing::alloc_counting;

struct Window {
  Window() {
    alloc_count = 0;
    alloc_counting = true;
  }
  ~Window() { alloc_counting = false; }
};

constexpr hal::TimeNs kPeriod = 33 * hal::kNsPerMs;

TEST(HalLinuxAlloc, CameraScanPathAllocatesNothing) {
  testing::ManualClock clock;
  testing::FakeV4l2Kernel kernel(clock);
  kernel.Add("/dev/video0", "a");
  kernel.Add("/dev/video1", "b");
  linux_hal::V4l2CameraConfig config;
  config.left.device = "/dev/video0";
  config.right.device = "b";
  config.width = 64;
  config.height = 32;
  config.format = linux_hal::V4l2Format::kYuyv;
  config.reopen_after_restarts = 1;
  linux_hal::V4l2StereoCamera cam(config, clock, kernel);
  ASSERT_TRUE(cam.Start().ok());
  const hal::TimeNs t0 = clock.Now();
  kernel.Stream(0, t0, kPeriod, 400);
  kernel.Stream(1, t0 + 100 * hal::kNsPerUs, kPeriod, 10);
  kernel.Stream(1, t0 + 20 * kPeriod + 100 * hal::kNsPerUs, kPeriod, 300);
  int ok = 0, failed = 0;
  {
    Window w;
    for (int i = 0; i < 40; ++i) {
      if (i == 25) kernel.dev(1).dqbuf_fail = 2;  // failure, restart fails, reopen
      Result<hal::StereoFrame> f = cam.Acquire(clock.DeadlineIn(100));
      if (f.ok()) {
        ++ok;
        (void)cam.Release(*f);
      } else {
        ++failed;
      }
      if (i % 10 == 0) (void)cam.Flush();
    }
  }
  EXPECT_EQ(alloc_count, 0);
  EXPECT_GT(ok, 20);
  EXPECT_GT(cam.counters().timeouts, 0u);
  EXPECT_GT(cam.counters().restarts, 0u);
  EXPECT_EQ(cam.counters().reopens, 1u);
  EXPECT_GT(failed, 2);
}

TEST(HalLinuxAlloc, LinesAndProjectorAllocateNothing) {
  testing::ManualClock clock;
  testing::FakeGpiod gpio(clock);
  gpio.AddChip("gpiochip0", "fake", 8);
  gpio.line(0, 1).loop_to = 2;
  gpio.line(0, 1).loop_delay = 100 * hal::kNsPerUs;
  linux_hal::GpioLineConfig line;
  line.chip = "gpiochip0";
  line.offset = 0;
  linux_hal::GpioOut trigger(line, "trigger", gpio);
  line.offset = 1;
  linux_hal::GpioOut advance(line, "pattern_advance", gpio);
  line.offset = 2;
  linux_hal::GpioIn strobe(line, 0, "strobe", clock, gpio);
  line.offset = 3;
  linux_hal::GpioIn request(line, 1000, "scan_request", clock, gpio);
  ASSERT_TRUE(trigger.Open().ok() && advance.Open().ok() && strobe.Open().ok() && request.Open().ok());
  linux_hal::GpioProjectorConfig pc;
  pc.width = 4;
  pc.height = 2;
  pc.capacity = 8;
  pc.sequence = {
      {hal::Illumination::kUniform, 0}, {hal::Illumination::kPattern, 0}, {hal::Illumination::kPattern, 1}};
  linux_hal::GpioProjector dlp(pc, advance, strobe, clock);
  std::uint8_t px[8] = {};
  const Gray8 pats[2] = {{px, 4, 2, 4}, {px, 4, 2, 4}};
  ASSERT_TRUE(dlp.LoadPatterns(pats).ok());
  const hal::TimeNs t0 = clock.Now() + hal::kNsPerMs;
  for (int i = 0; i < 20; ++i) {
    gpio.Drive(0, 3, true, t0 + i * 10 * hal::kNsPerMs);
    gpio.Drive(0, 3, false, t0 + i * 10 * hal::kNsPerMs + 200 * hal::kNsPerUs);  // bounce
    gpio.Drive(0, 3, true, t0 + i * 10 * hal::kNsPerMs + 400 * hal::kNsPerUs);
    gpio.Drive(0, 3, false, t0 + i * 10 * hal::kNsPerMs + 5 * hal::kNsPerMs);
  }
  int edges = 0, ready = 0;
  {
    Window w;
    for (int i = 0; i < 30; ++i) {
      const hal::Illumination what = i % 3 == 0 ? hal::Illumination::kUniform : hal::Illumination::kPattern;
      if (dlp.Select(what, i % 3 == 0 ? 0 : i % 3 - 1).ok() && dlp.WaitReady(clock.DeadlineIn(5)).ok())
        ++ready;
      (void)trigger.Pulse(clock, 20);
      if (request.WaitEdge(clock.DeadlineIn(20)).ok()) ++edges;
      (void)request.GetState();
    }
    (void)request.WaitEdge(clock.DeadlineIn(5));  // a timeout
  }
  EXPECT_EQ(alloc_count, 0);
  EXPECT_EQ(ready, 30);
  EXPECT_EQ(edges, 30);
  EXPECT_GT(request.bounces(), 0u);
}

}  // namespace
}  // namespace seamhead
