// The vocabulary the head shares with every controller link (Modbus TCP, CAN, a digital input line, a
// local operator): the state machine's states, the commands and their refusals, the status the firmware
// reports, fault codes, and the result of one scan as plain fixed-capacity data. No behaviour, no heap.
// The Modbus register map (docs/modbus.md) and the CAN frames (docs/can.md) encode these values.
#pragma once

#include <array>
#include <cstdint>

namespace seamhead::comms {

// Capacities of a published result.
inline constexpr int kMaxPrimitiveSlots = 8;
inline constexpr int kPrimitiveParams = 10;
inline constexpr int kMaxPathPoints = 2048;

// ---------------------------------------------------------------------------------------------------
// State machine, commands, refusals, faults.

enum class HeadState : std::uint16_t {
  kBooting = 0,      // configuring; no command accepted yet
  kIdle = 1,         // ready, no result published since start or since the last job change
  kCapturing = 2,    // frames being exposed (busy)
  kProcessing = 3,   // all frames in (exposure done), the pipeline runs (busy)
  kFault = 4,        // a scan or stage failed; kept with its fault code until acknowledged
  kResultReady = 5,  // ready, the last scan's result is published
  kStopping = 6,     // SIGTERM: finishing or aborting the scan in progress
};
const char* HeadStateName(HeadState s);

// Who sent a command, and who holds control (exactly one source, configured).
enum class CommandSource : std::uint16_t { kNone = 0, kModbus = 1, kDigitalIo = 2, kHost = 3, kCan = 4 };
const char* CommandSourceName(CommandSource s);

enum class CommandCode : std::uint16_t { kNone = 0, kTrigger = 1, kAbort = 2, kAckFault = 3, kSelectJob = 4 };
const char* CommandCodeName(CommandCode c);

// Why a command was refused (0: accepted).
enum class Refusal : std::uint16_t {
  kNone = 0,
  kBusy = 1,             // a scan is in progress (trigger, select job)
  kNotInControl = 2,     // another command source holds control
  kFaultActive = 3,      // a fault waits for its acknowledgement (trigger, select job)
  kNoFault = 4,          // acknowledge without a fault
  kUnknownJob = 5,       // select job: no job with that id
  kNothingToAbort = 6,   // abort while no scan runs
  kStopping = 7,         // the service is shutting down
  kBadArgument = 8,      // a malformed command (unknown code, bad pose)
  kPending = 9,          // the previous command of this source was not taken yet
  kJobFailed = 10,       // select job: the job's settings did not configure (see the log)
};
const char* RefusalName(Refusal r);

// Fault codes (status error code). Kept until acknowledged.
enum class FaultCode : std::uint16_t {
  kNone = 0,
  kCameraTimeout = 1,   // a camera delivered no frame in time (stalled, unplugged)
  kCameraData = 2,      // a frame arrived damaged or of the wrong size
  kProjector = 3,       // the projector did not confirm a pattern
  kProcessing = 4,      // a pipeline stage failed
  kWatchdog = 5,        // a stage ran past its watchdog limit
  kConfiguration = 6,   // a job's settings failed to configure the head
  kInternal = 7,        // an invariant did not hold (a bug)
};
const char* FaultCodeName(FaultCode f);

// The answer to the last command of any source.
struct CommandOutcome {
  std::uint16_t seq = 0;
  CommandCode code = CommandCode::kNone;
  CommandSource source = CommandSource::kNone;
  Refusal reason = Refusal::kNone;
  std::uint16_t count = 0;  // answers given so far (wraps); a change means a new answer
};

struct Command {
  CommandCode code = CommandCode::kNone;
  std::uint16_t seq = 0, arg = 0;
  float flange_pose[7] = {0, 0, 0, 1, 0, 0, 0};  // x, y, z mm; qw, qx, qy, qz (trigger)
  bool has_pose = false;                           // false: the configured robot pose is used
  float near_mm = 0, far_mm = 0;  // select job: working range instead of the job's own (0: the job's)
};

// What the firmware reports to every link.
struct HeadStatus {
  HeadState state = HeadState::kBooting;
  bool ready = false, exposure_done = false, fault = false;
  std::uint16_t error_code = 0;  // FaultCode
  std::uint16_t heartbeat = 0;   // incremented while the service runs
  std::uint16_t fault_count = 0;
  CommandSource command_source = CommandSource::kModbus;
  std::uint16_t job_id = 0;
  std::uint32_t scans_completed = 0;
  std::uint16_t scans_failed = 0, scans_aborted = 0, watchdog_trips = 0;
  CommandOutcome outcome;  // the last command answered by the firmware
  // Link health, filled by the service from the links' counters.
  std::uint16_t can_error_frames = 0, can_bus_off = 0;
  std::uint16_t modbus_clients = 0, modbus_refused = 0;
};

// ---------------------------------------------------------------------------------------------------
// The result of one scan as the firmware fills it from the scan report (plain data, fixed capacity).

enum class ResultStatus : std::uint16_t { kNone = 0, kOk = 1, kNoSeam = 2, kFailed = 3 };
enum class PrimitiveType : std::uint16_t { kNone = 0, kPlane = 1, kCylinder = 2, kQuadric = 3 };

struct PrimitiveData {
  PrimitiveType type = PrimitiveType::kNone;
  std::int16_t region = -1;
  std::uint32_t inliers = 0;
  float rms_mm = 0;
  // plane: normal xyz, point xyz, extent length, width; cylinder: axis dir xyz, axis point xyz, radius,
  // length; quadric: q0..q9 (docs/result.md).
  std::array<float, kPrimitiveParams> params{};
};

struct PathPointData {
  float x_mm = 0, y_mm = 0, z_mm = 0;
  float tangent[3] = {1, 0, 0};
  float normal[3] = {0, 0, 0};  // mean of the two surface normals, unit; 0 when unknown
  float gap_mm = __builtin_nanf(""), mismatch_mm = __builtin_nanf("");  // NaN: not measured
  float quality = 0;  // [0, 1]
  std::uint8_t seam = 0, seam_type = 0;  // index of the seam, SeamType
};

struct ResultData {
  std::uint32_t scan_id = 0;
  ResultStatus status = ResultStatus::kNone;
  bool fit_up_checked = false, fit_up_go = false;
  std::uint32_t valid_points = 0;
  double total_ms = 0;
  float depth_min_mm = 0, depth_max_mm = 0, depth_mean_mm = 0, valid_fraction = 0;
  int seam_count = 0;
  int primitive_count = 0;  // all the scan found; the first kMaxPrimitiveSlots are published
  std::array<PrimitiveData, kMaxPrimitiveSlots> primitives{};
  int path_point_count = 0;  // all the scan found; the first kMaxPathPoints are published
  std::array<PathPointData, kMaxPathPoints> points{};
};

}  // namespace seamhead::comms
