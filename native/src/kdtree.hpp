// A static k-d tree over the targets' embedded points, used to price all n*m pairs
// without touching them: for a source x and target "heights" h_j (the target potentials),
// the targets of least key c(x, y_j) + h_j are found by branch and bound, where a node is
// skipped when a lower bound of the cost to its box plus the least height inside it cannot
// beat the k-th best key found so far. The bound comes from the cost (Cost::box_bound).
//
// The tree stores no per-arc state: O(m) nodes, boxes and per-node least heights, which
// are recomputed in O(m) whenever the potentials are refreshed.
#pragma once

#include <algorithm>
#include <cstdint>
#include <limits>
#include <numeric>
#include <vector>

namespace di {

class KdTree {
 public:
  static constexpr int32_t kLeafSize = 8;

  // Build over `count` points of dimension `dim` (row-major). Afterwards `order()` maps
  // tree position -> input index; node ranges refer to tree positions, so callers that
  // renumber their targets in tree order can index heights by position directly.
  void build(const double* pts, int32_t count, int dim) {
    dim_ = dim;
    order_.resize(count);
    std::iota(order_.begin(), order_.end(), 0);
    begin_.assign(1, 0);
    end_.assign(1, count);
    child_.assign(1, -1);
    lo_.clear();
    hi_.clear();
    for (size_t node = 0; node < begin_.size(); ++node) {
      const int32_t b = begin_[node], e = end_[node];
      // Tight box of the node's points.
      std::vector<double> lo(dim, std::numeric_limits<double>::infinity()), hi(dim, -std::numeric_limits<double>::infinity());
      for (int32_t k = b; k < e; ++k) {
        const double* p = pts + static_cast<size_t>(order_[k]) * dim;
        for (int d = 0; d < dim; ++d) lo[d] = std::min(lo[d], p[d]), hi[d] = std::max(hi[d], p[d]);
      }
      lo_.insert(lo_.end(), lo.begin(), lo.end());
      hi_.insert(hi_.end(), hi.begin(), hi.end());
      if (e - b <= kLeafSize) continue;
      int split = 0;
      for (int d = 1; d < dim; ++d)
        if (hi[d] - lo[d] > hi[split] - lo[split]) split = d;
      if (!(hi[split] > lo[split])) continue;  // all points coincide: keep one leaf
      const int32_t mid = b + (e - b) / 2;
      std::nth_element(order_.begin() + b, order_.begin() + mid, order_.begin() + e, [&](int32_t u, int32_t v) {
        return pts[static_cast<size_t>(u) * dim + split] < pts[static_cast<size_t>(v) * dim + split];
      });
      child_[node] = static_cast<int32_t>(begin_.size());
      begin_.push_back(b), end_.push_back(mid), child_.push_back(-1);
      begin_.push_back(mid), end_.push_back(e), child_.push_back(-1);
    }
    least_.assign(begin_.size(), 0.0);
  }

  const std::vector<int32_t>& order() const { return order_; }
  int32_t nodes() const { return static_cast<int32_t>(begin_.size()); }
  int dim() const { return dim_; }
  int32_t begin(int32_t node) const { return begin_[node]; }
  int32_t end(int32_t node) const { return end_[node]; }
  int32_t child(int32_t node) const { return child_[node]; }  // right child is child + 1; -1 for a leaf
  const double* lo(int32_t node) const { return &lo_[static_cast<size_t>(node) * dim_]; }
  const double* hi(int32_t node) const { return &hi_[static_cast<size_t>(node) * dim_]; }
  double least(int32_t node) const { return least_[node]; }

  // Least height per node; `height` is indexed by tree position. Children come after their
  // parent in node order, so one reverse sweep suffices.
  void set_heights(const double* height) {
    for (int32_t node = nodes() - 1; node >= 0; --node) {
      const int32_t c = child_[node];
      if (c >= 0) {
        least_[node] = std::min(least_[c], least_[c + 1]);
      } else {
        double best = std::numeric_limits<double>::infinity();
        for (int32_t k = begin_[node]; k < end_[node]; ++k) best = std::min(best, height[k]);
        least_[node] = best;
      }
    }
  }

 private:
  int dim_ = 0;
  std::vector<int32_t> order_, begin_, end_, child_;
  std::vector<double> lo_, hi_, least_;
};

}  // namespace di
