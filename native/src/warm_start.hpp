// The warm start: a starting basis built from a feasible plan (a coarse level's optimum,
// refined), instead of the cold star on the artificial root.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

namespace di {

// A warm arc: (active source, active target) and its mass in the fixed-point units of the
// supplies (not rounded yet).
struct WarmArc {
  int32_t i, j;
  double mass;
};

// A strongly feasible spanning tree from a feasible plan's support: each component hangs
// from the root by one artificial arc that carries its fixed-point rounding residual (a
// source -> root arc with positive flow, or a root -> target arc with non-negative flow:
// zero flows then all point away from the root). Flows are recomputed in exact integers
// from the leaves inwards along a BFS tree of each component; where a node cannot pass a
// positive flow on (tiny masses next to dropped noise) its arc is cut and both parts hang
// from the root. Returns false after too many cuts (the solve then starts cold), else
// fills `parent` and `flow` (nodes: the ns sources, the targets, the root last; a node's
// flow is that of its arc to its parent, oriented source -> target as in the solver).
inline bool build_warm_tree(int32_t ns, const std::vector<WarmArc>& warm, const std::vector<int64_t>& supply,
                            const std::vector<int64_t>& demand, std::vector<int32_t>& parent,
                            std::vector<int64_t>& flow) {
  const int32_t nodes = ns + static_cast<int32_t>(demand.size()), root = nodes;
  double top = 0.0;
  for (const WarmArc& w : warm) top = std::max(top, w.mass);
  // Masses far below the largest are rounding noise of the caller's refinement (slivers
  // where two lists of cumulative sums meet): dropped, the component splits, and the root
  // arcs absorb the difference.
  const double floor = top * 1e-9;
  std::vector<int32_t> degree(nodes, 0);
  for (const WarmArc& w : warm)
    if (w.mass > floor) ++degree[w.i], ++degree[ns + w.j];
  std::vector<int32_t> start(nodes + 1, 0);
  for (int32_t v = 0; v < nodes; ++v) start[v + 1] = start[v] + degree[v];
  std::vector<int32_t> adj(start[nodes]), fill(start.begin(), start.end() - 1);
  for (const WarmArc& w : warm)
    if (w.mass > floor) adj[fill[w.i]++] = ns + w.j, adj[fill[ns + w.j]++] = w.i;
  std::vector<char> cut(adj.size(), 0);  // arcs removed where the integer flows did not fit
  auto remove_arc = [&](int32_t u, int32_t v) {
    for (int32_t e = start[u]; e < start[u + 1]; ++e)
      if (adj[e] == v) cut[e] = 1;
    for (int32_t e = start[v]; e < start[v + 1]; ++e)
      if (adj[e] == u) cut[e] = 1;
  };
  auto marginal = [&](int32_t v) { return v < ns ? supply[v] : demand[v - ns]; };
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
        delta += v < ns ? marginal(v) : -marginal(v);
        for (int32_t e = start[v]; e < start[v + 1]; ++e)
          if (!cut[e] && bfs_parent[adj[e]] == -2) bfs_parent[adj[e]] = -1, comp.push_back(adj[e]);
      }
      // It hangs from the root through its largest node of the side the residual needs.
      int32_t attach = -1;
      for (int32_t v : comp)
        if ((delta > 0) == (v < ns) && (attach < 0 || marginal(v) > marginal(attach))) attach = v;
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
  // The tree: the forest's arcs, and one root arc per component.
  parent.assign(nodes + 1, -1);
  flow.assign(nodes + 1, 0);
  for (size_t h = order.size(); h-- > 0;) {
    const int32_t v = order[h];
    parent[v] = bfs_parent[v] < 0 ? root : bfs_parent[v];
    flow[v] = arc_flow[v];
  }
  return true;
}

}  // namespace di
