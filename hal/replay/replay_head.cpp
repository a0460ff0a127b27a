#include "hal/replay/replay_head.h"

#include <cstring>

namespace seamhead::replay {
namespace {
const char* Name(hal::Illumination w) {
  return w == hal::Illumination::kPattern ? "pattern" : w == hal::Illumination::kUniform ? "uniform" : "dark";
}
}  // namespace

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
                                     h.next_, Name(h.roles_[h.next_]), Name(h.selected_));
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
  head_.next_ = 0;
  head_.exposed_ = -1;
  head_.pending_error_ = Status::Ok();
  return Status::Ok();
}

Result<hal::FrameInfo> ReplayCamera::DoRetrieve(MutableGray8 left, MutableGray8 right, int timeout_ms) {
  ReplayHead& h = head_;
  if (!h.pending_error_.ok()) return h.pending_error_;
  if (h.exposed_ < 0)
    return Status::Error(Code::kDeadlineExceeded, "replay: no frame within %d ms", timeout_ms);
  const int i = h.exposed_;
  h.exposed_ = -1;
  for (int y = 0; y < h.height_; ++y) {
    std::memcpy(left.row(y), h.frames_[2 * i].view().row(y), h.width_);
    std::memcpy(right.row(y), h.frames_[2 * i + 1].view().row(y), h.width_);
  }
  hal::FrameInfo info;
  info.sequence = static_cast<std::uint32_t>(i);
  info.timestamp_ns = static_cast<std::uint64_t>(i) * 8333333u;
  return info;
}

}  // namespace seamhead::replay
