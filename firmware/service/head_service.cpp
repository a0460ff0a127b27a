#include "firmware/service/head_service.h"

#include <chrono>
#include <cstring>
#include <span>

#include "firmware/service/log.h"
#include "firmware/service/result_data.h"

namespace seamhead::fw {
namespace {

using comms::CommandCode;
using comms::CommandOutcome;
using comms::CommandSource;
using comms::FaultCode;
using comms::HeadState;
using comms::Refusal;

std::int64_t NowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

// The fault a failed scan's status stands for.
FaultCode FaultOf(const Status& s) {
  const char* m = s.message();
  if (std::strstr(m, "projector")) return FaultCode::kProjector;
  switch (s.code()) {
    case Code::kDeadlineExceeded:
    case Code::kUnavailable:
      return FaultCode::kCameraTimeout;
    case Code::kDataLoss:
      return FaultCode::kCameraData;
    case Code::kInternal:
      return FaultCode::kInternal;
    default:
      return FaultCode::kProcessing;
  }
}

bool Busy(HeadState s) {
  return s == HeadState::kCapturing || s == HeadState::kProcessing || s == HeadState::kBooting;
}

Eigen::Matrix4d PoseMatrix(const float* p) {
  Eigen::Quaterniond q(p[3], p[4], p[5], p[6]);
  q.normalize();
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = q.toRotationMatrix();
  m.topRightCorner<3, 1>() = Eigen::Vector3d(p[0], p[1], p[2]);
  return m;
}

}  // namespace

HeadService::HeadService(ScanTarget& target, const ServiceConfig& config, std::vector<Job> jobs)
    : target_(target), config_(config), jobs_(std::move(jobs)), result_(std::make_unique<comms::ResultData>()) {
  status_.command_source = config_.control;
}

HeadService::~HeadService() { Stop(); }

Status HeadService::AddLink(ControllerLink* link) {
  std::lock_guard lock(links_mu_);
  const int n = link_count_.load();
  if (n >= kMaxLinks) return Status::Error(Code::kResourceExhausted, "service: more than %d links", kMaxLinks);
  links_[n] = link;
  link_count_.store(n + 1, std::memory_order_release);
  // The link knows at once who holds control and that the head is booting (a CAN link opened before
  // Start would otherwise refuse commands with its default status).
  link->SetStatus(status());
  return Status::Ok();
}

const Job* HeadService::FindJob(std::uint16_t id) const {
  for (const Job& j : jobs_)
    if (j.id == id) return &j;
  return nullptr;
}

Status HeadService::Start(std::uint16_t job_id) {
  const Job* job = FindJob(job_id);
  if (!job) return Status::Error(Code::kNotFound, "service: no job with id %u (jobs: %zu)", job_id, jobs_.size());
  Log(LogPriority::kInfo, "configuring job %u (%s)", job->id, job->name.c_str());
  if (Status s = target_.Configure(job->scan); !s.ok()) return s.WithContext("job %u (%s): ", job->id, job->name.c_str());
  target_.engine().SetCancelFlag(&cancel_);
  target_.engine().SetProgress(&HeadService::OnProgress, this);
  {
    std::lock_guard lock(mu_);
    status_.state = HeadState::kIdle;
    status_.ready = true;
    status_.job_id = job->id;
  }
  PushStatus();
  started_ = true;
  scanner_ = std::thread([this] { ScanLoop(); });
  control_ = std::thread([this] { ControlLoop(); });
  Log(LogPriority::kNotice, "ready: job %u (%s), control by %s, %d link(s)", job->id, job->name.c_str(),
      comms::CommandSourceName(config_.control), link_count_.load());
  return Status::Ok();
}

void HeadService::Stop() {
  if (!started_) return;
  {
    std::lock_guard lock(mu_);
    if (stop_threads_) return;
    stopping_ = true;
    if (config_.abort_on_stop && scanning_.load()) cancel_.store(true);
  }
  // Let the scan in progress finish (or abort it after the stop timeout).
  const std::int64_t deadline = NowNs() + std::int64_t{config_.stop_timeout_ms} * 1000000;
  while (scanning_.load() && NowNs() < deadline) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  if (scanning_.load()) {
    Log(LogPriority::kWarning, "stop: the scan in progress did not finish in %d ms; aborting it", config_.stop_timeout_ms);
    cancel_.store(true);
  }
  {
    std::lock_guard lock(mu_);
    stop_threads_ = true;
  }
  work_cv_.notify_all();
  if (scanner_.joinable()) scanner_.join();
  if (control_.joinable()) control_.join();
  {
    std::lock_guard lock(mu_);
    status_.state = HeadState::kStopping;
    status_.ready = false;
  }
  PushStatus();
  started_ = false;
}

comms::HeadStatus HeadService::status() const {
  std::lock_guard lock(mu_);
  return status_;
}

void HeadService::FaultLocked(FaultCode code) {
  status_.state = HeadState::kFault;
  status_.fault = true;
  status_.ready = false;
  status_.error_code = static_cast<std::uint16_t>(code);
  ++status_.fault_count;
}

CommandOutcome HeadService::DecideLocked(CommandSource source, const comms::Command& c) {
  CommandOutcome o;
  o.seq = c.seq;
  o.code = c.code;
  o.source = source;
  const HeadState st = status_.state;
  if (stopping_) {
    o.reason = Refusal::kStopping;
  } else if (source != config_.control) {
    o.reason = Refusal::kNotInControl;
  } else {
    switch (c.code) {
      case CommandCode::kTrigger:
        if (Busy(st) || work_ != Work::kNone) o.reason = Refusal::kBusy;
        else if (st == HeadState::kFault) o.reason = Refusal::kFaultActive;
        break;
      case CommandCode::kAbort:
        if (!scanning_.load() && work_ == Work::kNone) o.reason = Refusal::kNothingToAbort;
        break;
      case CommandCode::kAckFault:
        if (st != HeadState::kFault) o.reason = Refusal::kNoFault;
        else if (scanning_.load()) o.reason = Refusal::kBusy;  // a hung stage still runs
        break;
      case CommandCode::kSelectJob:
        if (Busy(st) || work_ != Work::kNone) o.reason = Refusal::kBusy;
        else if (st == HeadState::kFault) o.reason = Refusal::kFaultActive;
        else if (!FindJob(c.arg)) o.reason = Refusal::kUnknownJob;
        break;
      default:
        o.reason = Refusal::kBadArgument;
    }
  }
  ++status_.outcome.count;
  o.count = status_.outcome.count;
  status_.outcome = o;
  if (o.reason != Refusal::kNone) return o;
  switch (c.code) {
    case CommandCode::kTrigger:
      work_ = Work::kScan;
      work_command_ = c;
      status_.state = HeadState::kCapturing;  // busy from now on: a second trigger is refused
      status_.ready = false;
      status_.exposure_done = false;
      exposure_done_.store(false);
      work_cv_.notify_one();
      break;
    case CommandCode::kAbort:
      if (work_ == Work::kScan && !scanning_.load()) {  // not started yet
        work_ = Work::kNone;
        status_.state = has_result_ ? HeadState::kResultReady : HeadState::kIdle;
        status_.ready = true;
        ++status_.scans_aborted;
      } else {
        cancel_.store(true);
      }
      break;
    case CommandCode::kAckFault:
      status_.fault = false;
      status_.error_code = 0;
      status_.state = has_result_ ? HeadState::kResultReady : HeadState::kIdle;
      status_.ready = true;
      watchdog_tripped_.store(false);
      break;
    case CommandCode::kSelectJob:
      work_ = Work::kJob;
      work_command_ = c;
      status_.state = HeadState::kBooting;
      status_.ready = false;
      work_cv_.notify_one();
      break;
    default:
      break;
  }
  return o;
}

CommandOutcome HeadService::Submit(CommandSource source, const comms::Command& command) {
  CommandOutcome o;
  {
    std::lock_guard lock(mu_);
    o = DecideLocked(source, command);
  }
  Log(o.reason == Refusal::kNone ? LogPriority::kInfo : LogPriority::kNotice, "command %s (seq %u) from %s: %s",
      comms::CommandCodeName(command.code), command.seq, comms::CommandSourceName(source), comms::RefusalName(o.reason));
  PushStatus();
  return o;
}

void HeadService::PushStatus() {
  comms::HeadStatus st;
  {
    std::lock_guard lock(mu_);
    status_.exposure_done = status_.exposure_done || exposure_done_.load();
    if (status_.state == HeadState::kCapturing && exposure_done_.load()) status_.state = HeadState::kProcessing;
    st = status_;
  }
  for (ControllerLink* l : Links()) l->AddCounters(&st);
  for (ControllerLink* l : Links()) l->SetStatus(st);
}

void HeadService::OnProgress(void* self, const char* stage, double) {
  auto* s = static_cast<HeadService*>(self);
  s->stage_ = stage;
  s->stage_started_ns_.store(NowNs());
  if (std::strcmp(stage, "capture") == 0) s->exposure_done_.store(true);  // the last frame is in
}

void HeadService::ControlLoop() {
  std::int64_t next_beat = NowNs();
  for (;;) {
    {
      std::lock_guard lock(mu_);
      if (stop_threads_) break;
    }
    for (ControllerLink* l : Links()) {
      comms::Command c;
      while (l->TakeCommand(&c)) {
        const CommandOutcome o = Submit(l->source(), c);
        l->Answer(o);
      }
    }
    const std::int64_t now = NowNs();
    if (now >= next_beat) {
      std::lock_guard lock(mu_);
      ++status_.heartbeat;
      next_beat = now + std::int64_t{config_.heartbeat_ms} * 1000000;
    }
    // The watchdog: a stage that runs past its limit.
    if (scanning_.load()) {
      const std::int64_t ran_ms = (now - stage_started_ns_.load()) / 1000000;
      if (ran_ms > config_.watchdog_ms && !watchdog_tripped_.exchange(true)) {
        const char* after = stage_.load();
        {
          std::lock_guard lock(mu_);
          ++status_.watchdog_trips;
          FaultLocked(FaultCode::kWatchdog);
        }
        cancel_.store(true);
        Log(LogPriority::kErr, "watchdog: the stage after %s has run for %lld ms (limit %d ms); aborting the scan",
            after, static_cast<long long>(ran_ms), config_.watchdog_ms);
      }
      // A stage that does not even return to an abort: stop feeding systemd's watchdog, which restarts us.
      if (ran_ms > 2LL * config_.watchdog_ms + 1000) healthy_.store(false);
    } else {
      healthy_.store(true);
    }
    PushStatus();
    std::this_thread::sleep_for(std::chrono::milliseconds(config_.tick_ms));
  }
}

void HeadService::ScanLoop() {
  for (;;) {
    Work work;
    {
      std::unique_lock lock(mu_);
      work_cv_.wait(lock, [&] { return stop_threads_ || work_ != Work::kNone; });
      if (stop_threads_) {
        if (work_ == Work::kScan) ++status_.scans_aborted;  // accepted, not started: it does not run
        work_ = Work::kNone;
        return;
      }
      work = work_;
    }
    // Each clears work_ in the same locked step that makes the head ready again, so that a trigger seen
    // right after the ready bit is accepted.
    if (work == Work::kScan) RunScan();
    else RunJob();
  }
}

void HeadService::RunScan() {
  comms::Command c;
  {
    std::lock_guard lock(mu_);
    c = work_command_;
    cancel_.store(false);
  }
  ScanEngine& engine = target_.engine();
  engine.SetFlangePose(config_.flange_mounted && c.has_pose ? PoseMatrix(c.flange_pose) : Eigen::Matrix4d::Identity());
  stage_ = "trigger";
  stage_started_ns_.store(NowNs());
  scanning_.store(true);
  ScanReport report;
  const Status s = engine.Scan(&report);
  scanning_.store(false);
  const bool tripped = watchdog_tripped_.load();
  if (s.ok() && !tripped && !cancel_.load()) {
    FillResultData(report, engine, result_.get());
    if (hook_) hook_(report, engine);  // diagnostic files first: a client that sees the result finds them
    for (ControllerLink* l : Links()) l->PublishScan(report, engine);
    for (ControllerLink* l : Links()) l->Publish(*result_);
    {
      std::lock_guard lock(mu_);
      work_ = Work::kNone;
      has_result_ = true;
      ++status_.scans_completed;
      status_.state = HeadState::kResultReady;
      status_.ready = true;
      status_.exposure_done = true;
    }
    PushStatus();
    Log(LogPriority::kInfo, "scan %u: %d valid points, %d seam(s), %d path points, %.0f ms", report.scan_id,
        report.valid_points, result_->seam_count, result_->path_point_count, report.ms.total);
    return;
  }
  std::lock_guard lock(mu_);
  work_ = Work::kNone;
  if (tripped) {
    ++status_.scans_failed;  // the watchdog already set the fault
    Log(LogPriority::kErr, "scan %u: ended after the watchdog: %s", report.scan_id, s.ok() ? "completed late" : s.message());
  } else if (s.code() == Code::kCancelled || cancel_.load()) {  // an abort wins over what it interrupted
    ++status_.scans_aborted;
    status_.state = has_result_ ? HeadState::kResultReady : HeadState::kIdle;
    status_.ready = true;
    Log(LogPriority::kNotice, "scan %u: aborted (%s)", report.scan_id, s.ok() ? "after the last stage" : s.message());
    status_.exposure_done = true;  // nothing more will be exposed
  } else {
    ++status_.scans_failed;
    const FaultCode f = FaultOf(s);
    FaultLocked(f);
    Log(LogPriority::kErr, "scan %u: fault %u (%s): %s", report.scan_id, static_cast<unsigned>(f),
        comms::FaultCodeName(f), s.message());
  }
  cancel_.store(false);
}

void HeadService::RunJob() {
  comms::Command c;
  {
    std::lock_guard lock(mu_);
    c = work_command_;
  }
  const Job* job = FindJob(c.arg);
  Status s = Status::Error(Code::kNotFound, "no job %u", c.arg);
  if (job) {
    ScanConfig scan = job->scan;
    if (c.near_mm > 0 && c.far_mm > c.near_mm) {
      scan.near_mm = c.near_mm;
      scan.far_mm = c.far_mm;
    }
    s = target_.Configure(scan);
  }
  if (!s.ok()) {  // back to the job that ran, so that an acknowledged fault leaves a working head
    std::uint16_t previous;
    {
      std::lock_guard lock(mu_);
      previous = status_.job_id;
    }
    if (const Job* p = FindJob(previous); p && !target_.Configure(p->scan).ok())
      Log(LogPriority::kErr, "job %u could not be configured again either", previous);
  }
  target_.engine().SetCancelFlag(&cancel_);
  target_.engine().SetProgress(&HeadService::OnProgress, this);
  std::lock_guard lock(mu_);
  work_ = Work::kNone;
  if (s.ok()) {
    status_.job_id = job->id;
    has_result_ = false;
    status_.state = HeadState::kIdle;
    status_.ready = true;
    Log(LogPriority::kNotice, "job %u (%s) selected", job->id, job->name.c_str());
  } else {
    FaultLocked(FaultCode::kConfiguration);
    Log(LogPriority::kErr, "select job %u: %s", c.arg, s.message());
  }
}

}  // namespace seamhead::fw
