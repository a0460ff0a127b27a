#include "comms/can_protocol.h"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace seamhead::comms::can {

namespace {

// The signals. Keep in step with config/seamhead.dbc (tests/comms/test_can_protocol.cpp compares them).
// name, start bit, length, signed, scale, unit
constexpr SignalSpec kCommandSigs[] = {
    {"code", 0, 8, false, 1, ""},
    {"seq", 8, 8, false, 1, ""},
    {"arg", 16, 16, false, 1, ""},
};
constexpr SignalSpec kReplySigs[] = {
    {"code", 0, 8, false, 1, ""},         {"seq", 8, 8, false, 1, ""},
    {"reason", 16, 16, false, 1, ""},     {"state", 32, 8, false, 1, ""},
    {"ready", 40, 1, false, 1, ""},       {"busy", 41, 1, false, 1, ""},
    {"processing", 42, 1, false, 1, ""},  {"result_ready", 43, 1, false, 1, ""},
    {"fault", 44, 1, false, 1, ""},       {"exposure_done", 45, 1, false, 1, ""},
    {"can_control", 46, 1, false, 1, ""}, {"streaming", 47, 1, false, 1, ""},
    {"error_code", 48, 16, false, 1, ""},
};
constexpr SignalSpec kSummarySigs[] = {
    {"scan_id", 0, 32, false, 1, ""},        {"status", 32, 4, false, 1, ""},
    {"fit_up_checked", 36, 1, false, 1, ""}, {"fit_up_go", 37, 1, false, 1, ""},
    {"path_truncated", 38, 1, false, 1, ""}, {"seam_count", 40, 8, false, 1, ""},
    {"point_count", 48, 16, false, 1, ""},
};
constexpr SignalSpec kDepthSigs[] = {
    {"depth_mean", 0, 16, false, 0.1, "mm"},
    {"depth_min", 16, 16, false, 0.1, "mm"},
    {"depth_max", 32, 16, false, 0.1, "mm"},
    {"valid_fraction", 48, 16, false, 0.0001, ""},
};
constexpr SignalSpec kPointSigs[] = {
    {"index", 0, 12, false, 1, ""}, {"x", 12, 17, true, 0.1, "mm"},   {"y", 29, 17, true, 0.1, "mm"},
    {"z", 46, 17, true, 0.1, "mm"}, {"clamped", 63, 1, false, 1, ""},
};
constexpr SignalSpec kDirSigs[] = {
    {"index", 0, 16, false, 1, ""},       {"tangent_x", 16, 8, true, 0.01, ""},
    {"tangent_y", 24, 8, true, 0.01, ""}, {"tangent_z", 32, 8, true, 0.01, ""},
    {"normal_x", 40, 8, true, 0.01, ""},  {"normal_y", 48, 8, true, 0.01, ""},
    {"normal_z", 56, 8, true, 0.01, ""},
};
constexpr SignalSpec kWeldSigs[] = {
    {"index", 0, 16, false, 1, ""},         {"gap", 16, 16, true, 0.01, "mm"},
    {"mismatch", 32, 16, true, 0.01, "mm"}, {"quality", 48, 8, false, 0.004, ""},
    {"seam", 56, 4, false, 1, ""},          {"seam_type", 60, 4, false, 1, ""},
};
constexpr SignalSpec kEndSigs[] = {
    {"scan_id", 0, 32, false, 1, ""},
    {"point_count", 32, 16, false, 1, ""},
    {"crc", 48, 16, false, 1, ""},
};
constexpr SignalSpec kHeartbeatSigs[] = {
    {"state", 0, 8, false, 1, ""},          {"ready", 8, 1, false, 1, ""},
    {"busy", 9, 1, false, 1, ""},           {"processing", 10, 1, false, 1, ""},
    {"result_ready", 11, 1, false, 1, ""},  {"fault", 12, 1, false, 1, ""},
    {"exposure_done", 13, 1, false, 1, ""}, {"can_control", 14, 1, false, 1, ""},
    {"streaming", 15, 1, false, 1, ""},     {"error_code", 16, 16, false, 1, ""},
    {"counter", 32, 8, false, 1, ""},       {"fault_count", 40, 8, false, 1, ""},
    {"scan_id_low", 48, 16, false, 1, ""},
};

using D = Direction;
constexpr MessageSpec kMessages[] = {
    {"Command", base::kCommand, 4, D::kToHead, kCommandSigs},
    {"CommandReply", base::kCommandReply, 8, D::kFromHead, kReplySigs},
    {"ResultSummary", base::kResultSummary, 8, D::kFromHead, kSummarySigs},
    {"ResultDepth", base::kResultDepth, 8, D::kFromHead, kDepthSigs},
    {"SeamPoint", base::kSeamPoint, 8, D::kFromHead, kPointSigs},
    {"SeamPointDir", base::kSeamPointDir, 8, D::kFromHead, kDirSigs},
    {"SeamPointWeld", base::kSeamPointWeld, 8, D::kFromHead, kWeldSigs},
    {"ResultEnd", base::kResultEnd, 8, D::kFromHead, kEndSigs},
    {"Heartbeat", base::kHeartbeat, 8, D::kFromHead, kHeartbeatSigs},
};
enum Msg { kCommand, kReply, kSummary, kDepth, kPoint, kDir, kWeld, kEnd, kHeartbeat };

// Signals by message and position (the arrays above, in order).
const SignalSpec& S(Msg m, int i) {
  return kMessages[m].signals[i];
}

Frame Make(Msg m, std::uint8_t node) {
  Frame f;
  f.id = kMessages[m].base + node;
  f.len = kMessages[m].dlc;
  return f;
}

std::uint64_t Bits(const Frame& f) {
  std::uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = v << 8 | f.data[i];
  return v;
}

void SetBits(Frame* f, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) f->data[i] = static_cast<std::uint8_t>(v >> (8 * i));
}

std::int64_t MinRaw(const SignalSpec& s) {
  return s.is_signed ? -(std::int64_t{1} << (s.length - 1)) : 0;
}
std::int64_t MaxRaw(const SignalSpec& s) {
  return s.is_signed ? (std::int64_t{1} << (s.length - 1)) - 1 : (std::int64_t{1} << s.length) - 1;
}

void PutStatusBits(Frame* f, Msg m, int first, std::uint8_t bits) {
  for (int b = 0; b < 8; ++b) SetRaw(f, S(m, first + b), (bits >> b) & 1);
}
std::uint8_t GetStatusBits(const Frame& f, Msg m, int first) {
  std::uint8_t bits = 0;
  for (int b = 0; b < 8; ++b) bits = static_cast<std::uint8_t>(bits | (GetRaw(f, S(m, first + b)) & 1) << b);
  return bits;
}

}  // namespace

std::span<const MessageSpec> Messages() {
  return kMessages;
}

const MessageSpec* FindMessage(std::uint32_t id, std::uint8_t node) {
  for (const MessageSpec& m : kMessages)
    if (id == static_cast<std::uint32_t>(m.base + node)) return &m;
  return nullptr;
}

const MessageSpec* FindMessageAnyNode(std::uint32_t id, std::uint8_t* node) {
  for (const MessageSpec& m : kMessages) {
    if (id > m.base + 0u && id < m.base + 0x80u) {
      if (node) *node = static_cast<std::uint8_t>(id - m.base);
      return &m;
    }
  }
  return nullptr;
}

const SignalSpec* FindSignal(const MessageSpec& m, const char* name) {
  for (const SignalSpec& s : m.signals)
    if (std::strcmp(s.name, name) == 0) return &s;
  return nullptr;
}

std::int64_t GetRaw(const Frame& f, const SignalSpec& s) {
  const std::uint64_t mask = (std::uint64_t{1} << s.length) - 1;
  const std::uint64_t u = (Bits(f) >> s.start) & mask;
  if (s.is_signed && (u >> (s.length - 1)) & 1) return static_cast<std::int64_t>(u | ~mask);
  return static_cast<std::int64_t>(u);
}

void SetRaw(Frame* f, const SignalSpec& s, std::int64_t raw) {
  const std::uint64_t mask = ((std::uint64_t{1} << s.length) - 1) << s.start;
  const std::uint64_t v = (Bits(*f) & ~mask) | ((static_cast<std::uint64_t>(raw) << s.start) & mask);
  SetBits(f, v);
}

bool SetPhys(Frame* f, const SignalSpec& s, double value) {
  if (!std::isfinite(value)) {
    SetRaw(f, s, s.is_signed ? MinRaw(s) : 0);
    return false;
  }
  const double raw = std::round(value / s.scale);
  // Signed signals keep their most negative value for "not measured".
  const double lo = static_cast<double>(s.is_signed ? MinRaw(s) + 1 : 0), hi = static_cast<double>(MaxRaw(s));
  SetRaw(f, s, static_cast<std::int64_t>(std::clamp(raw, lo, hi)));
  return raw >= lo && raw <= hi;
}

double GetPhys(const Frame& f, const SignalSpec& s) {
  return static_cast<double>(GetRaw(f, s)) * s.scale;
}

std::uint8_t StatusBits(const HeadStatus& s, bool streaming) {
  const bool fault = s.fault || s.state == HeadState::kFault;
  return static_cast<std::uint8_t>(
      (s.ready ? status_bit::kReady : 0) | (s.state == HeadState::kCapturing ? status_bit::kBusy : 0) |
      (s.state == HeadState::kProcessing ? status_bit::kProcessing : 0) |
      (s.state == HeadState::kResultReady ? status_bit::kResultReady : 0) | (fault ? status_bit::kFault : 0) |
      (s.exposure_done ? status_bit::kExposureDone : 0) |
      (s.command_source == CommandSource::kCan ? status_bit::kCanControl : 0) |
      (streaming ? status_bit::kStreaming : 0));
}

// ---------------------------------------------------------------------------------------------------

Frame EncodeCommand(std::uint8_t node, const CommandFrame& c) {
  Frame f = Make(kCommand, node);
  SetRaw(&f, S(kCommand, 0), c.code);
  SetRaw(&f, S(kCommand, 1), c.seq);
  SetRaw(&f, S(kCommand, 2), c.arg);
  return f;
}

CommandFrame DecodeCommandFrame(const Frame& f) {
  CommandFrame c;
  c.code = static_cast<std::uint8_t>(GetRaw(f, S(kCommand, 0)));
  c.seq = static_cast<std::uint8_t>(GetRaw(f, S(kCommand, 1)));
  c.arg = static_cast<std::uint16_t>(GetRaw(f, S(kCommand, 2)));
  return c;
}

Frame EncodeReply(std::uint8_t node, const ReplyFrame& r) {
  Frame f = Make(kReply, node);
  SetRaw(&f, S(kReply, 0), r.code);
  SetRaw(&f, S(kReply, 1), r.seq);
  SetRaw(&f, S(kReply, 2), r.reason);
  SetRaw(&f, S(kReply, 3), r.state);
  PutStatusBits(&f, kReply, 4, r.status);
  SetRaw(&f, S(kReply, 12), r.error_code);
  return f;
}

ReplyFrame DecodeReply(const Frame& f) {
  ReplyFrame r;
  r.code = static_cast<std::uint8_t>(GetRaw(f, S(kReply, 0)));
  r.seq = static_cast<std::uint8_t>(GetRaw(f, S(kReply, 1)));
  r.reason = static_cast<std::uint16_t>(GetRaw(f, S(kReply, 2)));
  r.state = static_cast<std::uint8_t>(GetRaw(f, S(kReply, 3)));
  r.status = GetStatusBits(f, kReply, 4);
  r.error_code = static_cast<std::uint16_t>(GetRaw(f, S(kReply, 12)));
  return r;
}

Frame EncodeHeartbeat(std::uint8_t node, const HeartbeatFrame& h) {
  Frame f = Make(kHeartbeat, node);
  SetRaw(&f, S(kHeartbeat, 0), h.state);
  PutStatusBits(&f, kHeartbeat, 1, h.status);
  SetRaw(&f, S(kHeartbeat, 9), h.error_code);
  SetRaw(&f, S(kHeartbeat, 10), h.counter);
  SetRaw(&f, S(kHeartbeat, 11), h.fault_count);
  SetRaw(&f, S(kHeartbeat, 12), h.scan_id_low);
  return f;
}

HeartbeatFrame DecodeHeartbeat(const Frame& f) {
  HeartbeatFrame h;
  h.state = static_cast<std::uint8_t>(GetRaw(f, S(kHeartbeat, 0)));
  h.status = GetStatusBits(f, kHeartbeat, 1);
  h.error_code = static_cast<std::uint16_t>(GetRaw(f, S(kHeartbeat, 9)));
  h.counter = static_cast<std::uint8_t>(GetRaw(f, S(kHeartbeat, 10)));
  h.fault_count = static_cast<std::uint8_t>(GetRaw(f, S(kHeartbeat, 11)));
  h.scan_id_low = static_cast<std::uint16_t>(GetRaw(f, S(kHeartbeat, 12)));
  return h;
}

HeartbeatFrame MakeHeartbeat(const HeadStatus& s, bool streaming, std::uint32_t last_scan_id) {
  HeartbeatFrame h;
  h.state = static_cast<std::uint8_t>(s.state);
  h.status = StatusBits(s, streaming);
  h.error_code = s.error_code;
  h.counter = static_cast<std::uint8_t>(s.heartbeat & 0xFF);
  h.fault_count = static_cast<std::uint8_t>(std::min<int>(s.fault_count, 255));
  h.scan_id_low = static_cast<std::uint16_t>(last_scan_id & 0xFFFF);
  return h;
}

RxKind ClassifyRx(const Frame& f, std::uint8_t node) {
  if (f.error()) return RxKind::kError;
  if (f.extended() || f.rtr()) return RxKind::kUnknown;
  std::uint8_t n = 0;
  const MessageSpec* m = FindMessageAnyNode(f.id, &n);
  if (!m) return RxKind::kUnknown;
  if (n != node) return RxKind::kOtherNode;
  if (m->direction == Direction::kFromHead) return RxKind::kIdConflict;
  return f.len == m->dlc ? RxKind::kCommand : RxKind::kBadLength;
}

bool DecodeCommand(const Frame& f, Command* c) {
  const CommandFrame cf = DecodeCommandFrame(f);
  *c = Command{};
  c->seq = cf.seq;
  c->arg = cf.arg;
  c->has_pose = false;
  if (cf.code < static_cast<std::uint8_t>(CommandCode::kTrigger) ||
      cf.code > static_cast<std::uint8_t>(CommandCode::kSelectJob)) {
    c->code = CommandCode::kNone;
    return false;
  }
  c->code = static_cast<CommandCode>(cf.code);
  return true;
}

ErrorInfo DecodeError(const Frame& f) {
  ErrorInfo e;
  e.classes = f.id & 0x1FFFFFFFu;
  e.bus_off = e.classes & err::kBusOff;
  e.restarted = e.classes & err::kRestarted;
  if (e.classes & err::kController) {
    const std::uint8_t c = f.data[1];
    e.passive = c & (err::kCtrlRxPassive | err::kCtrlTxPassive);
    e.warning = c & (err::kCtrlRxWarning | err::kCtrlTxWarning);
    e.back_to_active = c & err::kCtrlActive;
  }
  return e;
}

// ---------------------------------------------------------------------------------------------------

std::uint16_t Crc16Update(std::uint16_t crc, std::span<const std::uint8_t> bytes) {
  for (std::uint8_t b : bytes) {
    crc ^= b;
    for (int i = 0; i < 8; ++i) crc = (crc & 1) ? static_cast<std::uint16_t>((crc >> 1) ^ 0xA001) : crc >> 1;
  }
  return crc;
}

SummaryFrame DecodeSummary(const Frame& f) {
  SummaryFrame s;
  s.scan_id = static_cast<std::uint32_t>(GetRaw(f, S(kSummary, 0)));
  s.status = static_cast<std::uint8_t>(GetRaw(f, S(kSummary, 1)));
  s.fit_up_checked = GetRaw(f, S(kSummary, 2));
  s.fit_up_go = GetRaw(f, S(kSummary, 3));
  s.path_truncated = GetRaw(f, S(kSummary, 4));
  s.seam_count = static_cast<std::uint8_t>(GetRaw(f, S(kSummary, 5)));
  s.point_count = static_cast<std::uint16_t>(GetRaw(f, S(kSummary, 6)));
  return s;
}

EndFrame DecodeEnd(const Frame& f) {
  EndFrame e;
  e.scan_id = static_cast<std::uint32_t>(GetRaw(f, S(kEnd, 0)));
  e.point_count = static_cast<std::uint16_t>(GetRaw(f, S(kEnd, 1)));
  e.crc = static_cast<std::uint16_t>(GetRaw(f, S(kEnd, 2)));
  return e;
}

int StreamPoints(const ResultData& r) {
  return std::clamp(r.path_point_count, 0, kMaxPathPoints);
}

Frame EncodeStreamFrame(std::uint8_t node, const ResultData& r, int index) {
  const int points = StreamPoints(r);
  if (index == 0) {
    Frame f = Make(kSummary, node);
    SetRaw(&f, S(kSummary, 0), r.scan_id);
    SetRaw(&f, S(kSummary, 1), static_cast<std::int64_t>(r.status));
    SetRaw(&f, S(kSummary, 2), r.fit_up_checked);
    SetRaw(&f, S(kSummary, 3), r.fit_up_go);
    SetRaw(&f, S(kSummary, 4), r.path_point_count > kMaxPathPoints);
    SetRaw(&f, S(kSummary, 5), std::clamp(r.seam_count, 0, 255));
    SetRaw(&f, S(kSummary, 6), points);
    return f;
  }
  if (index == 1) {
    Frame f = Make(kDepth, node);
    SetPhys(&f, S(kDepth, 0), r.depth_mean_mm);
    SetPhys(&f, S(kDepth, 1), r.depth_min_mm);
    SetPhys(&f, S(kDepth, 2), r.depth_max_mm);
    SetPhys(&f, S(kDepth, 3), r.valid_fraction);
    return f;
  }
  if (index >= 2 + 3 * points) {
    Frame f = Make(kEnd, node);
    SetRaw(&f, S(kEnd, 0), r.scan_id);
    SetRaw(&f, S(kEnd, 1), points);
    return f;  // crc: ResultStream
  }
  const int k = (index - 2) / 3;
  const PathPointData& p = r.points[k];
  switch ((index - 2) % 3) {
    case 0: {
      Frame f = Make(kPoint, node);
      SetRaw(&f, S(kPoint, 0), k);
      bool in_range = SetPhys(&f, S(kPoint, 1), p.x_mm);
      in_range = SetPhys(&f, S(kPoint, 2), p.y_mm) && in_range;
      in_range = SetPhys(&f, S(kPoint, 3), p.z_mm) && in_range;
      SetRaw(&f, S(kPoint, 4), in_range ? 0 : 1);
      return f;
    }
    case 1: {
      Frame f = Make(kDir, node);
      SetRaw(&f, S(kDir, 0), k);
      for (int i = 0; i < 3; ++i) SetPhys(&f, S(kDir, 1 + i), p.tangent[i]);
      for (int i = 0; i < 3; ++i)
        SetPhys(&f, S(kDir, 4 + i), std::isfinite(p.normal[i]) ? p.normal[i] : 0.0f);
      return f;
    }
    default: {
      Frame f = Make(kWeld, node);
      SetRaw(&f, S(kWeld, 0), k);
      SetPhys(&f, S(kWeld, 1), p.gap_mm);
      SetPhys(&f, S(kWeld, 2), p.mismatch_mm);
      SetPhys(&f, S(kWeld, 3), std::isfinite(p.quality) ? p.quality : 0.0f);
      SetRaw(&f, S(kWeld, 4), std::min<int>(p.seam, 15));
      SetRaw(&f, S(kWeld, 5), std::min<int>(p.seam_type, 15));
      return f;
    }
  }
}

void ResultStream::Start(const ResultData* r) {
  r_ = r;
  index_ = 0;
  frames_ = r ? StreamFrames(*r) : 0;
  crc_ = kCrcInit;
  peeked_ = false;
}

bool ResultStream::Peek(std::uint8_t node, Frame* f) {
  if (!r_ || index_ >= frames_) return false;
  if (!peeked_) {
    current_ = EncodeStreamFrame(node, *r_, index_);
    if (index_ == frames_ - 1) SetRaw(&current_, S(kEnd, 2), crc_);
    peeked_ = true;
  }
  *f = current_;
  return true;
}

void ResultStream::Advance() {
  if (!r_ || !peeked_) return;
  crc_ = Crc16Update(crc_, current_.data);
  peeked_ = false;
  if (++index_ >= frames_) r_ = nullptr;
}

}  // namespace seamhead::comms::can
