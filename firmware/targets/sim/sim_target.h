// Composition root of the simulated head: the simulator behind the HAL
// (cameras, projector, trigger line), a worker pool started once, and the
// scan engine on top. The same root serves `seamhead-head` with a simulated
// backend and the host command `seamhead scan --sim`.
#pragma once

#include <memory>

#include "algo/calibration.h"
#include "firmware/engine/scan_engine.h"
#include "firmware/engine/thread_pool.h"
#include "hal/clock.h"
#include "hal/sim/sim_head.h"

namespace seamhead::fw {

class SimTarget {
 public:
  explicit SimTarget(int threads = 0) : pool_(threads) {}
  // Traces the scene, uploads the patterns, configures and starts the
  // engine. `calib` defaults to the rig's true calibration when null.
  Status Configure(const sim::RigConfig& rig, const sim::Scene& scene, const ScanConfig& config,
                   const StereoCalibration* calib = nullptr);
  ScanEngine& engine() { return engine_; }
  const ScanEngine& engine() const { return engine_; }
  sim::SimHead& head() { return *head_; }
  const sim::SimHead& head() const { return *head_; }
  const ScanConfig& config() const { return config_; }
  Executor& executor() { return pool_; }

 private:
  std::unique_ptr<sim::SimHead> head_ = std::make_unique<sim::SimHead>();
  hal::SteadyClock clock_;
  ThreadPool pool_;  // workers for rendering, rectification and matching, started once
  ScanEngine engine_;
  ScanConfig config_;
};

}  // namespace seamhead::fw
