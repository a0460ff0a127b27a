// The devices of one sensor head, as a composition root hands them to the
// scan engine: references to backends it owns. Which backend stands behind
// each (simulated, replayed, Linux, null, mock) is the root's choice.
#pragma once

#include "hal/camera.h"
#include "hal/clock.h"
#include "hal/digital_io.h"
#include "hal/projector.h"

namespace seamhead::hal {

struct Devices {
  StereoCamera* camera = nullptr;
  Projector* projector = nullptr;
  DigitalOut* camera_trigger = nullptr;
  DigitalIn* scan_request = nullptr;  // optional: the robot's scan-request input
  Clock* clock = nullptr;
  // The cameras run free (no trigger line): frames come at their own rate,
  // not one per pulse, so the engine takes the next frame after each
  // selection and accepts sequence gaps (counted), not only +1 steps.
  bool free_running = false;
};

}  // namespace seamhead::hal
