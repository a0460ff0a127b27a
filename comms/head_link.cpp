#include "comms/head_link.h"

namespace seamhead::comms {

const char* HeadStateName(HeadState s) {
  switch (s) {
    case HeadState::kBooting: return "booting";
    case HeadState::kIdle: return "idle";
    case HeadState::kCapturing: return "capturing";
    case HeadState::kProcessing: return "processing";
    case HeadState::kFault: return "fault";
    case HeadState::kResultReady: return "result ready";
    case HeadState::kStopping: return "stopping";
  }
  return "unknown state";
}

const char* CommandSourceName(CommandSource s) {
  switch (s) {
    case CommandSource::kNone: return "none";
    case CommandSource::kModbus: return "Modbus";
    case CommandSource::kDigitalIo: return "digital I/O";
    case CommandSource::kHost: return "local operator";
    case CommandSource::kCan: return "CAN";
  }
  return "unknown source";
}

const char* CommandCodeName(CommandCode c) {
  switch (c) {
    case CommandCode::kNone: return "none";
    case CommandCode::kTrigger: return "trigger";
    case CommandCode::kAbort: return "abort";
    case CommandCode::kAckFault: return "acknowledge fault";
    case CommandCode::kSelectJob: return "select job";
  }
  return "unknown command";
}

const char* RefusalName(Refusal r) {
  switch (r) {
    case Refusal::kNone: return "accepted";
    case Refusal::kBusy: return "busy: a scan is in progress";
    case Refusal::kNotInControl: return "another source holds control";
    case Refusal::kFaultActive: return "a fault waits for its acknowledgement";
    case Refusal::kNoFault: return "no fault to acknowledge";
    case Refusal::kUnknownJob: return "no job with that id";
    case Refusal::kNothingToAbort: return "no scan to abort";
    case Refusal::kStopping: return "the service is stopping";
    case Refusal::kBadArgument: return "malformed command";
    case Refusal::kPending: return "the previous command is not taken yet";
    case Refusal::kJobFailed: return "the job's settings failed to configure";
  }
  return "unknown refusal";
}

const char* FaultCodeName(FaultCode f) {
  switch (f) {
    case FaultCode::kNone: return "none";
    case FaultCode::kCameraTimeout: return "camera timeout";
    case FaultCode::kCameraData: return "camera data";
    case FaultCode::kProjector: return "projector";
    case FaultCode::kProcessing: return "processing";
    case FaultCode::kWatchdog: return "watchdog";
    case FaultCode::kConfiguration: return "configuration";
    case FaultCode::kInternal: return "internal";
  }
  return "unknown fault";
}

}  // namespace seamhead::comms
