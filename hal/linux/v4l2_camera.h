// A stereo camera over two V4L2 capture devices (Linux). Each device is
// opened by path (/dev/videoN) or by a stable id that VIDIOC_QUERYCAP
// reports (bus_info, e.g. "usb-0000:00:14.0-2", or card), so a camera keeps
// its role when USB renumbers it.
//
// Format: 8-bit GREY, lent to the engine without copying (the view's stride
// is the driver's bytesperline); or YUYV, whose luma is de-interleaved into a
// per-buffer luma plane allocated at Start() -- one copy per frame, made when
// the frame is dequeued. Resolution and frame interval are set with
// VIDIOC_S_FMT / VIDIOC_S_PARM; anything the driver changes is an error at
// Start() naming the device and what it offered instead.
//
// Streaming: `buffers` mmap buffers per device, requested and mapped at
// Start(); Acquire() lends a pair (one buffer of each device), Release()
// queues both again. Nothing is allocated after Start().
//
// Trigger: where the camera has a trigger-mode control, `trigger_control`
// names it (as VIDIOC_QUERYCTRL spells it) and Start() sets it to
// `trigger_value`; otherwise the cameras run free (vivid, webcams).
//
// Pairing: frames come with the driver's sequence number and timestamp
// (CLOCK_MONOTONIC, the hal::Clock time base; when a driver does not flag its
// timestamps monotonic, the dequeue time is used). A left and a right frame
// form a pair when their timestamps are within `pair_tolerance_us`; with a
// tolerance of 0 they pair by sequence number (the offset between the two
// sequences is fixed by the first pair after each start). The older frame of
// a mismatch is given back and counted `out_of_order`; so is a frame whose
// sequence does not increase. A sequence gap counts `dropped`.
//
// Faults: Acquire() waits with poll() until the deadline on the Clock given
// at construction and then returns kDeadlineExceeded naming the device that
// delivered nothing. An ioctl error or POLLERR (a stopped or broken stream)
// returns kUnavailable naming the device and call. The next Acquire()
// recovers first: it restarts that device's stream (STREAMOFF, requeue,
// STREAMON) after a failure or after `restart_after_timeouts` consecutive
// timeouts, and closes and reopens the device (re-resolving its id) after
// `reopen_after_restarts` restarts that brought no frame. Frames captured
// before a failed Acquire() returned are never delivered after it (they
// belong to the aborted scan): the next Acquire() gives them back unseen;
// the same holds for frames exposed before a Flush().
//
// FrameInfo of a pair is the left device's sequence and timestamp. The
// driver restarts its sequence at 0 on each stream start, so sequences are
// comparable only between restarts (counters().restarts tells).
//
// Stop() closes both devices; frames still lent become invalid (do not
// Release them). Not thread safe: one thread calls Start/Acquire/Release/
// Flush/Stop.
#pragma once

#include <linux/videodev2.h>

#include <array>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "hal/camera.h"
#include "hal/clock.h"
#include "hal/linux/v4l2_kernel.h"

namespace seamhead::linux_hal {

enum class V4l2Format { kAuto, kGrey, kYuyv };  // kAuto: GREY if offered, else YUYV

struct V4l2DeviceConfig {
  std::string device;           // "/dev/video0", or a bus_info / card string VIDIOC_QUERYCAP reports
  int input = -1;               // VIDIOC_S_INPUT index; -1 leaves the device's input as it is
  std::string trigger_control;  // e.g. "Trigger Mode"; empty = free-running
  int trigger_value = 1;        // value that arms external trigger
};

struct V4l2CameraConfig {
  V4l2DeviceConfig left, right;
  int width = 640, height = 480;
  V4l2Format format = V4l2Format::kAuto;
  int interval_num = 0, interval_den = 0;  // frame interval num/den s, e.g. 1/30; 0/0 = driver default
  int buffers = 4;                         // mmap buffers per device, 2..kMaxBuffers
  int pair_tolerance_us = 1000;            // 0 = pair by sequence number only
  int restart_after_timeouts = 2;          // consecutive timeouts that restart a stream; 0 = never
  int reopen_after_restarts = 3;           // restarts without a frame before the device is reopened
};

// One clear line for a config that cannot work (before any device is opened).
Status ValidateV4l2Config(const V4l2CameraConfig& config);

class V4l2StereoCamera final : public hal::StereoCamera {
 public:
  static constexpr int kMaxBuffers = 16;

  // Opens nothing yet; Start() does. `kernel` and `clock` must outlive the camera.
  V4l2StereoCamera(const V4l2CameraConfig& config, hal::Clock& clock,
                   V4l2Kernel& kernel = SystemV4l2Kernel());
  ~V4l2StereoCamera() override;
  V4l2StereoCamera(const V4l2StereoCamera&) = delete;
  V4l2StereoCamera& operator=(const V4l2StereoCamera&) = delete;

  // After Start(): the path each side was resolved to and the format it streams (fourcc).
  const char* device_path(int side) const { return dev_[side].path; }
  std::uint32_t pixel_format(int side) const { return dev_[side].fourcc; }
  // Pairs currently lent to the caller.
  int lent() const { return lent_; }

 private:
  struct Buffer {
    void* addr = nullptr;
    std::size_t length = 0;
  };
  struct Pending {
    bool have = false;
    int index = -1;
    std::uint32_t sequence = 0;
    hal::TimeNs timestamp_ns = 0;
  };
  struct Device {
    const V4l2DeviceConfig* config = nullptr;
    const char* role = "";
    char path[64] = {};
    int fd = -1;
    bool streaming = false;
    std::uint32_t fourcc = 0;
    int bytesperline = 0;
    std::uint32_t sizeimage = 0;
    int count = 0;  // buffers granted by the driver
    std::array<Buffer, kMaxBuffers> buffers{};
    std::array<bool, kMaxBuffers> queued{};
    std::unique_ptr<std::uint8_t[]> luma;  // YUYV only: count planes of width*height
    Pending pending;
    bool have_last = false;
    std::uint32_t last_sequence = 0;
    bool needs_recovery = false;
    int restarts_without_frame = 0;
    int got_this_call = 0;  // frames dequeued during the current Acquire()
  };
  struct LentPair {
    bool used = false;
    int left = -1, right = -1;
  };

  int DoWidth() const override { return config_.width; }
  int DoHeight() const override { return config_.height; }
  Status DoStart() override;
  Status DoStop() override;
  bool DoStarted() const override { return started_; }
  Result<hal::StereoFrame> DoAcquire(hal::TimeNs deadline) override;
  Status DoRelease(const hal::StereoFrame& frame) override;
  int DoFlush() override;
  hal::CameraCounters DoCounters() const override { return counters_; }

  int Xioctl(Device& d, unsigned long request, void* arg);
  Status ResolvePath(Device& d, const char* avoid);
  Status OpenDevice(Device& d, const char* avoid);
  Status Negotiate(Device& d);
  Status SetTriggerMode(Device& d);
  Status MapBuffers(Device& d);
  Status QueueBuffer(Device& d, int index);
  Status StreamOn(Device& d);
  void CloseDevice(Device& d);
  Status Recover(Device& d);
  // Dequeues one frame into d.pending if one is ready: Ok with d.pending.have
  // false when none is; an error for a broken stream or a damaged frame.
  Status DequeueOne(Device& d);
  void GiveBack(Device& d, int index);
  void Fail(Device& d);
  Gray8 View(const Device& d, int index) const;
  bool IsLent(int side, int index) const;

  V4l2CameraConfig config_;
  hal::Clock& clock_;
  V4l2Kernel& kernel_;
  std::array<Device, 2> dev_;
  std::array<LentPair, kMaxBuffers> lent_pairs_{};
  int lent_ = 0;
  bool started_ = false;
  bool have_offset_ = false;
  std::int64_t sequence_offset_ = 0;  // right - left, sequence pairing
  int consecutive_timeouts_ = 0;
  hal::TimeNs discard_before_ns_ = 0;  // frames older than this belong to an aborted Acquire
  hal::CameraCounters counters_;
};

// What `seamhead-head --probe` prints: every V4L2 device node /dev/video0..63
// that opens, with what VIDIOC_QUERYCAP says and its capture formats and frame
// sizes. Allocates (start-up / technician tool only).
struct ProbedCamera {
  std::string path, driver, card, bus_info;
  bool capture = false;              // single-planar video capture with streaming I/O
  std::vector<std::string> formats;  // "GREY (8-bit Greyscale): 320x180 640x480 ..."
};
std::vector<ProbedCamera> ProbeCameras(V4l2Kernel& kernel = SystemV4l2Kernel());
void PrintProbe(std::FILE* out, const std::vector<ProbedCamera>& cameras);

// "GREY", "YUYV", ... for messages.
const char* FourccName(std::uint32_t fourcc, char (&out)[5]);

}  // namespace seamhead::linux_hal
