// Log lines of the head's service. Under systemd (JOURNAL_STREAM set, or forced) each line starts with
// the syslog priority in angle brackets ("<3>scan 12: frame 4 (pattern): ..."), which journald turns
// into the entry's priority; on a terminal the priority is written as a word ("error: ..."). One line
// per call, written with a single write(2) from a stack buffer: usable in the scan path (no heap).
#pragma once

namespace seamhead::fw {

enum class LogPriority : int { kErr = 3, kWarning = 4, kNotice = 5, kInfo = 6, kDebug = 7 };

// Journald prefixes on (true) or off; the default follows JOURNAL_STREAM.
void SetJournalPrefixes(bool on);
void Log(LogPriority priority, const char* fmt, ...) __attribute__((format(printf, 2, 3)));

}  // namespace seamhead::fw
