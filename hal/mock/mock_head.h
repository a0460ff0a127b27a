// Test doubles for the HAL with a test-only back door: recorded outputs in a
// bounded history, and faults to inject. The production interfaces stay as
// they are; nothing here allocates after construction.
#pragma once

#include <array>
#include <cstdint>
#include <cstring>

#include "hal/camera.h"
#include "hal/digital_io.h"
#include "hal/projector.h"

namespace seamhead::mock {

inline constexpr int kHistory = 64;

// Records every level change of the line (bounded; oldest kept).
class MockDigitalOut final : public hal::DigitalOut {
 public:
  int rising_edges() const { return rising_; }
  int changes() const { return count_; }
  bool state() const { return state_; }
  // Called on every rising edge (e.g. to expose a mock camera).
  void OnRising(void (*fn)(void*), void* ctx) {
    fn_ = fn;
    ctx_ = ctx;
  }

 private:
  Status DoSetState(bool active) override {
    if (count_ < kHistory) history_[count_] = active;
    ++count_;
    if (active && !state_) {
      ++rising_;
      if (fn_) fn_(ctx_);
    }
    state_ = active;
    return Status::Ok();
  }
  std::array<bool, kHistory> history_{};
  int count_ = 0, rising_ = 0;
  bool state_ = false;
  void (*fn_)(void*) = nullptr;
  void* ctx_ = nullptr;
};

// Records the selection in force at each Select call.
class MockProjector final : public hal::Projector {
 public:
  struct Selection {
    hal::Illumination what;
    int index;
  };
  int selections() const { return count_; }
  Selection selection(int i) const { return history_[i]; }
  int loaded() const { return loaded_; }

 private:
  int DoWidth() const override { return 64; }
  int DoHeight() const override { return 32; }
  Status DoLoadPatterns(std::span<const Gray8> p) override {
    loaded_ = static_cast<int>(p.size());
    return Status::Ok();
  }
  Status DoSelect(hal::Illumination what, int index) override {
    if (count_ < kHistory) history_[count_] = {what, index};
    ++count_;
    return Status::Ok();
  }
  std::array<Selection, kHistory> history_{};
  int count_ = 0, loaded_ = 0;
};

// Delivers one pair per Expose() (wire it to a MockDigitalOut), filled with a
// deterministic texture that changes with the sequence number. Faults: no
// frame for exposure `timeout_at`, or a sequence jump at `jump_at`.
class MockStereoCamera final : public hal::StereoCamera {
 public:
  MockStereoCamera(int width, int height) : width_(width), height_(height) {}
  static void Expose(void* self) { static_cast<MockStereoCamera*>(self)->ExposeNow(); }
  void InjectTimeoutAt(int exposure) { timeout_at_ = exposure; }
  void InjectSequenceJumpAt(int exposure) { jump_at_ = exposure; }
  void InjectBlackFrameAt(int exposure) { black_at_ = exposure; }
  int exposures() const { return exposures_; }

 private:
  void ExposeNow() {
    if (!started_) return;
    if (exposures_ == timeout_at_) {
      ++exposures_;
      return;  // the frame never arrives
    }
    if (exposures_ == jump_at_) sequence_ += 3;  // frames lost in the driver
    if (exposures_ == black_at_) black_seq_ = static_cast<int>(sequence_);
    pending_ = true;
    info_.sequence = sequence_++;
    info_.timestamp_ns = static_cast<std::uint64_t>(info_.sequence) * 8333333u;
    ++exposures_;
  }
  int DoWidth() const override { return width_; }
  int DoHeight() const override { return height_; }
  Status DoStart() override {
    started_ = true;
    return Status::Ok();
  }
  Status DoStop() override {
    started_ = false;
    return Status::Ok();
  }
  Result<hal::FrameInfo> DoRetrieve(MutableGray8 left, MutableGray8 right, int timeout_ms) override {
    if (!pending_)
      return Status::Error(Code::kDeadlineExceeded, "mock camera: no frame within %d ms", timeout_ms);
    pending_ = false;
    const std::uint32_t s = info_.sequence;
    if (static_cast<int>(s) == black_seq_) {  // a buffer the sensor never wrote
      for (int y = 0; y < height_; ++y) {
        std::memset(left.row(y), 0, width_);
        std::memset(right.row(y), 0, width_);
      }
      return info_;
    }
    for (int y = 0; y < height_; ++y)
      for (int x = 0; x < width_; ++x) {
        const std::uint32_t v = (x * 2654435761u) ^ (y * 40503u) ^ (s * 2246822519u);
        left.row(y)[x] = static_cast<std::uint8_t>(40 + (v >> 24) % 160);
        right.row(y)[x] = static_cast<std::uint8_t>(
            40 + (((x + 7) * 2654435761u) ^ (y * 40503u) ^ (s * 2246822519u)) % 160);
      }
    return info_;
  }
  int width_, height_;
  bool started_ = false, pending_ = false;
  int exposures_ = 0, timeout_at_ = -1, jump_at_ = -1, black_at_ = -1, black_seq_ = -1;
  std::uint32_t sequence_ = 100;
  hal::FrameInfo info_;
};

}  // namespace seamhead::mock
