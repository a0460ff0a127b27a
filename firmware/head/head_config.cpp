#include "firmware/head/head_config.h"

#include <filesystem>
#include <vector>

#include "config/limits.h"
#include "firmware/config/config_files.h"
#include "firmware/config/yaml_reader.h"

namespace seamhead::fw {
namespace {

constexpr const char* kBackends = "sim, v4l2";

std::string Resolve(const std::string& base_file, const std::string& path) {
  const std::filesystem::path p(path);
  if (p.is_absolute()) return path;
  return (std::filesystem::path(base_file).parent_path() / p).lexically_normal().string();
}

Result<std::string> OptionalString(const YamlNode& node, const char* key, const char* fallback) {
  if (!node.Has(key)) return std::string(fallback);
  return node.String(key);
}

// `key` is `none`: true.
bool IsNone(const YamlNode& node, const char* key) {
  if (!node.Has(key)) return false;
  Result<YamlNode> child = node.Child(key);
  if (!child.ok() || child->IsMap() || child->IsSequence()) return false;
  Result<std::string> s = node.String(key);
  return s.ok() && *s == "none";
}

// {chip: <name|/dev path|label>, line: <offset|name>, active_low: bool}
Result<linux_hal::GpioLineConfig> ReadLine(const YamlNode& parent, const char* key) {
  SH_ASSIGN_OR_RETURN(YamlNode n, parent.Child(key));
  if (!n.IsMap())
    return parent.Error(key,
                        "must be a line {chip: <name, /dev path or label>, line: <offset or name>} or none");
  linux_hal::GpioLineConfig c;
  SH_ASSIGN_OR_RETURN(c.chip, n.String("chip"));
  if (c.chip.empty()) return n.Error("chip", "is empty");
  if (!n.Has("line")) return n.Error("line", "is missing: a line offset (0, 1, ...) or a line name");
  Result<int> offset = n.Integer("line");
  if (offset.ok()) {
    if (*offset < 0) return n.Error("line", "must be an offset >= 0 or a line name");
    c.offset = *offset;
  } else {
    SH_ASSIGN_OR_RETURN(c.name, n.String("line"));
    if (c.name.empty()) return n.Error("line", "is empty");
    c.offset = -1;
  }
  SH_ASSIGN_OR_RETURN(c.active_low, n.Boolean("active_low", false));
  return c;
}

Result<std::uint32_t> ReadMicroseconds(const YamlNode& node, const char* key, int fallback, int lo, int hi) {
  SH_ASSIGN_OR_RETURN(int v, node.Integer(key, fallback));
  if (v < lo || v > hi) {
    const std::string what = "must be within " + std::to_string(lo) + ".." + std::to_string(hi) + " us";
    return node.Error(key, what.c_str());
  }
  return static_cast<std::uint32_t>(v);
}

Result<linux_hal::V4l2DeviceConfig> ReadCameraSide(const YamlNode& camera, const char* key) {
  SH_ASSIGN_OR_RETURN(YamlNode n, camera.Child(key));
  if (!n.IsMap())
    return camera.Error(key, "must be a mapping {device: <\"/dev/videoN\" or bus_info or card>}");
  linux_hal::V4l2DeviceConfig d;
  SH_ASSIGN_OR_RETURN(d.device, n.String("device"));
  if (d.device.empty()) return n.Error("device", "is empty: a /dev/videoN path, a bus_info or a card name");
  if (d.device.size() >= 64) return n.Error("device", "is longer than 63 characters");
  SH_ASSIGN_OR_RETURN(d.input, n.Integer("input", -1));
  if (d.input < -1) return n.Error("input", "must be -1 (leave as is) or an input index >= 0");
  SH_ASSIGN_OR_RETURN(d.trigger_control, OptionalString(n, "trigger_control", ""));
  SH_ASSIGN_OR_RETURN(d.trigger_value, n.Integer("trigger_value", 1));
  return d;
}

Result<linux_hal::V4l2CameraConfig> ReadCamera(const YamlNode& root) {
  if (!root.Has("camera"))
    return root.Error("camera", "is missing: backend v4l2 needs camera.left and .right");
  SH_ASSIGN_OR_RETURN(YamlNode n, root.Child("camera"));
  linux_hal::V4l2CameraConfig c;
  SH_ASSIGN_OR_RETURN(c.left, ReadCameraSide(n, "left"));
  SH_ASSIGN_OR_RETURN(c.right, ReadCameraSide(n, "right"));
  if (c.left.device == c.right.device) return n.Error("right.device", "is the same device as left.device");
  SH_ASSIGN_OR_RETURN(c.width, n.Integer("width"));
  SH_ASSIGN_OR_RETURN(c.height, n.Integer("height"));
  if (c.width < 16 || c.width > limits::kMaxImageWidth) return n.Error("width", "must be within 16..2048 px");
  if (c.height < 16 || c.height > limits::kMaxImageHeight)
    return n.Error("height", "must be within 16..2048 px");
  SH_ASSIGN_OR_RETURN(std::string format, OptionalString(n, "format", "auto"));
  if (format == "grey") {
    c.format = linux_hal::V4l2Format::kGrey;
  } else if (format == "yuyv") {
    c.format = linux_hal::V4l2Format::kYuyv;
  } else if (format == "auto") {
    c.format = linux_hal::V4l2Format::kAuto;
  } else {
    return n.Error("format", ("is '" + format + "'; known: grey, yuyv, auto").c_str());
  }
  if (n.Has("frame_interval")) {
    SH_ASSIGN_OR_RETURN(std::vector<double> f, n.Numbers("frame_interval", 2));
    const bool integers = f[0] == static_cast<int>(f[0]) && f[1] == static_cast<int>(f[1]);
    if (!integers || f[0] < 0 || f[1] < 0 || (f[0] == 0) != (f[1] == 0))
      return n.Error("frame_interval", "must be [num, den] s, e.g. [1, 30], or [0, 0] (driver default)");
    c.interval_num = static_cast<int>(f[0]);
    c.interval_den = static_cast<int>(f[1]);
  }
  SH_ASSIGN_OR_RETURN(c.buffers, n.Integer("buffers", c.buffers));
  if (c.buffers < 2 || c.buffers > linux_hal::V4l2StereoCamera::kMaxBuffers)
    return n.Error("buffers", "must be within 2..16");
  SH_ASSIGN_OR_RETURN(c.pair_tolerance_us, n.Integer("pair_tolerance_us", c.pair_tolerance_us));
  if (c.pair_tolerance_us < 0)
    return n.Error("pair_tolerance_us", "must be >= 0 (0: pair by sequence number)");
  SH_ASSIGN_OR_RETURN(c.restart_after_timeouts,
                      n.Integer("restart_after_timeouts", c.restart_after_timeouts));
  if (c.restart_after_timeouts < 0) return n.Error("restart_after_timeouts", "must be >= 0 (0: never)");
  SH_ASSIGN_OR_RETURN(c.reopen_after_restarts, n.Integer("reopen_after_restarts", c.reopen_after_restarts));
  if (c.reopen_after_restarts < 1) return n.Error("reopen_after_restarts", "must be >= 1");
  return c;  // what linux_hal::ValidateV4l2Config checks, checked above with the key's line
}

Result<DlpWiring> ReadProjector(const YamlNode& root) {
  SH_ASSIGN_OR_RETURN(YamlNode n, root.Child("projector"));
  if (!n.IsMap())
    return root.Error("projector", "must be a DLP on GPIO {width, height, advance, strobe, ...} or none");
  if (n.Has("sequence"))
    return n.Error(
        "sequence",
        "is not a key: the DLP's flash must hold the scan's frames in capture order (patterns 0..n-1, "
        "then uniform, then dark)");
  DlpWiring w;
  linux_hal::GpioProjectorConfig& p = w.dlp;
  SH_ASSIGN_OR_RETURN(p.width, n.Integer("width"));
  SH_ASSIGN_OR_RETURN(p.height, n.Integer("height"));
  if (p.width < 1 || p.width > limits::kMaxProjectorWidth)
    return n.Error("width", "must be within 1..4096 px");
  if (p.height < 1 || p.height > limits::kMaxProjectorHeight)
    return n.Error("height", "must be within 1..4096 px");
  SH_ASSIGN_OR_RETURN(p.capacity, n.Integer("capacity", p.capacity));
  if (p.capacity < 1 || p.capacity > linux_hal::GpioProjector::kMaxSlots)
    return n.Error("capacity", "must be within 1..256 stored slots");
  SH_ASSIGN_OR_RETURN(w.advance, ReadLine(n, "advance"));
  SH_ASSIGN_OR_RETURN(p.advance_pulse_us, ReadMicroseconds(n, "advance_pulse_us", 100, 1,
                                                           static_cast<int>(hal::DigitalOut::kMaxPulseUs)));
  SH_ASSIGN_OR_RETURN(w.strobe, ReadLine(n, "strobe"));
  SH_ASSIGN_OR_RETURN(std::string edge, OptionalString(n, "strobe_edge", "rising"));
  if (edge != "rising" && edge != "falling")
    return n.Error("strobe_edge", ("is '" + edge + "'; known: rising, falling").c_str());
  p.strobe_rising = edge == "rising";
  return w;
}

bool SameLine(const linux_hal::GpioLineConfig& a, const linux_hal::GpioLineConfig& b) {
  return a.chip == b.chip && (a.offset >= 0 ? a.offset == b.offset : b.offset < 0 && a.name == b.name);
}

Status ReadLinuxDevices(const YamlNode& root, const std::string& path, LinuxDevicesConfig* out) {
  LinuxDevicesConfig c;
  SH_ASSIGN_OR_RETURN(c.camera, ReadCamera(root));

  if (!root.Has("gpio"))
    return root.Error("gpio",
                      "is missing: gpio.trigger is a line {chip, line} or none (free-running cameras)");
  SH_ASSIGN_OR_RETURN(YamlNode gpio, root.Child("gpio"));
  if (!gpio.IsMap()) return root.Error("gpio", "must be a mapping with trigger (and scan_request)");
  if (!gpio.Has("trigger"))
    return gpio.Error("trigger", "is missing: a line {chip, line} or none (free-running cameras)");
  if (!IsNone(gpio, "trigger")) {
    SH_ASSIGN_OR_RETURN(c.trigger, ReadLine(gpio, "trigger"));
  }
  if (gpio.Has("scan_request") && !IsNone(gpio, "scan_request")) {
    SH_ASSIGN_OR_RETURN(c.scan_request, ReadLine(gpio, "scan_request"));
    SH_ASSIGN_OR_RETURN(YamlNode sr, gpio.Child("scan_request"));
    SH_ASSIGN_OR_RETURN(c.scan_request_debounce_us, ReadMicroseconds(sr, "debounce_us", 0, 0, 1000 * 1000));
  }

  if (!root.Has("projector"))
    return root.Error("projector", "is missing: a DLP on GPIO {width, height, advance, strobe, ...} or none");
  if (!IsNone(root, "projector")) {
    SH_ASSIGN_OR_RETURN(c.projector, ReadProjector(root));
  }

  // Two roles on one line: refused here rather than as "busy" by the kernel.
  struct Role {
    const char* key;
    const linux_hal::GpioLineConfig* line;
  };
  const Role roles[] = {{"gpio.trigger", c.trigger ? &*c.trigger : nullptr},
                        {"gpio.scan_request", c.scan_request ? &*c.scan_request : nullptr},
                        {"projector.advance", c.projector ? &c.projector->advance : nullptr},
                        {"projector.strobe", c.projector ? &c.projector->strobe : nullptr}};
  for (int i = 0; i < 4; ++i)
    for (int j = i + 1; j < 4; ++j)
      if (roles[i].line && roles[j].line && SameLine(*roles[i].line, *roles[j].line))
        return Status::Error(Code::kInvalidArgument, "%s: keys '%s' and '%s' name the same line (%s %s)",
                             path.c_str(), roles[i].key, roles[j].key, roles[i].line->chip.c_str(),
                             roles[i].line->offset >= 0 ? std::to_string(roles[i].line->offset).c_str()
                                                        : roles[i].line->name.c_str());
  *out = std::move(c);
  return Status::Ok();
}

// `scan:` of `parent`: a scan.yaml path (resolved against the head file) or the keys inline. `file` is
// cleared for inline settings.
Status ReadScanKey(const YamlNode& parent, const std::string& path, ScanConfig* scan, std::string* file) {
  SH_ASSIGN_OR_RETURN(YamlNode n, parent.Child("scan"));
  if (n.IsMap()) {
    SH_ASSIGN_OR_RETURN(*scan, ReadScanConfig(n, path));
    file->clear();
    return Status::Ok();
  }
  SH_ASSIGN_OR_RETURN(std::string f, parent.String("scan"));
  *file = Resolve(path, f);
  SH_ASSIGN_OR_RETURN(*scan, LoadScanConfig(*file));
  return Status::Ok();
}

// `working_range_mm: [near, far]` of `node`, when given.
Status ReadWorkingRange(const YamlNode& node, ScanConfig* scan) {
  if (!node.Has("working_range_mm")) return Status::Ok();
  SH_ASSIGN_OR_RETURN(std::vector<double> r, node.Numbers("working_range_mm", 2));
  if (!(r[0] > 0 && r[1] > r[0])) return node.Error("working_range_mm", "must be [near, far] with 0 < near < far");
  scan->near_mm = r[0];
  scan->far_mm = r[1];
  return Status::Ok();
}

Status ReadService(const YamlNode& root, ServiceSettings* out) {
  ServiceSettings s;
  if (root.Has("service")) {
    SH_ASSIGN_OR_RETURN(YamlNode n, root.Child("service"));
    SH_ASSIGN_OR_RETURN(s.control, OptionalString(n, "control", "modbus"));
    if (s.control != "modbus" && s.control != "can" && s.control != "gpio" && s.control != "local")
      return n.Error("control", ("is '" + s.control + "'; one of modbus, can, gpio, local").c_str());
    SH_ASSIGN_OR_RETURN(s.watchdog_ms, n.Integer("watchdog_ms", s.watchdog_ms));
    if (s.watchdog_ms < 50 || s.watchdog_ms > 3600000) return n.Error("watchdog_ms", "must be within 50..3600000");
    SH_ASSIGN_OR_RETURN(s.stop_timeout_ms, n.Integer("stop_timeout_ms", s.stop_timeout_ms));
    if (s.stop_timeout_ms < 0 || s.stop_timeout_ms > 600000) return n.Error("stop_timeout_ms", "must be within 0..600000");
    SH_ASSIGN_OR_RETURN(std::string on_stop, OptionalString(n, "on_stop", "finish"));
    if (on_stop != "finish" && on_stop != "abort") return n.Error("on_stop", "must be finish or abort");
    s.abort_on_stop = on_stop == "abort";
    SH_ASSIGN_OR_RETURN(std::string mount, OptionalString(n, "mount", "static"));
    if (mount != "static" && mount != "flange") return n.Error("mount", "must be static or flange");
    s.flange_mounted = mount == "flange";
    SH_ASSIGN_OR_RETURN(s.results_dir, OptionalString(n, "results_dir", ""));
    SH_ASSIGN_OR_RETURN(s.job, n.Integer("job", 0));
  }
  if (root.Has("modbus")) {
    SH_ASSIGN_OR_RETURN(YamlNode n, root.Child("modbus"));
    SH_ASSIGN_OR_RETURN(s.modbus, n.Boolean("enabled", true));
    SH_ASSIGN_OR_RETURN(s.modbus_bind, OptionalString(n, "bind", "0.0.0.0"));
    SH_ASSIGN_OR_RETURN(s.modbus_port, n.Integer("port", 502));
    if (s.modbus_port < 0 || s.modbus_port > 65535) return n.Error("port", "must be within 0..65535 (0: any free port)");
    SH_ASSIGN_OR_RETURN(s.modbus_unit_id, n.Integer("unit_id", 1));
    if (s.modbus_unit_id < 1 || s.modbus_unit_id > 247) return n.Error("unit_id", "must be within 1..247");
    SH_ASSIGN_OR_RETURN(std::string wrong, OptionalString(n, "wrong_unit_id", "ignore"));
    if (wrong != "ignore" && wrong != "refuse") return n.Error("wrong_unit_id", "must be ignore or refuse");
    s.modbus_refuse_wrong_unit = wrong == "refuse";
    SH_ASSIGN_OR_RETURN(s.modbus_max_clients, n.Integer("max_clients", 8));
    if (s.modbus_max_clients < 1 || s.modbus_max_clients > 64) return n.Error("max_clients", "must be within 1..64");
    SH_ASSIGN_OR_RETURN(s.modbus_idle_timeout_ms, n.Integer("idle_timeout_ms", 60000));
    if (s.modbus_idle_timeout_ms < 0) return n.Error("idle_timeout_ms", "must be >= 0 (0: never)");
    SH_ASSIGN_OR_RETURN(s.modbus_byte_timeout_ms, n.Integer("byte_timeout_ms", 500));
    if (s.modbus_byte_timeout_ms < 1 || s.modbus_byte_timeout_ms > 60000) return n.Error("byte_timeout_ms", "must be within 1..60000");
    SH_ASSIGN_OR_RETURN(s.modbus_thread_nice, n.Integer("thread_nice", 5));
    if (s.modbus_thread_nice < 0 || s.modbus_thread_nice > 19) return n.Error("thread_nice", "must be within 0..19");
    SH_ASSIGN_OR_RETURN(std::string order, OptionalString(n, "word_order", "ABCD"));
    if (order != "ABCD" && order != "CDAB") return n.Error("word_order", "must be ABCD or CDAB");
    s.modbus_word_order = order == "CDAB" ? 1 : 0;
    if (n.Has("allow")) {
      SH_ASSIGN_OR_RETURN(YamlNode a, n.Child("allow"));
      if (!a.IsSequence()) return n.Error("allow", "must be a list of IPv4 addresses or a.b.c.d/n");
      for (int i = 0; i < a.size(); ++i) {
        const YamlNode item = a.At(i);
        SH_ASSIGN_OR_RETURN(std::string v, item.AsString());
        s.modbus_allow.push_back(v);
      }
    }
  }
  if (root.Has("can")) {
    SH_ASSIGN_OR_RETURN(YamlNode n, root.Child("can"));
    SH_ASSIGN_OR_RETURN(s.can, n.Boolean("enabled", true));
    SH_ASSIGN_OR_RETURN(s.can_interface, OptionalString(n, "interface", "can0"));
    SH_ASSIGN_OR_RETURN(s.can_node_id, n.Integer("node_id", 1));
    if (s.can_node_id < 1 || s.can_node_id > 127) return n.Error("node_id", "must be within 1..127");
    SH_ASSIGN_OR_RETURN(s.can_heartbeat_ms, n.Integer("heartbeat_ms", 100));
    if (s.can_heartbeat_ms < 10 || s.can_heartbeat_ms > 10000) return n.Error("heartbeat_ms", "must be within 10..10000");
  }
  if (root.Has("web")) {
    SH_ASSIGN_OR_RETURN(YamlNode n, root.Child("web"));
    SH_ASSIGN_OR_RETURN(s.web, n.Boolean("enabled", true));
    SH_ASSIGN_OR_RETURN(s.web_bind, OptionalString(n, "bind", "0.0.0.0"));
    SH_ASSIGN_OR_RETURN(s.web_port, n.Integer("port", 8080));
    if (s.web_port < 0 || s.web_port > 65535) return n.Error("port", "must be within 0..65535 (0: any free port)");
    SH_ASSIGN_OR_RETURN(s.web_token, OptionalString(n, "token", ""));
    if (!s.web_token.empty() && s.web_token.size() < 8)
      return n.Error("token", "must have at least 8 characters (or be empty: commands from the page off)");
    SH_ASSIGN_OR_RETURN(s.web_www_dir, OptionalString(n, "www_dir", ""));
    SH_ASSIGN_OR_RETURN(s.web_three_dir, OptionalString(n, "three_dir", "/usr/share/javascript/three"));
    SH_ASSIGN_OR_RETURN(s.web_max_connections, n.Integer("max_connections", 16));
    if (s.web_max_connections < 1 || s.web_max_connections > 256) return n.Error("max_connections", "must be within 1..256");
    SH_ASSIGN_OR_RETURN(s.web_max_request_bytes, n.Integer("max_request_bytes", 16384));
    if (s.web_max_request_bytes < 256 || s.web_max_request_bytes > (1 << 20))
      return n.Error("max_request_bytes", "must be within 256..1048576");
    SH_ASSIGN_OR_RETURN(s.web_image_scale, n.Integer("image_scale", 2));
    if (s.web_image_scale != 1 && s.web_image_scale != 2 && s.web_image_scale != 4)
      return n.Error("image_scale", "must be 1, 2 or 4");
    SH_ASSIGN_OR_RETURN(s.web_cloud_step, n.Integer("cloud_step", 4));
    if (s.web_cloud_step < 1 || s.web_cloud_step > 16) return n.Error("cloud_step", "must be within 1..16");
    SH_ASSIGN_OR_RETURN(s.web_thread_nice, n.Integer("thread_nice", 5));
    if (s.web_thread_nice < 0 || s.web_thread_nice > 19) return n.Error("thread_nice", "must be within 0..19");
  }
  if (s.control == "can" && !s.can) return root.Error("service", "control: can needs a `can:` section with enabled: true");
  if (s.control == "modbus" && !s.modbus) return root.Error("service", "control: modbus needs Modbus enabled");
  *out = std::move(s);
  return Status::Ok();
}

Status ReadJobs(const YamlNode& root, const std::string& path, const HeadConfig& head, std::vector<JobConfig>* out) {
  out->clear();
  if (!root.Has("jobs")) {
    JobConfig j;
    j.id = 0;
    j.name = "default";
    j.scan_file = head.scan_file;
    j.scan = head.scan;
    out->push_back(std::move(j));
    return Status::Ok();
  }
  SH_ASSIGN_OR_RETURN(YamlNode jobs, root.Child("jobs"));
  if (!jobs.IsSequence() || jobs.size() == 0) return root.Error("jobs", "must be a list of {id, name, scan, working_range_mm}");
  for (int i = 0; i < jobs.size(); ++i) {
    const YamlNode n = jobs.At(i);
    JobConfig j;
    SH_ASSIGN_OR_RETURN(j.id, n.Integer("id"));
    if (j.id < 0 || j.id > 999) return n.Error("id", "must be within 0..999");
    for (const JobConfig& o : *out)
      if (o.id == j.id) return n.Error("id", "is used by another job");
    SH_ASSIGN_OR_RETURN(j.name, OptionalString(n, "name", ""));
    j.scan = head.scan;
    j.scan_file = head.scan_file;
    if (n.Has("scan")) SH_TRY(ReadScanKey(n, path, &j.scan, &j.scan_file));
    SH_TRY(ReadWorkingRange(n, &j.scan));
    out->push_back(std::move(j));
  }
  return Status::Ok();
}

}  // namespace

const char* BackendName(HeadConfig::Backend backend) {
  switch (backend) {
    case HeadConfig::Backend::kSim:
      return "sim";
    case HeadConfig::Backend::kV4l2:
      return "v4l2";
  }
  return "?";
}

Result<HeadConfig> LoadHeadConfig(const std::string& path) {
  SH_ASSIGN_OR_RETURN(YamlFile file, YamlFile::Load(path));
  const YamlNode root = file.root();
  HeadConfig c;
  c.file = path;
  SH_ASSIGN_OR_RETURN(std::string backend, root.String("backend"));
  if (backend == "sim") {
    c.backend = HeadConfig::Backend::kSim;
    SH_ASSIGN_OR_RETURN(YamlNode sim, root.Child("sim"));
    SH_ASSIGN_OR_RETURN(std::string rig, sim.String("rig"));
    SH_ASSIGN_OR_RETURN(std::string scene, sim.String("scene"));
    c.sim_rig = Resolve(path, rig);
    c.sim_scene = Resolve(path, scene);
  } else if (backend == "v4l2") {
    c.backend = HeadConfig::Backend::kV4l2;
    SH_TRY(ReadLinuxDevices(root, path, &c.linux_devices));
  } else {
    return root.Error("backend", ("is '" + backend + "'; this build knows: " + kBackends).c_str());
  }

  SH_ASSIGN_OR_RETURN(std::string calib, root.String("calibration"));
  if (calib == "rig-truth") {
    if (c.backend != HeadConfig::Backend::kSim)
      return root.Error("calibration",
                        "is 'rig-truth', which only the sim backend has: give a calib.yaml path");
    c.calibration_is_rig_truth = true;
  } else {
    c.calibration = Resolve(path, calib);
  }

  if (!root.Has("scan")) return root.Error("scan", "is missing: a scan.yaml path or the scan keys inline");
  SH_TRY(ReadScanKey(root, path, &c.scan, &c.scan_file));
  SH_TRY(ReadWorkingRange(root, &c.scan));
  SH_ASSIGN_OR_RETURN(c.threads, root.Integer("threads", 0));
  if (c.threads < 0 || c.threads > 64) return root.Error("threads", "must be within 0..64 (0: one per core)");
  SH_TRY(ReadService(root, &c.service));
  SH_TRY(ReadJobs(root, path, c, &c.jobs));
  bool found = false;
  for (const JobConfig& j : c.jobs) found = found || j.id == c.service.job;
  if (!found) return root.Error("service", ("job: " + std::to_string(c.service.job) + " is not among the jobs").c_str());
  if (!c.service.results_dir.empty()) c.service.results_dir = Resolve(path, c.service.results_dir);
  // The page's files: the configured folder, or the one built in (the source tree's, or the installed).
  c.service.web_www_dir = c.service.web_www_dir.empty() ? std::string(SEAMHEAD_WWW_DIR) : Resolve(path, c.service.web_www_dir);
  c.service.web_three_dir = Resolve(path, c.service.web_three_dir);
  return c;
}

}  // namespace seamhead::fw
