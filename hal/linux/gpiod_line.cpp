#include "hal/linux/gpiod_line.h"

#include <cerrno>
#include <cstring>

namespace seamhead::linux_hal {
namespace {

Code GpioErrnoCode(int err) {
  switch (err) {
    case ENOENT:
    case ENODEV:
      return Code::kNotFound;
    case EINVAL:
      return Code::kInvalidArgument;
    default:
      return Code::kUnavailable;  // EBUSY, EACCES, EIO ...
  }
}

ChipBy ChipKind(const std::string& chip) {
  if (!chip.empty() && chip[0] == '/') return ChipBy::kPath;
  if (chip.rfind("gpiochip", 0) == 0) return ChipBy::kName;
  return ChipBy::kLabel;
}

}  // namespace

GpioLineHandle::GpioLineHandle(const GpioLineConfig& config, const char* role, GpiodLib& lib)
    : config_(config), role_(role), consumer_(std::string("seamhead-") + role), lib_(lib) {
  if (config_.offset >= 0)
    std::snprintf(describe_, sizeof(describe_), "%s (%s line %d)", role_.c_str(), config_.chip.c_str(),
                  config_.offset);
  else
    std::snprintf(describe_, sizeof(describe_), "%s (%s line '%s')", role_.c_str(), config_.chip.c_str(),
                  config_.name.c_str());
}

GpioLineHandle::~GpioLineHandle() {
  Close();
}

Status GpioLineHandle::Open(bool output, bool initial) {
  Close();
  if (config_.chip.empty())
    return Status::Error(Code::kInvalidArgument, "gpio: %s: chip is empty", role_.c_str());
  if (config_.offset < 0 && config_.name.empty())
    return Status::Error(Code::kInvalidArgument, "gpio: %s: give a line offset or a line name",
                         role_.c_str());
  const ChipBy by = ChipKind(config_.chip);
  chip_ = lib_.OpenChip(by, config_.chip.c_str());
  if (!chip_)
    return Status::Error(GpioErrnoCode(errno), "gpio: %s: cannot open chip %s '%s': %s", role_.c_str(),
                         by == ChipBy::kPath   ? "path"
                         : by == ChipBy::kName ? "name"
                                               : "label",
                         config_.chip.c_str(), std::strerror(errno));
  GpioLine* line = nullptr;
  if (config_.offset >= 0) {
    const int lines = lib_.NumLines(chip_);
    if (config_.offset >= lines) {
      const Status st = Status::Error(Code::kNotFound, "gpio: %s: chip %s has %d lines, no line %d",
                                      role_.c_str(), config_.chip.c_str(), lines, config_.offset);
      Close();
      return st;
    }
    line = lib_.GetLine(chip_, static_cast<unsigned>(config_.offset));
  } else {
    line = lib_.FindLine(chip_, config_.name.c_str());
  }
  if (!line) {
    const Status st = Status::Error(GpioErrnoCode(errno), "gpio: %s: no such line on chip %s: %s", describe_,
                                    config_.chip.c_str(), std::strerror(errno));
    Close();
    return st;
  }
  offset_ = lib_.LineOffset(line);
  std::snprintf(describe_, sizeof(describe_), "%s (%s line %u)", role_.c_str(), config_.chip.c_str(),
                offset_);
  const int r = output ? lib_.RequestOutput(line, consumer_.c_str(), config_.active_low, initial ? 1 : 0)
                       : lib_.RequestBothEdges(line, consumer_.c_str(), config_.active_low);
  if (r < 0) {
    const int err = errno;
    const char* user = lib_.LineConsumer(line);
    const Status st = Status::Error(GpioErrnoCode(err), "gpio: %s: request as %s failed: %s%s%s%s", describe_,
                                    output ? "output" : "edge input", std::strerror(err),
                                    user ? " (used by '" : "", user ? user : "", user ? "')" : "");
    Close();
    return st;
  }
  line_ = line;
  return Status::Ok();
}

void GpioLineHandle::Close() {
  if (line_) lib_.Release(line_);
  line_ = nullptr;
  if (chip_) lib_.CloseChip(chip_);
  chip_ = nullptr;
}

Status GpioOut::DoSetState(bool active) {
  if (!handle_.is_open()) return Status::Error(Code::kFailedPrecondition, "gpio: %s: not open", describe());
  if (handle_.lib().SetValue(handle_.line(), active ? 1 : 0) < 0)
    return Status::Error(Code::kUnavailable, "gpio: %s: set %s failed: %s", describe(),
                         active ? "active" : "inactive", std::strerror(errno));
  return Status::Ok();
}

Result<bool> GpioOut::GetState() {
  if (!handle_.is_open()) return Status::Error(Code::kFailedPrecondition, "gpio: %s: not open", describe());
  const int v = handle_.lib().GetValue(handle_.line());
  if (v < 0)
    return Status::Error(Code::kUnavailable, "gpio: %s: read back failed: %s", describe(),
                         std::strerror(errno));
  return v != 0;
}

Result<bool> GpioIn::DoGetState() {
  if (!handle_.is_open()) return Status::Error(Code::kFailedPrecondition, "gpio: %s: not open", describe());
  const int v = handle_.lib().GetValue(handle_.line());
  if (v < 0)
    return Status::Error(Code::kUnavailable, "gpio: %s: read failed: %s", describe(), std::strerror(errno));
  return v != 0;
}

Result<hal::Edge> GpioIn::DoWaitEdge(hal::TimeNs deadline) {
  if (!handle_.is_open()) return Status::Error(Code::kFailedPrecondition, "gpio: %s: not open", describe());
  GpiodLib& lib = handle_.lib();
  const hal::TimeNs start = clock_.Now();
  for (;;) {
    const hal::TimeNs now = clock_.Now();
    // A zero timeout still takes an edge that is already queued.
    const int r = lib.WaitEvent(handle_.line(), deadline > now ? deadline - now : 0);
    if (r < 0) {
      if (errno == EINTR) continue;
      return Status::Error(Code::kUnavailable, "gpio: %s: event wait failed: %s", describe(),
                           std::strerror(errno));
    }
    if (r == 0) break;
    GpioEvent ev;
    if (lib.ReadEvent(handle_.line(), &ev) < 0)
      return Status::Error(Code::kUnavailable, "gpio: %s: event read failed: %s", describe(),
                           std::strerror(errno));
    if (have_last_ && ev.timestamp_ns < last_edge_ns_ + debounce_ns_) {
      ++bounces_;
      continue;
    }
    have_last_ = true;
    last_edge_ns_ = ev.timestamp_ns;
    return hal::Edge{ev.rising, ev.timestamp_ns};
  }
  return Status::Error(
      Code::kDeadlineExceeded, "gpio: %s: no edge within %d ms", describe(),
      static_cast<int>(((deadline > start ? deadline - start : 0) + hal::kNsPerMs / 2) / hal::kNsPerMs));
}

// --- probe ----------------------------------------------------------------

std::vector<ProbedGpioChip> ProbeGpioChips(GpiodLib& lib) {
  std::vector<ProbedGpioChip> out;
  for (int i = 0; i < 64; ++i) {
    const std::string name = "gpiochip" + std::to_string(i);
    GpioChip* chip = lib.OpenChip(ChipBy::kName, name.c_str());
    if (!chip) continue;
    const char* label = lib.ChipLabel(chip);
    out.push_back({name, label ? label : "", lib.NumLines(chip)});
    lib.CloseChip(chip);
  }
  return out;
}

ProbedGpioLine ProbeGpioLine(const GpioLineConfig& config, GpiodLib& lib) {
  ProbedGpioLine p;
  const ChipBy by = ChipKind(config.chip);
  GpioChip* chip = lib.OpenChip(by, config.chip.c_str());
  if (!chip) {
    p.error = "cannot open chip '" + config.chip + "': " + std::strerror(errno);
    return p;
  }
  const char* name = lib.ChipName(chip);
  const char* label = lib.ChipLabel(chip);
  p.chip = name ? name : config.chip;
  p.label = label ? label : "";
  GpioLine* line = nullptr;
  if (config.offset >= 0) {
    const int lines = lib.NumLines(chip);
    if (config.offset < lines)
      line = lib.GetLine(chip, static_cast<unsigned>(config.offset));
    else
      p.error = "chip " + p.chip + " has " + std::to_string(lines) + " lines, no line " +
                std::to_string(config.offset);
  } else {
    line = lib.FindLine(chip, config.name.c_str());
    if (!line) p.error = "no line named '" + config.name + "' on chip " + p.chip;
  }
  if (line) {
    p.found = true;
    p.offset = lib.LineOffset(line);
    const char* line_name = lib.LineName(line);
    const char* consumer = lib.LineConsumer(line);
    p.name = line_name ? line_name : "";
    p.consumer = consumer ? consumer : "";
  } else if (p.error.empty()) {
    p.error = std::string("line not found: ") + std::strerror(errno);
  }
  lib.CloseChip(chip);
  return p;
}

}  // namespace seamhead::linux_hal
