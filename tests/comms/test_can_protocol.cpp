// The CAN protocol as pure code: the frame table against config/seamhead.dbc (a small DBC reader here),
// every frame round-tripping bit-exactly, receive classification, error frames, the result stream and its
// CRC, and the independent Python decoder (tests/comms/dbc_decode.py) on a candump log written here.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <random>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "comms/can_protocol.h"

namespace seamhead::comms::can::test_can_protocol {
namespace {

// ---------------------------------------------------------------------------------------------------
// A small DBC reader: BO_ and SG_ lines only.

struct DbcSignal {
  std::string name, unit;
  int start = 0, length = 0;
  bool intel = true, is_signed = false;
  double scale = 1, offset = 0, min = 0, max = 0;
};
struct DbcMessage {
  std::uint32_t id = 0;
  std::string name, sender;
  int dlc = 0;
  std::vector<DbcSignal> signals;
};

std::vector<DbcMessage> ReadDbc(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in) << path;
  const std::regex bo(R"(^BO_\s+(\d+)\s+(\w+)\s*:\s*(\d+)\s+(\w+))");
  const std::regex sg(
      R"(^SG_\s+(\w+)\s*:\s*(\d+)\|(\d+)@([01])([+-])\s*\(([-+0-9.eE]+),([-+0-9.eE]+)\)\s*\[([-+0-9.eE]+)\|([-+0-9.eE]+)\]\s*\"([^\"]*)\")");
  std::vector<DbcMessage> out;
  std::string line;
  bool in_message = false;
  while (std::getline(in, line)) {
    const auto b = line.find_first_not_of(" \t");
    line = b == std::string::npos ? "" : line.substr(b);
    std::smatch m;
    if (std::regex_search(line, m, bo)) {
      out.push_back({static_cast<std::uint32_t>(std::stoul(m[1])), m[2], m[4], std::stoi(m[3]), {}});
      in_message = true;
    } else if (line.rfind("SG_", 0) == 0) {
      EXPECT_TRUE(in_message) << line;
      EXPECT_TRUE(std::regex_search(line, m, sg)) << "cannot read: " << line;
      if (!in_message || m.empty()) continue;
      DbcSignal s;
      s.name = m[1];
      s.start = std::stoi(m[2]);
      s.length = std::stoi(m[3]);
      s.intel = m[4] == "1";
      s.is_signed = m[5] == "-";
      s.scale = std::stod(m[6]);
      s.offset = std::stod(m[7]);
      s.min = std::stod(m[8]);
      s.max = std::stod(m[9]);
      s.unit = m[10];
      out.back().signals.push_back(s);
    } else if (!line.empty()) {
      in_message = false;
    }
  }
  return out;
}

const std::string kDbcPath = std::string(SEAMHEAD_SOURCE_DIR) + "/config/seamhead.dbc";

TEST(CanDbc, CodeTableMatchesTheDbc) {
  const std::vector<DbcMessage> dbc = ReadDbc(kDbcPath);
  ASSERT_EQ(dbc.size(), Messages().size());
  for (const MessageSpec& m : Messages()) {
    SCOPED_TRACE(m.name);
    const DbcMessage* d = nullptr;
    for (const DbcMessage& x : dbc)
      if (x.name == m.name) d = &x;
    ASSERT_NE(d, nullptr) << "not in the DBC";
    EXPECT_EQ(d->id, m.base + 1u) << "the DBC describes node id 1";
    EXPECT_EQ(d->dlc, m.dlc);
    EXPECT_EQ(d->sender, m.direction == Direction::kToHead ? "PLC" : "HEAD");
    ASSERT_EQ(d->signals.size(), m.signals.size());
    for (std::size_t i = 0; i < m.signals.size(); ++i) {
      const SignalSpec& s = m.signals[i];
      const DbcSignal& t = d->signals[i];
      SCOPED_TRACE(s.name);
      EXPECT_EQ(t.name, s.name);
      EXPECT_EQ(t.start, s.start);
      EXPECT_EQ(t.length, s.length);
      EXPECT_TRUE(t.intel);
      EXPECT_EQ(t.is_signed, s.is_signed);
      EXPECT_DOUBLE_EQ(t.scale, s.scale);
      EXPECT_EQ(t.offset, 0);
      EXPECT_EQ(t.unit, s.unit);
      // The DBC range is inside what the bits can hold.
      const double lo = s.is_signed ? -std::ldexp(1, s.length - 1) : 0;
      const double hi = s.is_signed ? std::ldexp(1, s.length - 1) - 1 : std::ldexp(1, s.length) - 1;
      EXPECT_GE(t.min, lo * s.scale - 1e-9);
      EXPECT_LE(t.max, hi * s.scale + 1e-9);
    }
  }
}

TEST(CanDbc, SignalsFitTheFrameAndDoNotOverlap) {
  for (const MessageSpec& m : Messages()) {
    std::uint64_t used = 0;
    for (const SignalSpec& s : m.signals) {
      SCOPED_TRACE(std::string(m.name) + "." + s.name);
      ASSERT_GE(s.length, 1);
      ASSERT_LE(s.start + s.length, m.dlc * 8);
      const std::uint64_t bits = (s.length == 64 ? ~0ull : ((1ull << s.length) - 1)) << s.start;
      EXPECT_EQ(used & bits, 0u) << "overlaps";
      used |= bits;
    }
  }
}

TEST(CanDbc, IdsOfAllNodesNeverCollide) {
  std::vector<std::uint32_t> ids;
  for (int n = kMinNodeId; n <= kMaxNodeId; ++n)
    for (const MessageSpec& m : Messages()) ids.push_back(m.base + n);
  std::sort(ids.begin(), ids.end());
  EXPECT_EQ(std::adjacent_find(ids.begin(), ids.end()), ids.end());
  EXPECT_LE(ids.back(), 0x7FFu);
  std::uint8_t node = 0;
  const MessageSpec* m = FindMessageAnyNode(base::kSeamPointDir + 65, &node);
  ASSERT_NE(m, nullptr);
  EXPECT_STREQ(m->name, "SeamPointDir");
  EXPECT_EQ(node, 65);
}

// ---------------------------------------------------------------------------------------------------
// Bits and frames.

TEST(CanFrames, EverySignalRoundTripsAndTouchesOnlyItsBits) {
  std::mt19937 rng(7);
  for (const MessageSpec& m : Messages()) {
    for (const SignalSpec& s : m.signals) {
      SCOPED_TRACE(std::string(m.name) + "." + s.name);
      for (int trial = 0; trial < 50; ++trial) {
        Frame f;
        for (auto& b : f.data) b = static_cast<std::uint8_t>(rng());
        const Frame before = f;
        const std::int64_t lo = s.is_signed ? -(std::int64_t{1} << (s.length - 1)) : 0;
        const std::int64_t hi =
            s.is_signed ? (std::int64_t{1} << (s.length - 1)) - 1 : (std::int64_t{1} << s.length) - 1;
        std::int64_t raw = lo + static_cast<std::int64_t>(rng() % static_cast<std::uint64_t>(hi - lo + 1));
        if (trial == 0) raw = lo;
        if (trial == 1) raw = hi;
        SetRaw(&f, s, raw);
        EXPECT_EQ(GetRaw(f, s), raw);
        // Only the signal's bits changed.
        for (int bit = 0; bit < 64; ++bit) {
          if (bit >= s.start && bit < s.start + s.length) continue;
          EXPECT_EQ((f.data[bit / 8] >> (bit % 8)) & 1, (before.data[bit / 8] >> (bit % 8)) & 1) << bit;
        }
      }
    }
  }
}

TEST(CanFrames, KnownBytes) {
  // Command for node 5: trigger, seq 0x2A, arg 0x1234 (little-endian).
  const Frame c = EncodeCommand(5, {1, 0x2A, 0x1234});
  EXPECT_EQ(c.id, 0x105u);
  EXPECT_EQ(c.len, 4);
  EXPECT_EQ(c.data[0], 1);
  EXPECT_EQ(c.data[1], 0x2A);
  EXPECT_EQ(c.data[2], 0x34);
  EXPECT_EQ(c.data[3], 0x12);
  // SeamPoint index 3, x = 0.1 mm (raw 1), y = -0.1 mm (raw -1 = 0x1FFFF), z = 0.
  ResultData r;
  r.path_point_count = 4;
  r.points[3].x_mm = 0.1f;
  r.points[3].y_mm = -0.1f;
  r.points[3].z_mm = 0;
  const Frame p = EncodeStreamFrame(1, r, 2 + 3 * 3);
  EXPECT_EQ(p.id, 0x381u);
  std::uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = v << 8 | p.data[i];
  EXPECT_EQ(v & 0xFFF, 3u);
  EXPECT_EQ((v >> 12) & 0x1FFFF, 1u);
  EXPECT_EQ((v >> 29) & 0x1FFFF, 0x1FFFFu);
  EXPECT_EQ((v >> 46) & 0x1FFFF, 0u);
  EXPECT_EQ(v >> 63, 0u);
}

TEST(CanFrames, CommandReplyHeartbeatRoundTrip) {
  const CommandFrame c{4, 200, 999};
  const Frame fc = EncodeCommand(127, c);
  EXPECT_EQ(fc.id, 0x17Fu);
  const CommandFrame c2 = DecodeCommandFrame(fc);
  EXPECT_EQ(c2.code, 4);
  EXPECT_EQ(c2.seq, 200);
  EXPECT_EQ(c2.arg, 999);

  const ReplyFrame r{3, 17, 9, 4, 0xA5, 7};
  const Frame fr = EncodeReply(3, r);
  EXPECT_EQ(fr.id, 0x183u);
  EXPECT_EQ(fr.len, 8);
  const ReplyFrame r2 = DecodeReply(fr);
  EXPECT_EQ(r2.code, 3);
  EXPECT_EQ(r2.seq, 17);
  EXPECT_EQ(r2.reason, 9);
  EXPECT_EQ(r2.state, 4);
  EXPECT_EQ(r2.status, 0xA5);
  EXPECT_EQ(r2.error_code, 7);

  HeadStatus s;
  s.state = HeadState::kFault;
  s.ready = true;
  s.exposure_done = true;
  s.error_code = static_cast<std::uint16_t>(FaultCode::kWatchdog);
  s.heartbeat = 0x1234;
  s.fault_count = 300;
  s.command_source = CommandSource::kCan;
  const HeartbeatFrame h = MakeHeartbeat(s, true, 0xABCDEF01);
  const Frame fh = EncodeHeartbeat(9, h);
  EXPECT_EQ(fh.id, 0x709u);
  const HeartbeatFrame h2 = DecodeHeartbeat(fh);
  EXPECT_EQ(h2.state, 4);
  EXPECT_EQ(h2.status, status_bit::kReady | status_bit::kFault | status_bit::kExposureDone |
                           status_bit::kCanControl | status_bit::kStreaming);
  EXPECT_EQ(h2.error_code, 5);
  EXPECT_EQ(h2.counter, 0x34);
  EXPECT_EQ(h2.fault_count, 255) << "saturated";
  EXPECT_EQ(h2.scan_id_low, 0xEF01);
}

TEST(CanFrames, ClassifyReceivedFrames) {
  const std::uint8_t node = 5;
  Frame f = EncodeCommand(node, {1, 1, 0});
  EXPECT_EQ(ClassifyRx(f, node), RxKind::kCommand);
  for (std::uint8_t len : {0, 1, 3, 5, 8}) {
    f.len = len;
    EXPECT_EQ(ClassifyRx(f, node), RxKind::kBadLength) << int(len);
  }
  EXPECT_EQ(ClassifyRx(EncodeCommand(6, {1, 1, 0}), node), RxKind::kOtherNode);
  EXPECT_EQ(ClassifyRx(EncodeHeartbeat(6, {}), node), RxKind::kOtherNode);
  EXPECT_EQ(ClassifyRx(EncodeHeartbeat(node, {}), node), RxKind::kIdConflict);
  EXPECT_EQ(ClassifyRx(EncodeReply(node, {}), node), RxKind::kIdConflict);
  Frame u;
  u.id = 0x7FF;  // 0x700 + 0xFF: beyond node 127
  EXPECT_EQ(ClassifyRx(u, node), RxKind::kUnknown);
  u.id = 0x100;  // node 0
  EXPECT_EQ(ClassifyRx(u, node), RxKind::kUnknown);
  u.id = 0x050;
  EXPECT_EQ(ClassifyRx(u, node), RxKind::kUnknown);
  Frame ext = EncodeCommand(node, {1, 1, 0});
  ext.flags = Frame::kExtended;
  EXPECT_EQ(ClassifyRx(ext, node), RxKind::kUnknown);
  Frame rtr = EncodeCommand(node, {1, 1, 0});
  rtr.flags = Frame::kRtr;
  EXPECT_EQ(ClassifyRx(rtr, node), RxKind::kUnknown);
  Frame e;
  e.flags = Frame::kError;
  e.id = err::kBusOff;
  EXPECT_EQ(ClassifyRx(e, node), RxKind::kError);
}

TEST(CanFrames, DecodeCommandChecksTheCode) {
  Command c;
  EXPECT_TRUE(DecodeCommand(EncodeCommand(1, {4, 9, 12}), &c));
  EXPECT_EQ(c.code, CommandCode::kSelectJob);
  EXPECT_EQ(c.seq, 9);
  EXPECT_EQ(c.arg, 12);
  EXPECT_FALSE(c.has_pose);
  for (std::uint8_t code : {0, 5, 255}) {
    EXPECT_FALSE(DecodeCommand(EncodeCommand(1, {code, 9, 0}), &c));
    EXPECT_EQ(c.code, CommandCode::kNone);
  }
}

TEST(CanFrames, ErrorFrames) {
  Frame e;
  e.flags = Frame::kError;
  e.id = err::kController | err::kBusError;
  e.data[1] = err::kCtrlTxPassive;
  ErrorInfo i = DecodeError(e);
  EXPECT_TRUE(i.passive);
  EXPECT_FALSE(i.bus_off);
  e.id = err::kBusOff;
  EXPECT_TRUE(DecodeError(e).bus_off);
  e.id = err::kRestarted;
  EXPECT_TRUE(DecodeError(e).restarted);
}

TEST(CanFrames, PhysicalValuesSaturateAndMarkNotMeasured) {
  const MessageSpec* weld = FindMessage(base::kSeamPointWeld + 1, 1);
  ASSERT_NE(weld, nullptr);
  const SignalSpec* gap = FindSignal(*weld, "gap");
  ASSERT_NE(gap, nullptr);
  Frame f;
  EXPECT_FALSE(SetPhys(&f, *gap, NAN));
  EXPECT_EQ(GetRaw(f, *gap), -32768);
  EXPECT_FALSE(SetPhys(&f, *gap, -1000));
  EXPECT_EQ(GetRaw(f, *gap), -32767) << "saturation keeps clear of the not-measured value";
  EXPECT_TRUE(SetPhys(&f, *gap, 1.234));
  EXPECT_NEAR(GetPhys(f, *gap), 1.23, 1e-9);
}

// ---------------------------------------------------------------------------------------------------
// The result stream.

std::unique_ptr<ResultData> SampleResult(int points, std::uint32_t scan_id) {
  auto r = std::make_unique<ResultData>();
  r->scan_id = scan_id;
  r->status = ResultStatus::kOk;
  r->fit_up_checked = true;
  r->seam_count = 2;
  r->depth_mean_mm = 612.34f;
  r->depth_min_mm = 540.06f;
  r->depth_max_mm = 698.99f;
  r->valid_fraction = 0.8123f;
  r->path_point_count = points;
  for (int i = 0; i < std::min(points, kMaxPathPoints); ++i) {
    PathPointData& p = r->points[i];
    p.x_mm = -812.34f + 1.37f * i;
    p.y_mm = 1523.5f - 0.71f * i;
    p.z_mm = 25.05f + 0.013f * i;
    const float a = 0.01f * i;
    p.tangent[0] = std::cos(a), p.tangent[1] = std::sin(a), p.tangent[2] = 0;
    p.normal[0] = 0, p.normal[1] = -0.6f, p.normal[2] = 0.8f;
    p.gap_mm = (i % 5 == 0) ? NAN : 0.4f + 0.01f * (i % 30);
    p.mismatch_mm = (i % 7 == 0) ? NAN : -0.25f + 0.02f * (i % 20);
    p.quality = (i % 10) / 9.0f;
    p.seam = static_cast<std::uint8_t>(i < points / 2 ? 0 : 1);
    p.seam_type = 1;
  }
  return r;
}

std::vector<Frame> Stream(const ResultData& r, std::uint8_t node) {
  ResultStream s;
  s.Start(&r);
  std::vector<Frame> out;
  Frame f;
  while (s.Peek(node, &f)) {
    Frame again;
    EXPECT_TRUE(s.Peek(node, &again));  // the same until Advance
    EXPECT_EQ(again.data, f.data);
    out.push_back(f);
    s.Advance();
  }
  EXPECT_FALSE(s.active());
  return out;
}

TEST(CanStream, FramesInOrderWithCrc) {
  const auto r = SampleResult(40, 0x01020304);
  const std::vector<Frame> frames = Stream(*r, 7);
  ASSERT_EQ(frames.size(), 3u + 3 * 40);
  EXPECT_EQ(frames.front().id, base::kResultSummary + 7u);
  EXPECT_EQ(frames[1].id, base::kResultDepth + 7u);
  for (int k = 0; k < 40; ++k) {
    EXPECT_EQ(frames[2 + 3 * k].id, base::kSeamPoint + 7u);
    EXPECT_EQ(frames[3 + 3 * k].id, base::kSeamPointDir + 7u);
    EXPECT_EQ(frames[4 + 3 * k].id, base::kSeamPointWeld + 7u);
  }
  const SummaryFrame s = DecodeSummary(frames.front());
  EXPECT_EQ(s.scan_id, 0x01020304u);
  EXPECT_EQ(s.status, 1);
  EXPECT_TRUE(s.fit_up_checked);
  EXPECT_FALSE(s.fit_up_go);
  EXPECT_FALSE(s.path_truncated);
  EXPECT_EQ(s.seam_count, 2);
  EXPECT_EQ(s.point_count, 40);
  const EndFrame e = DecodeEnd(frames.back());
  EXPECT_EQ(e.scan_id, 0x01020304u);
  EXPECT_EQ(e.point_count, 40);
  // The CRC, computed here bit by bit over every frame but the last.
  std::uint16_t crc = 0xFFFF;
  for (std::size_t i = 0; i + 1 < frames.size(); ++i)
    for (std::uint8_t b : frames[i].data) {
      crc ^= b;
      for (int k = 0; k < 8; ++k) crc = (crc & 1) ? (crc >> 1) ^ 0xA001 : crc >> 1;
    }
  EXPECT_EQ(e.crc, crc);
  // The check value of CRC-16/MODBUS.
  const std::uint8_t check[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
  EXPECT_EQ(Crc16Update(kCrcInit, check), 0x4B37);
}

TEST(CanStream, ValuesWithinHalfAStep) {
  const auto r = SampleResult(30, 5);
  const std::vector<Frame> frames = Stream(*r, 1);
  const MessageSpec& point = *FindMessage(base::kSeamPoint + 1, 1);
  const MessageSpec& dir = *FindMessage(base::kSeamPointDir + 1, 1);
  const MessageSpec& weld = *FindMessage(base::kSeamPointWeld + 1, 1);
  const MessageSpec& depth = *FindMessage(base::kResultDepth + 1, 1);
  auto get = [](const Frame& f, const MessageSpec& m, const char* name) {
    return GetPhys(f, *FindSignal(m, name));
  };
  EXPECT_NEAR(get(frames[1], depth, "depth_mean"), 612.34, 0.05 + 1e-6);
  EXPECT_NEAR(get(frames[1], depth, "depth_min"), 540.06, 0.05 + 1e-6);
  EXPECT_NEAR(get(frames[1], depth, "depth_max"), 698.99, 0.05 + 1e-6);
  EXPECT_NEAR(get(frames[1], depth, "valid_fraction"), 0.8123, 0.00005 + 1e-7);
  for (int k = 0; k < 30; ++k) {
    SCOPED_TRACE(k);
    const PathPointData& p = r->points[k];
    const Frame& a = frames[2 + 3 * k];
    const Frame& b = frames[3 + 3 * k];
    const Frame& c = frames[4 + 3 * k];
    EXPECT_EQ(get(a, point, "index"), k);
    EXPECT_NEAR(get(a, point, "x"), p.x_mm, 0.05 + 1e-4);
    EXPECT_NEAR(get(a, point, "y"), p.y_mm, 0.05 + 1e-4);
    EXPECT_NEAR(get(a, point, "z"), p.z_mm, 0.05 + 1e-4);
    EXPECT_EQ(get(a, point, "clamped"), 0);
    EXPECT_EQ(get(b, dir, "index"), k);
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(get(b, dir, (std::string("tangent_") + "xyz"[i]).c_str()), p.tangent[i], 0.005 + 1e-6);
      EXPECT_NEAR(get(b, dir, (std::string("normal_") + "xyz"[i]).c_str()), p.normal[i], 0.005 + 1e-6);
    }
    EXPECT_EQ(get(c, weld, "index"), k);
    if (std::isnan(p.gap_mm))
      EXPECT_EQ(GetRaw(c, *FindSignal(weld, "gap")), -32768);
    else
      EXPECT_NEAR(get(c, weld, "gap"), p.gap_mm, 0.005 + 1e-6);
    if (std::isnan(p.mismatch_mm))
      EXPECT_EQ(GetRaw(c, *FindSignal(weld, "mismatch")), -32768);
    else
      EXPECT_NEAR(get(c, weld, "mismatch"), p.mismatch_mm, 0.005 + 1e-6);
    EXPECT_NEAR(get(c, weld, "quality"), p.quality, 0.002 + 1e-6);
    EXPECT_EQ(get(c, weld, "seam"), p.seam);
    EXPECT_EQ(get(c, weld, "seam_type"), p.seam_type);
  }
}

TEST(CanStream, OutOfRangeAndTruncation) {
  auto r = SampleResult(kMaxPathPoints + 10, 1);
  r->points[0].x_mm = 7000;
  r->points[1].z_mm = -9000;
  const std::vector<Frame> frames = Stream(*r, 1);
  EXPECT_EQ(frames.size(), 3u + 3 * kMaxPathPoints);
  EXPECT_TRUE(DecodeSummary(frames[0]).path_truncated);
  EXPECT_EQ(DecodeSummary(frames[0]).point_count, kMaxPathPoints);
  const MessageSpec& point = *FindMessage(base::kSeamPoint + 1, 1);
  EXPECT_EQ(GetRaw(frames[2], *FindSignal(point, "clamped")), 1);
  EXPECT_NEAR(GetPhys(frames[2], *FindSignal(point, "x")), 6553.5, 1e-6);
  EXPECT_EQ(GetRaw(frames[5], *FindSignal(point, "clamped")), 1);
  EXPECT_NEAR(GetPhys(frames[5], *FindSignal(point, "z")), -6553.5, 1e-6);
  EXPECT_EQ(GetRaw(frames[8], *FindSignal(point, "clamped")), 0);
  EXPECT_EQ(GetRaw(frames[2 + 3 * (kMaxPathPoints - 1)], *FindSignal(point, "index")), kMaxPathPoints - 1);
  // An empty result: summary, depth, end.
  ResultData empty;
  EXPECT_EQ(Stream(empty, 1).size(), 3u);
}

// ---------------------------------------------------------------------------------------------------
// The independent Python decoder on a candump log of what the encoder made.

std::string Hex(const Frame& f) {
  char buf[32];
  std::string s;
  for (int i = 0; i < f.len; ++i) {
    std::snprintf(buf, sizeof buf, "%02X", f.data[i]);
    s += buf;
  }
  return s;
}

void WriteLog(const std::string& path, const std::vector<Frame>& frames) {
  std::ofstream out(path);
  double t = 1700000000.0;
  for (const Frame& f : frames) {
    char head[64];
    std::snprintf(head, sizeof head, "(%.6f) vcan0 %03X#", t, f.id);
    out << head << Hex(f) << "\n";
    t += 0.000250;
  }
}

struct Decoded {
  int status = -1;
  std::vector<nlohmann::json> lines;
};

Decoded RunDecoder(const std::string& log, int node) {
  const std::string script = std::string(SEAMHEAD_SOURCE_DIR) + "/tests/comms/dbc_decode.py";
  const std::string cmd = "/usr/bin/python3 " + script + " --node " + std::to_string(node) + " " + kDbcPath +
                          " " + log + " 2>" + log + ".err";
  Decoded d;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return d;
  std::string out;
  char buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  const int rc = pclose(p);
  d.status = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  std::istringstream in(out);
  std::string line;
  while (std::getline(in, line))
    if (!line.empty()) d.lines.push_back(nlohmann::json::parse(line));
  return d;
}

std::string TempDir() {
  char tmpl[] = "/tmp/can_dbc_XXXXXX";
  const char* d = mkdtemp(tmpl);
  return d ? d : "/tmp";
}

TEST(CanDbcDecoder, DecodesWhatTheEncoderPutIn) {
  if (std::system("test -x /usr/bin/python3") != 0) GTEST_SKIP() << "no /usr/bin/python3";
  const std::uint8_t node = 5;
  const auto r = SampleResult(25, 0xCAFE0042);
  std::vector<Frame> frames;
  HeadStatus s;
  s.state = HeadState::kProcessing;
  s.exposure_done = true;
  s.heartbeat = 0x0177;
  s.fault_count = 3;
  s.command_source = CommandSource::kCan;
  frames.push_back(EncodeHeartbeat(node, MakeHeartbeat(s, false, 0x00010002)));
  frames.push_back(EncodeCommand(node, {1, 33, 0}));
  frames.push_back(EncodeReply(node, {1, 33, 9, 3, StatusBits(s, false), 0}));
  Frame foreign;  // not in the DBC: skipped
  foreign.id = 0x050;
  foreign.len = 2;
  frames.push_back(foreign);
  for (const Frame& f : Stream(*r, node)) frames.push_back(f);
  const std::string dir = TempDir();
  WriteLog(dir + "/stream.log", frames);
  const Decoded d = RunDecoder(dir + "/stream.log", node);
  ASSERT_EQ(d.status, 0) << "see " << dir << "/stream.log.err";
  ASSERT_EQ(d.lines.size(), frames.size() - 1);

  const nlohmann::json& hb = d.lines[0];
  EXPECT_EQ(hb["name"], "Heartbeat");
  EXPECT_EQ(hb["id"], 0x705);
  EXPECT_EQ(hb["signals"]["state"], 3);
  EXPECT_EQ(hb["signals"]["processing"], 1);
  EXPECT_EQ(hb["signals"]["exposure_done"], 1);
  EXPECT_EQ(hb["signals"]["can_control"], 1);
  EXPECT_EQ(hb["signals"]["busy"], 0);
  EXPECT_EQ(hb["signals"]["counter"], 0x77);
  EXPECT_EQ(hb["signals"]["fault_count"], 3);
  EXPECT_EQ(hb["signals"]["scan_id_low"], 2);
  EXPECT_EQ(d.lines[1]["name"], "Command");
  EXPECT_EQ(d.lines[1]["signals"]["seq"], 33);
  EXPECT_EQ(d.lines[2]["name"], "CommandReply");
  EXPECT_EQ(d.lines[2]["signals"]["reason"], 9);

  const nlohmann::json* sum = &d.lines[3];
  EXPECT_EQ((*sum)["name"], "ResultSummary");
  EXPECT_EQ((*sum)["signals"]["scan_id"], 0xCAFE0042u);
  EXPECT_EQ((*sum)["signals"]["status"], 1);
  EXPECT_EQ((*sum)["signals"]["point_count"], 25);
  EXPECT_EQ((*sum)["signals"]["seam_count"], 2);
  EXPECT_EQ((*sum)["signals"]["fit_up_checked"], 1);
  const nlohmann::json& dep = d.lines[4]["signals"];
  EXPECT_NEAR(dep["depth_mean"].get<double>(), r->depth_mean_mm, 0.05 + 1e-4);
  EXPECT_NEAR(dep["depth_min"].get<double>(), r->depth_min_mm, 0.05 + 1e-4);
  EXPECT_NEAR(dep["depth_max"].get<double>(), r->depth_max_mm, 0.05 + 1e-4);
  EXPECT_NEAR(dep["valid_fraction"].get<double>(), r->valid_fraction, 0.00005 + 1e-6);
  for (int k = 0; k < 25; ++k) {
    SCOPED_TRACE(k);
    const PathPointData& p = r->points[k];
    const nlohmann::json& a = d.lines[5 + 3 * k];
    const nlohmann::json& b = d.lines[6 + 3 * k];
    const nlohmann::json& c = d.lines[7 + 3 * k];
    ASSERT_EQ(a["name"], "SeamPoint");
    ASSERT_EQ(b["name"], "SeamPointDir");
    ASSERT_EQ(c["name"], "SeamPointWeld");
    EXPECT_EQ(a["signals"]["index"], k);
    EXPECT_EQ(b["signals"]["index"], k);
    EXPECT_EQ(c["signals"]["index"], k);
    EXPECT_NEAR(a["signals"]["x"].get<double>(), p.x_mm, 0.05 + 1e-4);
    EXPECT_NEAR(a["signals"]["y"].get<double>(), p.y_mm, 0.05 + 1e-4);
    EXPECT_NEAR(a["signals"]["z"].get<double>(), p.z_mm, 0.05 + 1e-4);
    EXPECT_EQ(a["signals"]["clamped"], 0);
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(b["signals"][std::string("tangent_") + "xyz"[i]].get<double>(), p.tangent[i], 0.005 + 1e-6);
      EXPECT_NEAR(b["signals"][std::string("normal_") + "xyz"[i]].get<double>(), p.normal[i], 0.005 + 1e-6);
    }
    const double gap = std::isnan(p.gap_mm) ? -327.68 : p.gap_mm;
    const double mis = std::isnan(p.mismatch_mm) ? -327.68 : p.mismatch_mm;
    EXPECT_NEAR(c["signals"]["gap"].get<double>(), gap, 0.005 + 1e-6);
    EXPECT_NEAR(c["signals"]["mismatch"].get<double>(), mis, 0.005 + 1e-6);
    EXPECT_NEAR(c["signals"]["quality"].get<double>(), p.quality, 0.002 + 1e-6);
    EXPECT_EQ(c["signals"]["seam"], p.seam);
    EXPECT_EQ(c["signals"]["seam_type"], p.seam_type);
  }
  const nlohmann::json& end = d.lines.back();
  EXPECT_EQ(end["name"], "ResultEnd");
  EXPECT_EQ(end["signals"]["scan_id"], 0xCAFE0042u);
  EXPECT_EQ(end["signals"]["point_count"], 25);
  EXPECT_EQ(end["check"]["crc_ok"], true) << "the decoder's own CRC";
  EXPECT_EQ(end["check"]["frames"], 2 + 3 * 25);
  if (!HasFailure()) std::filesystem::remove_all(dir);
}

TEST(CanDbcDecoder, WrongLengthFailsAndBadCrcIsSeen) {
  if (std::system("test -x /usr/bin/python3") != 0) GTEST_SKIP() << "no /usr/bin/python3";
  const auto r = SampleResult(3, 77);
  std::vector<Frame> frames = Stream(*r, 1);
  frames[4].data[2] ^= 0x10;  // a point frame damaged on the way: the end marker's CRC does not match
  const std::string dir = TempDir();
  WriteLog(dir + "/crc.log", frames);
  Decoded d = RunDecoder(dir + "/crc.log", 1);
  ASSERT_EQ(d.status, 0);
  EXPECT_EQ(d.lines.back()["check"]["crc_ok"], false);

  Frame shortened = EncodeCommand(1, {1, 2, 0});
  shortened.len = 3;
  Frame long_hb = EncodeHeartbeat(1, {});
  long_hb.len = 7;
  WriteLog(dir + "/len.log", {EncodeCommand(1, {1, 1, 0}), shortened, long_hb});
  d = RunDecoder(dir + "/len.log", 1);
  EXPECT_EQ(d.status, 2);
  EXPECT_EQ(d.lines.size(), 1u) << "the good frame is still decoded";
  // Another node's frames are not node 1's: with --node 2 the node-1 command is unknown.
  WriteLog(dir + "/node.log", {EncodeCommand(1, {1, 1, 0}), EncodeCommand(2, {1, 1, 0})});
  d = RunDecoder(dir + "/node.log", 2);
  EXPECT_EQ(d.status, 0);
  ASSERT_EQ(d.lines.size(), 1u);
  EXPECT_EQ(d.lines[0]["id"], 0x102);
  if (!HasFailure()) std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace seamhead::comms::can::test_can_protocol
