# Host tools: calibration, registration, hand-eye, simulation tools, image and
# capture-directory files, ground-truth evaluation, the seamhead command line.
# They may use device code; device code never uses them.
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d)

add_library(seamhead_tools STATIC
  accuracy.cpp
  board.cpp
  calibrate.cpp
  calibration_files.cpp
  capture_dir.cpp
  handeye.cpp
  image_files.cpp
  registration.cpp
  replay_target.cpp
  sim_calib.cpp
  sim_eval.cpp)
target_link_libraries(seamhead_tools PUBLIC seamhead_target_sim seamhead_result seamhead_hal_replay ${OpenCV_LIBS})
target_include_directories(seamhead_tools PUBLIC ${OpenCV_INCLUDE_DIRS})

add_executable(seamhead cli/main.cpp cli/cli_scan.cpp cli/cli_calibration.cpp)
target_link_libraries(seamhead PRIVATE seamhead_tools)
target_compile_definitions(seamhead PRIVATE SEAMHEAD_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config")

# ---- Modbus TCP load/stress client (scripts/stress-modbus; not a test, not in ctest) ----------------
# A host tool speaking only the libmodbus client API; it includes comms/modbus_map.h for the addresses
# and the CRC-16/MODBUS helper (pure code in seamhead_comms) and links no firmware code.
find_package(PkgConfig REQUIRED)
pkg_check_modules(STRESS_LIBMODBUS REQUIRED IMPORTED_TARGET libmodbus)
add_executable(seamhead-modbus-stress modbus_stress.cpp)
target_link_libraries(seamhead-modbus-stress PRIVATE seamhead_comms PkgConfig::STRESS_LIBMODBUS Threads::Threads)
# ---- end Modbus TCP stress ---------------------------------------------------------------------------
