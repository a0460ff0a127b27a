# The Modbus TCP register map of the head: the one source of truth for clients.
# comms/modbus_map.cpp holds the same entries; tests/comms/test_modbus_map.cpp checks they are equal.
# Addresses are 0-based PDU addresses (holding register 4x(address+1)); FC 03 and 04 read the same map.
# count: values (a 3-vector of f32 has count 3, 6 registers); engineering value = raw * scale;
# repeat/stride: slots (primitives, path points of a page); min/max: range of written values (0/0: none).
# Document: docs/modbus.md.
map_version: 2
blocks:
  - {name: identity, first: 0, count: 16, live: true}
  - {name: status, first: 16, count: 32, live: true}
  - {name: command, first: 64, count: 32, live: true}
  - {name: config, first: 96, count: 16, live: true}
  - {name: result_header, first: 128, count: 16, live: false}
  - {name: depth, first: 144, count: 16, live: false}
  - {name: primitives, first: 160, count: 256, live: false}
  - {name: path_control, first: 416, count: 4, live: true}
  - {name: path_page, first: 420, count: 118, live: false}
registers:
  - {name: identity.vendor_id, address: 0, count: 1, type: u16, scale: 1, access: ro, block: identity, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "0x5348 (\"SH\")"}
  - {name: identity.product_id, address: 1, count: 1, type: u16, scale: 1, access: ro, block: identity, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "1: stereo seam head"}
  - {name: identity.firmware_version, address: 2, count: 1, type: u32, scale: 1, access: ro, block: identity, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "major << 16 | minor << 8 | patch"}
  - {name: identity.map_version, address: 4, count: 1, type: u16, scale: 1, access: ro, block: identity, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "version of this register map"}
  - {name: identity.primitive_slots, address: 5, count: 1, type: u16, scale: 1, access: ro, block: identity, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "primitive slots in the primitives block"}
  - {name: identity.points_per_page, address: 6, count: 1, type: u16, scale: 1, access: ro, block: identity, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "seam path points in one page"}
  - {name: identity.max_path_pages, address: 7, count: 1, type: u16, scale: 1, access: ro, block: identity, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "pages the path can have"}
  - {name: status.word, address: 16, count: 1, type: u16, scale: 1, access: ro, block: status, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "bits: 0 ready, 1 busy (capturing), 2 processing, 3 result ready, 4 fault, 5 exposure done (robot may move), 6 config pending, 7 Modbus holds control"}
  - {name: status.state, address: 17, count: 1, type: u16, scale: 1, access: ro, block: status, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "0 booting, 1 idle, 2 capturing, 3 processing, 4 fault, 5 result ready, 6 stopping"}
  - {name: status.error_code, address: 18, count: 1, type: u16, scale: 1, access: ro, block: status, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "firmware error code of the last fault, 0 none"}
  - {name: status.heartbeat, address: 19, count: 1, type: u16, scale: 1, access: ro, block: status, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "incremented by the firmware while it runs (wraps)"}
  - {name: status.fault_count, address: 20, count: 1, type: u16, scale: 1, access: ro, block: status, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "faults since start"}
  - {name: status.overwritten_results, address: 21, count: 1, type: u16, scale: 1, access: ro, block: status, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "results replaced before any client read their header"}
  - {name: status.command_source, address: 22, count: 1, type: u16, scale: 1, access: ro, block: status, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "who holds control: 0 none, 1 Modbus, 2 digital I/O, 3 host (local operator), 4 CAN"}
  - {name: status.last_command_seq, address: 23, count: 1, type: u16, scale: 1, access: ro, block: status, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "sequence number of the last accepted command"}
  - {name: status.last_command, address: 24, count: 1, type: u16, scale: 1, access: ro, block: status, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "code of the last accepted command"}
  - {name: status.job_id, address: 25, count: 1, type: u16, scale: 1, access: ro, block: status, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "id of the job the head runs (the firmware's; config.job_id is a request)"}
  - {name: status.word_order, address: 26, count: 1, type: u16, scale: 1, access: ro, block: status, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "active word order: 0 ABCD, 1 CDAB"}
  - {name: status.config_status, address: 27, count: 1, type: u16, scale: 1, access: ro, block: status, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "0 applied, 1 pending (staged, not committed), 2 last commit rejected"}
  - {name: status.config_error_address, address: 28, count: 1, type: u16, scale: 1, access: ro, block: status, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "address of the register a commit rejected, 0xFFFF none"}
  - {name: status.outcome_seq, address: 29, count: 1, type: u16, scale: 1, access: ro, block: status, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "sequence number of the last answered command (any source)"}
  - {name: status.scan_id, address: 30, count: 1, type: u32, scale: 1, access: ro, block: status, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "scan id of the published result"}
  - {name: status.outcome_code, address: 32, count: 1, type: u16, scale: 1, access: ro, block: status, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "code of the last answered command"}
  - {name: status.outcome_source, address: 33, count: 1, type: u16, scale: 1, access: ro, block: status, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "source of the last answered command: 1 Modbus, 2 digital I/O, 3 host, 4 CAN"}
  - {name: status.outcome_reason, address: 34, count: 1, type: u16, scale: 1, access: ro, block: status, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "0 accepted, else why refused: 1 busy, 2 not in control, 3 fault active, 4 no fault, 5 unknown job, 6 nothing to abort, 7 stopping, 8 bad argument, 9 previous command pending, 10 job failed"}
  - {name: status.outcome_count, address: 35, count: 1, type: u16, scale: 1, access: ro, block: status, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "answers given so far (wraps): a change means a new answer"}
  - {name: status.scans_completed, address: 36, count: 1, type: u32, scale: 1, access: ro, block: status, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "scans that published a result since start"}
  - {name: status.scans_failed, address: 38, count: 1, type: u16, scale: 1, access: ro, block: status, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "scans that ended in a fault since start"}
  - {name: status.scans_aborted, address: 39, count: 1, type: u16, scale: 1, access: ro, block: status, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "scans aborted by a command or SIGTERM since start"}
  - {name: status.watchdog_trips, address: 40, count: 1, type: u16, scale: 1, access: ro, block: status, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "stages that ran past their watchdog limit since start"}
  - {name: status.can_error_frames, address: 41, count: 1, type: u16, scale: 1, access: ro, block: status, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "CAN error frames seen since start"}
  - {name: status.can_bus_off, address: 42, count: 1, type: u16, scale: 1, access: ro, block: status, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "CAN bus-off events since start"}
  - {name: status.modbus_clients, address: 43, count: 1, type: u16, scale: 1, access: ro, block: status, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "Modbus TCP clients connected now"}
  - {name: status.modbus_refused, address: 44, count: 1, type: u16, scale: 1, access: ro, block: status, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "Modbus TCP connections refused since start (cap, allow-list)"}
  - {name: status.crc, address: 47, count: 1, type: u16, scale: 1, access: ro, block: status, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "CRC-16/MODBUS of registers 16..46"}
  - {name: command.code, address: 64, count: 1, type: u16, scale: 1, access: command, block: command, repeat: 1, stride: 0, min: 0, max: 4, unit: "",
     description: "0 none, 1 trigger, 2 abort, 3 acknowledge fault, 4 select job; acts when written"}
  - {name: command.seq, address: 65, count: 1, type: u16, scale: 1, access: rw, block: command, repeat: 1, stride: 0, min: 0, max: 65535, unit: "",
     description: "client's sequence number; a command with the last accepted number is a repeat, not run again"}
  - {name: command.arg, address: 66, count: 1, type: u16, scale: 1, access: rw, block: command, repeat: 1, stride: 0, min: 0, max: 999, unit: "",
     description: "job id of select job"}
  - {name: command.flange_position, address: 68, count: 3, type: f32, scale: 1, access: rw, block: command, repeat: 1, stride: 0, min: -10000, max: 10000, unit: "mm",
     description: "robot flange x, y, z at the trigger, base frame"}
  - {name: command.flange_orientation, address: 74, count: 4, type: f32, scale: 1, access: rw, block: command, repeat: 1, stride: 0, min: -1.001, max: 1.001, unit: "",
     description: "robot flange quaternion qw, qx, qy, qz at the trigger (unit)"}
  - {name: config.word_order, address: 96, count: 1, type: u16, scale: 1, access: rw, block: config, repeat: 1, stride: 0, min: 0, max: 1, unit: "",
     description: "32-bit values: 0 ABCD (high word first), 1 CDAB"}
  - {name: config.job_id, address: 97, count: 1, type: u16, scale: 1, access: rw, block: config, repeat: 1, stride: 0, min: 0, max: 999, unit: "",
     description: "job to run"}
  - {name: config.near_mm, address: 98, count: 1, type: f32, scale: 1, access: rw, block: config, repeat: 1, stride: 0, min: 50, max: 5000, unit: "mm",
     description: "working range near end"}
  - {name: config.far_mm, address: 100, count: 1, type: f32, scale: 1, access: rw, block: config, repeat: 1, stride: 0, min: 50, max: 5000, unit: "mm",
     description: "working range far end; at commit far - near >= 10"}
  - {name: config.commit, address: 102, count: 1, type: u16, scale: 1, access: command, block: config, repeat: 1, stride: 0, min: 0, max: 2, unit: "",
     description: "1 commit the staged configuration (all or nothing), 2 discard it"}
  - {name: result.scan_id, address: 128, count: 1, type: u32, scale: 1, access: ro, block: result_header, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "scan id"}
  - {name: result.status, address: 130, count: 1, type: u16, scale: 1, access: ro, block: result_header, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "0 none, 1 ok, 2 no seam, 3 failed"}
  - {name: result.flags, address: 131, count: 1, type: u16, scale: 1, access: ro, block: result_header, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "bits: 0 fit-up checked, 1 fit-up go, 2 path truncated, 3 primitives truncated"}
  - {name: result.valid_points, address: 132, count: 1, type: u32, scale: 1, access: ro, block: result_header, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "points in the cloud"}
  - {name: result.primitive_count, address: 134, count: 1, type: u16, scale: 1, access: ro, block: result_header, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "primitives found (slots hold the first 8)"}
  - {name: result.seam_count, address: 135, count: 1, type: u16, scale: 1, access: ro, block: result_header, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "seams found"}
  - {name: result.path_point_count, address: 136, count: 1, type: u16, scale: 1, access: ro, block: result_header, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "path points published, all seams"}
  - {name: result.path_page_count, address: 137, count: 1, type: u16, scale: 1, access: ro, block: result_header, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "pages of path points"}
  - {name: result.total_ms, address: 138, count: 1, type: u16, scale: 1, access: ro, block: result_header, repeat: 1, stride: 0, min: 0, max: 0, unit: "ms",
     description: "scan time, saturated at 65535"}
  - {name: result.crc, address: 143, count: 1, type: u16, scale: 1, access: ro, block: result_header, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "CRC-16/MODBUS of registers 128..142"}
  - {name: depth.scan_id, address: 144, count: 1, type: u32, scale: 1, access: ro, block: depth, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "scan id"}
  - {name: depth.min_mm, address: 146, count: 1, type: f32, scale: 1, access: ro, block: depth, repeat: 1, stride: 0, min: 0, max: 0, unit: "mm",
     description: "nearest valid depth"}
  - {name: depth.max_mm, address: 148, count: 1, type: f32, scale: 1, access: ro, block: depth, repeat: 1, stride: 0, min: 0, max: 0, unit: "mm",
     description: "farthest valid depth"}
  - {name: depth.mean_mm, address: 150, count: 1, type: f32, scale: 1, access: ro, block: depth, repeat: 1, stride: 0, min: 0, max: 0, unit: "mm",
     description: "mean valid depth"}
  - {name: depth.valid_fraction, address: 152, count: 1, type: u16, scale: 0.0001, access: ro, block: depth, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "share of pixels with a depth, 0..10000 = 0..1"}
  - {name: depth.crc, address: 159, count: 1, type: u16, scale: 1, access: ro, block: depth, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "CRC-16/MODBUS of registers 144..158"}
  - {name: primitive.scan_id, address: 160, count: 1, type: u32, scale: 1, access: ro, block: primitives, repeat: 8, stride: 32, min: 0, max: 0, unit: "",
     description: "scan id"}
  - {name: primitive.slot, address: 162, count: 1, type: u16, scale: 1, access: ro, block: primitives, repeat: 8, stride: 32, min: 0, max: 0, unit: "",
     description: "slot index 0..7"}
  - {name: primitive.type, address: 163, count: 1, type: u16, scale: 1, access: ro, block: primitives, repeat: 8, stride: 32, min: 0, max: 0, unit: "",
     description: "0 none, 1 plane, 2 cylinder, 3 quadric"}
  - {name: primitive.inliers, address: 164, count: 1, type: u32, scale: 1, access: ro, block: primitives, repeat: 8, stride: 32, min: 0, max: 0, unit: "",
     description: "inlier points"}
  - {name: primitive.rms_mm, address: 166, count: 1, type: f32, scale: 1, access: ro, block: primitives, repeat: 8, stride: 32, min: 0, max: 0, unit: "mm",
     description: "distance rms of the inliers"}
  - {name: primitive.params, address: 168, count: 10, type: f32, scale: 1, access: ro, block: primitives, repeat: 8, stride: 32, min: 0, max: 0, unit: "mm",
     description: "plane: normal xyz, point xyz, extent length, width; cylinder: axis dir xyz, axis point xyz, radius, length; quadric: q0..q9"}
  - {name: primitive.region, address: 188, count: 1, type: i16, scale: 1, access: ro, block: primitives, repeat: 8, stride: 32, min: 0, max: 0, unit: "",
     description: "region label, -1 none"}
  - {name: primitive.crc, address: 191, count: 1, type: u16, scale: 1, access: ro, block: primitives, repeat: 8, stride: 32, min: 0, max: 0, unit: "",
     description: "CRC-16/MODBUS of the slot's registers 0..30"}
  - {name: path.page_index, address: 416, count: 1, type: u16, scale: 1, access: rw, block: path_control, repeat: 1, stride: 0, min: 0, max: 292, unit: "",
     description: "page shown in the path page block (written by the client)"}
  - {name: page.scan_id, address: 420, count: 1, type: u32, scale: 1, access: ro, block: path_page, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "scan id"}
  - {name: page.index, address: 422, count: 1, type: u16, scale: 1, access: ro, block: path_page, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "index of this page"}
  - {name: page.points, address: 423, count: 1, type: u16, scale: 1, access: ro, block: path_page, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "points in this page, 0..7"}
  - {name: page.first_point, address: 424, count: 1, type: u16, scale: 1, access: ro, block: path_page, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "index of its first point in the whole path"}
  - {name: point.position, address: 425, count: 3, type: f32, scale: 1, access: ro, block: path_page, repeat: 7, stride: 16, min: 0, max: 0, unit: "mm",
     description: "x, y, z, robot base frame"}
  - {name: point.tangent, address: 431, count: 3, type: i16, scale: 0.0001, access: ro, block: path_page, repeat: 7, stride: 16, min: 0, max: 0, unit: "",
     description: "unit tangent along the path"}
  - {name: point.normal, address: 434, count: 3, type: i16, scale: 0.0001, access: ro, block: path_page, repeat: 7, stride: 16, min: 0, max: 0, unit: "",
     description: "mean of the two surface normals, toward the head; 0 unknown"}
  - {name: point.gap_mm, address: 437, count: 1, type: i16, scale: 0.01, access: ro, block: path_page, repeat: 7, stride: 16, min: 0, max: 0, unit: "mm",
     description: "gap width, -32768 not measured"}
  - {name: point.mismatch_mm, address: 438, count: 1, type: i16, scale: 0.01, access: ro, block: path_page, repeat: 7, stride: 16, min: 0, max: 0, unit: "mm",
     description: "height step a to b, -32768 not measured"}
  - {name: point.quality, address: 439, count: 1, type: u16, scale: 0.0001, access: ro, block: path_page, repeat: 7, stride: 16, min: 0, max: 0, unit: "",
     description: "0..10000 = 0..1"}
  - {name: point.seam, address: 440, count: 1, type: u16, scale: 1, access: ro, block: path_page, repeat: 7, stride: 16, min: 0, max: 0, unit: "",
     description: "low byte: seam index, high byte: seam type (0 butt, 1 fillet, 2 lap, 3 saddle)"}
  - {name: page.crc, address: 537, count: 1, type: u16, scale: 1, access: ro, block: path_page, repeat: 1, stride: 0, min: 0, max: 0, unit: "",
     description: "CRC-16/MODBUS of the page's registers 420..536"}
