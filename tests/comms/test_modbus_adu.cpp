// Modbus TCP ADUs (comms/modbus_adu.h): framing of a byte stream (need more, complete, malformed), the
// decoding of every supported function code byte by byte, the exceptions malformed PDUs get, and decoded
// requests through ModbusServer::Handle.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <cstring>
#include <initializer_list>
#include <vector>

#include "comms/modbus_adu.h"

namespace seamhead::comms::test_modbus_adu {
namespace {

using Bytes = std::vector<std::uint8_t>;
using Values = std::array<std::uint16_t, kMaxWriteQuantity>;

void Put16(Bytes* b, int v) {
  b->push_back(static_cast<std::uint8_t>(v >> 8 & 0xFF));
  b->push_back(static_cast<std::uint8_t>(v & 0xFF));
}

// An ADU with the MBAP length that matches `pdu` (or `length` when >= 0).
Bytes Adu(std::uint16_t tid, std::uint8_t unit, const Bytes& pdu, int length = -1,
          std::uint16_t protocol = 0) {
  Bytes b;
  Put16(&b, tid);
  Put16(&b, protocol);
  Put16(&b, length >= 0 ? length : static_cast<int>(pdu.size()) + 1);
  b.push_back(unit);
  b.insert(b.end(), pdu.begin(), pdu.end());
  return b;
}

// PDU builders: function code, then 16-bit fields, then (writes) the byte count and the registers.
Bytes Pdu(std::uint8_t fc, std::initializer_list<int> fields) {
  Bytes b{fc};
  for (int f : fields) Put16(&b, f);
  return b;
}

Bytes WritePdu(std::uint8_t fc, std::initializer_list<int> fields, int byte_count,
               const std::vector<int>& regs) {
  Bytes b = Pdu(fc, fields);
  b.push_back(static_cast<std::uint8_t>(byte_count));
  for (int r : regs) Put16(&b, r);
  return b;
}

bool Contains(const char* text, const char* part) {
  return std::strstr(text, part) != nullptr;
}

DecodedRequest Decode(const Bytes& adu, Values* values) {
  DecodedRequest d;
  EXPECT_TRUE(DecodeRequest(adu, *values, &d)) << d.reason;
  return d;
}

// ---------------------------------------------------------------------------------------------------
// Framing.

TEST(ModbusAduFraming, NeedsMoreUntilTheWholeAduIsIn) {
  const Bytes adu = Adu(0x1234, 1, Pdu(3, {16, 32}));
  ASSERT_EQ(adu.size(), 12u);
  for (std::size_t n = 0; n < adu.size(); ++n) {
    MbapHeader h;
    int total = -1;
    EXPECT_EQ(FrameAdu({adu.data(), n}, &h, &total), Framing::kNeedMore) << n;
    EXPECT_EQ(total, n >= 6 ? 12 : -1) << n;  // known once the length field is in
  }
  MbapHeader h;
  int total = 0;
  char reason[64] = "x";
  EXPECT_EQ(FrameAdu(adu, &h, &total, reason, sizeof reason), Framing::kComplete);
  EXPECT_EQ(total, 12);
  EXPECT_STREQ(reason, "");
  EXPECT_EQ(h.transaction_id, 0x1234);
  EXPECT_EQ(h.protocol_id, 0);
  EXPECT_EQ(h.length, 6);
  EXPECT_EQ(h.unit_id, 1);
  EXPECT_EQ(FrameAdu(adu, nullptr, nullptr), Framing::kComplete);  // out pointers are optional
}

TEST(ModbusAduFraming, MalformedHeadersCannotBeResynchronised) {
  char reason[96];
  MbapHeader h;
  int total = 0;
  // Protocol id 1: malformed as soon as the protocol id is in.
  const Bytes p1 = Adu(1, 1, Pdu(3, {0, 1}), -1, 1);
  EXPECT_EQ(FrameAdu({p1.data(), 4}, &h, &total, reason, sizeof reason), Framing::kMalformed);
  EXPECT_EQ(FrameAdu(p1, &h, &total, reason, sizeof reason), Framing::kMalformed);
  EXPECT_TRUE(Contains(reason, "protocol id 1")) << reason;
  EXPECT_EQ(h.protocol_id, 1);
  for (int length : {0, 1, 255, 256, 0xFFFF}) {
    const Bytes b = Adu(1, 1, Pdu(3, {0, 1}), length);
    EXPECT_EQ(FrameAdu({b.data(), 6}, &h, &total, reason, sizeof reason), Framing::kMalformed) << length;
    EXPECT_EQ(FrameAdu(b, &h, &total, reason, sizeof reason), Framing::kMalformed) << length;
    EXPECT_TRUE(Contains(reason, "length")) << reason;
  }
  // The limits themselves are valid: length 2 (unit id + function code) and 254 (a 260-byte ADU).
  const Bytes two = Adu(1, 1, Bytes{3});
  EXPECT_EQ(FrameAdu(two, &h, &total), Framing::kComplete);
  EXPECT_EQ(total, 8);
  Bytes max = Adu(1, 1, Bytes(253, 0x10));
  EXPECT_EQ(FrameAdu(max, &h, &total), Framing::kComplete);
  EXPECT_EQ(total, kMaxAduBytes);
  EXPECT_EQ(FrameAdu({max.data(), max.size() - 1}, &h, &total), Framing::kNeedMore);
}

TEST(ModbusAduFraming, TwoAdusBackToBackInOneBuffer) {
  Bytes stream = Adu(7, 1, Pdu(3, {128, 16}));
  const Bytes second = Adu(8, 1, WritePdu(16, {416, 1}, 2, {3}));
  stream.insert(stream.end(), second.begin(), second.end());
  stream.insert(stream.end(), {0, 9, 0});  // the start of a third one

  Values v{};
  std::span<const std::uint8_t> rest = stream;
  int total = 0;
  ASSERT_EQ(FrameAdu(rest, nullptr, &total), Framing::kComplete);
  ASSERT_EQ(total, 12);
  DecodedRequest d;
  ASSERT_TRUE(DecodeRequest(rest.first(total), v, &d));  // only the first ADU's bytes
  EXPECT_EQ(d.exception, Exception::kNone) << d.reason;
  EXPECT_EQ(d.header.transaction_id, 7);
  EXPECT_EQ(d.request.function, 3);
  EXPECT_EQ(d.request.address, 128);
  EXPECT_EQ(d.request.quantity, 16);
  rest = rest.subspan(total);

  ASSERT_EQ(FrameAdu(rest, nullptr, &total), Framing::kComplete);
  ASSERT_EQ(total, 15);
  ASSERT_TRUE(DecodeRequest(rest, v, &d));  // bytes past the ADU are not looked at
  EXPECT_EQ(d.exception, Exception::kNone) << d.reason;
  EXPECT_EQ(d.header.transaction_id, 8);
  EXPECT_EQ(d.request.function, 16);
  ASSERT_EQ(d.request.values.size(), 1u);
  EXPECT_EQ(d.request.values[0], 3);
  rest = rest.subspan(total);
  EXPECT_EQ(FrameAdu(rest, nullptr, &total), Framing::kNeedMore);
  EXPECT_EQ(rest.size(), 3u);
}

// ---------------------------------------------------------------------------------------------------
// Decoding, function by function.

TEST(ModbusAduDecode, ReadHoldingAndInputRegisters) {
  Values v{};
  for (std::uint8_t fc : {3, 4}) {
    const DecodedRequest d = Decode(Adu(0xBEEF, 255, Pdu(fc, {0x0210, 0x007D})), &v);
    EXPECT_EQ(d.exception, Exception::kNone) << d.reason;
    EXPECT_EQ(d.header.transaction_id, 0xBEEF);
    EXPECT_EQ(d.request.unit_id, 255);
    EXPECT_EQ(d.request.function, fc);
    EXPECT_EQ(d.request.address, 0x0210);
    EXPECT_EQ(d.request.quantity, 125);
    EXPECT_TRUE(d.request.values.empty());
  }
}

TEST(ModbusAduDecode, WriteSingleRegister) {
  Values v{};
  const DecodedRequest d = Decode(Adu(1, 1, Pdu(6, {416, 0xA55A})), &v);
  EXPECT_EQ(d.exception, Exception::kNone) << d.reason;
  EXPECT_EQ(d.request.function, 6);
  EXPECT_EQ(d.request.address, 416);
  EXPECT_EQ(d.request.quantity, 1);
  ASSERT_EQ(d.request.values.size(), 1u);
  EXPECT_EQ(d.request.values[0], 0xA55A);
  EXPECT_EQ(d.request.values.data(), v.data());  // the values live in the caller's storage
}

TEST(ModbusAduDecode, WriteMultipleRegisters) {
  Values v{};
  const DecodedRequest d = Decode(Adu(2, 1, WritePdu(16, {96, 3}, 6, {0x0001, 0x0203, 0xFFFE})), &v);
  EXPECT_EQ(d.exception, Exception::kNone) << d.reason;
  EXPECT_EQ(d.request.function, 16);
  EXPECT_EQ(d.request.address, 96);
  EXPECT_EQ(d.request.quantity, 3);
  ASSERT_EQ(d.request.values.size(), 3u);
  EXPECT_EQ(d.request.values[0], 0x0001);
  EXPECT_EQ(d.request.values[1], 0x0203);
  EXPECT_EQ(d.request.values[2], 0xFFFE);
  // The largest write that fits an ADU: 123 registers.
  const std::vector<int> regs(kMaxWriteQuantity, 0x1234);
  const DecodedRequest big = Decode(Adu(3, 1, WritePdu(16, {64, kMaxWriteQuantity}, 246, regs)), &v);
  EXPECT_EQ(big.exception, Exception::kNone) << big.reason;
  EXPECT_EQ(big.request.values.size(), static_cast<std::size_t>(kMaxWriteQuantity));
}

TEST(ModbusAduDecode, ReadWriteMultipleRegisters) {
  Values v{};
  const DecodedRequest d = Decode(Adu(4, 1, WritePdu(23, {420, 118, 416, 1}, 2, {5})), &v);
  EXPECT_EQ(d.exception, Exception::kNone) << d.reason;
  EXPECT_EQ(d.request.function, 23);
  EXPECT_EQ(d.request.address, 420);
  EXPECT_EQ(d.request.quantity, 118);
  EXPECT_EQ(d.request.write_address, 416);
  ASSERT_EQ(d.request.values.size(), 1u);
  EXPECT_EQ(d.request.values[0], 5);
}

TEST(ModbusAduDecode, LengthMustMatchTheFunctionCode) {
  Values v{};
  struct Case {
    Bytes pdu;
    const char* reason;
  };
  const Case cases[] = {
      {Bytes{3, 0, 0, 0}, "FC 03: PDU of 4 bytes"},        // one byte short
      {Bytes{4, 0, 0, 0, 1, 0}, "FC 04: PDU of 6 bytes"},  // one byte too many
      {Bytes{3}, "FC 03: PDU of 1 bytes"},                 // the function code alone
      {Bytes{6, 0, 64, 0}, "FC 06: PDU of 4 bytes"},
      {Bytes{6, 0, 64, 0, 1, 0}, "FC 06: PDU of 6 bytes"},
      {Bytes{16, 0, 64, 0, 1}, "FC 16: PDU of 5 bytes"},  // no byte count
      {Bytes{23, 1, 164, 0, 1, 1, 160, 0}, "FC 23: PDU of 8 bytes"},
  };
  for (const Case& c : cases) {
    const DecodedRequest d = Decode(Adu(1, 1, c.pdu), &v);
    EXPECT_EQ(d.exception, Exception::kIllegalDataValue) << c.reason;
    EXPECT_TRUE(Contains(d.reason, c.reason)) << d.reason;
    EXPECT_EQ(std::strchr(d.reason, '\n'), nullptr);
  }
  // FC 16 with a byte count that matches the quantity, and one register more (or less) than it says.
  const DecodedRequest longer = Decode(Adu(1, 1, WritePdu(16, {64, 1}, 2, {0, 0})), &v);
  EXPECT_EQ(longer.exception, Exception::kIllegalDataValue);
  EXPECT_TRUE(Contains(longer.reason, "FC 16: length 11 does not match byte count 2 (expected 9)"))
      << longer.reason;
  const DecodedRequest shorter = Decode(Adu(1, 1, WritePdu(23, {0, 1, 416, 2}, 4, {0})), &v);
  EXPECT_EQ(shorter.exception, Exception::kIllegalDataValue);
  EXPECT_TRUE(Contains(shorter.reason, "FC 23: length 13 does not match byte count 4")) << shorter.reason;
}

TEST(ModbusAduDecode, ByteCountMustMatchTheQuantity) {
  Values v{};
  const DecodedRequest d16 = Decode(Adu(1, 1, WritePdu(16, {64, 3}, 5, {1, 2, 3})), &v);
  EXPECT_EQ(d16.exception, Exception::kIllegalDataValue);
  EXPECT_STREQ(d16.reason, "FC 16: byte count 5 does not match quantity 3");
  const DecodedRequest d23 = Decode(Adu(1, 1, WritePdu(23, {0, 1, 416, 1}, 4, {1, 2})), &v);
  EXPECT_EQ(d23.exception, Exception::kIllegalDataValue);
  EXPECT_STREQ(d23.reason, "FC 23: byte count 4 does not match quantity 1");
  // A quantity no byte count can hold (2 * 200 > 255).
  const DecodedRequest huge = Decode(Adu(1, 1, WritePdu(16, {64, 200}, 144, std::vector<int>(72, 0))), &v);
  EXPECT_EQ(huge.exception, Exception::kIllegalDataValue);
  EXPECT_TRUE(Contains(huge.reason, "byte count 144 does not match quantity 200")) << huge.reason;
}

TEST(ModbusAduDecode, TruncatedOrMalformedAdusCloseTheConnection) {
  Values v{};
  const Bytes adu = Adu(1, 1, WritePdu(16, {64, 2}, 4, {1, 2}));
  DecodedRequest d;
  for (std::size_t n = 0; n < adu.size(); ++n) EXPECT_FALSE(DecodeRequest({adu.data(), n}, v, &d)) << n;
  EXPECT_TRUE(Contains(d.reason, "the header says 17")) << d.reason;
  const Bytes p1 = Adu(1, 1, Pdu(3, {0, 1}), -1, 1);
  EXPECT_FALSE(DecodeRequest(p1, v, &d));
  EXPECT_TRUE(Contains(d.reason, "protocol id 1")) << d.reason;
  const Bytes l255 = Adu(1, 1, Pdu(3, {0, 1}), 255);
  EXPECT_FALSE(DecodeRequest(l255, v, &d));
  EXPECT_TRUE(Contains(d.reason, "length 255")) << d.reason;
}

TEST(ModbusAduDecode, UnknownFunctionCodesGetException01) {
  Values v{};
  for (int fc : {0x00, 0x01, 0x02, 0x05, 0x07, 0x08, 0x0F, 0x11, 0x14, 0x16, 0x18, 0x2B, 0x80, 0x83, 0xFF}) {
    const DecodedRequest d = Decode(Adu(1, 1, Pdu(static_cast<std::uint8_t>(fc), {0, 1})), &v);
    EXPECT_EQ(d.exception, Exception::kIllegalFunction) << fc;
    EXPECT_EQ(d.request.function, fc);
    char want[64];
    std::snprintf(want, sizeof want, "function code 0x%02X not supported", fc);
    EXPECT_STREQ(d.reason, want);
  }
  // 0x2B (encapsulated interface, read device identification) with its MEI type, and 0x07 alone.
  EXPECT_EQ(Decode(Adu(1, 1, Bytes{0x2B, 0x0E, 0x01, 0x00}), &v).exception, Exception::kIllegalFunction);
  EXPECT_EQ(Decode(Adu(1, 1, Bytes{0x07}), &v).exception, Exception::kIllegalFunction);
  EXPECT_EQ(Decode(Adu(1, 1, Bytes{0x11}), &v).exception, Exception::kIllegalFunction);
}

TEST(ModbusAduDecode, ValuesSpanTooSmallIsAServerFailure) {
  std::array<std::uint16_t, 2> small{};
  DecodedRequest d;
  ASSERT_TRUE(DecodeRequest(Adu(1, 1, WritePdu(16, {64, 3}, 6, {1, 2, 3})), small, &d));
  EXPECT_EQ(d.exception, Exception::kServerFailure);
  ASSERT_TRUE(DecodeRequest(Adu(1, 1, Pdu(6, {64, 1})), std::span<std::uint16_t>(), &d));
  EXPECT_EQ(d.exception, Exception::kServerFailure);
}

// ---------------------------------------------------------------------------------------------------
// Decoded requests through ModbusServer::Handle.

class ModbusAduServer : public ::testing::Test {
 protected:
  // Decodes `adu` (which must decode without an exception) and handles it.
  Response Run(const Bytes& adu) {
    DecodedRequest d;
    EXPECT_TRUE(DecodeRequest(adu, values_, &d)) << d.reason;
    EXPECT_EQ(d.exception, Exception::kNone) << d.reason;
    return server_.Handle(d.request, out_);
  }
  ModbusServer server_{ServerConfig{.unit_id = 1, .wrong_unit = UnitIdPolicy::kIgnore}};
  Values values_{};
  std::array<std::uint16_t, kMaxReadQuantity> out_{};
};

TEST_F(ModbusAduServer, ReadsAndWritesThatAreValid) {
  Response r = Run(Adu(1, 1, Pdu(3, {0, 8})));
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_EQ(r.read_count, 8);
  EXPECT_EQ(out_[0], kVendorId);
  EXPECT_EQ(out_[4], kMapVersion);
  r = Run(Adu(2, 1, Pdu(4, {addr::kStatus, 32})));
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_EQ(Crc16Words({out_.data(), 31}), out_[31]);
  r = Run(Adu(3, 1, Pdu(6, {addr::kJobId, 12})));
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_EQ(r.read_count, 0);
  r = Run(Adu(4, 1, WritePdu(23, {addr::kJobId, 1, addr::kPageIndex, 1}, 2, {1})));
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_EQ(r.read_count, 1);
  EXPECT_EQ(out_[0], 12);  // the staged job id
  r = Run(Adu(5, 1, Pdu(3, {addr::kPageIndex, 1})));
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_EQ(out_[0], 1);
}

TEST_F(ModbusAduServer, ReadsOfUnmappedAddressesGet02) {
  for (int a : {48, 63, 112, 127, static_cast<int>(addr::kEnd), 0xFFFF}) {
    const Response r = Run(Adu(1, 1, Pdu(3, {a, 1})));
    EXPECT_EQ(r.exception, Exception::kIllegalDataAddress) << a << ": " << r.reason;
    EXPECT_EQ(r.read_count, 0);
  }
  EXPECT_EQ(Run(Adu(1, 1, Pdu(4, {40, 10}))).exception, Exception::kIllegalDataAddress);  // runs into 48
  EXPECT_EQ(Run(Adu(1, 1, Pdu(3, {addr::kEnd - 2, 3}))).exception, Exception::kIllegalDataAddress);
  EXPECT_EQ(Run(Adu(1, 1, WritePdu(23, {100, 20, addr::kPageIndex, 1}, 2, {0}))).exception,
            Exception::kIllegalDataAddress);  // the read part runs into 112
}

TEST_F(ModbusAduServer, WritesToReadOnlyRegistersGet02AndChangeNothing) {
  ASSERT_TRUE(Run(Adu(1, 1, Pdu(3, {addr::kStatus, 32}))).ok());
  const auto before = out_;
  Response r = Run(Adu(1, 1, Pdu(6, {addr::kStatus, 1})));
  EXPECT_EQ(r.exception, Exception::kIllegalDataAddress);
  EXPECT_TRUE(Contains(r.reason, "status.word")) << r.reason;
  r = Run(Adu(1, 1, WritePdu(16, {0, 2}, 4, {1, 2})));
  EXPECT_EQ(r.exception, Exception::kIllegalDataAddress);
  EXPECT_TRUE(Contains(r.reason, "identity.vendor_id")) << r.reason;
  // A write that starts writable and runs into a reserved register: nothing of it is applied.
  r = Run(Adu(1, 1, WritePdu(16, {addr::kCommandArg, 2}, 4, {5, 5})));
  EXPECT_EQ(r.exception, Exception::kIllegalDataAddress);
  r = Run(Adu(1, 1, WritePdu(23, {0, 1, addr::kResultHeader, 1}, 2, {1})));
  EXPECT_EQ(r.exception, Exception::kIllegalDataAddress);
  ASSERT_TRUE(Run(Adu(1, 1, Pdu(3, {addr::kStatus, 32}))).ok());
  EXPECT_EQ(out_, before);
  ASSERT_TRUE(Run(Adu(1, 1, Pdu(3, {addr::kCommandArg, 1}))).ok());
  EXPECT_EQ(out_[0], 0);
}

TEST_F(ModbusAduServer, WrongQuantitiesGet03) {
  EXPECT_EQ(Run(Adu(1, 1, Pdu(3, {0, 0}))).exception, Exception::kIllegalDataValue);
  EXPECT_EQ(Run(Adu(1, 1, Pdu(4, {128, 126}))).exception, Exception::kIllegalDataValue);
  EXPECT_EQ(Run(Adu(1, 1, Pdu(3, {0, 0xFFFF}))).exception, Exception::kIllegalDataValue);
  EXPECT_EQ(Run(Adu(1, 1, WritePdu(16, {64, 0}, 0, {}))).exception, Exception::kIllegalDataValue);
  // FC 23: read quantity 0 or 126, write quantity 0 or 122 (121 at most).
  EXPECT_EQ(Run(Adu(1, 1, WritePdu(23, {420, 0, 416, 1}, 2, {0}))).exception, Exception::kIllegalDataValue);
  EXPECT_EQ(Run(Adu(1, 1, WritePdu(23, {128, 126, 416, 1}, 2, {0}))).exception, Exception::kIllegalDataValue);
  EXPECT_EQ(Run(Adu(1, 1, WritePdu(23, {420, 1, 416, 0}, 0, {}))).exception, Exception::kIllegalDataValue);
  // Larger write quantities (124 for FC 16, 122 for FC 23) do not fit an ADU: FrameAdu refuses their length.
  // A value out of its range is 03 too, naming the register.
  const Response r = Run(Adu(1, 1, Pdu(6, {addr::kWordOrder, 2})));
  EXPECT_EQ(r.exception, Exception::kIllegalDataValue);
  EXPECT_TRUE(Contains(r.reason, "config.word_order")) << r.reason;
}

TEST_F(ModbusAduServer, OtherUnitIdsAreIgnored) {
  const Response r = Run(Adu(1, 9, Pdu(3, {0, 1})));
  EXPECT_FALSE(r.respond);
  EXPECT_TRUE(Run(Adu(1, 0, Pdu(3, {0, 1}))).ok());
}

}  // namespace
}  // namespace seamhead::comms::test_modbus_adu
