# hal/linux: the Linux backends of a real head -- V4L2 stereo capture and
# libgpiod (v1) lines / DLP projector. Needs linux/videodev2.h (kernel
# headers) and libgpiod-dev; see docs/linux-backends.md.
find_package(PkgConfig REQUIRED)
pkg_check_modules(SEAMHEAD_GPIOD REQUIRED IMPORTED_TARGET libgpiod>=1.6)
if(SEAMHEAD_GPIOD_VERSION VERSION_GREATER_EQUAL 2.0)
  message(FATAL_ERROR
    "hal/linux needs the libgpiod v1 C API (1.6, Debian 12); found ${SEAMHEAD_GPIOD_VERSION}")
endif()

# The GPIO sources are also cross-compiled by tests/hal/linux for the arm64 VM test.
add_library(seamhead_hal_linux STATIC
  v4l2_kernel.cpp
  v4l2_camera.cpp
  gpiod_lib.cpp
  gpiod_line.cpp
  gpio_projector.cpp)
get_filename_component(SEAMHEAD_HAL_LINUX_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/../.. ABSOLUTE)
target_include_directories(seamhead_hal_linux PUBLIC ${SEAMHEAD_HAL_LINUX_ROOT})
target_link_libraries(seamhead_hal_linux PUBLIC seamhead_hal seamhead_core PkgConfig::SEAMHEAD_GPIOD)
