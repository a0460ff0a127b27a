find_package(GTest REQUIRED)

set(SEAMHEAD_TEST_DEFS SEAMHEAD_SOURCE_DIR="${CMAKE_SOURCE_DIR}" SEAMHEAD_BIN="$<TARGET_FILE:seamhead>")

# Unit tests: fast, also run under ASan/UBSan.
add_executable(unit_tests
  test_status.cpp
  test_patterns.cpp
  test_rectify.cpp
  test_sssd.cpp
  test_config.cpp
  test_hal_sim.cpp
  test_registration.cpp
  test_scan_engine.cpp)
target_link_libraries(unit_tests PRIVATE seamhead_fw GTest::gtest GTest::gtest_main)
target_compile_definitions(unit_tests PRIVATE ${SEAMHEAD_TEST_DEFS})
gtest_discover_tests(unit_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)

# The allocation test replaces global operator new/malloc: its own binary.
add_executable(alloc_tests test_no_alloc.cpp alloc_counter.cpp)
target_link_libraries(alloc_tests PRIVATE seamhead_fw GTest::gtest)
target_compile_definitions(alloc_tests PRIVATE ${SEAMHEAD_TEST_DEFS})
add_test(NAME alloc.scan_path_allocates_nothing COMMAND alloc_tests)
set_tests_properties(alloc.scan_path_allocates_nothing PROPERTIES LABELS "system")

# End-to-end: the CLI on simulated scenes, replay, bad inputs.
add_executable(e2e_tests test_e2e.cpp)
target_link_libraries(e2e_tests PRIVATE seamhead_fw GTest::gtest GTest::gtest_main)
target_compile_definitions(e2e_tests PRIVATE ${SEAMHEAD_TEST_DEFS})
add_dependencies(e2e_tests seamhead)
gtest_discover_tests(e2e_tests PROPERTIES LABELS system DISCOVERY_TIMEOUT 60)

# Calibration on real photos and the simulated calibrate -> register chain.
add_executable(calibration_tests test_calibration.cpp)
target_link_libraries(calibration_tests PRIVATE seamhead_fw GTest::gtest GTest::gtest_main)
target_compile_definitions(calibration_tests PRIVATE ${SEAMHEAD_TEST_DEFS})
gtest_discover_tests(calibration_tests PROPERTIES LABELS system TIMEOUT 600 DISCOVERY_TIMEOUT 60)

if(SEAMHEAD_BENCH)
  add_executable(bench_pipeline bench/bench_pipeline.cpp)
  target_link_libraries(bench_pipeline PRIVATE seamhead_fw)
  target_compile_definitions(bench_pipeline PRIVATE SEAMHEAD_CONFIG_DIR="${CMAKE_SOURCE_DIR}/config")
endif()
