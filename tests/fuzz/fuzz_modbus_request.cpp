// libFuzzer target: the input is the byte stream of one Modbus TCP connection. Each ADU is framed
// (FrameAdu), decoded (DecodeRequest) and, when decoded, handled by a server with a published result
// (ModbusServer::Handle). Invariants are checked with __builtin_trap():
//   - framing and decoding agree (complete <=> decodable, one byte less is not), decode exceptions are
//     01 or 03 only, 01 exactly for the unsupported function codes, reasons are one non-empty line;
//   - a response's read_count <= quantity <= 125, and == quantity when a read succeeds;
//   - exceptions only from the allowed set; 04 and 06 only for a write of command.code;
//   - a refused write changes no register of 0..537 (snapshot by reads before, compared after), except
//     the status registers the refusal itself reports (a rejected commit: config status, error address,
//     status word bit 6; a refused command: the outcome registers) and the status CRC;
//   - every checked block (status, result header, depth, primitive slots, path page) a read covers has a
//     valid CRC, and the status block read after every request has one.
// Build and run: scripts/fuzz [seconds].
#include <array>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>

#include "comms/modbus_adu.h"
#include "tests/support/modbus_fixtures.h"

namespace {

using namespace seamhead::comms;

#define CHECK(cond)                \
  do {                             \
    if (!(cond)) __builtin_trap(); \
  } while (0)

constexpr ServerConfig kServerConfig{
    .unit_id = 1, .wrong_unit = UnitIdPolicy::kRefuse, .firmware_version = 0x010203};


struct Fixture {
  ModbusServer server{kServerConfig};
  ResultData result;
  Fixture() {
    HeadStatus st;
    st.state = HeadState::kResultReady;
    st.ready = true;
    st.command_source = CommandSource::kModbus;  // commands are accepted (and refused as busy, 06)
    server.SetStatus(st);
    seamhead::test::FillResult(&result, 42, 20);
    server.Publish(result);
  }
};

Fixture& F() {
  static Fixture f;  // one server for the process: constructing one encodes every page (milliseconds)
  return f;
}

using Regs = std::array<std::uint16_t, kMaxReadQuantity>;

void MustRead(std::uint16_t address, int quantity, std::uint16_t* out) {
  Request q;
  q.function = 3;
  q.address = address;
  q.quantity = static_cast<std::uint16_t>(quantity);
  const Response r = F().server.Handle(q, {out, static_cast<std::size_t>(quantity)});
  CHECK(r.ok() && r.read_count == quantity);
}

void MustWrite(std::uint16_t address, std::span<const std::uint16_t> values) {
  Request q;
  q.function = 16;
  q.address = address;
  q.quantity = static_cast<std::uint16_t>(values.size());
  q.values = values;
  const Response r = F().server.Handle(q, {});
  CHECK(r.ok());
}

// The state the previous input left: command taken, configuration, command registers and page index back
// to their defaults. (The last accepted command's sequence number and the outcome counters stay.)
void Reset() {
  Command c;
  while (F().server.TakeCommand(&c)) {
  }
  std::uint16_t config[7] = {0, 0, 0, 0, 0, 0, 1};  // ABCD, job 0, near 520, far 700, commit
  PutF32(config + 2, 520, WordOrder::kABCD);
  PutF32(config + 4, 700, WordOrder::kABCD);
  MustWrite(addr::kConfig, config);
  const std::uint16_t command[3] = {0, 0, 0};
  MustWrite(addr::kCommand, command);
  std::uint16_t pose[14] = {};
  PutF32(pose + 6, 1, WordOrder::kABCD);  // qw
  MustWrite(addr::kFlangePose, pose);
  const std::uint16_t page[1] = {0};
  MustWrite(addr::kPageIndex, page);
}

// Every mapped register, 0..537 (the gaps 48..63 and 112..127 are not readable).
struct Snapshot {
  std::array<std::uint16_t, addr::kEnd> regs{};
};

void Take(Snapshot* s) {
  MustRead(0, 48, s->regs.data());
  MustRead(64, 48, s->regs.data() + 64);
  for (int a = addr::kResultHeader; a < addr::kEnd; a += kMaxReadQuantity) {
    const int n = addr::kEnd - a < kMaxReadQuantity ? addr::kEnd - a : kMaxReadQuantity;
    MustRead(static_cast<std::uint16_t>(a), n, s->regs.data() + a);
  }
}

bool CrcOk(const std::uint16_t* block, int n) {
  return Crc16Words({block, static_cast<std::size_t>(n - 1)}) == block[n - 1];
}

// Every checked block that lies entirely in [address, address + count) of `out` has a valid CRC.
void CheckCrcs(int address, int count, const std::uint16_t* out) {
  const auto check = [&](int first, int n) {
    if (first >= address && first + n <= address + count) CHECK(CrcOk(out + (first - address), n));
  };
  check(addr::kStatus, 32);
  check(addr::kResultHeader, 16);
  check(addr::kDepth, 16);
  for (int s = 0; s < kMaxPrimitiveSlots; ++s)
    check(addr::kPrimitives + s * kPrimitiveSlotRegs, kPrimitiveSlotRegs);
  check(addr::kPathPage, kPageRegs);
}

bool OneLine(const char* reason, std::size_t size) {
  const void* end = std::memchr(reason, '\0', size);
  return end != nullptr && std::strchr(reason, '\n') == nullptr;
}

bool Supported(int fc) {
  return fc == 3 || fc == 4 || fc == 6 || fc == 16 || fc == 23;
}

// The registers a write covers include `a`.
bool WriteCovers(const Request& q, int a) {
  const int first = q.function == 23 ? q.write_address : q.address;
  return a >= first && a < first + static_cast<int>(q.values.size());
}

void HandleOne(const Request& q) {
  ModbusServer& server = F().server;
  const bool write = q.function == 6 || q.function == 16 || q.function == 23;
  static Snapshot before, after;
  if (write) Take(&before);

  Regs out{};
  const Response r = server.Handle(q, out);
  CHECK(OneLine(r.reason, sizeof r.reason));
  CHECK(r.respond);  // kRefuse: a wrong unit id is answered with 0x0B
  const bool this_unit = q.unit_id == kServerConfig.unit_id || q.unit_id == 0 || q.unit_id == 255;
  CHECK((r.exception == Exception::kGatewayTargetFailed) == !this_unit);
  switch (r.exception) {
    case Exception::kNone:
      break;
    case Exception::kIllegalDataAddress:
    case Exception::kIllegalDataValue:
    case Exception::kGatewayTargetFailed:
      CHECK(r.reason[0] != '\0');
      break;
    case Exception::kServerFailure:
    case Exception::kServerBusy:  // only a command can be refused so
      CHECK(r.reason[0] != '\0');
      CHECK(write && WriteCovers(q, addr::kCommandReg));
      break;
    default:
      CHECK(false);  // 01 never: the decoder refused every unsupported function code
  }
  CHECK(r.read_count >= 0);
  if (r.read_count > 0) CHECK(r.read_count <= q.quantity && q.quantity <= kMaxReadQuantity);
  const bool reads = q.function == 3 || q.function == 4 || q.function == 23;
  if (r.ok() && reads) {
    CHECK(r.read_count == q.quantity);
    CheckCrcs(q.address, r.read_count, out.data());
  } else {
    CHECK(r.read_count == 0);
  }

  if (write && !r.ok()) {
    Take(&after);
    // What a refusal may change: the status registers that report it, and the status CRC with them.
    const bool commit = r.exception == Exception::kIllegalDataValue && WriteCovers(q, addr::kConfigCommit);
    const bool command = r.exception == Exception::kServerFailure || r.exception == Exception::kServerBusy;
    for (int a = 0; a < addr::kEnd; ++a) {
      if (before.regs[a] == after.regs[a]) continue;
      // A rejected commit: config status 2, the error address, and status bit 6 (pending) cleared.
      const bool word_bit6 =
          a == addr::kStatus && (before.regs[a] ^ after.regs[a]) == status_bit::kConfigPending;
      const bool reported =
          (commit && (a == addr::kStatus + 11 || a == addr::kStatus + 12 || word_bit6)) ||
          (command && (a == addr::kStatus + 13 || (a >= addr::kStatus + 16 && a <= addr::kStatus + 19)));
      CHECK((reported || a == addr::kStatusCrc) && (commit || command));
    }
  }

  Regs status{};
  MustRead(addr::kStatus, 32, status.data());
  CHECK(CrcOk(status.data(), 32));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Reset();
  std::span<const std::uint8_t> rest(data, size);
  std::array<std::uint16_t, kMaxWriteQuantity> values{};
  while (!rest.empty()) {
    MbapHeader header;
    int total = 0;
    char reason[96];
    const Framing f = FrameAdu(rest, &header, &total, reason, sizeof reason);
    DecodedRequest d;
    if (f != Framing::kComplete) {
      CHECK(!DecodeRequest(rest, values, &d));  // no response: the connection waits or closes
      CHECK(OneLine(d.reason, sizeof d.reason));
      if (f == Framing::kMalformed) CHECK(reason[0] != '\0');
      return 0;
    }
    CHECK(total >= kMbapBytes + 1 && total <= kMaxAduBytes && static_cast<std::size_t>(total) <= rest.size());
    CHECK(total == 6 + header.length && header.protocol_id == 0);
    CHECK(!DecodeRequest(rest.first(static_cast<std::size_t>(total) - 1), values, &d));
    CHECK(DecodeRequest(rest.first(static_cast<std::size_t>(total)), values, &d));
    CHECK(OneLine(d.reason, sizeof d.reason));
    CHECK(d.request.unit_id == header.unit_id && d.request.function == rest[kMbapBytes]);
    const Request& q = d.request;
    if (d.exception != Exception::kNone) {
      CHECK(d.exception == Exception::kIllegalFunction || d.exception == Exception::kIllegalDataValue);
      CHECK((d.exception == Exception::kIllegalFunction) == !Supported(q.function));
      CHECK(d.reason[0] != '\0');
    } else {
      CHECK(Supported(q.function) && d.reason[0] == '\0');
      CHECK(q.values.size() <= static_cast<std::size_t>(kMaxWriteQuantity));
      if (q.function == 3 || q.function == 4) CHECK(q.values.empty());
      if (q.function == 6) CHECK(q.quantity == 1 && q.values.size() == 1);
      if (q.function == 16) CHECK(q.values.size() == q.quantity);
      if (!q.values.empty()) CHECK(q.values.data() == values.data());
      HandleOne(q);
    }
    rest = rest.subspan(static_cast<std::size_t>(total));
  }
  return 0;
}
