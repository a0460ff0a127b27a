// Counts every heap allocation in the process (global operator new and the C
// allocator) so a test can prove a code path allocates nothing.
#pragma once

#include <cstddef>

namespace seamhead::test {

std::size_t AllocationCount();

}  // namespace seamhead::test
