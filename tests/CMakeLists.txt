# Tests mirror the source folders: algo/, hal/, firmware/, tools/.
find_package(GTest REQUIRED)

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
  hal/test_hal_sim.cpp
  hal/test_replay_head.cpp
  hal/test_null.cpp
  firmware/test_scan_engine.cpp
  firmware/test_config.cpp
  firmware/test_thread_pool.cpp
  tools/test_registration.cpp)
target_include_directories(unit_tests PRIVATE support)
target_link_libraries(unit_tests PRIVATE seamhead_tools seamhead_hal_mock seamhead_hal_null GTest::gtest GTest::gtest_main)
target_compile_definitions(unit_tests PRIVATE ${SEAMHEAD_TEST_DEFS})
gtest_discover_tests(unit_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)

# The allocation test replaces global operator new/malloc: its own binary.
add_executable(alloc_tests firmware/test_no_alloc.cpp support/alloc_counter.cpp)
target_include_directories(alloc_tests PRIVATE support)
target_link_libraries(alloc_tests PRIVATE seamhead_tools GTest::gtest)
target_compile_definitions(alloc_tests PRIVATE ${SEAMHEAD_TEST_DEFS})
add_test(NAME alloc.scan_path_allocates_nothing COMMAND alloc_tests)
set_tests_properties(alloc.scan_path_allocates_nothing PROPERTIES LABELS "system")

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
target_link_libraries(calibration_tests PRIVATE seamhead_tools GTest::gtest GTest::gtest_main)
target_compile_definitions(calibration_tests PRIVATE ${SEAMHEAD_TEST_DEFS})
gtest_discover_tests(calibration_tests PROPERTIES LABELS system TIMEOUT 600 DISCOVERY_TIMEOUT 60)

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/hal/linux/CMakeLists.txt AND TARGET seamhead_hal_linux)
  add_subdirectory(hal/linux)
endif()

if(SEAMHEAD_BENCH)
  add_executable(bench_pipeline bench/bench_pipeline.cpp)
  target_link_libraries(bench_pipeline PRIVATE seamhead_tools)
  target_compile_definitions(bench_pipeline PRIVATE SEAMHEAD_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config")
endif()
