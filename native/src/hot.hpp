// DI_HOT marks the small functions the pricing searches call millions of times a solve
// (a node's bounds, a candidate's offer). GCC inlines them; clang, which builds the shipped
// libraries (zig), did not, and called them: under callgrind the zig build of
// CauchyDensity 128² ran 1.99e9 instructions, 1.06e9 with them forced inline.
#pragma once

#if defined(__GNUC__) || defined(__clang__)
#define DI_HOT inline __attribute__((always_inline))
#else
#define DI_HOT inline
#endif
