#include "algo/core/thread_role.h"

namespace seamhead {
namespace {
thread_local ThreadRole g_role = ThreadRole::kScan;
}

ThreadRole CurrentThreadRole() {
  return g_role;
}

void SetCurrentThreadRole(ThreadRole role) {
  g_role = role;
}

}  // namespace seamhead
