#include "comms/modbus_tcp.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/resource.h>
#include <sys/select.h>
#include <sys/socket.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <condition_variable>
#include <cstring>

#include "algo/core/thread_role.h"
#include "comms/modbus_adu.h"

namespace seamhead::comms {

struct ModbusTcpServer::Slot {
  modbus_t* ctx = nullptr;
  modbus_mapping_t* scratch = nullptr;  // what modbus_reply reads the answer of a read from
  std::mutex mu;
  std::condition_variable cv;
  int fd = -1;           // the connection being served, -1: free
  bool assigned = false;  // fd handed over, not yet picked up
  std::thread thread;
};

namespace {

void SetMs(modbus_t* ctx, int (*set)(modbus_t*, std::uint32_t, std::uint32_t), int ms) {
  set(ctx, static_cast<std::uint32_t>(ms / 1000), static_cast<std::uint32_t>(ms % 1000) * 1000);
}

// Reads exactly n bytes within timeout_ms per chunk; false on timeout, EOF or error.
bool ReadExactly(int fd, std::uint8_t* dst, int n, int timeout_ms) {
  while (n > 0) {
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, timeout_ms) <= 0) return false;
    const ssize_t got = recv(fd, dst, static_cast<std::size_t>(n), 0);
    if (got <= 0) return false;
    dst += got;
    n -= static_cast<int>(got);
  }
  return true;
}

// Lowers the calling thread's priority (Linux: nice is per thread).
void NiceThisThread(int nice) {
  if (nice > 0) (void)setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), nice);
}

bool ParseNet(const std::string& text, std::uint32_t* address, std::uint32_t* mask) {
  const std::size_t slash = text.find('/');
  const std::string host = text.substr(0, slash);
  in_addr a{};
  if (inet_pton(AF_INET, host.c_str(), &a) != 1) return false;
  int bits = 32;
  if (slash != std::string::npos) {
    char* end = nullptr;
    const long b = std::strtol(text.c_str() + slash + 1, &end, 10);
    if (*end != '\0' || b < 0 || b > 32 || end == text.c_str() + slash + 1) return false;
    bits = static_cast<int>(b);
  }
  *mask = bits == 0 ? 0u : ~0u << (32 - bits);
  *address = ntohl(a.s_addr) & *mask;
  return true;
}

}  // namespace

ModbusTcpServer::ModbusTcpServer(ModbusServer& map, const ModbusTcpConfig& config) : map_(map), config_(config) {}

ModbusTcpServer::~ModbusTcpServer() { Stop(); }

Status ModbusTcpServer::Start() {
  if (config_.max_clients < 1 || config_.max_clients > 64)
    return Status::Error(Code::kOutOfRange, "modbus.max_clients = %d not in 1..64", config_.max_clients);
  if (config_.port < 0 || config_.port > 65535)
    return Status::Error(Code::kOutOfRange, "modbus.port = %d not in 0..65535", config_.port);
  if (config_.thread_nice < 0 || config_.thread_nice > 19)
    return Status::Error(Code::kOutOfRange, "modbus.thread_nice = %d not in 0..19", config_.thread_nice);
  if (config_.byte_timeout_ms < 1 || config_.idle_timeout_ms < 0)
    return Status::Error(Code::kOutOfRange, "modbus: byte_timeout_ms must be >= 1 and idle_timeout_ms >= 0");
  for (const std::string& a : config_.allow) {
    Net n{};
    if (!ParseNet(a, &n.address, &n.mask))
      return Status::Error(Code::kInvalidArgument, "modbus.allow: '%s' is not an IPv4 address or a.b.c.d/n", a.c_str());
    allow_.push_back(n);
  }
  modbus_t* lctx = modbus_new_tcp(config_.bind.c_str(), config_.port);
  if (!lctx) return Status::Error(Code::kInvalidArgument, "modbus: bind address '%s': %s", config_.bind.c_str(), modbus_strerror(errno));
  listen_ctx_ = lctx;
  listen_fd_ = modbus_tcp_listen(lctx, 16);
  if (listen_fd_ < 0)
    return Status::Error(Code::kUnavailable, "modbus: listen on %s:%d: %s", config_.bind.c_str(), config_.port,
                         modbus_strerror(errno));
  fcntl(listen_fd_, F_SETFD, FD_CLOEXEC);
  sockaddr_in sa{};
  socklen_t len = sizeof sa;
  getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&sa), &len);
  port_ = ntohs(sa.sin_port);
  if (pipe2(wake_, O_CLOEXEC) != 0) return Status::Error(Code::kUnavailable, "modbus: pipe: %s", std::strerror(errno));

  for (int i = 0; i < config_.max_clients; ++i) {
    auto slot = std::make_unique<Slot>();
    slot->ctx = modbus_new_tcp("127.0.0.1", 502);  // address unused: the socket is set per connection
    slot->scratch = modbus_mapping_new_start_address(0, 0, 0, 0, 0, addr::kEnd, 0, addr::kEnd);
    if (!slot->ctx || !slot->scratch) return Status::Error(Code::kResourceExhausted, "modbus: slot %d: out of memory", i);
    SetMs(slot->ctx, modbus_set_byte_timeout, config_.byte_timeout_ms);
    SetMs(slot->ctx, modbus_set_indication_timeout, config_.idle_timeout_ms);
    SetMs(slot->ctx, modbus_set_response_timeout, 1);  // libmodbus's own error path sleeps this long
    slots_.push_back(std::move(slot));
  }
  for (auto& s : slots_) {
    Slot* slot = s.get();
    slot->thread = std::thread([this, slot] { Serve(*slot); });
  }
  acceptor_ = std::thread([this] { AcceptLoop(); });
  return Status::Ok();
}

void ModbusTcpServer::Stop() {
  if (stop_.exchange(true)) return;
  if (wake_[1] >= 0) {
    const char c = 'x';
    (void)!write(wake_[1], &c, 1);
  }
  if (acceptor_.joinable()) acceptor_.join();
  for (auto& s : slots_) {
    {
      std::lock_guard lock(s->mu);
      if (s->fd >= 0) shutdown(s->fd, SHUT_RDWR);  // wakes its modbus_receive
    }
    s->cv.notify_all();
  }
  for (auto& s : slots_) {
    if (s->thread.joinable()) s->thread.join();
    if (s->ctx) modbus_free(s->ctx);
    if (s->scratch) modbus_mapping_free(s->scratch);
  }
  slots_.clear();
  if (listen_fd_ >= 0) close(listen_fd_);
  if (listen_ctx_) modbus_free(static_cast<modbus_t*>(listen_ctx_));
  for (int& fd : wake_)
    if (fd >= 0) close(fd), fd = -1;
  listen_fd_ = -1;
  listen_ctx_ = nullptr;
}

ModbusTcpCounters ModbusTcpServer::counters() const {
  std::lock_guard lock(mu_);
  return counters_;
}

bool ModbusTcpServer::Allowed(std::uint32_t address) const {
  if (allow_.empty()) return true;
  for (const Net& n : allow_)
    if ((address & n.mask) == n.address) return true;
  return false;
}

void ModbusTcpServer::AcceptLoop() {
  SetCurrentThreadRole(ThreadRole::kService);
  NiceThisThread(config_.thread_nice);
  while (!stop_.load()) {
    pollfd p[2] = {{listen_fd_, POLLIN, 0}, {wake_[0], POLLIN, 0}};
    if (poll(p, 2, 1000) <= 0) continue;
    if (p[1].revents) break;
    sockaddr_in peer{};
    socklen_t len = sizeof peer;
    const int fd = accept4(listen_fd_, reinterpret_cast<sockaddr*>(&peer), &len, SOCK_CLOEXEC);
    if (fd < 0) continue;
    std::uint32_t* refused = nullptr;
    Slot* free_slot = nullptr;
    if (fd >= FD_SETSIZE) {
      refused = &counters_.refused_fd;
    } else if (!Allowed(ntohl(peer.sin_addr.s_addr))) {
      refused = &counters_.refused_address;
    } else {
      for (auto& s : slots_) {
        std::lock_guard lock(s->mu);
        if (s->fd < 0) {
          s->fd = fd;
          s->assigned = true;
          free_slot = s.get();
          break;
        }
      }
      if (!free_slot) refused = &counters_.refused_cap;
    }
    if (refused) {
      close(fd);
      std::lock_guard lock(mu_);
      ++*refused;
      continue;
    }
    const int one = 1;
    setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    {
      std::lock_guard lock(mu_);
      ++counters_.accepted;
      ++counters_.clients;
    }
    free_slot->cv.notify_one();
  }
}

void ModbusTcpServer::Serve(Slot& slot) {
  SetCurrentThreadRole(ThreadRole::kService);
  NiceThisThread(config_.thread_nice);
  std::array<std::uint8_t, MODBUS_TCP_MAX_ADU_LENGTH + 8> buf{};
  std::array<std::uint16_t, kMaxWriteQuantity> values{};
  std::array<std::uint16_t, kMaxReadQuantity> regs{};
  for (;;) {
    int fd;
    {
      std::unique_lock lock(slot.mu);
      slot.cv.wait(lock, [&] { return slot.assigned || stop_.load(); });
      if (stop_.load() && !slot.assigned) return;
      slot.assigned = false;
      fd = slot.fd;
    }
    modbus_set_socket(slot.ctx, fd);
    bool timed_out = false, malformed = false;
    while (!stop_.load()) {
      const int rc = modbus_receive(slot.ctx, buf.data());
      if (rc == 0) continue;  // libmodbus ignored it
      if (rc < 0) {
        timed_out = errno == ETIMEDOUT;
        break;
      }
      MbapHeader h;
      int total = 0;
      const Framing f = FrameAdu({buf.data(), static_cast<std::size_t>(rc)}, &h, &total);
      if (f == Framing::kMalformed || total > static_cast<int>(buf.size()) || total < rc) {
        malformed = true;
        break;
      }
      if (total > rc && !ReadExactly(fd, buf.data() + rc, total - rc, config_.byte_timeout_ms)) {
        timed_out = true;
        break;
      }
      DecodedRequest d;
      if (!DecodeRequest({buf.data(), static_cast<std::size_t>(total)}, values, &d)) {
        malformed = true;
        break;
      }
      Exception ex = d.exception;
      bool respond = true;
      if (ex != Exception::kNone) {
        respond = CheckRequest(map_.config(), d.request).respond;  // another unit id gets no answer
      } else {
        const Response r = map_.Handle(d.request, regs);
        respond = r.respond;
        ex = r.exception;
        if (r.ok() && r.read_count > 0) {
          std::uint16_t* tab = d.request.function == 4 ? slot.scratch->tab_input_registers : slot.scratch->tab_registers;
          std::memcpy(tab + d.request.address, regs.data(), sizeof(std::uint16_t) * r.read_count);
        }
      }
      int sent;
      if (!respond) {
        std::lock_guard lock(mu_);
        ++counters_.ignored;
        continue;
      } else if (ex != Exception::kNone) {
        sent = modbus_reply_exception(slot.ctx, buf.data(), static_cast<unsigned>(ex));
      } else {
        sent = modbus_reply(slot.ctx, buf.data(), rc, slot.scratch);
      }
      {
        std::lock_guard lock(mu_);
        ++counters_.requests;
        if (ex != Exception::kNone) ++counters_.exceptions;
      }
      if (sent < 0) break;
    }
    {
      std::lock_guard lock(slot.mu);
      close(fd);
      slot.fd = -1;
    }
    std::lock_guard lock(mu_);
    --counters_.clients;
    if (timed_out) ++counters_.timeouts;
    if (malformed) ++counters_.malformed;
  }
}

}  // namespace seamhead::comms
