// The Modbus TCP transport of the head: libmodbus listens, frames requests (modbus_receive) and sends
// replies (modbus_reply, modbus_reply_exception); everything a request means is decided by the pure
// code (modbus_adu: decoding and its exceptions; modbus_map: checks, registers, commands).
//
// One worker thread per connection slot (max_clients, created at Start): a client that goes silent or
// trickles bytes holds only its own slot, until its idle or byte timeout closes it. Connections past
// the cap, from addresses not on the allow-list, or on a file descriptor libmodbus cannot select() on
// (>= FD_SETSIZE: libmodbus 3.1.6 would abort the process) are accepted and closed at once, and counted.
// Bad requests are answered with their exception directly (never through libmodbus's own exception
// path, which sleeps for the response timeout); bytes a request declares beyond what libmodbus framed
// are drained, so the stream stays in step; a malformed MBAP header (protocol id not 0, impossible
// length) closes the connection.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "algo/core/status.h"
#include "comms/modbus_map.h"

namespace seamhead::comms {

struct ModbusTcpConfig {
  std::string bind = "0.0.0.0";  // IPv4 address to listen on
  int port = 502;                // 0: any free port (see ModbusTcpServer::port())
  int max_clients = 8;           // connection slots (1..64)
  int idle_timeout_ms = 60000;   // a connection that sends nothing for this long is closed (0: never)
  int byte_timeout_ms = 500;     // a request whose next byte takes longer is dropped with its connection
  // Client addresses allowed to connect (IPv4 "a.b.c.d" or "a.b.c.d/n"); empty: any.
  std::vector<std::string> allow;
  // Nice value of the server's threads (0..19): above the scan threads' so that answering clients takes
  // CPU from the scan only when the scan leaves some.
  int thread_nice = 5;
};

struct ModbusTcpCounters {
  std::uint32_t accepted = 0;          // connections served
  std::uint32_t refused_cap = 0;       // closed at once: every slot busy
  std::uint32_t refused_address = 0;   // closed at once: not on the allow-list
  std::uint32_t refused_fd = 0;        // closed at once: descriptor >= FD_SETSIZE
  std::uint32_t requests = 0;          // requests answered (with data or an exception)
  std::uint32_t exceptions = 0;        // of those, answered with an exception
  std::uint32_t ignored = 0;           // requests for another unit id (no reply)
  std::uint32_t malformed = 0;         // connections closed for a malformed MBAP header
  std::uint32_t timeouts = 0;          // connections closed for idle or byte timeout
  int clients = 0;                     // connected now
};

class ModbusTcpServer {
 public:
  ModbusTcpServer(ModbusServer& map, const ModbusTcpConfig& config);
  ~ModbusTcpServer();
  ModbusTcpServer(const ModbusTcpServer&) = delete;
  ModbusTcpServer& operator=(const ModbusTcpServer&) = delete;

  // Checks the configuration, listens, creates the slots (a libmodbus context and register scratch each)
  // and starts the threads. Errors name the key or the address ("modbus: listen on 0.0.0.0:502: ...").
  Status Start();
  // Closes every connection and joins the threads. Idempotent.
  void Stop();
  int port() const { return port_; }  // the port listened on
  ModbusTcpCounters counters() const;

 private:
  struct Slot;
  struct Net {
    std::uint32_t address, mask;  // host byte order
  };
  void AcceptLoop();
  void Serve(Slot& slot);
  bool Allowed(std::uint32_t address) const;

  ModbusServer& map_;
  ModbusTcpConfig config_;
  std::vector<Net> allow_;
  int listen_fd_ = -1, wake_[2] = {-1, -1};
  int port_ = 0;
  void* listen_ctx_ = nullptr;  // modbus_t* of the listening socket
  std::vector<std::unique_ptr<Slot>> slots_;
  std::thread acceptor_;
  std::atomic<bool> stop_{false};
  mutable std::mutex mu_;  // counters_
  ModbusTcpCounters counters_;
};

}  // namespace seamhead::comms
