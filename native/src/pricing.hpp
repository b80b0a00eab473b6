// The candidate arcs the pivots are priced from, and the two rules that pick the entering
// arc among them. Each rule has one method, find_entering_arc(best_in_list), where
// best_in_list(i) returns the position of source i's most violating listed arc, or -1.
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
struct Shortlist {
  int32_t sources = 0, fixed = 0, dynamic = 0, per_source = 0;
  std::vector<int32_t> target;
  std::vector<double> cost;

  bool empty() const { return target.empty(); }
  size_t first(int32_t i) const { return static_cast<size_t>(i) * per_source; }
  size_t first_dynamic(int32_t i) const { return first(i) + static_cast<size_t>(fixed); }
  int32_t source_of(int64_t entry) const { return static_cast<int32_t>(entry / per_source); }
  void allocate(int32_t n, int32_t fixed_count, int32_t dynamic_count) {
    sources = n, fixed = fixed_count, dynamic = dynamic_count, per_source = fixed + dynamic;
    target.assign(first(n), 0);
    cost.assign(first(n), 0.0);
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
  static int64_t slots_for(int32_t n) { return (static_cast<int64_t>(n) + kGroup - 1) / kGroup * kGroup; }
  int64_t slots() const { return slots_for(sources); }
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
// searches price over kScatterAfter lists on average (the tail), then scattered.
class BlockSearchPricing {
 public:
  // A round starts in source order, from where the last one stopped.
  void start_round(const Shortlist& list) {
    order_.resize(list.sources);
    order_.stride = 1;
    average_ = 0.0;
  }
  template <class BestInList>
  int64_t find_entering_arc(const Shortlist& list, BestInList best_in_list) {
    if (list.empty()) return -1;
    return scan(best_in_list, order_.slots());
  }
  // The same search with a second thread (`partner`, see ScanPartner) sharing it after
  // the first `alone` slots: the same entering arc, in about half the time when a search
  // has many sources to price.
  template <class BestInList, class Partner>
  int64_t find_entering_arc_shared(const Shortlist& list, BestInList best_in_list, Partner& partner, int32_t alone) {
    if (list.empty()) return -1;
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
  // The event rule's sweeps continue from the same place: the slots of one cycle, the
  // source at the current one (-1: an empty slot), a step on.
  int64_t slots() const { return order_.slots(); }
  int32_t current() const { return order_.current(); }
  void advance() { order_.step(); }
  const ScanOrder& order() const { return order_; }

 private:
  static constexpr double kScatterAfter = 64.0;    // lists a search, on average
  static constexpr int32_t kScatterMinSources = 4096;
  ScanOrder order_;
  double average_ = 0.0;  // slots a search, exponentially averaged over ~64 searches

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
// stopping at its first eligible source or once it is past the other's; the search's answer is the first of the
// two, which is the serial search's answer (the first source in scan order with an
// eligible arc). Both threads only read while they search (lists, potentials), and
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

// Event pricing, for the last rounds, where a pricing pass finds only a few violating
// sources and each pivot makes a few arcs eligible somewhere. A pivot lowers reduced costs
// only on arcs that leave the moved subtree (when its potentials rise) or enter it (when
// they fall), so only the lists of its sources, or of the sources listing its targets, can
// gain an eligible arc: those are queued ("dirty"), and only queued lists are priced. A
// round starts with the pass's violating sources queued, the only ones with an eligible
// arc anywhere. Where marking would cost more than pricing every list, a sweep over all
// lists is due instead.
class EventPricing {
 public:
  // Starts a round: the reverse index (per target, the sources listing it) brought up to
  // date, and the violating sources queued.
  void start(const Shortlist& list, int32_t targets, const std::vector<int32_t>& violators) {
    if (index_stale_) {
      build_index(list, targets);
    } else {
      // Lists rewritten since the index was built are chained in as extra entries; the
      // entries of their old lists stay (a needless mark is harmless).
      for (int32_t i : rewritten_)
        for (size_t e = list.first_dynamic(i); e < list.first(i + 1); ++e) {
          const int32_t j = list.target[e];
          extra_next_.push_back(extra_head_[j]);
          extra_source_.push_back(i);
          extra_head_[j] = static_cast<int32_t>(extra_source_.size() - 1);
        }
    }
    rewritten_.clear();
    queued_.assign(list.sources, 0);
    queue_.clear();
    queue_head_ = 0;
    sweep_left_ = 0;
    for (int32_t i : violators) enqueue(i);
  }

  // A pass rewrote every list: the index is rebuilt at the next start.
  void invalidate_index() { index_stale_ = true; }
  // A pricing pass rewrote the dynamic lists of `sources` (or of every source: `all`).
  // The index is rebuilt once more lists changed than a rebuild reads.
  void lists_rewritten(const std::vector<int32_t>& sources, bool all, int32_t source_count) {
    if (all || rewritten_.size() + sources.size() > static_cast<size_t>(source_count)) index_stale_ = true;
    if (index_stale_) rewritten_.clear();
    else rewritten_.insert(rewritten_.end(), sources.begin(), sources.end());
  }

  // The best eligible arc of the first queued source that has one, else of the sweep.
  template <class BestInList>
  int64_t find_entering_arc(BlockSearchPricing& sweep, BestInList best_in_list) {
    while (queue_head_ < queue_.size()) {
      const int32_t i = queue_[queue_head_++];
      queued_[i] = 0;
      const int64_t entry = best_in_list(i);
      if (entry >= 0) {
        if (queue_head_ > 4096 && 2 * queue_head_ > queue_.size()) {
          queue_.erase(queue_.begin(), queue_.begin() + static_cast<std::ptrdiff_t>(queue_head_));
          queue_head_ = 0;
        }
        enqueue(i);  // its list may hold more
        return entry;
      }
    }
    queue_.clear();
    queue_head_ = 0;
    while (sweep_left_ > 0) {
      const int32_t i = sweep.current();
      sweep.advance();
      --sweep_left_;
      if (i < 0) continue;
      const int64_t entry = best_in_list(i);
      if (entry >= 0) {
        enqueue(i);
        return entry;
      }
    }
    return -1;
  }

  // A pivot moved a subtree of `tokens` Euler-tour tokens by `shift`: true when its nodes
  // should be reported one by one (node_moved), false when a sweep of every list was
  // scheduled instead (rising, its sources are marked, about tokens / 2 of them; falling,
  // the listers of its targets, about tokens / 6 targets with per_source listers each).
  bool subtree_moved(const Shortlist& list, int64_t tokens, double shift) {
    const int64_t work = shift > 0 ? tokens / 2 : tokens / 6 * list.per_source;
    if (work <= list.sources) return true;
    sweep_left_ = ScanOrder::slots_for(list.sources);  // a cycle of the sweep
    return false;
  }
  // Node v (a source when v < sources, else target v - sources) of a moved subtree.
  void node_moved(const Shortlist& list, int32_t v, double shift) {
    if (v < list.sources) {
      if (shift > 0) enqueue(v);
    } else if (shift < 0) {
      const int32_t j = v - list.sources;
      for (int64_t e = lister_start_[j]; e < lister_start_[j + 1]; ++e) enqueue(lister_[e]);
      for (int32_t e = extra_head_[j]; e >= 0; e = extra_next_[e]) enqueue(extra_source_[e]);
    }
  }

 private:
  std::vector<int32_t> queue_;  // sources whose lists may hold an eligible arc (FIFO)
  size_t queue_head_ = 0;
  std::vector<char> queued_;
  int64_t sweep_left_ = 0;  // slots a sweep has still to price
  // The reverse index: per target, the sources listing it (CSR), plus the extra entries of
  // lists rewritten since (per target, a chain through extra_next_).
  bool index_stale_ = true;
  std::vector<int64_t> lister_start_;
  std::vector<int32_t> lister_;
  std::vector<int32_t> rewritten_;
  std::vector<int32_t> extra_head_, extra_next_, extra_source_;

  void enqueue(int32_t i) {
    if (!queued_[i]) queued_[i] = 1, queue_.push_back(i);
  }
  void build_index(const Shortlist& list, int32_t targets) {
    index_stale_ = false;
    extra_head_.assign(targets, -1);
    extra_next_.clear();
    extra_source_.clear();
    const size_t total = list.target.size();
    lister_start_.assign(targets + 1, 0);
    for (size_t e = 0; e < total; ++e) ++lister_start_[list.target[e] + 1];
    for (int32_t j = 0; j < targets; ++j) lister_start_[j + 1] += lister_start_[j];
    lister_.resize(total);
    std::vector<int64_t> fill(lister_start_.begin(), lister_start_.end() - 1);
    for (size_t e = 0; e < total; ++e) lister_[fill[list.target[e]]++] = list.source_of(static_cast<int64_t>(e));
  }
};

}  // namespace di
