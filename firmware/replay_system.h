// Composition root for replay: a recorded capture directory behind the HAL
// and the same scan engine as on the head.
#pragma once

#include <memory>
#include <string>

#include "firmware/config_files.h"
#include "firmware/scan_engine.h"
#include "firmware/thread_pool.h"
#include "hal/replay/replay_head.h"

namespace seamhead::fw {

class ReplaySystem {
 public:
  // Reads dir/calib.yaml, dir/capture.yaml and every frame; `config` supplies
  // matcher settings (its working range yields to the capture's, if any).
  Status Configure(const std::string& dir, const ScanConfig& config);
  ScanEngine& engine() { return engine_; }
  const ScanConfig& config() const { return config_; }

 private:
  std::unique_ptr<replay::ReplayHead> head_ = std::make_unique<replay::ReplayHead>();
  ThreadPool pool_;  // workers for rectification and matching, started once
  ScanEngine engine_;
  ScanConfig config_;
};

}  // namespace seamhead::fw
