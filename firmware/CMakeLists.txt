# What runs on the head. No OpenCV here, ever (a suite test checks the
# executable's libraries).
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3 REQUIRED)

# Scan engine, measurement pipeline, worker pool.
add_library(seamhead_fw STATIC
  engine/depth_summary.cpp
  engine/frame_plan.cpp
  engine/scan_engine.cpp
  engine/thread_pool.cpp
  pipeline/measurement.cpp)
target_link_libraries(seamhead_fw PUBLIC seamhead_algo seamhead_hal Threads::Threads)

# Reading the head's files (start-up only): YAML with file, key and line in errors.
add_library(seamhead_fw_config STATIC
  config/yaml_reader.cpp
  config/config_files.cpp
  config/seam_file.cpp
  head/head_config.cpp)
target_link_libraries(seamhead_fw_config PUBLIC seamhead_fw yaml-cpp)
# The operator page's files when the configuration names none: the source tree's (an installed head
# configures web.www_dir).
target_compile_definitions(seamhead_fw_config PRIVATE SEAMHEAD_WWW_DIR="${CMAKE_CURRENT_SOURCE_DIR}/web/www")

# The result model's serialisation, shared by the head and the host tools.
add_library(seamhead_result STATIC result/result_json.cpp result/ply.cpp)
target_link_libraries(seamhead_result PUBLIC seamhead_fw nlohmann_json::nlohmann_json)

# Composition root of the simulated head.
add_library(seamhead_target_sim STATIC targets/sim/sim_target.cpp targets/sim/sim_files.cpp)
target_link_libraries(seamhead_target_sim PUBLIC seamhead_fw seamhead_fw_config seamhead_hal_sim)

# Composition root of a real head on Linux: V4L2 cameras, libgpiod lines, a DLP on GPIO (hal/linux).
add_library(seamhead_target_linux STATIC targets/linux/linux_target.cpp)
target_link_libraries(seamhead_target_linux PUBLIC seamhead_fw seamhead_fw_config seamhead_hal_linux seamhead_hal_null)

# The long-running service: state machine, controller links, journald logs, systemd notification.
add_library(seamhead_service STATIC
  service/head_service.cpp
  service/links.cpp
  service/log.cpp
  service/result_data.cpp
  service/sd_notify.cpp)
target_link_libraries(seamhead_service PUBLIC seamhead_fw seamhead_comms seamhead_modbus_tcp)

# The operator page (docs/web.md): HTTP by cpp-httplib, JPEG by libjpeg-turbo, both Debian's.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
find_package(JPEG REQUIRED)
add_library(seamhead_web STATIC web/jpeg.cpp web/web_scan.cpp web/web_server.cpp web/web_snapshot.cpp)
target_link_libraries(seamhead_web PUBLIC seamhead_service seamhead_result PRIVATE PkgConfig::HTTPLIB JPEG::JPEG)

# The head's executable.
add_executable(seamhead-head head/main.cpp)
target_link_libraries(seamhead-head PRIVATE seamhead_target_sim seamhead_target_linux seamhead_result seamhead_service
  seamhead_web)
target_compile_definitions(seamhead-head PRIVATE SEAMHEAD_VERSION="${PROJECT_VERSION}")
