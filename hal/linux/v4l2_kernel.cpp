#include "hal/linux/v4l2_kernel.h"

#include <fcntl.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

namespace seamhead::linux_hal {
namespace {

class SystemKernel final : public V4l2Kernel {
 public:
  int Open(const char* path, int flags) override { return ::open(path, flags | O_CLOEXEC); }
  int Close(int fd) override { return ::close(fd); }
  int Ioctl(int fd, unsigned long request, void* arg) override { return ::ioctl(fd, request, arg); }
  void* Mmap(std::size_t length, int fd, off_t offset) override {
    return ::mmap(nullptr, length, PROT_READ | PROT_WRITE, MAP_SHARED, fd, offset);
  }
  int Munmap(void* addr, std::size_t length) override { return ::munmap(addr, length); }
  int Poll(pollfd* fds, int count, int timeout_ms) override {
    return ::poll(fds, static_cast<nfds_t>(count), timeout_ms);
  }
};

}  // namespace

V4l2Kernel& SystemV4l2Kernel() {
  static SystemKernel kernel;
  return kernel;
}

}  // namespace seamhead::linux_hal
