// What every part of the solver shares: its options, its control block (progress and
// cancel, read from another thread), its result, the fixed-point masses, the row-parallel
// loop and the small top-k list the pricing passes fill.
#pragma once

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <vector>

#include "hot.hpp"
#include "threads.hpp"

namespace di {

struct Control {
  std::atomic<int> cancel{0};
  std::atomic<int64_t> iterations{0};
  std::atomic<int64_t> rounds{0};
  std::atomic<int64_t> violations{-1};
  std::atomic<int> phase{0};  // 0 setup, 1 shortlist, 2 pivoting, 3 full pricing, 4 done
};

enum Status : int { OPTIMAL = 0, ITERATION_LIMIT = 1, TIME_LIMIT = 2, CANCELLED = 3 };

struct Options {
  int64_t max_iterations = 0;  // 0: no limit
  double max_seconds = 0.0;    // 0: no limit
  int threads = 0;             // 0: all hardware threads
  int shortlist = 0;           // candidates per source; 0: automatic
  const double* guide = nullptr;  // optional per-target heights (e.g. -v of a coarse solve)
  // Optional warm start: a feasible plan with acyclic support (a forest), as arcs
  // source -> target with masses in the caller's units (e.g. a refined coarse optimum).
  const int32_t* warm_source = nullptr;
  const int32_t* warm_target = nullptr;
  const double* warm_mass = nullptr;
  int64_t warm_count = 0;
  double tolerance = 1e-14;    // eligible: c - u - v < -tolerance * (|c| + noise bounds of u and v)
};

struct Result {
  Status status = OPTIMAL;
  std::vector<int32_t> source, target;
  std::vector<double> mass;
  std::vector<double> u, v;
  double cost = 0.0;
  int64_t iterations = 0;
  int64_t rounds = 0;
  bool warm_started = false;
};

class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Fixed-point masses: every entry becomes an integer and both sides sum to exactly `total`.
// Equal masses stay exactly equal (so an assignment problem keeps integral vertices).
inline std::vector<int64_t> to_fixed_point(const double* w, int32_t count, long double sum, int64_t total) {
  std::vector<int64_t> out(count, 0);
  bool uniform = count > 0 && w[0] > 0;
  for (int32_t k = 1; k < count && uniform; ++k) uniform = w[k] == w[0];
  if (uniform && total % count == 0) {
    std::fill(out.begin(), out.end(), total / count);
    return out;
  }
  long double prefix = 0.0L;
  int64_t previous = 0;
  for (int32_t k = 0; k < count; ++k) {
    prefix += w[k];
    int64_t here = (k + 1 == count) ? total : static_cast<int64_t>(std::llround(prefix / sum * (long double)total));
    here = std::min(here, total);
    here = std::max(here, previous);
    out[k] = here - previous;
    previous = here;
  }
  return out;
}

// A fixed-point total near 2^60 divisible by both counts when that is cheap.
inline int64_t fixed_point_total(int64_t n, int64_t m) {
  int64_t g = n, h = m;
  while (h) g %= h, std::swap(g, h);
  const int64_t lcm = n / g * m;
  const int64_t base = int64_t(1) << 60;
  return (lcm > 0 && lcm < (int64_t(1) << 40)) ? base - base % lcm : base;
}

// body(lo, hi, t) over rows [0, count), on `threads` threads (t: which one). The rows go out
// in chunks of ~1/32 of a thread's share, each to the first thread free: a pass after the
// first round searches only the sources that moved, which sit together, so halves fixed in
// advance left one thread with most of the work (the passes of CauchyDensity 256²'s fine
// level ran 1.45-1.54x faster on two threads than on one with halves, 1.74x with chunks).
// A thread may get several chunks, one at a time. Chunks start at multiples of kRowBlock,
// so a body that carries something from row to row within such a block (and starts afresh
// at each block) computes the same on any number of threads.
constexpr int32_t kRowBlock = 64;
template <class Body>
void parallel_rows(int32_t count, int threads, Body body) {
  if (threads <= 1 || count < 256) {
    body(0, count, 0);
    return;
  }
  const int64_t chunk = (std::max<int64_t>(256, count / (threads * 32)) + kRowBlock - 1) / kRowBlock * kRowBlock;
  std::atomic<int64_t> next{0};  // 64 bits: it runs past count by up to a chunk a thread
  on_threads(threads, [&](int t) {
    for (int64_t lo; (lo = next.fetch_add(chunk, std::memory_order_relaxed)) < count;)
      body(static_cast<int32_t>(lo), static_cast<int32_t>(std::min<int64_t>(count, lo + chunk)), t);
  });
}

constexpr double kUnitRoundoff = std::numeric_limits<double>::epsilon() / 2;

// An arc of reduced cost r = c - pi(a) + pi(b) is eligible only beyond the rounding noise
// of that sum: the tolerance times |c|, the magnitudes of the two potentials at their last
// exact recompute, and `drift` (twice what pivots have shifted them since).
inline bool violates(double r, double c, double mu, double mv, double tolerance, double drift = 0.0) {
  return r < 0 && r < -tolerance * (std::fabs(c) + mu + mv + drift);
}

// The k entries of least key offered so far. Once full they are a max-heap on the key, so
// a replacement costs log k (a search of a first pass keeps 18 and replaces often: the scan
// for the worst of 18 on each was ~7 % of a solve's instructions); write() lists them by
// key, ties by index.
struct TopK {
  int k, size = 0;
  std::vector<double> key, cost;
  std::vector<int32_t> idx;
  explicit TopK(int k_) : k(k_), key(k_), cost(k_), idx(k_), order_(k_) {}
  void clear() { size = 0; }
  double threshold() const { return size < k ? std::numeric_limits<double>::infinity() : key[0]; }
  DI_HOT void offer(double kv, double c, int32_t j) {
    if (size < k) {
      key[size] = kv, cost[size] = c, idx[size] = j;
      if (++size == k)
        for (int q = k / 2 - 1; q >= 0; --q) sift_down(q);
    } else if (kv < key[0]) {
      key[0] = kv, cost[0] = c, idx[0] = j;
      sift_down(0);
    }
  }
  // All k places, by key; a list not filled repeats its least.
  void write(int32_t* out_j, double* out_c) const {
    for (int q = 0; q < size; ++q) order_[q] = q;
    std::sort(order_.begin(), order_.begin() + size, [this](int a, int b) {
      return key[a] != key[b] ? key[a] < key[b] : idx[a] < idx[b];
    });
    for (int q = 0; q < k; ++q) {
      const int at = size > 0 ? order_[q < size ? q : 0] : 0;
      out_j[q] = idx[at], out_c[q] = cost[at];
    }
  }

 private:
  mutable std::vector<int> order_;  // write()'s scratch
  void sift_down(int q) {
    const double kv = key[q], c = cost[q];
    const int32_t j = idx[q];
    for (;;) {
      int ch = 2 * q + 1;
      if (ch >= size) break;
      if (ch + 1 < size && key[ch + 1] > key[ch]) ++ch;
      if (!(key[ch] > kv)) break;
      key[q] = key[ch], cost[q] = cost[ch], idx[q] = idx[ch];
      q = ch;
    }
    key[q] = kv, cost[q] = c, idx[q] = j;
  }
};

}  // namespace di
