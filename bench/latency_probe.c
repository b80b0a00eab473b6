/* How long one dependent load takes from a random place in a buffer of each size: a
   pointer chase through one random cycle (Sattolo's shuffle), so every load waits for the
   last. Within the core's private L2 it reads ~6 ns here; past it, the shared L3's latency,
   or DRAM's when other tenants of the host have filled the L3 (~185 ns on an evening when
   this machine's solves ran 2-2.5x slow). bench/common.memory_latency records it with the
   timings.
   Prints "KiB ns" lines. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

static uint64_t next_random(uint64_t* s) {
  *s ^= *s << 13, *s ^= *s >> 7, *s ^= *s << 17;
  return *s;
}

int main(int argc, char** argv) {
  uint64_t seed = 88172645463325252ull;
  for (int a = 1; a < argc; ++a) {
    const size_t kib = (size_t)atol(argv[a]), n = kib * 1024 / sizeof(size_t);
    if (n < 2) continue;
    size_t* next = malloc(n * sizeof(size_t));
    if (!next) return 1;
    for (size_t i = 0; i < n; ++i) next[i] = i;
    for (size_t i = n - 1; i > 0; --i) {  /* Sattolo: a single cycle through every slot */
      const size_t j = next_random(&seed) % i, t = next[i];
      next[i] = next[j], next[j] = t;
    }
    size_t p = 0;
    for (size_t s = 0; s < n; ++s) p = next[p]; /* warm the pages */
    const size_t steps = 4000000;
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (size_t s = 0; s < steps; ++s) p = next[p];
    clock_gettime(CLOCK_MONOTONIC, &t1);
    const double ns = ((double)(t1.tv_sec - t0.tv_sec) * 1e9 + (double)(t1.tv_nsec - t0.tv_nsec)) / steps;
    printf("%zu %.2f %zu\n", kib, ns, p & 1);
    free(next);
  }
  return 0;
}
