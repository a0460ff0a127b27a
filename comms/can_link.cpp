#include "comms/can_link.h"

#include <errno.h>
#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>

#include "algo/core/thread_role.h"

namespace seamhead::comms {

static_assert(can::err::kTxTimeout == CAN_ERR_TX_TIMEOUT && can::err::kLostArbitration == CAN_ERR_LOSTARB &&
              can::err::kController == CAN_ERR_CRTL && can::err::kProtocol == CAN_ERR_PROT &&
              can::err::kTransceiver == CAN_ERR_TRX && can::err::kNoAck == CAN_ERR_ACK &&
              can::err::kBusOff == CAN_ERR_BUSOFF && can::err::kBusError == CAN_ERR_BUSERROR &&
              can::err::kRestarted == CAN_ERR_RESTARTED);
static_assert(can::err::kCtrlRxWarning == CAN_ERR_CRTL_RX_WARNING &&
              can::err::kCtrlTxWarning == CAN_ERR_CRTL_TX_WARNING &&
              can::err::kCtrlRxPassive == CAN_ERR_CRTL_RX_PASSIVE &&
              can::err::kCtrlTxPassive == CAN_ERR_CRTL_TX_PASSIVE &&
              can::err::kCtrlActive == CAN_ERR_CRTL_ACTIVE);
static_assert(kMaxPathPoints <= 4096, "SeamPoint.index has 12 bits");

namespace {

const char* ErrnoText(int e, char* buf, std::size_t n) {
  return strerror_r(e, buf, n);
}  // GNU variant

Status OsError(Code code, const char* ifname, const char* call, int e) {
  char buf[96];
  return Status::Error(code, "%s: %s: %s", ifname, call, ErrnoText(e, buf, sizeof buf));
}

}  // namespace

// ---------------------------------------------------------------------------------------------------
// SocketCanSocket

SocketCanSocket::~SocketCanSocket() {
  Close();
  const int w = wake_fd_.exchange(-1);
  if (w >= 0) ::close(w);
}

Status SocketCanSocket::Open(const char* ifname) {
  if (fd_ >= 0) return Status::Error(Code::kFailedPrecondition, "%s: already open", ifname_);
  if (!ifname || !*ifname || std::strlen(ifname) >= IFNAMSIZ)
    return Status::Error(Code::kInvalidArgument, "'%s': not an interface name", ifname ? ifname : "");
  std::snprintf(ifname_, sizeof ifname_, "%s", ifname);
  if (wake_fd_.load() < 0) {
    const int w = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
    if (w < 0) return OsError(Code::kUnavailable, ifname_, "eventfd", errno);
    wake_fd_.store(w);
  }
  const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0) return OsError(Code::kUnavailable, ifname_, "socket", errno);
  const unsigned index = ::if_nametoindex(ifname_);
  if (index == 0) {
    const int e = errno;
    ::close(fd);
    return OsError(Code::kUnavailable, ifname_, "if_nametoindex", e);
  }
  const can_err_mask_t mask = CAN_ERR_MASK;  // every error class
  if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &mask, sizeof mask) != 0) {
    const int e = errno;
    ::close(fd);
    return OsError(Code::kUnavailable, ifname_, "setsockopt(CAN_RAW_ERR_FILTER)", e);
  }
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(index);
  if (::bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    const int e = errno;
    ::close(fd);
    return OsError(Code::kUnavailable, ifname_, "bind", e);
  }
  fd_ = fd;
  return Status::Ok();
}

Result<bool> SocketCanSocket::Read(can::Frame* frame, int timeout_ms) {
  if (fd_ < 0) return Status::Error(Code::kFailedPrecondition, "%s: read: not open", ifname_);
  pollfd p[2] = {{fd_, POLLIN, 0}, {wake_fd_.load(), POLLIN, 0}};
  const int n = ::poll(p, 2, std::max(timeout_ms, 0));
  if (n < 0) {
    if (errno == EINTR) return false;
    return OsError(Code::kUnavailable, ifname_, "poll", errno);
  }
  if (p[1].revents & POLLIN) {
    std::uint64_t v;
    [[maybe_unused]] const ssize_t r = ::read(p[1].fd, &v, sizeof v);
  }
  if (!(p[0].revents & (POLLIN | POLLERR | POLLHUP | POLLNVAL))) return false;
  can_frame cf{};
  const ssize_t r = ::read(fd_, &cf, sizeof cf);
  if (r < 0) {
    if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) return false;
    return OsError(Code::kUnavailable, ifname_, "read", errno);
  }
  if (r != static_cast<ssize_t>(sizeof cf)) return false;  // not a classic frame: ignored
  *frame = can::Frame{};
  if (cf.can_id & CAN_ERR_FLAG) {
    frame->flags = can::Frame::kError;
    frame->id = cf.can_id & CAN_ERR_MASK;
  } else if (cf.can_id & CAN_EFF_FLAG) {
    frame->flags = can::Frame::kExtended;
    frame->id = cf.can_id & CAN_EFF_MASK;
  } else {
    frame->id = cf.can_id & CAN_SFF_MASK;
  }
  if (cf.can_id & CAN_RTR_FLAG) frame->flags |= can::Frame::kRtr;
  frame->len = std::min<std::uint8_t>(cf.len, 8);
  std::memcpy(frame->data.data(), cf.data, 8);
  return true;
}

Status SocketCanSocket::Write(const can::Frame& frame) {
  if (fd_ < 0) return Status::Error(Code::kFailedPrecondition, "%s: write: not open", ifname_);
  can_frame cf{};
  cf.can_id = frame.extended() ? (frame.id & CAN_EFF_MASK) | CAN_EFF_FLAG : frame.id & CAN_SFF_MASK;
  if (frame.rtr()) cf.can_id |= CAN_RTR_FLAG;
  cf.len = std::min<std::uint8_t>(frame.len, 8);
  std::memcpy(cf.data, frame.data.data(), 8);
  const ssize_t r = ::write(fd_, &cf, sizeof cf);
  if (r == static_cast<ssize_t>(sizeof cf)) return Status::Ok();
  if (r < 0 && (errno == ENOBUFS || errno == EAGAIN || errno == EWOULDBLOCK))
    return OsError(Code::kResourceExhausted, ifname_, "write", errno);
  if (r < 0) return OsError(Code::kUnavailable, ifname_, "write", errno);
  return Status::Error(Code::kUnavailable, "%s: write: %zd of %zu bytes", ifname_, r, sizeof cf);
}

void SocketCanSocket::Wake() {
  const int w = wake_fd_.load();
  if (w < 0) return;
  const std::uint64_t one = 1;
  [[maybe_unused]] const ssize_t r = ::write(w, &one, sizeof one);
}

void SocketCanSocket::Close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

// ---------------------------------------------------------------------------------------------------
// CanLink

namespace {
using Clock = std::chrono::steady_clock;
enum What { kWhatReply = 1, kWhatHeartbeat, kWhatStream, kWhatStreamEnd };
constexpr int kTxBurst = 16;  // frames written before the receive side is looked at again
constexpr int kRxBurst = 16;  // frames read before the transmit side is looked at again

Clock::time_point After(Clock::time_point t, int ms) {
  return t + std::chrono::milliseconds(ms);
}
}  // namespace

CanLink::CanLink(const CanConfig& cfg, std::unique_ptr<CanSocket> socket)
    : cfg_(cfg), socket_(socket ? std::move(socket) : std::make_unique<SocketCanSocket>()) {}

CanLink::~CanLink() {
  Stop();
}

Status CanLink::Open(const char* ifname) {
  if (open_) return Status::Error(Code::kFailedPrecondition, "%s: CAN link already open", ifname_);
  const char* name = ifname ? ifname : "";
  if (cfg_.node_id < can::kMinNodeId || cfg_.node_id > can::kMaxNodeId)
    return Status::Error(Code::kInvalidArgument, "%s: CAN node id %u not in 1..127", name, cfg_.node_id);
  if (cfg_.heartbeat_ms < 10 || cfg_.heartbeat_ms > 10000)
    return Status::Error(Code::kInvalidArgument, "%s: heartbeat_ms %d not in 10..10000", name,
                         cfg_.heartbeat_ms);
  if (cfg_.tx_retry_ms < 1 || cfg_.tx_retry_ms > 1000)
    return Status::Error(Code::kInvalidArgument, "%s: tx_retry_ms %d not in 1..1000", name, cfg_.tx_retry_ms);
  if (cfg_.bus_off_retry_ms < 1 || cfg_.bus_off_retry_ms > 10000)
    return Status::Error(Code::kInvalidArgument, "%s: bus_off_retry_ms %d not in 1..10000", name,
                         cfg_.bus_off_retry_ms);
  std::snprintf(ifname_, sizeof ifname_, "%s", name);
  SH_TRY(socket_->Open(name));
  {
    std::lock_guard lock(mu_);
    if (!slots_) slots_ = std::make_unique<ResultData[]>(2);
  }
  stop_ = false;
  bus_off_ = false;  // a frame kept by a write before Stop (has_pending_) goes first: no stream loses one
  next_heartbeat_ = blocked_until_ = Clock::now();
  thread_ = std::thread([this] { Run(); });
  open_ = true;
  return Status::Ok();
}

void CanLink::Stop() {
  if (!open_) return;
  stop_ = true;
  socket_->Wake();
  if (thread_.joinable()) thread_.join();
  socket_->Close();
  open_ = false;
}

bool CanLink::TakeCommand(Command* c) {
  std::lock_guard lock(mu_);
  if (!command_pending_) return false;
  *c = command_;
  command_pending_ = false;
  return true;
}

void CanLink::SetStatus(const HeadStatus& s) {
  bool change;
  {
    std::lock_guard lock(mu_);
    change = s.state != status_.state || s.error_code != status_.error_code ||
             can::StatusBits(s, false) != can::StatusBits(status_, false);
    status_ = s;
    if (change) heartbeat_now_ = true;
  }
  if (change) socket_->Wake();
}

void CanLink::Answer(const CommandOutcome& o) {
  if (o.source != CommandSource::kCan) return;
  {
    std::lock_guard lock(mu_);
    can::ReplyFrame r;
    r.code = static_cast<std::uint8_t>(o.code);
    r.seq = static_cast<std::uint8_t>(o.seq & 0xFF);
    r.reason = static_cast<std::uint16_t>(o.reason);
    QueueReplyLocked(r);
  }
  socket_->Wake();
}

void CanLink::PublishResult(const ResultData& r) {
  {
    std::lock_guard lock(mu_);
    if (!slots_) return;  // not open
    const int target = queued_slot_ >= 0 ? queued_slot_ : (stream_slot_ == 0 ? 1 : 0);
    if (queued_slot_ >= 0) ++counters_.results_replaced;
    slots_[target] = r;
    queued_slot_ = target;
  }
  socket_->Wake();
}

CanCounters CanLink::counters() const {
  std::lock_guard lock(mu_);
  return counters_;
}

void CanLink::QueueReplyLocked(const can::ReplyFrame& r) {
  if (reply_count_ == kReplyQueue) {  // the newest is dropped: the one at the head may be in flight
    ++counters_.replies_dropped;
    return;
  }
  can::ReplyFrame& q = replies_[(reply_head_ + reply_count_) % kReplyQueue];
  q = r;
  q.state = static_cast<std::uint8_t>(status_.state);
  q.status = can::StatusBits(status_, stream_slot_ >= 0);
  q.error_code = status_.error_code;
  ++reply_count_;
}

void CanLink::RefuseLocked(std::uint8_t code, std::uint8_t seq, Refusal reason) {
  ++counters_.commands_refused;
  can::ReplyFrame r;
  r.code = code;
  r.seq = seq;
  r.reason = static_cast<std::uint16_t>(reason);
  QueueReplyLocked(r);
}

void CanLink::HandleRx(const can::Frame& f) {
  std::lock_guard lock(mu_);
  const can::RxKind kind = can::ClassifyRx(f, cfg_.node_id);
  if (kind == can::RxKind::kError) {
    HandleError(f);
    return;
  }
  ++counters_.rx_frames;
  switch (kind) {
    case can::RxKind::kUnknown:
      ++counters_.rx_unknown;
      return;
    case can::RxKind::kOtherNode:
      ++counters_.rx_other_node;
      return;
    case can::RxKind::kIdConflict:
      ++counters_.rx_id_conflict;
      return;
    case can::RxKind::kBadLength:
      ++counters_.rx_commands;
      ++counters_.rx_bad_length;
      RefuseLocked(f.len > 0 ? f.data[0] : 0, f.len > 1 ? f.data[1] : 0, Refusal::kBadArgument);
      return;
    case can::RxKind::kCommand:
      break;
    case can::RxKind::kError:
      return;
  }
  ++counters_.rx_commands;
  Command c;
  const bool known = can::DecodeCommand(f, &c);
  const auto seq = static_cast<std::uint8_t>(c.seq);
  if (!known) {
    RefuseLocked(f.data[0], seq, Refusal::kBadArgument);
  } else if (status_.command_source != CommandSource::kCan) {
    RefuseLocked(f.data[0], seq, Refusal::kNotInControl);
  } else if (command_pending_) {
    RefuseLocked(f.data[0], seq, Refusal::kPending);
  } else {
    command_ = c;
    command_pending_ = true;
  }
}

void CanLink::HandleError(const can::Frame& f) {  // mu_ held
  const can::ErrorInfo e = can::DecodeError(f);
  CanCounters& k = counters_;
  ++k.error_frames;
  if (e.classes & can::err::kTxTimeout) ++k.err_tx_timeout;
  if (e.classes & can::err::kLostArbitration) ++k.err_lost_arbitration;
  if (e.classes & can::err::kController) ++k.err_controller;
  if (e.classes & can::err::kProtocol) ++k.err_protocol;
  if (e.classes & can::err::kTransceiver) ++k.err_transceiver;
  if (e.classes & can::err::kNoAck) ++k.err_no_ack;
  if (e.classes & can::err::kBusError) ++k.err_bus_error;
  if (e.passive) ++k.err_passive;
  const Clock::time_point now = Clock::now();
  if (e.bus_off && !bus_off_) {
    bus_off_ = true;
    ++k.bus_off;
    blocked_until_ = After(now, cfg_.bus_off_retry_ms);
  } else if (e.restarted && bus_off_) {
    bus_off_ = false;
    ++k.restarts;
    blocked_until_ = now;
    heartbeat_now_ = true;
  }
}

bool CanLink::NextFrame(Clock::time_point now, can::Frame* f, int* what) {
  std::lock_guard lock(mu_);
  if (reply_count_ > 0) {
    *f = can::EncodeReply(cfg_.node_id, replies_[reply_head_]);
    reply_head_ = (reply_head_ + 1) % kReplyQueue;
    --reply_count_;
    *what = kWhatReply;
    return true;
  }
  if (!stream_.active() && queued_slot_ >= 0) {
    stream_slot_ = queued_slot_;
    queued_slot_ = -1;
    last_scan_id_ = slots_[stream_slot_].scan_id;
    stream_.Start(&slots_[stream_slot_]);
  }
  if (heartbeat_now_ || now >= next_heartbeat_) {
    *f = can::EncodeHeartbeat(cfg_.node_id, can::MakeHeartbeat(status_, stream_slot_ >= 0, last_scan_id_));
    heartbeat_now_ = false;
    // From the time it is really sent, not the loop's `now`: a thread held up between the two would
    // otherwise send the next heartbeat at once.
    next_heartbeat_ = After(Clock::now(), cfg_.heartbeat_ms);
    *what = kWhatHeartbeat;
    return true;
  }
  if (stream_.active() && stream_.Peek(cfg_.node_id, f)) {
    stream_.Advance();
    *what = kWhatStream;
    if (!stream_.active()) {  // that was the end marker; the frame is a copy, the slot is free
      stream_slot_ = -1;
      *what = kWhatStreamEnd;
    }
    return true;
  }
  return false;
}

void CanLink::Sent(int what) {
  std::lock_guard lock(mu_);
  ++counters_.tx_frames;
  if (what == kWhatStreamEnd) ++counters_.results_streamed;
  if (bus_off_) {  // a write went through: the controller is back
    bus_off_ = false;
    ++counters_.restarts;
    heartbeat_now_ = true;
  }
}

int CanLink::WaitMs(Clock::time_point now) const {
  using std::chrono::ceil;
  using std::chrono::milliseconds;
  auto until = next_heartbeat_;
  if (has_pending_ || now < blocked_until_) {
    until = blocked_until_;
  } else {
    std::lock_guard lock(mu_);
    if (reply_count_ > 0 || heartbeat_now_ || stream_.active() || queued_slot_ >= 0) return 0;
  }
  const auto ms = ceil<milliseconds>(until - now).count();
  return static_cast<int>(std::clamp<long long>(ms, 0, cfg_.heartbeat_ms));
}

void CanLink::Run() {
  SetCurrentThreadRole(ThreadRole::kService);
  while (!stop_.load()) {
    Clock::time_point now = Clock::now();
    // Transmit what is due; a frame the socket did not take is kept and goes first next time.
    for (int i = 0; i < kTxBurst && now >= blocked_until_; ++i) {
      if (!has_pending_) {
        if (!NextFrame(now, &pending_, &pending_what_)) break;
        has_pending_ = true;
      }
      const Status st = socket_->Write(pending_);
      if (st.ok()) {
        has_pending_ = false;
        Sent(pending_what_);
        continue;
      }
      std::lock_guard lock(mu_);
      if (st.code() == Code::kResourceExhausted)
        ++counters_.tx_queue_full_waits;
      else
        ++counters_.tx_errors;
      const int ms =
          bus_off_ || st.code() != Code::kResourceExhausted ? cfg_.bus_off_retry_ms : cfg_.tx_retry_ms;
      blocked_until_ = After(now, ms);
      break;
    }
    // Receive: wait for the next due transmission at most.
    int wait = WaitMs(Clock::now());
    for (int i = 0; i < kRxBurst && !stop_.load(); ++i) {
      can::Frame rx;
      Result<bool> got = socket_->Read(&rx, i == 0 ? wait : 0);
      if (!got.ok()) {
        {
          std::lock_guard lock(mu_);
          ++counters_.read_errors;
        }
        // The interface went away: close, wait, reopen (until Stop).
        socket_->Close();
        while (!stop_.load()) {
          std::this_thread::sleep_for(
              std::chrono::milliseconds(std::min(cfg_.bus_off_retry_ms, cfg_.heartbeat_ms)));
          if (socket_->Open(ifname_).ok()) {
            std::lock_guard lock(mu_);
            ++counters_.reopens;
            heartbeat_now_ = true;
            break;
          }
        }
        break;
      }
      if (!*got) break;
      HandleRx(rx);
    }
  }
}

}  // namespace seamhead::comms
