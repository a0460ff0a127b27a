// Counts heap allocations made by the code under test, not by the fakes:
// test_alloc.cpp replaces operator new / malloc and counts while `counting`
// is set; every fake method holds an AllocPause. In other test binaries
// nothing is replaced and this costs nothing.
#pragma once

#include <atomic>

namespace seamhead::testing {

inline std::atomic<int> alloc_paused{0};
inline std::atomic<bool> alloc_counting{false};
inline std::atomic<long> alloc_count{0};

struct AllocPause {
  AllocPause() { ++alloc_paused; }
  ~AllocPause() { --alloc_paused; }
  AllocPause(const AllocPause&) = delete;
  AllocPause& operator=(const AllocPause&) = delete;
};

}  // namespace seamhead::testing
