// The candidate arcs the pivots are priced from, and the rule that picks the entering arc
// among them: find_entering_arc(best_in_list), where best_in_list(i) returns the position
// of source i's most violating listed arc, or -1.
#pragma once

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <numeric>
#include <thread>
#include <vector>

#if defined(__x86_64__) || defined(_M_X64) || defined(__i386__)
#include <immintrin.h>
#define DI_SPIN_PAUSE() _mm_pause()
#elif defined(__aarch64__)
#define DI_SPIN_PAUSE() asm volatile("yield")
#else
#define DI_SPIN_PAUSE() ((void)0)
#endif

namespace di {

// Every source lists `fixed` candidates (its cheapest targets, chosen by the first pricing
// pass) and then `dynamic` ones (its least reduced costs at the last pass that rewrote
// them), each with its cost cached. Source i's entries are [i * per_source, (i+1) * per_source).
// Then its tied arcs (see PricingPass::keep_ties): arcs off the tree whose reduced cost was
// zero, to rounding, at the last pass, up to kMaxTies a source, entries first(sources) + k
// for k in [tie_begin[i], tie_begin[i + 1]) (no ties kept: tie_begin is empty).
struct Shortlist {
  // 16: CauchyDensity 256² took 23 rounds with none kept, 10 with 8, 9 with 16, 8 with 32
  // (the same seconds as 16 there, and twice the memory at worst: 12 B a tie).
  static constexpr int32_t kMaxTies = 16;
  int32_t sources = 0, fixed = 0, dynamic = 0, per_source = 0;
  std::vector<int32_t> target;
  std::vector<double> cost;
  std::vector<int32_t> tie_begin, tie_target;
  std::vector<double> tie_cost;

  bool empty() const { return target.empty(); }
  size_t first(int32_t i) const { return static_cast<size_t>(i) * per_source; }
  size_t first_dynamic(int32_t i) const { return first(i) + static_cast<size_t>(fixed); }
  bool is_tie(int64_t entry) const { return static_cast<size_t>(entry) >= target.size(); }
  int32_t source_of(int64_t entry) const {
    if (!is_tie(entry)) return static_cast<int32_t>(entry / per_source);
    const int32_t k = static_cast<int32_t>(entry - static_cast<int64_t>(target.size()));
    return static_cast<int32_t>(std::upper_bound(tie_begin.begin(), tie_begin.end(), k) - tie_begin.begin()) - 1;
  }
  int32_t target_of(int64_t entry) const { return is_tie(entry) ? tie_target[entry - target.size()] : target[entry]; }
  double cost_of(int64_t entry) const { return is_tie(entry) ? tie_cost[entry - target.size()] : cost[entry]; }
  void allocate(int32_t n, int32_t fixed_count, int32_t dynamic_count) {
    sources = n, fixed = fixed_count, dynamic = dynamic_count, per_source = fixed + dynamic;
    target.assign(first(n), 0);
    cost.assign(first(n), 0.0);
    tie_begin.clear(), tie_target.clear(), tie_cost.clear();
  }
};

// The order a block search visits the sources in: groups of kGroup consecutive sources
// (consecutive sources have nearby targets, so their lists share cached potentials), the
// groups taken one after another (stride 1) or, in a round's tail, `stride` groups apart
// (coprime to their number, near 0.618 of it). Late in a round the eligible sources sit in
// a few clusters that move with every pivot (counted on a WhiteNoise 256² pair: ~1,200 of
// 65,536 eligible, a quarter of them gone a pivot later and ~300 new elsewhere), so a scan
// in source order crosses long empty runs (~2,400 lists a pivot) that a scattered one does
// not. Slots past the last source (the last group's) are empty.
struct ScanOrder {
  static constexpr int32_t kGroup = 16;
  int32_t sources = 0, groups = 0, stride = 1;
  int32_t group = 0, offset = 0;  // the current slot

  void resize(int32_t n) {
    if (n == sources) return;
    sources = n, groups = (n + kGroup - 1) / kGroup, stride = 1, group = 0, offset = 0;
  }
  int64_t slots() const { return static_cast<int64_t>(groups) * kGroup; }
  // The source `k` slots on from the current one (0 <= k < slots()), or -1 for an empty slot.
  int32_t source_at(int64_t k) const {
    const int64_t o = offset + k;
    const int64_t g = (group + (o / kGroup) % groups * stride) % groups;
    const int64_t i = g * kGroup + o % kGroup;
    return i < sources ? static_cast<int32_t>(i) : -1;
  }
  int32_t current() const { return source_at(0); }
  void step() {
    if (++offset < kGroup) return;
    offset = 0;
    group += stride;
    if (group >= groups) group -= groups;
  }
  void step(int64_t k) {
    const int64_t o = offset + k;
    group = static_cast<int32_t>((group + (o / kGroup) % groups * stride) % groups);
    offset = static_cast<int32_t>(o % kGroup);
  }
  void scatter() {
    int64_t st = static_cast<int64_t>(groups * 0.6180339887498949) | 1;
    while (std::gcd(st, static_cast<int64_t>(groups)) != 1) ++st;
    stride = static_cast<int32_t>(st);
  }
};

// Block search (Kelly & O'Neill) with blocks of one source, whose list shares one
// potential: from where the last search stopped, the first source in scan order with an
// eligible arc enters its most violating one. A round scans in source order until its
// searches price over kScatterAfter lists on average (the tail), then scattered; and in
// the tail each search first prices the sources next to the last pivot's two ends (see
// search_near_last_pivot).
class BlockSearchPricing {
 public:
  // A round starts in source order, from where the last one stopped.
  void start_round(const Shortlist& list) {
    order_.resize(list.sources);
    order_.stride = 1;
    average_ = 0.0;
    near_ = std::clamp(list.sources / kSourcesPerNear, kNearLeast, kNearMost);
  }
  // The last pivot: its entering arc's source, and the source end of its leaving arc (-1
  // for an arc to the root).
  void pivoted(int32_t entering_source, int32_t leaving_source) {
    entering_source_ = entering_source, leaving_source_ = leaving_source;
  }
  // Where the scan stands (tests check it), and a jump of k slots (tests start there).
  const ScanOrder& order() const { return order_; }
  void skip(int64_t k) { order_.step(k); }
  template <class BestInList>
  int64_t find_entering_arc(const Shortlist& list, BestInList best_in_list) {
    if (list.empty()) return -1;
    const int64_t near = search_near_last_pivot(best_in_list);
    return near >= 0 ? near : scan(best_in_list, order_.slots());
  }
  // The same search with a second thread (`partner`, see ScanPartner) sharing it after
  // the first `alone` slots: the same entering arc, in about half the time when a search
  // has many sources to price.
  template <class BestInList, class Partner>
  int64_t find_entering_arc_shared(const Shortlist& list, BestInList best_in_list, Partner& partner, int32_t alone) {
    if (list.empty()) return -1;
    const int64_t near = search_near_last_pivot(best_in_list);
    if (near >= 0) return near;
    const int64_t slots = order_.slots();
    if (alone >= slots) return scan(best_in_list, slots);
    const int64_t entry = scan(best_in_list, alone);
    if (entry >= 0) return entry;
    const auto found = partner.first_eligible(order_, slots - alone);
    if (found.entry < 0) {
      order_.step(slots - alone);  // a whole cycle: back to the start
      return -1;
    }
    order_.step(found.offset + 1);
    found_after(alone + found.offset + 1);
    return found.entry;
  }

 private:
  static constexpr double kScatterAfter = 64.0;    // lists a search, on average
  static constexpr int32_t kScatterMinSources = 4096;
  // Sources either side of a pivot's end: 32 up to 65,536 sources, then growing with n
  // (a tail pivot's moved subtree, and its boundary, grow with the level): LogGRF 512²
  // 28.2 -> 25.1 s, one thread; at 256² wider windows were within noise or slower
  // (docs/solver.md, "The tail at 512²").
  static constexpr int32_t kSourcesPerNear = 2048, kNearLeast = 32, kNearMost = 256;
  int32_t near_ = kNearLeast;
  ScanOrder order_;
  double average_ = 0.0;  // slots a search, exponentially averaged over ~64 searches
  int32_t entering_source_ = -1, leaving_source_ = -1;

  // In a round's tail, the sources within near_ of the last pivot's entering source, then
  // of its leaving arc's source, in order; the first with an eligible arc, or -1. A pivot
  // moves a whole subtree's potentials, so it makes arcs eligible only across that
  // subtree's boundary, which passes through both ends of the pivot's cycle: the entering
  // arc and the leaving arc (consecutive sources are neighbours: the sources are numbered
  // in k-d order). 84-87 % of the tail's searches end here (counted at the fine level of
  // DOTmark-style 256² pairs); the rest go on to the scan.
  template <class BestInList>
  int64_t search_near_last_pivot(BestInList best_in_list) const {
    if (order_.stride == 1) return -1;  // not in the tail
    int32_t done_lo = 0, done_hi = 0;   // the window priced already
    for (const int32_t centre : {entering_source_, leaving_source_}) {
      if (centre < 0 || centre >= order_.sources) continue;
      const int32_t lo = std::max(0, centre - near_), hi = std::min(order_.sources, centre + near_ + 1);
      for (int32_t i = lo; i < hi; ++i) {
        if (i >= done_lo && i < done_hi) continue;
        const int64_t entry = best_in_list(i);
        if (entry >= 0) return entry;
      }
      done_lo = lo, done_hi = hi;
    }
    return -1;
  }

  // The first eligible source of the next `count` slots, priced on this thread.
  template <class BestInList>
  int64_t scan(BestInList best_in_list, int64_t count) {
    for (int64_t seen = 0; seen < count; ++seen) {
      const int32_t i = order_.current();
      order_.step();
      if (i < 0) continue;
      const int64_t entry = best_in_list(i);
      if (entry >= 0) return found_after(seen + 1), entry;
    }
    return -1;
  }
  void found_after(int64_t seen) {
    if (order_.stride != 1 || order_.sources < kScatterMinSources) return;
    average_ += (static_cast<double>(seen) - average_) / 64.0;
    if (average_ > kScatterAfter) order_.scatter();
  }
};

// Two threads pricing one block search: from the scan order's current slot, the pivoting
// thread prices the slots at even offsets and the partner those at odd offsets, each
// stopping at its first eligible source or once it is past the other's; the search's
// answer is the first of the two, which is the serial search's answer (the first source
// in scan order with an eligible arc). Both threads only read while they search (lists, potentials), and
// first_eligible returns only once the partner has stopped, so the pivot that follows
// changes nothing the partner reads: no data is shared but the atomics below. Between
// searches the partner spins (the pivots are microseconds apart); it lives for one round.
template <class Owner>
class ScanPartner {
 public:
  struct Found {
    int64_t offset;  // from start, in scan order
    int64_t entry;   // the shortlist entry that enters, or -1 (no eligible source)
  };
  explicit ScanPartner(const Owner& owner) : owner_(owner), thread_([this] { serve(); }) {}
  ScanPartner(const ScanPartner&) = delete;
  ScanPartner& operator=(const ScanPartner&) = delete;
  ~ScanPartner() {
    quit_.store(true, std::memory_order_relaxed);
    epoch_.fetch_add(1, std::memory_order_release);
    thread_.join();
  }

  // The first eligible of the `count` slots of `order` from its current one on.
  Found first_eligible(const ScanOrder& order, int64_t count) {
    order_ = order, count_ = count;
    partner_found_.store(kNone, std::memory_order_relaxed);
    mine_found_.store(kNone, std::memory_order_relaxed);
    const int64_t epoch = epoch_.fetch_add(1, std::memory_order_release) + 1;
    Found mine{kNone, -1};
    for (int64_t k = 0; k < count; k += 2) {
      if (k > partner_found_.load(std::memory_order_acquire)) break;
      const int32_t i = order_.source_at(k);
      if (i < 0) continue;
      const int64_t entry = owner_.best_in_list_of(i);
      if (entry >= 0) {
        mine = {k, entry};
        break;
      }
    }
    mine_found_.store(mine.offset, std::memory_order_relaxed);
    // The partner stops within one source's pricing of seeing mine_found_, unless it was
    // not running (another program, or thread, had its core): such waits are counted.
    ++searches_;
    for (int64_t spins = 1; done_.load(std::memory_order_acquire) != epoch; ++spins) {
      DI_SPIN_PAUSE();
      if (spins % 1024 == 0 && spins / 1024 == 1) waiting_since_ = std::chrono::steady_clock::now();
      if (spins % 1024 == 0 && spins / 1024 > 1 && !stall_counted_ &&
          std::chrono::steady_clock::now() - waiting_since_ > std::chrono::microseconds(kPatienceMicroseconds))
        ++stalls_, stall_counted_ = true;
    }
    stall_counted_ = false;
    const int64_t theirs = partner_found_.load(std::memory_order_relaxed);
    if (theirs < mine.offset) return {theirs, partner_entry_};
    return mine;
  }

  // True when searches keep waiting for the partner (its core is wanted elsewhere): more
  // than one search in 32 waited longer than kPatienceMicroseconds.
  bool unhelpful() const { return stalls_ >= 4 && stalls_ * 32 > searches_; }

 private:
  static constexpr int64_t kNone = std::numeric_limits<int64_t>::max();
  static constexpr int kPatienceMicroseconds = 200;  // a search prices a source in ~0.2 us
  int64_t searches_ = 0, stalls_ = 0;
  bool stall_counted_ = false;
  std::chrono::steady_clock::time_point waiting_since_;
  const Owner& owner_;
  ScanOrder order_;       // written before epoch_ is raised
  int64_t count_ = 0;
  int64_t partner_entry_ = -1;       // written before partner_found_
  std::atomic<int64_t> epoch_{0}, done_{0}, partner_found_{kNone}, mine_found_{kNone};
  std::atomic<bool> quit_{false};
  std::thread thread_;

  void serve() {
    for (int64_t seen = 0;;) {
      int64_t epoch;
      while ((epoch = epoch_.load(std::memory_order_acquire)) == seen) DI_SPIN_PAUSE();
      seen = epoch;
      if (quit_.load(std::memory_order_relaxed)) return;
      for (int64_t k = 1; k < count_; k += 2) {
        if (k > mine_found_.load(std::memory_order_relaxed)) break;
        const int32_t i = order_.source_at(k);
        if (i < 0) continue;
        const int64_t entry = owner_.best_in_list_of(i);
        if (entry >= 0) {
          partner_entry_ = entry;
          partner_found_.store(k, std::memory_order_release);
          break;
        }
      }
      done_.store(seen, std::memory_order_release);
    }
  }
};

}  // namespace di
