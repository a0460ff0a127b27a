// The SocketCAN transport of the CAN protocol (comms/can_protocol.h): `CanSocket`, the four OS calls
// behind an interface (the real `SocketCanSocket`; tests use a fake), and `CanLink`, the thread that
// receives commands, answers them, sends the heartbeat and streams results, riding out a full transmit
// queue and bus-off. Frames, timing and flow: docs/can.md.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <thread>

#include "algo/core/status.h"
#include "comms/can_protocol.h"
#include "comms/head_link.h"

namespace seamhead::comms {

// The OS boundary. Open, Read, Write and Close from one thread at a time (the link's thread once it runs);
// Wake from any thread, at any time after the first Open.
class CanSocket {
 public:
  virtual ~CanSocket() = default;
  // A raw CAN socket bound to `ifname`, receiving every frame and every error class (CAN_RAW_ERR_FILTER).
  // kUnavailable naming the interface and the call when the OS refuses ("can0: socket: ...").
  virtual Status Open(const char* ifname) = 0;
  // Waits up to `timeout_ms` for one frame (or for Wake). True with *frame set, false on timeout or wake.
  // An error (the interface went away) is kUnavailable.
  virtual Result<bool> Read(can::Frame* frame, int timeout_ms) = 0;
  // Sends one frame without blocking. kResourceExhausted: the transmit queue is full (ENOBUFS, EAGAIN),
  // try again later; kUnavailable: the interface is down or the controller refuses (ENETDOWN, ...).
  virtual Status Write(const can::Frame& frame) = 0;
  // Makes a Read in progress, or the next one, return at once. Thread safe.
  virtual void Wake() = 0;
  // Closes the CAN socket (Open may follow); Wake stays safe.
  virtual void Close() = 0;
};

// The real one: PF_CAN/SOCK_RAW/CAN_RAW, poll() with an eventfd for Wake.
class SocketCanSocket final : public CanSocket {
 public:
  SocketCanSocket() = default;
  ~SocketCanSocket() override;
  SocketCanSocket(const SocketCanSocket&) = delete;
  SocketCanSocket& operator=(const SocketCanSocket&) = delete;
  Status Open(const char* ifname) override;
  Result<bool> Read(can::Frame* frame, int timeout_ms) override;
  Status Write(const can::Frame& frame) override;
  void Wake() override;
  void Close() override;

 private:
  int fd_ = -1;
  std::atomic<int> wake_fd_{-1};  // eventfd, made by the first Open, closed by the destructor
  char ifname_[32] = "";
};

struct CanConfig {
  std::uint8_t node_id = 1;    // 1..127: ids are base + node id
  int heartbeat_ms = 100;      // 10..10000
  int tx_retry_ms = 2;         // after a full transmit queue, 1..1000
  int bus_off_retry_ms = 100;  // after bus-off or a refused write, 1..10000
};

struct CanCounters {
  std::uint32_t rx_frames = 0, tx_frames = 0;  // data and remote frames (error frames: error_frames)
  std::uint32_t rx_unknown = 0;                // ids not of this protocol, extended and remote frames
  std::uint32_t rx_other_node = 0;             // frames of this protocol for other node ids (ignored)
  std::uint32_t rx_id_conflict = 0;            // frames with one of this node's transmit ids: a second sender
  std::uint32_t rx_bad_length = 0;             // command frames of a wrong length (refused, kBadArgument)
  std::uint32_t rx_commands = 0;               // command frames for this node, any length
  std::uint32_t commands_refused = 0;          // refused by the link itself (length, code, control, pending)
  std::uint32_t error_frames = 0;
  // Error frames by class (a frame can count in several).
  std::uint32_t err_tx_timeout = 0, err_lost_arbitration = 0, err_controller = 0, err_protocol = 0,
                err_transceiver = 0, err_no_ack = 0, err_bus_error = 0, err_passive = 0;
  std::uint32_t bus_off = 0, restarts = 0;
  std::uint32_t tx_queue_full_waits = 0;  // writes that found the queue full (the frame was kept)
  std::uint32_t tx_errors = 0;            // writes refused otherwise (the frame was kept)
  std::uint32_t replies_dropped = 0;      // replies lost because the reply queue was full
  std::uint32_t results_streamed = 0, results_replaced = 0;
  std::uint32_t read_errors = 0;  // reads that failed (the socket is then reopened)
  std::uint32_t reopens = 0;      // successful reopens after a read error
};

class CanLink {
 public:
  // `socket` null: a SocketCanSocket.
  explicit CanLink(const CanConfig& cfg, std::unique_ptr<CanSocket> socket = nullptr);
  ~CanLink();
  CanLink(const CanLink&) = delete;
  CanLink& operator=(const CanLink&) = delete;

  // Checks the config, opens the socket, allocates the result buffers, starts the thread. kInvalidArgument
  // (config), kFailedPrecondition (already open) or the socket's error. Nothing allocates after it.
  Status Open(const char* ifname);
  // Joins the thread (returns within about one heartbeat period) and closes the socket. Idempotent.
  void Stop();

  // A command received for this node, once; false when none. Any thread. While one is pending (not taken)
  // a new command frame is refused by the link with kPending.
  bool TakeCommand(Command* c);
  // Heartbeat content. A change of state, status bits or error code sends a heartbeat at once.
  void SetStatus(const HeadStatus& s);
  // Sends the CommandReply for a command of source kCan (others are ignored). Any thread.
  void Answer(const CommandOutcome& o);
  // Copies `r` for streaming: summary, depth, three frames per point, end marker. While one streams, one
  // more waits; publishing a third replaces the waiting one (results_replaced). Any thread; no allocation.
  void PublishResult(const ResultData& r);
  CanCounters counters() const;

 private:
  static constexpr int kReplyQueue = 16;

  void Run();
  void HandleRx(const can::Frame& f);
  void HandleError(const can::Frame& f);  // mu_ held
  void RefuseLocked(std::uint8_t code, std::uint8_t seq, Refusal reason);
  void QueueReplyLocked(const can::ReplyFrame& r);
  // The next frame to send, by priority: replies, a due heartbeat, the result stream. False: nothing due.
  bool NextFrame(std::chrono::steady_clock::time_point now, can::Frame* f, int* what);
  void Sent(int what);  // after a write went through
  int WaitMs(std::chrono::steady_clock::time_point now) const;

  CanConfig cfg_;
  std::unique_ptr<CanSocket> socket_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  bool open_ = false;
  char ifname_[32] = "";

  mutable std::mutex mu_;  // everything below except the link thread's own state
  CanCounters counters_;
  HeadStatus status_;
  bool heartbeat_now_ = true;
  bool command_pending_ = false;
  Command command_;
  can::ReplyFrame replies_[kReplyQueue];
  int reply_head_ = 0, reply_count_ = 0;
  std::unique_ptr<ResultData[]> slots_;  // 2, allocated by Open
  int stream_slot_ = -1, queued_slot_ = -1;
  std::uint32_t last_scan_id_ = 0;

  // The link thread's own state.
  can::ResultStream stream_;
  bool has_pending_ = false;  // a frame a write did not take, sent again before anything else
  can::Frame pending_;
  int pending_what_ = 0;
  bool bus_off_ = false;
  std::chrono::steady_clock::time_point next_heartbeat_{}, blocked_until_{};
};

}  // namespace seamhead::comms
