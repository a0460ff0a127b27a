// What a thread does in the head, so that checks can tell the scan path
// (the scan thread and its workers: nothing may allocate there after
// Configure) from service threads (controller link, web server: they may).
#pragma once

namespace seamhead {

enum class ThreadRole { kScan, kService };

// The calling thread's role; kScan unless the thread said otherwise.
ThreadRole CurrentThreadRole();
// Called once by a service thread when it starts.
void SetCurrentThreadRole(ThreadRole role);

}  // namespace seamhead
