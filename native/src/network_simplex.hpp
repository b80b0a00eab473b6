// Primal network simplex for the transportation problem on the implicit complete
// bipartite graph (sources -> targets), written for this project from the textbook
// algorithm (Ahuja, Magnanti & Orlin, ch. 11; Cunningham's strongly feasible trees;
// Kelly & O'Neill's block search pricing).
//
// Design:
//  * Masses are converted to 64-bit fixed point with an exact common total, so flow
//    updates, ratio tests and degeneracy decisions are exact integer arithmetic.
//  * Arcs are never stored. Pricing scans a shortlist (the k cheapest targets of every
//    source under the current duals, cost cached, and the arcs tied at the last pass
//    beside them) with block search (in a round's tail, the sources next to the last
//    pivot's two ends first); when the shortlist has no eligible arc, a pricing pass
//    over all n*m pairs (both cores) refreshes it.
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
//
// The parts, one file each: solver_support.hpp (options, result, fixed point),
// euler_tour.hpp (the tree's tour), pricing.hpp (the shortlist and the two rules that pick
// the entering arc), pricing_pass.hpp (the certifying pass over all pairs), warm_start.hpp
// (a starting tree from a coarse plan). Here: the main loop, a pivot, and solve_transport.
#pragma once

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <stdexcept>
#include <system_error>
#include <utility>
#include <vector>

#include "euler_tour.hpp"
#include "kdtree.hpp"
#include "pricing.hpp"
#include "pricing_pass.hpp"
#include "solver_support.hpp"
#include "threads.hpp"
#include "warm_start.hpp"

namespace di {

// The network simplex on the complete bipartite graph of `ns` sources and `mt` targets.
// Nodes are numbered sources, targets, then the artificial root. Each node but the root
// has one tree arc, to its parent, oriented by its side: a source's arc points to its
// parent (source -> target or source -> root), a target's arc points to it.
template <class Cost>
class TransportSimplex {
 public:
  // `tree`, `source_tree`, `guide`: see PricingPass. `warm` (optional): arcs of a feasible
  // forest (see build_warm_tree); when it does not give a tree the solve starts cold.
  TransportSimplex(const Cost& cost, int32_t ns, int32_t mt, const std::vector<int64_t>& supply,
                   const std::vector<int64_t>& demand, const Options& opt, Control* ctl, KdTree* tree = nullptr,
                   KdTree* source_tree = nullptr, std::vector<double> guide = {},
                   const std::vector<WarmArc>& warm = {})
      : c_(cost), ns_(ns), mt_(mt), root_(ns + mt), opt_(opt), ctl_(ctl),
        threads_(resolve_threads(opt.threads)),
        pass_(cost, ns, mt, opt, ctl, threads_, tree, source_tree, std::move(guide)),
        tour_(pi_) {
    const double largest = std::max(c_.upper_bound(), std::numeric_limits<double>::min());
    if (!std::isfinite(largest)) throw InputError("costs must be finite");
    // Potentials are sums of costs along tree paths of up to n + m arcs, and the artificial
    // arcs cost twice the largest: both must stay finite.
    if (largest > std::numeric_limits<double>::max() / (8.0 * (static_cast<double>(ns) + mt + 1)))
      throw InputError("the largest cost times (n + m) overflows the dual potentials; rescale the costs");
    // Any M above the largest cost drives the artificial flow out (a root path i->root->j
    // can always be replaced by the arc i->j); a small M keeps the potentials accurate.
    artificial_cost_ = 2.0 * largest;
    // Large problems fill the first lists beside the start and the first round
    // (FirstPassBeside): from here, while the starting tree is built.
    if (threads_ > 1 && ns_ >= kPartnerMinSources && pass_.first_pass_by_tree()) {
      pass_.begin_first_pass(list_);
      first_pass_.reset(new FirstPassBeside<PricingPass<Cost>>(pass_, ns_, threads_ - 1));
    }
    const int32_t nodes = root_ + 1;
    pi_.assign(nodes, 0.0);
    magnitude_.assign(nodes, 0.0);
    climb_mark_.assign(nodes, 0);
    warm_started_ = !warm.empty() && build_warm_tree(ns_, warm, supply, demand, parent_, flow_);
    if (!warm_started_) start_with_star(supply, demand);
    recompute_potentials();
  }

  bool warm_started() const { return warm_started_; }
  int64_t iterations() const { return iterations_; }
  int64_t rounds() const { return rounds_; }

  // Rounds of pivots, each ended by a certifying pass; optimal when a pass finds no
  // violating pair.
  Status run() {
    start_ = std::chrono::steady_clock::now();
    struct EndHelpers {  // no partner or filler runs on after run() returns, however it returns
      TransportSimplex& s;
      ~EndHelpers() { s.partner_.reset(), s.first_pass_.reset(); }
    } end_helpers{*this};
    for (;;) {
      if (ctl_) ctl_->phase.store(rounds_ == 0 ? 1 : 3);
      int64_t violating = ns_;  // the first lists being filled beside: every source counts
      if (!first_pass_) {
        if (rounds_ > 0) recompute_potentials();
        violating = pass_.run(list_, {pi_.data(), magnitude_.data(), parent_.data()});
      }
      ++rounds_;
      if (ctl_) ctl_->rounds.store(rounds_), ctl_->violations.store(violating);
      if (violating < 0) return CANCELLED;
      if (violating == 0) break;
      if (out_of_time()) return TIME_LIMIT;
      if (ctl_) ctl_->phase.store(2);
      blocks_.start_round(list_);
      if (!first_pass_) start_partner();
      for (int64_t entry; (entry = find_entering_arc()) >= 0;) {
        pivot(list_.source_of(entry), list_.target_of(entry), list_.cost_of(entry));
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
      partner_.reset();
      if (first_pass_) {
        const bool cancelled = first_pass_->cancelled();
        first_pass_.reset();
        if (cancelled) return CANCELLED;
      }
    }
    recompute_potentials();
    if (ctl_) ctl_->iterations.store(iterations_), ctl_->phase.store(4);
    return OPTIMAL;
  }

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
  // A node's potential (exact after run(): the tour's offsets are zero then).
  double potential(int32_t node) const { return pi_[node]; }

 private:
  const Cost& c_;
  int32_t ns_, mt_, root_;
  Options opt_;
  Control* ctl_;
  int threads_;
  double artificial_cost_ = 3.0;
  int64_t iterations_ = 0, rounds_ = 0;
  bool warm_started_ = false;
  std::chrono::steady_clock::time_point start_;

  std::vector<int32_t> parent_;
  std::vector<int64_t> flow_;  // on each node's arc to its parent
  // The potential of node v is tour_.potential(v) = pi_[v] + its block's offset; the
  // reduced cost of arc a->b is c_ab - pi(a) + pi(b). After recompute_potentials every
  // offset is zero and pi_ holds the potentials themselves.
  std::vector<double> pi_;
  // |pi| at the last recompute (exact there, in double-double): rounding noise in a reduced
  // cost is a few ulps of |c| + magnitude[a] + magnitude[b] + 2 drift_.
  std::vector<double> magnitude_;
  std::vector<double> pi_low_;  // low words of the double-double potentials (recompute only)
  double drift_ = 0.0;          // sum of |shift| of the pivots since the last recompute
  std::vector<int64_t> climb_mark_;  // join search: which end's climb passed a node, by pivot
  int64_t climb_stamp_ = 0;
  std::vector<int32_t> path_;  // a pivot's path from the re-hung subtree's new root up to the leaving arc

  Shortlist list_;
  PricingPass<Cost> pass_;
  BlockSearchPricing blocks_;
  // The scan partner of this round's block searches (large problems, two or more
  // threads): it joins a search after the first kAloneSources.
  static constexpr int32_t kPartnerMinSources = 4096;
  static constexpr int32_t kAloneSources = 4;
  std::unique_ptr<ScanPartner<TransportSimplex>> partner_;
  std::unique_ptr<FirstPassBeside<PricingPass<Cost>>> first_pass_;  // the first round's, while it fills
  BlockedEulerTour tour_;

  bool out_of_time() const {
    if (opt_.max_seconds <= 0) return false;
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    return s > opt_.max_seconds;
  }

  // The cold start: a star on the root (source -> root cost 0, root -> target cost M),
  // strongly feasible from the first pivot.
  void start_with_star(const std::vector<int64_t>& supply, const std::vector<int64_t>& demand) {
    parent_.assign(root_ + 1, -1);
    flow_.assign(root_ + 1, 0);
    for (int32_t v = root_ - 1; v >= 0; --v) {
      parent_[v] = root_;
      flow_[v] = v < ns_ ? supply[v] : demand[v - ns_];
    }
  }

  double tree_arc_cost(int32_t v) const {
    const int32_t par = parent_[v];
    if (par == root_) return v < ns_ ? 0.0 : artificial_cost_;
    return v < ns_ ? c_(v, par - ns_) : c_(par, v - ns_);
  }

  // Potentials from the tree, summed along each root path in double-double arithmetic:
  // a path of thousands of large costs of alternating sign would otherwise lose digits in
  // proportion to its length, and the reduced costs near zero that decide optimality are
  // differences of such sums. Each result is then within an ulp of the exact sum, so its
  // noise bound is just its own magnitude. The tour is built with it the first time, and
  // after that keeps its blocks, their offsets cleared.
  void recompute_potentials() {
    drift_ = 0.0;
    pi_[root_] = 0.0;
    magnitude_[root_] = 0.0;
    pi_low_.assign(root_ + 1, 0.0);
    auto exact = [&](int32_t v) {
      const int32_t par = parent_[v];
      const double c = v < ns_ ? tree_arc_cost(v) : -tree_arc_cost(v);
      const double hi = pi_[par], s = hi + c;
      const double bb = s - hi, err = (hi - (s - bb)) + (c - bb);  // TwoSum: s + err = hi + c
      const double low = pi_low_[par] + err;
      const double sum = s + low;
      pi_[v] = sum;
      pi_low_[v] = low - (sum - s);
      magnitude_[v] = std::fabs(sum);
    };
    if (tour_.nodes() == root_ + 1) tour_.clear_offsets(exact);
    else tour_.build(parent_, root_, exact);
  }

  // Large problems share each search with a second thread.
  void start_partner() {
    if (threads_ <= 1 || ns_ < kPartnerMinSources) return;
    try {
      partner_.reset(new ScanPartner<TransportSimplex>(*this));
    } catch (const std::system_error&) {  // no thread to be had: the searches go on alone
    }
  }

  // ---- A pivot: find the entering arc, the join, the leaving arc; change the flow; update
  // the tree and its potentials. ----

  int64_t find_entering_arc() {
    if (first_pass_) {
      // Until every first list is filled, a search prices a source once its list is.
      if (!first_pass_->finished())
        return blocks_.find_entering_arc(
            list_, [this](int32_t i) { return first_pass_->ready(i) ? best_in_list_of(i) : -1; });
      if (first_pass_->cancelled()) return -1;
      first_pass_.reset();
      start_partner();
    }
    auto best_in_list = [this](int32_t i) { return best_in_list_of(i); };
    // A search that prices more than a few sources is shared with the partner (the same
    // arc either way).
    if (partner_) {
      const int64_t entry = blocks_.find_entering_arc_shared(list_, best_in_list, *partner_, kAloneSources);
      if (partner_->unhelpful()) partner_.reset();  // the other core is busy: go on alone
      return entry;
    }
    return blocks_.find_entering_arc(list_, best_in_list);
  }

 public:
  // The most violating arc of source i's list, or -1 (read-only: the scan partner calls it).
  int64_t best_in_list_of(int32_t i) const {
    const double pu = tour_.potential(i), mu = magnitude_[i], drift = 2.0 * drift_;
    const size_t first = list_.first(i);
    double best = 0.0;
    int64_t best_entry = -1;
    for (int32_t q = 0; q < list_.per_source; ++q) {
      const int32_t b = ns_ + list_.target[first + q];
      const double c = list_.cost[first + q];
      const double r = c - pu + tour_.potential(b);
      if (r < best && violates(r, c, mu, magnitude_[b], opt_.tolerance, drift))
        best = r, best_entry = static_cast<int64_t>(first + q);
    }
    if (!list_.tie_begin.empty()) {
      for (int32_t k = list_.tie_begin[i], e = list_.tie_begin[i + 1]; k < e; ++k) {
        const int32_t b = ns_ + list_.tie_target[k];
        const double c = list_.tie_cost[k];
        const double r = c - pu + tour_.potential(b);
        if (r < best && violates(r, c, mu, magnitude_[b], opt_.tolerance, drift))
          best = r, best_entry = static_cast<int64_t>(list_.target.size()) + k;
      }
    }
    return best_entry;
  }

 private:
  // Where the tree paths from s and t meet: climb from both ends at once, each marking its
  // way, until one meets the other's path (no depths to keep up to date).
  int32_t find_join(int32_t s, int32_t t) {
    const int64_t mine = (climb_stamp_ += 2), theirs = mine + 1;
    int32_t a = s, b = t;
    climb_mark_[a] = mine;
    climb_mark_[b] = theirs;
    for (;;) {
      if (a != root_) {
        a = parent_[a];
        if (climb_mark_[a] == theirs) return a;
        climb_mark_[a] = mine;
      }
      if (b != root_) {
        b = parent_[b];
        if (climb_mark_[b] == mine) return b;
        climb_mark_[b] = theirs;
      }
    }
  }

  struct Leaving {
    int32_t node;  // the node whose arc to its parent leaves
    int64_t delta;
    bool on_source_side;
  };
  // The ratio test on the cycle s -> t (entering), t .. join, join .. s. Ties go to the last
  // blocking arc met walking the cycle in its direction from the join: that keeps the tree
  // strongly feasible.
  Leaving find_leaving_arc(int32_t s, int32_t t, int32_t join) const {
    Leaving out{-1, std::numeric_limits<int64_t>::max(), false};
    for (int32_t v = s; v != join; v = parent_[v])
      if (v < ns_ && flow_[v] < out.delta) out = {v, flow_[v], true};
    for (int32_t v = t; v != join; v = parent_[v])
      if (v >= ns_ && flow_[v] <= out.delta) out = {v, flow_[v], false};
    return out;
  }

  void change_flow(int32_t s, int32_t t, int32_t join, int64_t delta) {
    if (delta == 0) return;
    for (int32_t v = s; v != join; v = parent_[v]) flow_[v] += v < ns_ ? -delta : delta;
    for (int32_t v = t; v != join; v = parent_[v]) flow_[v] += v >= ns_ ? -delta : delta;
  }

  // The subtree below the leaving arc holds q (the entering arc's end on that side):
  // re-hang it from the other end p by the entering arc, shift its potentials, and turn
  // the parents along the path from q to the leaving arc round.
  void update_tree(int32_t q, int32_t p, const Leaving& out, double shift) {
    path_.clear();
    for (int32_t v = q;; v = parent_[v]) {
      path_.push_back(v);
      if (v == out.node) break;
    }
    tour_.rehang(path_, p, shift);
    int32_t prev = p;
    int64_t carry = out.delta;
    for (const int32_t v : path_) {
      const int64_t next_flow = flow_[v];
      parent_[v] = prev;
      flow_[v] = carry;
      prev = v;
      carry = next_flow;
    }
    drift_ += std::fabs(shift);
  }

  void pivot(int32_t i, int32_t j, double cij) {
    const int32_t s = i, t = ns_ + j;
    const double reduced = cij - tour_.potential(s) + tour_.potential(t);
    const int32_t join = find_join(s, t);
    const Leaving out = find_leaving_arc(s, t, join);
    change_flow(s, t, join, out.delta);
    const int32_t left_parent = parent_[out.node];
    blocks_.pivoted(i, left_parent == root_ ? -1 : out.node < ns_ ? out.node : left_parent);
    if (out.on_source_side) update_tree(s, t, out, reduced);
    else update_tree(t, s, out, -reduced);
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

// min over the points of a k-d tree of cost(query, point) + height: branch and bound on
// node_lower_bound (tree.set_heights first). `eval(pos)` is the cost from the query to the
// point at tree position pos, `xq` the query's embedded coordinates. The same minimum as a
// scan of every point, visiting a few leaves.
template <class Cost, class Eval>
double least_over_tree(const KdTree& tree, const Cost& cost, const double* xq, const double* height, Eval eval,
                       NodeStack& stack) {
  double best = std::numeric_limits<double>::infinity();
  stack.start();
  while (!stack.empty()) {
    const auto [node, bound] = stack.pop();
    if (bound >= best) continue;
    const int32_t ch = tree.child(node);
    if (ch < 0) {
      for (int32_t k = tree.begin(node), e = tree.end(node); k < e; ++k) best = std::min(best, eval(k) + height[k]);
      continue;
    }
    const double b0 = node_lower_bound(cost, tree, xq, ch, best), b1 = node_lower_bound(cost, tree, xq, ch + 1, best);
    if (b0 <= b1) {  // the nearer child last, so it is searched first
      if (b1 < best) stack.push(ch + 1, b1);
      if (b0 < best) stack.push(ch, b0);
    } else {
      if (b0 < best) stack.push(ch, b0);
      if (b1 < best) stack.push(ch + 1, b1);
    }
  }
  return best;
}

// A k-d tree over `count` points (row-major, `dim` each) with heights: height_of(k) for the
// point at input index k. Planes are fitted under the heights where the cost can use them:
// the duals of zero-mass points vary like the squared distance itself, so a node's least
// height alone bounds little (Shapes 512², 245k zero sources: 3.98 s of a 4.2 s solve).
template <class Cost, class HeightOf>
void build_height_tree(KdTree& tree, std::vector<double>& h, const Cost& cost, const double* pts, int32_t count,
                       int dim, HeightOf height_of) {
  tree.build(pts, count, dim);
  h.resize(static_cast<size_t>(count));
  for (int32_t k = 0; k < count; ++k) h[k] = height_of(tree.order()[k]);
  if (!cost.uses_planes()) {
    tree.set_heights(h.data());
    return;
  }
  std::vector<double> ordered(static_cast<size_t>(count) * dim);
  for (int32_t k = 0; k < count; ++k)
    std::copy_n(pts + static_cast<size_t>(tree.order()[k]) * dim, dim, ordered.begin() + static_cast<size_t>(k) * dim);
  tree.set_heights(h.data(), ordered.data());
}

// Both k-d trees are built at once on two threads from this many points a side (below it a
// thread costs about what it saves).
constexpr int32_t kTreesApartFrom = 4096;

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
      const auto ns = static_cast<int32_t>(src_keep.size()), mt = static_cast<int32_t>(tgt_keep.size());
      auto build = [&](int t) {
        if (t == 0) source_tree.build(first.source_points(), ns, first.embed_dim());
        else tree.build(first.target_points(), mt, first.embed_dim());
      };
      if (resolve_threads(opt.threads) > 1 && std::min(ns, mt) >= kTreesApartFrom) on_threads(2, build);
      else build(0), build(1);
      reorder(src_keep, supply, source_tree.order());
      reorder(tgt_keep, demand, tree.order());
      use_tree = true;
    }
    const Cost active = make_cost(src_keep, tgt_keep);
    std::vector<double> guide;
    if (opt.guide)
      for (int32_t j : tgt_keep) guide.push_back(opt.guide[j]);
    // Warm arcs in the active numbering, masses in fixed-point units.
    std::vector<WarmArc> warm;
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
  // heights (RBF weights leave many points without mass, and a scan of all pairs would
  // cost more than the solve), for a cost matrix a scan.
  std::vector<int32_t> zero_targets, zero_sources;
  for (int32_t j = 0; j < m; ++j)
    if (!tgt_active[j]) zero_targets.push_back(j);
  for (int32_t i = 0; i < n; ++i)
    if (!src_active[i]) zero_sources.push_back(i);
  if constexpr (Cost::kPrunable) {
    // Each search writes only its own dual: shared out over the threads, the same duals.
    const int threads = resolve_threads(opt.threads);
    std::vector<NodeStack> stacks(static_cast<size_t>(threads));
    const int ed = full.embed_dim();
    if (!zero_targets.empty() && !src_keep.empty()) {
      KdTree sources;
      std::vector<double> pts(src_keep.size() * static_cast<size_t>(ed)), h;
      for (size_t k = 0; k < src_keep.size(); ++k)
        for (int d = 0; d < ed; ++d) pts[k * ed + d] = full.source_points()[static_cast<size_t>(src_keep[k]) * ed + d];
      build_height_tree(sources, h, full, pts.data(), static_cast<int32_t>(src_keep.size()), ed,
                        [&](int32_t k) { return -res.u[src_keep[k]]; });
      parallel_rows(static_cast<int32_t>(zero_targets.size()), threads, [&](int32_t lo, int32_t hi, int t) {
        for (int32_t q = lo; q < hi; ++q) {
          const int32_t j = zero_targets[q];
          const double best = least_over_tree(sources, full, full.target_points() + static_cast<size_t>(j) * ed, h.data(),
                                              [&](int32_t k) { return full(src_keep[sources.order()[k]], j); }, stacks[t]);
          res.v[j] = std::isfinite(best) ? best : 0.0;
        }
      });
    }
    if (!zero_sources.empty()) {
      KdTree targets;
      std::vector<double> h;
      build_height_tree(targets, h, full, full.target_points(), m, ed, [&](int32_t j) { return -res.v[j]; });
      parallel_rows(static_cast<int32_t>(zero_sources.size()), threads, [&](int32_t lo, int32_t hi, int t) {
        for (int32_t q = lo; q < hi; ++q) {
          const int32_t i = zero_sources[q];
          const double best = least_over_tree(targets, full, full.source_points() + static_cast<size_t>(i) * ed, h.data(),
                                              [&](int32_t k) { return full(i, targets.order()[k]); }, stacks[t]);
          res.u[i] = std::isfinite(best) ? best : 0.0;
        }
      });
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
