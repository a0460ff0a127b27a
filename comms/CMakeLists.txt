# Controller protocols (Modbus TCP, CAN): protocol logic as pure code, the
# libmodbus / SocketCAN transports thin. Nothing is built here yet; the
# target exists so the firmware's dependency on it is already in place.
add_library(seamhead_comms INTERFACE)
target_link_libraries(seamhead_comms INTERFACE seamhead_core)
