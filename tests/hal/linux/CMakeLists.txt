# Tests of hal/linux: unit tests against fake kernel / fake libgpiod boundaries
# (label unit, run everywhere) and tests against real kernel drivers in QEMU
# (label vm): vivid in Debian's amd64 kernel, PL061 GPIO in QEMU's arm64 virt
# machine. The VM tests print "SKIPPED: <why>" and return 77 where QEMU, the
# kernel packages or the cross compiler are missing. See docs/linux-backends.md.
find_package(GTest REQUIRED)
include(GoogleTest)
get_filename_component(SEAMHEAD_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/../../.. ABSOLUTE)

add_executable(hal_linux_tests test_v4l2_camera.cpp test_gpio.cpp)
target_include_directories(hal_linux_tests PRIVATE ${SEAMHEAD_ROOT})
target_link_libraries(hal_linux_tests PRIVATE seamhead_hal_linux GTest::gtest GTest::gtest_main)
gtest_discover_tests(hal_linux_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)

# The Linux head's configuration (head.yaml, backend v4l2) and its composition
# root (firmware/targets/linux) against the same fakes.
add_executable(linux_target_tests test_linux_target.cpp)
target_include_directories(linux_target_tests PRIVATE ${SEAMHEAD_ROOT} ${SEAMHEAD_ROOT}/tests/support)
target_link_libraries(linux_target_tests PRIVATE seamhead_target_linux GTest::gtest GTest::gtest_main)
target_compile_definitions(linux_target_tests PRIVATE SEAMHEAD_SOURCE_DIR="${SEAMHEAD_ROOT}")
gtest_discover_tests(linux_target_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
# scripts/test builds only the target unit_tests for its sanitizer run and then
# runs every test labelled unit: these unit binaries come along with it.
add_dependencies(unit_tests hal_linux_tests linux_target_tests)

# Replaces global operator new to count allocations: its own binary. Not under
# sanitizers (they replace the allocator themselves).
if(NOT SEAMHEAD_SANITIZE)
  add_executable(hal_linux_alloc_tests test_alloc.cpp)
  target_include_directories(hal_linux_alloc_tests PRIVATE ${SEAMHEAD_ROOT})
  target_link_libraries(hal_linux_alloc_tests PRIVATE seamhead_hal_linux GTest::gtest GTest::gtest_main)
  gtest_discover_tests(hal_linux_alloc_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
endif()

# --- VM tests ---------------------------------------------------------------
# Sanitizer builds are not booted (the runtime does not fit the small VMs).
if(SEAMHEAD_SANITIZE)
  return()
endif()
set(SEAMHEAD_VM_DIR ${CMAKE_BINARY_DIR}/vm CACHE PATH "kernel packages and initramfs trees of the VM tests")
set(VMTEST ${SEAMHEAD_ROOT}/scripts/vm/vmtest)

# amd64: the V4L2 backend against two vivid devices.
add_executable(vm_v4l2_test vm_v4l2_test.cpp)
target_link_libraries(vm_v4l2_test PRIVATE seamhead_hal_linux)
add_test(NAME vm.v4l2_vivid
  COMMAND ${VMTEST} --arch amd64 --build ${SEAMHEAD_VM_DIR} --timeout 90
          --module "vivid n_devs=2 node_types=0x1,0x1" $<TARGET_FILE:vm_v4l2_test>)
set_tests_properties(vm.v4l2_vivid PROPERTIES
  LABELS vm SKIP_RETURN_CODE 77 TIMEOUT 400 RESOURCE_LOCK seamhead_vm)

# amd64: the scan engine on the V4L2 backend (two vivid devices, free-running,
# null projector and trigger): clean scans, how far behind the cameras the
# engine may fall, a stream stopped mid-scan and the recovery. Reads the
# cameras, calibration and scan settings of config/head-vivid.yaml.
set(SEAMHEAD_VIVID_FILES
  --file ${SEAMHEAD_ROOT}/config/head-vivid.yaml=config/head-vivid.yaml
  --file ${SEAMHEAD_ROOT}/config/vivid-calib.yaml=config/vivid-calib.yaml
  --file ${SEAMHEAD_ROOT}/config/vivid-scan.yaml=config/vivid-scan.yaml)
add_executable(vm_engine_test vm_engine_test.cpp)
target_include_directories(vm_engine_test PRIVATE ${SEAMHEAD_ROOT})
target_link_libraries(vm_engine_test PRIVATE seamhead_fw seamhead_fw_config seamhead_hal_linux seamhead_hal_null)
add_test(NAME vm.engine_vivid
  COMMAND ${VMTEST} --arch amd64 --build ${SEAMHEAD_VM_DIR} --timeout 120
          --module "vivid n_devs=2 node_types=0x1,0x1" ${SEAMHEAD_VIVID_FILES}
          $<TARGET_FILE:vm_engine_test> config/head-vivid.yaml)
set_tests_properties(vm.engine_vivid PROPERTIES
  LABELS vm SKIP_RETURN_CODE 77 TIMEOUT 400 RESOURCE_LOCK seamhead_vm)

# amd64: the head's own executable on two vivid devices: --probe lists both,
# --once scans through the V4L2 backend, bad devices are one line each.
add_test(NAME vm.head_vivid
  COMMAND ${VMTEST} --arch amd64 --build ${SEAMHEAD_VM_DIR} --timeout 120
          --module "vivid n_devs=2 node_types=0x1,0x1" ${SEAMHEAD_VIVID_FILES}
          --file $<TARGET_FILE:seamhead-head>=seamhead-head
          ${CMAKE_CURRENT_SOURCE_DIR}/vm_head_vivid.sh)
set_tests_properties(vm.head_vivid PROPERTIES
  LABELS vm SKIP_RETURN_CODE 77 TIMEOUT 400 RESOURCE_LOCK seamhead_vm)

# arm64: the GPIO backend against the PL061 of QEMU's virt machine, cross-built
# (static) with aarch64-linux-gnu-g++ and arm64 libgpiod (libgpiod-dev:arm64).
find_program(SEAMHEAD_AARCH64_CXX aarch64-linux-gnu-g++)
set(SEAMHEAD_ARM64_GPIOD /usr/lib/aarch64-linux-gnu/libgpiod.a)
set(vm_gpio_bin ${CMAKE_CURRENT_BINARY_DIR}/vm_gpio_test.arm64)
if(SEAMHEAD_AARCH64_CXX AND EXISTS ${SEAMHEAD_ARM64_GPIOD})
  set(vm_gpio_sources
    ${CMAKE_CURRENT_SOURCE_DIR}/vm_gpio_test.cpp
    ${SEAMHEAD_ROOT}/hal/linux/gpiod_lib.cpp
    ${SEAMHEAD_ROOT}/hal/linux/gpiod_line.cpp
    ${SEAMHEAD_ROOT}/hal/linux/gpio_projector.cpp
    ${SEAMHEAD_ROOT}/algo/core/status.cpp
    ${SEAMHEAD_ROOT}/hal/clock.cpp
    ${SEAMHEAD_ROOT}/hal/illumination.cpp)
  add_custom_command(OUTPUT ${vm_gpio_bin}
    COMMAND ${SEAMHEAD_AARCH64_CXX} -std=c++20 -O1 -Wall -Wextra -Wno-missing-field-initializers -static
            -I${SEAMHEAD_ROOT} ${vm_gpio_sources} ${SEAMHEAD_ARM64_GPIOD} -o ${vm_gpio_bin}
    DEPENDS ${vm_gpio_sources}
            ${SEAMHEAD_ROOT}/hal/linux/gpiod_lib.h ${SEAMHEAD_ROOT}/hal/linux/gpiod_line.h
            ${SEAMHEAD_ROOT}/hal/linux/gpio_projector.h ${SEAMHEAD_ROOT}/hal/digital_io.h
            ${SEAMHEAD_ROOT}/hal/projector.h ${SEAMHEAD_ROOT}/hal/clock.h ${SEAMHEAD_ROOT}/algo/core/status.h
    COMMENT "Cross-building vm_gpio_test for arm64"
    VERBATIM)
  add_custom_target(vm_gpio_test_arm64 ALL DEPENDS ${vm_gpio_bin})
else()
  message(STATUS
    "hal/linux: aarch64-linux-gnu-g++ or arm64 libgpiod.a missing: the arm64 GPIO VM test will skip")
endif()
add_test(NAME vm.gpio_pl061
  COMMAND ${VMTEST} --arch arm64 --build ${SEAMHEAD_VM_DIR} --timeout 60 --host-monitor ${vm_gpio_bin})
set_tests_properties(vm.gpio_pl061 PROPERTIES
  LABELS vm SKIP_RETURN_CODE 77 TIMEOUT 400 RESOURCE_LOCK seamhead_vm)
