// The head as a long-running service: the state machine (booting, idle, capturing, processing, result
// ready, fault, stopping) between the controller links and the scan engine.
//
// Two threads. The control thread ticks every few milliseconds: it takes the commands the links
// received, decides on each at once (accepted, or refused with a reason: busy, not in control, fault
// active, ...), answers the link, keeps the heartbeat, watches the scan thread (a stage that runs past
// the watchdog limit is a fault) and pushes the status to every link. The scan thread waits for an
// accepted trigger or job change and runs it: the engine's scan (exposure done is reported as soon as
// the last frame is in), then the result to every link. Exactly one command source holds control
// (configured); commands from the others are refused with kNotInControl.
//
// After Start() the scan path allocates nothing: the result is filled into a buffer made at Start().
// A job change configures the engine again (allocates: configuration time, the head is busy meanwhile).
#pragma once

#include <array>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <thread>
#include <vector>

#include "comms/head_link.h"
#include "firmware/engine/scan_config.h"
#include "firmware/engine/scan_engine.h"

namespace seamhead::fw {

// What the service runs scans on: a composition root that can be configured for a job's settings.
class ScanTarget {
 public:
  virtual ~ScanTarget() = default;
  // Configures the engine for `scan` (allocates); the engine keeps its buffers until the next call.
  virtual Status Configure(const ScanConfig& scan) = 0;
  virtual ScanEngine& engine() = 0;
};

// A controller link: Modbus TCP, CAN, a digital input line, a local operator. Called from the control
// thread (TakeCommand, Answer, SetStatus) and the scan thread (Publish); implementations are thread-safe
// and do not allocate.
class ControllerLink {
 public:
  virtual ~ControllerLink() = default;
  virtual comms::CommandSource source() const = 0;
  virtual const char* name() const = 0;
  virtual bool TakeCommand(comms::Command* command) = 0;
  // The answer to a command this link delivered (also in the status every link gets).
  virtual void Answer(const comms::CommandOutcome& outcome) = 0;
  virtual void SetStatus(const comms::HeadStatus& status) = 0;
  virtual void Publish(const comms::ResultData& result) = 0;
  // The finished scan with everything the engine measured, on the scan thread just before Publish, for
  // a link that shows more than the result registers (the operator page). Must not allocate or block;
  // the engine's buffers are valid only during the call.
  virtual void PublishScan(const ScanReport& report, const ScanEngine& engine) {
    (void)report;
    (void)engine;
  }
  // Adds the link's health counters to the status (CAN errors, Modbus clients).
  virtual void AddCounters(comms::HeadStatus* status) const { (void)status; }
};

struct Job {
  std::uint16_t id = 0;
  std::string name;
  ScanConfig scan;
};

struct ServiceConfig {
  comms::CommandSource control = comms::CommandSource::kModbus;  // the one source that holds control
  int tick_ms = 5;              // control thread period
  int heartbeat_ms = 100;       // heartbeat counter period
  int watchdog_ms = 20000;      // a stage (capture, match, ...) running longer trips the watchdog
  bool abort_on_stop = false;   // SIGTERM: abort the scan in progress (true) or let it finish
  int stop_timeout_ms = 10000;  // ... for at most this long, then abort it
  bool flange_mounted = false;  // the head rides on the robot: a trigger's flange pose moves the results
};

// Called on the scan thread before a result is published (diagnostic result files); may allocate.
using ResultHook = std::function<void(const ScanReport& report, const ScanEngine& engine)>;

class HeadService {
 public:
  HeadService(ScanTarget& target, const ServiceConfig& config, std::vector<Job> jobs);
  ~HeadService();
  HeadService(const HeadService&) = delete;
  HeadService& operator=(const HeadService&) = delete;

  // Adds a link (at most kMaxLinks), before or after Start.
  static constexpr int kMaxLinks = 8;
  Status AddLink(ControllerLink* link);
  void SetResultHook(ResultHook hook) { hook_ = std::move(hook); }
  // Configures the first job (or `job_id`), then starts both threads. Errors name the job.
  Status Start(std::uint16_t job_id);
  // Stops: finishes or aborts the scan in progress (ServiceConfig), joins the threads. Idempotent.
  void Stop();

  // A command from the local operator (source kHost) or a test; answered at once.
  comms::CommandOutcome Submit(comms::CommandSource source, const comms::Command& command);
  comms::HeadStatus status() const;
  const ServiceConfig& config() const { return config_; }
  // Whether systemd's watchdog may be fed: false once a stage hung past twice the watchdog limit.
  bool healthy() const { return healthy_.load(); }

 private:
  enum class Work { kNone, kScan, kJob };
  void ControlLoop();
  void ScanLoop();
  void RunScan();
  void RunJob();
  comms::CommandOutcome DecideLocked(comms::CommandSource source, const comms::Command& c);
  void FaultLocked(comms::FaultCode code);
  void PushStatus();
  static void OnProgress(void* self, const char* stage, double ms);
  const Job* FindJob(std::uint16_t id) const;
  std::span<ControllerLink* const> Links() const {
    return {links_.data(), static_cast<std::size_t>(link_count_.load(std::memory_order_acquire))};
  }

  ScanTarget& target_;
  ServiceConfig config_;
  std::vector<Job> jobs_;
  std::array<ControllerLink*, kMaxLinks> links_{};
  std::atomic<int> link_count_{0};
  std::mutex links_mu_;  // AddLink
  ResultHook hook_;
  std::unique_ptr<comms::ResultData> result_;

  mutable std::mutex mu_;  // everything below, except the atomics
  std::condition_variable work_cv_;
  comms::HeadStatus status_;
  Work work_ = Work::kNone;
  comms::Command work_command_;
  bool has_result_ = false;
  bool stopping_ = false, stop_threads_ = false;

  std::atomic<bool> cancel_{false};
  std::atomic<bool> scanning_{false};
  std::atomic<bool> exposure_done_{false};
  std::atomic<std::int64_t> stage_started_ns_{0};
  std::atomic<bool> watchdog_tripped_{false};
  std::atomic<bool> healthy_{true};
  std::atomic<const char*> stage_{"idle"};  // last stage reported (a literal), for the watchdog's message

  std::thread control_, scanner_;
  bool started_ = false;
};

}  // namespace seamhead::fw
