#include "firmware/targets/linux/linux_target.h"

#include <string>
#include <vector>

#include "algo/stereo_rectify.h"

namespace seamhead::fw {
namespace {

std::string LineText(const linux_hal::GpioLineConfig& c) {
  std::string s = c.chip + " line " + (c.offset >= 0 ? std::to_string(c.offset) : "'" + c.name + "'");
  if (c.active_low) s += " (active low)";
  return s;
}

// The DLP's flash holds the scan's frames in capture order; one advance per frame.
std::vector<linux_hal::ProjectorSlot> SlotsOf(const FramePlan& plan) {
  std::vector<linux_hal::ProjectorSlot> slots;
  for (int i = 0; i < plan.count; ++i) slots.push_back({plan.frames[i].what, plan.frames[i].index});
  return slots;
}

}  // namespace

LinuxTarget::LinuxTarget(int threads)
    : kernel_(linux_hal::SystemV4l2Kernel()),
      gpiod_(linux_hal::SystemGpiodLib()),
      clock_(&steady_),
      pool_(threads) {}

LinuxTarget::LinuxTarget(int threads, linux_hal::V4l2Kernel& kernel, linux_hal::GpiodLib& gpiod,
                         hal::Clock& clock)
    : kernel_(kernel), gpiod_(gpiod), clock_(&clock), pool_(threads) {}

LinuxTarget::~LinuxTarget() {
  Close();
}

void LinuxTarget::Close() {
  (void)engine_.Stop();
  projector_.reset();
  strobe_.reset();
  advance_.reset();
  trigger_.reset();
  scan_request_.reset();
  camera_.reset();
}

Status LinuxTarget::Configure(const LinuxDevicesConfig& devices, const StereoCalibration& calib,
                              const ScanConfig& config) {
  Close();
  devices_ = devices;
  config_ = config;
  const FramePlan plan =
      MakeFramePlan(PatternFrameCount(config.patterns), config.capture_uniform, config.capture_dark);

  // Lines first: they fail fast and without touching the cameras.
  if (devices_.trigger) {
    auto out = std::make_unique<linux_hal::GpioOut>(*devices_.trigger, "trigger", gpiod_);
    SH_TRY(out->Open(false));
    trigger_ = std::move(out);
  } else {
    trigger_ = std::make_unique<hal::NullDigitalOut>();
  }
  if (devices_.projector) {
    const DlpWiring& w = *devices_.projector;
    if (plan.count > w.dlp.capacity)
      return Status::Error(
          Code::kResourceExhausted,
          "projector: the scan shows %d frames (%d patterns%s%s) but projector.capacity is %d slots",
          plan.count, plan.patterns(), config.capture_uniform ? ", uniform" : "",
          config.capture_dark ? ", dark" : "", w.dlp.capacity);
    advance_ = std::make_unique<linux_hal::GpioOut>(w.advance, "pattern_advance", gpiod_);
    SH_TRY(advance_->Open(false));
    strobe_ = std::make_unique<linux_hal::GpioIn>(w.strobe, 0, "strobe", *clock_, gpiod_);
    SH_TRY(strobe_->Open());
    linux_hal::GpioProjectorConfig pc = w.dlp;
    pc.sequence = SlotsOf(plan);
    projector_ = std::make_unique<linux_hal::GpioProjector>(pc, *advance_, *strobe_, *clock_);
  } else {
    projector_ = std::make_unique<hal::NullProjector>();
  }
  if (devices_.scan_request) {
    scan_request_ = std::make_unique<linux_hal::GpioIn>(
        *devices_.scan_request, devices_.scan_request_debounce_us, "scan_request", *clock_, gpiod_);
    SH_TRY(scan_request_->Open());
  }
  // A projector with pattern memory gets the patterns (a DLP on GPIO: the
  // count and size check; its flash holds them). The null projector has none.
  if (projector_->capacity() > 0) SH_TRY(UploadPatterns(config.patterns, *projector_));

  camera_ = std::make_unique<linux_hal::V4l2StereoCamera>(devices_.camera, *clock_, kernel_);
  SH_ASSIGN_OR_RETURN(const Rectification rect, ComputeRectification(calib, config.rectify_alpha));
  hal::Devices d;
  d.camera = camera_.get();
  d.projector = projector_.get();
  d.camera_trigger = trigger_.get();
  d.scan_request = scan_request_.get();
  d.clock = clock_;
  d.free_running = !devices_.trigger;
  SH_TRY(engine_.Configure(calib, rect, config, plan, d, &pool_));
  return engine_.Start();
}

void LinuxTarget::Describe(std::FILE* out) const {
  if (!camera_) {
    std::fprintf(out, "[seamhead-head] backend v4l2: not configured\n");
    return;
  }
  const linux_hal::V4l2CameraConfig& c = devices_.camera;
  char f0[5], f1[5];
  std::fprintf(out, "[seamhead-head] backend v4l2: left %s (%s), right %s (%s), %dx%d %s/%s, %d buffers\n",
               camera_->device_path(0), c.left.device.c_str(), camera_->device_path(1),
               c.right.device.c_str(), c.width, c.height, linux_hal::FourccName(camera_->pixel_format(0), f0),
               linux_hal::FourccName(camera_->pixel_format(1), f1), c.buffers);
  std::fprintf(out, "[seamhead-head] trigger %s; projector %s; scan request %s\n",
               devices_.trigger ? LineText(*devices_.trigger).c_str() : "none (free-running cameras)",
               devices_.projector ? ("DLP on " + LineText(devices_.projector->advance) + " / strobe " +
                                     LineText(devices_.projector->strobe))
                                        .c_str()
                                  : "none",
               devices_.scan_request ? LineText(*devices_.scan_request).c_str() : "none");
}

// --- probe ----------------------------------------------------------------

int ProbeLinuxDevices(std::FILE* out, const LinuxDevicesConfig& devices, linux_hal::V4l2Kernel& kernel,
                      linux_hal::GpiodLib& gpiod) {
  int missing = 0, wanted = 0;
  std::fprintf(out, "cameras (V4L2 nodes /dev/video*; '*' = a format this backend streams):\n");
  const std::vector<linux_hal::ProbedCamera> cameras = linux_hal::ProbeCameras(kernel);
  linux_hal::PrintProbe(out, cameras);
  const linux_hal::V4l2DeviceConfig* sides[2] = {&devices.camera.left, &devices.camera.right};
  const char* roles[2] = {"left", "right"};
  std::string taken;
  for (int s = 0; s < 2; ++s) {
    ++wanted;
    const std::string& id = sides[s]->device;
    const linux_hal::ProbedCamera* hit = nullptr;
    for (const linux_hal::ProbedCamera& p : cameras) {
      if (p.path == taken) continue;
      const bool match = id[0] == '/' ? p.path == id : p.capture && (p.bus_info == id || p.card == id);
      if (match) {
        hit = &p;
        break;
      }
    }
    if (hit) {
      taken = hit->path;
      std::fprintf(out, "camera %-5s '%s' -> %s (driver %s, bus_info %s)%s\n", roles[s], id.c_str(),
                   hit->path.c_str(), hit->driver.c_str(), hit->bus_info.c_str(),
                   hit->capture ? "" : ": NOT a streaming capture device");
      missing += !hit->capture;
    } else {
      std::fprintf(out, "camera %-5s '%s' -> NOT FOUND (%s)\n", roles[s], id.c_str(),
                   id[0] == '/' ? "no such node opens" : "no capture device has this bus_info or card");
      ++missing;
    }
  }
  std::fprintf(out, "  wanted: %dx%d %s, frame interval %d/%d s, trigger %s\n", devices.camera.width,
               devices.camera.height,
               devices.camera.format == linux_hal::V4l2Format::kGrey   ? "GREY"
               : devices.camera.format == linux_hal::V4l2Format::kYuyv ? "YUYV"
                                                                       : "GREY or YUYV",
               devices.camera.interval_num, devices.camera.interval_den,
               devices.camera.left.trigger_control.empty()
                   ? "free-running"
                   : ("control '" + devices.camera.left.trigger_control + "'").c_str());

  std::fprintf(out, "gpio chips:\n");
  const std::vector<linux_hal::ProbedGpioChip> chips = linux_hal::ProbeGpioChips(gpiod);
  if (chips.empty()) std::fprintf(out, "  none (no /dev/gpiochip* opens)\n");
  for (const linux_hal::ProbedGpioChip& c : chips)
    std::fprintf(out, "  %s [%s] %d lines\n", c.name.c_str(), c.label.c_str(), c.lines);
  std::fprintf(out, "gpio lines:\n");
  auto line = [&](const char* role, const linux_hal::GpioLineConfig* config, const char* none) {
    if (!config) {
      std::fprintf(out, "  %-15s none (%s)\n", role, none);
      return;
    }
    ++wanted;
    const linux_hal::ProbedGpioLine p = linux_hal::ProbeGpioLine(*config, gpiod);
    if (!p.found) {
      std::fprintf(out, "  %-15s %s -> NOT FOUND (%s)\n", role, LineText(*config).c_str(), p.error.c_str());
      ++missing;
      return;
    }
    std::fprintf(out, "  %-15s %s -> %s [%s] line %u%s%s%s, %s%s%s\n", role, LineText(*config).c_str(),
                 p.chip.c_str(), p.label.c_str(), p.offset, p.name.empty() ? "" : " '", p.name.c_str(),
                 p.name.empty() ? "" : "'", p.consumer.empty() ? "free" : "in use by '", p.consumer.c_str(),
                 p.consumer.empty() ? "" : "'");
  };
  line("trigger", devices.trigger ? &*devices.trigger : nullptr, "free-running cameras");
  line("scan_request", devices.scan_request ? &*devices.scan_request : nullptr, "scans on command only");
  line("pattern_advance", devices.projector ? &devices.projector->advance : nullptr, "no projector");
  line("strobe", devices.projector ? &devices.projector->strobe : nullptr, "no projector");
  if (devices.projector)
    std::fprintf(out, "projector: DLP %dx%d, %d stored slots, advance pulse %u us, strobe %s edge\n",
                 devices.projector->dlp.width, devices.projector->dlp.height, devices.projector->dlp.capacity,
                 devices.projector->dlp.advance_pulse_us,
                 devices.projector->dlp.strobe_rising ? "rising" : "falling");
  else
    std::fprintf(out, "projector: none\n");
  if (missing == 0)
    std::fprintf(out, "probe: all %d configured devices found\n", wanted);
  else
    std::fprintf(out, "probe: %d of %d configured devices NOT found\n", missing, wanted);
  return missing;
}

}  // namespace seamhead::fw
