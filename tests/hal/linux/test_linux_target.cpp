// The Linux head's configuration (backend v4l2 in head.yaml) and its
// composition root, LinuxTarget, against the fake kernel and the fake
// libgpiod: the shipped example files parse, bad keys are one line naming
// the key, devices the file calls `none` are the null backend's, lines
// that are not there are one line naming role and chip, a scan through the
// DLP wiring pulses advance and trigger once per frame, and the probe lists
// what the configuration would use.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <string>

#include "firmware/head/head_config.h"
#include "firmware/targets/linux/linux_target.h"
#include "test_util.h"
#include "tests/hal/linux/fake_gpiod.h"
#include "tests/hal/linux/fake_v4l2_kernel.h"

namespace seamhead {
namespace {

using fw::HeadConfig;
using fw::LinuxDevicesConfig;
using fw::LinuxTarget;
using testing::FakeGpiod;
using testing::FakeV4l2Kernel;
using testing::ManualClock;

const std::string kSrc = SEAMHEAD_SOURCE_DIR;

bool Has(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

// A head.yaml for backend v4l2 with `extra` appended (YAML: later keys of the
// same name are refused by yaml-cpp, so tests replace whole blocks instead).
std::string V4l2Yaml(const std::string& camera, const std::string& gpio, const std::string& projector,
                     const std::string& rest = "") {
  return "backend: v4l2\n" + camera + gpio + projector + "calibration: " + kSrc +
         "/config/vivid-calib.yaml\nscan: " + kSrc + "/config/vivid-scan.yaml\n" + rest;
}
const std::string kCamera =
    "camera:\n  left: {device: /dev/video0}\n  right: {device: \"platform:fake-1\"}\n  width: 64\n  height: "
    "32\n"
    "  format: grey\n  pair_tolerance_us: 1000\n";
const std::string kNoGpio = "gpio: {trigger: none, scan_request: none}\n";
const std::string kNoProjector = "projector: none\n";

Result<HeadConfig> Load(const std::string& text) {
  static int n = 0;
  const std::string dir = test::TempDir("linux_target");
  return fw::LoadHeadConfig(test::WriteFile(dir, "head" + std::to_string(n++) + ".yaml", text));
}

std::string ErrorOf(const std::string& text) {
  Result<HeadConfig> c = Load(text);
  return c.ok() ? std::string("(no error)") : std::string(c.status().message());
}

TEST(HeadConfigV4l2, ShippedExamplesParse) {
  Result<HeadConfig> vivid = fw::LoadHeadConfig(kSrc + "/config/head-vivid.yaml");
  ASSERT_TRUE(vivid.ok()) << vivid.status().message();
  EXPECT_EQ(vivid->backend, HeadConfig::Backend::kV4l2);
  const LinuxDevicesConfig& v = vivid->linux_devices;
  EXPECT_EQ(v.camera.left.device, "/dev/video0");
  EXPECT_EQ(v.camera.right.device, "platform:vivid-001");
  EXPECT_EQ(v.camera.width, 320);
  EXPECT_EQ(v.camera.height, 180);
  EXPECT_EQ(v.camera.format, linux_hal::V4l2Format::kGrey);
  EXPECT_EQ(v.camera.interval_num, 1);
  EXPECT_EQ(v.camera.interval_den, 30);
  EXPECT_TRUE(v.camera.left.trigger_control.empty());
  EXPECT_FALSE(v.trigger);
  EXPECT_FALSE(v.scan_request);
  EXPECT_FALSE(v.projector);
  EXPECT_TRUE(Has(vivid->calibration, "config/vivid-calib.yaml")) << vivid->calibration;
  EXPECT_EQ(vivid->scan.near_mm, 400);

  Result<HeadConfig> real = fw::LoadHeadConfig(kSrc + "/config/head-linux.yaml");
  ASSERT_TRUE(real.ok()) << real.status().message();
  const LinuxDevicesConfig& r = real->linux_devices;
  EXPECT_EQ(r.camera.left.device, "usb-0000:00:14.0-1");
  EXPECT_EQ(r.camera.right.trigger_control, "Trigger Mode");
  EXPECT_EQ(r.camera.right.trigger_value, 1);
  EXPECT_EQ(r.camera.interval_den, 120);
  ASSERT_TRUE(r.trigger);
  EXPECT_EQ(r.trigger->chip, "gpiochip0");
  EXPECT_EQ(r.trigger->offset, 17);
  ASSERT_TRUE(r.scan_request);
  EXPECT_TRUE(r.scan_request->active_low);
  EXPECT_EQ(r.scan_request_debounce_us, 5000u);
  ASSERT_TRUE(r.projector);
  EXPECT_EQ(r.projector->dlp.width, 912);
  EXPECT_EQ(r.projector->dlp.height, 1140);
  EXPECT_EQ(r.projector->dlp.capacity, 64);
  EXPECT_EQ(r.projector->advance.offset, 22);
  EXPECT_EQ(r.projector->strobe.offset, 23);
  EXPECT_TRUE(r.projector->dlp.strobe_rising);
  EXPECT_EQ(real->scan.near_mm, 520);
}

TEST(HeadConfigV4l2, LineByNameAndFallingStrobe) {
  Result<HeadConfig> c = Load(V4l2Yaml(kCamera, "gpio:\n  trigger: {chip: 9030000.pl061, line: CAM_TRIG}\n",
                                       "projector:\n  width: 64\n  height: 32\n  capacity: 16\n"
                                       "  advance: {chip: /dev/gpiochip0, line: 1, active_low: true}\n"
                                       "  strobe: {chip: gpiochip0, line: 2}\n  strobe_edge: falling\n"));
  ASSERT_TRUE(c.ok()) << c.status().message();
  ASSERT_TRUE(c->linux_devices.trigger);
  EXPECT_EQ(c->linux_devices.trigger->offset, -1);
  EXPECT_EQ(c->linux_devices.trigger->name, "CAM_TRIG");
  EXPECT_TRUE(c->linux_devices.projector->advance.active_low);
  EXPECT_FALSE(c->linux_devices.projector->dlp.strobe_rising);
  EXPECT_FALSE(c->linux_devices.scan_request) << "scan_request left out: none";
}

TEST(HeadConfigV4l2, BadKeysAreOneLineNamingTheKey) {
  std::string e = ErrorOf("backend: gopro\n");
  EXPECT_TRUE(Has(e, "backend") && Has(e, "gopro") && Has(e, "sim, v4l2")) << e;
  e = ErrorOf(V4l2Yaml(kCamera, kNoGpio, kNoProjector));
  EXPECT_EQ(e, "(no error)");
  // rig-truth is the simulator's.
  std::string text = V4l2Yaml(kCamera, kNoGpio, kNoProjector);
  text.replace(text.find("calibration: "),
               text.find('\n', text.find("calibration: ")) - text.find("calibration: "),
               "calibration: rig-truth");
  e = ErrorOf(text);
  EXPECT_TRUE(Has(e, "calibration") && Has(e, "rig-truth") && Has(e, "sim")) << e;
  e = ErrorOf(V4l2Yaml("", kNoGpio, kNoProjector));
  EXPECT_TRUE(Has(e, "'camera'") && Has(e, "missing")) << e;
  e = ErrorOf(V4l2Yaml(kCamera, "", kNoProjector));
  EXPECT_TRUE(Has(e, "'gpio'") && Has(e, "none")) << e;
  e = ErrorOf(V4l2Yaml(kCamera, "gpio: {scan_request: none}\n", kNoProjector));
  EXPECT_TRUE(Has(e, "gpio.trigger") && Has(e, "missing")) << e;
  e = ErrorOf(V4l2Yaml(kCamera, kNoGpio, ""));
  EXPECT_TRUE(Has(e, "'projector'") && Has(e, "missing")) << e;
  e = ErrorOf(V4l2Yaml(kCamera, "gpio: {trigger: nothing}\n", kNoProjector));
  EXPECT_TRUE(Has(e, "gpio.trigger") && Has(e, "or none")) << e;
  e = ErrorOf(V4l2Yaml(kCamera, "gpio: {trigger: {chip: gpiochip0}}\n", kNoProjector));
  EXPECT_TRUE(Has(e, "gpio.trigger.line") && Has(e, "missing")) << e;
  e = ErrorOf(V4l2Yaml(kCamera, "gpio: {trigger: {chip: gpiochip0, line: -3}}\n", kNoProjector));
  EXPECT_TRUE(Has(e, "gpio.trigger.line")) << e;
  std::string cam = kCamera;
  e = ErrorOf(V4l2Yaml(std::string(cam).replace(cam.find("format: grey"), 12, "format: rgb24"), kNoGpio,
                       kNoProjector));
  EXPECT_TRUE(Has(e, "camera.format") && Has(e, "rgb24") && Has(e, "grey, yuyv, auto")) << e;
  e = ErrorOf(V4l2Yaml(std::string(cam).replace(cam.find("platform:fake-1"), 15, "/dev/video0"), kNoGpio,
                       kNoProjector));
  EXPECT_TRUE(Has(e, "camera.right.device") && Has(e, "same device")) << e;
  e = ErrorOf(V4l2Yaml(kCamera + "  buffers: 40\n", kNoGpio, kNoProjector));
  EXPECT_TRUE(Has(e, "camera.buffers") && Has(e, "2..16")) << e;
  e = ErrorOf(V4l2Yaml(kCamera + "  frame_interval: [1, 0]\n", kNoGpio, kNoProjector));
  EXPECT_TRUE(Has(e, "camera.frame_interval")) << e;
  const std::string dlp =
      "projector:\n  width: 64\n  height: 32\n  advance: {chip: gpiochip0, line: 1}\n"
      "  strobe: {chip: gpiochip0, line: 2}\n";
  e = ErrorOf(V4l2Yaml(kCamera, kNoGpio, dlp + "  sequence: [uniform, dark]\n"));
  EXPECT_TRUE(Has(e, "projector.sequence") && Has(e, "capture order")) << e;
  e = ErrorOf(V4l2Yaml(kCamera, kNoGpio, dlp + "  strobe_edge: both\n"));
  EXPECT_TRUE(Has(e, "projector.strobe_edge") && Has(e, "rising, falling")) << e;
  e = ErrorOf(V4l2Yaml(kCamera, "gpio: {trigger: {chip: gpiochip0, line: 2}}\n", dlp));
  EXPECT_TRUE(Has(e, "gpio.trigger") && Has(e, "projector.strobe") && Has(e, "same line")) << e;
  for (const std::string& bad : {ErrorOf("backend: gopro\n"), ErrorOf(V4l2Yaml(kCamera, "", kNoProjector))})
    EXPECT_EQ(bad.find('\n'), std::string::npos) << "one line: " << bad;
}

// --- the composition root against fakes -------------------------------------

constexpr hal::TimeNs kPeriod = 10 * hal::kNsPerMs;

StereoCalibration SmallCalibration() {
  StereoCalibration c;
  c.width = 64;
  c.height = 32;
  for (CameraModel* m : {&c.left, &c.right}) {
    m->width = 64;
    m->height = 32;
    m->fx = m->fy = 50;
    m->cx = 32;
    m->cy = 16;
  }
  c.T = Eigen::Vector3d(-100, 0, 0);
  return c;
}

struct Head {
  ManualClock clock;
  FakeV4l2Kernel kernel{clock};
  FakeGpiod gpio{clock};
  LinuxDevicesConfig devices;
  fw::ScanConfig scan;
  Head() {
    kernel.Add("/dev/video0", "platform:fake-0");
    kernel.Add("/dev/video1", "platform:fake-1");
    FakeGpiod::Chip& chip = gpio.AddChip("gpiochip0", "9030000.pl061", 8);
    chip.lines[5].name = "CAM_TRIG";
    Result<HeadConfig> c = Load(V4l2Yaml(kCamera, kNoGpio, kNoProjector));
    EXPECT_TRUE(c.ok()) << c.status().message();
    devices = c->linux_devices;
    scan = c->scan;
  }
  void AddDlp(int capacity = 16) {
    fw::DlpWiring w;
    w.dlp.width = 64;
    w.dlp.height = 32;
    w.dlp.capacity = capacity;
    w.advance.chip = "gpiochip0";
    w.advance.offset = 1;
    w.strobe.chip = "gpiochip0";
    w.strobe.offset = 2;
    devices.projector = w;
    gpio.line(0, 1).loop_to = 2;  // the DLP shows the next slot 1 ms after each advance edge
    gpio.line(0, 1).loop_delay = 1 * hal::kNsPerMs;
  }
  void AddTrigger() {
    linux_hal::GpioLineConfig t;
    t.chip = "gpiochip0";
    t.name = "CAM_TRIG";
    devices.trigger = t;
  }
  // Both cameras free-running from now on, the right 200 us after the left.
  void Stream(int frames) {
    kernel.Stream(0, clock.Now() + kPeriod, kPeriod, frames);
    kernel.Stream(1, clock.Now() + kPeriod + 200 * hal::kNsPerUs, kPeriod, frames);
  }
};

int Rising(const FakeGpiod::Line& line) {
  int n = 0;
  for (std::size_t i = 1; i < line.history.size(); ++i)
    n += line.history[i].physical && !line.history[i - 1].physical;
  return n;
}

TEST(LinuxTarget, FreeRunningWithoutProjectorStartsTheCamerasOnly) {
  Head h;
  LinuxTarget target(1, h.kernel, h.gpio, h.clock);
  const Status s = target.Configure(h.devices, SmallCalibration(), h.scan);
  ASSERT_TRUE(s.ok()) << s.message();
  EXPECT_EQ(target.engine().state(), fw::ScanEngine::State::kIdle);
  EXPECT_TRUE(target.camera().started());
  EXPECT_STREQ(target.camera().device_path(1), "/dev/video1") << "right found by bus_info";
  EXPECT_EQ(target.scan_request(), nullptr);
  EXPECT_EQ(target.engine().devices().projector->capacity(), 0) << "the null projector";
  EXPECT_EQ(h.gpio.line(0, 5).consumer, "") << "no line requested";
  h.Stream(40);
  fw::ScanReport r;
  const Status scan = target.engine().Scan(&r);
  ASSERT_TRUE(scan.ok()) << scan.message();
  EXPECT_EQ(r.frames, 10);
}

TEST(LinuxTarget, ScanThroughTheDlpWiringPulsesAdvanceAndTriggerPerFrame) {
  Head h;
  h.AddDlp();
  h.AddTrigger();
  linux_hal::GpioLineConfig sr;
  sr.chip = "9030000.pl061";
  sr.offset = 3;
  sr.active_low = true;
  h.devices.scan_request = sr;
  LinuxTarget target(1, h.kernel, h.gpio, h.clock);
  const Status s = target.Configure(h.devices, SmallCalibration(), h.scan);
  ASSERT_TRUE(s.ok()) << s.message();
  EXPECT_EQ(h.gpio.line(0, 5).consumer, "seamhead-trigger");
  EXPECT_EQ(h.gpio.line(0, 1).consumer, "seamhead-pattern_advance");
  EXPECT_EQ(h.gpio.line(0, 2).consumer, "seamhead-strobe");
  EXPECT_EQ(h.gpio.line(0, 3).consumer, "seamhead-scan_request");
  ASSERT_NE(target.scan_request(), nullptr);
  EXPECT_EQ(target.engine().devices().projector->capacity(), 16);
  h.Stream(60);
  for (int scan = 0; scan < 2; ++scan) {  // the DLP wraps to slot 0: consecutive scans work
    fw::ScanReport r;
    const Status st = target.engine().Scan(&r);
    ASSERT_TRUE(st.ok()) << "scan " << scan << ": " << st.message();
    EXPECT_EQ(Rising(h.gpio.line(0, 1)), 10 * (scan + 1)) << "one advance pulse per frame";
    EXPECT_EQ(Rising(h.gpio.line(0, 5)), 10 * (scan + 1)) << "one trigger pulse per frame";
  }
  std::FILE* out = std::tmpfile();
  target.Describe(out);
  std::rewind(out);
  char text[1024] = {};
  const std::size_t n = std::fread(text, 1, sizeof(text) - 1, out);
  std::fclose(out);
  const std::string d(text, n);
  EXPECT_TRUE(Has(d, "left /dev/video0") && Has(d, "trigger gpiochip0 line 'CAM_TRIG'") &&
              Has(d, "DLP on gpiochip0 line 1") && Has(d, "scan request 9030000.pl061 line 3 (active low)"))
      << d;
}

TEST(LinuxTarget, MissingDevicesAndLinesAreOneLineEach) {
  {
    Head h;
    h.AddTrigger();
    h.devices.trigger->chip = "gpiochip7";
    LinuxTarget target(1, h.kernel, h.gpio, h.clock);
    const Status s = target.Configure(h.devices, SmallCalibration(), h.scan);
    EXPECT_EQ(s.code(), Code::kNotFound) << s.message();
    EXPECT_TRUE(Has(s.message(), "trigger") && Has(s.message(), "gpiochip7")) << s.message();
    EXPECT_EQ(h.kernel.dev(0).opens, 0) << "lines are checked before the cameras are opened";
  }
  {
    Head h;
    h.AddDlp();
    h.gpio.line(0, 2).consumer = "other";  // the strobe line is taken
    LinuxTarget target(1, h.kernel, h.gpio, h.clock);
    const Status s = target.Configure(h.devices, SmallCalibration(), h.scan);
    EXPECT_FALSE(s.ok());
    EXPECT_TRUE(Has(s.message(), "strobe (gpiochip0 line 2)") && Has(s.message(), "used by 'other'"))
        << s.message();
  }
  {
    Head h;
    h.AddDlp(8);  // 8 slots, the scan shows 10 frames
    LinuxTarget target(1, h.kernel, h.gpio, h.clock);
    const Status s = target.Configure(h.devices, SmallCalibration(), h.scan);
    EXPECT_EQ(s.code(), Code::kResourceExhausted);
    EXPECT_TRUE(Has(s.message(), "10 frames") && Has(s.message(), "capacity is 8")) << s.message();
  }
  {
    Head h;
    h.devices.camera.right.device = "usb-0000:00:14.0-3";
    LinuxTarget target(1, h.kernel, h.gpio, h.clock);
    const Status s = target.Configure(h.devices, SmallCalibration(), h.scan);
    EXPECT_EQ(s.code(), Code::kNotFound);
    EXPECT_TRUE(Has(s.message(), "camera start: camera: right") && Has(s.message(), "usb-0000:00:14.0-3"))
        << s.message();
  }
  {
    Head h;
    h.kernel.dev(1).formats = {V4L2_PIX_FMT_MJPEG};
    LinuxTarget target(1, h.kernel, h.gpio, h.clock);
    const Status s = target.Configure(h.devices, SmallCalibration(), h.scan);
    EXPECT_TRUE(Has(s.message(), "right /dev/video1: does not offer GREY (it offers: MJPG)")) << s.message();
  }
  {
    Head h;
    StereoCalibration c = SmallCalibration();
    c.width = c.left.width = c.right.width = 80;
    LinuxTarget target(1, h.kernel, h.gpio, h.clock);
    const Status s = target.Configure(h.devices, c, h.scan);
    EXPECT_TRUE(Has(s.message(), "64x32") && Has(s.message(), "80x32")) << s.message();
  }
}

TEST(LinuxTarget, ProbeListsCamerasChipsAndConfiguredLines) {
  Head h;
  h.AddDlp();
  h.AddTrigger();
  h.gpio.line(0, 2).consumer = "someone";
  linux_hal::GpioLineConfig sr;
  sr.chip = "gpiochip1";
  sr.offset = 0;
  h.devices.scan_request = sr;
  char* buf = nullptr;
  std::size_t size = 0;
  std::FILE* out = open_memstream(&buf, &size);
  const int missing = fw::ProbeLinuxDevices(out, h.devices, h.kernel, h.gpio);
  std::fclose(out);
  const std::string text(buf, size);
  std::free(buf);
  EXPECT_EQ(missing, 1) << text;
  EXPECT_TRUE(Has(text, "/dev/video0: driver fake")) << text;
  EXPECT_TRUE(Has(text, "* GREY")) << text;
  EXPECT_TRUE(Has(text, "camera left  '/dev/video0' -> /dev/video0")) << text;
  EXPECT_TRUE(Has(text, "camera right 'platform:fake-1' -> /dev/video1")) << text;
  EXPECT_TRUE(Has(text, "gpiochip0 [9030000.pl061] 8 lines")) << text;
  EXPECT_TRUE(Has(
      text, "trigger         gpiochip0 line 'CAM_TRIG' -> gpiochip0 [9030000.pl061] line 5 'CAM_TRIG', free"))
      << text;
  EXPECT_TRUE(
      Has(text, "strobe          gpiochip0 line 2 -> gpiochip0 [9030000.pl061] line 2, in use by 'someone'"))
      << text;
  EXPECT_TRUE(Has(text, "scan_request    gpiochip1 line 0 -> NOT FOUND (cannot open chip 'gpiochip1'"))
      << text;
  EXPECT_TRUE(Has(text, "probe: 1 of 6 configured devices NOT found")) << text;
  EXPECT_EQ(h.gpio.line(0, 5).consumer, "") << "the probe requests no line";
}

}  // namespace
}  // namespace seamhead
