// The CAN protocol of the head as pure code: the frame table (the same messages and signals as
// config/seamhead.dbc, checked by a test), the bit-level signal encoding (Intel byte order), the encoders
// and decoders of every frame, the result stream as a sequence of frames with its running CRC, and the
// decoding of SocketCAN error frames. No sockets, no heap. Frames and flow: docs/can.md.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "comms/head_link.h"

namespace seamhead::comms::can {

inline constexpr std::uint8_t kMinNodeId = 1, kMaxNodeId = 127;
inline constexpr std::uint16_t kProtocolVersion = 1;

// One classic CAN frame as the protocol sees it (the transport converts struct can_frame).
struct Frame {
  static constexpr std::uint8_t kExtended = 1 << 0, kRtr = 1 << 1, kError = 1 << 2;
  std::uint32_t id = 0;  // 11-bit (29-bit with kExtended); error frames: the error class bits (kErr*)
  std::uint8_t len = 0;  // 0..8
  std::uint8_t flags = 0;
  std::array<std::uint8_t, 8> data{};
  bool extended() const { return flags & kExtended; }
  bool rtr() const { return flags & kRtr; }
  bool error() const { return flags & kError; }
};

// ---------------------------------------------------------------------------------------------------
// The frame table. Identifier = base + node id; every base is a block of 0x80 so that ids of different
// messages never meet for node ids 1..127. All signals little-endian (Intel, DBC "@1").

enum class Direction : std::uint8_t { kToHead, kFromHead };

struct SignalSpec {
  const char* name;
  std::uint8_t start;   // bit of the LSB, counting from bit 0 of byte 0 (DBC Intel start bit)
  std::uint8_t length;  // bits, 1..32
  bool is_signed;       // two's complement
  double scale;         // physical = raw * scale
  const char* unit;
};

struct MessageSpec {
  const char* name;
  std::uint16_t base;  // identifier of node 0; node n sends/receives base + n
  std::uint8_t dlc;    // the only length accepted and sent
  Direction direction;
  std::span<const SignalSpec> signals;
};

namespace base {
inline constexpr std::uint16_t kCommand = 0x100, kCommandReply = 0x180, kResultSummary = 0x280,
                               kResultDepth = 0x300, kSeamPoint = 0x380, kSeamPointDir = 0x400,
                               kSeamPointWeld = 0x480, kResultEnd = 0x500, kHeartbeat = 0x700;
}

std::span<const MessageSpec> Messages();
// The message whose id for node `node` is `id`, or null.
const MessageSpec* FindMessage(std::uint32_t id, std::uint8_t node);
// The message with base `base` (any node id), or null; *node is set to id - base.
const MessageSpec* FindMessageAnyNode(std::uint32_t id, std::uint8_t* node);
const SignalSpec* FindSignal(const MessageSpec& m, const char* name);

// Raw bits of a signal (sign-extended when signed), and back (the value's low `length` bits).
std::int64_t GetRaw(const Frame& f, const SignalSpec& s);
void SetRaw(Frame* f, const SignalSpec& s, std::int64_t raw);
// Physical value: raw = round(value / scale) saturated to the signal's range; NaN gives the most
// negative raw value of a signed signal (the "not measured" marker of gap and mismatch), 0 otherwise.
// Returns false when the value was saturated (or NaN).
bool SetPhys(Frame* f, const SignalSpec& s, double value);
double GetPhys(const Frame& f, const SignalSpec& s);

// ---------------------------------------------------------------------------------------------------
// Status bits of the heartbeat and the command reply.
namespace status_bit {
inline constexpr std::uint8_t kReady = 1 << 0, kBusy = 1 << 1, kProcessing = 1 << 2, kResultReady = 1 << 3,
                              kFault = 1 << 4, kExposureDone = 1 << 5, kCanControl = 1 << 6,
                              kStreaming = 1 << 7;
}
// The status byte of `s`; `streaming`: the link is sending a result.
std::uint8_t StatusBits(const HeadStatus& s, bool streaming);

// ---------------------------------------------------------------------------------------------------
// Frames. Encoders fill id, len and data for node `node`.

struct CommandFrame {
  std::uint8_t code = 0, seq = 0;
  std::uint16_t arg = 0;
};
struct ReplyFrame {
  std::uint8_t code = 0, seq = 0;
  std::uint16_t reason = 0;  // Refusal
  std::uint8_t state = 0, status = 0;
  std::uint16_t error_code = 0;
};
struct HeartbeatFrame {
  std::uint8_t state = 0, status = 0;
  std::uint16_t error_code = 0;
  std::uint8_t counter = 0, fault_count = 0;
  std::uint16_t scan_id_low = 0;
};

Frame EncodeCommand(std::uint8_t node, const CommandFrame& c);
Frame EncodeReply(std::uint8_t node, const ReplyFrame& r);
Frame EncodeHeartbeat(std::uint8_t node, const HeartbeatFrame& h);
CommandFrame DecodeCommandFrame(const Frame& f);  // no checks: see ClassifyRx
ReplyFrame DecodeReply(const Frame& f);
HeartbeatFrame DecodeHeartbeat(const Frame& f);
// The heartbeat of a status: firmware heartbeat low byte, fault count saturated at 255.
HeartbeatFrame MakeHeartbeat(const HeadStatus& s, bool streaming, std::uint32_t last_scan_id);

// What a received frame is for node `node`.
enum class RxKind : std::uint8_t {
  kCommand,     // a command frame for this node of the right length, see DecodeCommand
  kBadLength,   // a command frame for this node whose length is not 4
  kError,       // a SocketCAN error frame, see DecodeError
  kOtherNode,   // a frame of this protocol for another node id
  kIdConflict,  // a frame with one of this node's transmit ids: another sender uses this node id
  kUnknown,     // any other id, extended ids, remote frames
};
RxKind ClassifyRx(const Frame& f, std::uint8_t node);
// A command frame as a Command: kNone and false when the code is not a known command (kBadArgument).
bool DecodeCommand(const Frame& f, Command* c);

// ---------------------------------------------------------------------------------------------------
// SocketCAN error frames (linux/can/error.h: the class in the id, details in the data).

namespace err {
inline constexpr std::uint32_t kTxTimeout = 0x001, kLostArbitration = 0x002, kController = 0x004,
                               kProtocol = 0x008, kTransceiver = 0x010, kNoAck = 0x020, kBusOff = 0x040,
                               kBusError = 0x080, kRestarted = 0x100;
// data[1] of a controller error.
inline constexpr std::uint8_t kCtrlRxWarning = 0x04, kCtrlTxWarning = 0x08, kCtrlRxPassive = 0x10,
                              kCtrlTxPassive = 0x20, kCtrlActive = 0x40;
}  // namespace err

struct ErrorInfo {
  std::uint32_t classes = 0;  // err::k* bits
  bool bus_off = false, restarted = false, passive = false, warning = false, back_to_active = false;
};
ErrorInfo DecodeError(const Frame& f);

// ---------------------------------------------------------------------------------------------------
// The result stream: summary, depth, then per path point SeamPoint, SeamPointDir, SeamPointWeld, then the
// end marker, whose CRC is CRC-16/MODBUS (poly 0xA001 reflected, init 0xFFFF) over the 8 data bytes of
// every frame before it, summary included, in order.

std::uint16_t Crc16Update(std::uint16_t crc, std::span<const std::uint8_t> bytes);
inline constexpr std::uint16_t kCrcInit = 0xFFFF;

struct SummaryFrame {
  std::uint32_t scan_id = 0;
  std::uint8_t status = 0;  // ResultStatus
  bool fit_up_checked = false, fit_up_go = false, path_truncated = false;
  std::uint8_t seam_count = 0;
  std::uint16_t point_count = 0;  // points streamed
};
struct EndFrame {
  std::uint32_t scan_id = 0;
  std::uint16_t point_count = 0, crc = 0;
};
SummaryFrame DecodeSummary(const Frame& f);
EndFrame DecodeEnd(const Frame& f);
// Points streamed for a result (its published points, at most kMaxPathPoints), and frames in all.
int StreamPoints(const ResultData& r);
inline int StreamFrames(const ResultData& r) {
  return 3 + 3 * StreamPoints(r);
}

// Frame `index` (0 .. StreamFrames - 1) of the stream of `r`, without the end marker's CRC: see
// ResultStream. SeamPoint sets its `clamped` bit when a coordinate was out of range.
Frame EncodeStreamFrame(std::uint8_t node, const ResultData& r, int index);

// Walks the stream of one result frame by frame, keeping the CRC. Pure; the link keeps one.
class ResultStream {
 public:
  void Start(const ResultData* r);  // r stays valid until Done() or Start again
  bool active() const { return r_ != nullptr; }
  // The next frame to send (the same frame again until Advance()), false when none is left.
  bool Peek(std::uint8_t node, Frame* f);
  void Advance();  // the frame from Peek was sent
  int index() const { return index_; }

 private:
  const ResultData* r_ = nullptr;
  int index_ = 0, frames_ = 0;
  std::uint16_t crc_ = kCrcInit;
  bool peeked_ = false;
  Frame current_;
};

}  // namespace seamhead::comms::can
