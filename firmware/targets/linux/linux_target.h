// Composition root of a real head on Linux: the hal/linux backends behind
// the HAL (two V4L2 cameras, the camera trigger on a GPIO line, a DLP on two
// GPIO wires, the robot's scan-request input), hal::SteadyClock, a worker
// pool started once and the scan engine on top. A device the configuration
// calls `none` is the null backend's (free-running cameras: no trigger; no
// projector: always ready, shows nothing). The sibling of SimTarget.
//
// Configure() opens every line, checks the projector against the frame plan,
// uploads the patterns where the projector has pattern memory (capacity > 0;
// for a DLP on GPIO that is only the count and size check, its flash already
// holds them), configures the engine and starts the cameras. Each failure is
// one line naming the device, line or key (`camera: right /dev/video1: ...`,
// `gpio: trigger (gpiochip0 line 17): ...`). Start-up only: allocates.
//
// The kernel, libgpiod and clock boundaries can be replaced (unit tests with
// fakes); they must outlive the target.
#pragma once

#include <cstdio>
#include <memory>

#include "algo/calibration.h"
#include "firmware/engine/scan_engine.h"
#include "firmware/engine/thread_pool.h"
#include "firmware/head/head_config.h"
#include "hal/clock.h"
#include "hal/linux/gpio_projector.h"
#include "hal/linux/gpiod_line.h"
#include "hal/linux/v4l2_camera.h"
#include "hal/null/null_devices.h"

namespace seamhead::fw {

class LinuxTarget {
 public:
  explicit LinuxTarget(int threads = 0);
  LinuxTarget(int threads, linux_hal::V4l2Kernel& kernel, linux_hal::GpiodLib& gpiod, hal::Clock& clock);
  ~LinuxTarget();
  LinuxTarget(const LinuxTarget&) = delete;
  LinuxTarget& operator=(const LinuxTarget&) = delete;

  Status Configure(const LinuxDevicesConfig& devices, const StereoCalibration& calib,
                   const ScanConfig& config);

  ScanEngine& engine() { return engine_; }
  const ScanEngine& engine() const { return engine_; }
  linux_hal::V4l2StereoCamera& camera() { return *camera_; }
  // The robot's scan-request input; null when the configuration has none.
  hal::DigitalIn* scan_request() { return scan_request_.get(); }
  const ScanConfig& config() const { return config_; }
  Executor& executor() { return pool_; }
  hal::Clock& clock() { return *clock_; }
  // One line for the log: what stands behind each device after Configure().
  void Describe(std::FILE* out) const;

 private:
  void Close();

  linux_hal::V4l2Kernel& kernel_;
  linux_hal::GpiodLib& gpiod_;
  hal::SteadyClock steady_;
  hal::Clock* clock_;
  ThreadPool pool_;  // workers for rectification and matching, started once
  LinuxDevicesConfig devices_;
  std::unique_ptr<linux_hal::V4l2StereoCamera> camera_;
  std::unique_ptr<hal::DigitalOut> trigger_;     // GpioOut, or NullDigitalOut for free-running cameras
  std::unique_ptr<linux_hal::GpioOut> advance_;  // projector wires (DLP only)
  std::unique_ptr<linux_hal::GpioIn> strobe_;
  std::unique_ptr<hal::Projector> projector_;  // GpioProjector, or NullProjector
  std::unique_ptr<linux_hal::GpioIn> scan_request_;
  ScanEngine engine_;
  ScanConfig config_;
};

// What `seamhead-head --probe` prints for backend v4l2: every V4L2 node with
// its formats (the configured left / right marked), the GPIO chips, and each
// configured line with its name and current user. Opens devices read-only
// for a moment, requests no line. Returns how many configured devices (two
// cameras, each line) were not found; prints the reason for each.
int ProbeLinuxDevices(std::FILE* out, const LinuxDevicesConfig& devices,
                      linux_hal::V4l2Kernel& kernel = linux_hal::SystemV4l2Kernel(),
                      linux_hal::GpiodLib& gpiod = linux_hal::SystemGpiodLib());

}  // namespace seamhead::fw
