// Primal network simplex for the transportation problem on the implicit complete
// bipartite graph (sources -> targets), written for this project from the textbook
// algorithm (Ahuja, Magnanti & Orlin, ch. 11; Cunningham's strongly feasible trees;
// Kelly & O'Neill's block search pricing).
//
// Design:
//  * Masses are converted to 64-bit fixed point with an exact common total, so flow
//    updates, ratio tests and degeneracy decisions are exact integer arithmetic.
//  * Arcs are never stored. Pricing scans a shortlist (the k cheapest targets of every
//    source under the current duals, cost cached) with block search (in the last rounds,
//    only the lists a pivot can have changed); when the shortlist has no eligible arc, a
//    pricing pass over all n*m pairs (both cores) refreshes it.
//    For geometric costs that pass is a branch-and-bound search in a k-d tree over the
//    targets (cost lower bound to a box + least target potential in it), which skips
//    whole regions that provably hold no better arc; for dense costs it is a plain scan.
//    The solve ends only when such a pass finds no violating pair: the optimum is
//    certified over all pairs, not just the shortlist.
//  * The initial basis is a star on an artificial root (source->root cost 0,
//    root->target cost M > max cost), so it starts strongly feasible; the leaving-arc
//    rule keeps it strongly feasible, which rules out cycling on degenerate pivots.
//  * The tree is kept as its Euler tour cut into blocks with one potential offset each (the
//    idea of Euler-tour trees; Tarjan 1997 applied them to the network simplex), so a pivot
//    shifts and re-hangs a subtree in about sqrt(n) steps instead of walking it.
#pragma once

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "kdtree.hpp"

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

template <class Body>
void parallel_rows(int32_t count, int threads, Body body) {
  if (threads <= 1 || count < 256) {
    body(0, count, 0);
    return;
  }
  std::vector<std::thread> pool;
  const int32_t chunk = (count + threads - 1) / threads;
  for (int t = 1; t < threads; ++t) {
    const int32_t lo = std::min(count, t * chunk), hi = std::min(count, (t + 1) * chunk);
    pool.emplace_back([=, &body] { body(lo, hi, t); });
  }
  body(0, std::min(count, chunk), 0);
  for (auto& th : pool) th.join();
}

// The k entries of least key offered so far (k is small; replacements are rare).
struct TopK {
  int k, size = 0, worst = 0;
  std::vector<double> key, cost;
  std::vector<int32_t> idx;
  explicit TopK(int k_) : k(k_), key(k_), cost(k_), idx(k_) {}
  void clear() { size = 0, worst = 0; }
  double threshold() const { return size < k ? std::numeric_limits<double>::infinity() : key[worst]; }
  void offer(double kv, double c, int32_t j) {
    if (size < k) {
      key[size] = kv, cost[size] = c, idx[size] = j;
      if (++size == k) find_worst();
    } else if (kv < key[worst]) {
      key[worst] = kv, cost[worst] = c, idx[worst] = j;
      find_worst();
    }
  }
  void find_worst() { worst = static_cast<int>(std::max_element(key.begin(), key.begin() + size) - key.begin()); }
  void write(int32_t* out_j, double* out_c) const {
    for (int q = 0; q < k; ++q) out_j[q] = idx[q < size ? q : 0], out_c[q] = cost[q < size ? q : 0];
  }
};

template <class Cost>
class TransportSimplex {
 public:
  // `tree`, when given, is a k-d tree over the targets' embedded points whose positions
  // are the target indices (targets renumbered in tree order); `source_tree` the same over
  // the sources (needed with `tree`).
  // `warm` (optional): arcs (active source, active target) of a feasible forest, with
  // their masses in the units of `supply`/`demand` (not rounded yet).
  struct WarmArc {
    int32_t i, j;
    double mass;
  };
  TransportSimplex(const Cost& cost, int32_t ns, int32_t mt, std::vector<int64_t> supply,
                   std::vector<int64_t> demand, const Options& opt, Control* ctl, KdTree* tree = nullptr,
                   KdTree* source_tree = nullptr, std::vector<double> guide = {},
                   const std::vector<WarmArc>& warm = {})
      : c_(cost), ns_(ns), mt_(mt), root_(ns + mt), opt_(opt), ctl_(ctl), tree_(tree), source_tree_(source_tree),
        guide_(std::move(guide)) {
    threads_ = opt.threads > 0 ? opt.threads : std::max(1u, std::thread::hardware_concurrency());
    cost_scale_ = std::max(c_.upper_bound(), std::numeric_limits<double>::min());
    if (!std::isfinite(cost_scale_)) throw InputError("costs must be finite");
    // Potentials are sums of costs along tree paths of up to n + m arcs, and the artificial
    // arcs cost twice the largest: both must stay finite.
    if (cost_scale_ > std::numeric_limits<double>::max() / (8.0 * (static_cast<double>(ns) + mt + 1)))
      throw InputError("the largest cost times (n + m) overflows the dual potentials; rescale the costs");
    // Any M above the largest cost drives the artificial flow out (a root path i->root->j
    // can always be replaced by the arc i->j); a small M keeps the potentials accurate.
    big_m_ = 2.0 * cost_scale_;
    tol_ = opt.tolerance;
    init_tree(supply, demand);
    // A warm start that fails leaves the star untouched; one that succeeds builds its tour.
    if (warm.empty() || !warm_start(warm, supply, demand)) recompute_potentials();
  }

  bool warm_started() const { return warm_started_; }

  Status run() {
    start_ = std::chrono::steady_clock::now();
    for (;;) {
      if (ctl_) ctl_->phase.store(rounds_ == 0 ? 1 : 3);
      if (rounds_ > 0) recompute_potentials();
      const int64_t violating = refresh_shortlist();
      ++rounds_;
      if (ctl_) ctl_->rounds.store(rounds_), ctl_->violations.store(violating);
      if (violating < 0) return CANCELLED;
      if (violating == 0) break;  // a full pass over all pairs found no violation
      if (out_of_time()) return TIME_LIMIT;
      if (ctl_) ctl_->phase.store(2);
      start_events(rounds_ > 1 && few_violators());
      for (int64_t k; (k = events_ ? price_dirty() : price_shortlist()) >= 0;) {
        pivot(static_cast<int32_t>(k / per_source_), cand_j_[k], cand_c_[k]);
        ++iterations_;
        if (opt_.max_iterations > 0 && iterations_ >= opt_.max_iterations) return ITERATION_LIMIT;
        if ((iterations_ & 1023) == 0) {
          if (ctl_) {
            ctl_->iterations.store(iterations_);
            if (ctl_->cancel.load()) return CANCELLED;
          }
          if (out_of_time()) return TIME_LIMIT;
        }
      }
    }
    recompute_potentials();
    if (ctl_) ctl_->iterations.store(iterations_), ctl_->phase.store(4);
    return OPTIMAL;
  }

  int64_t iterations() const { return iterations_; }
  int64_t rounds() const { return rounds_; }

  // Basic arcs with positive flow, as (active source, active target, fixed-point flow).
  template <class Emit>
  void for_each_flow(Emit emit) const {
    for (int32_t v = 0; v < root_; ++v) {
      const int32_t par = parent_[v];
      if (par == root_ || flow_[v] == 0) continue;
      if (v < ns_) emit(v, par - ns_, flow_[v]);
      else emit(par, v - ns_, flow_[v]);
    }
  }
  bool artificial_flow_left() const {
    for (int32_t v = 0; v < root_; ++v)
      if (parent_[v] == root_ && flow_[v] != 0) return true;
    return false;
  }
  double potential(int32_t node) const { return pi_[node]; }
  const Cost& cost() const { return c_; }

 private:
  const Cost& c_;
  int32_t ns_, mt_, root_;
  Options opt_;
  Control* ctl_;
  KdTree* tree_;
  KdTree* source_tree_;
  std::vector<double> guide_;  // optional target heights that choose the static candidates
  int threads_ = 1;
  double cost_scale_ = 1.0, big_m_ = 3.0, tol_ = 0.0;
  int64_t iterations_ = 0, rounds_ = 0;
  bool warm_started_ = false;
  std::chrono::steady_clock::time_point start_;

  // Spanning tree: parent, flow on the arc to the parent, potential.
  // The orientation of a node's tree arc is implied by its side: a source's arc points
  // to its parent (source -> target or source -> root), a target's arc points to it.
  std::vector<int32_t> parent_;
  std::vector<int64_t> flow_;
  // The potential of node v is pi_[v] + btag_[block of v's token] (the tour below); the
  // reduced cost of arc a->b is c_ab - pi(a) + pi(b). After recompute_potentials every tag
  // is zero and pi_ holds the potentials themselves.
  std::vector<double> pi_;
  // |pi| at the last recompute (exact there, in double-double): rounding noise in a reduced
  // cost is a few ulps of |c| + mag[a] + mag[b] + 2 shift_budget_.
  std::vector<double> mag_;
  std::vector<double> pi_low_;  // low words of the double-double potentials (recompute only)
  double shift_budget_ = 0.0;   // sum of |shift| of the pivots since the last recompute
  std::vector<int64_t> mark_;   // apex search: which end's climb passed a node, by pivot
  int64_t stamp_ = 0;

  // Shortlist of candidate arcs with cached costs.
  // Source i's candidates are entries [i * per_source_, (i + 1) * per_source_).
  std::vector<int32_t> cand_j_;
  std::vector<double> cand_c_;
  int32_t per_source_ = 0;
  int32_t cand_pos_ = 0;  // the source where the next block search starts

  // Event pricing, for the last rounds: there a pricing pass finds only a few violating
  // sources, and each pivot then makes a few new arcs eligible somewhere, which the block
  // search found by sweeping thousands of lists per pivot (measured on a DOTmark-style
  // CauchyDensity 128^2 pair: 3,400 lists per pivot over 9 such rounds, two thirds of
  // its fine level's time). A pivot lowers reduced costs only on
  // arcs that leave the moved subtree (when its potentials rise) or enter it (when they
  // fall), so only the lists of the subtree's sources, or of the sources listing its
  // targets, can gain an eligible arc: those sources are marked dirty and only dirty lists
  // are priced. The round starts with the pass's violating sources dirty, which are then
  // the only ones with an eligible arc anywhere.
  bool events_ = false;
  std::vector<int32_t> violators_;           // sources found violating by the last pass
  std::vector<int32_t> dirty_;               // sources whose lists may hold an eligible arc (a queue)
  size_t dirty_head_ = 0;
  int32_t sweep_left_ = 0;                    // lists a sweep has still to price (every list may have gained)
  std::vector<char> is_dirty_;
  std::vector<int64_t> lister_start_;         // per target, the sources listing it
  std::vector<int32_t> lister_;
  // The index is rebuilt after the first pass (which writes every list) and once more
  // lists were rewritten than there are sources; otherwise the lists light passes rewrote
  // are added as extra entries (per target, a chain through extra_next_), and the entries
  // of their old lists stay: a needless mark is harmless.
  bool listers_stale_ = true;
  std::vector<int32_t> rewritten_;            // sources whose lists changed since then
  std::vector<int32_t> extra_head_, extra_next_, extra_source_;
  // Light passes skip what moved together. Since the last pass an arc's reduced cost has
  // changed by the rise of its target's potential less that of its source, so where no
  // target of a k-d node rose less than the source, the node's arcs are no worse than then.
  // What "no worse" needs to certify: settle_err_[i] bounds how far below zero the exact
  // reduced costs of source i's arcs could be at the last pass (from the least key its
  // search found, and its rounding; what it skipped then carries its bound on, plus the
  // rounding of the rises). Nodes are skipped only while that bound stays below the
  // pricing tolerance, so a skipping pass that finds nothing certifies as a full one.
  std::vector<double> pass_pi_;         // the potentials at the last pass
  std::vector<double> least_rise_;      // per k-d node, its targets' least rise since then
  std::vector<double> settle_err_;      // per source (infinite: it violated, or no pass yet)
  std::vector<char> settled_;           // per source: unmoved since the last pass, bound small
  std::vector<int32_t> fallen_;         // the targets whose potentials fell since then
  std::vector<double> source_heights_;  // -pi_s, for the search from the fallen targets

  bool out_of_time() const {
    if (opt_.max_seconds <= 0) return false;
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    return s > opt_.max_seconds;
  }

  // ---- The tree as an Euler tour in blocks ----
  // A pivot shifts the potentials of a whole subtree (on non-degenerate problems ~10 % of
  // the tree, measured), and walking it dominated the solve. Here the tree is kept as its
  // Euler tour: a sequence of tokens, one per node (v) and two per tree arc, down(v) when the
  // tour enters v from its parent and up(v) when it returns, so that a subtree is the run
  // from its root's down token to its up token. The sequence is cut into blocks of at most
  // block_ tokens with one potential offset (tag) each: shifting a subtree is one tag per
  // block, and re-hanging it (cut, re-root at the entering node, insert) splits and merges a
  // few blocks. A pivot then costs O(cycle + block_ + subtree / block_) instead of
  // O(subtree). Adjacent blocks hold more than block_ tokens together (merged otherwise).
  struct TokenPlace {
    int32_t blk, idx;
  };
  std::vector<TokenPlace> place_;  // per token: node v, down(v) = N + v, up(v) = 2N + v
  std::vector<int32_t> items_;     // block b's tokens at [b * block_, b * block_ + bsize_[b])
  std::vector<int32_t> bsize_, bnext_, bprev_, free_blocks_;
  std::vector<double> btag_;
  std::vector<int32_t> stem_;
  std::vector<TokenPlace> stem_down_, stem_up_;
  int32_t block_ = 64;

  int32_t down_token(int32_t v) const { return nodes_count() + v; }
  int32_t up_token(int32_t v) const { return 2 * nodes_count() + v; }
  double pi(int32_t v) const { return pi_[v] + btag_[place_[v].blk]; }

  int32_t new_block() {
    int32_t b;
    if (!free_blocks_.empty()) {
      b = free_blocks_.back();
      free_blocks_.pop_back();
    } else {
      b = static_cast<int32_t>(bsize_.size());
      bsize_.push_back(0), bnext_.push_back(-1), bprev_.push_back(-1), btag_.push_back(0.0);
      items_.resize(items_.size() + block_);
    }
    bsize_[b] = 0, bnext_[b] = bprev_[b] = -1, btag_[b] = 0.0;
    return b;
  }
  int32_t* block_items(int32_t b) { return items_.data() + static_cast<size_t>(b) * block_; }
  void put(int32_t b, int32_t k, int32_t token) {
    block_items(b)[k] = token;
    place_[token] = {b, k};
  }
  void link_blocks(int32_t a, int32_t b) {  // a then b (either may be -1)
    if (a >= 0) bnext_[a] = b;
    if (b >= 0) bprev_[b] = a;
  }
  // Makes `token` the first of its block (the tokens from it on move to a new block with
  // the same tag, so no potential changes); returns that block.
  int32_t split_before(int32_t token) {
    const TokenPlace at = place_[token];
    if (at.idx == 0) return at.blk;
    const int32_t nb = new_block();
    btag_[nb] = btag_[at.blk];
    const int32_t count = bsize_[at.blk] - at.idx;
    for (int32_t k = 0; k < count; ++k) put(nb, k, block_items(at.blk)[at.idx + k]);
    bsize_[nb] = count;
    bsize_[at.blk] = at.idx;
    link_blocks(nb, bnext_[at.blk]);
    link_blocks(at.blk, nb);
    return nb;
  }
  // Makes `token` the last of its block; returns that block.
  int32_t split_after(int32_t token) {
    const TokenPlace at = place_[token];
    if (at.idx + 1 < bsize_[at.blk]) split_before(block_items(at.blk)[at.idx + 1]);
    return at.blk;
  }
  // Moves the block after b into b when both fit in one (potentials kept: each node token
  // takes the difference of the two tags).
  void merge_next(int32_t b) {
    const int32_t y = bnext_[b];
    if (y < 0 || bsize_[b] + bsize_[y] > block_) return;
    const double d = btag_[y] - btag_[b];
    const int32_t base = bsize_[b], count = bsize_[y], nodes = nodes_count();
    for (int32_t k = 0; k < count; ++k) {
      const int32_t token = block_items(y)[k];
      if (token < nodes) pi_[token] += d;
      put(b, base + k, token);
    }
    bsize_[b] += count;
    link_blocks(b, bnext_[y]);
    bsize_[y] = -1;
    free_blocks_.push_back(y);
  }
  void tidy(int32_t b) {
    if (b < 0 || bsize_[b] < 0) return;
    if (bprev_[b] >= 0) {
      const int32_t a = bprev_[b];
      merge_next(a);
      if (bsize_[b] < 0) b = a;
    }
    merge_next(b);
  }

  // Re-hangs the subtree of stem_.back() (the node whose tree arc leaves) from p by the
  // entering arc (p, stem_[0]), re-rooted at stem_[0], and shifts its potentials.
  void retour(int32_t p, double shift) {
    const int32_t w = stem_.back(), q = stem_.front();
    // Cut w's tour out, its down and up tokens in blocks of their own.
    split_before(down_token(w));
    const int32_t sd = split_after(down_token(w));
    split_before(up_token(w));
    const int32_t su = split_after(up_token(w));
    const int32_t before = bprev_[sd], after = bnext_[su];
    link_blocks(before, after);
    // Re-root it at q: the tour rotated to start at q's token.
    const int32_t bq = split_before(q);
    const int32_t first = bnext_[sd], last = bprev_[su];
    if (bq != first) {
      const int32_t end_of_rest = bprev_[bq];
      link_blocks(sd, bq);
      link_blocks(last, first);
      link_blocks(end_of_rest, su);
    }
    int64_t tokens = 0;
    for (int32_t b = bnext_[sd]; b != su; b = bnext_[b]) btag_[b] += shift, tokens += bsize_[b];
    if (events_) {
      // Rising, its sources are marked (a walk over its tokens); falling, every source that
      // lists one of its targets (about tokens / 6 targets, per_source_ listers each). Where
      // that costs more than marking every source, every list is due instead: a sweep after
      // the marked ones, from where the last sweep stopped (marking all of them, in index
      // order, cost 16k marks per such pivot and restarted at source 0 every time).
      const int64_t work = shift > 0 ? tokens / 2 : tokens / 6 * per_source_;
      if (work > ns_) {
        sweep_left_ = ns_;
      } else {
        for (int32_t b = bnext_[sd]; b != su; b = bnext_[b]) {
          const int32_t* items = block_items(b);
          for (int32_t k = 0, nodes = nodes_count(); k < bsize_[b]; ++k)
            if (items[k] < nodes) moved(items[k], shift);
        }
      }
    }
    // Along the stem the arcs turn round: the tokens of stem_[i]'s arc to stem_[i+1] now
    // belong to stem_[i+1] (down and up swapped), and w's freed tokens become q's.
    const size_t k = stem_.size() - 1;
    stem_down_.resize(k), stem_up_.resize(k);
    for (size_t h = 0; h < k; ++h) stem_down_[h] = place_[down_token(stem_[h])], stem_up_[h] = place_[up_token(stem_[h])];
    put(sd, 0, down_token(q));
    put(su, 0, up_token(q));
    for (size_t h = 0; h < k; ++h) {
      put(stem_up_[h].blk, stem_up_[h].idx, down_token(stem_[h + 1]));
      put(stem_down_[h].blk, stem_down_[h].idx, up_token(stem_[h + 1]));
    }
    // Insert it right after p's token (a place where the tour is at p).
    const int32_t bp = split_after(p);
    const int32_t next = bnext_[bp];
    link_blocks(bp, sd);
    link_blocks(su, next);
    tidy(before);
    tidy(sd);
    tidy(su);
    tidy(first);
  }

  // The tour of the tree in parent_ (children in any order), in fresh blocks with zero tags,
  // and the potentials summed along it (see recompute_potentials).
  template <class Visit>
  void build_tour(Visit visit) {
    const int32_t nodes = nodes_count();
    std::vector<int32_t> start(nodes + 1, 0), child(nodes > 0 ? nodes - 1 : 0);
    for (int32_t v = 0; v < nodes; ++v)
      if (v != root_) ++start[parent_[v] + 1];
    for (int32_t v = 0; v < nodes; ++v) start[v + 1] += start[v];
    std::vector<int32_t> fill(start.begin(), start.end() - 1);
    for (int32_t v = 0; v < nodes; ++v)
      if (v != root_) child[fill[parent_[v]]++] = v;
    bsize_.clear(), bnext_.clear(), bprev_.clear(), btag_.clear(), free_blocks_.clear(), items_.clear();
    place_.assign(3 * static_cast<size_t>(nodes), {-1, -1});
    int32_t cur = new_block();
    auto append = [&](int32_t token) {
      if (bsize_[cur] == block_) {
        const int32_t nb = new_block();
        link_blocks(cur, nb);
        cur = nb;
      }
      put(cur, bsize_[cur]++, token);
    };
    // Depth-first, parents before children; `fill` is reused as each node's next child.
    for (int32_t v = 0; v < nodes; ++v) fill[v] = start[v];
    std::vector<int32_t> stack{root_};
    append(root_);
    while (!stack.empty()) {
      const int32_t v = stack.back();
      if (fill[v] < start[v + 1]) {
        const int32_t c = child[fill[v]++];
        append(down_token(c));
        visit(c);
        append(c);
        stack.push_back(c);
      } else {
        stack.pop_back();
        if (v != root_) append(up_token(v));
      }
    }
  }

  void init_tree(const std::vector<int64_t>& supply, const std::vector<int64_t>& demand) {
    const int32_t nodes = root_ + 1;
    // Blocks of ~sqrt(tokens)/4: a pivot's splits and merges cost ~block_, its subtree
    // shift ~(subtree tokens)/block_, and subtrees are ~10 % of the tree.
    block_ = std::max<int32_t>(32, static_cast<int32_t>(std::sqrt(3.0 * nodes) / 4.0));
    parent_.assign(nodes, -1);
    flow_.assign(nodes, 0);
    pi_.assign(nodes, 0.0);
    mag_.assign(nodes, 0.0);
    mark_.assign(nodes, 0);
    for (int32_t v = root_ - 1; v >= 0; --v) {
      parent_[v] = root_;
      if (v < ns_) flow_[v] = supply[v];
      else flow_[v] = demand[v - ns_];
    }
  }

  // A strongly feasible spanning tree from a feasible plan's support: each component hangs
  // from the root by one artificial arc that carries its fixed-point rounding residual (a
  // source -> root arc with positive flow, or a root -> target arc with non-negative flow:
  // zero flows then all point away from the root). Flows are recomputed in exact integers
  // from the leaves inwards along a BFS tree of each component; where a node cannot pass a
  // positive flow on (tiny masses next to dropped noise) its arc is cut and both parts hang
  // from the root. Returns false after too many cuts; the solve then starts cold.
  bool warm_start(const std::vector<WarmArc>& warm, const std::vector<int64_t>& supply,
                  const std::vector<int64_t>& demand) {
    const int32_t nodes = root_;
    double top = 0.0;
    for (const WarmArc& w : warm) top = std::max(top, w.mass);
    // Masses far below the largest are rounding noise of the caller's refinement (slivers
    // where two lists of cumulative sums meet): dropped, the component splits, and the root
    // arcs absorb the difference.
    const double floor = top * 1e-9;
    std::vector<int32_t> degree(nodes, 0);
    for (const WarmArc& w : warm)
      if (w.mass > floor) ++degree[w.i], ++degree[ns_ + w.j];
    std::vector<int32_t> start(nodes + 1, 0);
    for (int32_t v = 0; v < nodes; ++v) start[v + 1] = start[v] + degree[v];
    std::vector<int32_t> adj(start[nodes]), fill(start.begin(), start.end() - 1);
    for (const WarmArc& w : warm)
      if (w.mass > floor) adj[fill[w.i]++] = ns_ + w.j, adj[fill[ns_ + w.j]++] = w.i;
    std::vector<char> cut(adj.size(), 0);  // arcs removed where the integer flows did not fit
    auto remove_arc = [&](int32_t u, int32_t v) {
      for (int32_t e = start[u]; e < start[u + 1]; ++e)
        if (adj[e] == v) cut[e] = 1;
      for (int32_t e = start[v]; e < start[v + 1]; ++e)
        if (adj[e] == u) cut[e] = 1;
    };
    auto marginal = [&](int32_t v) { return v < ns_ ? supply[v] : demand[v - ns_]; };
    std::vector<int32_t> bfs_parent(nodes, -2), order, comp;
    std::vector<int64_t> rem(nodes), arc_flow(nodes, 0);
    order.reserve(nodes);
    int64_t cuts = 0;
    std::vector<int32_t> pending;
    for (int32_t first_seed = 0; first_seed < nodes; ++first_seed) {
      pending.push_back(first_seed);
      while (!pending.empty()) {
        const int32_t seed = pending.back();
        pending.pop_back();
        if (bfs_parent[seed] != -2) continue;
        // The component of the seed and its imbalance (fixed-point rounding of the sides).
        comp.clear();
        comp.push_back(seed);
        bfs_parent[seed] = -1;
        int64_t delta = 0;
        for (size_t h = 0; h < comp.size(); ++h) {
          const int32_t v = comp[h];
          delta += v < ns_ ? marginal(v) : -marginal(v);
          for (int32_t e = start[v]; e < start[v + 1]; ++e)
            if (!cut[e] && bfs_parent[adj[e]] == -2) bfs_parent[adj[e]] = -1, comp.push_back(adj[e]);
        }
        // It hangs from the root through its largest node of the side the residual needs.
        int32_t attach = -1;
        for (int32_t v : comp)
          if ((delta > 0) == (v < ns_) && (attach < 0 || marginal(v) > marginal(attach))) attach = v;
        if (attach < 0) return false;
        const size_t first = order.size();
        order.push_back(attach);
        for (int32_t v : comp) bfs_parent[v] = -3;
        bfs_parent[attach] = -1;
        for (size_t h = first; h < order.size(); ++h) {
          const int32_t v = order[h];
          for (int32_t e = start[v]; e < start[v + 1]; ++e)
            if (!cut[e] && bfs_parent[adj[e]] == -3) bfs_parent[adj[e]] = v, order.push_back(adj[e]);
        }
        // A support with cycles still gives a spanning tree here (the BFS tree): the arcs it
        // leaves out are simply not in the basis.
        for (int32_t v : comp) rem[v] = marginal(v);
        int32_t failed = -1;
        for (size_t h = order.size(); h-- > first + 1;) {
          const int32_t v = order[h];
          if (rem[v] <= 0) {
            failed = v;
            break;
          }
          arc_flow[v] = rem[v];
          rem[bfs_parent[v]] -= rem[v];
        }
        if (failed < 0) {
          arc_flow[attach] = rem[attach];  // >= 0 (> 0 for a source): the component's residual
          continue;
        }
        // The flows below this node do not fit it (small masses next to dropped noise): cut
        // its arc to the parent and do the component again, as two.
        if (++cuts > 1000) return false;
        remove_arc(failed, bfs_parent[failed]);
        order.resize(first);
        for (int32_t v : comp) bfs_parent[v] = -2;
        pending.push_back(failed);
        pending.push_back(seed);
      }
    }
    // Install the tree: the forest's arcs, and one root arc per component.
    for (size_t h = order.size(); h-- > 0;) {
      const int32_t v = order[h];
      parent_[v] = bfs_parent[v] < 0 ? root_ : bfs_parent[v];
      flow_[v] = arc_flow[v];
    }
    parent_[root_] = -1;
    recompute_potentials();
    warm_started_ = true;
    return true;
  }

  double tree_arc_cost(int32_t v) const {
    const int32_t par = parent_[v];
    if (par == root_) return v < ns_ ? 0.0 : big_m_;
    return v < ns_ ? c_(v, par - ns_) : c_(par, v - ns_);
  }

  // Potentials from the tree, summed along each root path in double-double arithmetic:
  // a path of thousands of large costs of alternating sign would otherwise lose digits in
  // proportion to its length, and the reduced costs near zero that decide optimality are
  // differences of such sums. Each result is then within an ulp of the exact sum, so its
  // noise bound is just its own magnitude. The tour is rebuilt with it (zero tags).
  void recompute_potentials() {
    shift_budget_ = 0.0;
    pi_[root_] = 0.0;
    mag_[root_] = 0.0;
    pi_low_.assign(nodes_count(), 0.0);
    build_tour([&](int32_t v) {
      const int32_t par = parent_[v];
      const double c = v < ns_ ? tree_arc_cost(v) : -tree_arc_cost(v);
      const double hi = pi_[par], s = hi + c;
      const double bb = s - hi, err = (hi - (s - bb)) + (c - bb);  // TwoSum: s + err = hi + c
      const double low = pi_low_[par] + err;
      const double sum = s + low;
      pi_[v] = sum;
      pi_low_[v] = low - (sum - s);
      mag_[v] = std::fabs(sum);
    });
  }
  int32_t nodes_count() const { return root_ + 1; }

  // Block search over the shortlist with blocks of one source (one potential for its
  // whole list): from where the last search stopped, the first source whose list holds an
  // eligible arc enters its most negative one; -1 when no shortlist arc is eligible.
  // Blocks of one source beat the earlier ~sqrt(arcs)/4 on the DOTmark-style classes
  // (128^2: 3-5 % faster, 256^2: 10-13 %) and tie on random masses.
  int64_t price_shortlist() {
    if (cand_j_.empty()) return -1;
    int32_t i = cand_pos_;
    for (int32_t seen = 0; seen < ns_; ++seen) {
      const int64_t k = best_in_list(i);
      if (++i == ns_) i = 0;
      if (k >= 0) {
        cand_pos_ = i;
        return k;
      }
    }
    return -1;
  }
  // The most negative eligible arc of source i's list, or -1.
  int64_t best_in_list(int32_t i) const {
    const double pu = pi(i), mu = mag_[i];
    const size_t base = static_cast<size_t>(i) * per_source_;
    double best = 0.0;
    int64_t best_k = -1;
    for (int32_t q = 0; q < per_source_; ++q) {
      const int32_t b = ns_ + cand_j_[base + q];
      const double c = cand_c_[base + q];
      const double r = c - pu + pi(b);
      if (r < best && violates(r, c, mu, mag_[b])) best = r, best_k = static_cast<int64_t>(base + q);
    }
    return best_k;
  }

  void mark_dirty(int32_t i) {
    if (!is_dirty_[i]) is_dirty_[i] = 1, dirty_.push_back(i);
  }
  // Event pricing for this round or not; when on, the reverse lists are brought up to date
  // (rebuilt when stale, else the rewritten lists chained in) and the pass's violating
  // sources are the dirty ones.
  void start_events(bool on) {
    events_ = on;
    if (!on) return;
    if (!listers_stale_) {
      const int ks = static_candidates();
      for (int32_t i : rewritten_) {
        const size_t base = static_cast<size_t>(i) * per_source_;
        for (int32_t q = ks; q < per_source_; ++q) {
          const int32_t j = cand_j_[base + q];
          extra_next_.push_back(extra_head_[j]);
          extra_source_.push_back(i);
          extra_head_[j] = static_cast<int32_t>(extra_source_.size() - 1);
        }
      }
    } else {
      build_listers();
    }
    rewritten_.clear();
    is_dirty_.assign(ns_, 0);
    dirty_.clear();
    dirty_head_ = 0;
    sweep_left_ = 0;
    for (int32_t i : violators_) mark_dirty(i);
  }
  void build_listers() {
    listers_stale_ = false;
    extra_head_.assign(mt_, -1);
    extra_next_.clear();
    extra_source_.clear();
    const size_t total = cand_j_.size();
    lister_start_.assign(mt_ + 1, 0);
    for (size_t e = 0; e < total; ++e) ++lister_start_[cand_j_[e] + 1];
    // (counts first, then their prefix sums: the CSR of the transposed lists)
    for (int32_t j = 0; j < mt_; ++j) lister_start_[j + 1] += lister_start_[j];
    lister_.resize(total);
    std::vector<int64_t> fill(lister_start_.begin(), lister_start_.end() - 1);
    for (size_t e = 0; e < total; ++e) lister_[fill[cand_j_[e]]++] = static_cast<int32_t>(e / per_source_);
  }
  // The best eligible arc of the first dirty source that has one (FIFO), or -1.
  int64_t price_dirty() {
    while (dirty_head_ < dirty_.size()) {
      const int32_t i = dirty_[dirty_head_++];
      is_dirty_[i] = 0;
      const int64_t k = best_in_list(i);
      if (k >= 0) {
        if (dirty_head_ > 4096 && 2 * dirty_head_ > dirty_.size()) {
          dirty_.erase(dirty_.begin(), dirty_.begin() + static_cast<std::ptrdiff_t>(dirty_head_));
          dirty_head_ = 0;
        }
        mark_dirty(i);  // its list may hold more
        return k;
      }
    }
    dirty_.clear();
    dirty_head_ = 0;
    // Then the sweep, where one is due: from where the last one stopped, as the block search.
    while (sweep_left_ > 0) {
      const int32_t i = cand_pos_;
      if (++cand_pos_ == ns_) cand_pos_ = 0;
      --sweep_left_;
      const int64_t k = best_in_list(i);
      if (k >= 0) {
        mark_dirty(i);
        return k;
      }
    }
    return -1;
  }
  // A node of the subtree a pivot just moved by `shift`: mark the lists that may have
  // gained an eligible arc.
  void moved(int32_t v, double shift) {
    if (v < ns_) {
      if (shift > 0) mark_dirty(v);
    } else if (shift < 0) {
      const int32_t j = v - ns_;
      for (int64_t e = lister_start_[j]; e < lister_start_[j + 1]; ++e) mark_dirty(lister_[e]);
      for (int32_t e = extra_head_[j]; e >= 0; e = extra_next_[e]) mark_dirty(extra_source_[e]);
    }
  }

  // One pass over all pairs (both cores). Each source keeps `ks` static candidates (its
  // cheapest targets, chosen in the first pass) and `kd` = 32 dynamic ones: its arcs of least
  // reduced cost under the current duals. Returns the number of sources that still have a
  // violating arc (0 certifies optimality over all pairs), or -1 when cancelled.
  int static_candidates() const { return std::max(1, std::min<int>(opt_.shortlist > 0 ? opt_.shortlist : 16, mt_)); }
  int dynamic_candidates() const { return std::max(1, std::min<int>(32, mt_)); }

  // Returns true on the first pass (the shortlist was just allocated).
  bool allocate_shortlist() {
    if (!cand_j_.empty()) return false;
    per_source_ = static_candidates() + dynamic_candidates();
    const size_t total = static_cast<size_t>(ns_) * per_source_;
    cand_j_.assign(total, 0);
    cand_c_.assign(total, 0.0);
    return true;
  }

  // mu, mv: the magnitudes of the two potentials at the last recompute; pivots since then
  // have moved them by at most shift_budget_ (each pivot adds its |shift| to it).
  bool violates(double r, double c, double mu, double mv) const {
    return r < 0 && r < -tol_ * (std::fabs(c) + mu + mv + 2.0 * shift_budget_);
  }

  int64_t refresh_shortlist() {
    if constexpr (Cost::kPrunable) {
      if (tree_) return refresh_by_tree();
    }
    return refresh_by_scan();
  }

  int64_t refresh_by_scan() {
    const int ks = static_candidates(), kd = dynamic_candidates(), k = ks + kd;
    const bool first = allocate_shortlist();
    listers_stale_ = true;
    std::atomic<bool> cancelled{false};
    std::vector<std::vector<int32_t>> bad_sources(threads_);
    parallel_rows(ns_, threads_, [&](int32_t lo, int32_t hi, int t) {
      const double* piv = pi_.data() + ns_;
      const double* magv = mag_.data() + ns_;
      TopK by_reduced(kd), by_cost(first ? ks : 0);
      for (int32_t i = lo; i < hi; ++i) {
        if (((i - lo) & 127) == 0 && ctl_ && ctl_->cancel.load()) {
          cancelled = true;
          return;
        }
        const double pu = pi_[i], mu = mag_[i];
        int32_t violator = -1;
        double violator_cost = 0.0;
        by_reduced.clear();
        by_cost.clear();
        for (int32_t j = 0; j < mt_; ++j) {
          const double c = c_(i, j);
          const double r = c - pu + piv[j];
          by_reduced.offer(r, c, j);
          if (first) by_cost.offer(guide_.empty() ? c : c + guide_[j], c, j);
          if (violator < 0 && violates(r, c, mu, magv[j])) violator = j, violator_cost = c;
        }
        if (violator >= 0) bad_sources[t].push_back(i);
        const size_t base = static_cast<size_t>(i) * k;
        if (first) by_cost.write(&cand_j_[base], &cand_c_[base]);
        by_reduced.write(&cand_j_[base + ks], &cand_c_[base + ks]);
        if (violator >= 0) keep_violator(i, base + ks, violator, violator_cost);
      }
    });
    if (cancelled) return -1;
    return gather_violators(bad_sources);
  }
  // The last pass found violations at few sources (at most 1/64 of them): the tail, where
  // the pivots until the next pass are priced by events.
  bool few_violators() const { return static_cast<int64_t>(violators_.size()) * 64 <= ns_; }
  // The violating sources of a pass's threads, in source order; returns their number.
  int64_t gather_violators(const std::vector<std::vector<int32_t>>& per_thread) {
    violators_.clear();
    for (const auto& part : per_thread) violators_.insert(violators_.end(), part.begin(), part.end());
    return static_cast<int64_t>(violators_.size());
  }

  // The same pass through the k-d tree. Keys are c_ij + pi_t[j] (the reduced cost plus the
  // source's own potential), so the k least keys of a source are its k least reduced
  // costs, and its arcs outside them are no better than the k-th. On the first pass the
  // static candidates are chosen by c_ij + guide_[j] (a coarse solution's target duals,
  // when the caller has one; plain cost otherwise).
  int64_t refresh_by_tree() {
    const int ks = static_candidates(), kd = dynamic_candidates(), k = ks + kd;
    const bool first = allocate_shortlist();
    const double* piv = pi_.data() + ns_;
    if (first) {
      std::atomic<bool> cancelled{false};
      std::vector<std::vector<std::pair<int32_t, double>>> stacks(threads_);
      std::vector<double> zeros;
      if (guide_.empty()) zeros.assign(mt_, 0.0);
      const double* h = guide_.empty() ? zeros.data() : guide_.data();
      set_tree_heights(h);
      parallel_rows(ns_, threads_, [&](int32_t lo, int32_t hi, int t) {
        TopK by_guide(ks);
        for (int32_t i = lo; i < hi; ++i) {
          if (((i - lo) & 127) == 0 && ctl_ && ctl_->cancel.load()) {
            cancelled = true;
            return;
          }
          by_guide.clear();
          search_least(i, c_.source_points() + static_cast<size_t>(i) * tree_->dim(), by_guide, stacks[t], h);
          by_guide.write(&cand_j_[static_cast<size_t>(i) * k], &cand_c_[static_cast<size_t>(i) * k]);
        }
      });
      if (cancelled) return -1;
    }
    set_tree_heights(piv);
    // After the first pass a pass only looks for each source's least reduced cost (a far
    // cheaper search, and just as much a certificate when nothing violates) and rewrites
    // the lists of the sources that violate; it skips what moved together since the last
    // pass (see least_rise_). Rewriting every list again on the second pass, as when it
    // followed many violations, cost more than it saved (DOTmark-style 128^2: 5-10 %).
    const int64_t violating = tree_pass(ks, kd, !first);
    pass_pi_.assign(pi_.begin(), pi_.end());
    return violating;
  }
  // One pass over the sources: light (least reduced cost, skipping what moved together;
  // lists rewritten only where it violates) or not (every dynamic list rewritten).
  int64_t tree_pass(int ks, int kd, bool light) {
    const int k = ks + kd;
    const double* piv = pi_.data() + ns_;
    const double* magv = mag_.data() + ns_;
    const bool skip_moved = light && set_least_rise();
    settle_err_.resize(ns_, std::numeric_limits<double>::infinity());
    // Late in a solve most sources have not moved since the last pass, and only the few
    // targets whose potentials fell can have gained a violating arc from them: those
    // arcs are then found from the fallen targets (search_settled) rather than from every
    // source.
    const bool from_targets = skip_moved && settle_unmoved_sources();
    std::atomic<bool> cancelled{false};
    std::vector<std::vector<int32_t>> bad_sources(threads_ + 1);
    parallel_rows(ns_, threads_, [&](int32_t lo, int32_t hi, int t) {
      TopK by_reduced(kd), least(1);
      std::vector<std::pair<int32_t, double>> stack;
      for (int32_t i = lo; i < hi; ++i) {
        if (((i - lo) & 127) == 0 && ctl_ && ctl_->cancel.load()) {
          cancelled = true;
          return;
        }
        if (from_targets && settled_[i]) continue;
        const double* xq = c_.source_points() + static_cast<size_t>(i) * tree_->dim();
        const size_t base = static_cast<size_t>(i) * k;
        const double pu = pi_[i], mu = mag_[i];
        // Skipped arcs stay above -(carried bound) >= -(tol - 4u) mu: never a violation.
        const double rise = skip_moved ? pu - pass_pi_[i] : 0.0;
        const double carried = carried_err(i, rise);
        const double* rise_p = skip_moved && carried <= (tol_ - 4 * kUnit) * mu ? &rise : nullptr;
        TopK& found = light ? least : by_reduced;
        found.clear();
        // Its tree arc to its parent has the key pu (reduced cost 0): offered first, it
        // lets the search prune from the start.
        if (light && parent_[i] != root_) {
          const int32_t j = parent_[i] - ns_;
          const double c = c_(i, j);
          found.offer(c + piv[j], c, j);
        }
        search_least(i, xq, found, stack, piv, rise_p);
        int32_t violator = -1;
        double violator_cost = 0.0;
        for (int q = 0; q < found.size && violator < 0; ++q) {
          const int32_t j = found.idx[q];
          const double c = found.cost[q];
          if (violates(c - pu + piv[j], c, mu, magv[j])) violator = j, violator_cost = c;
        }
        // All kept arcs have negative reduced cost but none beyond the noise bound: arcs
        // past them could still violate, so look at every arc with a key below pu.
        if (violator < 0 && found.size == found.k && found.threshold() < pu)
          violator = any_violation_below(i, xq, pu, mu, stack, piv, magv, violator_cost);
        double least_key = std::numeric_limits<double>::infinity();
        for (int q = 0; q < found.size; ++q) least_key = std::min(least_key, found.key[q]);
        settle(i, least_key, violator >= 0, rise_p ? carried : 0.0);
        if (violator >= 0) {
          if (light) by_reduced.clear(), search_least(i, xq, by_reduced, stack, piv);
          keep_list(i, by_reduced, violator, violator_cost), bad_sources[t].push_back(i);
        } else if (!light) {
          by_reduced.write(&cand_j_[base + ks], &cand_c_[base + ks]);
        }
      }
    });
    if (cancelled) return -1;
    if (from_targets && !search_settled(bad_sources.back())) return -1;
    const int64_t violating = gather_violators(bad_sources);
    if (from_targets) std::sort(violators_.begin(), violators_.end());  // in source order, as a plain pass
    // The reverse index is brought up to date from the rewritten lists, or rebuilt once
    // more lists changed than a rebuild reads.
    if (!light || rewritten_.size() + violators_.size() > static_cast<size_t>(ns_)) listers_stale_ = true;
    if (listers_stale_) rewritten_.clear();
    else rewritten_.insert(rewritten_.end(), violators_.begin(), violators_.end());
    return violating;
  }
  static constexpr double kUnit = std::numeric_limits<double>::epsilon() / 2;  // unit roundoff
  // Source i's bound from the last pass carried over its rise since then.
  double carried_err(int32_t i, double rise) const { return settle_err_[i] + 2.01 * kUnit * std::fabs(rise); }
  // Source i's bound after a pass whose least key over the arcs it looked at was
  // `least_key`, the arcs it skipped carrying `carried`.
  void settle(int32_t i, double least_key, bool violating, double carried) {
    const double pu = pi_[i], mu = mag_[i];
    double err = std::isfinite(least_key) ? std::max(0.0, pu - least_key) + 2 * kUnit * (std::fabs(least_key) + mu) : 0.0;
    settle_err_[i] = violating ? std::numeric_limits<double>::infinity() : std::max(err, carried);
  }
  // A violating source's dynamic list: its least reduced costs, and the violating arc.
  void keep_list(int32_t i, const TopK& by_reduced, int32_t violator, double violator_cost) {
    const size_t at = static_cast<size_t>(i) * per_source_ + static_cast<size_t>(static_candidates());
    by_reduced.write(&cand_j_[at], &cand_c_[at]);
    keep_violator(i, at, violator, violator_cost);
  }

  // Marks the sources whose potentials have not moved since the last pass and whose bound
  // lets their arcs be skipped (settled_), and the targets that fell (fallen_); true when
  // searching from those targets is the cheaper way, and then every settled source's
  // bound is brought forward (arcs to a target that did not fall are no worse than at the
  // last pass; search_settled looks at the others).
  bool settle_unmoved_sources() {
    fallen_.clear();
    for (int32_t j = 0; j < mt_; ++j)
      if (pi_[ns_ + j] < pass_pi_[ns_ + j]) fallen_.push_back(j);
    settled_.assign(ns_, 0);
    int32_t settled = 0;
    for (int32_t i = 0; i < ns_; ++i) {
      const double mu = mag_[i];
      if (pi_[i] == pass_pi_[i] && carried_err(i, 0.0) <= (tol_ - 4 * kUnit) * mu) settled_[i] = 1, ++settled;
    }
    // A search from a target costs about what one from a source does.
    if (settled < 2 * static_cast<int64_t>(fallen_.size())) return false;
    source_heights_.resize(ns_);
    for (int32_t i = 0; i < ns_; ++i) {
      source_heights_[i] = -pi_[i];
      // Not looked at again unless an arc to a fallen target has a key below pu.
      if (settled_[i]) settle(i, pi_[i], false, carried_err(i, 0.0));
    }
    source_tree_->set_heights(source_heights_.data(), c_.uses_planes() ? c_.source_points() : nullptr);
    return true;
  }

  // For every fallen target, the arcs from settled sources with a key c + pi_t below the
  // source's potential (a negative reduced cost, as the sources' own search tests it),
  // found by branch and bound over the source tree with heights -pi_s; then per source
  // with such arcs the same settling and violation test as its own search. Violating
  // sources go to `bad` (in source order); false when cancelled.
  bool search_settled(std::vector<int32_t>& bad) {
    struct Hit {
      int32_t i, j;
      double c, key;
    };
    double largest = 0.0;
    for (int32_t i = 0; i < ns_; ++i) largest = std::max(largest, std::fabs(pi_[i]));
    const double* piv = pi_.data() + ns_;
    const int32_t count = static_cast<int32_t>(fallen_.size());
    std::vector<std::vector<Hit>> hits(threads_);
    std::atomic<bool> cancelled{false};
    parallel_rows(count, threads_, [&](int32_t lo, int32_t hi, int t) {
      std::vector<int32_t> stack;
      for (int32_t f = lo; f < hi; ++f) {
        if (((f - lo) & 127) == 0 && ctl_ && ctl_->cancel.load()) {
          cancelled = true;
          return;
        }
        const int32_t j = fallen_[f];
        const double* yq = c_.target_points() + static_cast<size_t>(j) * tree_->dim();
        const double pv = piv[j];
        stack.assign(1, 0);
        while (!stack.empty()) {
          const int32_t node = stack.back();
          stack.pop_back();
          // The bound is below c - pi_s for every source inside; the slack covers the
          // rounding of key < pi_s against it.
          const double bound = node_bound(*source_tree_, yq, node);
          if (bound + pv >= 8 * kUnit * (largest + std::fabs(pv) + std::fabs(bound))) continue;
          const int32_t ch = source_tree_->child(node);
          if (ch >= 0) {
            stack.push_back(ch), stack.push_back(ch + 1);
            continue;
          }
          for (int32_t i = source_tree_->begin(node), e = source_tree_->end(node); i < e; ++i) {
            if (!settled_[i]) continue;
            const double c = c_(i, j);
            if (c + pv < pi_[i]) hits[t].push_back({i, j, c, c + pv});
          }
        }
      }
    });
    if (cancelled) return false;
    std::vector<Hit> all;
    for (const auto& part : hits) all.insert(all.end(), part.begin(), part.end());
    std::sort(all.begin(), all.end(), [](const Hit& x, const Hit& y) {
      return x.i != y.i ? x.i < y.i : (x.key != y.key ? x.key < y.key : x.j < y.j);
    });
    TopK by_reduced(dynamic_candidates());
    std::vector<std::pair<int32_t, double>> stack;
    for (size_t h = 0; h < all.size();) {
      const int32_t i = all[h].i;
      const double pu = pi_[i], mu = mag_[i];
      int32_t violator = -1;
      double violator_cost = 0.0;
      const double least_key = all[h].key;  // sorted by key within a source
      for (; h < all.size() && all[h].i == i; ++h)
        if (violator < 0 && violates(all[h].c - pu + piv[all[h].j], all[h].c, mu, mag_[ns_ + all[h].j]))
          violator = all[h].j, violator_cost = all[h].c;
      settle(i, least_key, violator >= 0, settle_err_[i]);
      if (violator < 0) continue;
      by_reduced.clear();
      search_least(i, c_.source_points() + static_cast<size_t>(i) * tree_->dim(), by_reduced, stack, piv);
      keep_list(i, by_reduced, violator, violator_cost), bad.push_back(i);
    }
    return true;
  }
  // Per k-d node, the least rise of its targets' potentials since the last pass; false
  // when there was no last pass to compare with.
  bool set_least_rise() {
    if (pass_pi_.size() != pi_.size()) return false;
    const int32_t nodes = tree_->nodes();
    least_rise_.resize(nodes);
    for (int32_t node = nodes - 1; node >= 0; --node) {
      const int32_t ch = tree_->child(node);
      double least = std::numeric_limits<double>::infinity();
      if (ch >= 0) {
        least = std::min(least_rise_[ch], least_rise_[ch + 1]);
      } else {
        for (int32_t j = tree_->begin(node), e = tree_->end(node); j < e; ++j)
          least = std::min(least, pi_[ns_ + j] - pass_pi_[ns_ + j]);
      }
      least_rise_[node] = least;
    }
    return true;
  }

  // Branch and bound for the least keys c_ij + height[j] of source i, with the tree's
  // per-node least heights set from the same `height`. A node is skipped when its bound is
  // no less than the k-th key found; in floating point the bound never exceeds the key of
  // a point inside (see box_bound).
  // With `rise` (the source's own rise since the last pass, given when its carried bound
  // allows: see settle_err_), nodes whose targets all rose at least as much are skipped too.
  void search_least(int32_t i, const double* xq, TopK& top, std::vector<std::pair<int32_t, double>>& stack,
                    const double* height, const double* rise = nullptr) const {
    stack.clear();
    stack.emplace_back(0, -std::numeric_limits<double>::infinity());
    while (!stack.empty()) {
      const auto [node, bound] = stack.back();
      stack.pop_back();
      if (bound >= top.threshold()) continue;
      if (rise && least_rise_[node] >= *rise) continue;
      const int32_t ch = tree_->child(node);
      if (ch < 0) {
        for (int32_t j = tree_->begin(node), e = tree_->end(node); j < e; ++j) {
          const double c = c_(i, j);
          top.offer(c + height[j], c, j);
        }
        continue;
      }
      const double b0 = node_bound(xq, ch), b1 = node_bound(xq, ch + 1);
      const double limit = top.threshold();
      // Push the farther child first so the nearer one is searched first.
      if (b0 <= b1) {
        if (b1 < limit) stack.emplace_back(ch + 1, b1);
        if (b0 < limit) stack.emplace_back(ch, b0);
      } else {
        if (b0 < limit) stack.emplace_back(ch, b0);
        if (b1 < limit) stack.emplace_back(ch + 1, b1);
      }
    }
  }

  // Heights for the k-d search, with planes under them where the cost can use them.
  void set_tree_heights(const double* h) { tree_->set_heights(h, c_.uses_planes() ? c_.target_points() : nullptr); }

  // A lower bound of cost + height from xq to the targets of a tree node: the box's
  // distance plus the node's least height, or through the plane under its heights.
  double node_bound(const double* xq, int32_t node) const { return node_bound(*tree_, xq, node); }
  double node_bound(const KdTree& tree, const double* xq, int32_t node) const {
    const double plain = c_.box_bound(xq, tree.lo(node), tree.hi(node)) + tree.least(node);
    if (!tree.has_planes()) return plain;
    return std::max(plain, c_.plane_bound(xq, tree.lo(node), tree.hi(node), tree.plane(node)));
  }

  // A target whose arc from source i violates (its cost in `cost`), or -1.
  int32_t any_violation_below(int32_t i, const double* xq, double pu, double mu,
                              std::vector<std::pair<int32_t, double>>& stack, const double* piv,
                              const double* magv, double& cost) const {
    stack.clear();
    stack.emplace_back(0, -std::numeric_limits<double>::infinity());
    while (!stack.empty()) {
      const int32_t node = stack.back().first;
      stack.pop_back();
      const int32_t ch = tree_->child(node);
      if (ch < 0) {
        for (int32_t j = tree_->begin(node), e = tree_->end(node); j < e; ++j) {
          const double c = c_(i, j);
          if (violates(c - pu + piv[j], c, mu, magv[j])) {
            cost = c;
            return j;
          }
        }
        continue;
      }
      for (int32_t side = ch; side <= ch + 1; ++side) {
        const double b = node_bound(xq, side);
        if (b < pu) stack.emplace_back(side, b);
      }
    }
    return -1;
  }

  // The dynamic list of source i (at `at`) holds its least reduced costs; when ties or
  // the per-arc noise bounds leave every one of them within noise while another arc
  // violates (many equal costs on lattices), that arc takes the last place, so the round
  // can pivot on it (without it the pass would find the same violation for ever).
  void keep_violator(int32_t i, size_t at, int32_t j, double c) {
    const int kd = dynamic_candidates();
    const double pu = pi_[i], mu = mag_[i];
    for (int q = 0; q < kd; ++q) {
      const int32_t jj = cand_j_[at + q];
      if (violates(cand_c_[at + q] - pu + pi_[ns_ + jj], cand_c_[at + q], mu, mag_[ns_ + jj])) return;
    }
    cand_j_[at + kd - 1] = j;
    cand_c_[at + kd - 1] = c;
  }

  void pivot(int32_t i, int32_t j, double cij) {
    const int32_t s = i, t = ns_ + j;
    const double r = cij - pi(s) + pi(t);
    // The cycle is s -> t (entering arc), the tree path t .. join, then join .. s.
    // The apex: climb from both ends at once, each marking its way, until one meets the
    // other's path (no depths to keep up to date in the subtree walk below).
    const int64_t mine = (stamp_ += 2), theirs = mine + 1;
    int32_t a = s, b = t, join = -1;
    mark_[a] = mine;
    mark_[b] = theirs;
    while (join < 0) {
      if (a != root_) {
        a = parent_[a];
        if (mark_[a] == theirs) join = a;
        else mark_[a] = mine;
      }
      if (join < 0 && b != root_) {
        b = parent_[b];
        if (mark_[b] == mine) join = b;
        else mark_[b] = theirs;
      }
    }
    // Ratio test. Ties go to the last blocking arc met when walking the cycle in its
    // direction from the join: that keeps the tree strongly feasible.
    int64_t delta = std::numeric_limits<int64_t>::max();
    int32_t out = -1;
    bool out_on_source_side = false;
    for (int32_t v = s; v != join; v = parent_[v])
      if (v < ns_ && flow_[v] < delta) delta = flow_[v], out = v, out_on_source_side = true;
    for (int32_t v = t; v != join; v = parent_[v])
      if (v >= ns_ && flow_[v] <= delta) delta = flow_[v], out = v, out_on_source_side = false;
    if (delta > 0) {
      for (int32_t v = s; v != join; v = parent_[v]) flow_[v] += v < ns_ ? -delta : delta;
      for (int32_t v = t; v != join; v = parent_[v]) flow_[v] += v >= ns_ ? -delta : delta;
    }
    // The subtree below the leaving arc holds q; re-hang it from p by the entering arc.
    const int32_t q = out_on_source_side ? s : t;
    const int32_t p = out_on_source_side ? t : s;
    const double shift = out_on_source_side ? r : -r;
    stem_.clear();
    for (int32_t v = q;; v = parent_[v]) {
      stem_.push_back(v);
      if (v == out) break;
    }
    retour(p, shift);
    int32_t prev = p;
    int64_t carry = delta;
    for (const int32_t v : stem_) {
      const int64_t next_flow = flow_[v];
      parent_[v] = prev;
      flow_[v] = carry;
      prev = v;
      carry = next_flow;
    }
    shift_budget_ += std::fabs(shift);
  }
};

// keep[k] <- keep[order[k]], mass[k] <- mass[order[k]].
inline void reorder(std::vector<int32_t>& keep, std::vector<int64_t>& mass, const std::vector<int32_t>& order) {
  std::vector<int32_t> k2(order.size());
  std::vector<int64_t> m2(order.size());
  for (size_t q = 0; q < order.size(); ++q) k2[q] = keep[order[q]], m2[q] = mass[order[q]];
  keep.swap(k2);
  mass.swap(m2);
}

// min over the points of a k-d tree of cost(query, point) + height: branch and bound on the
// cost's box bound plus each node's least height (tree.set_heights first). `eval(pos)` is
// the cost from the query to the point at tree position pos, `xq` the query's embedded
// coordinates. The same minimum as a scan of every point, visiting a few leaves.
template <class Cost, class Eval>
double least_over_tree(const KdTree& tree, const Cost& cost, const double* xq, const double* height, Eval eval,
                       std::vector<std::pair<int32_t, double>>& stack) {
  double best = std::numeric_limits<double>::infinity();
  stack.clear();
  stack.emplace_back(0, -std::numeric_limits<double>::infinity());
  while (!stack.empty()) {
    const auto [node, bound] = stack.back();
    stack.pop_back();
    if (bound >= best) continue;
    const int32_t ch = tree.child(node);
    if (ch < 0) {
      for (int32_t k = tree.begin(node), e = tree.end(node); k < e; ++k) best = std::min(best, eval(k) + height[k]);
      continue;
    }
    const double b0 = cost.box_bound(xq, tree.lo(ch), tree.hi(ch)) + tree.least(ch);
    const double b1 = cost.box_bound(xq, tree.lo(ch + 1), tree.hi(ch + 1)) + tree.least(ch + 1);
    if (b0 <= b1) {  // the nearer child last, so it is searched first
      if (b1 < best) stack.emplace_back(ch + 1, b1);
      if (b0 < best) stack.emplace_back(ch, b0);
    } else {
      if (b0 < best) stack.emplace_back(ch, b0);
      if (b1 < best) stack.emplace_back(ch + 1, b1);
    }
  }
  return best;
}

// Solve the transportation problem for one cost. Masses must be non-negative and finite
// with matching totals (checked by the caller). Zero-mass nodes are left out of the
// simplex and get duals that keep the certificate valid over all pairs.
template <class Cost, class MakeCost>
Result solve_transport(MakeCost make_cost, int32_t n, int32_t m, const double* a, const double* b,
                       const Options& opt, Control* ctl) {
  Result res;
  res.u.assign(n, 0.0);
  res.v.assign(m, 0.0);
  long double sum_a = 0.0L, sum_b = 0.0L;
  for (int32_t i = 0; i < n; ++i) sum_a += a[i];
  for (int32_t j = 0; j < m; ++j) sum_b += b[j];
  std::vector<int32_t> src_keep, tgt_keep;
  std::vector<int64_t> supply, demand;
  int64_t total = int64_t(1) << 60;
  if (sum_a > 0 && sum_b > 0) {
    total = fixed_point_total(n, m);
    const std::vector<int64_t> fa = to_fixed_point(a, n, sum_a, total), fb = to_fixed_point(b, m, sum_b, total);
    for (int32_t i = 0; i < n; ++i)
      if (fa[i] > 0) src_keep.push_back(i), supply.push_back(fa[i]);
    for (int32_t j = 0; j < m; ++j)
      if (fb[j] > 0) tgt_keep.push_back(j), demand.push_back(fb[j]);
  }
  const double unit = static_cast<double>((sum_a + sum_b) / 2.0L / (long double)total);
  std::vector<int32_t> all_src(n), all_tgt(m);
  for (int32_t i = 0; i < n; ++i) all_src[i] = i;
  for (int32_t j = 0; j < m; ++j) all_tgt[j] = j;
  const Cost full = make_cost(all_src, all_tgt);

  std::vector<char> src_active(n, 0), tgt_active(m, 0);
  if (!src_keep.empty()) {
    KdTree tree, source_tree;
    bool use_tree = false;
    if constexpr (Cost::kPrunable) {
      // Renumber the targets in tree order, so tree positions index the potentials
      // directly, and the sources in their own tree order, so that consecutive sources
      // (one thread's rows) search neighbouring parts of the tree.
      const Cost first = make_cost(src_keep, tgt_keep);
      source_tree.build(first.source_points(), static_cast<int32_t>(src_keep.size()), first.embed_dim());
      tree.build(first.target_points(), static_cast<int32_t>(tgt_keep.size()), first.embed_dim());
      reorder(src_keep, supply, source_tree.order());
      reorder(tgt_keep, demand, tree.order());
      use_tree = true;
    }
    const Cost active = make_cost(src_keep, tgt_keep);
    std::vector<double> guide;
    if (opt.guide)
      for (int32_t j : tgt_keep) guide.push_back(opt.guide[j]);
    // Warm arcs in the active numbering, masses in fixed-point units.
    std::vector<typename TransportSimplex<Cost>::WarmArc> warm;
    if (opt.warm_count > 0) {
      std::vector<int32_t> src_pos(n, -1), tgt_pos(m, -1);
      for (size_t k = 0; k < src_keep.size(); ++k) src_pos[src_keep[k]] = static_cast<int32_t>(k);
      for (size_t k = 0; k < tgt_keep.size(); ++k) tgt_pos[tgt_keep[k]] = static_cast<int32_t>(k);
      const double scale = static_cast<double>(total) / static_cast<double>(sum_a);
      for (int64_t k = 0; k < opt.warm_count; ++k) {
        const int32_t i = opt.warm_source[k], j = opt.warm_target[k];
        if (i < 0 || i >= n || j < 0 || j >= m || !(opt.warm_mass[k] >= 0) || !std::isfinite(opt.warm_mass[k]))
          throw InputError("warm start arcs must join a source and a target with a finite mass >= 0");
        if (src_pos[i] >= 0 && tgt_pos[j] >= 0 && opt.warm_mass[k] > 0)
          warm.push_back({src_pos[i], tgt_pos[j], opt.warm_mass[k] * scale});
      }
    }
    TransportSimplex<Cost> simplex(active, static_cast<int32_t>(src_keep.size()),
                                   static_cast<int32_t>(tgt_keep.size()), supply, demand, opt, ctl,
                                   use_tree ? &tree : nullptr, use_tree ? &source_tree : nullptr, std::move(guide), warm);
    res.warm_started = simplex.warm_started();
    res.status = simplex.run();
    res.iterations = simplex.iterations();
    res.rounds = simplex.rounds();
    if (res.status != OPTIMAL) return res;
    if (simplex.artificial_flow_left()) throw std::logic_error("artificial flow left at optimum");
    long double total_cost = 0.0L;
    simplex.for_each_flow([&](int32_t i, int32_t j, int64_t f) {
      const double mass = static_cast<double>(f) * unit;
      res.source.push_back(src_keep[i]);
      res.target.push_back(tgt_keep[j]);
      res.mass.push_back(mass);
      total_cost += static_cast<long double>(active(i, j)) * mass;
    });
    res.cost = static_cast<double>(total_cost);
    for (size_t i = 0; i < src_keep.size(); ++i) res.u[src_keep[i]] = simplex.potential(static_cast<int32_t>(i)), src_active[src_keep[i]] = 1;
    const int32_t ns = static_cast<int32_t>(src_keep.size());
    for (size_t j = 0; j < tgt_keep.size(); ++j) res.v[tgt_keep[j]] = -simplex.potential(ns + static_cast<int32_t>(j)), tgt_active[tgt_keep[j]] = 1;
  }
  // Duals of zero-mass nodes: the largest values that keep u_i + v_j <= c_ij everywhere.
  // Targets first, against the active sources; then sources, against every target. For
  // geometric costs each is a branch-and-bound search in a k-d tree with the duals as
  // heights (RBF weights leave two thirds of the points without mass: a scan of all pairs
  // took 13 s of a 5k x 5k sphere solve that takes 1 s), for a cost matrix a scan.
  std::vector<int32_t> zero_targets, zero_sources;
  for (int32_t j = 0; j < m; ++j)
    if (!tgt_active[j]) zero_targets.push_back(j);
  for (int32_t i = 0; i < n; ++i)
    if (!src_active[i]) zero_sources.push_back(i);
  if constexpr (Cost::kPrunable) {
    std::vector<std::pair<int32_t, double>> stack;
    const int ed = full.embed_dim();
    if (!zero_targets.empty() && !src_keep.empty()) {
      KdTree sources;
      std::vector<double> pts(src_keep.size() * static_cast<size_t>(ed));
      for (size_t k = 0; k < src_keep.size(); ++k)
        for (int d = 0; d < ed; ++d) pts[k * ed + d] = full.source_points()[static_cast<size_t>(src_keep[k]) * ed + d];
      sources.build(pts.data(), static_cast<int32_t>(src_keep.size()), ed);
      std::vector<double> h(src_keep.size());
      for (size_t k = 0; k < h.size(); ++k) h[k] = -res.u[src_keep[sources.order()[k]]];
      sources.set_heights(h.data());
      for (int32_t j : zero_targets) {
        const double best = least_over_tree(sources, full, full.target_points() + static_cast<size_t>(j) * ed, h.data(),
                                            [&](int32_t k) { return full(src_keep[sources.order()[k]], j); }, stack);
        res.v[j] = std::isfinite(best) ? best : 0.0;
      }
    }
    if (!zero_sources.empty()) {
      KdTree targets;
      targets.build(full.target_points(), m, ed);
      std::vector<double> h(m);
      for (int32_t k = 0; k < m; ++k) h[k] = -res.v[targets.order()[k]];
      targets.set_heights(h.data());
      for (int32_t i : zero_sources) {
        const double best = least_over_tree(targets, full, full.source_points() + static_cast<size_t>(i) * ed, h.data(),
                                            [&](int32_t k) { return full(i, targets.order()[k]); }, stack);
        res.u[i] = std::isfinite(best) ? best : 0.0;
      }
    }
  } else {
    for (int32_t j : zero_targets) {
      double best = std::numeric_limits<double>::infinity();
      for (int32_t i = 0; i < n; ++i)
        if (src_active[i]) best = std::min(best, full(i, j) - res.u[i]);
      res.v[j] = std::isfinite(best) ? best : 0.0;
    }
    for (int32_t i : zero_sources) {
      double best = std::numeric_limits<double>::infinity();
      for (int32_t j = 0; j < m; ++j) best = std::min(best, full(i, j) - res.v[j]);
      res.u[i] = std::isfinite(best) ? best : 0.0;
    }
  }
  return res;
}

}  // namespace di
