// The head's one configuration file (head.yaml): which backend stands behind
// the HAL, its devices, the calibration, the scan configuration (a file or
// inline) and the working range. Format: docs/config.md ("Head
// configuration") and, for the Linux devices, docs/linux-backends.md.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "algo/core/status.h"
#include "firmware/engine/scan_config.h"
#include "hal/linux/gpio_projector.h"
#include "hal/linux/gpiod_line.h"
#include "hal/linux/v4l2_camera.h"

namespace seamhead::fw {

// A DLP on two GPIO wires (docs/linux-backends.md). Its stored sequence is
// not configured: the flash must hold the scan's frames in capture order
// (the target sets GpioProjectorConfig::sequence from the frame plan).
struct DlpWiring {
  linux_hal::GpioProjectorConfig dlp;
  linux_hal::GpioLineConfig advance, strobe;
};

// backend v4l2: the devices of a real head behind hal/linux. An empty
// optional is `none` in the file: the null device stands in its place.
struct LinuxDevicesConfig {
  linux_hal::V4l2CameraConfig camera;
  std::optional<linux_hal::GpioLineConfig> trigger;       // none: free-running cameras
  std::optional<linux_hal::GpioLineConfig> scan_request;  // none: scans on command only
  std::uint32_t scan_request_debounce_us = 0;
  std::optional<DlpWiring> projector;  // none: no projector (the null projector, always ready)
};

// A job: a named set of scan settings stored on the head; the controller selects one by id.
struct JobConfig {
  int id = 0;
  std::string name;
  std::string scan_file;  // empty: inline or the head's own scan settings
  ScanConfig scan;
};

// The long-running service (`seamhead-head --config X` without --once): state machine, command source,
// watchdog, Modbus TCP server, CAN link (docs/service.md).
struct ServiceSettings {
  std::string control = "modbus";  // who holds control: modbus, can, gpio, local
  int watchdog_ms = 20000;
  bool abort_on_stop = false;
  int stop_timeout_ms = 10000;
  bool flange_mounted = false;  // mount: flange (the head rides on the robot) or static
  std::string results_dir;      // diagnostic: write result.json / cloud.ply of each scan here (allocates)
  int job = 0;                  // the job at start
  // modbus
  bool modbus = true;
  std::string modbus_bind = "0.0.0.0";
  int modbus_port = 502, modbus_unit_id = 1, modbus_max_clients = 8;
  int modbus_idle_timeout_ms = 60000, modbus_byte_timeout_ms = 500;
  bool modbus_refuse_wrong_unit = false;
  int modbus_word_order = 0;  // 0 ABCD, 1 CDAB
  int modbus_thread_nice = 5;  // the server threads' nice value: scans keep the CPU first
  std::vector<std::string> modbus_allow;
  // can
  bool can = false;
  std::string can_interface = "can0";
  int can_node_id = 1, can_heartbeat_ms = 100;
  // web: the operator page (docs/web.md); off without a `web:` section
  bool web = false;
  std::string web_bind = "0.0.0.0";
  int web_port = 8080;
  std::string web_token;  // empty: commands from the page are off
  std::string web_www_dir, web_three_dir = "/usr/share/javascript/three";
  int web_max_connections = 16, web_max_request_bytes = 16384, web_image_scale = 2, web_cloud_step = 4;
  int web_thread_nice = 5;
};

struct HeadConfig {
  enum class Backend { kSim, kV4l2 };
  std::string file;  // where it was read from
  Backend backend = Backend::kSim;
  // backend sim: the simulated rig and scene (paths resolved against the file)
  std::string sim_rig, sim_scene;
  // backend v4l2: cameras, lines and projector
  LinuxDevicesConfig linux_devices;
  // "rig-truth" (backend sim only) or the path of a calib.yaml
  bool calibration_is_rig_truth = false;
  std::string calibration;
  std::string scan_file;  // empty when the scan keys are inline
  ScanConfig scan;
  int threads = 0;  // worker threads, 0: one per core
  ServiceSettings service;
  std::vector<JobConfig> jobs;  // at least one: without `jobs:`, job 0 "default" with the scan above
};

const char* BackendName(HeadConfig::Backend backend);

// Reads and checks the file; errors name file, line and key. Opens no device.
Result<HeadConfig> LoadHeadConfig(const std::string& path);

}  // namespace seamhead::fw
