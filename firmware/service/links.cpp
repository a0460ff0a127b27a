#include "firmware/service/links.h"

#include <algorithm>

#include "firmware/service/log.h"
#include "hal/clock.h"

namespace seamhead::fw {

ModbusLink::ModbusLink(comms::ModbusServer& map, const comms::ModbusTcpServer* tcp)
    : map_(map), tcp_(tcp), applied_(map.active_config()) {}

bool ModbusLink::TakeCommand(comms::Command* command) {
  if (map_.TakeCommand(command)) return true;
  const comms::ActiveConfig now = map_.active_config();
  if (now.job_id == applied_.job_id && now.near_mm == applied_.near_mm && now.far_mm == applied_.far_mm) return false;
  applied_ = now;
  *command = comms::Command{};
  command->code = comms::CommandCode::kSelectJob;
  command->arg = now.job_id;
  command->near_mm = now.near_mm;
  command->far_mm = now.far_mm;
  command->seq = 0;
  return true;
}

void ModbusLink::AddCounters(comms::HeadStatus* status) const {
  if (!tcp_) return;
  const comms::ModbusTcpCounters c = tcp_->counters();
  status->modbus_clients = static_cast<std::uint16_t>(c.clients);
  status->modbus_refused = static_cast<std::uint16_t>(c.refused_cap + c.refused_address + c.refused_fd);
}

void CanControllerLink::AddCounters(comms::HeadStatus* status) const {
  const comms::CanCounters c = link_.counters();
  status->can_error_frames = static_cast<std::uint16_t>(std::min<std::uint32_t>(c.error_frames, 0xFFFF));
  status->can_bus_off = static_cast<std::uint16_t>(std::min<std::uint32_t>(c.bus_off, 0xFFFF));
}

void DigitalInputLink::Start() {
  thread_ = std::thread([this] {
    hal::SteadyClock clock;
    while (!stop_.load()) {
      Result<hal::Edge> e = line_.WaitEdge(clock.DeadlineIn(100));
      if (!e.ok()) {
        if (e.status().code() != Code::kDeadlineExceeded) {
          Log(LogPriority::kWarning, "scan-request line: %s", e.status().message());
          clock.SleepFor(100 * hal::kNsPerMs);
        }
        continue;
      }
      if (!e->rising) continue;
      ++edges_;
      pending_.store(1);
    }
  });
}

void DigitalInputLink::Stop() {
  stop_.store(true);
  if (thread_.joinable()) thread_.join();
}

bool DigitalInputLink::TakeCommand(comms::Command* command) {
  if (pending_.exchange(0) == 0) return false;
  *command = comms::Command{};
  command->code = comms::CommandCode::kTrigger;
  command->seq = ++seq_;
  return true;
}

void DigitalInputLink::Answer(const comms::CommandOutcome& outcome) {
  if (outcome.reason != comms::Refusal::kNone)
    Log(LogPriority::kWarning, "scan-request edge refused: %s", comms::RefusalName(outcome.reason));
}

}  // namespace seamhead::fw
