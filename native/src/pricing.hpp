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

// Block search (Kelly & O'Neill) with blocks of one source, whose list shares one
// potential: from where the last search stopped, the first source with an eligible arc
// enters its most violating one.
class BlockSearchPricing {
 public:
  template <class BestInList>
  int64_t find_entering_arc(const Shortlist& list, BestInList best_in_list) {
    if (list.empty()) return -1;
    for (int32_t seen = 0; seen < list.sources; ++seen) {
      const int64_t entry = best_in_list(next_source_);
      advance(list);
      if (entry >= 0) return entry;
    }
    return -1;
  }
  // The same search with a second thread (`partner`, see ScanPartner) sharing it after
  // the first `alone` sources: the same entering arc, in about half the time when a
  // search has many sources to price.
  template <class BestInList, class Partner>
  int64_t find_entering_arc_shared(const Shortlist& list, BestInList best_in_list, Partner& partner, int32_t alone) {
    if (list.empty()) return -1;
    const int32_t n = list.sources;
    for (int32_t seen = 0; seen < std::min(alone, n); ++seen) {
      const int64_t entry = best_in_list(next_source_);
      advance(list);
      if (entry >= 0) return entry;
    }
    if (alone >= n) return -1;
    const auto found = partner.first_eligible(next_source_, n - alone, n);
    const int64_t step = found.entry >= 0 ? found.offset + 1 : n - alone;  // none: a whole cycle, back to the start
    next_source_ = static_cast<int32_t>((static_cast<int64_t>(next_source_) + step) % n);
    return found.entry;
  }
  // The source the next search starts from, and a step past it (the event rule's sweeps
  // continue from the same place).
  int32_t next_source() const { return next_source_; }
  void advance(const Shortlist& list) {
    if (++next_source_ == list.sources) next_source_ = 0;
  }

 private:
  int32_t next_source_ = 0;
};

// Two threads pricing one block search: from `start`, the pivoting thread prices the
// sources at even offsets and the partner those at odd offsets, each stopping at its first
// eligible source or once it is past the other's; the search's answer is the first of the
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

  // The first eligible of the `count` sources from `start` on (wrapping at `sources`).
  Found first_eligible(int32_t start, int32_t count, int32_t sources) {
    start_ = start, count_ = count, sources_ = sources;
    partner_found_.store(kNone, std::memory_order_relaxed);
    mine_found_.store(kNone, std::memory_order_relaxed);
    const int64_t epoch = epoch_.fetch_add(1, std::memory_order_release) + 1;
    Found mine{kNone, -1};
    for (int64_t k = 0; k < count; k += 2) {
      if (k > partner_found_.load(std::memory_order_acquire)) break;
      const int64_t entry = owner_.best_in_list_of(wrap(k));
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
  int32_t start_ = 0, count_ = 0, sources_ = 0;  // written before epoch_ is raised
  int64_t partner_entry_ = -1;       // written before partner_found_
  std::atomic<int64_t> epoch_{0}, done_{0}, partner_found_{kNone}, mine_found_{kNone};
  std::atomic<bool> quit_{false};
  std::thread thread_;

  int32_t wrap(int64_t k) const { return static_cast<int32_t>((start_ + k) % sources_); }

  void serve() {
    for (int64_t seen = 0;;) {
      int64_t epoch;
      while ((epoch = epoch_.load(std::memory_order_acquire)) == seen) DI_SPIN_PAUSE();
      seen = epoch;
      if (quit_.load(std::memory_order_relaxed)) return;
      for (int64_t k = 1; k < count_; k += 2) {
        if (k > mine_found_.load(std::memory_order_relaxed)) break;
        const int64_t entry = owner_.best_in_list_of(wrap(k));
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
  int64_t find_entering_arc(const Shortlist& list, BlockSearchPricing& sweep, BestInList best_in_list) {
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
      const int32_t i = sweep.next_source();
      sweep.advance(list);
      --sweep_left_;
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
    sweep_left_ = list.sources;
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
  int32_t sweep_left_ = 0;  // lists a sweep has still to price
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
