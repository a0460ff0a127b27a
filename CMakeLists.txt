cmake_minimum_required(VERSION 3.25)
project(seamhead VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

option(SEAMHEAD_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(SEAMHEAD_BENCH "Build the benchmark program" ON)

add_compile_options(-Wall -Wextra -Wno-missing-field-initializers)
if(SEAMHEAD_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
find_package(yaml-cpp REQUIRED)
find_package(Threads REQUIRED)

# algo/: pure algorithms, no I/O, no HAL.
add_library(seamhead_algo STATIC
  algo/core/status.cpp
  algo/camera_model.cpp
  algo/patterns.cpp
  algo/rectify.cpp
  algo/sssd.cpp
  algo/speckle.cpp
  algo/triangulate.cpp
  algo/rigid_fit.cpp)
target_include_directories(seamhead_algo PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(seamhead_algo PUBLIC Eigen3::Eigen)

# hal/: interfaces (header-only) and backends.
add_library(seamhead_hal_sim STATIC hal/sim/scene.cpp hal/sim/sim_head.cpp)
target_link_libraries(seamhead_hal_sim PUBLIC seamhead_algo)
add_library(seamhead_hal_replay STATIC hal/replay/replay_head.cpp)
target_link_libraries(seamhead_hal_replay PUBLIC seamhead_algo)

# firmware/: scan engine, configuration, composition roots, CLI.
add_library(seamhead_fw STATIC
  firmware/scan_engine.cpp
  firmware/thread_pool.cpp
  firmware/yaml_reader.cpp
  firmware/config_files.cpp
  firmware/rectification.cpp
  firmware/outputs.cpp
  firmware/sim_system.cpp
  firmware/replay_system.cpp
  firmware/calibrate.cpp
  firmware/sim_calib.cpp
  firmware/registration.cpp
  firmware/handeye.cpp)
target_link_libraries(seamhead_fw PUBLIC seamhead_hal_sim seamhead_hal_replay yaml-cpp Threads::Threads ${OpenCV_LIBS})
target_include_directories(seamhead_fw PUBLIC ${OpenCV_INCLUDE_DIRS})

add_executable(seamhead firmware/main.cpp firmware/cli_scan.cpp firmware/cli_calibration.cpp)
target_link_libraries(seamhead PRIVATE seamhead_fw)
target_compile_definitions(seamhead PRIVATE SEAMHEAD_CONFIG_DIR="${CMAKE_SOURCE_DIR}/config")

option(SEAMHEAD_TESTS "Build the tests" ON)
if(SEAMHEAD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
