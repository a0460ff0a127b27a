# Tests mirror the source folders: algo/, hal/, firmware/, tools/.
find_package(GTest REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(yaml-cpp REQUIRED)

# The tests' own code is built for speed of the build, not of the run: -O1
# (-O3 made a test file build 35 % slower, e.g. comms/test_can_protocol.cpp
# 20 s -> 15 s). Under the sanitizers it is not instrumented either: the
# libraries it tests are, and their runtime is linked in, so every access the
# device and tool code makes is still checked (instrumenting the tests as well
# doubled the sanitizer build, about 9 min on 2 cores).
add_compile_options(-O1)
# Test programs are plain builds but unit_tests and can_unit_tests, which are
# unity builds (8 files each): every file of theirs keeps its helpers (kW,
# Segment, ...) in its own namespace, seamhead[::comms]::test_<file>.
set(CMAKE_UNITY_BUILD OFF)
if(SEAMHEAD_SANITIZE)
  get_property(seamhead_test_opts DIRECTORY PROPERTY COMPILE_OPTIONS)
  list(REMOVE_ITEM seamhead_test_opts -fsanitize=address,undefined -fno-sanitize=alignment,null
    -fno-sanitize-recover=undefined)
  set_property(DIRECTORY PROPERTY COMPILE_OPTIONS ${seamhead_test_opts})
endif()

set(SEAMHEAD_TEST_DEFS
  SEAMHEAD_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  SEAMHEAD_BIN="$<TARGET_FILE:seamhead>"
  SEAMHEAD_HEAD_BIN="$<TARGET_FILE:seamhead-head>")

# Unit tests: fast, also run under ASan/UBSan.
add_executable(unit_tests
  algo/test_status.cpp
  algo/test_geometry.cpp
  algo/test_patterns.cpp
  algo/test_rectify.cpp
  algo/test_stereo_rectify.cpp
  algo/test_sssd.cpp
  algo/test_speckle.cpp
  algo/test_triangulate.cpp
  algo/test_diffusion.cpp
  algo/test_mesh.cpp
  algo/test_fit.cpp
  algo/test_segmentation.cpp
  algo/test_workpiece_model.cpp
  algo/test_seam_features.cpp
  algo/test_seam_stereo.cpp
  algo/test_seam_curve.cpp
  algo/test_seam_intersect.cpp
  algo/test_seam_offset.cpp
  algo/test_seam_lap.cpp
  hal/test_hal_sim.cpp
  hal/test_sim_gaps.cpp
  hal/test_sim_hard.cpp
  hal/test_replay_head.cpp
  hal/test_null.cpp
  firmware/test_scan_engine.cpp
  firmware/test_config.cpp
  firmware/test_thread_pool.cpp
  tools/test_registration.cpp
  tools/test_sim_eval_seams.cpp
  comms/test_modbus_map.cpp
  comms/test_modbus_tcp.cpp)
set_target_properties(unit_tests PROPERTIES UNITY_BUILD ON)
target_include_directories(unit_tests PRIVATE support)
target_link_libraries(unit_tests PRIVATE seamhead_tools seamhead_hal_mock seamhead_hal_null seamhead_comms seamhead_modbus_tcp yaml-cpp GTest::gtest GTest::gtest_main)
target_compile_definitions(unit_tests PRIVATE ${SEAMHEAD_TEST_DEFS})
gtest_discover_tests(unit_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)

# The allocation test replaces global operator new/malloc: its own binary.
# The head's service on the simulated head: state machine, refusals, faults, watchdog, jobs, stop.
add_executable(service_tests firmware/test_head_service.cpp)
target_include_directories(service_tests PRIVATE support)
target_link_libraries(service_tests PRIVATE seamhead_service seamhead_target_sim GTest::gtest GTest::gtest_main)
target_compile_definitions(service_tests PRIVATE ${SEAMHEAD_TEST_DEFS})
gtest_discover_tests(service_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS system TIMEOUT 120)
if(NOT SEAMHEAD_SANITIZE)
  add_executable(service_alloc_tests firmware/test_head_service.cpp support/alloc_counter.cpp)
  target_include_directories(service_alloc_tests PRIVATE support)
  target_link_libraries(service_alloc_tests PRIVATE seamhead_service seamhead_target_sim GTest::gtest GTest::gtest_main)
  target_compile_definitions(service_alloc_tests PRIVATE ${SEAMHEAD_TEST_DEFS} SEAMHEAD_ALLOC_COUNTER)
  gtest_discover_tests(service_alloc_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS system TIMEOUT 120)
endif()

# The running service driven by Modbus clients nobody here wrote (python3-pymodbus, mbpoll).
add_test(NAME peers.modbus_pymodbus_mbpoll
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/comms/test_modbus_peers.py
                 --head $<TARGET_FILE:seamhead-head> --source ${PROJECT_SOURCE_DIR}
                 --work ${CMAKE_BINARY_DIR}/test-modbus-peers)
set_tests_properties(peers.modbus_pymodbus_mbpoll PROPERTIES LABELS "system" TIMEOUT 180 SKIP_RETURN_CODE 77)

# The simulated head's exposures with every hard-surface effect on allocate nothing (the same file with
# SEAMHEAD_ALLOC_COUNTER holds only that test).
if(NOT SEAMHEAD_SANITIZE)
  add_executable(sim_hard_alloc_tests hal/test_sim_hard.cpp support/alloc_counter.cpp)
  target_include_directories(sim_hard_alloc_tests PRIVATE support)
  target_link_libraries(sim_hard_alloc_tests PRIVATE seamhead_target_sim GTest::gtest GTest::gtest_main)
  target_compile_definitions(sim_hard_alloc_tests PRIVATE ${SEAMHEAD_TEST_DEFS} SEAMHEAD_ALLOC_COUNTER)
  gtest_discover_tests(sim_hard_alloc_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS system)
endif()

add_executable(alloc_tests firmware/test_no_alloc.cpp support/alloc_counter.cpp)
target_include_directories(alloc_tests PRIVATE support)
target_link_libraries(alloc_tests PRIVATE seamhead_tools GTest::gtest)
target_compile_definitions(alloc_tests PRIVATE ${SEAMHEAD_TEST_DEFS})
add_test(NAME alloc.scan_path_allocates_nothing COMMAND alloc_tests)
set_tests_properties(alloc.scan_path_allocates_nothing PROPERTIES LABELS "system")

# The workpiece model's per-scan calls allocate nothing (own binary: counting allocator).
if(NOT SEAMHEAD_SANITIZE)
  add_executable(workpiece_alloc_tests algo/test_workpiece_no_alloc.cpp support/alloc_counter.cpp)
  target_include_directories(workpiece_alloc_tests PRIVATE support)
  target_link_libraries(workpiece_alloc_tests PRIVATE seamhead_algo GTest::gtest GTest::gtest_main)
  target_compile_definitions(workpiece_alloc_tests PRIVATE EIGEN_RUNTIME_NO_MALLOC)
  gtest_discover_tests(workpiece_alloc_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS system)
  add_executable(seam_alloc_tests algo/test_seam_no_alloc.cpp support/alloc_counter.cpp)
  target_include_directories(seam_alloc_tests PRIVATE support)
  target_link_libraries(seam_alloc_tests PRIVATE seamhead_algo GTest::gtest GTest::gtest_main)
  target_compile_definitions(seam_alloc_tests PRIVATE EIGEN_RUNTIME_NO_MALLOC)
  gtest_discover_tests(seam_alloc_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS system)
  # The same file with SEAMHEAD_ALLOC_COUNTER holds only the lap finder's allocation test.
  add_executable(seam_lap_alloc_tests algo/test_seam_lap.cpp support/alloc_counter.cpp)
  target_include_directories(seam_lap_alloc_tests PRIVATE support)
  target_link_libraries(seam_lap_alloc_tests PRIVATE seamhead_algo GTest::gtest GTest::gtest_main)
  target_compile_definitions(seam_lap_alloc_tests PRIVATE EIGEN_RUNTIME_NO_MALLOC SEAMHEAD_ALLOC_COUNTER)
  gtest_discover_tests(seam_lap_alloc_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS system)
  add_executable(comms_alloc_tests comms/test_modbus_no_alloc.cpp support/alloc_counter.cpp)
  target_include_directories(comms_alloc_tests PRIVATE support)
  target_link_libraries(comms_alloc_tests PRIVATE seamhead_comms GTest::gtest GTest::gtest_main)
  gtest_discover_tests(comms_alloc_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS system)
endif()

# A calibration recovered by the simulated chain, made once per suite and
# shared by the workpiece tests (ctest fixture).
set(SEAMHEAD_RECOVERED_DIR ${CMAKE_BINARY_DIR}/recovered-calibration)
add_test(NAME fixture.recovered_calibration
  COMMAND ${PROJECT_SOURCE_DIR}/scripts/recovered-calibration ${SEAMHEAD_RECOVERED_DIR} $<TARGET_FILE:seamhead>)
set_tests_properties(fixture.recovered_calibration PROPERTIES
  FIXTURES_SETUP recovered_calibration LABELS system TIMEOUT 600)

# Workpiece models end to end on the reference scenes.
add_executable(workpiece_tests tools/test_workpiece.cpp)
target_include_directories(workpiece_tests PRIVATE support)
target_link_libraries(workpiece_tests PRIVATE seamhead_core nlohmann_json::nlohmann_json GTest::gtest GTest::gtest_main)
target_compile_definitions(workpiece_tests PRIVATE ${SEAMHEAD_TEST_DEFS})
add_dependencies(workpiece_tests seamhead)
gtest_discover_tests(workpiece_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS system TIMEOUT 600
  FIXTURES_REQUIRED recovered_calibration
  ENVIRONMENT SEAMHEAD_RECOVERED_CALIB=${SEAMHEAD_RECOVERED_DIR}/calib.yaml)

# Weld seams end to end on the reference seam scenes.
add_executable(seam_tests tools/test_seams.cpp)
target_include_directories(seam_tests PRIVATE support)
target_link_libraries(seam_tests PRIVATE seamhead_core Eigen3::Eigen nlohmann_json::nlohmann_json GTest::gtest GTest::gtest_main)
target_compile_definitions(seam_tests PRIVATE ${SEAMHEAD_TEST_DEFS})
add_dependencies(seam_tests seamhead)
gtest_discover_tests(seam_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS system TIMEOUT 600
  FIXTURES_REQUIRED recovered_calibration
  ENVIRONMENT SEAMHEAD_RECOVERED_CALIB=${SEAMHEAD_RECOVERED_DIR}/calib.yaml)
# The head's executable: scans like the CLI, links no OpenCV.
add_executable(head_tests firmware/test_head.cpp)
target_include_directories(head_tests PRIVATE support)
target_link_libraries(head_tests PRIVATE seamhead_core GTest::gtest GTest::gtest_main)
target_compile_definitions(head_tests PRIVATE ${SEAMHEAD_TEST_DEFS})
add_dependencies(head_tests seamhead seamhead-head)
gtest_discover_tests(head_tests PROPERTIES LABELS system DISCOVERY_TIMEOUT 60)

# End-to-end: the CLI on simulated scenes, replay, bad inputs.
add_executable(e2e_tests tools/test_e2e.cpp)
target_include_directories(e2e_tests PRIVATE support)
target_link_libraries(e2e_tests PRIVATE seamhead_tools GTest::gtest GTest::gtest_main)
target_compile_definitions(e2e_tests PRIVATE ${SEAMHEAD_TEST_DEFS})
add_dependencies(e2e_tests seamhead)
gtest_discover_tests(e2e_tests PROPERTIES LABELS system DISCOVERY_TIMEOUT 60)

# Calibration on real photos and the simulated calibrate -> register chain.
add_executable(calibration_tests tools/test_calibration.cpp)
target_include_directories(calibration_tests PRIVATE support)
target_link_libraries(calibration_tests PRIVATE seamhead_tools nlohmann_json::nlohmann_json GTest::gtest GTest::gtest_main)
target_compile_definitions(calibration_tests PRIVATE ${SEAMHEAD_TEST_DEFS})
add_dependencies(calibration_tests seamhead)
# The simulated rig's calibration and registration chain are checked from the
# recovered-calibration fixture's stereo.yaml and chain/chain.json.
gtest_discover_tests(calibration_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS system TIMEOUT 600
  FIXTURES_REQUIRED recovered_calibration
  ENVIRONMENT SEAMHEAD_RECOVERED_CALIB=${SEAMHEAD_RECOVERED_DIR}/calib.yaml)

# Accuracy at the noise floor: seamhead's matcher against the test oracle
# (support/zncc_oracle.h, a plain float temporal-ZNCC matcher on OpenCV
# rectification) per true surface. accuracy_table writes docs/accuracy.md
# (scripts/accuracy-table); accuracy_tests assert the thresholds.
add_library(seamhead_accuracy STATIC support/zncc_oracle.cpp support/accuracy_run.cpp)
target_compile_options(seamhead_accuracy PRIVATE -O3)  # the oracle's numerics: full scans in the tests
target_include_directories(seamhead_accuracy PUBLIC support)
target_link_libraries(seamhead_accuracy PUBLIC seamhead_tools)
add_executable(accuracy_table tools/accuracy_table.cpp)
target_link_libraries(accuracy_table PRIVATE seamhead_accuracy)
add_executable(accuracy_tests tools/test_accuracy.cpp)
target_include_directories(accuracy_tests PRIVATE support)
target_link_libraries(accuracy_tests PRIVATE seamhead_accuracy GTest::gtest GTest::gtest_main)
target_compile_definitions(accuracy_tests PRIVATE ${SEAMHEAD_TEST_DEFS})
gtest_discover_tests(accuracy_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "system;accuracy" TIMEOUT 600)

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/hal/linux/CMakeLists.txt AND TARGET seamhead_hal_linux)
  add_subdirectory(hal/linux)
endif()

if(SEAMHEAD_BENCH)
  add_executable(bench_pipeline bench/bench_pipeline.cpp)
  target_link_libraries(bench_pipeline PRIVATE seamhead_tools)
  target_compile_options(bench_pipeline PRIVATE -O3)  # what it times is in the libraries, its own loops too
  target_compile_definitions(bench_pipeline PRIVATE SEAMHEAD_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config")
endif()

# --- Modbus TCP ADU framing and decoding tests (comms/test_modbus_adu.cpp) ---
target_sources(unit_tests PRIVATE comms/test_modbus_adu.cpp)
# --- end modbus_adu tests ---

# ---- CAN protocol and link (comms/can_protocol, comms/can_link; docs/can.md) ----------------------------
add_executable(can_unit_tests comms/test_can_protocol.cpp comms/test_can_link.cpp)
set_target_properties(can_unit_tests PROPERTIES UNITY_BUILD ON)
target_link_libraries(can_unit_tests PRIVATE seamhead_comms nlohmann_json::nlohmann_json GTest::gtest GTest::gtest_main)
target_compile_definitions(can_unit_tests PRIVATE SEAMHEAD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# SocketCan.* need a kernel with CAN: they run inside the VM (vm.can_service), which fails if they skip.
gtest_discover_tests(can_unit_tests DISCOVERY_TIMEOUT 60 TEST_FILTER "-SocketCan.*" PROPERTIES LABELS unit)
# The link allocates nothing after Open (its own binary: counting allocator; not under the sanitizers).
if(NOT SEAMHEAD_SANITIZE)
  add_executable(can_alloc_tests comms/test_can_link.cpp support/alloc_counter.cpp)
  target_include_directories(can_alloc_tests PRIVATE support)
  target_link_libraries(can_alloc_tests PRIVATE seamhead_comms GTest::gtest GTest::gtest_main)
  target_compile_definitions(can_alloc_tests PRIVATE SEAMHEAD_ALLOC_COUNTER)
  gtest_discover_tests(can_alloc_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS system)
endif()
# ---- end CAN ----------------------------------------------------------------------------------------------

# ---- vm.can_service: seamhead-head as a CAN service in QEMU (Debian's kernel, vcan) ---------------------
# tests/vm/check_can_service.py boots one VM (scripts/vm/vmtest, modules can can-raw can-dev vcan) running
# tests/vm/can_service.sh: the SocketCan.* gtests against the kernel, then the head with CAN control driven
# by can-utils' cansend; the candump -L log comes back on the console and is decoded on the host with
# tests/comms/dbc_decode.py against config/seamhead.dbc and result.json. Sanitizer builds are not booted.
if(NOT SEAMHEAD_SANITIZE AND TARGET seamhead-head)
  if(NOT SEAMHEAD_VM_DIR)
    set(SEAMHEAD_VM_DIR ${CMAKE_BINARY_DIR}/vm)
  endif()
  add_test(NAME vm.can_service
    COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tests/vm/check_can_service.py --build ${CMAKE_BINARY_DIR}
            --head $<TARGET_FILE:seamhead-head> --unit-tests $<TARGET_FILE:can_unit_tests>
            --vm-dir ${SEAMHEAD_VM_DIR} --vm-timeout 170)
  # PROCESSORS 2: it times the head's heartbeats inside an emulated (TCG) machine, whose vCPUs are host
  # threads; beside another heavy test on this 2-core host one stalled for 644 ms in a fresh-clone run
  # (the same build passed alone, 25 s). It takes both of ctest's slots, so it runs alone.
  set_tests_properties(vm.can_service PROPERTIES
    LABELS "system;vm" SKIP_RETURN_CODE 77 TIMEOUT 300 RESOURCE_LOCK seamhead_vm PROCESSORS 2)
endif()
# ---- end vm.can_service -----------------------------------------------------------------------------------

# ---- click-to-measure corners (algo/corner_measure) ---------------------------------------------------------
# Synthetic corners against cv::cornerSubPix, matching along rows, triangulation, refusals: unit tests.
target_sources(unit_tests PRIVATE algo/test_corner_measure.cpp)
# The simulated fixture's vertices clicked and measured through the recovered calibration (the same file
# with SEAMHEAD_CORNER_FIXTURE holds only that test).
add_executable(corner_measure_tests algo/test_corner_measure.cpp support/alloc_counter.cpp)
target_include_directories(corner_measure_tests PRIVATE support)
target_link_libraries(corner_measure_tests PRIVATE seamhead_target_sim seamhead_fw_config GTest::gtest GTest::gtest_main)
target_compile_definitions(corner_measure_tests PRIVATE ${SEAMHEAD_TEST_DEFS} SEAMHEAD_CORNER_FIXTURE)
gtest_discover_tests(corner_measure_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS system TIMEOUT 300
  FIXTURES_REQUIRED recovered_calibration
  ENVIRONMENT SEAMHEAD_RECOVERED_CALIB=${SEAMHEAD_RECOVERED_DIR}/calib.yaml)
# ---- end corner_measure -------------------------------------------------------------------------------------

# ---- the operator page's server (firmware/web) ---------------------------------------------------------------
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
add_executable(web_tests firmware/test_web.cpp)
target_include_directories(web_tests PRIVATE support)
target_link_libraries(web_tests PRIVATE seamhead_web seamhead_target_sim PkgConfig::HTTPLIB GTest::gtest GTest::gtest_main)
target_compile_definitions(web_tests PRIVATE ${SEAMHEAD_TEST_DEFS})
gtest_discover_tests(web_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS system TIMEOUT 120)
if(NOT SEAMHEAD_SANITIZE)
  add_executable(web_alloc_tests firmware/test_web.cpp support/alloc_counter.cpp)
  target_include_directories(web_alloc_tests PRIVATE support)
  target_link_libraries(web_alloc_tests PRIVATE seamhead_web seamhead_target_sim PkgConfig::HTTPLIB GTest::gtest GTest::gtest_main)
  target_compile_definitions(web_alloc_tests PRIVATE ${SEAMHEAD_TEST_DEFS} SEAMHEAD_ALLOC_COUNTER)
  gtest_discover_tests(web_alloc_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS system TIMEOUT 120)
endif()
# The page in a real browser: Debian's chromium (headless, WebGL on SwiftShader) driven through
# chromium-driver by python3-selenium, against seamhead-head on the simulated fixture. Exit 77 (skipped,
# with what is missing) without chromium, chromedriver or selenium.
add_test(NAME web.browser COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/web/test_browser.py
  --head $<TARGET_FILE:seamhead-head> --config ${CMAKE_CURRENT_SOURCE_DIR}/web/head-web.yaml
  --screenshot ${CMAKE_BINARY_DIR}/web-browser.png)
set_tests_properties(web.browser PROPERTIES LABELS system TIMEOUT 300 SKIP_RETURN_CODE 77)
# ---- end web ------------------------------------------------------------------------------------------------
