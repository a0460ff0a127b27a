// Composition root for replay (host): a recorded capture directory behind
// the HAL and the same scan engine and pipeline as on the head.
#pragma once

#include <memory>
#include <string>

#include "firmware/engine/scan_engine.h"
#include "firmware/engine/thread_pool.h"
#include "hal/replay/replay_head.h"

namespace seamhead::tools {

class ReplayTarget {
 public:
  // Reads dir/calib.yaml, dir/capture.yaml and every frame; `config` supplies
  // matcher settings (its working range yields to the capture's, if any).
  Status Configure(const std::string& dir, const fw::ScanConfig& config);
  fw::ScanEngine& engine() { return engine_; }
  const fw::ScanConfig& config() const { return config_; }

 private:
  std::unique_ptr<replay::ReplayHead> head_ = std::make_unique<replay::ReplayHead>();
  hal::SteadyClock clock_;
  fw::ThreadPool pool_;  // workers for rectification and matching, started once
  fw::ScanEngine engine_;
  fw::ScanConfig config_;
};

}  // namespace seamhead::tools
