// seamhead-modbus-stress: a load and stress client for the head's Modbus TCP server (docs/modbus.md).
// Not a unit test and not in ctest: scripts/stress-modbus starts a simulated head and runs this.
//
//   seamhead-modbus-stress [--host 127.0.0.1] [--port 1502] [--unit 1] [--clients 8] [--period-ms 10]
//                          [--storm-rate 100] [--storm-hold-ms 50] [--idle-s 20] [--load-s 60]
//                          [--timeout-ms 1000] [--controller-poll-ms 1]
//
// Threads (libmodbus client API for everything Modbus; plain sockets for the connection storm):
//   controller  triggers scans back to back: pose (FC 16 68..81), then code/seq (FC 16 64..66); polls the
//               status block until the outcome of that seq and a new status.scan_id with the ready bit are
//               published; reads the result header; triggers again. Runs through both phases.
//   pollers     (load phase) every period: status block 16..47 (CRC), result header + depth 128..159 in one
//               FC 03 (both CRCs, equal scan ids: one request never mixes two results), a path page by
//               FC 23 (write 416, read 420..537: CRC, page index equal to the one written, scan id equal
//               to the header's or the header and page read again, as docs/modbus.md says).
//   storm       (load phase) --storm-rate connections per second on top of the clients: connect, then
//               either send one request or nothing, and wait for the reply / the server's close / the
//               hold time; counted as served, refused (closed at once) or held (open, silent).
// Every Modbus request's response time goes into a preallocated array (no allocation while running);
// p50/p99/max per phase and per kind are reported.
//
// Acceptance (exit 1 if one fails): torn reads == 0, consistency errors == 0, unnoticed lost results == 0,
// controller stalls == 0, load scan rate >= 0.9 x idle scan rate. Exit 2: usage or setup error.
//
// Lost results: scan ids are consecutive (one per scan the engine runs). Every id in (first, last] that no
// client ever read in a result header is lost; lost results are *noticed* when the head accounts for
// them: status.overwritten_results (replaced before any header read), status.scans_failed and
// status.scans_aborted (ids that never published). Unnoticed = lost - noticed (>= 0), plus triggers the
// head accepted that never produced a result nor a failure count (controller stalls).
#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cinttypes>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "comms/modbus_map.h"  // addresses, word order helpers, CRC-16/MODBUS (pure code, seamhead_comms)

namespace {

namespace mb = seamhead::comms;
using Clock = std::chrono::steady_clock;

std::int64_t NowUs() {
  return std::chrono::duration_cast<std::chrono::microseconds>(Clock::now().time_since_epoch()).count();
}

// ---------------------------------------------------------------------------------------------------
// Options.

struct Options {
  std::string host = "127.0.0.1";
  int port = 1502;
  int unit = 1;
  int clients = 8;
  int period_ms = 10;
  int storm_rate = 100;
  int storm_hold_ms = 50;
  double idle_s = 20;
  double load_s = 60;
  int timeout_ms = 1000;
  int controller_poll_ms = 1;
  int scan_timeout_ms = 30000;
  double min_ratio = 0.9;
};

constexpr const char* kUsage =
    "usage: seamhead-modbus-stress [--host H] [--port P] [--unit U] [--clients N] [--period-ms MS]\n"
    "                              [--storm-rate C] [--storm-hold-ms MS] [--idle-s S] [--load-s S]\n"
    "                              [--timeout-ms MS] [--controller-poll-ms MS] [--scan-timeout-ms MS]\n"
    "                              [--min-ratio R]\n"
    "  --host, --port         the head's Modbus TCP server (127.0.0.1:1502)\n"
    "  --unit                 unit id (1)\n"
    "  --clients              poller clients in the load phase (8)\n"
    "  --period-ms            each poller's period (10)\n"
    "  --storm-rate           extra connections per second in the load phase (100; 0: none)\n"
    "  --storm-hold-ms        how long a storm connection waits for a reply or the server's close (50)\n"
    "  --idle-s               idle phase: the controller alone (20)\n"
    "  --load-s               load phase: controller + pollers + storm (60)\n"
    "  --timeout-ms           response timeout of every request (1000)\n"
    "  --controller-poll-ms   controller's status poll period while a scan runs (1)\n"
    "  --scan-timeout-ms      a trigger without a result for this long is a stall (30000)\n"
    "  --min-ratio            load scan rate / idle scan rate must be at least this (0.9)\n";

bool ParseOptions(int argc, char** argv, Options* o) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::fputs(kUsage, stdout);
      std::exit(0);
    }
    if (i + 1 >= argc) {
      std::fprintf(stderr, "modbus-stress: %s needs a value\n", a.c_str());
      return false;
    }
    const char* v = argv[++i];
    char* end = nullptr;
    const double x = std::strtod(v, &end);
    const bool num = end && *end == '\0' && end != v;
    auto integer = [&](int* dst, int lo, int hi) {
      if (!num || x != std::floor(x) || x < lo || x > hi) {
        std::fprintf(stderr, "modbus-stress: %s = '%s' not an integer in %d..%d\n", a.c_str(), v, lo, hi);
        return false;
      }
      *dst = static_cast<int>(x);
      return true;
    };
    auto real = [&](double* dst, double lo, double hi) {
      if (!num || !(x >= lo && x <= hi)) {
        std::fprintf(stderr, "modbus-stress: %s = '%s' not a number in %g..%g\n", a.c_str(), v, lo, hi);
        return false;
      }
      *dst = x;
      return true;
    };
    bool ok;
    if (a == "--host") o->host = v, ok = true;
    else if (a == "--port") ok = integer(&o->port, 1, 65535);
    else if (a == "--unit") ok = integer(&o->unit, 0, 255);
    else if (a == "--clients") ok = integer(&o->clients, 0, 64);
    else if (a == "--period-ms") ok = integer(&o->period_ms, 1, 60000);
    else if (a == "--storm-rate") ok = integer(&o->storm_rate, 0, 5000);
    else if (a == "--storm-hold-ms") ok = integer(&o->storm_hold_ms, 1, 10000);
    else if (a == "--idle-s") ok = real(&o->idle_s, 1, 3600);
    else if (a == "--load-s") ok = real(&o->load_s, 1, 3600);
    else if (a == "--timeout-ms") ok = integer(&o->timeout_ms, 10, 60000);
    else if (a == "--controller-poll-ms") ok = integer(&o->controller_poll_ms, 0, 1000);
    else if (a == "--scan-timeout-ms") ok = integer(&o->scan_timeout_ms, 100, 600000);
    else if (a == "--min-ratio") ok = real(&o->min_ratio, 0, 10);
    else {
      std::fprintf(stderr, "modbus-stress: unknown option '%s'\n%s", a.c_str(), kUsage);
      return false;
    }
    if (!ok) return false;
  }
  return true;
}

// ---------------------------------------------------------------------------------------------------
// Response times: one preallocated array per phase, filled lock-free; each entry is the time in µs
// (low 28 bits) and the request kind (high 4 bits).

enum Kind : int { kStatusRead, kResultRead, kPageRw, kControllerPoll, kControllerWrite, kKinds };
constexpr const char* kKindName[kKinds] = {"poller status 16..47", "poller header+depth 128..159",
                                            "poller page FC23 416/420..537", "controller status poll",
                                            "controller writes (pose, command)"};
constexpr const char* kKindKey[kKinds] = {"status", "result", "page", "ctl_poll", "ctl_write"};

enum Phase : int { kIdle = 0, kLoad = 1, kPhases = 2 };
constexpr const char* kPhaseName[kPhases] = {"idle", "load"};

class Latencies {
 public:
  void Reserve(std::size_t n) { v_.assign(n, 0); }
  void Add(Kind k, std::int64_t us) {
    const std::size_t i = n_.fetch_add(1, std::memory_order_relaxed);
    if (i >= v_.size()) {
      dropped_.fetch_add(1, std::memory_order_relaxed);
      return;
    }
    const std::uint32_t t = static_cast<std::uint32_t>(std::clamp<std::int64_t>(us, 0, (1 << 28) - 1));
    v_[i] = static_cast<std::uint32_t>(k) << 28 | t;
  }
  std::size_t size() const { return std::min(n_.load(), v_.size()); }
  std::uint64_t dropped() const { return dropped_.load(); }
  // Sorted response times (µs) of one kind, or of all kinds (kind < 0). After the threads stopped.
  std::vector<std::uint32_t> Sorted(int kind) const {
    std::vector<std::uint32_t> out;
    const std::size_t n = size();
    out.reserve(n);
    for (std::size_t i = 0; i < n; ++i)
      if (kind < 0 || static_cast<int>(v_[i] >> 28) == kind) out.push_back(v_[i] & ((1u << 28) - 1));
    std::sort(out.begin(), out.end());
    return out;
  }

 private:
  std::vector<std::uint32_t> v_;
  std::atomic<std::size_t> n_{0};
  std::atomic<std::uint64_t> dropped_{0};
};

struct Percentiles {
  std::size_t n = 0;
  double p50 = 0, p99 = 0, max = 0;  // ms
};

Percentiles Summarize(const std::vector<std::uint32_t>& s) {
  Percentiles p;
  p.n = s.size();
  if (s.empty()) return p;
  auto rank = [&](double q) {  // nearest rank
    std::size_t r = static_cast<std::size_t>(std::ceil(q * static_cast<double>(s.size())));
    r = std::clamp<std::size_t>(r, 1, s.size());
    return s[r - 1] / 1000.0;
  };
  p.p50 = rank(0.50);
  p.p99 = rank(0.99);
  p.max = s.back() / 1000.0;
  return p;
}

// ---------------------------------------------------------------------------------------------------
// Shared state.

constexpr std::size_t kMaxIds = 1 << 20;  // scan ids tracked from the first one seen

struct Shared {
  Options opt;
  std::atomic<int> phase{kIdle};
  std::atomic<bool> load_on{false}, stop{false};
  std::atomic<bool> record{false};  // response times recorded (not for the setup and final reads)
  Latencies lat[kPhases];
  mb::WordOrder order = mb::WordOrder::kABCD;
  std::uint32_t base_id = 0;  // ids > base_id are tracked
  std::unique_ptr<std::atomic<std::uint8_t>[]> header_seen;  // [id - base_id - 1]

  // Counters (both phases unless named so).
  std::atomic<std::uint64_t> requests{0}, request_errors{0}, timeouts{0}, reconnects{0}, connect_failures{0};
  std::atomic<std::uint64_t> torn_status_crc{0}, torn_header_crc{0}, torn_depth_crc{0}, torn_header_depth_id{0},
      torn_page_crc{0}, torn_page_index{0};
  std::atomic<std::uint64_t> regressions{0};  // a scan id older than one the same client saw before
  std::atomic<std::uint64_t> bad_page_content{0};  // points > 7, or first_point != 7 * index
  std::atomic<std::uint64_t> page_reads{0}, page_restarts{0}, page_gave_up{0}, page_points{0};
  std::atomic<std::uint64_t> poll_cycles{0}, poll_overruns{0};

  // Controller.
  std::atomic<std::uint64_t> triggers_sent{0}, triggers_accepted{0}, triggers_refused{0}, busy_retries{0},
      results_seen{0}, controller_stalls{0}, faults_seen{0};
  std::atomic<std::uint32_t> last_scan_id{0};
  std::atomic<std::uint64_t> results_in_phase[kPhases] = {};
  std::atomic<std::int64_t> first_result_us[kPhases] = {}, last_result_us[kPhases] = {};
  std::atomic<std::int64_t> cycle_us_sum[kPhases] = {};
  std::atomic<std::uint64_t> max_cycle_us[kPhases] = {};
  std::atomic<std::uint64_t> scan_ms_sum[kPhases] = {}, scan_ms_n[kPhases] = {};  // result.total_ms (head side)

  // Storm.
  std::atomic<std::uint64_t> storm_started{0}, storm_served{0}, storm_refused{0}, storm_held{0},
      storm_no_reply{0}, storm_connect_failed{0}, storm_behind{0};
  std::atomic<int> storm_in_flight_max{0};

  void MarkSeen(std::uint32_t id) {
    if (id <= base_id || id - base_id - 1 >= kMaxIds) return;
    header_seen[id - base_id - 1].store(1, std::memory_order_relaxed);
  }
};

void AtomicMax(std::atomic<std::uint64_t>& a, std::uint64_t v) {
  std::uint64_t cur = a.load();
  while (v > cur && !a.compare_exchange_weak(cur, v)) {
  }
}

// ---------------------------------------------------------------------------------------------------
// One libmodbus client connection with timing, error counting and reconnect.

class Client {
 public:
  Client(Shared& s, const char* name) : s_(s), name_(name) {}
  ~Client() { Close(); }

  // Retries every 100 ms while not stopped, at most `attempts` times (< 0: no limit).
  bool Connect(int attempts = -1) {
    Close();
    for (int n = 0; !s_.stop.load() && (attempts < 0 || n < attempts); ++n) {
      ctx_ = modbus_new_tcp(s_.opt.host.c_str(), s_.opt.port);
      if (!ctx_) {
        std::fprintf(stderr, "modbus-stress: %s: modbus_new_tcp: %s\n", name_, modbus_strerror(errno));
        return false;
      }
      modbus_set_slave(ctx_, s_.opt.unit);
      modbus_set_response_timeout(ctx_, static_cast<std::uint32_t>(s_.opt.timeout_ms / 1000),
                                  static_cast<std::uint32_t>(s_.opt.timeout_ms % 1000) * 1000);
      modbus_set_byte_timeout(ctx_, static_cast<std::uint32_t>(s_.opt.timeout_ms / 1000),
                              static_cast<std::uint32_t>(s_.opt.timeout_ms % 1000) * 1000);
      if (modbus_connect(ctx_) == 0) {
        const int one = 1;
        setsockopt(modbus_get_socket(ctx_), IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
        return true;
      }
      s_.connect_failures.fetch_add(1);
      modbus_free(ctx_);
      ctx_ = nullptr;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    return false;
  }

  void Close() {
    if (!ctx_) return;
    modbus_close(ctx_);
    modbus_free(ctx_);
    ctx_ = nullptr;
  }

  // The request's result (registers or -1 with errno); times it; on a transport error (not a Modbus
  // exception) reconnects so the next request starts on a clean stream.
  template <typename F>
  int Timed(Kind kind, F&& f) {
    if (!ctx_ && !Connect()) return -1;
    const std::int64_t t0 = NowUs();
    const int rc = f(ctx_);
    const int err = errno;
    const std::int64_t t1 = NowUs();
    s_.requests.fetch_add(1, std::memory_order_relaxed);
    if ((rc >= 0 || err >= MODBUS_ENOBASE || err == ETIMEDOUT) && s_.record.load(std::memory_order_relaxed))
      s_.lat[s_.phase.load(std::memory_order_relaxed)].Add(kind, t1 - t0);
    if (rc < 0) {
      s_.request_errors.fetch_add(1, std::memory_order_relaxed);
      if (err == ETIMEDOUT) s_.timeouts.fetch_add(1, std::memory_order_relaxed);
      if (err < MODBUS_ENOBASE || err == EMBBADDATA || err == EMBBADCRC) {  // transport: resync
        if (errors_printed_ < 5) {
          ++errors_printed_;
          std::fprintf(stderr, "modbus-stress: %s: %s (reconnecting)\n", name_, modbus_strerror(err));
        }
        s_.reconnects.fetch_add(1);
        Close();
      }
    }
    errno = err;
    return rc;
  }

  int Read(Kind kind, int address, int n, std::uint16_t* dst) {
    return Timed(kind, [&](modbus_t* c) { return modbus_read_registers(c, address, n, dst); });
  }
  int Write(Kind kind, int address, int n, const std::uint16_t* src) {
    return Timed(kind, [&](modbus_t* c) { return modbus_write_registers(c, address, n, src); });
  }
  int WriteRead(Kind kind, int waddr, int wn, const std::uint16_t* src, int raddr, int rn, std::uint16_t* dst) {
    return Timed(kind, [&](modbus_t* c) { return modbus_write_and_read_registers(c, waddr, wn, src, raddr, rn, dst); });
  }

 private:
  Shared& s_;
  const char* name_;
  modbus_t* ctx_ = nullptr;
  int errors_printed_ = 0;
};

// ---------------------------------------------------------------------------------------------------
// Block checks.

constexpr int kStatusRegs = 32;  // 16..47
constexpr int kResultRegs = 32;  // 128..159: header 128..143 + depth 144..159

bool CrcOk(const std::uint16_t* block, int n) {
  return mb::Crc16Words({block, static_cast<std::size_t>(n - 1)}) == block[n - 1];
}

struct StatusView {
  std::uint16_t word, state, overwritten, last_seq, outcome_seq, outcome_code, outcome_reason, outcome_count;
  std::uint16_t failed, aborted, clients, refused, error_code, word_order;
  std::uint32_t scan_id, completed;
};

StatusView ParseStatus(const std::uint16_t* s, mb::WordOrder o) {
  StatusView v{};
  v.word = s[0];
  v.state = s[1];
  v.error_code = s[2];
  v.overwritten = s[5];
  v.last_seq = s[7];
  v.word_order = s[10];
  v.outcome_seq = s[13];
  v.scan_id = mb::GetU32(s + 14, o);
  v.outcome_code = s[16];
  v.outcome_reason = s[18];
  v.outcome_count = s[19];
  v.completed = mb::GetU32(s + 20, o);
  v.failed = s[22];
  v.aborted = s[23];
  v.clients = s[27];
  v.refused = s[28];
  return v;
}

// Reads and checks the status block; false on a request error or a bad CRC (counted).
bool ReadStatus(Shared& s, Client& c, Kind kind, StatusView* v) {
  std::uint16_t r[kStatusRegs];
  if (c.Read(kind, mb::addr::kStatus, kStatusRegs, r) != kStatusRegs) return false;
  if (!CrcOk(r, kStatusRegs)) {
    s.torn_status_crc.fetch_add(1);
    return false;
  }
  *v = ParseStatus(r, s.order);
  return true;
}

// Reads header + depth in one request; checks both CRCs and that both carry the same scan id. Marks the
// id as seen (its header was read). false on an error or a torn read (counted).
bool ReadResult(Shared& s, Client& c, Kind kind, std::uint32_t* scan_id, std::uint16_t* page_count,
                std::uint16_t* total_ms = nullptr) {
  std::uint16_t r[kResultRegs];
  if (c.Read(kind, mb::addr::kResultHeader, kResultRegs, r) != kResultRegs) return false;
  bool ok = true;
  if (!CrcOk(r, 16)) s.torn_header_crc.fetch_add(1), ok = false;
  if (!CrcOk(r + 16, 16)) s.torn_depth_crc.fetch_add(1), ok = false;
  const std::uint32_t hid = mb::GetU32(r, s.order), did = mb::GetU32(r + 16, s.order);
  if (ok && hid != did) s.torn_header_depth_id.fetch_add(1), ok = false;
  if (!ok) return false;
  s.MarkSeen(hid);
  *scan_id = hid;
  *page_count = r[9];
  if (total_ms) *total_ms = r[10];
  return true;
}

// ---------------------------------------------------------------------------------------------------
// The controller: scans back to back.

void SleepMs(int ms) {
  if (ms > 0) std::this_thread::sleep_for(std::chrono::milliseconds(ms));
  else std::this_thread::yield();
}

void RunController(Shared& s) {
  Client c(s, "controller");
  if (!c.Connect()) return;
  StatusView st{};
  while (!s.stop.load() && !ReadStatus(s, c, kControllerPoll, &st)) SleepMs(10);
  std::uint16_t seq = static_cast<std::uint16_t>(st.last_seq + 1);
  std::uint32_t prev_id = st.scan_id;
  std::uint16_t failed = st.failed, aborted = st.aborted;

  // Pose: x, y, z = 0 mm; quaternion (1, 0, 0, 0).
  std::uint16_t pose[14] = {};
  const float pv[7] = {0, 0, 0, 1, 0, 0, 0};
  for (int k = 0; k < 7; ++k) mb::PutF32(pose + 2 * k, pv[k], s.order);

  while (!s.stop.load()) {
    // Wait for the ready bit (after a result the state is "result ready", ready set).
    if (!(st.word & mb::status_bit::kReady) || (st.word & mb::status_bit::kFault)) {
      if (st.word & mb::status_bit::kFault) {  // acknowledge a fault (counted as a noticed failure)
        s.faults_seen.fetch_add(1);
        const std::uint16_t ack[3] = {3, seq, 0};
        if (c.Write(kControllerWrite, mb::addr::kCommandReg, 3, ack) == 3) ++seq;
      }
      SleepMs(std::max(1, s.opt.controller_poll_ms));
      (void)ReadStatus(s, c, kControllerPoll, &st);
      continue;
    }
    // Trigger: the pose, then code + seq (+ arg).
    if (c.Write(kControllerWrite, mb::addr::kFlangePose, 14, pose) != 14) {
      SleepMs(5);
      continue;
    }
    const std::uint16_t cmd[3] = {1, seq, 0};
    const std::uint16_t outcomes_before = st.outcome_count;
    if (c.Write(kControllerWrite, mb::addr::kCommandReg, 3, cmd) != 3) {
      if (errno == EMBXSBUSY) s.busy_retries.fetch_add(1);
      SleepMs(1);
      (void)ReadStatus(s, c, kControllerPoll, &st);
      continue;  // not run (or a transport error: the same seq again is a repeat, not a second scan)
    }
    s.triggers_sent.fetch_add(1);
    const std::int64_t t_trigger = NowUs();
    bool accepted = false, refused = false;
    for (;;) {
      if (s.stop.load()) return;
      SleepMs(s.opt.controller_poll_ms);
      if (!ReadStatus(s, c, kControllerPoll, &st)) continue;
      if (!accepted && st.outcome_count != outcomes_before && st.outcome_seq == seq && st.outcome_code == 1) {
        if (st.outcome_reason == 0) {
          accepted = true;
          s.triggers_accepted.fetch_add(1);
        } else {
          refused = true;
          s.triggers_refused.fetch_add(1);
          break;
        }
      }
      if (st.scan_id != prev_id && (st.word & mb::status_bit::kReady)) {
        if (!accepted) s.triggers_accepted.fetch_add(1), accepted = true;  // the answer was overtaken
        const std::int64_t t = NowUs();
        std::uint32_t hid = 0;
        std::uint16_t pages = 0, total_ms = 0;
        bool got = false;
        for (int tries = 0; tries < 3 && !got; ++tries) got = ReadResult(s, c, kControllerPoll, &hid, &pages, &total_ms);
        const int ph = s.phase.load();
        if (got && hid == st.scan_id) {
          s.scan_ms_sum[ph].fetch_add(total_ms);
          s.scan_ms_n[ph].fetch_add(1);
        }
        s.results_seen.fetch_add(1);
        if (s.results_in_phase[ph].fetch_add(1) == 0) s.first_result_us[ph].store(t);
        s.last_result_us[ph].store(t);
        s.cycle_us_sum[ph].fetch_add(t - t_trigger);
        AtomicMax(s.max_cycle_us[ph], static_cast<std::uint64_t>(t - t_trigger));
        s.last_scan_id.store(st.scan_id);
        prev_id = st.scan_id;
        break;
      }
      if (st.failed != failed || st.aborted != aborted) break;  // noticed: the head counted it
      if (NowUs() - t_trigger > std::int64_t{s.opt.scan_timeout_ms} * 1000) {
        s.controller_stalls.fetch_add(1);
        std::fprintf(stderr, "modbus-stress: controller: no result %d ms after trigger seq %u (state %u, word 0x%04x)\n",
                     s.opt.scan_timeout_ms, seq, st.state, st.word);
        break;
      }
    }
    failed = st.failed;
    aborted = st.aborted;
    (void)refused;
    ++seq;
  }
}

// ---------------------------------------------------------------------------------------------------
// A poller: status, header + depth, one path page, every period.

std::atomic<int> g_pollers_connected{0};

void RunPoller(Shared& s, int index) {
  char name[32];
  std::snprintf(name, sizeof name, "poller %d", index);
  Client c(s, name);
  if (!c.Connect()) return;
  g_pollers_connected.fetch_add(1);
  const auto period = std::chrono::milliseconds(s.opt.period_ms);
  auto next = Clock::now();
  std::uint32_t newest = 0;  // the newest scan id this client has seen
  unsigned cursor = static_cast<unsigned>(index);
  auto seen = [&](std::uint32_t id) {
    if (id < newest) s.regressions.fetch_add(1);
    newest = std::max(newest, id);
  };
  while (!s.stop.load() && s.load_on.load()) {
    s.poll_cycles.fetch_add(1, std::memory_order_relaxed);
    StatusView st;
    if (ReadStatus(s, c, kStatusRead, &st)) seen(st.scan_id);
    std::uint32_t hid = 0;
    std::uint16_t pages = 0;
    if (ReadResult(s, c, kResultRead, &hid, &pages)) {
      seen(hid);
      std::uint16_t p = pages ? static_cast<std::uint16_t>(cursor++ % pages) : 0;
      bool done = false;
      for (int attempt = 0; attempt < 4 && !done; ++attempt) {
        std::uint16_t r[mb::kPageRegs];
        if (c.WriteRead(kPageRw, mb::addr::kPageIndex, 1, &p, mb::addr::kPathPage, mb::kPageRegs, r) != mb::kPageRegs)
          break;
        s.page_reads.fetch_add(1, std::memory_order_relaxed);
        if (!CrcOk(r, mb::kPageRegs)) {
          s.torn_page_crc.fetch_add(1);
          break;
        }
        if (r[2] != p) {  // FC 23 writes the index and reads the page in one transaction
          s.torn_page_index.fetch_add(1);
          break;
        }
        const std::uint32_t pid = mb::GetU32(r, s.order);
        if (pid != hid) {  // a new result between the header and the page: read both again (docs)
          s.page_restarts.fetch_add(1, std::memory_order_relaxed);
          if (!ReadResult(s, c, kResultRead, &hid, &pages)) break;
          seen(hid);
          if (p >= pages) p = 0;
          continue;
        }
        const std::uint16_t points = r[3];
        if (points > mb::kPointsPerPage || (points > 0 && r[4] != p * mb::kPointsPerPage))
          s.bad_page_content.fetch_add(1);
        s.page_points.fetch_add(points, std::memory_order_relaxed);
        done = true;
      }
      if (!done) s.page_gave_up.fetch_add(1, std::memory_order_relaxed);
    }
    next += period;
    const auto now = Clock::now();
    if (next < now) {
      s.poll_overruns.fetch_add(1, std::memory_order_relaxed);
      next = now;
    }
    std::this_thread::sleep_until(next);
  }
}

// ---------------------------------------------------------------------------------------------------
// The storm: connections beyond the cap, non-blocking, many in flight.

void RunStorm(Shared& s) {
  if (s.opt.storm_rate <= 0) return;
  // Let the pollers take their slots first (at most 3 s).
  const std::int64_t wait_until = NowUs() + 3000000;
  while (!s.stop.load() && g_pollers_connected.load() < s.opt.clients && NowUs() < wait_until) SleepMs(5);
  sockaddr_in sa{};
  sa.sin_family = AF_INET;
  sa.sin_port = htons(static_cast<std::uint16_t>(s.opt.port));
  if (inet_pton(AF_INET, s.opt.host.c_str(), &sa.sin_addr) != 1) {
    std::fprintf(stderr, "modbus-stress: storm: --host %s is not an IPv4 address; no storm\n", s.opt.host.c_str());
    return;
  }
  struct Conn {
    int fd = -1;
    bool connected = false, request = false;
    std::int64_t deadline = 0;
  };
  constexpr int kMaxConns = 1024;
  std::vector<Conn> conns(kMaxConns);
  std::vector<pollfd> pfd(kMaxConns);
  std::vector<int> which(kMaxConns);
  const std::int64_t interval = 1000000 / s.opt.storm_rate;
  const std::int64_t hold = std::int64_t{s.opt.storm_hold_ms} * 1000;
  std::int64_t next = NowUs();
  std::uint64_t k = 0;
  std::uint16_t tid = 0;
  auto finish = [&](Conn& c, std::atomic<std::uint64_t>& counter) {
    counter.fetch_add(1);
    close(c.fd);
    c = Conn{};
  };
  while (!s.stop.load() && s.load_on.load()) {
    std::int64_t now = NowUs();
    if (now - next > 1000000) {  // more than a second behind: skip ahead, counted
      s.storm_behind.fetch_add(static_cast<std::uint64_t>((now - next) / interval));
      next = now;
    }
    while (now >= next) {
      next += interval;
      int slot = -1;
      for (int i = 0; i < kMaxConns; ++i)
        if (conns[i].fd < 0) {
          slot = i;
          break;
        }
      if (slot < 0) {
        s.storm_behind.fetch_add(1);
        continue;
      }
      const int fd = socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
      if (fd < 0) {
        s.storm_connect_failed.fetch_add(1);
        continue;
      }
      s.storm_started.fetch_add(1);
      Conn& c = conns[slot];
      c.fd = fd;
      c.request = (k++ % 2) == 0;  // even: one read request; odd: nothing at all
      c.deadline = now + hold;
      const int rc = connect(fd, reinterpret_cast<sockaddr*>(&sa), sizeof sa);
      if (rc != 0 && errno != EINPROGRESS) finish(c, s.storm_connect_failed);
    }
    int n = 0, in_flight = 0;
    std::int64_t wake = next;
    for (int i = 0; i < kMaxConns; ++i) {
      if (conns[i].fd < 0) continue;
      ++in_flight;
      pfd[n] = {conns[i].fd, static_cast<short>(conns[i].connected ? POLLIN : POLLOUT), 0};
      which[n++] = i;
      wake = std::min(wake, conns[i].deadline);
    }
    if (in_flight > s.storm_in_flight_max.load()) s.storm_in_flight_max.store(in_flight);
    const int timeout = static_cast<int>(std::max<std::int64_t>(0, (wake - NowUs() + 999) / 1000));
    const int ready = poll(pfd.data(), static_cast<nfds_t>(n), timeout);
    now = NowUs();
    for (int j = 0; j < n && ready > 0; ++j) {
      if (!pfd[j].revents) continue;
      Conn& c = conns[which[j]];
      if (!c.connected) {
        int err = 0;
        socklen_t len = sizeof err;
        getsockopt(c.fd, SOL_SOCKET, SO_ERROR, &err, &len);
        if (err != 0) {
          finish(c, s.storm_connect_failed);
          continue;
        }
        c.connected = true;
        if (c.request) {  // FC 03, status.word (address 16), 1 register
          ++tid;
          const std::uint8_t req[12] = {static_cast<std::uint8_t>(tid >> 8), static_cast<std::uint8_t>(tid), 0, 0, 0, 6,
                                        static_cast<std::uint8_t>(s.opt.unit), 3, 0, 16, 0, 1};
          if (send(c.fd, req, sizeof req, MSG_NOSIGNAL) != static_cast<ssize_t>(sizeof req)) finish(c, s.storm_refused);
        }
        continue;
      }
      std::uint8_t buf[64];
      const ssize_t got = recv(c.fd, buf, sizeof buf, 0);
      if (got > 0) finish(c, s.storm_served);
      else if (got == 0 || errno == ECONNRESET || errno == EPIPE) finish(c, s.storm_refused);
      else if (errno != EAGAIN && errno != EINTR) finish(c, s.storm_refused);
    }
    for (Conn& c : conns) {
      if (c.fd < 0 || now < c.deadline) continue;
      if (!c.connected) finish(c, s.storm_connect_failed);
      else if (c.request) finish(c, s.storm_no_reply);
      else finish(c, s.storm_held);  // silent and still open: it holds a slot until this close
    }
  }
  for (Conn& c : conns)
    if (c.fd >= 0) close(c.fd);
}

// ---------------------------------------------------------------------------------------------------

double Rate(const Shared& s, int ph) {
  const std::uint64_t n = s.results_in_phase[ph].load();
  if (n < 2) return 0;
  const double span = static_cast<double>(s.last_result_us[ph].load() - s.first_result_us[ph].load()) / 1e6;
  return span > 0 ? static_cast<double>(n - 1) / span : 0;
}

std::uint64_t Torn(const Shared& s) {
  return s.torn_status_crc.load() + s.torn_header_crc.load() + s.torn_depth_crc.load() +
         s.torn_header_depth_id.load() + s.torn_page_crc.load() + s.torn_page_index.load();
}

void Progress(const Shared& s, const char* phase, double t, double total) {
  std::printf(
      "[stress] %s %3.0f/%.0f s: scans %" PRIu64 " (%.2f/s), requests %" PRIu64 ", errors %" PRIu64 ", torn %" PRIu64
      ", page restarts %" PRIu64 ", storm %" PRIu64 " started / %" PRIu64 " refused / %" PRIu64 " served / %" PRIu64
      " held\n",
      phase, t, total, s.results_seen.load(), Rate(s, s.phase.load()), s.requests.load(), s.request_errors.load(),
      Torn(s), s.page_restarts.load(), s.storm_started.load(), s.storm_refused.load(), s.storm_served.load(),
      s.storm_held.load());
  std::fflush(stdout);
}

void RunPhase(const Shared& s, const char* name, double seconds) {
  const std::int64_t t0 = NowUs(), end = t0 + static_cast<std::int64_t>(seconds * 1e6);
  std::int64_t next_report = t0 + 10000000;
  for (;;) {
    const std::int64_t now = NowUs();
    if (now >= end) break;
    if (now >= next_report) {
      Progress(s, name, static_cast<double>(now - t0) / 1e6, seconds);
      next_report += 10000000;
    }
    std::this_thread::sleep_for(std::chrono::microseconds(std::min<std::int64_t>(end, next_report) - now));
  }
  Progress(s, name, seconds, seconds);
}

}  // namespace

int main(int argc, char** argv) {
  signal(SIGPIPE, SIG_IGN);
  auto shared = std::make_unique<Shared>();
  Shared& s = *shared;
  if (!ParseOptions(argc, argv, &s.opt)) return 2;
  const Options& o = s.opt;

  // Setup: identity and the starting counters.
  Client setup(s, "setup");
  if (!setup.Connect(50)) {
    std::fprintf(stderr, "modbus-stress: cannot connect to %s:%d\n", o.host.c_str(), o.port);
    return 2;
  }
  std::uint16_t id[8];
  if (setup.Read(kControllerPoll, 0, 8, id) != 8) {
    std::fprintf(stderr, "modbus-stress: %s:%d: reading the identity failed: %s\n", o.host.c_str(), o.port,
                 modbus_strerror(errno));
    return 2;
  }
  if (id[0] != mb::kVendorId || id[4] != mb::kMapVersion) {
    std::fprintf(stderr, "modbus-stress: vendor id 0x%04x map version %u; expected 0x%04x, %u\n", id[0], id[4],
                 mb::kVendorId, mb::kMapVersion);
    return 2;
  }
  std::uint16_t raw[kStatusRegs];
  if (setup.Read(kControllerPoll, mb::addr::kStatus, kStatusRegs, raw) != kStatusRegs || !CrcOk(raw, kStatusRegs)) {
    std::fprintf(stderr, "modbus-stress: reading the status block failed\n");
    return 2;
  }
  s.order = raw[10] == 1 ? mb::WordOrder::kCDAB : mb::WordOrder::kABCD;
  const StatusView st0 = ParseStatus(raw, s.order);
  if (!(st0.word & mb::status_bit::kModbusControl)) {
    std::fprintf(stderr, "modbus-stress: Modbus does not hold control (status word 0x%04x): no triggers possible\n",
                 st0.word);
    return 2;
  }
  setup.Close();
  s.base_id = st0.scan_id;
  s.header_seen.reset(new std::atomic<std::uint8_t>[kMaxIds]);
  for (std::size_t i = 0; i < kMaxIds; ++i) s.header_seen[i].store(0);
  const double ctl_rate = 1000.0 / std::max(1, o.controller_poll_ms) + 500;
  s.lat[kIdle].Reserve(static_cast<std::size_t>(ctl_rate * o.idle_s * 1.5) + 10000);
  s.lat[kLoad].Reserve(
      static_cast<std::size_t>((o.clients * 4 * 1000.0 / o.period_ms + ctl_rate) * o.load_s * 1.5) + 10000);

  std::printf(
      "[stress] %s:%d, map version %u, word order %s; start: scan id %u, %u scans completed, %u overwritten\n"
      "[stress] idle %.0f s (controller only), then load %.0f s: %d pollers every %d ms + storm %d conn/s\n",
      o.host.c_str(), o.port, id[4], s.order == mb::WordOrder::kABCD ? "ABCD" : "CDAB", st0.scan_id, st0.completed,
      st0.overwritten, o.idle_s, o.load_s, o.clients, o.period_ms, o.storm_rate);
  std::fflush(stdout);

  s.record.store(true);
  std::thread controller([&] { RunController(s); });
  RunPhase(s, "idle", o.idle_s);

  s.phase.store(kLoad);
  s.load_on.store(true);
  std::vector<std::thread> pollers;
  for (int i = 0; i < o.clients; ++i) pollers.emplace_back([&s, i] { RunPoller(s, i); });
  std::thread storm([&] { RunStorm(s); });
  RunPhase(s, "load", o.load_s);

  s.load_on.store(false);
  s.stop.store(true);
  for (std::thread& t : pollers) t.join();
  storm.join();
  controller.join();
  s.record.store(false);

  // End: let a scan in flight finish, read its header, take the final counters.
  Client fin(s, "final");
  s.stop.store(false);  // Client::Connect retries only while not stopped
  StatusView st1{};
  bool have_final = false;
  if (fin.Connect(100)) {
    const std::int64_t until = NowUs() + std::int64_t{o.scan_timeout_ms} * 1000;
    while (NowUs() < until) {
      if (ReadStatus(s, fin, kControllerPoll, &st1) && (st1.word & mb::status_bit::kReady)) {
        have_final = true;
        break;
      }
      SleepMs(20);
    }
    std::uint32_t hid;
    std::uint16_t pages;
    if (have_final && ReadResult(s, fin, kControllerPoll, &hid, &pages)) have_final = ReadStatus(s, fin, kControllerPoll, &st1);
  }
  s.stop.store(true);
  if (!have_final) {
    std::fprintf(stderr, "modbus-stress: the final status could not be read (head not ready)\n");
    return 2;
  }

  // Lost results.
  const std::uint32_t last_id = st1.scan_id;
  std::uint64_t lost = 0;
  for (std::uint32_t i = s.base_id + 1; i <= last_id && i - s.base_id - 1 < kMaxIds; ++i)
    if (!s.header_seen[i - s.base_id - 1].load()) ++lost;
  const std::uint64_t d_over = static_cast<std::uint16_t>(st1.overwritten - st0.overwritten);
  const std::uint64_t d_failed = static_cast<std::uint16_t>(st1.failed - st0.failed);
  const std::uint64_t d_aborted = static_cast<std::uint16_t>(st1.aborted - st0.aborted);
  const std::uint64_t d_completed = st1.completed - st0.completed;
  const std::uint64_t d_refused = static_cast<std::uint16_t>(st1.refused - st0.refused);
  const std::uint64_t noticed = d_over + d_failed + d_aborted;
  const std::uint64_t stalls = s.controller_stalls.load();
  const std::uint64_t unnoticed = (lost > noticed ? lost - noticed : 0) + stalls;
  const std::uint64_t torn = Torn(s);
  const std::uint64_t consistency = s.regressions.load() + s.bad_page_content.load();

  const double idle_rate = Rate(s, kIdle), load_rate = Rate(s, kLoad);
  const double ratio = idle_rate > 0 ? load_rate / idle_rate : 0;
  Percentiles all[kPhases], kind[kPhases][kKinds];
  for (int ph = 0; ph < kPhases; ++ph) {
    all[ph] = Summarize(s.lat[ph].Sorted(-1));
    for (int k = 0; k < kKinds; ++k) kind[ph][k] = Summarize(s.lat[ph].Sorted(k));
  }
  Percentiles pollers_load;
  {
    std::vector<std::uint32_t> v;
    for (int k : {kStatusRead, kResultRead, kPageRw}) {
      std::vector<std::uint32_t> part = s.lat[kLoad].Sorted(k);
      v.insert(v.end(), part.begin(), part.end());
    }
    std::sort(v.begin(), v.end());
    pollers_load = Summarize(v);
  }
  auto mean_scan_ms = [&](int ph) {
    const std::uint64_t n = s.scan_ms_n[ph].load();
    return n ? static_cast<double>(s.scan_ms_sum[ph].load()) / static_cast<double>(n) : 0.0;
  };
  auto mean_cycle = [&](int ph) {
    const std::uint64_t n = s.results_in_phase[ph].load();
    return n ? static_cast<double>(s.cycle_us_sum[ph].load()) / 1000.0 / static_cast<double>(n) : 0.0;
  };

  const bool ok_torn = torn == 0 && consistency == 0;
  const bool ok_lost = unnoticed == 0;
  const bool ok_rate = idle_rate > 0 && load_rate >= o.min_ratio * idle_rate;
  const bool pass = ok_torn && ok_lost && ok_rate;

  std::printf("\n==== Modbus TCP stress summary ====\n");
  std::printf("setup            %d pollers every %d ms, storm %d conn/s (hold %d ms), idle %.0f s, load %.0f s\n",
              o.clients, o.period_ms, o.storm_rate, o.storm_hold_ms, o.idle_s, o.load_s);
  std::printf("scan rate        idle %.3f/s (%" PRIu64 " results, mean cycle %.1f ms)  load %.3f/s (%" PRIu64
              " results, mean cycle %.1f ms, max %.1f ms)  ratio %.3f  [%s, >= %.2f]\n",
              idle_rate, s.results_in_phase[kIdle].load(), mean_cycle(kIdle), load_rate, s.results_in_phase[kLoad].load(),
              mean_cycle(kLoad), s.max_cycle_us[kLoad].load() / 1000.0, ratio, ok_rate ? "ok" : "FAIL", o.min_ratio);
  std::printf("scan time        result.total_ms (head side) mean: idle %.1f ms, load %.1f ms\n", mean_scan_ms(kIdle),
              mean_scan_ms(kLoad));
  std::printf("torn reads       %" PRIu64 "  [%s] (status crc %" PRIu64 ", header crc %" PRIu64 ", depth crc %" PRIu64
              ", header/depth id %" PRIu64 ", page crc %" PRIu64 ", page index %" PRIu64 ")\n",
              torn, ok_torn ? "ok" : "FAIL", s.torn_status_crc.load(), s.torn_header_crc.load(), s.torn_depth_crc.load(),
              s.torn_header_depth_id.load(), s.torn_page_crc.load(), s.torn_page_index.load());
  std::printf("consistency      scan id regressions %" PRIu64 ", bad page content %" PRIu64
              "; page reads %" PRIu64 ", restarts (new result between header and page) %" PRIu64
              ", given up %" PRIu64 ", points read %" PRIu64 "\n",
              s.regressions.load(), s.bad_page_content.load(), s.page_reads.load(), s.page_restarts.load(),
              s.page_gave_up.load(), s.page_points.load());
  std::printf("results          scan ids %u..%u: %" PRIu64 " published (head), %" PRIu64
              " seen by the controller; triggers sent %" PRIu64 ", accepted %" PRIu64 ", refused %" PRIu64
              ", busy retries %" PRIu64 ", faults %" PRIu64 "\n",
              s.base_id + 1, last_id, d_completed, s.results_seen.load(), s.triggers_sent.load(),
              s.triggers_accepted.load(), s.triggers_refused.load(), s.busy_retries.load(), s.faults_seen.load());
  std::printf("lost results     %" PRIu64 " never read; noticed %" PRIu64 " (overwritten %" PRIu64 ", failed %" PRIu64
              ", aborted %" PRIu64 "); unnoticed %" PRIu64 " (incl. %" PRIu64 " controller stalls)  [%s]\n",
              lost, noticed, d_over, d_failed, d_aborted, unnoticed, stalls, ok_lost ? "ok" : "FAIL");
  for (int ph = 0; ph < kPhases; ++ph) {
    std::printf("response (%s)   all %zu requests: p50 %.3f ms, p99 %.3f ms, max %.3f ms\n", kPhaseName[ph], all[ph].n,
                all[ph].p50, all[ph].p99, all[ph].max);
    for (int k = 0; k < kKinds; ++k)
      if (kind[ph][k].n)
        std::printf("                   %-34s %7zu: p50 %.3f, p99 %.3f, max %.3f ms\n", kKindName[k], kind[ph][k].n,
                    kind[ph][k].p50, kind[ph][k].p99, kind[ph][k].max);
  }
  std::printf("requests         %" PRIu64 " in all, %" PRIu64 " errors (%" PRIu64 " timeouts), %" PRIu64
              " reconnects, %" PRIu64 " connect failures; poll cycles %" PRIu64 ", overruns %" PRIu64
              "; latency entries dropped %" PRIu64 "\n",
              s.requests.load(), s.request_errors.load(), s.timeouts.load(), s.reconnects.load(),
              s.connect_failures.load(), s.poll_cycles.load(), s.poll_overruns.load(),
              s.lat[kIdle].dropped() + s.lat[kLoad].dropped());
  std::printf("storm            %" PRIu64 " connections: refused %" PRIu64 ", served %" PRIu64 ", held (silent, open) %" PRIu64
              ", no reply %" PRIu64 ", connect failed %" PRIu64 ", behind %" PRIu64 ", max in flight %d; head counted %" PRIu64
              " refused\n",
              s.storm_started.load(), s.storm_refused.load(), s.storm_served.load(), s.storm_held.load(),
              s.storm_no_reply.load(), s.storm_connect_failed.load(), s.storm_behind.load(), s.storm_in_flight_max.load(),
              d_refused);
  std::printf("verdict          %s\n", pass ? "PASS" : "FAIL");

  std::printf(
      "{\"tool\":\"seamhead-modbus-stress\",\"pass\":%s,\"clients\":%d,\"period_ms\":%d,\"storm_rate\":%d,"
      "\"idle_s\":%.1f,\"load_s\":%.1f,\"idle_scan_rate\":%.4f,\"load_scan_rate\":%.4f,\"ratio\":%.4f,"
      "\"idle_results\":%" PRIu64 ",\"load_results\":%" PRIu64 ",\"idle_scan_ms\":%.1f,\"load_scan_ms\":%.1f,"
      "\"torn\":%" PRIu64 ",\"consistency_errors\":%" PRIu64
      ",\"page_restarts\":%" PRIu64 ",\"lost\":%" PRIu64 ",\"lost_noticed\":%" PRIu64 ",\"lost_unnoticed\":%" PRIu64
      ",\"overwritten\":%" PRIu64 ",\"scans_failed\":%" PRIu64 ",\"scans_aborted\":%" PRIu64 ",\"controller_stalls\":%" PRIu64
      ",\"published\":%" PRIu64 ",\"requests\":%" PRIu64 ",\"request_errors\":%" PRIu64 ",\"timeouts\":%" PRIu64,
      pass ? "true" : "false", o.clients, o.period_ms, o.storm_rate, o.idle_s, o.load_s, idle_rate, load_rate, ratio,
      s.results_in_phase[kIdle].load(), s.results_in_phase[kLoad].load(), mean_scan_ms(kIdle), mean_scan_ms(kLoad),
      torn, consistency, s.page_restarts.load(), lost, noticed, unnoticed, d_over, d_failed, d_aborted, stalls, d_completed, s.requests.load(), s.request_errors.load(),
      s.timeouts.load());
  for (int ph = 0; ph < kPhases; ++ph) {
    std::printf(",\"%s_p50_ms\":%.3f,\"%s_p99_ms\":%.3f,\"%s_max_ms\":%.3f", kPhaseName[ph], all[ph].p50, kPhaseName[ph],
                all[ph].p99, kPhaseName[ph], all[ph].max);
    for (int k = 0; k < kKinds; ++k)
      if (kind[ph][k].n)
        std::printf(",\"%s_%s_p99_ms\":%.3f", kPhaseName[ph], kKindKey[k], kind[ph][k].p99);
  }
  std::printf(",\"load_pollers_p50_ms\":%.3f,\"load_pollers_p99_ms\":%.3f,\"load_pollers_max_ms\":%.3f",
              pollers_load.p50, pollers_load.p99, pollers_load.max);
  std::printf(",\"storm_started\":%" PRIu64 ",\"storm_refused\":%" PRIu64 ",\"storm_served\":%" PRIu64
              ",\"storm_held\":%" PRIu64 ",\"storm_no_reply\":%" PRIu64 ",\"storm_connect_failed\":%" PRIu64
              ",\"head_refused\":%" PRIu64 "}\n",
              s.storm_started.load(), s.storm_refused.load(), s.storm_served.load(), s.storm_held.load(),
              s.storm_no_reply.load(), s.storm_connect_failed.load(), d_refused);
  std::fflush(stdout);
  return pass ? 0 : 1;
}
