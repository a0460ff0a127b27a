#include "comms/modbus_adu.h"

#include <cstdio>

namespace seamhead::comms {
namespace {

constexpr int kMinLength = 2;    // unit id + function code
constexpr int kMaxLength = 254;  // unit id + 253 PDU bytes

std::uint16_t Be16(const std::uint8_t* p) {
  return static_cast<std::uint16_t>(p[0] << 8 | p[1]);
}

template <typename... A>
void Say(char* reason, int size, const char* fmt, A... args) {
  if (reason && size > 0) std::snprintf(reason, static_cast<std::size_t>(size), fmt, args...);
}

template <typename... A>
void Refuse(DecodedRequest* out, Exception e, const char* fmt, A... args) {
  out->exception = e;
  std::snprintf(out->reason, sizeof out->reason, fmt, args...);
}

// PDU field checks shared by the function codes: `pdu` starts at the function code.
bool PduSizeIs(DecodedRequest* out, int fc, int size, int expected) {
  if (size == expected) return true;
  Refuse(out, Exception::kIllegalDataValue, "FC %02d: PDU of %d bytes (length %d), expected %d (length %d)",
         fc, size, size + 1, expected, expected + 1);
  return false;
}

bool PduAtLeast(DecodedRequest* out, int fc, int size, int minimum) {
  if (size >= minimum) return true;
  Refuse(out, Exception::kIllegalDataValue, "FC %02d: PDU of %d bytes (length %d), at least %d (length %d)",
         fc, size, size + 1, minimum, minimum + 1);
  return false;
}

// Byte count against the write quantity and the PDU size (fixed part `head` bytes), then the values.
bool TakeValues(DecodedRequest* out, int fc, const std::uint8_t* pdu, int size, int head,
                std::uint16_t quantity, std::span<std::uint16_t> values) {
  const int byte_count = pdu[head - 1];
  if (byte_count != 2 * quantity) {
    Refuse(out, Exception::kIllegalDataValue, "FC %02d: byte count %d does not match quantity %u", fc,
           byte_count, quantity);
    return false;
  }
  if (size != head + byte_count) {
    Refuse(out, Exception::kIllegalDataValue, "FC %02d: length %d does not match byte count %d (expected %d)",
           fc, size + 1, byte_count, head + byte_count + 1);
    return false;
  }
  if (values.size() < quantity) {  // a caller's bug: the values span must hold kMaxWriteQuantity
    Refuse(out, Exception::kServerFailure, "FC %02d: values span of %zu registers for quantity %u", fc,
           values.size(), quantity);
    return false;
  }
  for (int i = 0; i < quantity; ++i) values[i] = Be16(pdu + head + 2 * i);
  out->request.values = values.first(quantity);
  return true;
}

}  // namespace

Framing FrameAdu(std::span<const std::uint8_t> bytes, MbapHeader* header, int* total, char* reason,
                 int reason_size) {
  Say(reason, reason_size, "%s", "");
  const std::size_t n = bytes.size();
  MbapHeader h;
  if (n >= 2) h.transaction_id = Be16(&bytes[0]);
  if (n >= 4) {
    h.protocol_id = Be16(&bytes[2]);
    if (h.protocol_id != 0) {
      Say(reason, reason_size, "MBAP: protocol id %u, not 0 (Modbus)", h.protocol_id);
      if (header) *header = h;
      return Framing::kMalformed;
    }
  }
  if (n >= 6) {
    h.length = Be16(&bytes[4]);
    if (h.length < kMinLength || h.length > kMaxLength) {
      Say(reason, reason_size, "MBAP: length %u not in %d..%d", h.length, kMinLength, kMaxLength);
      if (header) *header = h;
      return Framing::kMalformed;
    }
    if (total) *total = 6 + h.length;
  }
  if (n >= static_cast<std::size_t>(kMbapBytes)) h.unit_id = bytes[6];
  if (header) *header = h;
  if (n < static_cast<std::size_t>(kMbapBytes) || n < 6u + h.length) return Framing::kNeedMore;
  return Framing::kComplete;
}

bool DecodeRequest(std::span<const std::uint8_t> adu, std::span<std::uint16_t> values, DecodedRequest* out) {
  *out = DecodedRequest{};
  int total = 0;
  const Framing f = FrameAdu(adu, &out->header, &total, out->reason, sizeof out->reason);
  if (f != Framing::kComplete) {
    if (f == Framing::kNeedMore)
      std::snprintf(out->reason, sizeof out->reason, "MBAP: ADU of %zu bytes, the header says %d", adu.size(),
                    total > 0 ? total : kMbapBytes);
    return false;
  }
  const std::uint8_t* pdu = adu.data() + kMbapBytes;
  const int size = total - kMbapBytes;  // >= 1: the length is at least 2
  Request& q = out->request;
  q.unit_id = out->header.unit_id;
  q.function = pdu[0];
  const int fc = q.function;
  switch (fc) {
    case 3:
    case 4:
      if (!PduSizeIs(out, fc, size, 5)) return true;
      q.address = Be16(pdu + 1);
      q.quantity = Be16(pdu + 3);
      return true;
    case 6:
      if (!PduSizeIs(out, fc, size, 5)) return true;
      if (values.empty()) {
        Refuse(out, Exception::kServerFailure, "%s", "FC 06: values span of 0 registers");
        return true;
      }
      q.address = Be16(pdu + 1);
      q.quantity = 1;
      values[0] = Be16(pdu + 3);
      q.values = values.first(1);
      return true;
    case 16:
      if (!PduAtLeast(out, fc, size, 6)) return true;
      q.address = Be16(pdu + 1);
      q.quantity = Be16(pdu + 3);
      TakeValues(out, fc, pdu, size, 6, q.quantity, values);
      return true;
    case 23: {
      if (!PduAtLeast(out, fc, size, 10)) return true;
      q.address = Be16(pdu + 1);
      q.quantity = Be16(pdu + 3);
      q.write_address = Be16(pdu + 5);
      const std::uint16_t write_quantity = Be16(pdu + 7);
      TakeValues(out, fc, pdu, size, 10, write_quantity, values);
      return true;
    }
    default:
      Refuse(out, Exception::kIllegalFunction, "function code 0x%02X not supported", fc);
      return true;
  }
}

}  // namespace seamhead::comms
