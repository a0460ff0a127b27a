// The libmodbus transport (comms/modbus_tcp.h) on the loopback interface, with libmodbus's own client
// and raw sockets as peers: requests answered, the allow-list, the connection cap, and a connection whose
// descriptor libmodbus could not select() on (>= FD_SETSIZE, which aborts libmodbus 3.1.6) refused.
#include "comms/modbus_tcp.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <sys/resource.h>
#include <sys/select.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <thread>
#include <vector>

namespace seamhead::comms::test_modbus_tcp {
namespace {

using namespace std::chrono_literals;

int Connect(int port) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    close(fd);
    return -1;
  }
  timeval tv{2, 0};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  return fd;
}

// Sends a read of the identity block; the reply's byte count (32), or -1 (closed / no reply).
int ReadIdentity(int fd) {
  const std::uint8_t req[] = {0, 1, 0, 0, 0, 6, 1, 3, 0, 0, 0, 16};
  if (send(fd, req, sizeof req, MSG_NOSIGNAL) != static_cast<ssize_t>(sizeof req)) return -1;
  std::uint8_t buf[64];
  int got = 0;
  while (got < 9 + 32) {
    const ssize_t n = recv(fd, buf + got, sizeof buf - static_cast<std::size_t>(got), 0);
    if (n <= 0) return -1;
    got += static_cast<int>(n);
  }
  return buf[8];
}

struct Server {
  explicit Server(ModbusTcpConfig c) : tcp(map, c) {}
  ModbusServer map{ServerConfig{}};
  ModbusTcpServer tcp;
};

ModbusTcpConfig Loopback() {
  ModbusTcpConfig c;
  c.bind = "127.0.0.1";
  c.port = 0;
  c.max_clients = 2;
  return c;
}

TEST(ModbusTcp, LibmodbusClientReadsTheIdentityAndGetsExceptionsAtOnce) {
  Server s(Loopback());
  ASSERT_TRUE(s.tcp.Start().ok());
  modbus_t* c = modbus_new_tcp("127.0.0.1", s.tcp.port());
  ASSERT_NE(c, nullptr);
  ASSERT_EQ(modbus_connect(c), 0) << modbus_strerror(errno);
  std::uint16_t regs[16] = {};
  ASSERT_EQ(modbus_read_registers(c, 0, 16, regs), 16) << modbus_strerror(errno);
  EXPECT_EQ(regs[0], kVendorId);
  EXPECT_EQ(regs[4], kMapVersion);
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(modbus_read_registers(c, 48, 4, regs), -1);  // unmapped
  EXPECT_EQ(errno, EMBXILADD);
  EXPECT_EQ(modbus_write_register(c, 16, 1), -1);  // read-only
  EXPECT_EQ(errno, EMBXILADD);
  std::uint8_t id[64];
  EXPECT_EQ(modbus_report_slave_id(c, sizeof id, id), -1);  // FC 0x11: libmodbus would answer it itself
  EXPECT_EQ(errno, EMBXILFUN);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 300ms) << "an exception waited for a timeout";
  EXPECT_EQ(modbus_read_registers(c, 0, 16, regs), 16) << "the connection stayed in step";
  modbus_close(c);
  modbus_free(c);
  s.tcp.Stop();
  EXPECT_EQ(s.tcp.counters().exceptions, 3u);
}

TEST(ModbusTcp, AddressesOffTheAllowListAreClosedAtOnce) {
  ModbusTcpConfig c = Loopback();
  c.allow = {"10.0.0.0/8", "192.168.1.7"};
  {
    Server s(c);
    ASSERT_TRUE(s.tcp.Start().ok());
    const int fd = Connect(s.tcp.port());
    ASSERT_GE(fd, 0);
    EXPECT_EQ(ReadIdentity(fd), -1);
    close(fd);
    s.tcp.Stop();
    EXPECT_EQ(s.tcp.counters().refused_address, 1u);
    EXPECT_EQ(s.tcp.counters().accepted, 0u);
  }
  c.allow = {"127.0.0.0/8"};
  Server s(c);
  ASSERT_TRUE(s.tcp.Start().ok());
  const int fd = Connect(s.tcp.port());
  EXPECT_EQ(ReadIdentity(fd), 32);
  close(fd);
  c.allow = {"127.0.0.300"};
  Server bad(c);
  const Status st = bad.tcp.Start();
  EXPECT_FALSE(st.ok());
  EXPECT_NE(std::string(st.message()).find("modbus.allow: '127.0.0.300'"), std::string::npos) << st.message();
}

TEST(ModbusTcp, ConnectionsBeyondTheCapAreClosedAndSlotsComeBack) {
  Server s(Loopback());  // 2 slots
  ASSERT_TRUE(s.tcp.Start().ok());
  const int a = Connect(s.tcp.port()), b = Connect(s.tcp.port());
  EXPECT_EQ(ReadIdentity(a), 32);
  EXPECT_EQ(ReadIdentity(b), 32);
  for (int i = 0; i < 20; ++i) {
    const int over = Connect(s.tcp.port());
    EXPECT_EQ(ReadIdentity(over), -1);
    close(over);
  }
  EXPECT_EQ(ReadIdentity(a), 32) << "the storm disturbed a served client";
  close(a);
  std::this_thread::sleep_for(50ms);
  const int c = Connect(s.tcp.port());
  EXPECT_EQ(ReadIdentity(c), 32) << "a freed slot is served again";
  close(b);
  close(c);
  s.tcp.Stop();
  EXPECT_EQ(s.tcp.counters().refused_cap, 20u);
}

TEST(ModbusTcp, ADescriptorBeyondFdSetsizeIsRefusedNotAnAbort) {
  rlimit lim{};
  getrlimit(RLIMIT_NOFILE, &lim);
  if (lim.rlim_max < FD_SETSIZE + 64) GTEST_SKIP() << "RLIMIT_NOFILE hard limit " << lim.rlim_max << " < 1088";
  const rlimit old = lim;
  lim.rlim_cur = FD_SETSIZE + 64;
  ASSERT_EQ(setrlimit(RLIMIT_NOFILE, &lim), 0);
  Server s(Loopback());
  ASSERT_TRUE(s.tcp.Start().ok());
  // Fill the descriptors below FD_SETSIZE, so that the next accepted connection lands above it.
  std::vector<int> filler;
  for (;;) {
    const int fd = open("/dev/null", O_RDONLY | O_CLOEXEC);
    ASSERT_GE(fd, 0);
    filler.push_back(fd);
    if (fd >= FD_SETSIZE - 2) break;  // every descriptor up to here is taken
  }
  int client = Connect(s.tcp.port());  // the client takes one descriptor, the server's accept the next
  ASSERT_GE(client, 0);
  EXPECT_EQ(ReadIdentity(client), -1);  // closed: libmodbus would have aborted the whole process
  close(client);
  for (int fd : filler) close(fd);
  client = Connect(s.tcp.port());
  EXPECT_EQ(ReadIdentity(client), 32);
  close(client);
  s.tcp.Stop();
  EXPECT_GE(s.tcp.counters().refused_fd, 1u);
  setrlimit(RLIMIT_NOFILE, &old);
}

}  // namespace
}  // namespace seamhead::comms::test_modbus_tcp
