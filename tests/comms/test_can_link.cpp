// CanLink against a fake socket layer (scripted reads, error frames, bus-off and restart, a transmit queue
// that is full N times, every written frame recorded): commands, replies, heartbeat timing, the result
// stream, bus-off, queue full, result replacement, shutdown. SocketCanSocket against the real kernel when
// it has CAN (a vcan0 in QEMU), skipped otherwise. Built with SEAMHEAD_ALLOC_COUNTER (its own binary,
// support/alloc_counter.cpp): only the allocation test.
#include <gtest/gtest.h>

#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "comms/can_link.h"
#include "comms/can_protocol.h"

#ifdef SEAMHEAD_ALLOC_COUNTER
#include "alloc_counter.h"
#endif

namespace seamhead::comms::test_can_link {
namespace {

using Clock = std::chrono::steady_clock;
using can::Frame;

// ---------------------------------------------------------------------------------------------------
// The fake kernel boundary. Fixed storage: it allocates nothing after construction.

class FakeCanSocket final : public CanSocket {
 public:
  struct Written {
    Frame frame;
    Clock::time_point t;
  };
  static constexpr int kCapacity = 1 << 15, kRxCapacity = 256;

  FakeCanSocket() : written_(std::make_unique<Written[]>(kCapacity)) {}

  // --- test side
  void Inject(const Frame& f) {
    {
      std::lock_guard lock(mu_);
      if (rx_count_ == kRxCapacity) return;
      rx_[(rx_head_ + rx_count_++) % kRxCapacity] = f;
    }
    cv_.notify_all();
  }
  void InjectError(std::uint32_t classes, std::uint8_t d1 = 0) {
    Frame e;
    e.flags = Frame::kError;
    e.id = classes;
    e.len = 8;
    e.data[1] = d1;
    Inject(e);
  }
  // Bus-off: the controller takes no frame (writes fail ENOBUFS) until Restart; the kernel reports it.
  void BusOff(bool send_error_frame = true) {
    {
      std::lock_guard lock(mu_);
      off_ = true;
    }
    if (send_error_frame) InjectError(can::err::kBusOff);
  }
  void Restart(bool send_error_frame = true) {
    {
      std::lock_guard lock(mu_);
      off_ = false;
    }
    if (send_error_frame) InjectError(can::err::kRestarted);
  }
  void QueueFull(int n) {  // the next n writes find the queue full
    std::lock_guard lock(mu_);
    full_ = n;
  }
  void QueueFullEvery(int period, int times) {  // after every `period` frames taken, `times` full writes
    std::lock_guard lock(mu_);
    full_period_ = period, full_times_ = times;
  }
  void FailNextRead() {
    {
      std::lock_guard lock(mu_);
      fail_read_ = true;
    }
    cv_.notify_all();
  }
  void FailOpen(bool fail) {
    std::lock_guard lock(mu_);
    fail_open_ = fail;
  }
  int written() const {
    std::lock_guard lock(mu_);
    return count_;
  }
  std::vector<Written> Frames() const {
    std::lock_guard lock(mu_);
    return std::vector<Written>(written_.get(), written_.get() + count_);
  }
  int attempts_while_off() const {
    std::lock_guard lock(mu_);
    return attempts_off_;
  }
  int full_returned() const {
    std::lock_guard lock(mu_);
    return full_returned_;
  }
  int opens() const {
    std::lock_guard lock(mu_);
    return opens_;
  }
  bool is_open() const {
    std::lock_guard lock(mu_);
    return open_;
  }

  // --- CanSocket
  Status Open(const char* ifname) override {
    std::lock_guard lock(mu_);
    if (fail_open_)
      return Status::Error(Code::kUnavailable, "%s: socket: Address family not supported by protocol",
                           ifname);
    open_ = true;
    ++opens_;
    return Status::Ok();
  }
  Result<bool> Read(Frame* frame, int timeout_ms) override {
    std::unique_lock lock(mu_);
    cv_.wait_for(lock, std::chrono::milliseconds(timeout_ms),
                 [&] { return rx_count_ > 0 || woken_ || fail_read_; });
    if (fail_read_) {
      fail_read_ = false;
      return Status::Error(Code::kUnavailable, "fake0: read: No such device");
    }
    woken_ = false;
    if (rx_count_ == 0) return false;
    *frame = rx_[rx_head_];
    rx_head_ = (rx_head_ + 1) % kRxCapacity;
    --rx_count_;
    return true;
  }
  Status Write(const Frame& frame) override {
    std::lock_guard lock(mu_);
    if (!open_) return Status::Error(Code::kFailedPrecondition, "fake0: write: not open");
    if (off_) {
      ++attempts_off_;
      ++full_returned_;
      return Status::Error(Code::kResourceExhausted, "fake0: write: No buffer space available");
    }
    if (full_ > 0) {
      --full_;
      ++full_returned_;
      return Status::Error(Code::kResourceExhausted, "fake0: write: No buffer space available");
    }
    if (count_ < kCapacity) written_[count_++] = {frame, Clock::now()};
    if (full_period_ > 0 && count_ % full_period_ == 0) full_ = full_times_;
    return Status::Ok();
  }
  void Wake() override {
    {
      std::lock_guard lock(mu_);
      woken_ = true;
    }
    cv_.notify_all();
  }
  void Close() override {
    std::lock_guard lock(mu_);
    open_ = false;
  }

 private:
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::array<Frame, kRxCapacity> rx_{};
  int rx_head_ = 0, rx_count_ = 0;
  bool woken_ = false, off_ = false, fail_read_ = false, fail_open_ = false, open_ = false;
  int full_ = 0, full_period_ = 0, full_times_ = 0, full_returned_ = 0, attempts_off_ = 0, opens_ = 0;
  std::unique_ptr<Written[]> written_;
  int count_ = 0;
};

template <typename F>
bool WaitFor(const F& done, int ms = 3000) {  // a template: std::function could allocate
  const auto end = Clock::now() + std::chrono::milliseconds(ms);
  while (Clock::now() < end) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return done();
}

struct Rig {
  explicit Rig(CanConfig cfg = {}) : cfg(cfg) {
    auto s = std::make_unique<FakeCanSocket>();
    fake = s.get();
    link = std::make_unique<CanLink>(cfg, std::move(s));
  }
  void Open() {
    const Status st = link->Open("fake0");
    ASSERT_TRUE(st.ok()) << st.message();
  }
  void Control(HeadState state = HeadState::kIdle) {
    HeadStatus s;
    s.state = state;
    s.ready = true;
    s.command_source = CommandSource::kCan;
    link->SetStatus(s);
  }
  std::vector<Frame> All() const {
    std::vector<Frame> out;
    for (const auto& w : fake->Frames()) out.push_back(w.frame);
    return out;
  }
  std::vector<Frame> Sent(std::uint16_t base) const {
    std::vector<Frame> out;
    for (const auto& w : fake->Frames())
      if (w.frame.id == base + cfg.node_id) out.push_back(w.frame);
    return out;
  }
  CanConfig cfg;
  FakeCanSocket* fake;
  std::unique_ptr<CanLink> link;
};

[[maybe_unused]] double MsSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}
std::uint32_t Id(std::uint16_t base, std::uint8_t node) {
  return static_cast<std::uint32_t>(base + node);
}

bool IsStream(std::uint32_t id, std::uint8_t node) {
  for (std::uint16_t b : {can::base::kResultSummary, can::base::kResultDepth, can::base::kSeamPoint,
                          can::base::kSeamPointDir, can::base::kSeamPointWeld, can::base::kResultEnd})
    if (id == Id(b, node)) return true;
  return false;
}

std::unique_ptr<ResultData> MakeResult(std::uint32_t scan_id, int points) {
  auto r = std::make_unique<ResultData>();
  r->scan_id = scan_id;
  r->status = ResultStatus::kOk;
  r->seam_count = 1;
  r->path_point_count = points;
  for (int i = 0; i < points; ++i) {
    r->points[i].x_mm = 100 + 0.5f * i;
    r->points[i].y_mm = -200 - 0.25f * i;
    r->points[i].z_mm = 30;
    r->points[i].quality = 0.5f;
  }
  return r;
}

// The stream of `scan_id` as it was written: complete, in order, the CRC right, no frame twice.
[[maybe_unused]] void ExpectCompleteStream(const std::vector<Frame>& all, std::uint8_t node,
                                           std::uint32_t scan_id, int points) {
  std::vector<Frame> s;
  bool in = false;
  for (const Frame& f : all) {
    if (!IsStream(f.id, node)) continue;
    if (f.id == Id(can::base::kResultSummary, node)) in = can::DecodeSummary(f).scan_id == scan_id;
    if (in) s.push_back(f);
    if (f.id == Id(can::base::kResultEnd, node)) in = false;
  }
  ASSERT_EQ(static_cast<int>(s.size()), 3 + 3 * points) << "scan " << scan_id;
  std::uint16_t crc = can::kCrcInit;
  for (int i = 0; i + 1 < static_cast<int>(s.size()); ++i) {
    std::uint16_t want = can::base::kResultSummary;
    if (i == 1) want = can::base::kResultDepth;
    if (i >= 2)
      want = i % 3 == 2   ? can::base::kSeamPoint
             : i % 3 == 0 ? can::base::kSeamPointDir
                          : can::base::kSeamPointWeld;
    ASSERT_EQ(s[i].id, Id(want, node)) << "frame " << i;
    if (i >= 2) {
      EXPECT_EQ(s[i].data[0] | (s[i].data[1] & (want == can::base::kSeamPoint ? 0x0F : 0xFF)) << 8,
                (i - 2) / 3);
    }
    crc = can::Crc16Update(crc, s[i].data);
  }
  const can::EndFrame e = can::DecodeEnd(s.back());
  EXPECT_EQ(s.back().id, Id(can::base::kResultEnd, node));
  EXPECT_EQ(e.scan_id, scan_id);
  EXPECT_EQ(e.point_count, points);
  EXPECT_EQ(e.crc, crc);
}

#ifndef SEAMHEAD_ALLOC_COUNTER

// ---------------------------------------------------------------------------------------------------

TEST(CanLink, OpenChecksTheConfigAndReportsTheSocketError) {
  for (CanConfig bad :
       {CanConfig{0}, CanConfig{128}, CanConfig{1, 5}, CanConfig{1, 100, 0}, CanConfig{1, 100, 2, 0}}) {
    Rig rig(bad);
    EXPECT_EQ(rig.link->Open("fake0").code(), Code::kInvalidArgument);
  }
  Rig rig;
  rig.fake->FailOpen(true);
  const Status st = rig.link->Open("can0");
  EXPECT_EQ(st.code(), Code::kUnavailable);
  EXPECT_STREQ(st.message(), "can0: socket: Address family not supported by protocol");
  rig.link->Stop();  // nothing to stop
  rig.fake->FailOpen(false);
  rig.Open();
  EXPECT_EQ(rig.link->Open("fake0").code(), Code::kFailedPrecondition);
}

TEST(CanLink, CommandsForThisNodeOnce) {
  Rig rig(CanConfig{5});
  rig.Open();
  rig.Control();
  rig.fake->Inject(can::EncodeCommand(5, {4, 11, 42}));
  Command c;
  ASSERT_TRUE(WaitFor([&] { return rig.link->TakeCommand(&c); }));
  EXPECT_EQ(c.code, CommandCode::kSelectJob);
  EXPECT_EQ(c.seq, 11);
  EXPECT_EQ(c.arg, 42);
  EXPECT_FALSE(c.has_pose);
  EXPECT_FALSE(rig.link->TakeCommand(&c)) << "once";
  // The firmware answers: a reply with the outcome and the state.
  CommandOutcome o;
  o.seq = 11, o.code = CommandCode::kSelectJob, o.source = CommandSource::kCan,
  o.reason = Refusal::kUnknownJob;
  rig.link->Answer(o);
  o.source = CommandSource::kModbus;  // not CAN's: no reply
  rig.link->Answer(o);
  ASSERT_TRUE(WaitFor([&] { return rig.Sent(can::base::kCommandReply).size() == 1; }));
  const can::ReplyFrame r = can::DecodeReply(rig.Sent(can::base::kCommandReply)[0]);
  EXPECT_EQ(r.code, 4);
  EXPECT_EQ(r.seq, 11);
  EXPECT_EQ(r.reason, static_cast<int>(Refusal::kUnknownJob));
  EXPECT_EQ(r.state, static_cast<int>(HeadState::kIdle));
  EXPECT_TRUE(r.status & can::status_bit::kCanControl);
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  EXPECT_EQ(rig.Sent(can::base::kCommandReply).size(), 1u);
  const CanCounters k = rig.link->counters();
  EXPECT_EQ(k.rx_commands, 1u);
  EXPECT_EQ(k.commands_refused, 0u);
}

TEST(CanLink, RefusedByTheLink) {
  Rig rig(CanConfig{5});
  rig.Open();
  // Not in control (the status says Modbus holds it).
  HeadStatus modbus;
  modbus.state = HeadState::kIdle;
  rig.link->SetStatus(modbus);
  rig.fake->Inject(can::EncodeCommand(5, {1, 1, 0}));
  ASSERT_TRUE(WaitFor([&] { return rig.Sent(can::base::kCommandReply).size() == 1; }));
  EXPECT_EQ(can::DecodeReply(rig.Sent(can::base::kCommandReply)[0]).reason,
            static_cast<int>(Refusal::kNotInControl));
  rig.Control();
  // Pending: the first is kept, the second refused.
  rig.fake->Inject(can::EncodeCommand(5, {1, 2, 0}));
  rig.fake->Inject(can::EncodeCommand(5, {2, 3, 0}));
  // Wrong lengths: 3 and 8 bytes (DLC must be 4), unknown code.
  Frame short_cmd = can::EncodeCommand(5, {1, 4, 0});
  short_cmd.len = 3;
  rig.fake->Inject(short_cmd);
  Frame long_cmd = can::EncodeCommand(5, {1, 5, 0});
  long_cmd.len = 8;
  rig.fake->Inject(long_cmd);
  Frame empty = can::EncodeCommand(5, {});
  empty.len = 0;
  rig.fake->Inject(empty);
  rig.fake->Inject(can::EncodeCommand(5, {9, 6, 0}));
  // Ignored: other nodes, unknown ids, extended and remote frames, our own id from someone else.
  rig.fake->Inject(can::EncodeCommand(6, {1, 7, 0}));
  Frame other;
  other.id = 0x055;
  rig.fake->Inject(other);
  Frame ext = can::EncodeCommand(5, {1, 8, 0});
  ext.flags = Frame::kExtended;
  rig.fake->Inject(ext);
  rig.fake->Inject(can::EncodeHeartbeat(5, {}));
  ASSERT_TRUE(WaitFor([&] { return rig.Sent(can::base::kCommandReply).size() == 6; }));
  const auto replies = rig.Sent(can::base::kCommandReply);
  struct Want {
    int code, seq;
    Refusal reason;
  };
  const Want want[] = {{1, 1, Refusal::kNotInControl}, {2, 3, Refusal::kPending},
                       {1, 4, Refusal::kBadArgument},  {1, 5, Refusal::kBadArgument},
                       {0, 0, Refusal::kBadArgument},  {9, 6, Refusal::kBadArgument}};
  for (int i = 0; i < 6; ++i) {
    const can::ReplyFrame r = can::DecodeReply(replies[i]);
    EXPECT_EQ(r.code, want[i].code) << i;
    EXPECT_EQ(r.seq, want[i].seq) << i;
    EXPECT_EQ(r.reason, static_cast<int>(want[i].reason)) << i;
  }
  Command c;
  ASSERT_TRUE(rig.link->TakeCommand(&c));
  EXPECT_EQ(c.seq, 2);
  EXPECT_FALSE(rig.link->TakeCommand(&c));
  ASSERT_TRUE(WaitFor([&] { return rig.link->counters().rx_frames == 11; }));
  const CanCounters k = rig.link->counters();
  EXPECT_EQ(k.rx_commands, 7u);
  EXPECT_EQ(k.rx_bad_length, 3u);
  EXPECT_EQ(k.commands_refused, 6u);
  EXPECT_EQ(k.rx_other_node, 1u);
  EXPECT_EQ(k.rx_unknown, 2u);
  EXPECT_EQ(k.rx_id_conflict, 1u);
}

TEST(CanLink, HeartbeatPeriodAndAtOnceOnChange) {
  CanConfig cfg;
  cfg.heartbeat_ms = 20;
  Rig rig(cfg);
  rig.Open();
  std::this_thread::sleep_for(std::chrono::milliseconds(400));
  const auto frames = rig.fake->Frames();
  std::vector<Clock::time_point> t;
  for (const auto& w : frames)
    if (w.frame.id == can::base::kHeartbeat + 1u) t.push_back(w.t);
  // About 20 in 400 ms; the gaps near 20 ms (a loaded machine may stretch one).
  EXPECT_GE(t.size(), 14u);
  EXPECT_LE(t.size(), 22u);
  int near = 0;
  for (std::size_t i = 1; i < t.size(); ++i) {
    const double ms = std::chrono::duration<double, std::milli>(t[i] - t[i - 1]).count();
    EXPECT_GE(ms, 18.0) << i;
    near += ms < 26;
  }
  EXPECT_GE(near, static_cast<int>(t.size()) / 2);

  Rig slow(CanConfig{2, 2000});
  slow.Open();
  ASSERT_TRUE(WaitFor([&] { return slow.Sent(can::base::kHeartbeat).size() == 1; })) << "one at start";
  HeadStatus s;
  s.state = HeadState::kCapturing;
  s.heartbeat = 0x4411;
  const auto t0 = Clock::now();
  slow.link->SetStatus(s);
  ASSERT_TRUE(WaitFor([&] { return slow.Sent(can::base::kHeartbeat).size() == 2; }, 500));
  EXPECT_LT(MsSince(t0), 100);
  can::HeartbeatFrame h = can::DecodeHeartbeat(slow.Sent(can::base::kHeartbeat)[1]);
  EXPECT_EQ(h.state, static_cast<int>(HeadState::kCapturing));
  EXPECT_TRUE(h.status & can::status_bit::kBusy);
  EXPECT_EQ(h.counter, 0x11);
  // Only the heartbeat counter changed: no extra frame.
  s.heartbeat = 0x4412;
  slow.link->SetStatus(s);
  // The robot may move: exposure done is a status bit change, sent at once.
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_EQ(slow.Sent(can::base::kHeartbeat).size(), 2u);
  s.exposure_done = true;
  slow.link->SetStatus(s);
  ASSERT_TRUE(WaitFor([&] { return slow.Sent(can::base::kHeartbeat).size() == 3; }, 500));
  h = can::DecodeHeartbeat(slow.Sent(can::base::kHeartbeat)[2]);
  EXPECT_TRUE(h.status & can::status_bit::kExposureDone);
  EXPECT_EQ(h.counter, 0x12);
}

TEST(CanLink, ResultStreamCompleteInOrder) {
  Rig rig(CanConfig{3});
  rig.Open();
  rig.Control(HeadState::kResultReady);
  const auto r = MakeResult(1001, 120);
  rig.link->PublishResult(*r);
  ASSERT_TRUE(WaitFor([&] { return rig.link->counters().results_streamed == 1; }));
  ExpectCompleteStream(rig.All(), 3, 1001, 120);
  // The heartbeat says which result went out last.
  ASSERT_TRUE(WaitFor(
      [&] {
        const auto hb = rig.Sent(can::base::kHeartbeat);
        return !hb.empty() && can::DecodeHeartbeat(hb.back()).scan_id_low == 1001 &&
               !(can::DecodeHeartbeat(hb.back()).status & can::status_bit::kStreaming);
      },
      1000));
  const CanCounters k = rig.link->counters();
  EXPECT_EQ(k.results_replaced, 0u);
  EXPECT_EQ(k.tx_queue_full_waits, 0u);
  EXPECT_EQ(k.tx_frames, static_cast<std::uint32_t>(rig.fake->written()));
}

TEST(CanLink, QueueFullDelaysNeverDrops) {
  CanConfig cfg;
  cfg.tx_retry_ms = 1;
  Rig rig(cfg);
  rig.Open();
  rig.Control();
  ASSERT_TRUE(WaitFor([&] { return rig.fake->written() >= 1; }));
  const auto r = MakeResult(7, 300);
  rig.fake->QueueFull(25);          // 25 refusals in a row
  rig.fake->QueueFullEvery(40, 3);  // then 3 after every 40 frames taken
  rig.link->PublishResult(*r);
  // An answer and a heartbeat change while the queue is full: they get through too.
  CommandOutcome o;
  o.seq = 9, o.code = CommandCode::kTrigger, o.source = CommandSource::kCan;
  rig.link->Answer(o);
  ASSERT_TRUE(WaitFor([&] { return rig.link->counters().results_streamed == 1; }, 10000));
  ExpectCompleteStream(rig.All(), 1, 7, 300);
  EXPECT_EQ(rig.Sent(can::base::kCommandReply).size(), 1u);
  const CanCounters k = rig.link->counters();
  EXPECT_EQ(k.tx_queue_full_waits, static_cast<std::uint32_t>(rig.fake->full_returned()));
  EXPECT_GE(k.tx_queue_full_waits, 25u + 3u * (900 / 40 - 1));
  EXPECT_EQ(k.tx_errors, 0u);
  EXPECT_EQ(k.tx_frames, static_cast<std::uint32_t>(rig.fake->written()));
}

TEST(CanLink, BusOffStopsTransmittingAndTheStreamResumes) {
  CanConfig cfg;
  cfg.heartbeat_ms = 20;
  cfg.bus_off_retry_ms = 40;
  Rig rig(cfg);
  rig.Open();
  rig.Control();
  const auto r = MakeResult(55, kMaxPathPoints);
  rig.fake->QueueFullEvery(10, 1);  // a slow bus: the stream takes a while
  rig.link->PublishResult(*r);
  ASSERT_TRUE(WaitFor([&] { return rig.fake->written() > 300; }));
  rig.fake->BusOff();
  ASSERT_TRUE(WaitFor([&] { return rig.link->counters().bus_off == 1; }));
  const int at_off = rig.fake->written();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_EQ(rig.fake->written(), at_off) << "nothing goes out while bus-off";
  // Write attempts while off: about one per bus_off_retry_ms (plus the few before the error frame was read).
  EXPECT_LE(rig.fake->attempts_while_off(), 300 / 40 + 6);
  EXPECT_GE(rig.fake->attempts_while_off(), 3);
  rig.fake->Restart();
  ASSERT_TRUE(WaitFor([&] { return rig.link->counters().results_streamed == 1; }, 20000));
  ExpectCompleteStream(rig.All(), 1, 55, kMaxPathPoints);
  const CanCounters k = rig.link->counters();
  EXPECT_EQ(k.bus_off, 1u);
  EXPECT_EQ(k.restarts, 1u);
  EXPECT_EQ(k.error_frames, 2u);
  // Heartbeats resume: one right after the restart, then periodic again.
  const std::size_t hb = rig.Sent(can::base::kHeartbeat).size();
  ASSERT_TRUE(WaitFor([&] { return rig.Sent(can::base::kHeartbeat).size() >= hb + 3; }, 1000));
}

TEST(CanLink, BusOffEndsWithASuccessfulWrite) {
  CanConfig cfg;
  cfg.heartbeat_ms = 20;
  cfg.bus_off_retry_ms = 30;
  Rig rig(cfg);
  rig.Open();
  ASSERT_TRUE(WaitFor([&] { return rig.fake->written() >= 1; }));
  rig.fake->BusOff();
  ASSERT_TRUE(WaitFor([&] { return rig.link->counters().bus_off == 1; }));
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  const int at = rig.fake->written();
  rig.fake->Restart(/*send_error_frame=*/false);  // a controller that does not report the restart
  ASSERT_TRUE(WaitFor([&] { return rig.link->counters().restarts == 1; }, 1000));
  ASSERT_TRUE(WaitFor([&] { return rig.fake->written() >= at + 3; }, 1000)) << "heartbeats resume";
  // Error frames are counted by class; a repeated bus-off report while off is one bus-off.
  rig.fake->InjectError(can::err::kController, can::err::kCtrlTxPassive);
  rig.fake->InjectError(can::err::kProtocol | can::err::kBusError);
  rig.fake->InjectError(can::err::kNoAck);
  rig.fake->InjectError(can::err::kLostArbitration);
  ASSERT_TRUE(WaitFor([&] { return rig.link->counters().error_frames == 5; }));
  const CanCounters k = rig.link->counters();
  EXPECT_EQ(k.err_controller, 1u);
  EXPECT_EQ(k.err_passive, 1u);
  EXPECT_EQ(k.err_protocol, 1u);
  EXPECT_EQ(k.err_bus_error, 1u);
  EXPECT_EQ(k.err_no_ack, 1u);
  EXPECT_EQ(k.err_lost_arbitration, 1u);
  EXPECT_EQ(k.bus_off, 1u);
}

TEST(CanLink, OneResultWaitsAThirdReplacesIt) {
  CanConfig cfg;
  cfg.heartbeat_ms = 5000;
  Rig rig(cfg);
  rig.Open();
  ASSERT_TRUE(WaitFor([&] { return rig.fake->written() == 1; }));  // the first heartbeat is out
  rig.fake->BusOff(false);  // hold the stream so that the publishes overlap
  // The first write attempt after this publish is the stream's (a has started streaming).
  const auto a = MakeResult(1, 50), b = MakeResult(2, 10), c = MakeResult(3, 20);
  rig.link->PublishResult(*a);
  ASSERT_TRUE(WaitFor([&] { return rig.fake->attempts_while_off() >= 1; }));
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  rig.link->PublishResult(*b);
  rig.link->PublishResult(*c);
  rig.fake->Restart(false);
  ASSERT_TRUE(WaitFor([&] { return rig.link->counters().results_streamed == 2; }, 5000));
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  const CanCounters k = rig.link->counters();
  EXPECT_EQ(k.results_streamed, 2u);
  EXPECT_EQ(k.results_replaced, 1u);
  const auto all = rig.All();
  ExpectCompleteStream(all, 1, 1, 50);
  ExpectCompleteStream(all, 1, 3, 20);
  for (const Frame& f : rig.Sent(can::base::kResultSummary)) EXPECT_NE(can::DecodeSummary(f).scan_id, 2u);
}

TEST(CanLink, ReadErrorReopens) {
  CanConfig cfg;
  cfg.heartbeat_ms = 20;
  cfg.bus_off_retry_ms = 10;
  Rig rig(cfg);
  rig.Open();
  rig.fake->FailNextRead();
  ASSERT_TRUE(WaitFor([&] { return rig.link->counters().reopens == 1; }));
  EXPECT_EQ(rig.link->counters().read_errors, 1u);
  EXPECT_EQ(rig.fake->opens(), 2);
  const int at = rig.fake->written();
  ASSERT_TRUE(WaitFor([&] { return rig.fake->written() >= at + 2; }));
}

TEST(CanLink, StopIsQuick) {
  Rig rig;  // heartbeat 100 ms
  rig.Open();
  rig.link->PublishResult(*MakeResult(4, kMaxPathPoints));
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  const auto t0 = Clock::now();
  rig.link->Stop();
  EXPECT_LT(MsSince(t0), 150);
  EXPECT_FALSE(rig.fake->is_open());
  rig.link->Stop();  // idempotent
  rig.Open();        // and it opens again
  EXPECT_TRUE(rig.fake->is_open());
}

// ---------------------------------------------------------------------------------------------------
// The real SocketCAN backend: on this development host the kernel has no CAN (EAFNOSUPPORT); in the
// QEMU test with vcan (SEAMHEAD_CAN_IF, default vcan0) it talks to the kernel for real.

const char* RealInterface() {
  const char* e = std::getenv("SEAMHEAD_CAN_IF");
  return e && *e ? e : "vcan0";
}

TEST(SocketCan, OpenNamesTheInterfaceOrWorks) {
  SocketCanSocket s;
  const Status st = s.Open(RealInterface());
  if (!st.ok()) {
    EXPECT_EQ(st.code(), Code::kUnavailable);
    EXPECT_EQ(std::strncmp(st.message(), RealInterface(), std::strlen(RealInterface())), 0) << st.message();
    GTEST_SKIP() << "no CAN here: " << st.message();
  }
  EXPECT_EQ(s.Open(RealInterface()).code(), Code::kFailedPrecondition);
  s.Close();
  EXPECT_EQ(SocketCanSocket().Open("").code(), Code::kInvalidArgument);
  EXPECT_EQ(SocketCanSocket().Open("a-name-longer-than-ifnamsiz").code(), Code::kInvalidArgument);
}

TEST(SocketCan, LinkOverTheKernel) {
  SocketCanSocket peer;
  const Status st = peer.Open(RealInterface());
  if (!st.ok()) GTEST_SKIP() << "no CAN here: " << st.message();
  CanConfig cfg;
  cfg.node_id = 9;
  cfg.heartbeat_ms = 20;
  CanLink link(cfg);
  ASSERT_TRUE(link.Open(RealInterface()).ok());
  HeadStatus s;
  s.state = HeadState::kIdle;
  s.command_source = CommandSource::kCan;
  link.SetStatus(s);
  const auto r = MakeResult(77, 200);
  link.PublishResult(*r);
  ASSERT_TRUE(peer.Write(can::EncodeCommand(9, {1, 5, 0})).ok());
  std::vector<Frame> got;
  int heartbeats = 0;
  const auto end = Clock::now() + std::chrono::seconds(5);
  bool ended = false;
  Command c;
  bool took = false;
  while (Clock::now() < end && !(ended && took && heartbeats >= 3)) {
    Frame f;
    Result<bool> rd = peer.Read(&f, 50);
    ASSERT_TRUE(rd.ok()) << rd.status().message();
    took = took || link.TakeCommand(&c);
    if (!*rd) continue;
    if (f.id == can::base::kHeartbeat + 9u) ++heartbeats;
    got.push_back(f);
    ended = ended || f.id == can::base::kResultEnd + 9u;
  }
  EXPECT_TRUE(took);
  EXPECT_EQ(c.seq, 5);
  EXPECT_GE(heartbeats, 3);
  ExpectCompleteStream(got, 9, 77, 200);
  link.Stop();
  EXPECT_EQ(link.counters().rx_commands, 1u);
}

#else  // SEAMHEAD_ALLOC_COUNTER

TEST(CanLinkNoAlloc, NothingAllocatesAfterOpen) {
  CanConfig cfg;
  cfg.heartbeat_ms = 10;
  cfg.bus_off_retry_ms = 10;
  cfg.tx_retry_ms = 1;
  Rig rig(cfg);
  const auto r = MakeResult(12, 400);
  rig.Open();
  rig.Control();
  std::this_thread::sleep_for(std::chrono::milliseconds(20));  // the thread runs
  const std::size_t before = test::AllocationCount() + test::ServiceAllocationCount();
  for (int i = 0; i < 3; ++i) {
    r->scan_id = 100 + i;
    rig.link->PublishResult(*r);
    rig.fake->QueueFull(5);
    rig.fake->Inject(can::EncodeCommand(1, {1, static_cast<std::uint8_t>(i), 0}));
    Frame bad = can::EncodeCommand(1, {1, 9, 0});
    bad.len = 2;
    rig.fake->Inject(bad);
    Command c;
    WaitFor([&] { return rig.link->TakeCommand(&c); }, 1000);
    CommandOutcome o;
    o.seq = c.seq, o.code = c.code, o.source = CommandSource::kCan;
    rig.link->Answer(o);
    HeadStatus s;
    s.state = i % 2 ? HeadState::kCapturing : HeadState::kIdle;
    s.command_source = CommandSource::kCan;
    rig.link->SetStatus(s);
    rig.fake->BusOff();
    std::this_thread::sleep_for(std::chrono::milliseconds(30));
    rig.fake->Restart();
    (void)rig.link->counters();
    WaitFor([&] { return rig.link->counters().results_streamed == static_cast<std::uint32_t>(i + 1); }, 5000);
  }
  const std::size_t after = test::AllocationCount() + test::ServiceAllocationCount();
  EXPECT_EQ(rig.link->counters().results_streamed, 3u);
  EXPECT_EQ(rig.link->counters().bus_off, 3u);
  EXPECT_EQ(after - before, 0u);
  rig.link->Stop();
}

#endif  // SEAMHEAD_ALLOC_COUNTER

}  // namespace
}  // namespace seamhead::comms::test_can_link
