// The blocked Euler tour against a naive tree (a parent array and a potential per node):
// random trees, random re-hangs as a pivot makes them (cut a subtree, re-root it at one of
// its nodes, hang it from a node outside, shift its potentials). After every re-hang each
// node's subtree in the tour must hold exactly the nodes of its naive subtree, every
// potential must equal the naive one (shifts are integers, so the sums are exact), and the
// blocks must stay consistent; every few re-hangs the offsets are folded away
// (clear_offsets), visiting every node after its parent.
// Prints one line per case: "tour nodes N capacity C rehangs R mismatches K blocks B ...".
#include <cstdio>
#include <random>
#include <vector>

#include "../src/euler_tour.hpp"

namespace {

struct NaiveTree {
  std::vector<int32_t> parent;
  std::vector<double> potential;
  std::vector<int32_t> order, size;  // preorder number and subtree size, from index()
  // Numbers the nodes depth first from `root`: the subtree of v is then the nodes whose
  // number lies in [order[v], order[v] + size[v]).
  void index(int32_t root) {
    const int32_t n = static_cast<int32_t>(parent.size());
    std::vector<std::vector<int32_t>> children(n);
    for (int32_t v = 0; v < n; ++v)
      if (v != root) children[parent[v]].push_back(v);
    order.assign(n, -1), size.assign(n, 1);
    std::vector<int32_t> stack{root}, post;
    int32_t next = 0;
    while (!stack.empty()) {
      const int32_t v = stack.back();
      stack.pop_back();
      order[v] = next++;
      post.push_back(v);
      for (int32_t c : children[v]) stack.push_back(c);
    }
    for (size_t k = post.size(); k-- > 1;) size[parent[post[k]]] += size[post[k]];
  }
  bool contains(int32_t top, int32_t u) const { return order[u] >= order[top] && order[u] < order[top] + size[top]; }
};

int64_t run_case(int32_t nodes, int32_t capacity, int rehangs, uint32_t seed, int64_t& worst_mergeable,
                 int64_t& most_blocks) {
  std::mt19937 rng(seed);
  const int32_t root = nodes - 1;
  NaiveTree naive;
  naive.parent.assign(nodes, -1);
  naive.potential.assign(nodes, 0.0);
  // A random tree: every node hangs from a node with a larger index (the root last), so
  // depths vary from paths to stars; potentials are sums of integer arc costs.
  for (int32_t v = root - 1; v >= 0; --v) {
    const int32_t span = std::uniform_int_distribution<int32_t>(1, std::max(1, (root - v) / ((v % 3) + 1)))(rng);
    naive.parent[v] = v + span;
  }
  std::vector<double> base(nodes, 0.0);
  di::BlockedEulerTour tour(base);
  tour.build(naive.parent, root, [&](int32_t v) {
    base[v] = base[naive.parent[v]] + static_cast<double>(static_cast<int32_t>(rng() % 2001) - 1000);
  }, capacity);
  naive.potential = base;
  int64_t mismatches = 0;
  std::vector<int32_t> path;
  for (int step = 0; step <= rehangs; ++step) {
    // Compare every node's subtree and potential.
    naive.index(root);
    for (int32_t v = 0; v < nodes; ++v) {
      if (tour.potential(v) != naive.potential[v]) ++mismatches;
      if (v == root) continue;
      int32_t count = 0;
      bool outside = false;
      tour.for_each_in_subtree(v, [&](int32_t u) { outside |= !naive.contains(v, u), ++count; });
      if (outside || count != naive.size[v]) ++mismatches;
    }
    const auto blocks = tour.check_blocks(root);
    if (!blocks.consistent || blocks.tokens != 3 * static_cast<int64_t>(nodes) - 2) ++mismatches;
    worst_mergeable = std::max(worst_mergeable, blocks.mergeable);
    most_blocks = std::max(most_blocks, blocks.blocks);
    // Every few re-hangs, the offsets are folded away as the solver's recompute does it:
    // each node but the root once, after its parent, its potential set from the naive one.
    if (step % 7 == 3) {
      std::vector<char> seen(nodes, 0);
      seen[root] = 1;
      int32_t visited = 0;
      base[root] = naive.potential[root];  // merges may have moved it; the caller sets it
      tour.clear_offsets([&](int32_t v) {
        if (v == root || seen[v] || !seen[naive.parent[v]]) ++mismatches;
        seen[v] = 1, ++visited;
        base[v] = naive.potential[v];
      });
      if (visited != nodes - 1) ++mismatches;
      for (int32_t v = 0; v < nodes; ++v)
        if (tour.potential(v) != naive.potential[v]) ++mismatches;
    }
    if (step == rehangs || nodes < 2) break;
    // A pivot's re-hang: w leaves its parent, q in w's subtree becomes its root, hung from p outside.
    const int32_t w = std::uniform_int_distribution<int32_t>(0, root - 1)(rng);
    std::vector<char> inside(nodes, 0);
    for (int32_t u = 0; u < nodes; ++u) inside[u] = naive.contains(w, u);
    std::vector<int32_t> in_list, out_list;
    for (int32_t u = 0; u < nodes; ++u) (inside[u] ? in_list : out_list).push_back(u);
    const int32_t q = in_list[rng() % in_list.size()];
    const int32_t p = out_list[rng() % out_list.size()];
    const double shift = static_cast<double>(static_cast<int32_t>(rng() % 2001) - 1000);
    path.clear();
    for (int32_t v = q;; v = naive.parent[v]) {
      path.push_back(v);
      if (v == w) break;
    }
    tour.rehang(path, p, shift);
    for (int32_t u = 0; u < nodes; ++u)
      if (inside[u]) naive.potential[u] += shift;
    for (size_t h = path.size() - 1; h > 0; --h) naive.parent[path[h]] = path[h - 1];
    naive.parent[q] = p;
  }
  return mismatches;
}

}  // namespace

int main() {
  struct Case {
    int32_t nodes, capacity;
    int rehangs;
  };
  const Case cases[] = {{2, 1, 20, }, {3, 1, 50}, {3, 2, 50}, {10, 1, 300}, {10, 3, 300}, {40, 2, 400},
                        {40, 8, 400}, {200, 4, 300}, {200, 0, 300}, {1000, 16, 1000}, {1000, 0, 1000}, {5000, 0, 300}};
  int64_t total = 0;
  uint32_t seed = 1;
  for (const Case& c : cases) {
    int64_t mergeable = 0, blocks = 0;
    const int64_t bad = run_case(c.nodes, c.capacity, c.rehangs, seed++, mergeable, blocks);
    total += bad;
    std::printf("tour nodes %d capacity %d rehangs %d mismatches %lld blocks %lld mergeable %lld\n", c.nodes,
                c.capacity, c.rehangs, static_cast<long long>(bad), static_cast<long long>(blocks),
                static_cast<long long>(mergeable));
  }
  return total == 0 ? 0 : 1;
}
