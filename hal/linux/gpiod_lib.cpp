#include "hal/linux/gpiod_lib.h"

#include <gpiod.h>

#include <ctime>

namespace seamhead::linux_hal {
namespace {

gpiod_chip* C(GpioChip* c) {
  return reinterpret_cast<gpiod_chip*>(c);
}
gpiod_line* L(GpioLine* l) {
  return reinterpret_cast<gpiod_line*>(l);
}

class SystemGpiod final : public GpiodLib {
 public:
  GpioChip* OpenChip(ChipBy by, const char* id) override {
    gpiod_chip* chip = by == ChipBy::kName    ? gpiod_chip_open_by_name(id)
                       : by == ChipBy::kLabel ? gpiod_chip_open_by_label(id)
                                              : gpiod_chip_open(id);
    return reinterpret_cast<GpioChip*>(chip);
  }
  void CloseChip(GpioChip* chip) override { gpiod_chip_close(C(chip)); }
  const char* ChipName(GpioChip* chip) override { return gpiod_chip_name(C(chip)); }
  const char* ChipLabel(GpioChip* chip) override { return gpiod_chip_label(C(chip)); }
  int NumLines(GpioChip* chip) override { return static_cast<int>(gpiod_chip_num_lines(C(chip))); }
  GpioLine* GetLine(GpioChip* chip, unsigned offset) override {
    return reinterpret_cast<GpioLine*>(gpiod_chip_get_line(C(chip), offset));
  }
  GpioLine* FindLine(GpioChip* chip, const char* name) override {
    return reinterpret_cast<GpioLine*>(gpiod_chip_find_line(C(chip), name));
  }
  unsigned LineOffset(GpioLine* line) override { return gpiod_line_offset(L(line)); }
  const char* LineName(GpioLine* line) override { return gpiod_line_name(L(line)); }
  const char* LineConsumer(GpioLine* line) override { return gpiod_line_consumer(L(line)); }
  int RequestOutput(GpioLine* line, const char* consumer, bool active_low, int initial) override {
    return gpiod_line_request_output_flags(L(line), consumer,
                                           active_low ? GPIOD_LINE_REQUEST_FLAG_ACTIVE_LOW : 0, initial);
  }
  int RequestBothEdges(GpioLine* line, const char* consumer, bool active_low) override {
    return gpiod_line_request_both_edges_events_flags(L(line), consumer,
                                                      active_low ? GPIOD_LINE_REQUEST_FLAG_ACTIVE_LOW : 0);
  }
  void Release(GpioLine* line) override { gpiod_line_release(L(line)); }
  int SetValue(GpioLine* line, int value) override { return gpiod_line_set_value(L(line), value); }
  int GetValue(GpioLine* line) override { return gpiod_line_get_value(L(line)); }
  int WaitEvent(GpioLine* line, hal::TimeNs timeout_ns) override {
    timespec ts{};
    ts.tv_sec = static_cast<time_t>(timeout_ns / 1000000000ull);
    ts.tv_nsec = static_cast<long>(timeout_ns % 1000000000ull);
    return gpiod_line_event_wait(L(line), &ts);
  }
  int ReadEvent(GpioLine* line, GpioEvent* event) override {
    gpiod_line_event e{};
    if (gpiod_line_event_read(L(line), &e) < 0) return -1;
    event->rising = e.event_type == GPIOD_LINE_EVENT_RISING_EDGE;
    event->timestamp_ns =
        static_cast<hal::TimeNs>(e.ts.tv_sec) * 1000000000ull + static_cast<hal::TimeNs>(e.ts.tv_nsec);
    return 0;
  }
};

}  // namespace

GpiodLib& SystemGpiodLib() {
  static SystemGpiod lib;
  return lib;
}

}  // namespace seamhead::linux_hal
