// A static k-d tree over the targets' embedded points, used to price all n*m pairs
// without touching them: for a source x and target "heights" h_j (the target potentials),
// the targets of least key c(x, y_j) + h_j are found by branch and bound, where a node is
// skipped when a lower bound of the cost to its box plus the least height inside it cannot
// beat the k-th best key found so far. The bound comes from the cost (Cost::box_bound).
//
// The tree stores no per-arc state: O(m) nodes, boxes and per-node least heights, which
// are recomputed in O(m) whenever the potentials are refreshed (O(m log m) with planes).
//
// Optionally (set_heights with the points) each node also keeps a plane under its heights,
// h_j >= alpha + beta . (y_j - o) for its points, o the centre of its box: the least-squares
// plane of its (y_j, h_j), lowered until it lies below all of them. Potentials near optimum are smooth, so the plane
// follows the heights closely where the least height alone is far below most of them; a
// cost that can use it (squared Euclidean: Cost::plane_bound) bounds a node much tighter.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <vector>

namespace di {

// The pending nodes of a depth-first search in a KdTree, each with the bound it was
// pushed with. Splits are at the median, so a tree of up to 2^31 points is at most 29
// levels deep, and a search that pushes at most the two children of each node it expands
// holds at most two a level: a fixed array, no allocation and no call per push.
struct NodeStack {
  static constexpr int kCapacity = 64;
  struct Item {
    int32_t node;
    double bound;
  };
  Item items[kCapacity];
  int top = 0;
  void start() { top = 1, items[0] = {0, -std::numeric_limits<double>::infinity()}; }  // the root
  bool empty() const { return top == 0; }
  void push(int32_t node, double bound) { items[top++] = {node, bound}; }
  Item pop() { return items[--top]; }
};

class KdTree {
 public:
  static constexpr int32_t kLeafSize = 8;
  static constexpr int kMaxPlaneDim = 16;  // planes are fitted up to this dimension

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
    plane_.clear();
    fitted_.clear();
    moments_.clear();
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
  bool has_planes() const { return !plane_.empty(); }
  // How many nodes the last set_heights kept the plane of, shifted, and how many of those
  // heights had not risen together (see fit_planes).
  int32_t shifted_planes() const { return shifted_; }
  int32_t loosened_planes() const { return loosened_; }
  // alpha, beta[dim], and the magnitude of the terms alpha was computed from (for slack).
  const double* plane(int32_t node) const { return &plane_[static_cast<size_t>(node) * (dim_ + 2)]; }

  // Least height per node; `height` is indexed by tree position. Children come after their
  // parent in node order, so one reverse sweep suffices.
  void set_heights(const double* height, const double* points = nullptr) {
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
    if (points && dim_ <= kMaxPlaneDim) {
      fit_planes(height, points);
      fitted_.assign(height, height + (nodes() ? end_[0] : 0));
    } else {
      plane_.clear(), fitted_.clear();
    }
  }

 private:
  // Per node the moments of its (y, h) from its children's (leaves from their points),
  // then the least-squares slope and the offset that puts the plane under every point.
  // A node whose heights all rose by the same amount since the last fit (to within 1e-12
  // of its plane's magnitude: far inside plane_bound's slack) keeps its slope, which a
  // refit would find again, and its offset rises by the least rise: the plane stays under
  // every height without a pass over its points. Between two pricing passes most nodes
  // moved with one subtree of the spanning tree or not at all.
  // The refits left are of the few large nodes that straddle the moved subtrees' edges,
  // and they cost the most (the root's is a pass over every point: counted on a
  // CauchyDensity 256² pair, nodes of 1024 or more points made 65-99 % of a pass's refit
  // work). A large node's plane is shifted by its least rise even when its heights did not
  // rise together, which leaves it below them by at most the spread of the rises, until
  // that looseness adds up to kLoosest of the squared diagonal of its box (the squared
  // Euclidean cost across it, the only cost planes serve). A loose plane only lets a
  // search look at its node's two children, which have bounds of their own.
  void fit_planes(const double* height, const double* points) {
    const int d = dim_, w = 2 + d + d * d + d;  // count, sum h, sum y, sum y y^T, sum y h
    std::vector<double>& mom = moments_;  // kept between calls: one fit per pricing pass
    // The points do not move: their count and moments are summed once, the heights' each time.
    const bool points_summed = mom.size() == static_cast<size_t>(nodes()) * w;
    if (!points_summed) mom.assign(static_cast<size_t>(nodes()) * w, 0.0);
    const bool incremental = plane_.size() == static_cast<size_t>(nodes()) * (d + 2) && !fitted_.empty();
    if (incremental) rise_lo_.resize(nodes()), rise_hi_.resize(nodes());
    else loose_.assign(nodes(), 0.0);
    shifted_ = loosened_ = 0;
    for (int32_t node = nodes() - 1; node >= 0; --node) {
      double* m = &mom[static_cast<size_t>(node) * w];
      const int32_t c = child_[node];
      if (c >= 0) {
        const double *m0 = &mom[static_cast<size_t>(c) * w], *m1 = &mom[static_cast<size_t>(c + 1) * w];
        if (!points_summed)
          for (int k = 0; k < 2 + d + d * d; ++k) m[k] = m0[k] + m1[k];
        m[1] = m0[1] + m1[1];
        for (int k = 2 + d + d * d; k < w; ++k) m[k] = m0[k] + m1[k];
        if (incremental)
          rise_lo_[node] = std::min(rise_lo_[c], rise_lo_[c + 1]), rise_hi_[node] = std::max(rise_hi_[c], rise_hi_[c + 1]);
        continue;
      }
      if (incremental) {
        double lo = std::numeric_limits<double>::infinity(), hi = -lo;
        for (int32_t j = begin_[node]; j < end_[node]; ++j) {
          const double r = height[j] - fitted_[j];
          lo = std::min(lo, r), hi = std::max(hi, r);
        }
        rise_lo_[node] = lo, rise_hi_[node] = hi;
      }
      double* yh = m + 2 + d + d * d;
      m[1] = 0.0;
      for (int a = 0; a < d; ++a) yh[a] = 0.0;
      for (int32_t j = begin_[node]; j < end_[node]; ++j) {
        const double* y = points + static_cast<size_t>(j) * d;
        m[1] += height[j];
        for (int a = 0; a < d; ++a) yh[a] += y[a] * height[j];
        if (points_summed) continue;
        m[0] += 1;
        for (int a = 0; a < d; ++a) {
          m[2 + a] += y[a];
          for (int b = 0; b < d; ++b) m[2 + d + a * d + b] += y[a] * y[b];
        }
      }
    }
    if (!incremental) plane_.assign(static_cast<size_t>(nodes()) * (d + 2), 0.0);
    double sys[kMaxPlaneDim * (kMaxPlaneDim + 1)];
    for (int32_t node = 0; node < nodes(); ++node) {
      const double* m = &mom[static_cast<size_t>(node) * w];
      double* out = &plane_[static_cast<size_t>(node) * (d + 2)];
      double* beta = out + 1;
      if (incremental) {
        const double lo = rise_lo_[node], hi = rise_hi_[node];
        // The rounding of lo and of the sum is a few ulps of the magnitude, which `size`
        // takes on: plane_bound lowers the bound by 1e-10 of it.
        const bool together = hi - lo <= 1e-12 * (std::fabs(out[0]) + out[d + 1]);
        const bool may_loosen = end_[node] - begin_[node] >= kLooseFrom && loose_[node] + (hi - lo) <= kLoosest * diagonal2(node);
        if (together || may_loosen) {
          out[0] += lo;
          out[d + 1] += std::max(std::fabs(lo), std::fabs(hi));
          if (!together) loose_[node] += hi - lo, ++loosened_;
          ++shifted_;
          continue;
        }
      }
      if (!loose_.empty()) loose_[node] = 0.0;
      // Covariance of y and of (y, h): Cov beta = cov_yh, solved with partial pivoting; a
      // direction without spread gets no slope.
      const double n = m[0];
      for (int a = 0; a < d; ++a) {
        for (int b = 0; b < d; ++b) sys[a * (d + 1) + b] = m[2 + d + a * d + b] - m[2 + a] * m[2 + b] / n;
        sys[a * (d + 1) + d] = m[2 + d + d * d + a] - m[2 + a] * m[1] / n;
      }
      solve_slope(sys, d, beta);
      // Relative to the box centre, so that coordinates far from the origin lose no digits.
      const double *lo = this->lo(node), *hi = this->hi(node);
      double alpha = std::numeric_limits<double>::infinity(), size = 0.0;
      for (int32_t j = begin_[node]; j < end_[node]; ++j) {
        const double* y = points + static_cast<size_t>(j) * d;
        double tilt = 0.0, tilt_size = 0.0;
        for (int a = 0; a < d; ++a) {
          const double t = beta[a] * (y[a] - 0.5 * (lo[a] + hi[a]));
          tilt += t, tilt_size += std::fabs(t);
        }
        alpha = std::min(alpha, height[j] - tilt);
        size = std::max(size, std::fabs(height[j]) + tilt_size);
      }
      out[0] = alpha;
      out[d + 1] = size;
    }
  }

  static constexpr int32_t kLooseFrom = 1024;  // points: large nodes' planes may loosen
  static constexpr double kLoosest = 0.01;
  double diagonal2(int32_t node) const {
    double s = 0.0;
    for (int a = 0; a < dim_; ++a) s += (hi(node)[a] - lo(node)[a]) * (hi(node)[a] - lo(node)[a]);
    return s;
  }

  static void solve_slope(double* sys, int d, double* beta) {
    int row[kMaxPlaneDim];
    bool dead[kMaxPlaneDim] = {};
    std::iota(row, row + d, 0);
    double scale = 0.0;
    for (int a = 0; a < d; ++a) scale = std::max(scale, std::fabs(sys[a * (d + 1) + a]));
    for (int col = 0; col < d; ++col) {
      int best = col;
      for (int r = col + 1; r < d; ++r)
        if (std::fabs(sys[row[r] * (d + 1) + col]) > std::fabs(sys[row[best] * (d + 1) + col])) best = r;
      std::swap(row[col], row[best]);
      const double* piv = &sys[row[col] * (d + 1)];
      if (!(std::fabs(piv[col]) > 1e-12 * scale)) {
        dead[col] = true;
        continue;
      }
      for (int r = col + 1; r < d; ++r) {
        double* cur = &sys[row[r] * (d + 1)];
        const double f = cur[col] / piv[col];
        for (int k = col; k <= d; ++k) cur[k] -= f * piv[k];
      }
    }
    for (int col = d - 1; col >= 0; --col) {
      if (dead[col]) {
        beta[col] = 0.0;
        continue;
      }
      const double* piv = &sys[row[col] * (d + 1)];
      double v = piv[d];
      for (int k = col + 1; k < d; ++k) v -= piv[k] * beta[k];
      beta[col] = v / piv[col];
      if (!std::isfinite(beta[col])) beta[col] = 0.0;
    }
  }

  int dim_ = 0;
  std::vector<int32_t> order_, begin_, end_, child_;
  std::vector<double> lo_, hi_, least_, plane_, moments_;
  int32_t shifted_ = 0, loosened_ = 0;
  std::vector<double> fitted_;            // the heights the planes were last set for
  std::vector<double> loose_;             // per node, how far its plane may be below a refit's
  std::vector<double> rise_lo_, rise_hi_;  // per node, its heights' least and largest rise since then
};

}  // namespace di
