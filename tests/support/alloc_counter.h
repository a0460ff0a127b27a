// Counts every heap allocation in the process (global operator new and the C
// allocator) so a test can prove a code path allocates nothing, apart by
// thread role (algo/core/thread_role.h).
#pragma once

#include <cstddef>

#ifdef EIGEN_RUNTIME_NO_MALLOC
#include <Eigen/Core>
#endif

namespace seamhead::test {

// Allocations by scan-path threads (the scan thread and the worker pool:
// every thread whose ThreadRole is kScan).
std::size_t AllocationCount();
// Allocations by threads that declared themselves service threads
// (controller link, web server): they may allocate.
std::size_t ServiceAllocationCount();

// With EIGEN_RUNTIME_NO_MALLOC defined, makes any Eigen heap allocation an
// assertion failure while `forbid` is true (else does nothing).
inline void ForbidEigenMalloc(bool forbid) {
#ifdef EIGEN_RUNTIME_NO_MALLOC
  Eigen::internal::set_is_malloc_allowed(!forbid);
#else
  (void)forbid;
#endif
}

}  // namespace seamhead::test
