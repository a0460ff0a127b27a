# Controller protocols (Modbus TCP, CAN): protocol logic as pure code, the
# libmodbus / SocketCAN transports thin. Built so far: the Modbus register
# map, its encoding, request checks and the double-buffered result image
# (modbus_map); the transports come with issue 9.
add_library(seamhead_comms STATIC modbus_map.cpp)
target_link_libraries(seamhead_comms PUBLIC seamhead_core Threads::Threads)
