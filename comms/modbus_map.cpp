#include "comms/modbus_map.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>

namespace seamhead::comms {

namespace {

using RT = RegType;
using AC = Access;
using BL = Block;

constexpr double kNoRange = 0;

// The table. Keep in step with config/modbus_map.yaml (tests/comms/test_modbus_map.cpp compares them).
constexpr RegisterEntry kMap[] = {
    // identity
    {"identity.vendor_id", 0, 1, RT::kU16, 1, AC::kRo, BL::kIdentity, 1, 0, kNoRange, kNoRange, "", "0x5348 (\"SH\")"},
    {"identity.product_id", 1, 1, RT::kU16, 1, AC::kRo, BL::kIdentity, 1, 0, kNoRange, kNoRange, "", "1: stereo seam head"},
    {"identity.firmware_version", 2, 1, RT::kU32, 1, AC::kRo, BL::kIdentity, 1, 0, kNoRange, kNoRange, "", "major << 16 | minor << 8 | patch"},
    {"identity.map_version", 4, 1, RT::kU16, 1, AC::kRo, BL::kIdentity, 1, 0, kNoRange, kNoRange, "", "version of this register map"},
    {"identity.primitive_slots", 5, 1, RT::kU16, 1, AC::kRo, BL::kIdentity, 1, 0, kNoRange, kNoRange, "", "primitive slots in the primitives block"},
    {"identity.points_per_page", 6, 1, RT::kU16, 1, AC::kRo, BL::kIdentity, 1, 0, kNoRange, kNoRange, "", "seam path points in one page"},
    {"identity.max_path_pages", 7, 1, RT::kU16, 1, AC::kRo, BL::kIdentity, 1, 0, kNoRange, kNoRange, "", "pages the path can have"},
    // status
    {"status.word", 16, 1, RT::kU16, 1, AC::kRo, BL::kStatus, 1, 0, kNoRange, kNoRange, "", "bits: 0 ready, 1 busy (capturing), 2 processing, 3 result ready, 4 fault, 5 exposure done (robot may move), 6 config pending, 7 Modbus holds control"},
    {"status.state", 17, 1, RT::kU16, 1, AC::kRo, BL::kStatus, 1, 0, kNoRange, kNoRange, "", "0 booting, 1 idle, 2 capturing, 3 processing, 4 fault, 5 result ready, 6 stopping"},
    {"status.error_code", 18, 1, RT::kU16, 1, AC::kRo, BL::kStatus, 1, 0, kNoRange, kNoRange, "", "firmware error code of the last fault, 0 none"},
    {"status.heartbeat", 19, 1, RT::kU16, 1, AC::kRo, BL::kStatus, 1, 0, kNoRange, kNoRange, "", "incremented by the firmware while it runs (wraps)"},
    {"status.fault_count", 20, 1, RT::kU16, 1, AC::kRo, BL::kStatus, 1, 0, kNoRange, kNoRange, "", "faults since start"},
    {"status.overwritten_results", 21, 1, RT::kU16, 1, AC::kRo, BL::kStatus, 1, 0, kNoRange, kNoRange, "", "results replaced before any client read their header"},
    {"status.command_source", 22, 1, RT::kU16, 1, AC::kRo, BL::kStatus, 1, 0, kNoRange, kNoRange, "", "who holds control: 0 none, 1 Modbus, 2 digital I/O, 3 host (local operator), 4 CAN"},
    {"status.last_command_seq", 23, 1, RT::kU16, 1, AC::kRo, BL::kStatus, 1, 0, kNoRange, kNoRange, "", "sequence number of the last accepted command"},
    {"status.last_command", 24, 1, RT::kU16, 1, AC::kRo, BL::kStatus, 1, 0, kNoRange, kNoRange, "", "code of the last accepted command"},
    {"status.job_id", 25, 1, RT::kU16, 1, AC::kRo, BL::kStatus, 1, 0, kNoRange, kNoRange, "", "id of the job the head runs (the firmware's; config.job_id is a request)"},
    {"status.word_order", 26, 1, RT::kU16, 1, AC::kRo, BL::kStatus, 1, 0, kNoRange, kNoRange, "", "active word order: 0 ABCD, 1 CDAB"},
    {"status.config_status", 27, 1, RT::kU16, 1, AC::kRo, BL::kStatus, 1, 0, kNoRange, kNoRange, "", "0 applied, 1 pending (staged, not committed), 2 last commit rejected"},
    {"status.config_error_address", 28, 1, RT::kU16, 1, AC::kRo, BL::kStatus, 1, 0, kNoRange, kNoRange, "", "address of the register a commit rejected, 0xFFFF none"},
    {"status.outcome_seq", 29, 1, RT::kU16, 1, AC::kRo, BL::kStatus, 1, 0, kNoRange, kNoRange, "", "sequence number of the last answered command (any source)"},
    {"status.scan_id", 30, 1, RT::kU32, 1, AC::kRo, BL::kStatus, 1, 0, kNoRange, kNoRange, "", "scan id of the published result"},
    {"status.outcome_code", 32, 1, RT::kU16, 1, AC::kRo, BL::kStatus, 1, 0, kNoRange, kNoRange, "", "code of the last answered command"},
    {"status.outcome_source", 33, 1, RT::kU16, 1, AC::kRo, BL::kStatus, 1, 0, kNoRange, kNoRange, "", "source of the last answered command: 1 Modbus, 2 digital I/O, 3 host, 4 CAN"},
    {"status.outcome_reason", 34, 1, RT::kU16, 1, AC::kRo, BL::kStatus, 1, 0, kNoRange, kNoRange, "", "0 accepted, else why refused: 1 busy, 2 not in control, 3 fault active, 4 no fault, 5 unknown job, 6 nothing to abort, 7 stopping, 8 bad argument, 9 previous command pending, 10 job failed"},
    {"status.outcome_count", 35, 1, RT::kU16, 1, AC::kRo, BL::kStatus, 1, 0, kNoRange, kNoRange, "", "answers given so far (wraps): a change means a new answer"},
    {"status.scans_completed", 36, 1, RT::kU32, 1, AC::kRo, BL::kStatus, 1, 0, kNoRange, kNoRange, "", "scans that published a result since start"},
    {"status.scans_failed", 38, 1, RT::kU16, 1, AC::kRo, BL::kStatus, 1, 0, kNoRange, kNoRange, "", "scans that ended in a fault since start"},
    {"status.scans_aborted", 39, 1, RT::kU16, 1, AC::kRo, BL::kStatus, 1, 0, kNoRange, kNoRange, "", "scans aborted by a command or SIGTERM since start"},
    {"status.watchdog_trips", 40, 1, RT::kU16, 1, AC::kRo, BL::kStatus, 1, 0, kNoRange, kNoRange, "", "stages that ran past their watchdog limit since start"},
    {"status.can_error_frames", 41, 1, RT::kU16, 1, AC::kRo, BL::kStatus, 1, 0, kNoRange, kNoRange, "", "CAN error frames seen since start"},
    {"status.can_bus_off", 42, 1, RT::kU16, 1, AC::kRo, BL::kStatus, 1, 0, kNoRange, kNoRange, "", "CAN bus-off events since start"},
    {"status.modbus_clients", 43, 1, RT::kU16, 1, AC::kRo, BL::kStatus, 1, 0, kNoRange, kNoRange, "", "Modbus TCP clients connected now"},
    {"status.modbus_refused", 44, 1, RT::kU16, 1, AC::kRo, BL::kStatus, 1, 0, kNoRange, kNoRange, "", "Modbus TCP connections refused since start (cap, allow-list)"},
    {"status.crc", 47, 1, RT::kU16, 1, AC::kRo, BL::kStatus, 1, 0, kNoRange, kNoRange, "", "CRC-16/MODBUS of registers 16..46"},
    // command
    {"command.code", 64, 1, RT::kU16, 1, AC::kCommand, BL::kCommand, 1, 0, 0, 4, "", "0 none, 1 trigger, 2 abort, 3 acknowledge fault, 4 select job; acts when written"},
    {"command.seq", 65, 1, RT::kU16, 1, AC::kRw, BL::kCommand, 1, 0, 0, 65535, "", "client's sequence number; a command with the last accepted number is a repeat, not run again"},
    {"command.arg", 66, 1, RT::kU16, 1, AC::kRw, BL::kCommand, 1, 0, 0, 999, "", "job id of select job"},
    {"command.flange_position", 68, 3, RT::kF32, 1, AC::kRw, BL::kCommand, 1, 0, -10000, 10000, "mm", "robot flange x, y, z at the trigger, base frame"},
    {"command.flange_orientation", 74, 4, RT::kF32, 1, AC::kRw, BL::kCommand, 1, 0, -1.001, 1.001, "", "robot flange quaternion qw, qx, qy, qz at the trigger (unit)"},
    // configuration
    {"config.word_order", 96, 1, RT::kU16, 1, AC::kRw, BL::kConfig, 1, 0, 0, 1, "", "32-bit values: 0 ABCD (high word first), 1 CDAB"},
    {"config.job_id", 97, 1, RT::kU16, 1, AC::kRw, BL::kConfig, 1, 0, 0, 999, "", "job to run"},
    {"config.near_mm", 98, 1, RT::kF32, 1, AC::kRw, BL::kConfig, 1, 0, 50, 5000, "mm", "working range near end"},
    {"config.far_mm", 100, 1, RT::kF32, 1, AC::kRw, BL::kConfig, 1, 0, 50, 5000, "mm", "working range far end; at commit far - near >= 10"},
    {"config.commit", 102, 1, RT::kU16, 1, AC::kCommand, BL::kConfig, 1, 0, 0, 2, "", "1 commit the staged configuration (all or nothing), 2 discard it"},
    // result header
    {"result.scan_id", 128, 1, RT::kU32, 1, AC::kRo, BL::kResultHeader, 1, 0, kNoRange, kNoRange, "", "scan id"},
    {"result.status", 130, 1, RT::kU16, 1, AC::kRo, BL::kResultHeader, 1, 0, kNoRange, kNoRange, "", "0 none, 1 ok, 2 no seam, 3 failed"},
    {"result.flags", 131, 1, RT::kU16, 1, AC::kRo, BL::kResultHeader, 1, 0, kNoRange, kNoRange, "", "bits: 0 fit-up checked, 1 fit-up go, 2 path truncated, 3 primitives truncated"},
    {"result.valid_points", 132, 1, RT::kU32, 1, AC::kRo, BL::kResultHeader, 1, 0, kNoRange, kNoRange, "", "points in the cloud"},
    {"result.primitive_count", 134, 1, RT::kU16, 1, AC::kRo, BL::kResultHeader, 1, 0, kNoRange, kNoRange, "", "primitives found (slots hold the first 8)"},
    {"result.seam_count", 135, 1, RT::kU16, 1, AC::kRo, BL::kResultHeader, 1, 0, kNoRange, kNoRange, "", "seams found"},
    {"result.path_point_count", 136, 1, RT::kU16, 1, AC::kRo, BL::kResultHeader, 1, 0, kNoRange, kNoRange, "", "path points published, all seams"},
    {"result.path_page_count", 137, 1, RT::kU16, 1, AC::kRo, BL::kResultHeader, 1, 0, kNoRange, kNoRange, "", "pages of path points"},
    {"result.total_ms", 138, 1, RT::kU16, 1, AC::kRo, BL::kResultHeader, 1, 0, kNoRange, kNoRange, "ms", "scan time, saturated at 65535"},
    {"result.crc", 143, 1, RT::kU16, 1, AC::kRo, BL::kResultHeader, 1, 0, kNoRange, kNoRange, "", "CRC-16/MODBUS of registers 128..142"},
    // depth summary
    {"depth.scan_id", 144, 1, RT::kU32, 1, AC::kRo, BL::kDepth, 1, 0, kNoRange, kNoRange, "", "scan id"},
    {"depth.min_mm", 146, 1, RT::kF32, 1, AC::kRo, BL::kDepth, 1, 0, kNoRange, kNoRange, "mm", "nearest valid depth"},
    {"depth.max_mm", 148, 1, RT::kF32, 1, AC::kRo, BL::kDepth, 1, 0, kNoRange, kNoRange, "mm", "farthest valid depth"},
    {"depth.mean_mm", 150, 1, RT::kF32, 1, AC::kRo, BL::kDepth, 1, 0, kNoRange, kNoRange, "mm", "mean valid depth"},
    {"depth.valid_fraction", 152, 1, RT::kU16, 0.0001, AC::kRo, BL::kDepth, 1, 0, kNoRange, kNoRange, "", "share of pixels with a depth, 0..10000 = 0..1"},
    {"depth.crc", 159, 1, RT::kU16, 1, AC::kRo, BL::kDepth, 1, 0, kNoRange, kNoRange, "", "CRC-16/MODBUS of registers 144..158"},
    // primitives: 8 slots of 32 registers
    {"primitive.scan_id", 160, 1, RT::kU32, 1, AC::kRo, BL::kPrimitives, 8, 32, kNoRange, kNoRange, "", "scan id"},
    {"primitive.slot", 162, 1, RT::kU16, 1, AC::kRo, BL::kPrimitives, 8, 32, kNoRange, kNoRange, "", "slot index 0..7"},
    {"primitive.type", 163, 1, RT::kU16, 1, AC::kRo, BL::kPrimitives, 8, 32, kNoRange, kNoRange, "", "0 none, 1 plane, 2 cylinder, 3 quadric"},
    {"primitive.inliers", 164, 1, RT::kU32, 1, AC::kRo, BL::kPrimitives, 8, 32, kNoRange, kNoRange, "", "inlier points"},
    {"primitive.rms_mm", 166, 1, RT::kF32, 1, AC::kRo, BL::kPrimitives, 8, 32, kNoRange, kNoRange, "mm", "distance rms of the inliers"},
    {"primitive.params", 168, 10, RT::kF32, 1, AC::kRo, BL::kPrimitives, 8, 32, kNoRange, kNoRange, "mm", "plane: normal xyz, point xyz, extent length, width; cylinder: axis dir xyz, axis point xyz, radius, length; quadric: q0..q9"},
    {"primitive.region", 188, 1, RT::kI16, 1, AC::kRo, BL::kPrimitives, 8, 32, kNoRange, kNoRange, "", "region label, -1 none"},
    {"primitive.crc", 191, 1, RT::kU16, 1, AC::kRo, BL::kPrimitives, 8, 32, kNoRange, kNoRange, "", "CRC-16/MODBUS of the slot's registers 0..30"},
    // path paging
    {"path.page_index", 416, 1, RT::kU16, 1, AC::kRw, BL::kPathControl, 1, 0, 0, kMaxPathPages - 1, "", "page shown in the path page block (written by the client)"},
    {"page.scan_id", 420, 1, RT::kU32, 1, AC::kRo, BL::kPathPage, 1, 0, kNoRange, kNoRange, "", "scan id"},
    {"page.index", 422, 1, RT::kU16, 1, AC::kRo, BL::kPathPage, 1, 0, kNoRange, kNoRange, "", "index of this page"},
    {"page.points", 423, 1, RT::kU16, 1, AC::kRo, BL::kPathPage, 1, 0, kNoRange, kNoRange, "", "points in this page, 0..7"},
    {"page.first_point", 424, 1, RT::kU16, 1, AC::kRo, BL::kPathPage, 1, 0, kNoRange, kNoRange, "", "index of its first point in the whole path"},
    {"point.position", 425, 3, RT::kF32, 1, AC::kRo, BL::kPathPage, 7, 16, kNoRange, kNoRange, "mm", "x, y, z, robot base frame"},
    {"point.tangent", 431, 3, RT::kI16, 0.0001, AC::kRo, BL::kPathPage, 7, 16, kNoRange, kNoRange, "", "unit tangent along the path"},
    {"point.normal", 434, 3, RT::kI16, 0.0001, AC::kRo, BL::kPathPage, 7, 16, kNoRange, kNoRange, "", "mean of the two surface normals, toward the head; 0 unknown"},
    {"point.gap_mm", 437, 1, RT::kI16, 0.01, AC::kRo, BL::kPathPage, 7, 16, kNoRange, kNoRange, "mm", "gap width, -32768 not measured"},
    {"point.mismatch_mm", 438, 1, RT::kI16, 0.01, AC::kRo, BL::kPathPage, 7, 16, kNoRange, kNoRange, "mm", "height step a to b, -32768 not measured"},
    {"point.quality", 439, 1, RT::kU16, 0.0001, AC::kRo, BL::kPathPage, 7, 16, kNoRange, kNoRange, "", "0..10000 = 0..1"},
    {"point.seam", 440, 1, RT::kU16, 1, AC::kRo, BL::kPathPage, 7, 16, kNoRange, kNoRange, "", "low byte: seam index, high byte: seam type (0 butt, 1 fillet, 2 lap, 3 saddle)"},
    {"page.crc", 537, 1, RT::kU16, 1, AC::kRo, BL::kPathPage, 1, 0, kNoRange, kNoRange, "", "CRC-16/MODBUS of the page's registers 420..536"},
};

constexpr BlockRange kBlocks[] = {
    {BL::kIdentity, "identity", addr::kIdentity, 16, true},
    {BL::kStatus, "status", addr::kStatus, 32, true},
    {BL::kCommand, "command", addr::kCommand, 32, true},
    {BL::kConfig, "config", addr::kConfig, 16, true},
    {BL::kResultHeader, "result_header", addr::kResultHeader, 16, false},
    {BL::kDepth, "depth", addr::kDepth, 16, false},
    {BL::kPrimitives, "primitives", addr::kPrimitives, kMaxPrimitiveSlots * kPrimitiveSlotRegs, false},
    {BL::kPathControl, "path_control", addr::kPathControl, 4, true},
    {BL::kPathPage, "path_page", addr::kPathPage, kPageRegs, false},
};

int Registers(const RegisterEntry& e) { return e.count * RegisterWidth(e.type); }

// Register ranges covered in the image: header, depth, primitive slots, one page.
constexpr int kImageBase = addr::kResultHeader;

void SetCrc(std::uint16_t* block, int n) {  // the last word of `n` is the CRC of the ones before
  block[n - 1] = Crc16Words({block, static_cast<std::size_t>(n - 1)});
}

void SetAllCrcs(ResultImage* im) {
  std::uint16_t* r = im->regs.data();
  SetCrc(r + (addr::kResultHeader - kImageBase), 16);
  SetCrc(r + (addr::kDepth - kImageBase), 16);
  for (int s = 0; s < kMaxPrimitiveSlots; ++s)
    SetCrc(r + (addr::kPrimitives - kImageBase) + s * kPrimitiveSlotRegs, kPrimitiveSlotRegs);
  for (auto& page : im->pages) SetCrc(page.data(), kPageRegs);
}

template <typename... A>
void Reason(Response* r, const char* fmt, A... args) {
  std::snprintf(r->reason, sizeof r->reason, fmt, args...);
}

bool Writable(std::uint16_t a) {
  const RegisterEntry* e = FindEntry(a);
  return e && e->access != Access::kRo;
}

}  // namespace

std::span<const RegisterEntry> RegisterMap() { return kMap; }
std::span<const BlockRange> Blocks() { return kBlocks; }

const BlockRange* FindBlock(std::uint16_t address) {
  for (const BlockRange& b : kBlocks)
    if (address >= b.first && address < b.first + b.count) return &b;
  return nullptr;
}

int RegisterWidth(RegType type) { return type == RegType::kU16 || type == RegType::kI16 ? 1 : 2; }

const char* RegTypeName(RegType type) {
  switch (type) {
    case RegType::kU16: return "u16";
    case RegType::kI16: return "i16";
    case RegType::kU32: return "u32";
    case RegType::kI32: return "i32";
    case RegType::kF32: return "f32";
  }
  return "?";
}

const char* AccessName(Access access) {
  switch (access) {
    case Access::kRo: return "ro";
    case Access::kRw: return "rw";
    case Access::kCommand: return "command";
  }
  return "?";
}

const char* BlockName(Block block) {
  for (const BlockRange& b : kBlocks)
    if (b.block == block) return b.name;
  return "?";
}

const RegisterEntry* FindEntry(std::uint16_t address, int* slot, int* index) {
  for (const RegisterEntry& e : kMap) {
    for (int s = 0; s < e.repeat; ++s) {
      const int first = e.address + s * e.stride;
      if (address >= first && address < first + Registers(e)) {
        if (slot) *slot = s;
        if (index) *index = (address - first) / RegisterWidth(e.type);
        return &e;
      }
    }
  }
  return nullptr;
}

// ---------------------------------------------------------------------------------------------------

void PutU32(std::uint16_t* regs, std::uint32_t v, WordOrder order) {
  const auto hi = static_cast<std::uint16_t>(v >> 16), lo = static_cast<std::uint16_t>(v & 0xFFFF);
  regs[0] = order == WordOrder::kABCD ? hi : lo;
  regs[1] = order == WordOrder::kABCD ? lo : hi;
}

std::uint32_t GetU32(const std::uint16_t* regs, WordOrder order) {
  const std::uint32_t a = regs[0], b = regs[1];
  return order == WordOrder::kABCD ? (a << 16 | b) : (b << 16 | a);
}

void PutF32(std::uint16_t* regs, float v, WordOrder order) { PutU32(regs, std::bit_cast<std::uint32_t>(v), order); }
float GetF32(const std::uint16_t* regs, WordOrder order) { return std::bit_cast<float>(GetU32(regs, order)); }

std::int16_t ScaleI16(double value, double scale) {
  if (!std::isfinite(value)) return kI16NotMeasured;
  const double raw = std::round(value / scale);
  return static_cast<std::int16_t>(std::clamp(raw, -32767.0, 32767.0));  // -32768 is "not measured"
}

std::uint16_t ScaleU16(double value, double scale) {
  if (!std::isfinite(value)) return 0;
  return static_cast<std::uint16_t>(std::clamp(std::round(value / scale), 0.0, 65535.0));
}

double ReadValue(const RegisterEntry& e, const std::uint16_t* regs, WordOrder order) {
  switch (e.type) {
    case RegType::kU16: return regs[0] * e.scale;
    case RegType::kI16: return ToI16(regs[0]) * e.scale;
    case RegType::kU32: return GetU32(regs, order) * e.scale;
    case RegType::kI32: return GetI32(regs, order) * e.scale;
    case RegType::kF32: return GetF32(regs, order) * e.scale;
  }
  return 0;
}

std::uint16_t Crc16(std::span<const std::uint8_t> bytes) {
  std::uint16_t crc = 0xFFFF;
  for (std::uint8_t b : bytes) {
    crc ^= b;
    for (int i = 0; i < 8; ++i) crc = (crc & 1) ? static_cast<std::uint16_t>((crc >> 1) ^ 0xA001) : crc >> 1;
  }
  return crc;
}

std::uint16_t Crc16Words(std::span<const std::uint16_t> words) {
  std::uint16_t crc = 0xFFFF;
  for (std::uint16_t w : words) {
    const std::uint8_t bytes[2] = {static_cast<std::uint8_t>(w >> 8), static_cast<std::uint8_t>(w & 0xFF)};
    for (std::uint8_t b : bytes) {
      crc ^= b;
      for (int i = 0; i < 8; ++i) crc = (crc & 1) ? static_cast<std::uint16_t>((crc >> 1) ^ 0xA001) : crc >> 1;
    }
  }
  return crc;
}

// ---------------------------------------------------------------------------------------------------

void EncodeResultImage(const ResultData& d, WordOrder o, ResultImage* im) {
  im->regs.fill(0);
  im->scan_id = d.scan_id;
  im->order = o;
  std::uint16_t* h = im->regs.data() + (addr::kResultHeader - kImageBase);
  const int points = std::clamp(d.path_point_count, 0, kMaxPathPoints);
  const int pages = (points + kPointsPerPage - 1) / kPointsPerPage;
  PutU32(h + 0, d.scan_id, o);
  h[2] = static_cast<std::uint16_t>(d.status);
  h[3] = static_cast<std::uint16_t>((d.fit_up_checked ? 1 : 0) | (d.fit_up_go ? 2 : 0) |
                                    (d.path_point_count > kMaxPathPoints ? 4 : 0) |
                                    (d.primitive_count > kMaxPrimitiveSlots ? 8 : 0));
  PutU32(h + 4, d.valid_points, o);
  h[6] = static_cast<std::uint16_t>(std::clamp(d.primitive_count, 0, 65535));
  h[7] = static_cast<std::uint16_t>(std::clamp(d.seam_count, 0, 65535));
  h[8] = static_cast<std::uint16_t>(points);
  h[9] = static_cast<std::uint16_t>(pages);
  h[10] = ScaleU16(d.total_ms, 1);

  std::uint16_t* dp = im->regs.data() + (addr::kDepth - kImageBase);
  PutU32(dp + 0, d.scan_id, o);
  PutF32(dp + 2, d.depth_min_mm, o);
  PutF32(dp + 4, d.depth_max_mm, o);
  PutF32(dp + 6, d.depth_mean_mm, o);
  dp[8] = ScaleU16(d.valid_fraction, 0.0001);

  const int prims = std::clamp(d.primitive_count, 0, kMaxPrimitiveSlots);
  for (int s = 0; s < kMaxPrimitiveSlots; ++s) {
    std::uint16_t* p = im->regs.data() + (addr::kPrimitives - kImageBase) + s * kPrimitiveSlotRegs;
    PutU32(p + 0, d.scan_id, o);
    p[2] = static_cast<std::uint16_t>(s);
    if (s < prims) {
      const PrimitiveData& q = d.primitives[s];
      p[3] = static_cast<std::uint16_t>(q.type);
      PutU32(p + 4, q.inliers, o);
      PutF32(p + 6, q.rms_mm, o);
      for (int i = 0; i < kPrimitiveParams; ++i) PutF32(p + 8 + 2 * i, q.params[i], o);
      p[28] = FromI16(q.region);
    } else {
      p[28] = FromI16(-1);
    }
  }

  for (int g = 0; g < kMaxPathPages; ++g) {
    std::uint16_t* pg = im->pages[g].data();
    std::fill(pg, pg + kPageRegs, std::uint16_t{0});
    PutU32(pg + 0, d.scan_id, o);
    pg[2] = static_cast<std::uint16_t>(g);
    const int first = g * kPointsPerPage;
    const int n = std::clamp(points - first, 0, kPointsPerPage);
    pg[3] = static_cast<std::uint16_t>(n);
    pg[4] = static_cast<std::uint16_t>(std::min(first, 65535));
    for (int i = 0; i < n; ++i) {
      const PathPointData& q = d.points[first + i];
      std::uint16_t* r = pg + kPageHeaderRegs + i * kPathPointRegs;
      PutF32(r + 0, q.x_mm, o);
      PutF32(r + 2, q.y_mm, o);
      PutF32(r + 4, q.z_mm, o);
      for (int k = 0; k < 3; ++k) r[6 + k] = FromI16(ScaleI16(q.tangent[k], 0.0001));
      for (int k = 0; k < 3; ++k) r[9 + k] = FromI16(ScaleI16(q.normal[k], 0.0001));
      r[12] = FromI16(ScaleI16(q.gap_mm, 0.01));
      r[13] = FromI16(ScaleI16(q.mismatch_mm, 0.01));
      r[14] = ScaleU16(q.quality, 0.0001);
      r[15] = static_cast<std::uint16_t>(q.seam | q.seam_type << 8);
    }
  }
  SetAllCrcs(im);
}

void ReorderResultImage(const ResultImage& from, WordOrder order, ResultImage* to) {
  if (&from != to) *to = from;
  to->order = order;
  if (from.order == order) return;
  for (const RegisterEntry& e : kMap) {
    if (RegisterWidth(e.type) != 2) continue;
    const bool page = e.block == Block::kPathPage;
    if (!page && (e.address < kImageBase || e.address >= addr::kPathControl)) continue;
    for (int s = 0; s < e.repeat; ++s)
      for (int v = 0; v < e.count; ++v) {
        const int a = e.address + s * e.stride + 2 * v;
        if (page) {
          for (auto& pg : to->pages) std::swap(pg[a - addr::kPathPage], pg[a - addr::kPathPage + 1]);
        } else {
          std::swap(to->regs[a - kImageBase], to->regs[a - kImageBase + 1]);
        }
      }
  }
  SetAllCrcs(to);
}

// ---------------------------------------------------------------------------------------------------

const char* ExceptionName(Exception e) {
  switch (e) {
    case Exception::kNone: return "none";
    case Exception::kIllegalFunction: return "illegal function";
    case Exception::kIllegalDataAddress: return "illegal data address";
    case Exception::kIllegalDataValue: return "illegal data value";
    case Exception::kServerFailure: return "server device failure";
    case Exception::kServerBusy: return "server device busy";
    case Exception::kGatewayTargetFailed: return "gateway target device failed to respond";
  }
  return "?";
}

namespace {

Exception CheckRead(std::uint16_t address, int quantity, Response* r) {
  if (quantity < 1 || quantity > kMaxReadQuantity) {
    Reason(r, "read quantity %d not in 1..%d", quantity, kMaxReadQuantity);
    return Exception::kIllegalDataValue;
  }
  for (int a = address; a < address + quantity; ++a) {
    if (a > 0xFFFF || !FindBlock(static_cast<std::uint16_t>(a))) {
      Reason(r, "register %d is not mapped", a);
      return Exception::kIllegalDataAddress;
    }
  }
  return Exception::kNone;
}

Exception CheckWrite(std::uint16_t address, int quantity, std::size_t values, int max_quantity, Response* r) {
  if (quantity < 1 || quantity > max_quantity || values != static_cast<std::size_t>(quantity)) {
    Reason(r, "write quantity %d (values %zu) not in 1..%d", quantity, values, max_quantity);
    return Exception::kIllegalDataValue;
  }
  for (int a = address; a < address + quantity; ++a) {
    if (a > 0xFFFF || !Writable(static_cast<std::uint16_t>(a))) {
      const RegisterEntry* e = a > 0xFFFF ? nullptr : FindEntry(static_cast<std::uint16_t>(a));
      Reason(r, "register %d%s%s is not writable", a, e ? " " : "", e ? e->name : "");
      return Exception::kIllegalDataAddress;
    }
  }
  return Exception::kNone;
}

}  // namespace

Response CheckRequest(const ServerConfig& config, const Request& q) {
  Response r;
  if (q.unit_id != config.unit_id && q.unit_id != 0 && q.unit_id != 255) {
    Reason(&r, "unit id %d, this head is %d", q.unit_id, config.unit_id);
    if (config.wrong_unit == UnitIdPolicy::kIgnore)
      r.respond = false;
    else
      r.exception = Exception::kGatewayTargetFailed;
    return r;
  }
  switch (q.function) {
    case 3:
    case 4:
      r.exception = CheckRead(q.address, q.quantity, &r);
      break;
    case 6:
      r.exception = CheckWrite(q.address, q.quantity, q.values.size(), 1, &r);
      break;
    case 16:
      r.exception = CheckWrite(q.address, q.quantity, q.values.size(), kMaxWriteQuantity, &r);
      break;
    case 23: {
      // Quantities first (03), then addresses (02), as the spec orders them.
      Response w;
      const Exception ew = CheckWrite(q.write_address, static_cast<int>(q.values.size()), q.values.size(),
                                      kMaxRwWriteQuantity, &w);
      const Exception er = CheckRead(q.address, q.quantity, &r);
      if (er == Exception::kIllegalDataValue) {
        r.exception = er;
      } else if (ew != Exception::kNone) {
        r = w;
        r.exception = ew;
      } else {
        r.exception = er;
      }
      break;
    }
    default:
      Reason(&r, "function code %d not supported (03, 04, 06, 16, 23)", q.function);
      r.exception = Exception::kIllegalFunction;
  }
  return r;
}

// ---------------------------------------------------------------------------------------------------

namespace {

void EncodeConfig(std::uint16_t* live, const ActiveConfig& c) {
  live[addr::kWordOrder] = static_cast<std::uint16_t>(c.word_order);
  live[addr::kJobId] = c.job_id;
  PutF32(live + addr::kNearMm, c.near_mm, c.word_order);
  PutF32(live + addr::kFarMm, c.far_mm, c.word_order);
  live[addr::kConfigCommit] = 0;
}

}  // namespace

ModbusServer::ModbusServer(const ServerConfig& config, const ActiveConfig& initial)
    : config_(config), active_(initial) {
  for (ResultImage& im : images_) {
    im.order = active_.word_order;
    SetAllCrcs(&im);
  }
  std::lock_guard lock(mu_);
  EncodeConfig(live_.data(), active_);
  PutF32(live_.data() + addr::kFlangePose + 6, 1.0f, active_.word_order);  // qw = 1
  EncodeStatusLocked();
}

void ModbusServer::EncodeStatusLocked() {
  std::uint16_t* l = live_.data();
  const WordOrder o = active_.word_order;
  l[0] = kVendorId;
  l[1] = kProductId;
  PutU32(l + 2, config_.firmware_version, o);
  l[4] = kMapVersion;
  l[5] = kMaxPrimitiveSlots;
  l[6] = kPointsPerPage;
  l[7] = kMaxPathPages;
  std::uint16_t* s = l + addr::kStatus;
  const HeadStatus& st = status_;
  const bool fault = st.fault || st.state == HeadState::kFault;
  s[0] = static_cast<std::uint16_t>(
      (st.ready ? status_bit::kReady : 0) | (st.state == HeadState::kCapturing ? status_bit::kBusy : 0) |
      (st.state == HeadState::kProcessing ? status_bit::kProcessing : 0) |
      (has_result_ ? status_bit::kResultReady : 0) | (fault ? status_bit::kFault : 0) |
      (st.exposure_done ? status_bit::kExposureDone : 0) |
      (config_status_ == ConfigStatus::kPending ? status_bit::kConfigPending : 0) |
      (st.command_source == CommandSource::kModbus ? status_bit::kModbusControl : 0));
  s[1] = static_cast<std::uint16_t>(st.state);
  s[2] = st.error_code;
  s[3] = st.heartbeat;
  s[4] = st.fault_count;
  s[5] = overwritten_;
  s[6] = static_cast<std::uint16_t>(st.command_source);
  s[7] = last_seq_;
  s[8] = static_cast<std::uint16_t>(last_command_);
  s[9] = st.job_id;  // the job that runs (a committed config.job_id is a request the firmware answers)
  s[10] = static_cast<std::uint16_t>(active_.word_order);
  s[11] = static_cast<std::uint16_t>(config_status_);
  s[12] = config_error_address_;
  s[13] = outcome_.seq;
  PutU32(s + 14, images_[front_].scan_id, o);
  s[16] = static_cast<std::uint16_t>(outcome_.code);
  s[17] = static_cast<std::uint16_t>(outcome_.source);
  s[18] = static_cast<std::uint16_t>(outcome_.reason);
  s[19] = outcome_count_;
  PutU32(s + 20, st.scans_completed, o);
  s[22] = st.scans_failed;
  s[23] = st.scans_aborted;
  s[24] = st.watchdog_trips;
  s[25] = st.can_error_frames;
  s[26] = st.can_bus_off;
  s[27] = st.modbus_clients;
  s[28] = st.modbus_refused;
  SetCrc(s, 32);
}

void ModbusServer::ReadLocked(std::uint16_t address, int quantity, std::uint16_t* out) {
  const ResultImage& im = images_[front_];
  for (int i = 0; i < quantity; ++i) {
    const int a = address + i;
    if (a < addr::kResultHeader) {
      out[i] = live_[a];
    } else if (a < addr::kPathControl) {
      out[i] = im.regs[a - addr::kResultHeader];
      if (a < addr::kDepth) result_read_ = true;
    } else if (a < addr::kPathPage) {
      out[i] = a == addr::kPageIndex ? page_index_ : 0;
    } else {
      out[i] = im.pages[page_index_][a - addr::kPathPage];
    }
  }
}

Exception ModbusServer::WriteLocked(std::uint16_t address, std::span<const std::uint16_t> values, Response* r) {
  std::array<std::uint16_t, addr::kResultHeader> scratch = live_;
  std::uint16_t page = page_index_;
  const int end = address + static_cast<int>(values.size());
  for (int i = 0; i < static_cast<int>(values.size()); ++i) {
    const int a = address + i;
    if (a == addr::kPageIndex)
      page = values[i];
    else
      scratch[a] = values[i];
  }
  const auto covered = [&](int a) { return a >= address && a < end; };
  const WordOrder staged_order = scratch[addr::kWordOrder] == 1 ? WordOrder::kCDAB : WordOrder::kABCD;

  // Every value this write covers entirely, against its range.
  for (const RegisterEntry& e : kMap) {
    if (e.access == Access::kRo || e.min == e.max) continue;
    for (int v = 0; v < e.count; ++v) {
      const int a = e.address + v * RegisterWidth(e.type);
      if (!covered(a) || !covered(a + RegisterWidth(e.type) - 1)) continue;
      const WordOrder o = e.block == Block::kConfig ? staged_order : active_.word_order;
      const double x = a == addr::kPageIndex ? page : ReadValue(e, scratch.data() + a, o);
      if (!(x >= e.min && x <= e.max)) {
        Reason(r, "%s%s = %g not in [%g, %g]", e.name, e.count > 1 ? "[]" : "", x, e.min, e.max);
        return Exception::kIllegalDataValue;
      }
    }
  }

  // A command.
  bool run_command = false;
  Command cmd;
  if (covered(addr::kCommandReg) && scratch[addr::kCommandReg] != 0) {
    cmd.code = static_cast<CommandCode>(scratch[addr::kCommandReg]);
    cmd.seq = scratch[addr::kCommandSeq];
    cmd.arg = scratch[addr::kCommandArg];
    for (int k = 0; k < 7; ++k) cmd.flange_pose[k] = GetF32(scratch.data() + addr::kFlangePose + 2 * k, active_.word_order);
    cmd.has_pose = true;
    if (status_.command_source != CommandSource::kModbus) {
      Reason(r, "command.code: control is held by %s, not Modbus", CommandSourceName(status_.command_source));
      RefuseLocked(cmd, Refusal::kNotInControl);
      return Exception::kServerFailure;
    }
    const bool repeat = has_last_seq_ && cmd.seq == last_seq_;
    if (!repeat) {
      if (command_pending_ && cmd.code != CommandCode::kAbort) {
        Reason(r, "command.code: the previous command (seq %u) is not taken yet", last_seq_);
        RefuseLocked(cmd, Refusal::kPending);
        return Exception::kServerBusy;
      }
      const bool busy = status_.state == HeadState::kCapturing || status_.state == HeadState::kProcessing ||
                        status_.state == HeadState::kStopping;
      if (busy && (cmd.code == CommandCode::kTrigger || cmd.code == CommandCode::kSelectJob)) {
        Reason(r, "command.code = %u (%s): the head is %s", static_cast<unsigned>(cmd.code),
               CommandCodeName(cmd.code), HeadStateName(status_.state));
        RefuseLocked(cmd, status_.state == HeadState::kStopping ? Refusal::kStopping : Refusal::kBusy);
        return Exception::kServerBusy;
      }
      if (cmd.code == CommandCode::kTrigger) {
        double n2 = 0;
        for (int k = 0; k < 7; ++k) {
          if (!std::isfinite(cmd.flange_pose[k]) || std::abs(cmd.flange_pose[k]) > (k < 3 ? 10000 : 1.001)) {
            Reason(r, "command.flange_%s[%d] = %g out of range", k < 3 ? "position" : "orientation", k < 3 ? k : k - 3,
                   cmd.flange_pose[k]);
            return Exception::kIllegalDataValue;
          }
          if (k >= 3) n2 += double(cmd.flange_pose[k]) * cmd.flange_pose[k];
        }
        if (std::abs(std::sqrt(n2) - 1) > 1e-3) {
          Reason(r, "command.flange_orientation: quaternion norm %.4f, not 1", std::sqrt(n2));
          return Exception::kIllegalDataValue;
        }
      }
      if (cmd.code == CommandCode::kSelectJob && cmd.arg > 999) {
        Reason(r, "command.arg = %u not a job id (0..999)", cmd.arg);
        return Exception::kIllegalDataValue;
      }
      run_command = true;
    }
  }

  // A configuration commit or discard.
  const std::uint16_t commit = covered(addr::kConfigCommit) ? scratch[addr::kConfigCommit] : 0;
  ActiveConfig next = active_;
  if (commit == 1) {
    next.word_order = staged_order;
    next.job_id = scratch[addr::kJobId];
    next.near_mm = GetF32(scratch.data() + addr::kNearMm, staged_order);
    next.far_mm = GetF32(scratch.data() + addr::kFarMm, staged_order);
    int bad = -1;
    for (const RegisterEntry& e : kMap) {
      if (e.block != Block::kConfig || e.access != Access::kRw) continue;
      const double x = ReadValue(e, scratch.data() + e.address, staged_order);
      if (!(x >= e.min && x <= e.max)) {
        Reason(r, "config commit: %s = %g not in [%g, %g]", e.name, x, e.min, e.max);
        bad = e.address;
        break;
      }
    }
    if (bad < 0 && !(next.far_mm - next.near_mm >= 10)) {
      Reason(r, "config commit: config.far_mm %g - config.near_mm %g < 10", next.far_mm, next.near_mm);
      bad = addr::kFarMm;
    }
    if (bad >= 0) {
      config_status_ = ConfigStatus::kRejected;
      config_error_address_ = static_cast<std::uint16_t>(bad);
      return Exception::kIllegalDataValue;
    }
  }

  // Valid: apply all of it.
  const bool config_written = address < addr::kConfig + 16 && end > addr::kConfig;
  live_ = scratch;
  page_index_ = page;
  if (run_command) {
    command_ = cmd;
    command_pending_ = true;
    has_last_seq_ = true;
    last_seq_ = cmd.seq;
    last_command_ = cmd.code;
  }
  if (commit == 1 || commit == 2) {
    if (commit == 1) {
      const WordOrder old = active_.word_order;
      active_ = next;
      if (old != active_.word_order) {
        // Command registers re-encoded too, so a read-back shows the values in the new order.
        for (int k = 0; k < 7; ++k)
          PutF32(live_.data() + addr::kFlangePose + 2 * k, GetF32(live_.data() + addr::kFlangePose + 2 * k, old),
                 active_.word_order);
        const int back = 1 - front_;
        ReorderResultImage(images_[front_], active_.word_order, &images_[back]);
        front_ = back;
      }
    }
    EncodeConfig(live_.data(), active_);
    config_status_ = ConfigStatus::kApplied;
    config_error_address_ = 0xFFFF;
  } else if (config_written) {
    config_status_ = ConfigStatus::kPending;
  }
  return Exception::kNone;
}

Response ModbusServer::Handle(const Request& q, std::span<std::uint16_t> out) {
  Response r = CheckRequest(config_, q);
  if (!r.ok()) return r;
  const bool reads = q.function == 3 || q.function == 4 || q.function == 23;
  if (reads && out.size() < q.quantity) {
    Reason(&r, "output span of %zu registers for %u", out.size(), q.quantity);
    r.exception = Exception::kServerFailure;
    return r;
  }
  if (q.function == 3 || q.function == 4) {
    std::lock_guard lock(mu_);
    ReadLocked(q.address, q.quantity, out.data());
    r.read_count = q.quantity;
    return r;
  }
  std::lock_guard publish(publish_mu_);  // a word order commit rewrites the back buffer
  std::lock_guard lock(mu_);
  const std::uint16_t waddr = q.function == 23 ? q.write_address : q.address;
  r.exception = WriteLocked(waddr, q.values, &r);
  EncodeStatusLocked();
  if (r.exception == Exception::kNone && q.function == 23) {
    ReadLocked(q.address, q.quantity, out.data());
    r.read_count = q.quantity;
  }
  return r;
}

void ModbusServer::Publish(const ResultData& data) {
  std::lock_guard publish(publish_mu_);
  WordOrder order;
  {
    std::lock_guard lock(mu_);
    order = active_.word_order;
  }
  const int back = 1 - front_;  // front_ changes only under publish_mu_, which this thread holds
  EncodeResultImage(data, order, &images_[back]);
  std::lock_guard lock(mu_);
  if (has_result_ && !result_read_ && overwritten_ < 0xFFFF) ++overwritten_;
  front_ = back;
  has_result_ = true;
  result_read_ = false;
  EncodeStatusLocked();
}

void ModbusServer::RefuseLocked(const Command& cmd, Refusal reason) {
  outcome_.seq = cmd.seq;
  outcome_.code = cmd.code;
  outcome_.source = CommandSource::kModbus;
  outcome_.reason = reason;
  ++outcome_count_;
}

void ModbusServer::SetStatus(const HeadStatus& status) {
  std::lock_guard lock(mu_);
  if (status.outcome.count != firmware_outcomes_) {  // a new answer from the firmware
    firmware_outcomes_ = status.outcome.count;
    outcome_ = status.outcome;
    ++outcome_count_;
  }
  status_ = status;
  EncodeStatusLocked();
}

bool ModbusServer::TakeCommand(Command* command) {
  std::lock_guard lock(mu_);
  if (!command_pending_) return false;
  *command = command_;
  command_pending_ = false;
  return true;
}

ActiveConfig ModbusServer::active_config() const {
  std::lock_guard lock(mu_);
  return active_;
}

std::uint16_t ModbusServer::overwritten_results() const {
  std::lock_guard lock(mu_);
  return overwritten_;
}

}  // namespace seamhead::comms
