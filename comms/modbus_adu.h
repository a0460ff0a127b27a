// Modbus TCP application data units (MBAP header + PDU) as pure code: framing of a byte stream and the
// decoding of one request into a comms::Request, with the exception a malformed request must get. No
// sockets, no heap. The transport (comms/modbus_tcp, libmodbus) receives the bytes; the fuzz target
// (tests/fuzz) drives these functions and ModbusServer::Handle with arbitrary bytes.
#pragma once

#include <cstdint>
#include <span>

#include "comms/modbus_map.h"

namespace seamhead::comms {

inline constexpr int kMbapBytes = 7;          // transaction id, protocol id, length, unit id
inline constexpr int kMaxAduBytes = 260;      // 7 + 253 (function code + data)

struct MbapHeader {
  std::uint16_t transaction_id = 0;
  std::uint16_t protocol_id = 0;  // 0 for Modbus
  std::uint16_t length = 0;       // bytes that follow the length field: unit id + PDU
  std::uint8_t unit_id = 0;
};

enum class Framing : std::uint8_t {
  kComplete,   // `bytes` starts with one whole ADU of `*total` bytes
  kNeedMore,   // not enough bytes yet for the header or for the length it declares
  kMalformed,  // protocol id not 0, or a length outside 2..254: the stream cannot be resynchronised
};

// Frames the start of a byte stream. `*total` (6 + length, at most kMaxAduBytes) is set as soon as the
// length field is in (6 bytes); `*header` holds the fields received so far. A bad protocol id is
// kMalformed from 4 bytes on, a bad length from 6. `reason` gets one line when kMalformed ("" otherwise).
// Bytes past the first ADU are not looked at. Pure; header, total and reason may be null.
Framing FrameAdu(std::span<const std::uint8_t> bytes, MbapHeader* header, int* total, char* reason = nullptr,
                 int reason_size = 0);

struct DecodedRequest {
  MbapHeader header;
  Request request;                 // values point into the caller's storage
  Exception exception = Exception::kNone;  // the exception this request must get (01 unknown function,
                                           // 03 byte count / length / quantity mismatch); kNone: decoded
  char reason[96] = "";            // one line naming what was wrong, when refused
};

// Decodes one complete ADU (as framed by FrameAdu; bytes past it are ignored). Function codes 03, 04, 06,
// 16 and 23 are decoded field by field with their byte counts checked against the quantities and the ADU
// length (exception 03 naming the field); any other function code gets exception 01. Quantities outside
// the Modbus limits are decoded as sent and left to CheckRequest (ModbusServer::Handle). `values` must
// hold kMaxWriteQuantity registers (fewer than a write needs: exception 04). A refused request still
// holds the unit id and function code (for the exception response, function | 0x80); answer it only when
// CheckRequest(config, out->request).respond, so other unit ids stay unanswered. Returns false when the
// ADU itself is malformed (shorter than its header says, protocol id not 0, length outside 2..254):
// `out->reason` says why, nothing is answered, close the connection. Pure, no heap.
bool DecodeRequest(std::span<const std::uint8_t> adu, std::span<std::uint16_t> values, DecodedRequest* out);

}  // namespace seamhead::comms
