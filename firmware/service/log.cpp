#include "firmware/service/log.h"

#include <unistd.h>

#include <atomic>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>

namespace seamhead::fw {
namespace {

// -1: not decided yet (JOURNAL_STREAM is read on first use), 0 off, 1 on.
std::atomic<int> g_journal{-1};

const char* Word(LogPriority p) {
  switch (p) {
    case LogPriority::kErr: return "error: ";
    case LogPriority::kWarning: return "warning: ";
    case LogPriority::kNotice: return "";
    case LogPriority::kInfo: return "";
    case LogPriority::kDebug: return "debug: ";
  }
  return "";
}

}  // namespace

void SetJournalPrefixes(bool on) { g_journal.store(on ? 1 : 0); }

void Log(LogPriority priority, const char* fmt, ...) {
  int journal = g_journal.load();
  if (journal < 0) {
    journal = std::getenv("JOURNAL_STREAM") ? 1 : 0;
    g_journal.store(journal);
  }
  char line[512];
  int n = journal ? std::snprintf(line, sizeof line, "<%d>", static_cast<int>(priority))
                  : std::snprintf(line, sizeof line, "seamhead-head: %s", Word(priority));
  va_list args;
  va_start(args, fmt);
  const int m = std::vsnprintf(line + n, sizeof line - static_cast<std::size_t>(n) - 1, fmt, args);
  va_end(args);
  n += m < 0 ? 0 : m;
  if (n > static_cast<int>(sizeof line) - 2) n = static_cast<int>(sizeof line) - 2;
  line[n++] = '\n';
  (void)!write(STDERR_FILENO, line, static_cast<std::size_t>(n));
}

}  // namespace seamhead::fw
