// The multiscale start's two steps over whole levels (core/transport.py drives them): the
// k-d cells that cluster a level, and the north-west corner rule in every cell at once,
// which refines a coarse plan to the points (in numpy they were a noticeable share of a solve).
#pragma once

#include <algorithm>
#include <cstdint>
#include <limits>
#include <numeric>
#include <utility>
#include <vector>

namespace di {

// `rounds` times, every cell of more than `max_cell` points is split along its widest
// extent, at its median (the lower half taking floor(count / 2) points) moved to the
// nearest boundary between different values of that coordinate: the points tied with the
// median's go to the side that moves it least (below it when both are as near), unless
// all the cell's points are tied there. So a lattice's rows stay whole and its cells stay
// (rectilinear) lattices when its sides are no power of two; points without ties split at
// the median. Points tied on that coordinate keep their order from the rounds before.
// labels[k] is the cell of point k, cells numbered in their order along the splits. (Not
// KdTree::build: its nth_element splits order ties arbitrarily.)
//
// Both rules are for sizes that are no power of two (measured on DOTmark-style pairs,
// one thread, CauchyDensity 200²: 40,000 points in cells cut through rows took 3.9 s, in
// whole rows 2.5-2.9 s, and with cells of up to 2 points left whole 2.3 s; a cell of 2
// split into 1 + 1 in the last round left the first coarse level 29,632 cells, almost as
// many as its 40,000 points, where whole ones leave 21,568).
//
// That order is the stable sort's of each round, but no round sorts: a cell's points in
// it are ordered by their coordinates along the cell's split dimensions, the latest first
// (each once), then by index, so a selection of the median by that comparison gives the
// same halves in O(count) a cell where sorting took O(count log count) (200k random
// points, 17 rounds: 191-233 ms sorted, 90-116 ms selected; a 256² lattice 12 -> 20 ms).
inline void kd_cell_labels(const double* pts, int64_t count, int dim, int rounds, int64_t max_cell, int64_t* labels) {
  std::vector<int64_t> order(static_cast<size_t>(count)), bounds{0, count}, next;
  std::iota(order.begin(), order.end(), int64_t(0));
  std::vector<std::vector<int>> dims(1), next_dims;  // per cell: its split dimensions, latest first
  struct Keyed {
    double first, second;
    int64_t point;
  };
  std::vector<Keyed> keyed;  // one cell's points with their first two coordinates of the comparison
  std::vector<double> lo(dim), hi(dim);
  const int64_t whole = std::max<int64_t>(max_cell, 1);  // cells this small are done
  for (int r = 0; r < rounds; ++r) {
    next.assign(1, 0);
    next_dims.clear();
    for (size_t c = 0; c + 1 < bounds.size(); ++c) {
      const int64_t b = bounds[c], e = bounds[c + 1];
      if (e - b <= whole) {
        next.push_back(e);
        next_dims.push_back(std::move(dims[c]));
        continue;
      }
      std::fill(lo.begin(), lo.end(), std::numeric_limits<double>::infinity());
      std::fill(hi.begin(), hi.end(), -std::numeric_limits<double>::infinity());
      for (int64_t k = b; k < e; ++k)
        for (int d = 0; d < dim; ++d) {
          const double v = pts[order[k] * dim + d];
          lo[d] = std::min(lo[d], v), hi[d] = std::max(hi[d], v);
        }
      int widest = 0;
      for (int d = 1; d < dim; ++d)
        if (hi[d] - lo[d] > hi[widest] - lo[widest]) widest = d;
      std::vector<int> split{widest};
      for (int d : dims[c])
        if (d != widest) split.push_back(d);
      int64_t mid = b + (e - b) / 2;
      // The first two coordinates of the comparison and the point, in sequence: only
      // ties on both (a 3-D lattice) read further.
      const int second = split.size() > 1 ? split[1] : split[0];
      keyed.resize(static_cast<size_t>(e - b));
      for (int64_t k = b; k < e; ++k)
        keyed[k - b] = {pts[order[k] * dim + widest], pts[order[k] * dim + second], order[k]};
      std::nth_element(keyed.begin(), keyed.begin() + (mid - b), keyed.end(), [&](const Keyed& u, const Keyed& v) {
        if (u.first != v.first) return u.first < v.first;
        if (u.second != v.second) return u.second < v.second;
        for (size_t q = 2; q < split.size(); ++q) {
          const double pu = pts[u.point * dim + split[q]], pv = pts[v.point * dim + split[q]];
          if (pu < pv) return true;
          if (pv < pu) return false;
        }
        return u.point < v.point;
      });
      // The cut moves to the nearest boundary between different coordinates.
      const double at = keyed[mid - b].first;
      int64_t below = 0, upto = 0;
      for (const Keyed& q : keyed) below += q.first < at, upto += q.first <= at;
      if (below > 0 || upto < e - b) {
        const int64_t half = mid - b;
        const bool lower = below > 0 && (half - below <= upto - half || upto == e - b);
        const int64_t cut = lower ? below : upto;
        if (cut != half)
          std::partition(keyed.begin(), keyed.end(), [&](const Keyed& q) { return lower ? q.first < at : q.first <= at; });
        mid = b + cut;
      }
      for (int64_t k = b; k < e; ++k) order[k] = keyed[k - b].point;
      next.push_back(mid);
      next_dims.push_back(split);
      next.push_back(e);
      next_dims.push_back(std::move(split));
    }
    bounds.swap(next);
    dims.swap(next_dims);
  }
  for (size_t c = 0; c + 1 < bounds.size(); ++c)
    for (int64_t k = bounds[c]; k < bounds[c + 1]; ++k) labels[order[k]] = static_cast<int64_t>(c);
}

// The north-west corner rule in every cell at once: within each cell, list A against list
// B, each in the order of its key (1-D optimal for convex costs), B's masses rescaled to
// A's total in the cell. Writes pieces (index into A, index into B, mass), at most
// na + nb of them, and returns their number. The pieces of a cell form a staircase, so
// they hold no cycle; each list's last entry in a cell takes what rounding leaves.
inline int64_t north_west_cells(int64_t na, const int64_t* cell_a, const double* key_a, const double* mass_a,
                                int64_t nb, const int64_t* cell_b, const double* key_b, const double* mass_b,
                                int64_t cells, int64_t* out_a, int64_t* out_b, double* out_mass) {
  std::vector<double> tot_a(static_cast<size_t>(cells), 0.0), tot_b(static_cast<size_t>(cells), 0.0);
  for (int64_t i = 0; i < na; ++i) tot_a[cell_a[i]] += mass_a[i];
  for (int64_t j = 0; j < nb; ++j) tot_b[cell_b[j]] += mass_b[j];
  auto sorted = [](int64_t n, const int64_t* cell, const double* key) {
    std::vector<int64_t> order(static_cast<size_t>(n));
    std::iota(order.begin(), order.end(), int64_t(0));
    std::stable_sort(order.begin(), order.end(), [&](int64_t u, int64_t v) {
      return cell[u] < cell[v] || (cell[u] == cell[v] && key[u] < key[v]);
    });
    return order;
  };
  const std::vector<int64_t> oa = sorted(na, cell_a, key_a), ob = sorted(nb, cell_b, key_b);
  int64_t pieces = 0, p = 0, q = 0;
  while (p < na && q < nb) {
    const int64_t c = std::min(cell_a[oa[p]], cell_b[ob[q]]);
    if (cell_a[oa[p]] != cell_b[ob[q]]) {  // a cell with one side only: nothing to pair
      while (p < na && cell_a[oa[p]] == c) ++p;
      while (q < nb && cell_b[ob[q]] == c) ++q;
      continue;
    }
    const double scale = tot_b[c] > 0 ? tot_a[c] / tot_b[c] : 0.0;
    double ra = mass_a[oa[p]], rb = mass_b[ob[q]] * scale;
    for (;;) {
      const bool last_a = p + 1 == na || cell_a[oa[p + 1]] != c, last_b = q + 1 == nb || cell_b[ob[q + 1]] != c;
      const double piece = last_a && last_b ? std::max(ra, rb) : last_a ? rb : last_b ? ra : std::min(ra, rb);
      if (piece > 0) out_a[pieces] = oa[p], out_b[pieces] = ob[q], out_mass[pieces] = piece, ++pieces;
      if (last_a && last_b) {
        ++p, ++q;
        break;
      }
      const bool next_a = !last_a && (last_b || ra <= rb), next_b = !last_b && (last_a || rb <= ra);
      ra -= piece, rb -= piece;
      if (next_a) ra = mass_a[oa[++p]];
      if (next_b) rb = mass_b[ob[++q]] * scale;
    }
  }
  return pieces;
}

}  // namespace di
