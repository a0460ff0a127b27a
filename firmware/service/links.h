// Controller links of the service: adapters between HeadService and the transports in comms/ (Modbus
// TCP, CAN) and the head's scan-request input line.
#pragma once

#include <atomic>
#include <mutex>
#include <thread>

#include "comms/can_link.h"
#include "comms/modbus_map.h"
#include "comms/modbus_tcp.h"
#include "firmware/service/head_service.h"
#include "hal/digital_io.h"

namespace seamhead::fw {

// Modbus TCP: commands from the command registers; a committed configuration (job id, working range)
// becomes a select-job command; answers are in the status registers (status.outcome_*).
class ModbusLink final : public ControllerLink {
 public:
  ModbusLink(comms::ModbusServer& map, const comms::ModbusTcpServer* tcp);
  comms::CommandSource source() const override { return comms::CommandSource::kModbus; }
  const char* name() const override { return "Modbus TCP"; }
  bool TakeCommand(comms::Command* command) override;
  void Answer(const comms::CommandOutcome&) override {}
  void SetStatus(const comms::HeadStatus& status) override { map_.SetStatus(status); }
  void Publish(const comms::ResultData& result) override { map_.Publish(result); }
  void AddCounters(comms::HeadStatus* status) const override;

 private:
  comms::ModbusServer& map_;
  const comms::ModbusTcpServer* tcp_;
  comms::ActiveConfig applied_;
};

// CAN (SocketCAN): commands and their replies, heartbeat, the result streamed (docs/can.md).
class CanControllerLink final : public ControllerLink {
 public:
  explicit CanControllerLink(comms::CanLink& link) : link_(link) {}
  comms::CommandSource source() const override { return comms::CommandSource::kCan; }
  const char* name() const override { return "CAN"; }
  bool TakeCommand(comms::Command* command) override { return link_.TakeCommand(command); }
  void Answer(const comms::CommandOutcome& outcome) override { link_.Answer(outcome); }
  void SetStatus(const comms::HeadStatus& status) override { link_.SetStatus(status); }
  void Publish(const comms::ResultData& result) override { link_.PublishResult(result); }
  void AddCounters(comms::HeadStatus* status) const override;

 private:
  comms::CanLink& link_;
};

// The scan-request input line: a rising edge is a trigger (source digital I/O). Its own thread waits
// for edges; Stop() joins it.
class DigitalInputLink final : public ControllerLink {
 public:
  explicit DigitalInputLink(hal::DigitalIn& line) : line_(line) {}
  ~DigitalInputLink() override { Stop(); }
  void Start();
  void Stop();
  comms::CommandSource source() const override { return comms::CommandSource::kDigitalIo; }
  const char* name() const override { return "scan-request line"; }
  bool TakeCommand(comms::Command* command) override;
  void Answer(const comms::CommandOutcome& outcome) override;
  void SetStatus(const comms::HeadStatus&) override {}
  void Publish(const comms::ResultData&) override {}
  std::uint32_t edges() const { return edges_.load(); }

 private:
  hal::DigitalIn& line_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<int> pending_{0};
  std::atomic<std::uint32_t> edges_{0};
  std::uint16_t seq_ = 0;
};

}  // namespace seamhead::fw
