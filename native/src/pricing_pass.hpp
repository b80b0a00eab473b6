// The certifying pricing pass: a look at all n * m pairs under the current potentials.
// It refreshes the shortlist the pivots are priced from and counts the sources that still
// have a violating arc; a pass that finds none certifies the optimum over all pairs, not
// just over the shortlist.
//
// For geometric costs the pass is a branch and bound in a k-d tree over the targets (a
// lower bound of cost + potential over a box), which skips regions that provably hold no
// better arc; for dense costs it is a plain scan. Both run on every core. Later passes skip
// what cannot have changed since the last one, under a carried error bound that keeps them
// as much a certificate as a full pass (see settle_err_).
//
// A pass runs right after the potentials were recomputed exactly (no block offsets, no
// pivot drift), so `pi` is the potential itself and the noise bound is |c| + |pi_a| + |pi_b|.
#pragma once

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <system_error>
#include <thread>
#include <utility>
#include <vector>

#include "costs.hpp"
#include "hot.hpp"
#include "kdtree.hpp"
#include "pricing.hpp"
#include "solver_support.hpp"

namespace di {

template <class Pass>
class FirstPassBeside;

template <class Cost>
class PricingPass {
 public:
  // `tree`, when given, is a k-d tree over the targets' embedded points whose positions are
  // the target indices; `source_tree` the same over the sources. `guide`: optional target
  // heights that choose the fixed candidates (a coarse solution's target duals).
  PricingPass(const Cost& cost, int32_t ns, int32_t mt, const Options& opt, Control* ctl, int threads,
              KdTree* tree, KdTree* source_tree, std::vector<double> guide)
      : c_(cost), ns_(ns), mt_(mt), shortlist_option_(opt.shortlist), tolerance_(opt.tolerance), ctl_(ctl),
        threads_(threads), tree_(tree), source_tree_(source_tree), guide_(std::move(guide)) {}

  // The tree the potentials come from: per node its potential, the magnitude of that
  // potential, its parent (nodes: sources, targets, then the root).
  struct TreeView {
    const double* potential;
    const double* magnitude;
    const int32_t* parent;
  };

  // Refreshes `list` and returns the number of sources with a violating arc (0: optimal
  // over all pairs), or -1 when cancelled.
  int64_t run(Shortlist& list, const TreeView& tree) {
    list_ = &list;
    pi_ = tree.potential, magnitude_ = tree.magnitude, parent_ = tree.parent;
    if constexpr (Cost::kPrunable) {
      if (tree_) return refresh_by_tree();
    }
    return refresh_by_scan();
  }
  // Each source lists `fixed` = 12 candidates (its cheapest targets, chosen in the first
  // pass) and `dynamic` more: its arcs of least reduced cost at the last pass that rewrote
  // it, 6 times the targets a source has on average (at least 6, at most 32). Short lists
  // pay: most of a solve's searches price lists that hold no eligible arc (late in a round
  // only a few sources in 10,000 have one), so their cost is the lists' length; 12 + 6 was
  // 1.1-1.9x faster than 16 + 32 on DOTmark-style 128² and 256² pairs, 100k random points
  // and 20k on the sphere. A source of few against many ships to many targets and wants
  // more: 16 sources against 200k targets took 2.0 s with 12 + 6, 1.4 s with 12 + 32.
  int fixed_count() const { return std::max(1, std::min<int>(shortlist_option_ > 0 ? shortlist_option_ : 12, mt_)); }
  int dynamic_count() const {
    const int64_t wanted = std::max<int64_t>(6, 6 * static_cast<int64_t>(mt_) / std::max(1, ns_));
    return std::max(1, static_cast<int>(std::min<int64_t>({wanted, 32, mt_})));
  }

  // The first pass of the k-d search fills each list by the guide alone, not by the tree,
  // so it can run beside the first round's pivots (see FirstPassBeside): true when this
  // pass's next run would be such a first pass.
  bool first_pass_by_tree() const {
    if constexpr (Cost::kPrunable) return tree_ != nullptr && (list_ == nullptr || list_->empty());
    return false;
  }
  // Allocates `list` and sets the guide's heights in the tree; then fill_first_rows fills
  // it, a block of kRowBlock sources at a time, on any thread and in any order.
  void begin_first_pass(Shortlist& list) {
    list_ = &list;
    list.allocate(ns_, fixed_count(), dynamic_count());
    if constexpr (Cost::kPrunable) {
      if (guide_.empty()) guide_.assign(mt_, 0.0);
      set_tree_heights(guide_.data());
    }
  }
  // The lists of sources [lo, hi), which start a kRowBlock (each search but the block's
  // first starts from a ceiling set by the list before it, so a block's lists are the same
  // whoever fills it); false when the solve was cancelled.
  bool fill_first_rows(int32_t lo, int32_t hi, TopK& by_guide, NodeStack& stack) const {
    if (ctl_ && ctl_->cancel.load()) return false;
    if constexpr (Cost::kPrunable) {
      const int k = list_->per_source;
      const double* h = guide_.data();
      for (int32_t i = lo; i < hi; ++i) {
        by_guide.clear();
        search_least(i, c_.source_points() + static_cast<size_t>(i) * tree_->dim(), by_guide, stack, h, nullptr,
                     i != lo && k <= mt_ ? ceiling_from(i, &list_->target[static_cast<size_t>(i - 1) * k], k, h)
                                         : kNoCeiling);
        by_guide.write(&list_->target[static_cast<size_t>(i) * k], &list_->cost[static_cast<size_t>(i) * k]);
      }
    }
    return true;
  }

 private:
  const Cost& c_;
  int32_t ns_, mt_, root_ = ns_ + mt_;
  int shortlist_option_;
  double tolerance_;
  Control* ctl_;
  int threads_;
  KdTree* tree_;
  KdTree* source_tree_;
  std::vector<double> guide_;
  Shortlist* list_ = nullptr;
  const double* pi_ = nullptr;
  const double* magnitude_ = nullptr;
  const int32_t* parent_ = nullptr;
  // Passes skip what moved together. Since the last pass an arc's reduced cost has changed
  // by the rise of its target's potential less that of its source, so where no target of
  // a k-d node rose less than the source, the node's arcs are no worse than then. What "no
  // worse" needs to certify: settle_err_[i] bounds how far below zero the exact reduced
  // costs of source i's arcs could be at the last pass (from the least key its search
  // found, and its rounding; what it skipped then carries its bound on, plus the rounding
  // of the rises). Nodes are skipped only while that bound stays below the pricing
  // tolerance, so a skipping pass that finds nothing certifies as a full one.
  // Nodes that moved with a source rarely rose by exactly its rise: potentials are
  // recomputed from the tree before each pass, each to within an ulp of its path sum, so
  // the rises of two nodes shifted by the same pivots differ by up to ~4u of the largest
  // potential. A node is skipped when its least rise is within rise_slack_ (8u of that)
  // of the source's, and the source's bound carries the slack: the same pivots to the bit,
  // ~1.2x fewer seconds in the passes after the first round, 1.10-1.17x faster solves of
  // DOTmark-style 256² pairs that take 11-19 rounds (LogGRF, LogitGRF, CauchyDensity).
  std::vector<double> pass_pi_;         // the potentials at the last pass
  std::vector<double> least_rise_;      // per k-d node, its targets' least rise since then
  double rise_slack_ = 0.0;             // how far below a source's rise a skipped node's may be
  std::vector<double> settle_err_;      // per source (infinite: it violated, or no pass yet)
  std::vector<char> settled_;           // per source: unmoved since the last pass, bound small
  std::vector<int32_t> fallen_;         // the targets whose potentials fell since then
  std::vector<double> source_heights_;  // -pi_s, for the search from the fallen targets
  std::vector<char> holds_settled_;     // per source-tree node: a settled source inside
  static constexpr int32_t kGroup = 16;       // sources a pass tries to settle at once (<= 32)
  static constexpr int kMaxGroupDim = 16;     // ... in embeddings of up to this dimension

  bool violates(double r, double c, double mu, double mv) const { return di::violates(r, c, mu, mv, tolerance_); }

  // Returns true on the first pass (the shortlist was just allocated).
  bool allocate_shortlist() {
    if (!list_->empty()) return false;
    list_->allocate(ns_, fixed_count(), dynamic_count());
    return true;
  }

  // A plain scan of all n * m pairs, for costs without geometry (a cost matrix).
  int64_t refresh_by_scan() {
    const int fixed = fixed_count(), dynamic = dynamic_count(), k = fixed + dynamic;
    const bool first = allocate_shortlist();
    std::atomic<bool> cancelled{false};
    std::vector<std::vector<int32_t>> bad_sources(threads_);
    parallel_rows(ns_, threads_, [&](int32_t lo, int32_t hi, int t) {
      const double* piv = pi_ + ns_;
      const double* magv = magnitude_ + ns_;
      TopK by_reduced(dynamic), by_cost(first ? fixed : 0);
      for (int32_t i = lo; i < hi; ++i) {
        if (((i - lo) & 127) == 0 && ctl_ && ctl_->cancel.load()) {
          cancelled = true;
          return;
        }
        const double pu = pi_[i], mu = magnitude_[i];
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
        if (first) by_cost.write(&list_->target[base], &list_->cost[base]);
        by_reduced.write(&list_->target[base + fixed], &list_->cost[base + fixed]);
        if (violator >= 0) keep_violator(i, base + fixed, violator, violator_cost);
      }
    });
    if (cancelled) return -1;
    return count_violators(bad_sources);
  }
  // How many violating sources a pass's threads found.
  static int64_t count_violators(const std::vector<std::vector<int32_t>>& per_thread) {
    int64_t count = 0;
    for (const auto& part : per_thread) count += static_cast<int64_t>(part.size());
    return count;
  }

  // The same pass through the k-d tree. Keys are c_ij + pi_t[j] (the reduced cost plus the
  // source's own potential), so the k least keys of a source are its k least reduced
  // costs, and its arcs outside them are no better than the k-th. The first pass fills
  // each whole list (fixed and dynamic) with the source's least c_ij + guide_[j] (a
  // coarse solution's target duals, when the caller has one; plain cost otherwise) and
  // certifies nothing: a pass under the start's potentials would find almost every
  // source violating and rewrite the lists the guide just chose, at the price of a
  // second search per source (1.05-1.24x slower solves on DOTmark-style 256² pairs, 100k
  // random points and 20k on the sphere). Every later pass is a least-only one.
  int64_t refresh_by_tree() {
    const int dynamic = dynamic_count();
    const double* piv = pi_ + ns_;
    if (list_->empty()) {
      begin_first_pass(*list_);
      // No round to run beside: every thread fills (tiny problems on this one alone).
      FirstPassBeside<PricingPass> fill(*this, ns_, ns_ < 256 ? 0 : threads_ - 1);
      if (!fill.finish()) return -1;
      return ns_;  // not priced: every source counts as violating
    }
    set_tree_heights(piv);
    // A pass only looks for each source's least reduced cost (a far cheaper search, and
    // just as much a certificate when nothing violates) and rewrites the lists of the
    // sources that violate; it skips what moved together since the last pass (see
    // least_rise_).
    const int64_t violating = tree_pass(dynamic);
    pass_pi_.assign(pi_, pi_ + ns_ + mt_ + 1);
    return violating;
  }
  // One pass over the sources: each source's least reduced cost, skipping what moved
  // together; the dynamic lists of the sources that violate are rewritten.
  int64_t tree_pass(int dynamic) {
    const bool skip_moved = set_least_rise();
    settle_err_.resize(ns_, std::numeric_limits<double>::infinity());
    // Late in a solve most sources have not moved since the last pass, and only the few
    // targets whose potentials fell can have gained a violating arc from them: those
    // arcs are then found from the fallen targets (search_settled) rather than from every
    // source.
    const bool from_targets = skip_moved && settle_unmoved_sources();
    std::atomic<bool> cancelled{false};
    std::vector<std::vector<int32_t>> bad_sources(threads_ + 1);
    std::vector<std::vector<TieArc>> ties(threads_);
    parallel_rows(ns_, threads_, [&](int32_t lo, int32_t hi, int t) {
      TopK by_reduced(dynamic), found(1);
      NodeStack stack;
      for (int32_t g = lo; g < hi; g += kGroup) {
        if (((g - lo) & 127) == 0 && ctl_ && ctl_->cancel.load()) {
          cancelled = true;
          return;
        }
        const int32_t ge = std::min(hi, g + kGroup);
        const uint32_t settled_here = skip_moved ? settle_group(g, ge, from_targets, stack) : 0u;
        for (int32_t i = g; i < ge; ++i) {
          if (((settled_here >> (i - g)) & 1u) || (from_targets && settled_[i])) continue;
          price_source(i, skip_moved, by_reduced, found, stack, bad_sources[t], ties[t]);
        }
      }
    });
    if (cancelled) return -1;
    if (from_targets && !search_settled(bad_sources.back())) return -1;
    keep_ties(ties);
    return count_violators(bad_sources);
  }

  // The tied arcs beside the lists (Shortlist::tie_begin): on lattices the dual is
  // degenerate (CauchyDensity 256²: ~102k arcs off the tree at reduced cost 0 at a pass, 1.56
  // a source), a tail pivot shifts a subtree's potentials by one cost quantum, and the ties
  // across its boundary become violations that no list holds, so each round used to end in
  // a pass that found a few of them (19-23 rounds at that fine level, 66 for LogGRF 512²).
  // Almost every violating arc of those passes had been tied at the pass before. A pass
  // keeps, per source, the ties it met in its least search and those of the last pass that
  // are still tied (what it skipped moved with the source, so its ties there still hold),
  // up to kMaxTies.
  struct TieArc {
    int32_t i, j;
    double c;
  };
  static bool is_tree_arc(const int32_t* parent, int32_t ns, int32_t i, int32_t j) {
    return parent[i] == ns + j || parent[ns + j] == i;
  }
  // Tied to rounding: a key within this much of the source's potential, far below a
  // lattice's cost quantum (~1e-4 of the potentials there).
  double tie_slack(int32_t i) const { return 1e-9 * (magnitude_[i] + std::fabs(pi_[i])); }
  void keep_ties(const std::vector<std::vector<TieArc>>& met) {
    Shortlist& list = *list_;
    // The arcs met, by source (each source's come from one thread, in the order met).
    std::vector<int32_t> met_begin(ns_ + 1, 0);
    for (const auto& part : met)
      for (const TieArc& t : part) ++met_begin[t.i + 1];
    for (int32_t i = 0; i < ns_; ++i) met_begin[i + 1] += met_begin[i];
    std::vector<TieArc> by_source(static_cast<size_t>(met_begin[ns_]));
    {
      std::vector<int32_t> at(met_begin.begin(), met_begin.end() - 1);
      for (const auto& part : met)
        for (const TieArc& t : part) by_source[at[t.i]++] = t;
    }
    const bool had = !list.tie_begin.empty();
    std::vector<int32_t> begin(ns_ + 1), target;
    std::vector<double> cost;
    target.reserve(by_source.size() + (had ? list.tie_target.size() : 0));
    cost.reserve(target.capacity());
    for (int32_t i = 0; i < ns_; ++i) {
      const size_t start = target.size();
      begin[i] = static_cast<int32_t>(start);
      auto keep = [&](int32_t j, double c) {
        if (target.size() - start >= static_cast<size_t>(Shortlist::kMaxTies)) return;
        if (is_tree_arc(parent_, ns_, i, j)) return;
        for (size_t q = start; q < target.size(); ++q)
          if (target[q] == j) return;
        target.push_back(j), cost.push_back(c);
      };
      const double slack = tie_slack(i);
      if (had)
        for (int32_t k = list.tie_begin[i]; k < list.tie_begin[i + 1]; ++k) {
          const int32_t j = list.tie_target[k];
          const double c = list.tie_cost[k];
          if (c + pi_[ns_ + j] - pi_[i] <= slack) keep(j, c);
        }
      for (int32_t k = met_begin[i]; k < met_begin[i + 1]; ++k) keep(by_source[k].j, by_source[k].c);
    }
    begin[ns_] = static_cast<int32_t>(target.size());
    list.tie_begin.swap(begin), list.tie_target.swap(target), list.tie_cost.swap(cost);
  }
  // What a source's search may skip: the nodes whose least rise is at least `above` (its
  // own rise since the last pass less rise_slack_), when `allowed`; then its bound carries
  // `carried`. Skipped arcs stay above -(carried bound) >= -(tol - 4u) mu: never a violation.
  struct Skip {
    double rise, above, carried;
    bool allowed;
  };
  Skip skip_of(int32_t i) const {
    const double rise = pi_[i] - pass_pi_[i], above = rise - rise_slack_;
    // Skipped arcs may have lost up to the slack, and the rounding of `above`.
    const double carried = carried_err(i, rise) + rise_slack_ + kUnitRoundoff * std::fabs(above);
    return {rise, above, carried, carried <= (tolerance_ - 4 * kUnitRoundoff) * magnitude_[i]};
  }

  // Source i's least reduced cost, skipping what moved together with it since the last
  // pass; its dynamic list is rewritten when it violates.
  void price_source(int32_t i, bool skip_moved, TopK& by_reduced, TopK& found, NodeStack& stack,
                    std::vector<int32_t>& bad, std::vector<TieArc>& ties) {
    const double* piv = pi_ + ns_;
    const double* magv = magnitude_ + ns_;
    const double* xq = c_.source_points() + static_cast<size_t>(i) * tree_->dim();
    const double pu = pi_[i], mu = magnitude_[i];
    const Skip skip = skip_moved ? skip_of(i) : Skip{0.0, 0.0, 0.0, false};  // the first least-only pass skips nothing
    const double* skip_p = skip.allowed ? &skip.above : nullptr;
    found.clear();
    // Its tree arc to its parent has the key pu (reduced cost 0): offered first, it
    // lets the search prune from the start.
    if (parent_[i] != root_) {
      const int32_t j = parent_[i] - ns_;
      const double c = c_(i, j);
      found.offer(c + piv[j], c, j);
    }
    TieSink sink{&ties, parent_, ns_, i, pu + tie_slack(i)};
    search_least(i, xq, found, stack, piv, skip_p, kNoCeiling, &sink);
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
      violator = any_violation_below(i, xq, pu, mu, stack, piv, magv, violator_cost, skip_p);
    double least_key = std::numeric_limits<double>::infinity();
    for (int q = 0; q < found.size; ++q) least_key = std::min(least_key, found.key[q]);
    settle(i, least_key, violator >= 0, skip.allowed ? skip.carried : 0.0);
    if (violator >= 0) {
      by_reduced.clear(), search_least(i, xq, by_reduced, stack, piv);
      keep_list(i, by_reduced, violator, violator_cost), bad.push_back(i);
    }
  }

  // Sources [g, ge) at once (neighbours: sources are numbered in k-d order). Where the
  // target tree shows, for the box around them, that every node either moved with all of
  // them (as search_least skips it for the one that rose most) or holds no key below the
  // largest of their tree arcs' keys and potentials (no arc there can violate), each
  // source's own search would find only its tree arc, and it is settled as that search
  // settles it, without one. Returns the sources settled so (bit q: source g + q); the
  // others (they cannot skip, hang from the root, or were settled already) search for
  // themselves. CauchyDensity 256²: 224k of the fine level's ~400k searches after its
  // second pass, those passes 1.15x faster.
  uint32_t settle_group(int32_t g, int32_t ge, bool from_targets, NodeStack& stack) {
    const int dim = tree_->dim();
    if (dim > kMaxGroupDim) return 0u;
    const double* piv = pi_ + ns_;
    double box_lo[kMaxGroupDim], box_hi[kMaxGroupDim], key[kGroup], carried_of[kGroup];
    for (int d = 0; d < dim; ++d) box_lo[d] = std::numeric_limits<double>::infinity(), box_hi[d] = -box_lo[d];
    double largest_rise = -std::numeric_limits<double>::infinity(), largest_key = largest_rise;
    uint32_t members = 0;
    int count = 0;
    for (int32_t i = g; i < ge; ++i) {
      if ((from_targets && settled_[i]) || parent_[i] == root_) continue;
      const double pu = pi_[i], mu = magnitude_[i];
      const Skip skip = skip_of(i);
      if (!skip.allowed) continue;
      const int32_t j = parent_[i] - ns_;
      const double c = c_(i, j);
      if (violates(c - pu + piv[j], c, mu, magnitude_[parent_[i]])) continue;
      const double* xq = c_.source_points() + static_cast<size_t>(i) * dim;
      for (int d = 0; d < dim; ++d) box_lo[d] = std::min(box_lo[d], xq[d]), box_hi[d] = std::max(box_hi[d], xq[d]);
      largest_rise = std::max(largest_rise, skip.rise);
      largest_key = std::max({largest_key, c + piv[j], pu});
      key[i - g] = c + piv[j], carried_of[i - g] = skip.carried;
      members |= 1u << (i - g), ++count;
    }
    if (count < 2) return 0u;
    const double skip_above = largest_rise - rise_slack_;
    stack.start();
    while (!stack.empty()) {
      const int32_t node = stack.pop().node;
      if (least_rise_[node] >= skip_above) continue;
      if (c_.box_box_bound(box_lo, box_hi, tree_->lo(node), tree_->hi(node)) + tree_->least(node) >= largest_key) continue;
      const int32_t ch = tree_->child(node);
      if (ch < 0) return 0u;  // targets some member may have a better arc to: each searches
      stack.push(ch + 1, 0.0), stack.push(ch, 0.0);
    }
    for (int32_t i = g; i < ge; ++i)
      if ((members >> (i - g)) & 1u) settle(i, key[i - g], false, carried_of[i - g]);
    return members;
  }

  // Source i's bound from the last pass carried over its rise since then.
  double carried_err(int32_t i, double rise) const { return settle_err_[i] + 2.01 * kUnitRoundoff * std::fabs(rise); }
  // Source i's bound after a pass whose least key over the arcs it looked at was
  // `least_key`, the arcs it skipped carrying `carried`.
  void settle(int32_t i, double least_key, bool violating, double carried) {
    const double pu = pi_[i], mu = magnitude_[i];
    double err = std::isfinite(least_key) ? std::max(0.0, pu - least_key) + 2 * kUnitRoundoff * (std::fabs(least_key) + mu) : 0.0;
    settle_err_[i] = violating ? std::numeric_limits<double>::infinity() : std::max(err, carried);
  }
  // A violating source's dynamic list: its least reduced costs, and the violating arc.
  void keep_list(int32_t i, const TopK& by_reduced, int32_t violator, double violator_cost) {
    const size_t at = list_->first_dynamic(i);
    by_reduced.write(&list_->target[at], &list_->cost[at]);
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
      const double mu = magnitude_[i];
      if (pi_[i] == pass_pi_[i] && carried_err(i, 0.0) <= (tolerance_ - 4 * kUnitRoundoff) * mu) settled_[i] = 1, ++settled;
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
    // Sources that moved search for themselves: the search from the fallen targets passes
    // over the nodes that hold no settled source (LogGRF 512²: those searches 1.3x faster).
    holds_settled_.resize(source_tree_->nodes());
    for (int32_t node = source_tree_->nodes() - 1; node >= 0; --node) {
      const int32_t ch = source_tree_->child(node);
      char any = 0;
      if (ch >= 0) any = holds_settled_[ch] | holds_settled_[ch + 1];
      else
        for (int32_t i = source_tree_->begin(node), e = source_tree_->end(node); i < e && !any; ++i) any = settled_[i];
      holds_settled_[node] = any;
    }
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
    const double* piv = pi_ + ns_;
    const int32_t count = static_cast<int32_t>(fallen_.size());
    std::vector<std::vector<Hit>> hits(threads_);
    std::atomic<bool> cancelled{false};
    parallel_rows(count, threads_, [&](int32_t lo, int32_t hi, int t) {
      NodeStack stack;
      for (int32_t f = lo; f < hi; ++f) {
        if (((f - lo) & 127) == 0 && ctl_ && ctl_->cancel.load()) {
          cancelled = true;
          return;
        }
        const int32_t j = fallen_[f];
        const double* yq = c_.target_points() + static_cast<size_t>(j) * tree_->dim();
        const double pv = piv[j];
        stack.start();
        while (!stack.empty()) {
          const int32_t node = stack.pop().node;
          if (!holds_settled_[node]) continue;
          // The bound is below c - pi_s for every source inside; the slack covers the
          // rounding of key < pi_s against it.
          const double bound = node_bound(*source_tree_, yq, node);
          if (bound + pv >= 8 * kUnitRoundoff * (largest + std::fabs(pv) + std::fabs(bound))) continue;
          const int32_t ch = source_tree_->child(node);
          if (ch >= 0) {
            stack.push(ch, 0.0), stack.push(ch + 1, 0.0);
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
    TopK by_reduced(dynamic_count());
    NodeStack stack;
    for (size_t h = 0; h < all.size();) {
      const int32_t i = all[h].i;
      const double pu = pi_[i], mu = magnitude_[i];
      int32_t violator = -1;
      double violator_cost = 0.0;
      const double least_key = all[h].key;  // sorted by key within a source
      for (; h < all.size() && all[h].i == i; ++h)
        if (violator < 0 && violates(all[h].c - pu + piv[all[h].j], all[h].c, mu, magnitude_[ns_ + all[h].j]))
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
    if (pass_pi_.empty()) return false;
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
    double largest = 0.0;
    for (int32_t v = 0; v < ns_ + mt_; ++v) largest = std::max({largest, magnitude_[v], std::fabs(pass_pi_[v])});
    rise_slack_ = 8 * kUnitRoundoff * largest;
    return true;
  }

  static constexpr double kNoCeiling = std::numeric_limits<double>::infinity();
  // A first pass's search starts knowing a bound: the previous source (its neighbour:
  // sources are numbered in k-d order) listed k distinct targets, so source i's k-th least
  // key is at most the largest of its keys to those, and nodes whose bound is above that
  // hold none of its k. Without it the depth-first search spends its first leaves finding
  // such a bound: CauchyDensity 256²'s fine first pass 0.30 -> 0.20 s. Ties at the bound
  // stay in (the ceiling is the next double up), but which of several tied targets a list
  // keeps can change. The first source of each kRowBlock starts without one, so that the
  // lists do not depend on which thread filled which block; and so does every
  // source when there are fewer than k targets (a list then repeats its least).
  double ceiling_from(int32_t i, const int32_t* targets, int k, const double* height) const {
    double most = -std::numeric_limits<double>::infinity();
    for (int q = 0; q < k; ++q) most = std::max(most, c_(i, targets[q]) + height[targets[q]]);
    return std::nextafter(most, kNoCeiling);
  }

  // Branch and bound for the least keys c_ij + height[j] of source i, with the tree's
  // per-node least heights set from the same `height`. A node is skipped when its bound is
  // no less than the k-th key found; in floating point the bound never exceeds the key of
  // a point inside (see box_bound).
  // With `skip_above` (the source's own rise since the last pass less rise_slack_, given
  // when its carried bound allows: see settle_err_), nodes whose targets all rose at least
  // that much are skipped too; with `ceiling`, nodes whose bound reaches it.
  // With `ties` (height: the target potentials), the arcs met in its leaves that are tied
  // with the source's potential go there too.
  struct TieSink {
    std::vector<TieArc>* out;
    const int32_t* parent;  // the tree's: its arcs are not kept
    int32_t ns, i;
    double most;  // the largest key that ties with the source's potential
    int32_t met = 0;
    void offer(int32_t j, double c) {
      if (met >= Shortlist::kMaxTies || is_tree_arc(parent, ns, i, j)) return;
      out->push_back({i, j, c}), ++met;
    }
  };
  void search_least(int32_t i, const double* xq, TopK& top, NodeStack& stack, const double* height,
                    const double* skip_above = nullptr, double ceiling = kNoCeiling, TieSink* ties = nullptr) const {
    stack.start();
    while (!stack.empty()) {
      const auto [node, bound] = stack.pop();
      if (bound >= std::min(top.threshold(), ceiling)) continue;
      if (skip_above && least_rise_[node] >= *skip_above) continue;
      const int32_t ch = tree_->child(node);
      if (ch < 0) {
        for (int32_t j = tree_->begin(node), e = tree_->end(node); j < e; ++j) {
          const double c = c_(i, j), key = c + height[j];
          top.offer(key, c, j);
          if (ties && key <= ties->most) ties->offer(j, c);
        }
        continue;
      }
      const double limit = std::min(top.threshold(), ceiling);
      const double b0 = node_bound(*tree_, xq, ch, limit), b1 = node_bound(*tree_, xq, ch + 1, limit);
      // Push the farther child first so the nearer one is searched first.
      if (b0 <= b1) {
        if (b1 < limit) stack.push(ch + 1, b1);
        if (b0 < limit) stack.push(ch, b0);
      } else {
        if (b0 < limit) stack.push(ch, b0);
        if (b1 < limit) stack.push(ch + 1, b1);
      }
    }
  }

  // Heights for the k-d search, with planes under them where the cost can use them.
  void set_tree_heights(const double* h) { tree_->set_heights(h, c_.uses_planes() ? c_.target_points() : nullptr); }

  // A lower bound of cost + height from xq to a tree node's points (node_lower_bound).
  double node_bound(const double* xq, int32_t node) const { return node_bound(*tree_, xq, node); }
  DI_HOT double node_bound(const KdTree& tree, const double* xq, int32_t node,
                    double limit = std::numeric_limits<double>::infinity()) const {
    return node_lower_bound(c_, tree, xq, node, limit);
  }

  // A target whose arc from source i violates (its cost in `cost`), or -1. With
  // `skip_above` it passes over the nodes the source's own search skipped (see
  // search_least): their arcs cannot violate, so the first violating target found is the
  // same.
  int32_t any_violation_below(int32_t i, const double* xq, double pu, double mu, NodeStack& stack,
                              const double* piv, const double* magv, double& cost,
                              const double* skip_above = nullptr) const {
    stack.start();
    while (!stack.empty()) {
      const int32_t node = stack.pop().node;
      if (skip_above && least_rise_[node] >= *skip_above) continue;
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
        if (b < pu) stack.push(side, b);
      }
    }
    return -1;
  }

  // The dynamic list of source i (at `at`) holds its least reduced costs; when ties or
  // the per-arc noise bounds leave every one of them within noise while another arc
  // violates (many equal costs on lattices), that arc takes the last place, so the round
  // can pivot on it (without it the pass would find the same violation for ever).
  void keep_violator(int32_t i, size_t at, int32_t j, double c) {
    const int dynamic = dynamic_count();
    const double pu = pi_[i], mu = magnitude_[i];
    for (int q = 0; q < dynamic; ++q) {
      const int32_t jj = list_->target[at + q];
      if (violates(list_->cost[at + q] - pu + pi_[ns_ + jj], list_->cost[at + q], mu, magnitude_[ns_ + jj])) return;
    }
    list_->target[at + dynamic - 1] = j;
    list_->cost[at + dynamic - 1] = c;
  }
};

// The first pass, beside the first round or (finish) on its own. A first pass lists each source's targets by the
// guide alone (PricingPass::fill_first_rows), not by the tree, so the first round need not
// wait for all of it: helper threads fill the lists a block of kRowBlock sources at a time,
// in source order, while the round pivots, and a search that reaches a source whose block is
// not filled yet fills the next blocks itself until it is (or waits for the one a helper
// holds). A block's lists are the same whoever fills it, so the pivots are those of the pass
// run first, to the bit. What it saves is the filling the helper does while the other thread
// pivots: the round's first searches are a few sources long, so the pivoting thread catches
// up and fills ~30 % of the blocks itself (DOTmark-style 256²: ~20 % of a first pass's
// one-thread time saved against splitting it over two threads; docs/solver.md).
template <class Pass>
class FirstPassBeside {
 public:
  FirstPassBeside(const Pass& pass, int32_t sources, int helpers)
      : pass_(pass), blocks_((sources + kRowBlock - 1) / kRowBlock), sources_(sources), done_(blocks_) {
    for (auto& d : done_) d.store(0, std::memory_order_relaxed);
    const int k = pass.fixed_count() + pass.dynamic_count();
    for (int t = 0; t <= helpers; ++t) slots_.push_back(std::make_unique<Slot>(k));
    try {
      for (int t = 0; t < helpers; ++t) threads_.emplace_back([this, t] { help(t); });
    } catch (const std::system_error&) {  // fewer helpers, or none: the searches fill what is left
    }
  }
  FirstPassBeside(const FirstPassBeside&) = delete;
  FirstPassBeside& operator=(const FirstPassBeside&) = delete;
  ~FirstPassBeside() {
    stop_.store(true, std::memory_order_relaxed);
    for (auto& th : threads_) th.join();
  }

  // Source i's list is filled (the caller's thread only; it fills blocks while it waits).
  // False once the solve was cancelled: the lists may then be partly empty.
  bool ready(int32_t i) {
    const int32_t b = i / kRowBlock;
    while (!done_[b].load(std::memory_order_acquire))
      if (!claim(slots_.size() - 1)) DI_SPIN_PAUSE();  // every block is taken: a helper has it
    return !cancelled_.load(std::memory_order_relaxed);
  }
  bool finished() const { return filled_.load(std::memory_order_acquire) == blocks_; }
  // Fills blocks on the caller's thread until every one is filled (the pass on its own);
  // false when the solve was cancelled.
  bool finish() {
    while (claim(slots_.size() - 1)) {
    }
    while (!finished()) DI_SPIN_PAUSE();
    return !cancelled();
  }
  bool cancelled() const { return cancelled_.load(std::memory_order_relaxed); }

 private:
  struct Slot {  // one filling thread's scratch
    explicit Slot(int k) : top(k) {}
    TopK top;
    NodeStack stack;
  };
  const Pass& pass_;
  const int32_t blocks_, sources_;
  std::vector<std::atomic<uint8_t>> done_;  // per block: its lists are written
  std::vector<std::unique_ptr<Slot>> slots_;  // the helpers', then the caller's
  std::vector<std::thread> threads_;
  std::atomic<int32_t> next_{0}, filled_{0};  // the next block to take; blocks written
  std::atomic<bool> stop_{false}, cancelled_{false};

  // Takes the next block and fills it; false when every block was taken (then next_ is
  // left alone, so however long a search waits it cannot run past blocks_ + threads).
  bool claim(size_t slot) {
    if (next_.load(std::memory_order_relaxed) >= blocks_) return false;
    const int32_t b = next_.fetch_add(1, std::memory_order_relaxed);
    if (b >= blocks_) return false;
    const int32_t lo = b * kRowBlock, hi = std::min(sources_, lo + kRowBlock);
    if (cancelled_.load(std::memory_order_relaxed) || !pass_.fill_first_rows(lo, hi, slots_[slot]->top, slots_[slot]->stack))
      cancelled_.store(true, std::memory_order_relaxed);
    done_[b].store(1, std::memory_order_release);
    filled_.fetch_add(1, std::memory_order_acq_rel);
    return true;
  }
  void help(int t) {
    while (!stop_.load(std::memory_order_relaxed) && claim(static_cast<size_t>(t))) {
    }
  }
};

}  // namespace di
