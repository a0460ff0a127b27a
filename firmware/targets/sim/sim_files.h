// Files of the simulated head: the rig (optics, true lenses, poses,
// radiometry, defocus) and the scene (planes, boxes, cylinders, gaps, the true
// weld seams, environment light, interreflection). Formats: docs/config.md.
#pragma once

#include <string>

#include "algo/core/status.h"
#include "hal/sim/rig.h"
#include "hal/sim/scene.h"

namespace seamhead::fw {

Result<sim::RigConfig> LoadRig(const std::string& path);
Result<sim::Scene> LoadScene(const std::string& path);

}  // namespace seamhead::fw
