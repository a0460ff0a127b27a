# Interfaces (camera, projector, digital lines, clock): the core only.
add_library(seamhead_hal STATIC clock.cpp illumination.cpp)
target_link_libraries(seamhead_hal PUBLIC seamhead_core)

# Backends, siblings behind the interfaces.
add_library(seamhead_hal_null INTERFACE)   # hal/null: devices that are not there
target_link_libraries(seamhead_hal_null INTERFACE seamhead_hal)

add_library(seamhead_hal_mock INTERFACE)   # hal/mock: test doubles with an event log
target_link_libraries(seamhead_hal_mock INTERFACE seamhead_hal)

add_library(seamhead_hal_replay STATIC replay/replay_head.cpp)  # hal/replay: recorded captures
target_link_libraries(seamhead_hal_replay PUBLIC seamhead_hal)

# hal/sim: the simulated head renders with the camera and pattern models of algo/.
add_library(seamhead_hal_sim STATIC sim/scene.cpp sim/sim_head.cpp sim/sim_trace.cpp sim/rig.cpp)
target_link_libraries(seamhead_hal_sim PUBLIC seamhead_hal seamhead_algo)

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/linux/CMakeLists.txt)
  add_subdirectory(linux)  # hal/linux: V4L2 cameras, libgpiod lines
endif()
