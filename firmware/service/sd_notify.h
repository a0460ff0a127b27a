// systemd's notification protocol (sd_notify(3)) without libsystemd: a datagram to $NOTIFY_SOCKET.
// "READY=1" when the service is configured and listening, "WATCHDOG=1" while it is healthy,
// "STOPPING=1", "STATUS=...". Does nothing when not started by systemd. No heap.
#pragma once

#include <cstdint>

namespace seamhead::fw {

// Sends one notification; false when there is no socket or the send failed.
bool NotifySystemd(const char* state);
// The watchdog interval systemd asks for ($WATCHDOG_USEC for this pid), 0 when none.
std::uint64_t SystemdWatchdogUs();

}  // namespace seamhead::fw
