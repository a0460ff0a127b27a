// The kernel boundary of the V4L2 camera: the five system calls it makes,
// behind an interface so that a fake kernel can drive the camera's state
// machine in unit tests. Each call behaves as its system call: -1 (or
// MAP_FAILED) with errno set on failure. Nothing here allocates.
#pragma once

#include <poll.h>
#include <sys/types.h>

#include <cstddef>

namespace seamhead::linux_hal {

class V4l2Kernel {
 public:
  virtual ~V4l2Kernel() = default;
  virtual int Open(const char* path, int flags) = 0;
  virtual int Close(int fd) = 0;
  // ioctl(2); `arg` points to the request's struct.
  virtual int Ioctl(int fd, unsigned long request, void* arg) = 0;
  virtual void* Mmap(std::size_t length, int fd, off_t offset) = 0;  // PROT_READ|WRITE, MAP_SHARED
  virtual int Munmap(void* addr, std::size_t length) = 0;
  virtual int Poll(pollfd* fds, int count, int timeout_ms) = 0;
};

// The real system calls (EINTR is retried for ioctl and poll by the caller).
V4l2Kernel& SystemV4l2Kernel();

}  // namespace seamhead::linux_hal
