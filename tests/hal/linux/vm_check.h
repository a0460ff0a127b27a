// What the tests that run inside the QEMU guests share: a TAP-like check
// that prints "ok   - ..." or "FAIL - ..." on the console and counts, the ms
// of a clock difference, and setting a V4L2 control by name (vivid's fault
// injection knobs).
#pragma once

#include <fcntl.h>
#include <linux/videodev2.h>
#include <strings.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <cstdarg>
#include <cstdio>

#include "hal/clock.h"

namespace seamhead::vm {

inline int passed = 0, failed = 0;

inline bool Check(bool ok, const char* fmt, ...) __attribute__((format(printf, 2, 3)));
inline bool Check(bool ok, const char* fmt, ...) {
  std::printf(ok ? "ok   - " : "FAIL - ");
  va_list args;
  va_start(args, fmt);
  std::vprintf(fmt, args);
  va_end(args);
  std::printf("\n");
  std::fflush(stdout);
  (ok ? passed : failed)++;
  return ok;
}

inline double Ms(hal::TimeNs ns) {
  return static_cast<double>(ns) / hal::kNsPerMs;
}

// Sets the control called `name` on device `path` through its own file descriptor.
inline bool SetControl(const char* path, const char* name, int value) {
  const int fd = ::open(path, O_RDWR | O_NONBLOCK);
  if (fd < 0) return false;
  v4l2_queryctrl q{};
  q.id = V4L2_CTRL_FLAG_NEXT_CTRL;
  bool done = false;
  while (!done && ::ioctl(fd, VIDIOC_QUERYCTRL, &q) == 0) {
    if (strcasecmp(reinterpret_cast<const char*>(q.name), name) == 0) {
      v4l2_control c{q.id, value};
      done = ::ioctl(fd, VIDIOC_S_CTRL, &c) == 0;
      break;
    }
    q.id |= V4L2_CTRL_FLAG_NEXT_CTRL;
  }
  ::close(fd);
  return done;
}

}  // namespace seamhead::vm
