// A fake V4L2 kernel: capture devices with mmap buffer queues, frames that
// arrive at scheduled times on a ManualClock, and injectable faults. Poll()
// advances the clock to the next scheduled frame (or by its timeout), so the
// camera's waits are exact and instant. Test-only; allocates freely.
#pragma once

#include <linux/videodev2.h>
#include <sys/mman.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <deque>
#include <map>
#include <string>
#include <vector>

#include "hal/linux/v4l2_kernel.h"
#include "tests/hal/linux/alloc_probe.h"
#include "tests/hal/linux/fake_clock.h"

namespace seamhead::testing {

class FakeV4l2Kernel final : public linux_hal::V4l2Kernel {
 public:
  struct Frame {  // a scheduled frame
    hal::TimeNs at = 0;
    int sequence = -1;        // -1: the device's own counter
    std::uint32_t flags = 0;  // e.g. V4L2_BUF_FLAG_ERROR
  };
  struct Device {
    std::string path, driver = "fake", card = "Fake Camera", bus_info;
    std::vector<std::uint32_t> formats{V4L2_PIX_FMT_GREY, V4L2_PIX_FMT_YUYV};
    int max_width = 64, max_height = 32;  // the only size offered
    int pad = 0;                          // extra bytes per line
    bool timeperframe = true;
    std::uint32_t interval_num = 1, interval_den = 30;
    std::vector<std::pair<std::string, int>> controls;  // name, value
    // state
    int owner = -1;  // fd streaming / holding buffers
    bool streaming = false, broken = false;
    std::uint32_t fourcc = 0;
    int width = 0, height = 0, bytesperline = 0;
    std::vector<std::vector<std::uint8_t>> buffers;
    std::deque<int> queued;
    struct Done {
      int index;
      std::uint32_t sequence, flags;
      hal::TimeNs ts;
    };
    std::deque<Done> done;
    std::uint32_t sequence = 0;
    std::deque<Frame> schedule;
    // faults: the next n calls fail with errno e
    int dqbuf_fail = 0, dqbuf_errno = EIO;
    int streamon_fail = 0;
    int open_fail = 0;
    // statistics
    int opens = 0, streamons = 0, streamoffs = 0, produced = 0, lost = 0;
  };

  explicit FakeV4l2Kernel(ManualClock& clock) : clock_(clock) {}

  Device& Add(const std::string& path, const std::string& bus_info) {
    devices_.push_back(Device{});
    devices_.back().path = path;
    devices_.back().bus_info = bus_info;
    return devices_.back();
  }
  Device& dev(int i) { return devices_[i]; }

  // Frames every `period` from `start`, `count` of them.
  void Stream(int device, hal::TimeNs start, hal::TimeNs period, int count) {
    for (int i = 0; i < count; ++i) Schedule(device, {start + i * period});
  }
  // Frames arrive in time order, whatever the order they are scheduled in.
  void Schedule(int device, Frame f) {
    auto& s = devices_[device].schedule;
    s.insert(
        std::upper_bound(s.begin(), s.end(), f, [](const Frame& a, const Frame& b) { return a.at < b.at; }),
        f);
  }
  // Makes every frame scheduled up to now arrive.
  void Deliver() {
    for (Device& d : devices_)
      while (!d.schedule.empty() && d.schedule.front().at <= clock_.Now()) {
        Produce(d, d.schedule.front());
        d.schedule.pop_front();
      }
  }
  // Pixel (x, y) of a produced frame is (sequence + x + y) & 0xff (luma for YUYV).
  static std::uint8_t Pixel(std::uint32_t seq, int x, int y) {
    return static_cast<std::uint8_t>(seq + x + y);
  }

  int Open(const char* path, int) override {
    AllocPause pause;
    for (std::size_t i = 0; i < devices_.size(); ++i)
      if (devices_[i].path == path) {
        if (devices_[i].open_fail > 0) {
          --devices_[i].open_fail;
          errno = ENODEV;
          return -1;
        }
        ++devices_[i].opens;
        const int fd = next_fd_++;
        fds_[fd] = static_cast<int>(i);
        return fd;
      }
    errno = ENOENT;
    return -1;
  }
  int Close(int fd) override {
    AllocPause pause;
    auto it = fds_.find(fd);
    if (it == fds_.end()) return errno = EBADF, -1;
    Device& d = devices_[it->second];
    if (d.owner == fd) Reset(d);
    fds_.erase(it);
    return 0;
  }
  void* Mmap(std::size_t length, int fd, off_t offset) override {
    AllocPause pause;
    Device* d = Find(fd);
    const std::size_t index = static_cast<std::size_t>(offset) / kPage;
    if (!d || index >= d->buffers.size() || length > d->buffers[index].size())
      return errno = EINVAL, MAP_FAILED;
    return d->buffers[index].data();
  }
  int Munmap(void*, std::size_t) override {
    AllocPause pause;
    return 0;
  }
  int Poll(pollfd* fds, int count, int timeout_ms) override {
    AllocPause pause;
    Deliver();
    int ready = Ready(fds, count);
    if (ready > 0) return ready;
    // Nothing yet: sleep until the next scheduled frame or the timeout.
    hal::TimeNs until = clock_.Now() + static_cast<hal::TimeNs>(timeout_ms) * hal::kNsPerMs;
    for (Device& d : devices_)
      if (!d.schedule.empty()) until = std::min(until, std::max(d.schedule.front().at, clock_.Now()));
    clock_.SleepUntil(until);
    Deliver();
    return Ready(fds, count);
  }

  int Ioctl(int fd, unsigned long request, void* arg) override {
    AllocPause pause;
    Device* dp = Find(fd);
    if (!dp) return errno = EBADF, -1;
    Device& d = *dp;
    switch (request) {
      case VIDIOC_QUERYCAP: {
        auto* cap = static_cast<v4l2_capability*>(arg);
        *cap = {};
        std::snprintf(reinterpret_cast<char*>(cap->driver), sizeof(cap->driver), "%s", d.driver.c_str());
        std::snprintf(reinterpret_cast<char*>(cap->card), sizeof(cap->card), "%s", d.card.c_str());
        std::snprintf(reinterpret_cast<char*>(cap->bus_info), sizeof(cap->bus_info), "%s",
                      d.bus_info.c_str());
        cap->device_caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
        cap->capabilities = cap->device_caps | V4L2_CAP_DEVICE_CAPS;
        return 0;
      }
      case VIDIOC_ENUM_FMT: {
        auto* f = static_cast<v4l2_fmtdesc*>(arg);
        if (f->index >= d.formats.size()) return errno = EINVAL, -1;
        f->pixelformat = d.formats[f->index];
        std::snprintf(reinterpret_cast<char*>(f->description), sizeof(f->description), "fake format");
        return 0;
      }
      case VIDIOC_ENUM_FRAMESIZES: {
        auto* s = static_cast<v4l2_frmsizeenum*>(arg);
        if (s->index > 0) return errno = EINVAL, -1;
        s->type = V4L2_FRMSIZE_TYPE_DISCRETE;
        s->discrete = {static_cast<std::uint32_t>(d.max_width), static_cast<std::uint32_t>(d.max_height)};
        return 0;
      }
      case VIDIOC_S_INPUT:
        return 0;
      case VIDIOC_S_FMT: {
        if (d.owner >= 0 && d.owner != fd) return errno = EBUSY, -1;
        auto* f = static_cast<v4l2_format*>(arg);
        if (std::find(d.formats.begin(), d.formats.end(), f->fmt.pix.pixelformat) == d.formats.end())
          f->fmt.pix.pixelformat = d.formats[0];
        f->fmt.pix.width = d.max_width;
        f->fmt.pix.height = d.max_height;
        const int bpp = f->fmt.pix.pixelformat == V4L2_PIX_FMT_YUYV ? 2 : 1;
        f->fmt.pix.bytesperline = d.max_width * bpp + d.pad;
        f->fmt.pix.sizeimage = f->fmt.pix.bytesperline * d.max_height;
        d.fourcc = f->fmt.pix.pixelformat;
        d.width = d.max_width;
        d.height = d.max_height;
        d.bytesperline = f->fmt.pix.bytesperline;
        return 0;
      }
      case VIDIOC_G_PARM:
      case VIDIOC_S_PARM: {
        auto* p = static_cast<v4l2_streamparm*>(arg);
        if (request == VIDIOC_S_PARM && d.timeperframe) {
          // offers 1/30 and 1/15 only; anything else becomes 1/30
          const auto t = p->parm.capture.timeperframe;
          const bool fifteen = t.numerator * 15 == t.denominator;
          d.interval_num = 1;
          d.interval_den = fifteen ? 15 : 30;
        }
        p->parm.capture.capability = d.timeperframe ? V4L2_CAP_TIMEPERFRAME : 0;
        p->parm.capture.timeperframe = {d.interval_num, d.interval_den};
        return 0;
      }
      case VIDIOC_QUERYCTRL: {
        auto* q = static_cast<v4l2_queryctrl*>(arg);
        const std::uint32_t next = (q->id & ~V4L2_CTRL_FLAG_NEXT_CTRL) - V4L2_CID_BASE + 1;
        const std::uint32_t i = (q->id & V4L2_CTRL_FLAG_NEXT_CTRL)
                                    ? (q->id == V4L2_CTRL_FLAG_NEXT_CTRL ? 0 : next)
                                    : q->id - V4L2_CID_BASE;
        if (i >= d.controls.size()) return errno = EINVAL, -1;
        *q = {};
        q->id = V4L2_CID_BASE + i;
        std::snprintf(reinterpret_cast<char*>(q->name), sizeof(q->name), "%s", d.controls[i].first.c_str());
        q->minimum = 0;
        q->maximum = 3;
        return 0;
      }
      case VIDIOC_S_CTRL: {
        auto* c = static_cast<v4l2_control*>(arg);
        const std::uint32_t i = c->id - V4L2_CID_BASE;
        if (i >= d.controls.size()) return errno = EINVAL, -1;
        d.controls[i].second = c->value;
        return 0;
      }
      case VIDIOC_REQBUFS: {
        auto* r = static_cast<v4l2_requestbuffers*>(arg);
        if (d.streaming) return errno = EBUSY, -1;
        if (r->count == 0) {
          Reset(d);
          return 0;
        }
        d.owner = fd;
        d.buffers.assign(r->count,
                         std::vector<std::uint8_t>(static_cast<std::size_t>(d.bytesperline) * d.height));
        d.queued.clear();
        d.done.clear();
        return 0;
      }
      case VIDIOC_QUERYBUF: {
        auto* b = static_cast<v4l2_buffer*>(arg);
        if (b->index >= d.buffers.size()) return errno = EINVAL, -1;
        b->length = static_cast<std::uint32_t>(d.buffers[b->index].size());
        b->m.offset = b->index * kPage;
        return 0;
      }
      case VIDIOC_QBUF: {
        auto* b = static_cast<v4l2_buffer*>(arg);
        if (d.owner != fd || b->index >= d.buffers.size()) return errno = EINVAL, -1;
        if (std::find(d.queued.begin(), d.queued.end(), static_cast<int>(b->index)) != d.queued.end())
          return errno = EINVAL, -1;
        for (const auto& x : d.done)
          if (x.index == static_cast<int>(b->index)) return errno = EINVAL, -1;
        d.queued.push_back(static_cast<int>(b->index));
        return 0;
      }
      case VIDIOC_DQBUF: {
        auto* b = static_cast<v4l2_buffer*>(arg);
        if (d.dqbuf_fail > 0) {
          --d.dqbuf_fail;
          return errno = d.dqbuf_errno, -1;
        }
        if (d.broken) return errno = EIO, -1;
        if (!d.streaming) return errno = EINVAL, -1;
        Deliver();
        if (d.done.empty()) return errno = EAGAIN, -1;
        const auto x = d.done.front();
        d.done.pop_front();
        b->index = static_cast<std::uint32_t>(x.index);
        b->sequence = x.sequence;
        b->flags = x.flags | V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
        b->bytesused = static_cast<std::uint32_t>(d.buffers[x.index].size());
        b->timestamp.tv_sec = static_cast<time_t>(x.ts / 1000000000ull);
        b->timestamp.tv_usec = static_cast<suseconds_t>((x.ts % 1000000000ull) / 1000);
        return 0;
      }
      case VIDIOC_STREAMON:
        if (d.streamon_fail > 0) {
          --d.streamon_fail;
          return errno = EIO, -1;
        }
        if (d.owner != fd) return errno = EINVAL, -1;
        d.streaming = true;
        d.broken = false;
        d.sequence = 0;
        ++d.streamons;
        return 0;
      case VIDIOC_STREAMOFF:
        if (d.owner != fd) return errno = EINVAL, -1;
        d.streaming = false;
        d.broken = false;
        d.queued.clear();
        d.done.clear();
        ++d.streamoffs;
        return 0;
      default:
        return errno = ENOTTY, -1;
    }
  }

  // Buffers the camera holds (neither queued nor done) on device i.
  int held(int i) const {
    const Device& d = devices_[i];
    return static_cast<int>(d.buffers.size() - d.queued.size() - d.done.size());
  }

 private:
  static constexpr std::size_t kPage = 4096;

  Device* Find(int fd) {
    auto it = fds_.find(fd);
    return it == fds_.end() ? nullptr : &devices_[it->second];
  }
  void Reset(Device& d) {
    d.owner = -1;
    d.streaming = false;
    d.buffers.clear();
    d.queued.clear();
    d.done.clear();
  }
  void Produce(Device& d, const Frame& f) {
    if (!d.streaming || d.broken) return;
    const std::uint32_t seq = f.sequence >= 0 ? static_cast<std::uint32_t>(f.sequence) : d.sequence;
    d.sequence = seq + 1;
    if (d.queued.empty()) {  // no buffer: the frame is lost, its sequence number used up
      ++d.lost;
      return;
    }
    const int index = d.queued.front();
    d.queued.pop_front();
    std::uint8_t* p = d.buffers[index].data();
    const bool yuyv = d.fourcc == V4L2_PIX_FMT_YUYV;
    for (int y = 0; y < d.height; ++y)
      for (int x = 0; x < d.width; ++x) {
        if (yuyv) {
          p[y * d.bytesperline + 2 * x] = Pixel(seq, x, y);
          p[y * d.bytesperline + 2 * x + 1] = 0x80;  // chroma
        } else {
          p[y * d.bytesperline + x] = Pixel(seq, x, y);
        }
      }
    d.done.push_back({index, seq, f.flags, f.at});
    ++d.produced;
  }
  int Ready(pollfd* fds, int count) {
    int ready = 0;
    for (int i = 0; i < count; ++i) {
      fds[i].revents = 0;
      Device* d = Find(fds[i].fd);
      if (!d) {
        fds[i].revents = POLLNVAL;
      } else if (d->broken || !d->streaming) {
        fds[i].revents = POLLERR;
      } else if (!d->done.empty()) {
        fds[i].revents = POLLIN;
      }
      if (fds[i].revents) ++ready;
    }
    return ready;
  }

  ManualClock& clock_;
  std::deque<Device> devices_;
  std::map<int, int> fds_;
  int next_fd_ = 100;
};

}  // namespace seamhead::testing
