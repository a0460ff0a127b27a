// The Modbus TCP register map of the head as pure code: the register table (the same entries as
// config/modbus_map.yaml, checked by a test), the encoding of 16/32-bit values and floats in either word
// order, CRC-16/MODBUS block check values, the result image (a fixed register array built from a plain
// struct), a double-buffered publish, and the request checks and handling of function codes 03, 04, 06,
// 16 and 23. No sockets, no libmodbus, no heap: the transport (libmodbus, later) passes a decoded request
// in and sends the registers or the exception code back. Register map: docs/modbus.md.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <mutex>
#include <span>

#include "comms/head_link.h"

namespace seamhead::comms {

// ---------------------------------------------------------------------------------------------------
// The register table.

inline constexpr std::uint16_t kMapVersion = 2;
inline constexpr std::uint16_t kVendorId = 0x5348;  // "SH"
inline constexpr std::uint16_t kProductId = 0x0001;

enum class RegType : std::uint8_t { kU16, kI16, kU32, kI32, kF32 };
enum class Access : std::uint8_t {
  kRo,       // read only (FC 03 and 04)
  kRw,       // read and write; a value out of [min, max] is refused with exception 03
  kCommand,  // written to act (command, commit); reads back the last value written
};
enum class Block : std::uint8_t {
  kIdentity, kStatus, kCommand, kConfig, kResultHeader, kDepth, kPrimitives, kPathControl, kPathPage
};

struct RegisterEntry {
  const char* name;
  std::uint16_t address;  // 0-based PDU address of the first value (slot 0)
  std::uint16_t count;    // values (a vector of 3 f32 has count 3 and takes 6 registers)
  RegType type;
  double scale;  // engineering value = raw * scale (1 for f32 and plain integers)
  Access access;
  Block block;
  std::uint16_t repeat;  // slots (primitives, path points in a page); 1 for single entries
  std::uint16_t stride;  // registers from one slot to the next (0 when repeat == 1)
  double min, max;       // engineering value range of rw/command entries (0, 0: not checked)
  const char* unit;
  const char* description;
};

struct BlockRange {
  Block block;
  const char* name;
  std::uint16_t first, count;  // registers [first, first + count)
  bool live;                   // true: live server state; false: part of the published result image
};

inline constexpr int kPrimitiveSlotRegs = 32;
inline constexpr int kPointsPerPage = 7;
inline constexpr int kPathPointRegs = 16;
inline constexpr int kPageHeaderRegs = 5;
inline constexpr int kPageRegs = kPageHeaderRegs + kPointsPerPage * kPathPointRegs + 1;  // + crc = 118
inline constexpr int kMaxPathPages = (kMaxPathPoints + kPointsPerPage - 1) / kPointsPerPage;

// Addresses of the blocks (0-based). Every block fits in one read (<= 125 registers), so a client reads a
// block with one request and checks its scan id and CRC.
namespace addr {
inline constexpr std::uint16_t kIdentity = 0, kStatus = 16, kCommand = 64, kConfig = 96;
inline constexpr std::uint16_t kResultHeader = 128, kDepth = 144, kPrimitives = 160;
inline constexpr std::uint16_t kPathControl = kPrimitives + kMaxPrimitiveSlots * kPrimitiveSlotRegs;  // 416
inline constexpr std::uint16_t kPathPage = kPathControl + 4;                                         // 420
inline constexpr std::uint16_t kEnd = kPathPage + kPageRegs;                                           // 538
// Single registers the server acts on.
inline constexpr std::uint16_t kStatusCrc = kStatus + 31;
inline constexpr std::uint16_t kCommandReg = kCommand, kCommandSeq = kCommand + 1, kCommandArg = kCommand + 2;
inline constexpr std::uint16_t kFlangePose = kCommand + 4;  // 7 f32: x, y, z, qw, qx, qy, qz
inline constexpr std::uint16_t kWordOrder = kConfig, kJobId = kConfig + 1, kNearMm = kConfig + 2,
                               kFarMm = kConfig + 4, kConfigCommit = kConfig + 6;
inline constexpr std::uint16_t kPageIndex = kPathControl;
}  // namespace addr

std::span<const RegisterEntry> RegisterMap();
std::span<const BlockRange> Blocks();
const BlockRange* FindBlock(std::uint16_t address);
int RegisterWidth(RegType type);  // 1 or 2
const char* RegTypeName(RegType type);
const char* AccessName(Access access);
const char* BlockName(Block block);
// The entry holding `address` (any slot, any register of it), or null (reserved); `slot` and `index`
// (value within the entry) are set when found.
const RegisterEntry* FindEntry(std::uint16_t address, int* slot = nullptr, int* index = nullptr);

// ---------------------------------------------------------------------------------------------------
// Values in registers.

enum class WordOrder : std::uint16_t { kABCD = 0, kCDAB = 1 };  // ABCD: high word first (big-endian)

void PutU32(std::uint16_t* regs, std::uint32_t v, WordOrder order);
std::uint32_t GetU32(const std::uint16_t* regs, WordOrder order);
inline void PutI32(std::uint16_t* r, std::int32_t v, WordOrder o) { PutU32(r, static_cast<std::uint32_t>(v), o); }
inline std::int32_t GetI32(const std::uint16_t* r, WordOrder o) { return static_cast<std::int32_t>(GetU32(r, o)); }
void PutF32(std::uint16_t* regs, float v, WordOrder order);  // IEEE-754 binary32
float GetF32(const std::uint16_t* regs, WordOrder order);
inline std::uint16_t FromI16(std::int16_t v) { return static_cast<std::uint16_t>(v); }
inline std::int16_t ToI16(std::uint16_t v) { return static_cast<std::int16_t>(v); }
// Scaled integers: raw = round(value / scale), saturated to the type's range; NaN gives `not_measured`.
inline constexpr std::int16_t kI16NotMeasured = INT16_MIN;
std::int16_t ScaleI16(double value, double scale);
std::uint16_t ScaleU16(double value, double scale);
// An entry's value (engineering units) from registers at its address, and back.
double ReadValue(const RegisterEntry& e, const std::uint16_t* regs, WordOrder order);

// CRC-16/MODBUS (poly 0xA001 reflected, init 0xFFFF) over bytes, and over registers sent as on the wire
// (high byte first).
std::uint16_t Crc16(std::span<const std::uint8_t> bytes);
std::uint16_t Crc16Words(std::span<const std::uint16_t> words);

// ---------------------------------------------------------------------------------------------------
// The published registers of one result: addresses [kResultHeader, kPathControl) and every path page.
struct ResultImage {
  static constexpr int kRegs = addr::kPathControl - addr::kResultHeader;
  std::array<std::uint16_t, kRegs> regs{};
  std::array<std::array<std::uint16_t, kPageRegs>, kMaxPathPages> pages{};
  std::uint32_t scan_id = 0;
  WordOrder order = WordOrder::kABCD;
};

// Builds the image: every block with the scan id and its CRC; empty pages and slots too. No allocation.
void EncodeResultImage(const ResultData& data, WordOrder order, ResultImage* image);
// The same image with every 32-bit value's words swapped to `order` (CRCs recomputed).
void ReorderResultImage(const ResultImage& from, WordOrder order, ResultImage* to);

// ---------------------------------------------------------------------------------------------------
// Requests.

enum class Exception : std::uint8_t {
  kNone = 0,
  kIllegalFunction = 0x01,
  kIllegalDataAddress = 0x02,
  kIllegalDataValue = 0x03,
  kServerFailure = 0x04,
  kServerBusy = 0x06,
  kGatewayTargetFailed = 0x0B,
};
const char* ExceptionName(Exception e);

inline constexpr int kMaxReadQuantity = 125, kMaxWriteQuantity = 123, kMaxRwWriteQuantity = 121;

struct Request {
  std::uint8_t unit_id = 1;
  std::uint8_t function = 3;
  std::uint16_t address = 0, quantity = 0;     // read part (03, 04, 23) or write part (06, 16)
  std::uint16_t write_address = 0;             // 23 only
  std::span<const std::uint16_t> values;       // 06 (one), 16, 23: the registers written
};

struct Response {
  bool respond = true;  // false: wrong unit id, ignored (no reply)
  Exception exception = Exception::kNone;
  char reason[96] = "";  // one line naming the register, when refused
  int read_count = 0;    // registers written to the caller's output span
  bool ok() const { return respond && exception == Exception::kNone; }
};

enum class UnitIdPolicy : std::uint8_t { kIgnore, kRefuse };  // kRefuse answers exception 0x0B

struct ServerConfig {
  std::uint8_t unit_id = 1;        // 0 and 255 are accepted too (Modbus TCP "this device")
  UnitIdPolicy wrong_unit = UnitIdPolicy::kIgnore;
  std::uint32_t firmware_version = 0;  // major << 16 | minor << 8 | patch
};

// The stateless checks: unit id, function code, quantity limits, addresses (every register mapped;
// writes only to rw/command registers). Values are checked by ModbusServer::Handle.
Response CheckRequest(const ServerConfig& config, const Request& request);

// ---------------------------------------------------------------------------------------------------
// The server state behind the map.

enum class ConfigStatus : std::uint16_t { kApplied = 0, kPending = 1, kRejected = 2 };

namespace status_bit {
inline constexpr std::uint16_t kReady = 1 << 0, kBusy = 1 << 1, kProcessing = 1 << 2, kResultReady = 1 << 3,
                               kFault = 1 << 4, kExposureDone = 1 << 5, kConfigPending = 1 << 6,
                               kModbusControl = 1 << 7;
}

struct ActiveConfig {
  WordOrder word_order = WordOrder::kABCD;
  std::uint16_t job_id = 0;
  float near_mm = 520, far_mm = 700;
};

class ModbusServer {
 public:
  explicit ModbusServer(const ServerConfig& config, const ActiveConfig& initial = {});
  ModbusServer(const ModbusServer&) = delete;
  ModbusServer& operator=(const ModbusServer&) = delete;

  // One request: checks, then reads into `out` (at least the read quantity) or applies the write as one
  // all-or-nothing transaction. Service thread. No allocation.
  Response Handle(const Request& request, std::span<std::uint16_t> out);

  // Publishes a result: encoded into the back buffer, then made current in one step; a reader sees the
  // old or the new image, never a mix. Any thread. No allocation.
  void Publish(const ResultData& data);
  void SetStatus(const HeadStatus& status);
  // The command the client wrote last, once (the firmware polls it), or false.
  bool TakeCommand(Command* command);
  ActiveConfig active_config() const;
  const ServerConfig& config() const { return config_; }
  std::uint16_t overwritten_results() const;

 private:
  void ReadLocked(std::uint16_t address, int quantity, std::uint16_t* out);
  void EncodeStatusLocked();
  Exception WriteLocked(std::uint16_t address, std::span<const std::uint16_t> values, Response* r);
  void RefuseLocked(const Command& cmd, Refusal reason);

  ServerConfig config_;
  std::mutex publish_mu_;  // one writer of the back buffer at a time (Publish, a word order commit)
  mutable std::mutex mu_;  // everything below; held for a flip or one request's copy, never longer
  ResultImage images_[2];
  int front_ = 0;
  std::array<std::uint16_t, addr::kResultHeader> live_{};  // identity .. config (addresses 0..127)
  std::uint16_t page_index_ = 0;
  HeadStatus status_;
  ActiveConfig active_;
  ConfigStatus config_status_ = ConfigStatus::kApplied;
  std::uint16_t config_error_address_ = 0xFFFF;
  std::uint16_t overwritten_ = 0;
  bool result_read_ = true, has_result_ = false;
  bool command_pending_ = false, has_last_seq_ = false;
  std::uint16_t last_seq_ = 0;
  CommandCode last_command_ = CommandCode::kNone;
  Command command_;
  CommandOutcome outcome_;                // the last answer, the firmware's or this server's refusal
  std::uint16_t outcome_count_ = 0;       // answers of both
  std::uint16_t firmware_outcomes_ = 0;   // the firmware's answer count last seen
};

}  // namespace seamhead::comms
