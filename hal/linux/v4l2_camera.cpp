#include "hal/linux/v4l2_camera.h"

#include <fcntl.h>
#include <strings.h>
#include <sys/mman.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>

namespace seamhead::linux_hal {
namespace {

constexpr int kMaxVideoNodes = 64;
constexpr std::uint32_t kCapture = V4L2_BUF_TYPE_VIDEO_CAPTURE;

Code V4l2ErrnoCode(int err) {
  switch (err) {
    case ENOENT:
      return Code::kNotFound;
    case EINVAL:
    case ENOTTY:
      return Code::kInvalidArgument;
    case ENOMEM:
    case ENOSPC:
      return Code::kResourceExhausted;
    case EAGAIN:
    case ETIMEDOUT:
      return Code::kDeadlineExceeded;
    default:
      return Code::kUnavailable;  // EIO, ENODEV, ENXIO, EBUSY, EACCES, EPIPE ...
  }
}

std::uint32_t CapsOf(const v4l2_capability& cap) {
  return (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
}

bool IsStreamingCapture(const v4l2_capability& cap) {
  const std::uint32_t caps = CapsOf(cap);
  return (caps & V4L2_CAP_VIDEO_CAPTURE) && (caps & V4L2_CAP_STREAMING);
}

const char* Text(const __u8* s) {
  return reinterpret_cast<const char*>(s);
}

int BytesPerPixel(std::uint32_t fourcc) {
  return fourcc == V4L2_PIX_FMT_YUYV ? 2 : 1;
}

hal::TimeNs TimevalNs(const timeval& tv) {
  return static_cast<hal::TimeNs>(tv.tv_sec) * 1000000000ull + static_cast<hal::TimeNs>(tv.tv_usec) * 1000ull;
}

int Ioctl(V4l2Kernel& kernel, int fd, unsigned long request, void* arg) {
  int r;
  do {
    r = kernel.Ioctl(fd, request, arg);
  } while (r < 0 && errno == EINTR);
  return r;
}

}  // namespace

const char* FourccName(std::uint32_t fourcc, char (&out)[5]) {
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((fourcc >> (8 * i)) & 0xff);
    out[i] = (c >= 32 && c < 127) ? c : '?';
  }
  out[4] = 0;
  return out;
}

Status ValidateV4l2Config(const V4l2CameraConfig& c) {
  const V4l2DeviceConfig* sides[2] = {&c.left, &c.right};
  const char* names[2] = {"left", "right"};
  for (int s = 0; s < 2; ++s) {
    if (sides[s]->device.empty())
      return Status::Error(Code::kInvalidArgument, "camera: %s.device is empty (a /dev/videoN path or an id)",
                           names[s]);
    if (sides[s]->device.size() >= 64)
      return Status::Error(Code::kInvalidArgument, "camera: %s.device is longer than 63 characters",
                           names[s]);
  }
  if (c.left.device == c.right.device)
    return Status::Error(Code::kInvalidArgument, "camera: left and right are the same device '%s'",
                         c.left.device.c_str());
  if (c.width < 1 || c.width > 16384 || c.height < 1 || c.height > 16384)
    return Status::Error(Code::kOutOfRange, "camera: size %dx%d outside 1..16384", c.width, c.height);
  if ((c.interval_num == 0) != (c.interval_den == 0) || c.interval_num < 0 || c.interval_den < 0)
    return Status::Error(Code::kOutOfRange, "camera: frame interval %d/%d s (both > 0, or both 0 = default)",
                         c.interval_num, c.interval_den);
  if (c.buffers < 2 || c.buffers > V4l2StereoCamera::kMaxBuffers)
    return Status::Error(Code::kOutOfRange, "camera: buffers %d outside 2..%d", c.buffers,
                         V4l2StereoCamera::kMaxBuffers);
  if (c.pair_tolerance_us < 0)
    return Status::Error(Code::kOutOfRange, "camera: pair_tolerance_us %d < 0", c.pair_tolerance_us);
  if (c.restart_after_timeouts < 0)
    return Status::Error(Code::kOutOfRange, "camera: restart_after_timeouts %d < 0",
                         c.restart_after_timeouts);
  if (c.reopen_after_restarts < 1)
    return Status::Error(Code::kOutOfRange, "camera: reopen_after_restarts %d < 1", c.reopen_after_restarts);
  return Status::Ok();
}

V4l2StereoCamera::V4l2StereoCamera(const V4l2CameraConfig& config, hal::Clock& clock, V4l2Kernel& kernel)
    : config_(config), clock_(clock), kernel_(kernel) {
  dev_[0].config = &config_.left;
  dev_[0].role = "left";
  dev_[1].config = &config_.right;
  dev_[1].role = "right";
}

V4l2StereoCamera::~V4l2StereoCamera() {
  if (started_) (void)DoStop();
}

int V4l2StereoCamera::Xioctl(Device& d, unsigned long request, void* arg) {
  return Ioctl(kernel_, d.fd, request, arg);
}

// errno of the failed call -> one line naming role, device and call.
#define SH_V4L2_ERRNO(d, what)                                                                 \
  Status::Error(V4l2ErrnoCode(errno), "camera: %s %s: %s failed: %s", (d).role, (d).path, what, \
                std::strerror(errno))

Status V4l2StereoCamera::ResolvePath(Device& d, const char* avoid) {
  const std::string& id = d.config->device;
  if (id[0] == '/') {
    std::snprintf(d.path, sizeof(d.path), "%s", id.c_str());
    return Status::Ok();
  }
  for (int i = 0; i < kMaxVideoNodes; ++i) {
    char path[sizeof(d.path)];
    std::snprintf(path, sizeof(path), "/dev/video%d", i);
    if (avoid && std::strcmp(path, avoid) == 0) continue;
    const int fd = kernel_.Open(path, O_RDWR | O_NONBLOCK);
    if (fd < 0) continue;
    v4l2_capability cap{};
    const bool ok = Ioctl(kernel_, fd, VIDIOC_QUERYCAP, &cap) == 0 && IsStreamingCapture(cap);
    kernel_.Close(fd);
    if (ok && (id == Text(cap.bus_info) || id == Text(cap.card))) {
      std::snprintf(d.path, sizeof(d.path), "%s", path);
      return Status::Ok();
    }
  }
  std::snprintf(d.path, sizeof(d.path), "%s", id.c_str());
  return Status::Error(
      Code::kNotFound,
      "camera: %s: no V4L2 capture device has bus_info or card '%s' (/dev/video0..%d checked)", d.role,
      id.c_str(), kMaxVideoNodes - 1);
}

Status V4l2StereoCamera::OpenDevice(Device& d, const char* avoid) {
  SH_TRY(ResolvePath(d, avoid));
  d.fd = kernel_.Open(d.path, O_RDWR | O_NONBLOCK);
  if (d.fd < 0) return SH_V4L2_ERRNO(d, "open");
  Status st = [&]() -> Status {
    v4l2_capability cap{};
    if (Xioctl(d, VIDIOC_QUERYCAP, &cap) < 0) return SH_V4L2_ERRNO(d, "VIDIOC_QUERYCAP");
    if (!IsStreamingCapture(cap))
      return Status::Error(
          Code::kInvalidArgument,
          "camera: %s %s: not a video capture device with streaming I/O (driver %s, card %s)", d.role, d.path,
          Text(cap.driver), Text(cap.card));
    if (d.config->input >= 0) {
      int input = d.config->input;
      if (Xioctl(d, VIDIOC_S_INPUT, &input) < 0) return SH_V4L2_ERRNO(d, "VIDIOC_S_INPUT");
    }
    SH_TRY(Negotiate(d));
    SH_TRY(SetTriggerMode(d));
    SH_TRY(MapBuffers(d));
    for (int i = 0; i < d.count; ++i) SH_TRY(QueueBuffer(d, i));
    return StreamOn(d);
  }();
  if (!st.ok()) CloseDevice(d);
  return st;
}

Status V4l2StereoCamera::Negotiate(Device& d) {
  // Which of the two 8-bit-gray sources does the device offer?
  bool has_grey = false, has_yuyv = false;
  char offered[64] = {};
  for (std::uint32_t i = 0; i < 64; ++i) {
    v4l2_fmtdesc desc{};
    desc.index = i;
    desc.type = kCapture;
    if (Xioctl(d, VIDIOC_ENUM_FMT, &desc) < 0) break;
    has_grey |= desc.pixelformat == V4L2_PIX_FMT_GREY;
    has_yuyv |= desc.pixelformat == V4L2_PIX_FMT_YUYV;
    char name[5];
    const std::size_t n = std::strlen(offered);
    if (n + 6 < sizeof(offered))
      std::snprintf(offered + n, sizeof(offered) - n, "%s%s", n ? " " : "",
                    FourccName(desc.pixelformat, name));
  }
  std::uint32_t want = 0;
  switch (config_.format) {
    case V4l2Format::kGrey:
      want = has_grey ? V4L2_PIX_FMT_GREY : 0;
      break;
    case V4l2Format::kYuyv:
      want = has_yuyv ? V4L2_PIX_FMT_YUYV : 0;
      break;
    case V4l2Format::kAuto:
      want = has_grey ? V4L2_PIX_FMT_GREY : has_yuyv ? V4L2_PIX_FMT_YUYV : 0;
      break;
  }
  if (want == 0)
    return Status::Error(Code::kInvalidArgument, "camera: %s %s: does not offer %s (it offers: %s)", d.role,
                         d.path,
                         config_.format == V4l2Format::kGrey   ? "GREY"
                         : config_.format == V4l2Format::kYuyv ? "YUYV"
                                                               : "GREY or YUYV",
                         offered[0] ? offered : "nothing");
  v4l2_format fmt{};
  fmt.type = kCapture;
  fmt.fmt.pix.width = static_cast<std::uint32_t>(config_.width);
  fmt.fmt.pix.height = static_cast<std::uint32_t>(config_.height);
  fmt.fmt.pix.pixelformat = want;
  fmt.fmt.pix.field = V4L2_FIELD_NONE;
  if (Xioctl(d, VIDIOC_S_FMT, &fmt) < 0) return SH_V4L2_ERRNO(d, "VIDIOC_S_FMT");
  char name[5], got[5];
  if (fmt.fmt.pix.pixelformat != want || static_cast<int>(fmt.fmt.pix.width) != config_.width ||
      static_cast<int>(fmt.fmt.pix.height) != config_.height)
    return Status::Error(Code::kInvalidArgument,
                         "camera: %s %s: %dx%d %s not offered (driver chose %ux%u %s)", d.role, d.path,
                         config_.width, config_.height, FourccName(want, name), fmt.fmt.pix.width,
                         fmt.fmt.pix.height, FourccName(fmt.fmt.pix.pixelformat, got));
  const int min_line = config_.width * BytesPerPixel(want);
  d.fourcc = want;
  d.bytesperline = fmt.fmt.pix.bytesperline ? static_cast<int>(fmt.fmt.pix.bytesperline) : min_line;
  if (d.bytesperline < min_line)
    return Status::Error(Code::kInvalidArgument, "camera: %s %s: bytesperline %d < %d", d.role, d.path,
                         d.bytesperline, min_line);
  d.sizeimage = fmt.fmt.pix.sizeimage;

  if (config_.interval_num > 0) {
    v4l2_streamparm parm{};
    parm.type = kCapture;
    if (Xioctl(d, VIDIOC_G_PARM, &parm) < 0) return SH_V4L2_ERRNO(d, "VIDIOC_G_PARM");
    if (!(parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME))
      return Status::Error(Code::kInvalidArgument, "camera: %s %s: the driver does not set a frame interval",
                           d.role, d.path);
    parm = {};
    parm.type = kCapture;
    parm.parm.capture.timeperframe.numerator = static_cast<std::uint32_t>(config_.interval_num);
    parm.parm.capture.timeperframe.denominator = static_cast<std::uint32_t>(config_.interval_den);
    if (Xioctl(d, VIDIOC_S_PARM, &parm) < 0) return SH_V4L2_ERRNO(d, "VIDIOC_S_PARM");
    const v4l2_fract f = parm.parm.capture.timeperframe;
    const double want_s = static_cast<double>(config_.interval_num) / config_.interval_den;
    const double got_s = f.denominator ? static_cast<double>(f.numerator) / f.denominator : 0.0;
    if (got_s <= 0 || std::abs(got_s - want_s) > 0.01 * want_s)
      return Status::Error(
          Code::kInvalidArgument,
          "camera: %s %s: frame interval %d/%d s not offered at %dx%d (driver chose %u/%u s)", d.role, d.path,
          config_.interval_num, config_.interval_den, config_.width, config_.height, f.numerator,
          f.denominator);
  }
  return Status::Ok();
}

Status V4l2StereoCamera::SetTriggerMode(Device& d) {
  const std::string& name = d.config->trigger_control;
  if (name.empty()) return Status::Ok();  // free-running
  v4l2_queryctrl q{};
  q.id = V4L2_CTRL_FLAG_NEXT_CTRL;
  while (Xioctl(d, VIDIOC_QUERYCTRL, &q) == 0) {
    if (!(q.flags & V4L2_CTRL_FLAG_DISABLED) && strcasecmp(Text(q.name), name.c_str()) == 0) {
      if (d.config->trigger_value < q.minimum || d.config->trigger_value > q.maximum)
        return Status::Error(Code::kOutOfRange, "camera: %s %s: control '%s' = %d outside %d..%d", d.role,
                             d.path, name.c_str(), d.config->trigger_value, q.minimum, q.maximum);
      v4l2_control c{};
      c.id = q.id;
      c.value = d.config->trigger_value;
      if (Xioctl(d, VIDIOC_S_CTRL, &c) < 0) return SH_V4L2_ERRNO(d, "VIDIOC_S_CTRL (trigger mode)");
      return Status::Ok();
    }
    q.id |= V4L2_CTRL_FLAG_NEXT_CTRL;
  }
  return Status::Error(Code::kNotFound,
                       "camera: %s %s: has no control '%s' for external trigger (leave trigger_control empty "
                       "for free-running)",
                       d.role, d.path, name.c_str());
}

Status V4l2StereoCamera::MapBuffers(Device& d) {
  v4l2_requestbuffers req{};
  req.count = static_cast<std::uint32_t>(config_.buffers);
  req.type = kCapture;
  req.memory = V4L2_MEMORY_MMAP;
  if (Xioctl(d, VIDIOC_REQBUFS, &req) < 0) return SH_V4L2_ERRNO(d, "VIDIOC_REQBUFS");
  if (static_cast<int>(req.count) < config_.buffers)
    return Status::Error(Code::kResourceExhausted, "camera: %s %s: driver granted %u of %d mmap buffers",
                         d.role, d.path, req.count, config_.buffers);
  // Buffers beyond config_.buffers (a driver may grant more) stay unqueued.
  for (int i = 0; i < config_.buffers; ++i) {
    v4l2_buffer b{};
    b.index = static_cast<std::uint32_t>(i);
    b.type = kCapture;
    b.memory = V4L2_MEMORY_MMAP;
    if (Xioctl(d, VIDIOC_QUERYBUF, &b) < 0) return SH_V4L2_ERRNO(d, "VIDIOC_QUERYBUF");
    void* addr = kernel_.Mmap(b.length, d.fd, static_cast<off_t>(b.m.offset));
    if (addr == MAP_FAILED) return SH_V4L2_ERRNO(d, "mmap");
    d.buffers[i] = {addr, b.length};
    d.count = i + 1;
  }
  if (d.fourcc == V4L2_PIX_FMT_YUYV && !d.luma)  // once, at the first Start(); reused on reopen
    d.luma = std::make_unique<std::uint8_t[]>(static_cast<std::size_t>(config_.buffers) * config_.width *
                                              config_.height);
  return Status::Ok();
}

Status V4l2StereoCamera::QueueBuffer(Device& d, int index) {
  v4l2_buffer b{};
  b.index = static_cast<std::uint32_t>(index);
  b.type = kCapture;
  b.memory = V4L2_MEMORY_MMAP;
  if (Xioctl(d, VIDIOC_QBUF, &b) < 0) return SH_V4L2_ERRNO(d, "VIDIOC_QBUF");
  d.queued[index] = true;
  return Status::Ok();
}

Status V4l2StereoCamera::StreamOn(Device& d) {
  int type = kCapture;
  if (Xioctl(d, VIDIOC_STREAMON, &type) < 0) return SH_V4L2_ERRNO(d, "VIDIOC_STREAMON");
  d.streaming = true;
  d.have_last = false;
  return Status::Ok();
}

void V4l2StereoCamera::CloseDevice(Device& d) {
  if (d.fd >= 0) {
    if (d.streaming) {
      int type = kCapture;
      (void)Xioctl(d, VIDIOC_STREAMOFF, &type);
    }
    for (int i = 0; i < d.count; ++i)
      if (d.buffers[i].addr) kernel_.Munmap(d.buffers[i].addr, d.buffers[i].length);
    v4l2_requestbuffers req{};
    req.type = kCapture;
    req.memory = V4L2_MEMORY_MMAP;
    (void)Xioctl(d, VIDIOC_REQBUFS, &req);  // count 0: frees the driver's buffers
    kernel_.Close(d.fd);
  }
  d.fd = -1;
  d.streaming = false;
  d.count = 0;
  d.buffers.fill({});
  d.queued.fill(false);
  d.pending = {};
  d.have_last = false;
}

bool V4l2StereoCamera::IsLent(int side, int index) const {
  for (const LentPair& p : lent_pairs_)
    if (p.used && (side == 0 ? p.left : p.right) == index) return true;
  return false;
}

void V4l2StereoCamera::Fail(Device& d) {
  d.needs_recovery = true;
}

void V4l2StereoCamera::GiveBack(Device& d, int index) {
  if (!QueueBuffer(d, index).ok()) Fail(d);
}

Status V4l2StereoCamera::Recover(Device& d) {
  const int side = &d == &dev_[0] ? 0 : 1;
  have_offset_ = false;
  d.pending = {};
  // Reopen after too many fruitless restarts, or when an earlier reopen left
  // the device closed. Unmapping needs every lent frame back: until then restart.
  if (d.fd < 0 || d.restarts_without_frame >= config_.reopen_after_restarts) {
    if (lent_ == 0) {
      ++counters_.reopens;
      CloseDevice(d);
      d.restarts_without_frame = 0;
      SH_TRY(OpenDevice(d, dev_[1 - side].fd >= 0 ? dev_[1 - side].path : nullptr).WithContext("reopen: "));
      d.needs_recovery = false;
      return Status::Ok();
    }
    if (d.fd < 0)
      return Status::Error(Code::kUnavailable,
                           "camera: %s %s: closed; reopen waits until every frame is released", d.role,
                           d.path);
  }
  ++counters_.restarts;
  ++d.restarts_without_frame;
  int type = kCapture;
  if (Xioctl(d, VIDIOC_STREAMOFF, &type) < 0) return SH_V4L2_ERRNO(d, "restart: VIDIOC_STREAMOFF");
  d.streaming = false;
  d.queued.fill(false);  // STREAMOFF returned every buffer
  for (int i = 0; i < d.count; ++i)
    if (!IsLent(side, i)) SH_TRY(QueueBuffer(d, i).WithContext("restart: "));
  SH_TRY(StreamOn(d).WithContext("restart: "));
  d.needs_recovery = false;
  return Status::Ok();
}

Status V4l2StereoCamera::DequeueOne(Device& d) {
  d.pending = {};
  for (int tries = 0; tries < 2 * kMaxBuffers + 2; ++tries) {
    v4l2_buffer b{};
    b.type = kCapture;
    b.memory = V4L2_MEMORY_MMAP;
    if (Xioctl(d, VIDIOC_DQBUF, &b) < 0) {
      if (errno == EAGAIN) return Status::Ok();
      Fail(d);
      return SH_V4L2_ERRNO(d, "VIDIOC_DQBUF");
    }
    const int index = static_cast<int>(b.index);
    if (index < 0 || index >= d.count) {
      Fail(d);
      return Status::Error(Code::kInternal, "camera: %s %s: driver returned buffer %d of %d", d.role, d.path,
                           index, d.count);
    }
    d.queued[index] = false;
    ++d.got_this_call;
    const std::uint32_t needed = static_cast<std::uint32_t>(d.bytesperline * (config_.height - 1) +
                                                            config_.width * BytesPerPixel(d.fourcc));
    if ((b.flags & V4L2_BUF_FLAG_ERROR) || b.bytesused < needed) {
      GiveBack(d, index);
      ++counters_.dropped;
      if (b.flags & V4L2_BUF_FLAG_ERROR)
        return Status::Error(Code::kDataLoss, "camera: %s %s: frame %u damaged (driver flagged an error)",
                             d.role, d.path, b.sequence);
      return Status::Error(Code::kDataLoss, "camera: %s %s: frame %u short (%u of %u bytes)", d.role, d.path,
                           b.sequence, b.bytesused, needed);
    }
    if (d.have_last) {
      const std::int32_t step = static_cast<std::int32_t>(b.sequence - d.last_sequence);
      if (step <= 0) {  // backwards or repeated: never delivered
        ++counters_.out_of_order;
        GiveBack(d, index);
        continue;
      }
      counters_.dropped += static_cast<std::uint32_t>(step - 1);
    }
    d.have_last = true;
    d.last_sequence = b.sequence;
    d.restarts_without_frame = 0;
    const bool monotonic = (b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
    const hal::TimeNs ts = monotonic ? TimevalNs(b.timestamp) : clock_.Now();
    if (ts < discard_before_ns_) {  // exposed before the last failed Acquire returned
      GiveBack(d, index);
      continue;
    }
    if (d.fourcc == V4L2_PIX_FMT_YUYV) {  // the one copy: luma out of Y0 U Y1 V
      std::uint8_t* dst = d.luma.get() + static_cast<std::size_t>(index) * config_.width * config_.height;
      const auto* src = static_cast<const std::uint8_t*>(d.buffers[index].addr);
      for (int y = 0; y < config_.height; ++y, dst += config_.width) {
        const std::uint8_t* row = src + static_cast<std::size_t>(y) * d.bytesperline;
        for (int x = 0; x < config_.width; ++x) dst[x] = row[2 * x];
      }
    }
    d.pending = {true, index, b.sequence, ts};
    return Status::Ok();
  }
  return Status::Ok();
}

Gray8 V4l2StereoCamera::View(const Device& d, int index) const {
  if (d.fourcc == V4L2_PIX_FMT_YUYV)
    return {d.luma.get() + static_cast<std::size_t>(index) * config_.width * config_.height, config_.width,
            config_.height, config_.width};
  return {static_cast<const std::uint8_t*>(d.buffers[index].addr), config_.width, config_.height,
          d.bytesperline};
}

Status V4l2StereoCamera::DoStart() {
  if (started_) return Status::Error(Code::kFailedPrecondition, "camera: already started");
  SH_TRY(ValidateV4l2Config(config_));
  for (Device& d : dev_) {
    d.needs_recovery = false;
    d.restarts_without_frame = 0;
  }
  SH_TRY(OpenDevice(dev_[0], nullptr));
  const Status st = OpenDevice(dev_[1], dev_[0].path);
  if (!st.ok()) {
    CloseDevice(dev_[0]);
    return st;
  }
  lent_pairs_.fill({});
  lent_ = 0;
  have_offset_ = false;
  consecutive_timeouts_ = 0;
  discard_before_ns_ = 0;
  started_ = true;
  return Status::Ok();
}

Status V4l2StereoCamera::DoStop() {
  for (Device& d : dev_) CloseDevice(d);
  lent_pairs_.fill({});
  lent_ = 0;
  started_ = false;
  return Status::Ok();
}

Result<hal::StereoFrame> V4l2StereoCamera::DoAcquire(hal::TimeNs deadline) {
  if (lent_ >= config_.buffers)
    return Status::Error(Code::kFailedPrecondition, "camera: all %d frames are lent; release one first",
                         lent_);
  const hal::TimeNs start = clock_.Now();
  for (Device& d : dev_)
    if (d.needs_recovery) {
      const Status st = Recover(d);
      if (!st.ok()) {
        discard_before_ns_ = clock_.Now();
        return st;
      }
    }
  for (Device& d : dev_) d.got_this_call = 0;
  int unpaired = 0;
  for (;;) {
    for (Device& d : dev_)
      if (!d.pending.have) {
        const Status st = DequeueOne(d);
        if (!st.ok()) {
          discard_before_ns_ = clock_.Now();
          for (Device& o : dev_)
            if (o.pending.have) {
              GiveBack(o, o.pending.index);
              o.pending = {};
            }
          return st;
        }
      }
    Pending& l = dev_[0].pending;
    Pending& r = dev_[1].pending;
    if (l.have && r.have) {
      int older = 0;  // 0: a pair; -1: drop left; +1: drop right
      if (config_.pair_tolerance_us > 0) {
        const std::int64_t dt = static_cast<std::int64_t>(l.timestamp_ns - r.timestamp_ns);
        if (dt > static_cast<std::int64_t>(config_.pair_tolerance_us) * 1000) older = 1;
        if (dt < -static_cast<std::int64_t>(config_.pair_tolerance_us) * 1000) older = -1;
      } else if (have_offset_) {
        const std::int64_t d = static_cast<std::int64_t>(r.sequence) - sequence_offset_ - l.sequence;
        older = d > 0 ? -1 : d < 0 ? 1 : 0;
      }
      if (older == 0) {
        int slot = 0;
        while (lent_pairs_[slot].used) ++slot;  // lent_ < buffers <= kMaxBuffers: one is free
        lent_pairs_[slot] = {true, l.index, r.index};
        ++lent_;
        if (!have_offset_) {
          sequence_offset_ = static_cast<std::int64_t>(r.sequence) - l.sequence;
          have_offset_ = true;
        }
        hal::StereoFrame frame;
        frame.left = View(dev_[0], l.index);
        frame.right = View(dev_[1], r.index);
        frame.info = {l.sequence, l.timestamp_ns};
        frame.buffer = slot;
        l = {};
        r = {};
        ++counters_.frames;
        consecutive_timeouts_ = 0;
        return frame;
      }
      Device& drop = older < 0 ? dev_[0] : dev_[1];
      GiveBack(drop, drop.pending.index);
      drop.pending = {};
      ++counters_.out_of_order;
      ++unpaired;
      if (clock_.Now() < deadline) continue;
    }
    const int remaining_ms = hal::RemainingMs(clock_, deadline);
    if (remaining_ms == 0) break;
    pollfd fds[2];
    Device* polled[2];
    int n = 0;
    for (Device& d : dev_)
      if (!d.pending.have) {
        fds[n] = {d.fd, POLLIN, 0};
        polled[n++] = &d;
      }
    const int ready = kernel_.Poll(fds, n, remaining_ms);
    if (ready < 0 && errno != EINTR)
      return Status::Error(Code::kInternal, "camera: poll failed: %s", std::strerror(errno));
    for (int i = 0; i < n && ready > 0; ++i)
      if (fds[i].revents & (POLLERR | POLLHUP | POLLNVAL)) {
        Device& d = *polled[i];
        Fail(d);
        discard_before_ns_ = clock_.Now();
        for (Device& o : dev_)
          if (o.pending.have) {
            GiveBack(o, o.pending.index);
            o.pending = {};
          }
        return Status::Error(Code::kUnavailable,
                             "camera: %s %s: stream stopped (poll reported an error); it will be restarted",
                             d.role, d.path);
      }
  }

  // Deadline passed: give back what is held (it belongs to the aborted scan).
  ++counters_.timeouts;
  ++consecutive_timeouts_;
  const bool silent[2] = {dev_[0].got_this_call == 0, dev_[1].got_this_call == 0};
  if (config_.restart_after_timeouts > 0 && consecutive_timeouts_ >= config_.restart_after_timeouts) {
    for (int s = 0; s < 2; ++s)
      if (silent[s] || (!silent[0] && !silent[1])) dev_[s].needs_recovery = true;
    consecutive_timeouts_ = 0;
  }
  for (Device& d : dev_)
    if (d.pending.have) {
      GiveBack(d, d.pending.index);
      d.pending = {};
    }
  discard_before_ns_ = clock_.Now();
  const int waited_ms =
      static_cast<int>(((deadline > start ? deadline - start : 0) + hal::kNsPerMs / 2) / hal::kNsPerMs);
  return Status::Error(
      Code::kDeadlineExceeded,
      "camera: no stereo pair within %d ms (left %s: %d frames%s, right %s: %d frames%s, %d unpaired)",
      waited_ms, dev_[0].path, dev_[0].got_this_call, silent[0] ? " - stalled" : "", dev_[1].path,
      dev_[1].got_this_call, silent[1] ? " - stalled" : "", unpaired);
}

Status V4l2StereoCamera::DoRelease(const hal::StereoFrame& frame) {
  if (frame.buffer >= kMaxBuffers || !lent_pairs_[frame.buffer].used)
    return Status::Error(Code::kInvalidArgument, "camera: frame %d is not lent", frame.buffer);
  LentPair& p = lent_pairs_[frame.buffer];
  p.used = false;
  --lent_;
  Status result = Status::Ok();
  const int index[2] = {p.left, p.right};
  for (int s = 0; s < 2; ++s) {
    Device& d = dev_[s];
    if (d.fd < 0 || d.queued[index[s]]) continue;
    const Status st = QueueBuffer(d, index[s]);
    if (!st.ok()) {
      Fail(d);
      if (result.ok()) result = st;
    }
  }
  return result;
}

int V4l2StereoCamera::DoFlush() {
  if (!started_) return 0;
  discard_before_ns_ = clock_.Now();  // frames exposed before now, even if dequeued later, are stale
  int dropped[2] = {0, 0};
  for (int s = 0; s < 2; ++s) {
    Device& d = dev_[s];
    if (d.fd < 0) continue;
    if (d.pending.have) {
      GiveBack(d, d.pending.index);
      d.pending = {};
      ++dropped[s];
    }
    for (int tries = 0; tries < 2 * kMaxBuffers; ++tries) {
      v4l2_buffer b{};
      b.type = kCapture;
      b.memory = V4L2_MEMORY_MMAP;
      if (Xioctl(d, VIDIOC_DQBUF, &b) < 0) {
        if (errno != EAGAIN) Fail(d);
        break;
      }
      if (static_cast<int>(b.index) >= d.count) break;
      d.queued[b.index] = false;
      if (d.have_last) {
        const std::int32_t step = static_cast<std::int32_t>(b.sequence - d.last_sequence);
        if (step > 1) counters_.dropped += static_cast<std::uint32_t>(step - 1);
      }
      if (!d.have_last || static_cast<std::int32_t>(b.sequence - d.last_sequence) > 0) {
        d.have_last = true;
        d.last_sequence = b.sequence;
      }
      GiveBack(d, static_cast<int>(b.index));
      ++dropped[s];
    }
  }
  return std::max(dropped[0], dropped[1]);
}

// --- probe ----------------------------------------------------------------

std::vector<ProbedCamera> ProbeCameras(V4l2Kernel& kernel) {
  std::vector<ProbedCamera> out;
  for (int i = 0; i < kMaxVideoNodes; ++i) {
    char path[32];
    std::snprintf(path, sizeof(path), "/dev/video%d", i);
    const int fd = kernel.Open(path, O_RDWR | O_NONBLOCK);
    if (fd < 0) continue;
    v4l2_capability cap{};
    if (Ioctl(kernel, fd, VIDIOC_QUERYCAP, &cap) == 0) {
      ProbedCamera c;
      c.path = path;
      c.driver = Text(cap.driver);
      c.card = Text(cap.card);
      c.bus_info = Text(cap.bus_info);
      c.capture = IsStreamingCapture(cap);
      for (std::uint32_t f = 0; c.capture && f < 64; ++f) {
        v4l2_fmtdesc desc{};
        desc.index = f;
        desc.type = kCapture;
        if (Ioctl(kernel, fd, VIDIOC_ENUM_FMT, &desc) < 0) break;
        char name[5];
        std::string line =
            std::string(FourccName(desc.pixelformat, name)) + " (" + Text(desc.description) + "):";
        for (std::uint32_t s = 0; s < 32; ++s) {
          v4l2_frmsizeenum size{};
          size.index = s;
          size.pixel_format = desc.pixelformat;
          if (Ioctl(kernel, fd, VIDIOC_ENUM_FRAMESIZES, &size) < 0) break;
          char text[64];
          if (size.type == V4L2_FRMSIZE_TYPE_DISCRETE) {
            std::snprintf(text, sizeof(text), " %ux%u", size.discrete.width, size.discrete.height);
          } else {
            std::snprintf(text, sizeof(text), " %ux%u..%ux%u", size.stepwise.min_width,
                          size.stepwise.min_height, size.stepwise.max_width, size.stepwise.max_height);
            line += text;
            break;
          }
          line += text;
        }
        c.formats.push_back(std::move(line));
      }
      out.push_back(std::move(c));
    }
    kernel.Close(fd);
  }
  return out;
}

void PrintProbe(std::FILE* out, const std::vector<ProbedCamera>& cameras) {
  if (cameras.empty()) {
    std::fprintf(out, "cameras: no V4L2 device node opens (/dev/video0..%d)\n", kMaxVideoNodes - 1);
    return;
  }
  for (const ProbedCamera& c : cameras) {
    std::fprintf(out, "%s: driver %s, card '%s', bus_info %s%s\n", c.path.c_str(), c.driver.c_str(),
                 c.card.c_str(), c.bus_info.c_str(), c.capture ? "" : " (not a streaming capture device)");
    // '*' marks the formats this backend streams (GREY as is, YUYV's luma).
    for (const std::string& f : c.formats)
      std::fprintf(out, "  %c %s\n", f.rfind("GREY ", 0) == 0 || f.rfind("YUYV ", 0) == 0 ? '*' : ' ',
                   f.c_str());
  }
}

}  // namespace seamhead::linux_hal
