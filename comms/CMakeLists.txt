# Controller protocols (Modbus TCP, CAN): protocol logic as pure code, the
# libmodbus / SocketCAN transports thin. seamhead_comms: the shared head
# vocabulary (head_link), the Modbus register map (modbus_map), ADU decoding
# (modbus_adu), the CAN frames and the SocketCAN link (can_protocol,
# can_link: kernel headers only). seamhead_modbus_tcp: the libmodbus transport.
add_library(seamhead_comms STATIC head_link.cpp modbus_map.cpp)
target_link_libraries(seamhead_comms PUBLIC seamhead_core Threads::Threads)

find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBMODBUS REQUIRED IMPORTED_TARGET libmodbus)
add_library(seamhead_modbus_tcp STATIC modbus_tcp.cpp)
target_link_libraries(seamhead_modbus_tcp PUBLIC seamhead_comms PkgConfig::LIBMODBUS)

# --- Modbus TCP ADU framing and request decoding (modbus_adu) ---
target_sources(seamhead_comms PRIVATE modbus_adu.cpp)
# --- end modbus_adu ---

# ---- CAN (SocketCAN) protocol and link: docs/can.md -------------------------------------------------
target_sources(seamhead_comms PRIVATE can_protocol.cpp can_link.cpp)
# ---- end CAN ----------------------------------------------------------------------------------------
