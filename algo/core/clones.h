// SH_CLONES marks a hot loop for an AVX2 clone next to the baseline one,
// picked at load time by the CPU (GCC target_clones); elsewhere it is empty.
#pragma once

#if defined(__x86_64__) && !defined(__clang__)
#define SH_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define SH_CLONES
#endif
