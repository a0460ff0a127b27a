cmake_minimum_required(VERSION 3.25)
project(seamhead VERSION 0.2.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

option(SEAMHEAD_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(SEAMHEAD_BENCH "Build the benchmark program" ON)
option(SEAMHEAD_TESTS "Build the tests" ON)
option(SEAMHEAD_HOST_TOOLS "Build the host tools (OpenCV)" ON)

add_compile_options(-Wall -Wextra -Wno-missing-field-initializers)
if(SEAMHEAD_SANITIZE)
  # Every UBSan check but two, which nearly double the build of the Eigen-heavy
  # files (algo/fit_quadric.cpp at -O1: 48 s with them, 29 s without, 21 s
  # unsanitized): `null` (ASan still reports a null dereference that touches
  # memory, SEGV with its stack; a member call on null that touches nothing, or
  # a reference bound to null, goes unreported) and `alignment` (casts between
  # pointer types are the SIMD kernels' unaligned loads, socket addresses, and
  # opaque library handles).
  add_compile_options(-fsanitize=address,undefined -fno-sanitize=alignment,null -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)

# Layers, lowest first. Each target links only the layers below it that it
# may use (docs/architecture.md):
#   seamhead_core     algo/core: Status/Result, image views, executor, fixed containers
#   seamhead_algo     algo/: pure algorithms, Eigen only
#   seamhead_hal*     hal/: interfaces and backends (sim, replay, mock, null, linux)
#   seamhead_comms    comms/: controller protocols
#   seamhead_fw*      firmware/: what runs on the head; seamhead-head
#   seamhead_tools    tools/: host tools and the seamhead command line (OpenCV)
# Device code (everything but tools/ and tests/) never links OpenCV.
add_subdirectory(algo)
add_subdirectory(hal)
add_subdirectory(comms)
add_subdirectory(firmware)
if(SEAMHEAD_HOST_TOOLS)
  add_subdirectory(tools)
endif()

if(SEAMHEAD_TESTS AND SEAMHEAD_HOST_TOOLS)
  enable_testing()
  add_subdirectory(tests)
endif()
