// Counts every heap allocation in the process (global operator new and the C
// allocator) so a test can prove a code path allocates nothing, apart by
// thread role (algo/core/thread_role.h).
#pragma once

#include <cstddef>

namespace seamhead::test {

// Allocations by scan-path threads (the scan thread and the worker pool:
// every thread whose ThreadRole is kScan).
std::size_t AllocationCount();
// Allocations by threads that declared themselves service threads
// (controller link, web server): they may allocate.
std::size_t ServiceAllocationCount();

}  // namespace seamhead::test
