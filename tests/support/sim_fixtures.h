// The simulated head's files as tests use them: the default rig at a quarter of the resolution (same
// optics and noise, fast to trace) and the reference scenes by name.
#pragma once

#include <gtest/gtest.h>

#include <string>

#include "firmware/targets/sim/sim_files.h"

namespace seamhead::test {

inline sim::RigConfig QuarterRig() {
  auto rig = fw::LoadRig(std::string(SEAMHEAD_SOURCE_DIR) + "/config/rig.yaml");
  EXPECT_TRUE(rig.ok()) << rig.status().message();
  if (!rig.ok()) return {};
  for (CameraModel* c : {&rig->left, &rig->right}) {
    c->width /= 4;
    c->height /= 4;
    c->fx /= 4;
    c->fy /= 4;
    c->cx = (c->cx + 0.5) / 4 - 0.5;
    c->cy = (c->cy + 0.5) / 4 - 0.5;
  }
  return *rig;
}

// config/scenes/<name>.yaml; an empty scene (and a test failure) when it does not load.
inline sim::Scene ReferenceScene(const char* name) {
  auto s = fw::LoadScene(std::string(SEAMHEAD_SOURCE_DIR) + "/config/scenes/" + name + ".yaml");
  EXPECT_TRUE(s.ok()) << name << ": " << s.status().message();
  return s.ok() ? *s : sim::Scene();
}

}  // namespace seamhead::test
