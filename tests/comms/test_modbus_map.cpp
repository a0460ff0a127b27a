// The Modbus register map (comms/modbus_map.h): the YAML map equals the code table, encodings, CRC,
// the result image and its publish (no torn reads), request checks and the config transaction.
#include "comms/modbus_map.h"

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "modbus_fixtures.h"

namespace seamhead::comms::test_modbus_map {
namespace {

using Regs = std::array<std::uint16_t, kMaxReadQuantity>;

Response Read(ModbusServer& s, std::uint16_t address, std::uint16_t quantity, Regs* out, std::uint8_t fc = 3) {
  Request q;
  q.function = fc;
  q.address = address;
  q.quantity = quantity;
  return s.Handle(q, *out);
}

Response Write(ModbusServer& s, std::uint16_t address, std::vector<std::uint16_t> values, std::uint8_t fc = 16) {
  Request q;
  q.function = fc;
  q.address = address;
  q.quantity = static_cast<std::uint16_t>(values.size());
  q.values = values;
  Regs none{};
  return s.Handle(q, none);
}

std::vector<std::uint16_t> F32(float v, WordOrder o) {
  std::uint16_t r[2];
  PutF32(r, v, o);
  return {r[0], r[1]};
}

std::vector<std::uint16_t> Cat(std::initializer_list<std::vector<std::uint16_t>> parts) {
  std::vector<std::uint16_t> out;
  for (const auto& p : parts) out.insert(out.end(), p.begin(), p.end());
  return out;
}

bool CrcOk(const std::uint16_t* block, int n) { return Crc16Words({block, static_cast<std::size_t>(n - 1)}) == block[n - 1]; }

std::unique_ptr<ResultData> MakeResult(std::uint32_t scan_id, int points) {
  auto d = std::make_unique<ResultData>();
  test::FillResult(d.get(), scan_id, points);
  return d;
}

// ---------------------------------------------------------------------------------------------------

TEST(ModbusMap, YamlEqualsCodeTable) {
  const YAML::Node y = YAML::LoadFile(std::string(SEAMHEAD_SOURCE_DIR) + "/config/modbus_map.yaml");
  EXPECT_EQ(y["map_version"].as<int>(), kMapVersion);
  const YAML::Node blocks = y["blocks"];
  ASSERT_EQ(blocks.size(), Blocks().size());
  for (std::size_t i = 0; i < Blocks().size(); ++i) {
    const BlockRange& b = Blocks()[i];
    SCOPED_TRACE(b.name);
    EXPECT_EQ(blocks[i]["name"].as<std::string>(), b.name);
    EXPECT_EQ(blocks[i]["first"].as<int>(), b.first);
    EXPECT_EQ(blocks[i]["count"].as<int>(), b.count);
    EXPECT_EQ(blocks[i]["live"].as<bool>(), b.live);
  }
  const YAML::Node regs = y["registers"];
  ASSERT_EQ(regs.size(), RegisterMap().size());
  for (std::size_t i = 0; i < RegisterMap().size(); ++i) {
    const RegisterEntry& e = RegisterMap()[i];
    const YAML::Node n = regs[i];
    SCOPED_TRACE(e.name);
    EXPECT_EQ(n.size(), 13u);  // no key the code does not have
    EXPECT_EQ(n["name"].as<std::string>(), e.name);
    EXPECT_EQ(n["address"].as<int>(), e.address);
    EXPECT_EQ(n["count"].as<int>(), e.count);
    EXPECT_EQ(n["type"].as<std::string>(), RegTypeName(e.type));
    EXPECT_EQ(n["scale"].as<double>(), e.scale);
    EXPECT_EQ(n["access"].as<std::string>(), AccessName(e.access));
    EXPECT_EQ(n["block"].as<std::string>(), BlockName(e.block));
    EXPECT_EQ(n["repeat"].as<int>(), e.repeat);
    EXPECT_EQ(n["stride"].as<int>(), e.stride);
    EXPECT_EQ(n["min"].as<double>(), e.min);
    EXPECT_EQ(n["max"].as<double>(), e.max);
    EXPECT_EQ(n["unit"].as<std::string>(), e.unit);
    EXPECT_EQ(n["description"].as<std::string>(), e.description);
  }
}

// docs/modbus.md lists every register with its first address and its description, as the code table.
TEST(ModbusMap, DocumentListsEveryRegisterAsTheTable) {
  std::ifstream f(std::string(SEAMHEAD_SOURCE_DIR) + "/docs/modbus.md");
  ASSERT_TRUE(f.good());
  std::stringstream text;
  text << f.rdbuf();
  const std::string doc = text.str();
  for (const RegisterEntry& e : RegisterMap()) {
    const std::string name = std::string("| `") + e.name + "` |";
    const std::size_t at = doc.find(name);
    ASSERT_NE(at, std::string::npos) << e.name << " is not in docs/modbus.md";
    const std::size_t row = doc.rfind("\n| ", at) + 3;
    const std::string address = doc.substr(row, doc.find(' ', row) - row);
    EXPECT_EQ(address.substr(0, address.find('.')), std::to_string(e.address)) << e.name;
    const std::size_t end = doc.find('\n', at);
    EXPECT_NE(doc.substr(at, end - at).find(e.description), std::string::npos)
        << e.name << ": the document's meaning differs from the table's";
  }
}

TEST(ModbusMap, TableIsConsistent) {
  std::array<const char*, addr::kEnd> owner{};
  for (const RegisterEntry& e : RegisterMap()) {
    SCOPED_TRACE(e.name);
    const BlockRange* b = FindBlock(e.address);
    ASSERT_NE(b, nullptr);
    EXPECT_EQ(b->block, e.block);
    EXPECT_GT(e.scale, 0);
    EXPECT_EQ(e.repeat > 1, e.stride > 0);
    const int regs = e.count * RegisterWidth(e.type);
    for (int s = 0; s < e.repeat; ++s)
      for (int k = 0; k < regs; ++k) {
        const int a = e.address + s * e.stride + k;
        ASSERT_LT(a, b->first + b->count);
        EXPECT_EQ(owner[a], nullptr) << "register " << a << " also " << owner[a];
        owner[a] = e.name;
        int slot = -1, index = -1;
        EXPECT_EQ(FindEntry(static_cast<std::uint16_t>(a), &slot, &index), &e);
        EXPECT_EQ(slot, s);
        EXPECT_EQ(index, k / RegisterWidth(e.type));
      }
    if (e.access != Access::kRo) {
      EXPECT_LT(e.min, e.max);
    }
  }
  // A block a client checks (scan id + CRC) fits in one read.
  for (const BlockRange& b : Blocks())
    EXPECT_LE(b.block == Block::kPrimitives ? kPrimitiveSlotRegs : b.count, kMaxReadQuantity) << b.name;
  EXPECT_EQ(addr::kEnd, addr::kPathPage + kPageRegs);
}

TEST(ModbusEncoding, ThirtyTwoBitWordOrders) {
  std::uint16_t r[2];
  PutU32(r, 0x12345678u, WordOrder::kABCD);
  EXPECT_EQ(r[0], 0x1234);
  EXPECT_EQ(r[1], 0x5678);
  EXPECT_EQ(GetU32(r, WordOrder::kABCD), 0x12345678u);
  PutU32(r, 0x12345678u, WordOrder::kCDAB);
  EXPECT_EQ(r[0], 0x5678);
  EXPECT_EQ(r[1], 0x1234);
  EXPECT_EQ(GetU32(r, WordOrder::kCDAB), 0x12345678u);
  for (WordOrder o : {WordOrder::kABCD, WordOrder::kCDAB}) {
    for (std::int32_t v : {0, 1, -1, -123456789, INT32_MIN, INT32_MAX}) {
      PutI32(r, v, o);
      EXPECT_EQ(GetI32(r, o), v);
    }
    for (float v : {0.0f, -1.5f, 3.14159f, 1e-30f, -6.5e12f}) {
      PutF32(r, v, o);
      EXPECT_EQ(GetF32(r, o), v);
    }
    PutF32(r, __builtin_nanf(""), o);
    EXPECT_TRUE(std::isnan(GetF32(r, o)));
  }
  PutF32(r, -1.5f, WordOrder::kABCD);  // IEEE-754: 0xBFC00000
  EXPECT_EQ(r[0], 0xBFC0);
  EXPECT_EQ(r[1], 0x0000);
}

TEST(ModbusEncoding, SignedAndScaledIntegers) {
  EXPECT_EQ(ScaleI16(-1.23, 0.01), -123);
  EXPECT_EQ(ScaleI16(1.234, 0.01), 123);
  EXPECT_EQ(ScaleI16(-0.6, 0.0001), -6000);
  EXPECT_EQ(ScaleI16(1e9, 0.01), 32767);    // saturated
  EXPECT_EQ(ScaleI16(-1e9, 0.01), -32767);  // -32768 is kept for "not measured"
  EXPECT_EQ(ScaleI16(std::nan(""), 0.01), kI16NotMeasured);
  EXPECT_EQ(ScaleU16(0.8765, 0.0001), 8765);
  EXPECT_EQ(ScaleU16(-3, 1), 0);
  EXPECT_EQ(ToI16(FromI16(-123)), -123);
  EXPECT_EQ(FromI16(-1), 0xFFFF);
  RegisterEntry gap = RegisterMap()[0];
  for (const RegisterEntry& e : RegisterMap()) {
    if (std::strcmp(e.name, "point.gap_mm") == 0) gap = e;
  }
  const std::uint16_t raw = FromI16(ScaleI16(-2.57, gap.scale));
  EXPECT_NEAR(ReadValue(gap, &raw, WordOrder::kABCD), -2.57, 1e-9);
}

TEST(ModbusCrc, KnownVectors) {
  const char* check = "123456789";
  EXPECT_EQ(Crc16({reinterpret_cast<const std::uint8_t*>(check), 9}), 0x4B37);
  // A Modbus RTU frame: 01 03 00 00 00 0A, CRC sent C5 CD (low byte first).
  const std::uint8_t frame[] = {0x01, 0x03, 0x00, 0x00, 0x00, 0x0A};
  EXPECT_EQ(Crc16(frame), 0xCDC5);
  // Words go high byte first, as on the wire.
  const std::uint16_t words[] = {0x3132, 0x3334, 0x3536, 0x3738};
  EXPECT_EQ(Crc16Words(words), Crc16({reinterpret_cast<const std::uint8_t*>(check), 8}));
  EXPECT_EQ(Crc16({}), 0xFFFF);
}

// ---------------------------------------------------------------------------------------------------

TEST(ModbusServer, IdentityAndPublishedResult) {
  for (WordOrder o : {WordOrder::kABCD, WordOrder::kCDAB}) {
    SCOPED_TRACE(static_cast<int>(o));
    ModbusServer s({.unit_id = 1, .firmware_version = 0x000200}, {.word_order = o});
    Regs r{};
    Request q;
    q.unit_id = 1, q.function = 4, q.address = 0, q.quantity = 8;
    ASSERT_TRUE(s.Handle(q, r).ok());
    EXPECT_EQ(r[0], kVendorId);
    EXPECT_EQ(GetU32(&r[2], o), 0x000200u);
    EXPECT_EQ(r[4], kMapVersion);

    const auto d = MakeResult(42, 20);
    s.Publish(*d);
    ASSERT_TRUE(Read(s, addr::kResultHeader, 32, &r).ok());  // header + depth in one read
    EXPECT_TRUE(CrcOk(&r[0], 16));
    EXPECT_TRUE(CrcOk(&r[16], 16));
    EXPECT_EQ(GetU32(&r[0], o), 42u);
    EXPECT_EQ(r[2], 1);
    EXPECT_EQ(GetU32(&r[4], o), 100042u);
    EXPECT_EQ(r[6], 2);
    EXPECT_EQ(r[8], 20);
    EXPECT_EQ(r[9], 3);  // 20 points, 7 per page
    EXPECT_EQ(r[10], 812);
    EXPECT_EQ(GetU32(&r[16], o), 42u);
    EXPECT_EQ(GetF32(&r[18], o), 530.5f);
    EXPECT_EQ(GetF32(&r[22], o), 601.125f);
    EXPECT_EQ(r[24], 8765);

    ASSERT_TRUE(Read(s, addr::kPrimitives + kPrimitiveSlotRegs, kPrimitiveSlotRegs, &r).ok());
    EXPECT_TRUE(CrcOk(r.data(), kPrimitiveSlotRegs));
    EXPECT_EQ(r[2], 1);
    EXPECT_EQ(r[3], static_cast<int>(PrimitiveType::kCylinder));
    EXPECT_EQ(GetF32(&r[8 + 2 * 6], o), 40.0f);  // radius: params[6]

    // FC 23: select page 2 and read it in one transaction.
    Request rw;
    rw.unit_id = 0, rw.function = 23, rw.address = addr::kPathPage, rw.quantity = kPageRegs;
    rw.write_address = addr::kPageIndex;
    const std::uint16_t page2[] = {2};
    rw.values = page2;
    ASSERT_TRUE(s.Handle(rw, r).ok()) << s.Handle(rw, r).reason;
    EXPECT_TRUE(CrcOk(r.data(), kPageRegs));
    EXPECT_EQ(GetU32(&r[0], o), 42u);
    EXPECT_EQ(r[2], 2);
    EXPECT_EQ(r[3], 6);  // points 14..19
    EXPECT_EQ(r[4], 14);
    const std::uint16_t* p = &r[kPageHeaderRegs + kPathPointRegs];  // point 15
    EXPECT_EQ(GetF32(p, o), 15.5f);
    EXPECT_EQ(GetF32(p + 2, o), -42.0f);
    EXPECT_EQ(ToI16(p[6]), 6000);
    EXPECT_EQ(ToI16(p[7]), -8000);
    EXPECT_EQ(ToI16(p[11]), 10000);
    EXPECT_EQ(ToI16(p[12]), 123);
    EXPECT_EQ(ToI16(p[13]), -47);
    EXPECT_EQ(p[14], 9000);
    EXPECT_EQ(p[15], 0x0100);
    EXPECT_EQ(ToI16(r[kPageHeaderRegs + 12]), kI16NotMeasured);  // point 14: gap not measured
    // A page past the path: empty, but with its scan id, index and a valid CRC.
    ASSERT_TRUE(Write(s, addr::kPageIndex, {100}, 6).ok());
    ASSERT_TRUE(Read(s, addr::kPathPage, kPageRegs, &r).ok());
    EXPECT_TRUE(CrcOk(r.data(), kPageRegs));
    EXPECT_EQ(r[2], 100);
    EXPECT_EQ(r[3], 0);
    // Status block: scan id and CRC.
    ASSERT_TRUE(Read(s, addr::kStatus, 32, &r).ok());
    EXPECT_TRUE(CrcOk(r.data(), 32));
    EXPECT_EQ(GetU32(&r[14], o), 42u);
    EXPECT_TRUE(r[0] & status_bit::kResultReady);
  }
}

TEST(ModbusServer, StatusWordAndOverwrittenResults) {
  ModbusServer s({});
  HeadStatus st;
  st.state = HeadState::kCapturing;
  st.ready = true;
  st.exposure_done = true;
  st.heartbeat = 77;
  st.fault_count = 2;
  s.SetStatus(st);
  Regs r{};
  ASSERT_TRUE(Read(s, addr::kStatus, 8, &r).ok());
  EXPECT_EQ(r[0], status_bit::kReady | status_bit::kBusy | status_bit::kExposureDone | status_bit::kModbusControl);
  EXPECT_EQ(r[1], 2);
  EXPECT_EQ(r[3], 77);
  EXPECT_EQ(r[4], 2);
  const auto d = MakeResult(1, 3);
  s.Publish(*d);
  s.Publish(*d);  // the first was never read
  EXPECT_EQ(s.overwritten_results(), 1);
  ASSERT_TRUE(Read(s, addr::kResultHeader, 2, &r).ok());
  s.Publish(*d);
  EXPECT_EQ(s.overwritten_results(), 1);
  ASSERT_TRUE(Read(s, addr::kStatus, 8, &r).ok());
  EXPECT_EQ(r[5], 1);
}

TEST(ModbusServer, CommandsWithPose) {
  ModbusServer s({});
  const WordOrder o = WordOrder::kABCD;
  // One FC 16 write of the whole command: code, seq, arg, reserved? No: 67 is reserved, so write 64..66
  // and 68..81 — the pose first, then the command that uses it.
  const auto pose = Cat({F32(100, o), F32(-200, o), F32(300.5f, o), F32(0.7071068f, o), F32(0, o),
                         F32(0.7071068f, o), F32(0, o)});
  ASSERT_TRUE(Write(s, addr::kFlangePose, pose).ok());
  Response w = Write(s, addr::kCommandReg, {1, 5, 0});
  ASSERT_TRUE(w.ok()) << w.reason;
  Command c;
  ASSERT_TRUE(s.TakeCommand(&c));
  EXPECT_EQ(c.code, CommandCode::kTrigger);
  EXPECT_EQ(c.seq, 5);
  EXPECT_EQ(c.flange_pose[2], 300.5f);
  EXPECT_FALSE(s.TakeCommand(&c));
  // The same sequence number again (a TCP retry): accepted, not run again.
  EXPECT_TRUE(Write(s, addr::kCommandReg, {1, 5, 0}).ok());
  EXPECT_FALSE(s.TakeCommand(&c));
  // Select job, then another command before the firmware took it: busy; abort still goes through.
  EXPECT_TRUE(Write(s, addr::kCommandReg, {4, 6, 12}).ok());
  Response busy = Write(s, addr::kCommandReg, {1, 7, 0});
  EXPECT_EQ(busy.exception, Exception::kServerBusy);
  EXPECT_TRUE(Write(s, addr::kCommandReg, {2, 8, 0}).ok());
  ASSERT_TRUE(s.TakeCommand(&c));
  EXPECT_EQ(c.code, CommandCode::kAbort);
  Regs r{};
  ASSERT_TRUE(Read(s, addr::kStatus, 10, &r).ok());
  EXPECT_EQ(r[7], 8);
  EXPECT_EQ(r[8], 2);
}

TEST(ModbusRequests, EveryBadRequestGetsItsException) {
  ModbusServer s({.unit_id = 1, .wrong_unit = UnitIdPolicy::kIgnore});
  Regs r{};
  Request q;
  q.unit_id = 9, q.function = 3, q.address = 0, q.quantity = 1;
  Response a = s.Handle(q, r);
  EXPECT_FALSE(a.respond);
  ModbusServer refusing({.unit_id = 3, .wrong_unit = UnitIdPolicy::kRefuse});
  a = refusing.Handle(q, r);
  EXPECT_TRUE(a.respond);
  EXPECT_EQ(a.exception, Exception::kGatewayTargetFailed);
  q.unit_id = 255;  // Modbus TCP: "this device"
  EXPECT_TRUE(s.Handle(q, r).ok());
  q.unit_id = 1;

  const auto expect = [&](Request req, Exception e, const char* in_reason = nullptr) {
    req.unit_id = 1;
    const Response res = s.Handle(req, r);
    EXPECT_EQ(res.exception, e) << "fc " << int(req.function) << " @" << req.address << ": " << res.reason;
    if (in_reason) {
      EXPECT_NE(std::strstr(res.reason, in_reason), nullptr) << res.reason;
    }
  };
  Request fc5 = q;
  fc5.function = 5;
  expect(fc5, Exception::kIllegalFunction);
  Request big = q;
  big.quantity = 126;
  expect(big, Exception::kIllegalDataValue);
  big.quantity = 0;
  expect(big, Exception::kIllegalDataValue);
  Request hole = q;
  hole.address = 48, hole.quantity = 1;
  expect(hole, Exception::kIllegalDataAddress);
  Request span_hole = q;
  span_hole.address = 40, span_hole.quantity = 10;  // 48 is not mapped
  expect(span_hole, Exception::kIllegalDataAddress);
  Request past = q;
  past.address = addr::kEnd - 2, past.quantity = 3;
  expect(past, Exception::kIllegalDataAddress);
  Request wrap = q;
  wrap.address = 65535, wrap.quantity = 2;
  expect(wrap, Exception::kIllegalDataAddress);

  std::vector<std::uint16_t> v(124, 0);
  Request w;
  w.function = 16, w.address = addr::kCommand, w.quantity = 124, w.values = v;
  expect(w, Exception::kIllegalDataValue);
  w.quantity = 2;  // values do not match the quantity
  expect(w, Exception::kIllegalDataValue);
  std::uint16_t one[] = {0};
  Request ro;
  ro.function = 6, ro.address = addr::kStatus, ro.quantity = 1, ro.values = one;
  expect(ro, Exception::kIllegalDataAddress, "status.word");
  ro.address = addr::kCommand + 3;  // reserved inside the command block
  expect(ro, Exception::kIllegalDataAddress);
  std::uint16_t nine[] = {9};
  Request code;
  code.function = 6, code.address = addr::kCommandReg, code.quantity = 1, code.values = nine;
  expect(code, Exception::kIllegalDataValue, "command.code");
  const auto near10 = F32(10, WordOrder::kABCD);
  Request nr;
  nr.function = 16, nr.address = addr::kNearMm, nr.quantity = 2, nr.values = near10;
  expect(nr, Exception::kIllegalDataValue, "config.near_mm");
  const auto nan = F32(__builtin_nanf(""), WordOrder::kABCD);
  nr.values = nan;
  expect(nr, Exception::kIllegalDataValue, "config.near_mm");
  std::uint16_t page_far[] = {static_cast<std::uint16_t>(kMaxPathPages)};
  Request pg;
  pg.function = 6, pg.address = addr::kPageIndex, pg.quantity = 1, pg.values = page_far;
  expect(pg, Exception::kIllegalDataValue, "path.page_index");
  // A trigger with a quaternion that is not unit.
  const auto half = F32(0.5f, WordOrder::kABCD);
  ASSERT_TRUE(Write(s, addr::kFlangePose + 6, std::vector<std::uint16_t>(half.begin(), half.end())).ok());
  std::uint16_t trig[] = {1, 1};
  Request t;
  t.function = 16, t.address = addr::kCommandReg, t.quantity = 2, t.values = trig;
  expect(t, Exception::kIllegalDataValue, "quaternion");
  // Control held by another source: refused with 04.
  HeadStatus st;
  st.command_source = CommandSource::kDigitalIo;
  s.SetStatus(st);
  std::uint16_t abort[] = {2, 2};
  t.values = abort;
  expect(t, Exception::kServerFailure, "control");
  // FC 23: bad read quantity 03, write to read-only 02.
  std::uint16_t zero[] = {0};
  Request rw;
  rw.function = 23, rw.address = 0, rw.quantity = 126, rw.write_address = addr::kPageIndex, rw.values = zero;
  expect(rw, Exception::kIllegalDataValue);
  rw.quantity = 4, rw.write_address = addr::kStatus;
  expect(rw, Exception::kIllegalDataAddress);
  // Output span too small: 04, never a write past it.
  Request small = q;
  small.quantity = 10;
  std::uint16_t tiny[4];
  EXPECT_EQ(s.Handle(small, tiny).exception, Exception::kServerFailure);
}

TEST(ModbusConfig, TransactionAppliesAllOrNothing) {
  ModbusServer s({});
  const ActiveConfig before = s.active_config();
  Regs r{};
  const WordOrder o = WordOrder::kABCD;
  // One write: word order, job, near > far, commit: refused as a whole.
  Response w = Write(s, addr::kConfig, Cat({{0, 17}, F32(700, o), F32(520, o), {1}}));
  EXPECT_EQ(w.exception, Exception::kIllegalDataValue);
  EXPECT_NE(std::strstr(w.reason, "config.far_mm"), nullptr) << w.reason;
  EXPECT_EQ(s.active_config().job_id, before.job_id);
  EXPECT_EQ(s.active_config().near_mm, before.near_mm);
  ASSERT_TRUE(Read(s, addr::kConfig, 6, &r).ok());
  EXPECT_EQ(r[1], before.job_id);  // nothing staged either
  EXPECT_EQ(GetF32(&r[2], o), before.near_mm);
  ASSERT_TRUE(Read(s, addr::kStatus, 16, &r).ok());
  EXPECT_EQ(r[11], static_cast<int>(ConfigStatus::kRejected));
  EXPECT_EQ(r[12], addr::kFarMm);

  // Staged register by register: nothing active until the commit; half a float is fine while staged.
  const auto near = F32(300, o), far = F32(900, o);
  ASSERT_TRUE(Write(s, addr::kJobId, {17}, 6).ok());
  ASSERT_TRUE(Write(s, addr::kNearMm, {near[0]}, 6).ok());
  ASSERT_TRUE(Write(s, addr::kNearMm + 1, {near[1]}, 6).ok());
  ASSERT_TRUE(Write(s, addr::kFarMm, far).ok());
  EXPECT_EQ(s.active_config().job_id, before.job_id);
  ASSERT_TRUE(Read(s, addr::kStatus, 16, &r).ok());
  EXPECT_EQ(r[11], static_cast<int>(ConfigStatus::kPending));
  EXPECT_TRUE(r[0] & status_bit::kConfigPending);
  ASSERT_TRUE(Write(s, addr::kConfigCommit, {1}, 6).ok());
  EXPECT_EQ(s.active_config().job_id, 17);
  EXPECT_EQ(s.active_config().near_mm, 300.0f);
  EXPECT_EQ(s.active_config().far_mm, 900.0f);
  ASSERT_TRUE(Read(s, addr::kStatus, 16, &r).ok());
  EXPECT_EQ(r[11], static_cast<int>(ConfigStatus::kApplied));
  EXPECT_EQ(r[12], 0xFFFF);

  // Discard: staged values go back to the active ones.
  ASSERT_TRUE(Write(s, addr::kJobId, {5}, 6).ok());
  ASSERT_TRUE(Write(s, addr::kConfigCommit, {2}, 6).ok());
  ASSERT_TRUE(Read(s, addr::kConfig, 2, &r).ok());
  EXPECT_EQ(r[1], 17);
  EXPECT_EQ(s.active_config().job_id, 17);
}

TEST(ModbusConfig, WordOrderSwitchReordersThePublishedImage) {
  ModbusServer s({.firmware_version = 0x00010203});
  const auto d = MakeResult(0x00012345, 9);
  s.Publish(*d);
  // Switching to CDAB: the config values of the same write are in the new order.
  const WordOrder n = WordOrder::kCDAB;
  ASSERT_TRUE(Write(s, addr::kConfig, Cat({{1, 2}, F32(500, n), F32(800, n), {1}})).ok());
  EXPECT_EQ(s.active_config().word_order, n);
  EXPECT_EQ(s.active_config().near_mm, 500.0f);
  Regs r{};
  ASSERT_TRUE(Read(s, addr::kResultHeader, 32, &r).ok());
  EXPECT_TRUE(CrcOk(&r[0], 16));
  EXPECT_TRUE(CrcOk(&r[16], 16));
  EXPECT_EQ(GetU32(&r[0], n), 0x00012345u);
  EXPECT_EQ(GetF32(&r[18], n), 530.5f);
  ASSERT_TRUE(Write(s, addr::kPageIndex, {1}, 6).ok());
  ASSERT_TRUE(Read(s, addr::kPathPage, kPageRegs, &r).ok());
  EXPECT_TRUE(CrcOk(r.data(), kPageRegs));
  EXPECT_EQ(GetF32(&r[kPageHeaderRegs], n), 7.5f);
  ASSERT_TRUE(Read(s, 0, 4, &r).ok());
  EXPECT_EQ(GetU32(&r[2], n), 0x00010203u);
  ASSERT_TRUE(Read(s, addr::kConfig, 6, &r).ok());
  EXPECT_EQ(GetF32(&r[2], n), 500.0f);
  // The next result is encoded in the new order as well.
  const auto d2 = MakeResult(77, 1);
  s.Publish(*d2);
  ASSERT_TRUE(Read(s, addr::kResultHeader, 2, &r).ok());
  EXPECT_EQ(GetU32(&r[0], n), 77u);
}

TEST(ModbusPublish, ReaderNeverSeesATornImage) {
  ModbusServer s({});
  std::vector<std::unique_ptr<ResultData>> results;
  for (int i = 0; i < 4; ++i) results.push_back(MakeResult(1000 + i, 30 + 7 * i));
  std::atomic<bool> done{false};
  std::atomic<int> published{0}, reads_done{0};
  // The writer starts once the reader reads; after each publish it waits until the reader has begun
  // another read, so that the reader sees many results and its reads overlap the next publish however the
  // threads are scheduled (a burst of publishes while the reader was descheduled once showed it one id).
  std::thread writer([&] {
    while (reads_done.load() == 0) std::this_thread::yield();
    for (int i = 0; i < 150; ++i) {
      ResultData& d = *results[i % results.size()];
      d.scan_id = static_cast<std::uint32_t>(i + 1);
      for (int k = 0; k < d.path_point_count; ++k) d.points[k].y_mm = -static_cast<float>(i + 1);
      s.Publish(d);
      published.store(i + 1);
      const int seen = reads_done.load();
      const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(2);  // reader gone: go on
      while (reads_done.load() == seen && std::chrono::steady_clock::now() < until) std::this_thread::yield();
    }
    done = true;
  });
  int reads = 0, torn = 0, bad_crc = 0;
  std::uint32_t last = 0, distinct = 0;
  Regs r{};
  while (!done.load()) {
    // Header + depth + first primitive slot words in one read: one scan id throughout.
    ASSERT_TRUE(Read(s, addr::kResultHeader, 64, &r).ok());
    const std::uint32_t id = GetU32(&r[0], WordOrder::kABCD);
    if (!CrcOk(&r[0], 16) || !CrcOk(&r[16], 16) || !CrcOk(&r[32], 32)) ++bad_crc;
    if (GetU32(&r[16], WordOrder::kABCD) != id || GetU32(&r[32], WordOrder::kABCD) != id) ++torn;
    if (id != last) ++distinct, last = id;
    // A page (FC 23 with its page index): CRC and scan id of its points.
    Request rw;
    rw.function = 23, rw.address = addr::kPathPage, rw.quantity = kPageRegs, rw.write_address = addr::kPageIndex;
    const std::uint16_t page[] = {static_cast<std::uint16_t>(reads % 5)};
    rw.values = page;
    ASSERT_TRUE(s.Handle(rw, r).ok());
    if (!CrcOk(r.data(), kPageRegs)) ++bad_crc;
    const std::uint32_t pid = GetU32(&r[0], WordOrder::kABCD);
    for (int k = 0; k < r[3]; ++k)
      if (GetF32(&r[kPageHeaderRegs + k * kPathPointRegs + 2], WordOrder::kABCD) != -static_cast<float>(pid)) ++torn;
    reads_done.store(++reads);
  }
  writer.join();
  EXPECT_EQ(torn, 0);
  EXPECT_EQ(bad_crc, 0);
  EXPECT_GT(distinct, 50u) << reads << " reads";
  EXPECT_GE(published.load(), 150);
}

}  // namespace
}  // namespace seamhead::comms::test_modbus_map
