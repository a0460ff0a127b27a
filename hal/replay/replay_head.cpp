#include "hal/replay/replay_head.h"

#include <cstring>

namespace seamhead::replay {

Status ReplayHead::Configure(int width, int height, std::span<const hal::Illumination> roles) {
  if (roles.empty() || static_cast<int>(roles.size()) > limits::kMaxFramesPerScan)
    return Status::Error(Code::kOutOfRange, "replay: %zu frames (1..%d)", roles.size(),
                         limits::kMaxFramesPerScan);
  width_ = width;
  height_ = height;
  count_ = static_cast<int>(roles.size());
  for (int i = 0; i < count_; ++i) roles_[i] = roles[i];
  frames_ = std::make_unique<Image<std::uint8_t>[]>(2 * count_);
  for (int i = 0; i < 2 * count_; ++i) frames_[i].Allocate(width, height);
  return Status::Ok();
}

Status ReplayTrigger::DoSetState(bool active) {
  const bool rising = active && !state_;
  state_ = active;
  if (!rising) return Status::Ok();
  ReplayHead& h = head_;
  if (h.next_ >= h.count_) {
    h.pending_error_ = Status::Error(Code::kOutOfRange, "replay: trigger %d but the capture has %d frames",
                                     h.next_, h.count_);
    return Status::Ok();
  }
  if (h.selected_ != h.roles_[h.next_]) {
    h.pending_error_ = Status::Error(Code::kInvalidArgument,
                                     "replay: frame %d was recorded as '%s' but the scan asks for '%s'",
                                     h.next_, hal::IlluminationName(h.roles_[h.next_]), hal::IlluminationName(h.selected_));
  }
  h.exposed_ = h.next_++;
  return Status::Ok();
}

Status ReplayProjector::DoSelect(hal::Illumination what, int) {
  head_.selected_ = what;
  return Status::Ok();
}

int ReplayCamera::DoWidth() const {
  return head_.width_;
}
int ReplayCamera::DoHeight() const {
  return head_.height_;
}

Status ReplayCamera::DoStart() {
  head_.started_ = true;
  DoFlush();
  return Status::Ok();
}

Status ReplayCamera::DoStop() {
  head_.started_ = false;
  return Status::Ok();
}

bool ReplayCamera::DoStarted() const {
  return head_.started_;
}

int ReplayCamera::DoFlush() {
  const int n = head_.exposed_ >= 0;
  head_.next_ = 0;
  head_.exposed_ = -1;
  head_.pending_error_ = Status::Ok();
  return n;
}

Result<hal::StereoFrame> ReplayCamera::DoAcquire(hal::TimeNs) {
  ReplayHead& h = head_;
  if (!h.pending_error_.ok()) return h.pending_error_;
  if (h.exposed_ < 0) {
    ++counters_.timeouts;
    return Status::Error(Code::kDeadlineExceeded, "replay: no frame before the deadline (no trigger)");
  }
  if (h.lent_ >= 0)
    return Status::Error(Code::kFailedPrecondition, "replay: frame %d is still lent (one at a time)", h.lent_);
  const int i = h.exposed_;
  h.exposed_ = -1;
  h.lent_ = i;
  ++counters_.frames;
  hal::StereoFrame f;
  f.left = h.frames_[2 * i].view();
  f.right = h.frames_[2 * i + 1].view();
  f.info.sequence = static_cast<std::uint32_t>(i);
  f.info.timestamp_ns = static_cast<std::uint64_t>(i) * 8333333u;
  f.buffer = i;
  return f;
}

Status ReplayCamera::DoRelease(const hal::StereoFrame& frame) {
  if (frame.buffer != head_.lent_)
    return Status::Error(Code::kInvalidArgument, "replay: frame %d is not lent", frame.buffer);
  head_.lent_ = -1;
  return Status::Ok();
}

}  // namespace seamhead::replay
