// The GPIO backend against the kernel's PL061 driver in QEMU's arm64 virt
// machine (cross-built static, run by scripts/vm/vmtest --host-monitor).
// gpiochip0 has 8 lines, none wired to anything but line 3, which QEMU raises
// for ~100 ms on the monitor command system_powerdown: the host sends it
// when this program prints "@@HOST: system_powerdown", standing in for the
// robot's scan-request input.
// Lines: 0 camera trigger (output), 1 pattern advance (output, active-low),
// 2 projector strobe (input, not driven), 3 scan request (input).
// Plain program: one line per check, "vm_gpio_test: N passed, M failed".
#include <gpiod.h>

#include <cstdarg>
#include <cstdio>

#include "hal/clock.h"
#include "tests/hal/linux/vm_check.h"
#include "hal/linux/gpio_projector.h"
#include "hal/linux/gpiod_line.h"

namespace seamhead {
namespace {

using linux_hal::GpioIn;
using linux_hal::GpioLineConfig;
using linux_hal::GpioOut;

using vm::Check;
using vm::failed;
using vm::passed;

using vm::Ms;

GpioLineConfig Line(const char* chip, int offset, bool active_low = false) {
  GpioLineConfig c;
  c.chip = chip;
  c.offset = offset;
  c.active_low = active_low;
  return c;
}

// The physical level of a released output line, read without changing its direction.
int PhysicalLevel(unsigned offset) {
  gpiod_chip* chip = gpiod_chip_open_by_name("gpiochip0");
  if (!chip) return -1;
  gpiod_line* line = gpiod_chip_get_line(chip, offset);
  gpiod_line_request_config config{"vm-test-readback", GPIOD_LINE_REQUEST_DIRECTION_AS_IS, 0};
  int v = -1;
  if (line && gpiod_line_request(line, &config, 0) == 0) v = gpiod_line_get_value(line);
  gpiod_chip_close(chip);
  return v;
}

void AskHostForEdge() {
  std::printf("@@HOST: system_powerdown\n");
  std::fflush(stdout);
}

int Run() {
  hal::SteadyClock clock;

  gpiod_chip* chip = gpiod_chip_open_by_name("gpiochip0");
  if (!Check(chip != nullptr, "gpiochip0 opens")) return 1;
  Check(gpiod_chip_num_lines(chip) == 8, "gpiochip0 [%s] has %u lines", gpiod_chip_label(chip),
        gpiod_chip_num_lines(chip));
  gpiod_chip_close(chip);

  // Trigger output, by chip path: levels and a timed pulse, read back from the driver.
  {
    GpioOut trigger(Line("/dev/gpiochip0", 0), "trigger");
    const Status st = trigger.Open();
    if (!Check(st.ok(), "open %s: %s", trigger.describe(), st.message())) return 1;
    Check(trigger.SetState(true).ok() && *trigger.GetState(), "trigger active reads back active");
    const hal::TimeNs t0 = clock.Now();
    const Status p = trigger.Pulse(clock, 2000);
    const double width = Ms(clock.Now() - t0);
    Check(p.ok() && width >= 2.0 && !*trigger.GetState(), "trigger pulse 2000 us took %.2f ms, ends inactive",
          width);
    const Status busy = GpioOut(Line("gpiochip0", 0), "pattern_advance").Open();
    Check(busy.code() == Code::kUnavailable, "second user of line 0: %s", busy.message());
  }
  Check(PhysicalLevel(0) == 0, "trigger released low (physical %d)", PhysicalLevel(0));

  // Pattern advance, by chip label, active-low: logical active = physical low.
  {
    GpioOut advance(Line("9030000.pl061", 1, true), "pattern_advance");
    const Status st = advance.Open();
    if (!Check(st.ok(), "open %s active-low: %s", advance.describe(), st.message())) return 1;
    Check(advance.SetState(true).ok() && *advance.GetState(), "advance active (logical) reads back active");
  }
  Check(PhysicalLevel(1) == 0, "active-low advance left active is physically low (%d)", PhysicalLevel(1));
  {
    GpioOut advance(Line("gpiochip0", 1, true), "pattern_advance");
    Check(advance.Open(false).ok(), "advance reopened inactive");
  }
  Check(PhysicalLevel(1) == 1, "active-low advance inactive is physically high (%d)", PhysicalLevel(1));

  // The projector: an advance pulse, then no strobe (nothing drives line 2): the deadline, not a hang.
  {
    GpioOut advance(Line("gpiochip0", 1, true), "pattern_advance");
    GpioIn strobe(Line("gpiochip0", 2), 0, "strobe", clock);
    Check(advance.Open().ok() && strobe.Open().ok(), "advance and strobe lines open");
    linux_hal::GpioProjectorConfig pc;
    pc.width = 8;
    pc.height = 4;
    pc.capacity = 2;
    pc.advance_pulse_us = 500;
    linux_hal::GpioProjector dlp(pc, advance, strobe, clock);
    std::uint8_t pixels[32] = {};
    const Gray8 pattern{pixels, 8, 4, 8};
    const Gray8 two[2] = {pattern, pattern};
    Check(dlp.LoadPatterns(two).ok(), "projector: 2 stored patterns fit its capacity");
    Check(dlp.Select(hal::Illumination::kPattern, 0).ok(),
          "projector: select pattern 0 pulses the advance line");
    const hal::TimeNs t0 = clock.Now();
    const Status ready = dlp.WaitReady(clock.DeadlineIn(200));
    const double waited = Ms(clock.Now() - t0);
    Check(ready.code() == Code::kDeadlineExceeded && waited >= 199 && waited < 1000,
          "no strobe: deadline exceeded after %.0f ms: %s", waited, ready.message());
  }

  // Scan request from the host: QEMU raises line 3, drops it ~100 ms later.
  {
    GpioIn request(Line("gpiochip0", 3), 20000, "scan_request", clock);
    const Status st = request.Open();
    if (!Check(st.ok(), "open %s: %s", request.describe(), st.message())) return 1;
    Check(!*request.GetState(), "scan request idle low");
    const hal::TimeNs asked = clock.Now();
    AskHostForEdge();
    Result<hal::Edge> rise = request.WaitEdge(clock.DeadlineIn(15000));
    const hal::TimeNs returned = clock.Now();
    if (Check(rise.ok() && rise->rising, "rising edge from the host: %s",
              rise.ok() ? "seen" : rise.status().message())) {
      Check(rise->timestamp_ns >= asked && rise->timestamp_ns <= returned,
            "edge stamped %.1f ms after the request was sent, %.3f ms before WaitEdge returned",
            Ms(rise->timestamp_ns - asked), Ms(returned - rise->timestamp_ns));
      Result<hal::Edge> fall = request.WaitEdge(clock.DeadlineIn(3000));
      Check(fall.ok() && !fall->rising, "falling edge: %s", fall.ok() ? "seen" : fall.status().message());
      if (fall.ok())
        Check(fall->timestamp_ns - rise->timestamp_ns > 50 * hal::kNsPerMs &&
                  fall->timestamp_ns - rise->timestamp_ns < 2000 * hal::kNsPerMs,
              "line high for %.1f ms (QEMU: 100 ms), both edges past the 20 ms debounce",
              Ms(fall->timestamp_ns - rise->timestamp_ns));
      Check(!*request.GetState(), "scan request low again");
    }
  }
  // Debounce longer than the pulse: the falling edge is a bounce and is dropped.
  {
    GpioIn request(Line("gpiochip0", 3), 500000, "scan_request", clock);
    Check(request.Open().ok(), "reopen scan request with 500 ms debounce");
    AskHostForEdge();
    Result<hal::Edge> rise = request.WaitEdge(clock.DeadlineIn(15000));
    Check(rise.ok() && rise->rising, "rising edge: %s", rise.ok() ? "seen" : rise.status().message());
    const hal::TimeNs t0 = clock.Now();
    Result<hal::Edge> next = request.WaitEdge(clock.DeadlineIn(1000));
    Check(next.status().code() == Code::kDeadlineExceeded && request.bounces() == 1,
          "falling edge within 500 ms dropped as bounce (bounces %u), WaitEdge timed out after %.0f ms",
          request.bounces(), Ms(clock.Now() - t0));
  }

  // Wrong chip / line: one clear line each.
  const Status no_chip = GpioOut(Line("gpiochip9", 0), "trigger").Open();
  Check(no_chip.code() == Code::kNotFound, "missing chip: %s", no_chip.message());
  const Status no_line = GpioOut(Line("gpiochip0", 8), "trigger").Open();
  Check(no_line.code() == Code::kNotFound, "missing line: %s", no_line.message());

  std::printf("vm_gpio_test: %d passed, %d failed\n", passed, failed);
  return failed == 0 ? 0 : 1;
}

}  // namespace
}  // namespace seamhead

int main() {
  return seamhead::Run();
}
