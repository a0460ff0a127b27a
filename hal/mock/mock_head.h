// Test doubles for the HAL with a test-only back door: one bounded event log
// that every mock writes in order (with the mock clock's time), counters,
// and faults to inject. The production interfaces stay as they are; nothing
// here allocates after construction.
#pragma once

#include <array>
#include <cstdint>
#include <cstring>
#include <memory>

#include "hal/camera.h"
#include "hal/digital_io.h"
#include "hal/projector.h"

namespace seamhead::mock {

inline constexpr int kHistory = 256;

// What the devices did, in order.
struct Event {
  enum class Kind {
    kLineHigh,      // a DigitalOut went active (value: line id)
    kLineLow,       // a DigitalOut went inactive (value: line id)
    kSelect,        // projector selection (value: pattern index, or -1 uniform, -2 dark)
    kReady,         // projector reported the selection on screen
    kFrameAcquired, // value: sequence
    kFrameReleased  // value: buffer slot
  };
  Kind kind;
  int value;
  hal::TimeNs t;
};

class EventLog {
 public:
  explicit EventLog(const hal::Clock* clock = nullptr) : clock_(clock) {}
  void Add(Event::Kind kind, int value) {
    if (count_ < kHistory) events_[count_] = {kind, value, clock_ ? clock_->Now() : 0};
    ++count_;
  }
  int size() const { return count_ < kHistory ? count_ : kHistory; }
  int total() const { return count_; }
  const Event& operator[](int i) const { return events_[i]; }
  void Clear() { count_ = 0; }

 private:
  const hal::Clock* clock_;
  std::array<Event, kHistory> events_{};
  int count_ = 0;
};

// Records every level change of the line in the log.
class MockDigitalOut final : public hal::DigitalOut {
 public:
  explicit MockDigitalOut(EventLog* log = nullptr, int id = 0) : log_(log), id_(id) {}
  int rising_edges() const { return rising_; }
  int changes() const { return changes_; }
  bool state() const { return state_; }
  // Level change number `change` (0, 1, ... counted over the line's life)
  // fails and leaves the line inactive.
  void InjectFailureAt(int change) { fail_at_ = change; }
  // Called on every rising edge (e.g. to expose a mock camera).
  void OnRising(void (*fn)(void*), void* ctx) {
    fn_ = fn;
    ctx_ = ctx;
  }

 private:
  Status DoSetState(bool active) override {
    if (changes_ == fail_at_) {  // the write fails; the line is left inactive
      ++changes_;
      state_ = false;
      return Status::Error(Code::kUnavailable, "mock line %d: write failed", id_);
    }
    ++changes_;
    if (log_ && active != state_) log_->Add(active ? Event::Kind::kLineHigh : Event::Kind::kLineLow, id_);
    const bool rising = active && !state_;
    state_ = active;
    if (rising) {
      ++rising_;
      if (fn_) fn_(ctx_);
    }
    return Status::Ok();
  }
  EventLog* log_;
  int id_;
  int changes_ = 0, rising_ = 0, fail_at_ = -1;
  bool state_ = false;
  void (*fn_)(void*) = nullptr;
  void* ctx_ = nullptr;
};

// Records selections and the ready handshake. Ready comes `ready_delay_ns`
// after a selection (on the clock it waits on); InjectNeverReadyAt(k) makes
// selection k never ready.
class MockProjector final : public hal::Projector {
 public:
  struct Selection {
    hal::Illumination what;
    int index;
  };
  MockProjector(hal::Clock& clock, EventLog* log = nullptr) : clock_(clock), log_(log) {}
  int selections() const { return count_; }
  Selection selection(int i) const { return history_[i]; }
  int loaded() const { return loaded_; }
  void set_ready_delay_ns(hal::TimeNs ns) { ready_delay_ns_ = ns; }
  void InjectNeverReadyAt(int selection) { never_ready_at_ = selection; }

 private:
  int DoWidth() const override { return 64; }
  int DoHeight() const override { return 32; }
  int DoCapacity() const override { return 32; }
  Status DoLoadPatterns(std::span<const Gray8> p) override {
    loaded_ = static_cast<int>(p.size());
    return Status::Ok();
  }
  Status DoSelect(hal::Illumination what, int index) override {
    if (count_ < kHistory) history_[count_] = {what, index};
    ++count_;
    selected_at_ = clock_.Now();
    if (log_)
      log_->Add(Event::Kind::kSelect,
                what == hal::Illumination::kPattern ? index : what == hal::Illumination::kUniform ? -1 : -2);
    return Status::Ok();
  }
  Status DoWaitReady(hal::TimeNs deadline) override {
    if (count_ - 1 == never_ready_at_) {
      clock_.SleepUntil(deadline);
      return Status::Error(Code::kDeadlineExceeded, "mock projector: selection %d never ready", count_ - 1);
    }
    clock_.SleepUntil(selected_at_ + ready_delay_ns_);
    if (log_) log_->Add(Event::Kind::kReady, count_ - 1);
    return Status::Ok();
  }
  hal::Clock& clock_;
  EventLog* log_;
  std::array<Selection, kHistory> history_{};
  int count_ = 0, loaded_ = 0, never_ready_at_ = -1;
  hal::TimeNs selected_at_ = 0, ready_delay_ns_ = 0;
};

// Delivers one pair per Expose() (wire it to a MockDigitalOut) into one of
// `kSlots` buffers, filled with a deterministic texture that changes with
// the sequence number. Lent buffers are counted. Faults: no frame for
// exposure `timeout_at` (Acquire then sleeps on the clock until its deadline),
// a sequence jump at `jump_at`, a black buffer at `black_at`.
class MockStereoCamera final : public hal::StereoCamera {
 public:
  static constexpr int kSlots = 3;
  MockStereoCamera(int width, int height, hal::Clock& clock, EventLog* log = nullptr)
      : width_(width), height_(height), clock_(clock), log_(log) {
    for (Slot& s : slots_) {
      s.left = std::make_unique<std::uint8_t[]>(static_cast<std::size_t>(width) * height);
      s.right = std::make_unique<std::uint8_t[]>(static_cast<std::size_t>(width) * height);
    }
  }
  static void Expose(void* self) { static_cast<MockStereoCamera*>(self)->ExposeNow(); }
  void InjectTimeoutAt(int exposure) { timeout_at_ = exposure; }
  void InjectSequenceJumpAt(int exposure) { jump_at_ = exposure; }
  void InjectBlackFrameAt(int exposure) { black_at_ = exposure; }
  int exposures() const { return exposures_; }
  int acquired() const { return acquired_; }
  int released() const { return released_; }
  int lent() const { return acquired_ - released_; }
  int starts() const { return starts_; }
  int flushed() const { return flushed_; }

 private:
  struct Slot {
    std::unique_ptr<std::uint8_t[]> left, right;
    hal::FrameInfo info;
    enum class State { kFree, kQueued, kLent } state = State::kFree;
    std::uint64_t order = 0;
  };
  void Fill(Slot& s, bool black) {
    const std::uint32_t q = s.info.sequence;
    for (int y = 0; y < height_; ++y)
      for (int x = 0; x < width_; ++x) {
        const std::size_t i = static_cast<std::size_t>(y) * width_ + x;
        if (black) {
          s.left[i] = s.right[i] = 0;
          continue;
        }
        const std::uint32_t v = (x * 2654435761u) ^ (y * 40503u) ^ (q * 2246822519u);
        s.left[i] = static_cast<std::uint8_t>(40 + (v >> 24) % 160);
        s.right[i] = static_cast<std::uint8_t>(40 + (((x + 7) * 2654435761u) ^ (y * 40503u) ^ (q * 2246822519u)) % 160);
      }
  }
  void ExposeNow() {
    if (!started_) return;
    const int e = exposures_++;
    if (e == timeout_at_) return;        // the frame never arrives
    if (e == jump_at_) sequence_ += 3;   // frames lost in the driver
    Slot* free = nullptr;
    for (Slot& s : slots_)
      if (s.state == Slot::State::kFree) {
        free = &s;
        break;
      }
    if (!free) return;  // every buffer queued or lent: the frame is dropped
    free->info.sequence = sequence_++;
    free->info.timestamp_ns = clock_.Now();
    free->state = Slot::State::kQueued;
    free->order = next_order_++;
    Fill(*free, e == black_at_);
  }
  int DoWidth() const override { return width_; }
  int DoHeight() const override { return height_; }
  Status DoStart() override {
    started_ = true;
    ++starts_;
    return Status::Ok();
  }
  Status DoStop() override {
    started_ = false;
    return Status::Ok();
  }
  bool DoStarted() const override { return started_; }
  Result<hal::StereoFrame> DoAcquire(hal::TimeNs deadline) override {
    Slot* oldest = nullptr;
    for (Slot& s : slots_)
      if (s.state == Slot::State::kQueued && (!oldest || s.order < oldest->order)) oldest = &s;
    if (!oldest) {
      clock_.SleepUntil(deadline);  // waits as a driver would, on the test clock
      ++counters_.timeouts;
      return Status::Error(Code::kDeadlineExceeded, "mock camera: no frame before the deadline");
    }
    oldest->state = Slot::State::kLent;
    ++acquired_;
    ++counters_.frames;
    if (log_) log_->Add(Event::Kind::kFrameAcquired, static_cast<int>(oldest->info.sequence));
    hal::StereoFrame f;
    f.left = {oldest->left.get(), width_, height_, width_};
    f.right = {oldest->right.get(), width_, height_, width_};
    f.info = oldest->info;
    f.buffer = static_cast<int>(oldest - slots_.data());
    return f;
  }
  Status DoRelease(const hal::StereoFrame& f) override {
    if (f.buffer >= kSlots || slots_[f.buffer].state != Slot::State::kLent)
      return Status::Error(Code::kInvalidArgument, "mock camera: buffer %d is not lent", f.buffer);
    slots_[f.buffer].state = Slot::State::kFree;
    ++released_;
    if (log_) log_->Add(Event::Kind::kFrameReleased, f.buffer);
    return Status::Ok();
  }
  int DoFlush() override {
    int n = 0;
    for (Slot& s : slots_)
      if (s.state == Slot::State::kQueued) {
        s.state = Slot::State::kFree;
        ++n;
      }
    flushed_ += n;
    return n;
  }
  hal::CameraCounters DoCounters() const override { return counters_; }

  int width_, height_;
  hal::Clock& clock_;
  EventLog* log_;
  std::array<Slot, kSlots> slots_;
  bool started_ = false;
  int exposures_ = 0, timeout_at_ = -1, jump_at_ = -1, black_at_ = -1;
  int acquired_ = 0, released_ = 0, starts_ = 0, flushed_ = 0;
  std::uint32_t sequence_ = 100;
  std::uint64_t next_order_ = 0;
  hal::CameraCounters counters_;
};

}  // namespace seamhead::mock
