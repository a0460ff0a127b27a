// A fake libgpiod: chips with lines whose physical level the test drives at
// given times on a ManualClock (bounce included), the kernel's active-low
// inversion, recorded output changes, loopbacks (an output wired to an
// input, e.g. the DLP's advance -> strobe) and injectable errors.
// WaitEvent() advances the clock to the next scheduled edge or by its
// timeout. Test-only; allocates freely.
#pragma once

#include <cerrno>
#include <deque>
#include <string>
#include <vector>

#include "hal/linux/gpiod_lib.h"
#include "tests/hal/linux/alloc_probe.h"
#include "tests/hal/linux/fake_clock.h"

namespace seamhead::testing {

class FakeGpiod final : public linux_hal::GpiodLib {
 public:
  struct Change {
    hal::TimeNs at;
    bool physical;
  };
  struct Line {
    std::string name;
    bool physical = false;
    std::string consumer;  // empty: free
    bool output = false, events = false, active_low = false;
    std::deque<linux_hal::GpioEvent> queue;
    std::deque<Change> schedule;  // future physical changes
    std::vector<Change> history;  // output changes as driven
    int wait_fail = 0;            // next n waits fail with EIO
    // loopback: a physical change of this output appears on line `loop_to` after loop_delay
    int loop_to = -1;
    hal::TimeNs loop_delay = 0;
  };
  struct Chip {
    std::string name, label;
    std::vector<Line> lines;
    int opens = 0, closes = 0;
  };

  explicit FakeGpiod(ManualClock& clock) : clock_(clock) {}
  Chip& AddChip(const std::string& name, const std::string& label, int lines) {
    chips_.push_back({name, label, std::vector<Line>(lines)});
    return chips_.back();
  }
  Line& line(int chip, int offset) { return chips_[chip].lines[offset]; }
  // The physical level of line `offset` becomes `level` at time `at`.
  void Drive(int chip, int offset, bool level, hal::TimeNs at) {
    line(chip, offset).schedule.push_back({at, level});
  }

  linux_hal::GpioChip* OpenChip(linux_hal::ChipBy by, const char* id) override {
    AllocPause pause;
    for (Chip& c : chips_) {
      const bool match = by == linux_hal::ChipBy::kName    ? c.name == id
                         : by == linux_hal::ChipBy::kLabel ? c.label == id
                                                           : "/dev/" + c.name == id;
      if (match) {
        ++c.opens;
        return reinterpret_cast<linux_hal::GpioChip*>(&c);
      }
    }
    errno = ENOENT;
    return nullptr;
  }
  void CloseChip(linux_hal::GpioChip* chip) override {
    AllocPause pause;
    ++C(chip)->closes;
  }
  const char* ChipName(linux_hal::GpioChip* chip) override {
    AllocPause pause;
    return C(chip)->name.c_str();
  }
  const char* ChipLabel(linux_hal::GpioChip* chip) override {
    AllocPause pause;
    return C(chip)->label.c_str();
  }
  int NumLines(linux_hal::GpioChip* chip) override {
    AllocPause pause;
    return static_cast<int>(C(chip)->lines.size());
  }
  linux_hal::GpioLine* GetLine(linux_hal::GpioChip* chip, unsigned offset) override {
    AllocPause pause;
    if (offset >= C(chip)->lines.size()) return errno = EINVAL, nullptr;
    return Handle(C(chip), offset);
  }
  linux_hal::GpioLine* FindLine(linux_hal::GpioChip* chip, const char* name) override {
    AllocPause pause;
    for (std::size_t i = 0; i < C(chip)->lines.size(); ++i)
      if (C(chip)->lines[i].name == name) return Handle(C(chip), i);
    return errno = ENOENT, nullptr;
  }
  unsigned LineOffset(linux_hal::GpioLine* l) override {
    AllocPause pause;
    return static_cast<unsigned>(Ref(l).offset);
  }
  const char* LineName(linux_hal::GpioLine* l) override {
    AllocPause pause;
    return L(l).name.empty() ? nullptr : L(l).name.c_str();
  }
  const char* LineConsumer(linux_hal::GpioLine* l) override {
    AllocPause pause;
    return L(l).consumer.empty() ? nullptr : L(l).consumer.c_str();
  }
  int RequestOutput(linux_hal::GpioLine* l, const char* consumer, bool active_low, int initial) override {
    AllocPause pause;
    Line& x = L(l);
    if (!x.consumer.empty()) return errno = EBUSY, -1;
    x.consumer = consumer;
    x.output = true;
    x.events = false;
    x.active_low = active_low;
    x.history.clear();
    SetPhysical(x, (initial != 0) != active_low);
    return 0;
  }
  int RequestBothEdges(linux_hal::GpioLine* l, const char* consumer, bool active_low) override {
    AllocPause pause;
    Line& x = L(l);
    if (!x.consumer.empty()) return errno = EBUSY, -1;
    x.consumer = consumer;
    x.events = true;
    x.output = false;
    x.active_low = active_low;
    x.queue.clear();
    return 0;
  }
  void Release(linux_hal::GpioLine* l) override {
    AllocPause pause;
    L(l).consumer.clear();
    L(l).events = L(l).output = false;
  }
  int SetValue(linux_hal::GpioLine* l, int value) override {
    AllocPause pause;
    Line& x = L(l);
    if (!x.output) return errno = EPERM, -1;
    SetPhysical(x, (value != 0) != x.active_low);
    return 0;
  }
  int GetValue(linux_hal::GpioLine* l) override {
    AllocPause pause;
    Advance(L(l), clock_.Now());
    return L(l).physical != L(l).active_low ? 1 : 0;
  }
  int WaitEvent(linux_hal::GpioLine* l, hal::TimeNs timeout_ns) override {
    AllocPause pause;
    Line& x = L(l);
    if (x.wait_fail > 0) {
      --x.wait_fail;
      return errno = EIO, -1;
    }
    Advance(x, clock_.Now());
    if (!x.queue.empty()) return 1;
    const hal::TimeNs until = clock_.Now() + timeout_ns;
    if (!x.schedule.empty() && x.schedule.front().at <= until) {
      clock_.SleepUntil(x.schedule.front().at);
      Advance(x, clock_.Now());
      return x.queue.empty() ? 0 : 1;
    }
    clock_.SleepUntil(until);
    return 0;
  }
  int ReadEvent(linux_hal::GpioLine* l, linux_hal::GpioEvent* event) override {
    AllocPause pause;
    Line& x = L(l);
    if (x.queue.empty()) return errno = EAGAIN, -1;
    *event = x.queue.front();
    x.queue.pop_front();
    return 0;
  }

 private:
  struct Ref_ {
    Chip* chip;
    std::size_t offset;
  };
  static Chip* C(linux_hal::GpioChip* c) { return reinterpret_cast<Chip*>(c); }
  linux_hal::GpioLine* Handle(Chip* chip, std::size_t offset) {
    refs_.push_back({chip, offset});
    return reinterpret_cast<linux_hal::GpioLine*>(&refs_.back());
  }
  static Ref_& Ref(linux_hal::GpioLine* l) { return *reinterpret_cast<Ref_*>(l); }
  static Line& L(linux_hal::GpioLine* l) { return Ref(l).chip->lines[Ref(l).offset]; }
  Chip& ChipOf(const Line& x) {
    for (Chip& c : chips_)
      for (Line& y : c.lines)
        if (&y == &x) return c;
    return chips_.front();
  }
  void SetPhysical(Line& x, bool level) {
    if (x.physical != level || x.history.empty()) x.history.push_back({clock_.Now(), level});
    const bool changed = x.physical != level;
    x.physical = level;
    if (changed && x.loop_to >= 0)
      ChipOf(x).lines[x.loop_to].schedule.push_back({clock_.Now() + x.loop_delay, level});
  }
  // Applies scheduled physical changes up to `now`, queueing logical edges.
  void Advance(Line& x, hal::TimeNs now) {
    while (!x.schedule.empty() && x.schedule.front().at <= now) {
      const Change c = x.schedule.front();
      x.schedule.pop_front();
      if (c.physical == x.physical) continue;
      x.physical = c.physical;
      if (x.events) x.queue.push_back({c.physical != x.active_low, c.at});
    }
  }

  ManualClock& clock_;
  std::deque<Chip> chips_;
  std::deque<Ref_> refs_;
};

}  // namespace seamhead::testing
