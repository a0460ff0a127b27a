// The result of a scan as the controller links publish it (comms::ResultData), filled from the scan
// report and the engine's buffers. No allocation.
#pragma once

#include "comms/head_link.h"
#include "firmware/engine/scan_engine.h"

namespace seamhead::fw {

void FillResultData(const ScanReport& report, const ScanEngine& engine, comms::ResultData* out);

}  // namespace seamhead::fw
