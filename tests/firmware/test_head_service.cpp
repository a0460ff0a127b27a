// The head's service (firmware/service/head_service.h) on the simulated head at a quarter of the
// resolution: the state machine, refusals with their reasons, exposure done before processing ends,
// faults kept until acknowledged, abort, the watchdog, job selection, stopping. With
// SEAMHEAD_ALLOC_COUNTER the same file holds only the allocation test of scans through the service.
#include "firmware/service/head_service.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <chrono>
#include <mutex>
#include <thread>
#include <vector>

#include "firmware/service/links.h"
#include "firmware/targets/sim/sim_target.h"
#include "hal/clock.h"
#include "sim_fixtures.h"
#ifdef SEAMHEAD_ALLOC_COUNTER
#include "alloc_counter.h"
#endif

namespace seamhead::fw {
namespace {

using comms::CommandCode;
using comms::CommandSource;
using comms::HeadState;
using comms::Refusal;
using namespace std::chrono_literals;

class TestTarget final : public ScanTarget {
 public:
  TestTarget() : rig_(test::QuarterRig()), scene_(test::ReferenceScene("plate")) {}
  Status Configure(const ScanConfig& scan) override {
    ++configured;
    return target_.Configure(rig_, scene_, scan);
  }
  ScanEngine& engine() override { return target_.engine(); }
  sim::SimHead& head() { return target_.head(); }
  int configured = 0;

 private:
  SimTarget target_{2};
  sim::RigConfig rig_;
  sim::Scene scene_;
};

// A link that records what the service tells it (fixed capacity: no allocation while scans run).
class RecordingLink final : public ControllerLink {
 public:
  comms::CommandSource source() const override { return CommandSource::kModbus; }
  const char* name() const override { return "test"; }
  bool TakeCommand(comms::Command*) override { return false; }
  void Answer(const comms::CommandOutcome&) override {}
  void SetStatus(const comms::HeadStatus& s) override {
    std::lock_guard lock(mu);
    if (s.state == HeadState::kProcessing && s.exposure_done && results == 0) processing_with_exposure_done = true;
    last = s;
  }
  void Publish(const comms::ResultData& r) override {
    std::lock_guard lock(mu);
    ++results;
    last_scan_id = r.scan_id;
    last_valid_points = r.valid_points;
  }
  std::mutex mu;
  comms::HeadStatus last;
  int results = 0;
  std::uint32_t last_scan_id = 0, last_valid_points = 0;
  bool processing_with_exposure_done = false;
};

ScanConfig QuickScan() {
  ScanConfig c;
  c.seams_enabled = false;
  c.workpiece_enabled = false;
  c.mesh_enabled = false;
  return c;
}

comms::Command Cmd(CommandCode code, std::uint16_t seq, std::uint16_t arg = 0) {
  comms::Command c;
  c.code = code;
  c.seq = seq;
  c.arg = arg;
  return c;
}

// Waits until the service's state is `state` (true) or 20 s pass (false).
bool WaitState(const HeadService& s, HeadState state, std::chrono::milliseconds limit = 20000ms) {
  const auto until = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < until) {
    if (s.status().state == state) return true;
    std::this_thread::sleep_for(2ms);
  }
  return false;
}

[[maybe_unused]] std::vector<Job> Jobs() {
  std::vector<Job> jobs;
  jobs.push_back(Job{0, "plate", QuickScan()});
  Job narrow{5, "narrow range", QuickScan()};
  narrow.scan.near_mm = 540;
  narrow.scan.far_mm = 660;
  jobs.push_back(narrow);
  return jobs;
}

#ifndef SEAMHEAD_ALLOC_COUNTER

TEST(HeadService, TriggerScansReportsExposureDoneBeforeTheResultAndRefusesWhileBusy) {
  TestTarget target;
  RecordingLink link;
  HeadService service(target, ServiceConfig{}, Jobs());
  ASSERT_TRUE(service.AddLink(&link).ok());
  ASSERT_TRUE(service.Start(0).ok());
  EXPECT_EQ(service.status().state, HeadState::kIdle);
  EXPECT_TRUE(service.status().ready);

  const comms::CommandOutcome a = service.Submit(CommandSource::kModbus, Cmd(CommandCode::kTrigger, 1));
  EXPECT_EQ(a.reason, Refusal::kNone);
  // At once busy: a second trigger is refused with the reason.
  const comms::CommandOutcome b = service.Submit(CommandSource::kModbus, Cmd(CommandCode::kTrigger, 2));
  EXPECT_EQ(b.reason, Refusal::kBusy);
  EXPECT_EQ(service.status().outcome.reason, Refusal::kBusy);
  EXPECT_EQ(service.status().outcome.seq, 2);
  const comms::CommandOutcome j = service.Submit(CommandSource::kModbus, Cmd(CommandCode::kSelectJob, 3, 5));
  EXPECT_EQ(j.reason, Refusal::kBusy);

  ASSERT_TRUE(WaitState(service, HeadState::kResultReady));
  const comms::HeadStatus st = service.status();
  EXPECT_EQ(st.scans_completed, 1u);
  EXPECT_TRUE(st.exposure_done);
  EXPECT_TRUE(st.ready);
  std::lock_guard lock(link.mu);
  EXPECT_EQ(link.results, 1);
  EXPECT_EQ(link.last_scan_id, 1u);
  EXPECT_GT(link.last_valid_points, 10000u);
  EXPECT_TRUE(link.processing_with_exposure_done) << "no status said 'processing, exposure done' before the result";
  EXPECT_GT(link.last.heartbeat, 0);
}

TEST(HeadService, OnlyTheConfiguredSourceHoldsControl) {
  TestTarget target;
  ServiceConfig config;
  config.control = CommandSource::kCan;
  HeadService service(target, config, Jobs());
  ASSERT_TRUE(service.Start(0).ok());
  for (CommandSource other : {CommandSource::kModbus, CommandSource::kDigitalIo, CommandSource::kHost}) {
    const comms::CommandOutcome o = service.Submit(other, Cmd(CommandCode::kTrigger, 7));
    EXPECT_EQ(o.reason, Refusal::kNotInControl);
    EXPECT_EQ(o.source, other);
  }
  EXPECT_EQ(service.status().state, HeadState::kIdle);
  EXPECT_EQ(service.Submit(CommandSource::kCan, Cmd(CommandCode::kTrigger, 8)).reason, Refusal::kNone);
  EXPECT_TRUE(WaitState(service, HeadState::kResultReady));
}

TEST(HeadService, AStalledCameraIsAFaultKeptUntilAcknowledgedThenTheHeadRecovers) {
  TestTarget target;
  HeadService service(target, ServiceConfig{}, Jobs());
  ASSERT_TRUE(service.Start(0).ok());
  EXPECT_EQ(service.Submit(CommandSource::kModbus, Cmd(CommandCode::kAckFault, 1)).reason, Refusal::kNoFault);
  target.head().SetStalled(true);
  ASSERT_EQ(service.Submit(CommandSource::kModbus, Cmd(CommandCode::kTrigger, 2)).reason, Refusal::kNone);
  ASSERT_TRUE(WaitState(service, HeadState::kFault));
  comms::HeadStatus st = service.status();
  EXPECT_TRUE(st.fault);
  EXPECT_EQ(st.error_code, static_cast<std::uint16_t>(comms::FaultCode::kCameraTimeout));
  EXPECT_EQ(st.fault_count, 1);
  EXPECT_EQ(st.scans_failed, 1);
  EXPECT_FALSE(st.ready);
  // Kept: a trigger is refused until the fault is acknowledged.
  EXPECT_EQ(service.Submit(CommandSource::kModbus, Cmd(CommandCode::kTrigger, 3)).reason, Refusal::kFaultActive);
  std::this_thread::sleep_for(50ms);
  EXPECT_EQ(service.status().state, HeadState::kFault);
  target.head().SetStalled(false);
  EXPECT_EQ(service.Submit(CommandSource::kModbus, Cmd(CommandCode::kAckFault, 4)).reason, Refusal::kNone);
  st = service.status();
  EXPECT_EQ(st.state, HeadState::kIdle);
  EXPECT_FALSE(st.fault);
  EXPECT_EQ(st.error_code, 0);
  ASSERT_EQ(service.Submit(CommandSource::kModbus, Cmd(CommandCode::kTrigger, 5)).reason, Refusal::kNone);
  EXPECT_TRUE(WaitState(service, HeadState::kResultReady));
  EXPECT_EQ(service.status().scans_completed, 1u);
}

TEST(HeadService, AbortStopsTheScanWithoutAFault) {
  TestTarget target;
  std::vector<Job> jobs = Jobs();
  jobs[0].scan.frame_timeout_ms = 1500;  // the stalled camera holds the scan in its frame wait
  HeadService service(target, ServiceConfig{}, jobs);
  ASSERT_TRUE(service.Start(0).ok());
  EXPECT_EQ(service.Submit(CommandSource::kModbus, Cmd(CommandCode::kAbort, 1)).reason, Refusal::kNothingToAbort);
  target.head().SetStalled(true);
  ASSERT_EQ(service.Submit(CommandSource::kModbus, Cmd(CommandCode::kTrigger, 2)).reason, Refusal::kNone);
  std::this_thread::sleep_for(100ms);
  EXPECT_EQ(service.status().state, HeadState::kCapturing);
  EXPECT_EQ(service.Submit(CommandSource::kModbus, Cmd(CommandCode::kAbort, 3)).reason, Refusal::kNone);
  ASSERT_TRUE(WaitState(service, HeadState::kIdle));
  const comms::HeadStatus st = service.status();
  EXPECT_FALSE(st.fault);
  EXPECT_EQ(st.scans_aborted, 1);
  EXPECT_EQ(st.fault_count, 0);
  target.head().SetStalled(false);
  ASSERT_EQ(service.Submit(CommandSource::kModbus, Cmd(CommandCode::kTrigger, 4)).reason, Refusal::kNone);
  EXPECT_TRUE(WaitState(service, HeadState::kResultReady));
}

TEST(HeadService, TheWatchdogTurnsAHangingStageIntoAFault) {
  TestTarget target;
  std::vector<Job> jobs = Jobs();
  jobs[0].scan.frame_timeout_ms = 3000;  // longer than the watchdog: the stage "hangs"
  ServiceConfig config;
  config.watchdog_ms = 300;
  HeadService service(target, config, jobs);
  ASSERT_TRUE(service.Start(0).ok());
  target.head().SetStalled(true);
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(service.Submit(CommandSource::kModbus, Cmd(CommandCode::kTrigger, 1)).reason, Refusal::kNone);
  ASSERT_TRUE(WaitState(service, HeadState::kFault));
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_LT(ms, 2500) << "the watchdog fired only when the frame wait ended";
  comms::HeadStatus st = service.status();
  EXPECT_EQ(st.error_code, static_cast<std::uint16_t>(comms::FaultCode::kWatchdog));
  EXPECT_EQ(st.watchdog_trips, 1);
  // Acknowledging waits for the hung stage to come back (busy), then clears.
  target.head().SetStalled(false);
  const auto until = std::chrono::steady_clock::now() + 10s;
  Refusal r = Refusal::kBusy;
  while (r == Refusal::kBusy && std::chrono::steady_clock::now() < until) {
    r = service.Submit(CommandSource::kModbus, Cmd(CommandCode::kAckFault, 2)).reason;
    std::this_thread::sleep_for(20ms);
  }
  EXPECT_EQ(r, Refusal::kNone);
  EXPECT_TRUE(service.healthy());
  ASSERT_EQ(service.Submit(CommandSource::kModbus, Cmd(CommandCode::kTrigger, 3)).reason, Refusal::kNone);
  EXPECT_TRUE(WaitState(service, HeadState::kResultReady));
}

TEST(HeadService, SelectJobConfiguresTheHeadAndUnknownJobsAreRefused) {
  TestTarget target;
  HeadService service(target, ServiceConfig{}, Jobs());
  ASSERT_TRUE(service.Start(0).ok());
  EXPECT_EQ(target.configured, 1);
  EXPECT_EQ(service.Submit(CommandSource::kModbus, Cmd(CommandCode::kSelectJob, 1, 9)).reason, Refusal::kUnknownJob);
  EXPECT_EQ(service.Submit(CommandSource::kModbus, Cmd(CommandCode::kSelectJob, 2, 5)).reason, Refusal::kNone);
  ASSERT_TRUE(WaitState(service, HeadState::kIdle));
  EXPECT_EQ(service.status().job_id, 5);
  EXPECT_EQ(target.configured, 2);
  EXPECT_EQ(target.engine().config().near_mm, 540);
  ASSERT_EQ(service.Submit(CommandSource::kModbus, Cmd(CommandCode::kTrigger, 3)).reason, Refusal::kNone);
  EXPECT_TRUE(WaitState(service, HeadState::kResultReady));
}

TEST(HeadService, StopFinishesTheScanInProgressOrAbortsIt) {
  {
    TestTarget target;
    RecordingLink link;
    HeadService service(target, ServiceConfig{}, Jobs());
    ASSERT_TRUE(service.AddLink(&link).ok());
    ASSERT_TRUE(service.Start(0).ok());
    ASSERT_EQ(service.Submit(CommandSource::kModbus, Cmd(CommandCode::kTrigger, 1)).reason, Refusal::kNone);
    std::this_thread::sleep_for(10ms);
    service.Stop();
    EXPECT_EQ(service.status().scans_completed, 1u) << "SIGTERM with on_stop: finish lost the scan in progress";
    EXPECT_EQ(service.status().state, HeadState::kStopping);
    EXPECT_EQ(service.Submit(CommandSource::kModbus, Cmd(CommandCode::kTrigger, 2)).reason, Refusal::kStopping);
    std::lock_guard lock(link.mu);
    EXPECT_EQ(link.results, 1);
  }
  {
    TestTarget target;
    std::vector<Job> jobs = Jobs();
    jobs[0].scan.frame_timeout_ms = 1500;
    ServiceConfig config;
    config.abort_on_stop = true;
    HeadService service(target, config, jobs);
    ASSERT_TRUE(service.Start(0).ok());
    target.head().SetStalled(true);
    ASSERT_EQ(service.Submit(CommandSource::kModbus, Cmd(CommandCode::kTrigger, 1)).reason, Refusal::kNone);
    std::this_thread::sleep_for(50ms);
    service.Stop();
    EXPECT_EQ(service.status().scans_aborted, 1);
    EXPECT_EQ(service.status().scans_completed, 0u);
  }
}

Eigen::Vector3d Centroid(const PointBuffer& p) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (int i = 0; i < p.count; ++i) c += Eigen::Vector3d(p.xyz[3 * i], p.xyz[3 * i + 1], p.xyz[3 * i + 2]);
  return c / std::max(1, p.count);
}

TEST(HeadService, AFlangeMountedHeadReturnsResultsInTheBaseFrameOfTheTriggersPose) {
  TestTarget target;
  ServiceConfig config;
  config.flange_mounted = true;
  HeadService service(target, config, Jobs());
  ASSERT_TRUE(service.Start(0).ok());
  comms::Command c = Cmd(CommandCode::kTrigger, 1);
  c.has_pose = true;  // identity: the flange frame
  ASSERT_EQ(service.Submit(CommandSource::kModbus, c).reason, Refusal::kNone);
  ASSERT_TRUE(WaitState(service, HeadState::kResultReady));
  const Eigen::Vector3d flange = Centroid(target.engine().points());
  // The flange at (250, -40, 900) mm, turned 90 degrees about the base z axis.
  const Eigen::Quaterniond q(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()));
  const float pose[7] = {250, -40, 900, static_cast<float>(q.w()), static_cast<float>(q.x()),
                         static_cast<float>(q.y()), static_cast<float>(q.z())};
  c.seq = 2;
  std::copy(pose, pose + 7, c.flange_pose);
  ASSERT_EQ(service.Submit(CommandSource::kModbus, c).reason, Refusal::kNone);
  ASSERT_TRUE(WaitState(service, HeadState::kResultReady));
  ASSERT_EQ(service.status().scans_completed, 2u);
  const Eigen::Vector3d base = Centroid(target.engine().points());
  const Eigen::Vector3d want = q.toRotationMatrix() * flange + Eigen::Vector3d(250, -40, 900);
  EXPECT_LT((base - want).norm(), 0.1) << "base " << base.transpose() << ", expected " << want.transpose();
}

// A scan-request line whose edges the test makes.
class TestLine final : public hal::DigitalIn {
 public:
  void Raise() { pending_.store(true); }

 private:
  Result<bool> DoGetState() override { return false; }
  Result<hal::Edge> DoWaitEdge(hal::TimeNs deadline) override {
    hal::SteadyClock clock;
    while (clock.Now() < deadline) {
      if (pending_.exchange(false)) return hal::Edge{true, clock.Now()};
      std::this_thread::sleep_for(1ms);
    }
    return Status::Error(Code::kDeadlineExceeded, "no edge");
  }
  std::atomic<bool> pending_{false};
};

TEST(HeadService, TheScanRequestLineTriggersWhenItHoldsControlAndIsRefusedOtherwise) {
  for (CommandSource control : {CommandSource::kDigitalIo, CommandSource::kModbus}) {
    TestTarget target;
    ServiceConfig config;
    config.control = control;
    HeadService service(target, config, Jobs());
    TestLine line;
    DigitalInputLink link(line);
    ASSERT_TRUE(service.AddLink(&link).ok());
    ASSERT_TRUE(service.Start(0).ok());
    link.Start();
    line.Raise();
    if (control == CommandSource::kDigitalIo) {
      EXPECT_TRUE(WaitState(service, HeadState::kResultReady));
      EXPECT_EQ(service.status().outcome.source, CommandSource::kDigitalIo);
    } else {
      const auto until = std::chrono::steady_clock::now() + 5s;
      while (service.status().outcome.count == 0 && std::chrono::steady_clock::now() < until)
        std::this_thread::sleep_for(2ms);
      EXPECT_EQ(service.status().outcome.reason, Refusal::kNotInControl);
      EXPECT_EQ(service.status().state, HeadState::kIdle);
    }
    EXPECT_EQ(link.edges(), 1u);
    link.Stop();
  }
}

#else  // SEAMHEAD_ALLOC_COUNTER

TEST(HeadServiceNoAlloc, ScansThroughTheServiceAllocateNothingAfterStart) {
  TestTarget target;
  RecordingLink link;
  std::vector<Job> jobs;
  ScanConfig full;  // every stage on: seams, workpiece, mesh
  jobs.push_back(Job{0, "full", full});
  HeadService service(target, ServiceConfig{}, jobs);
  ASSERT_TRUE(service.AddLink(&link).ok());
  ASSERT_TRUE(service.Start(0).ok());
  std::uint16_t seq = 0;
  auto scan = [&] {
    ASSERT_EQ(service.Submit(CommandSource::kModbus, Cmd(CommandCode::kTrigger, ++seq)).reason, Refusal::kNone);
    ASSERT_TRUE(WaitState(service, HeadState::kResultReady));
  };
  scan();  // warm-up
  const std::size_t before = test::AllocationCount();
  for (int i = 0; i < 3; ++i) scan();
  EXPECT_EQ(test::AllocationCount() - before, 0u) << "allocations by the service's scan and control threads";
  EXPECT_EQ(service.status().scans_completed, 4u);
}

#endif

}  // namespace
}  // namespace seamhead::fw
