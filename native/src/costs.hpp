// Ground costs for the transport solver. Each cost works on compacted indices
// (zero-mass nodes removed) and is evaluated on the fly: no per-arc storage.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "hot.hpp"
#include "kdtree.hpp"

namespace di {

inline double power_p(double d, double p) {
  if (p == 1.0) return d;
  if (p == 2.0) return d * d;
  return std::pow(d, p);
}

// A cost matrix supplied by the caller (row-major, original shape rows x cols).
struct DenseCost {
  static constexpr bool kPrunable = false;  // no geometry: pricing needs full passes
  const double* matrix;
  std::vector<int64_t> row_offset;  // active source -> matrix row start
  std::vector<int32_t> column;      // active target -> matrix column

  DenseCost(const double* c, int64_t cols, const std::vector<int32_t>& rows,
            const std::vector<int32_t>& cols_kept)
      : matrix(c), column(cols_kept) {
    row_offset.reserve(rows.size());
    for (int32_t r : rows) row_offset.push_back(static_cast<int64_t>(r) * cols);
  }
  double operator()(int32_t i, int32_t j) const { return matrix[row_offset[i] + column[j]]; }
  // Largest |cost| over the active block (the artificial arcs' cost must exceed it).
  double upper_bound() const {
    double best = 0.0;
    for (size_t i = 0; i < row_offset.size(); ++i) {
      const double* row = matrix + row_offset[i];
      for (int32_t c : column) best = std::max(best, std::fabs(row[c]));
    }
    return best;
  }
};

// Squared distance from x to the box [lo, hi] per coordinate gap. Correctly rounded
// subtraction and products are monotone, so for points inside the box this is <= the
// squared distance computed the same way: the bound is exact in floating point. The gap
// is lo - x, x - hi or 0, whichever is largest (lo <= hi): max instructions, no branch
// on which side of the box x lies (a search asks this of millions of boxes).
inline double box_gap2(const double* x, const double* lo, const double* hi, int dim) {
  double s = 0.0;
  for (int d = 0; d < dim; ++d) {
    const double g = std::max(std::max(lo[d] - x[d], x[d] - hi[d]), 0.0);
    s += g * g;
  }
  return s;
}

// The same between two boxes: per coordinate the gap lo - ahi, alo - hi or 0. For x in
// [alo, ahi] and y in [lo, hi], |x - y| >= that gap in exact arithmetic, and rounding is
// monotone, so this is <= the squared distance of any such pair computed as the cost does.
inline double box_box_gap2(const double* alo, const double* ahi, const double* lo, const double* hi, int dim) {
  double s = 0.0;
  for (int d = 0; d < dim; ++d) {
    const double g = std::max(std::max(lo[d] - ahi[d], alo[d] - hi[d]), 0.0);
    s += g * g;
  }
  return s;
}

// A bound through sqrt/pow/asin may round up by an ulp or two; shave it so it stays a bound.
inline double shaved(double bound) { return bound * (1.0 - 1e-9); }

// Copies the active points so that the hot loops read contiguous memory.
inline std::vector<double> gather_points(const double* pts, int dim, const std::vector<int32_t>& keep) {
  std::vector<double> out(keep.size() * static_cast<size_t>(dim));
  for (size_t k = 0; k < keep.size(); ++k)
    for (int d = 0; d < dim; ++d) out[k * dim + d] = pts[static_cast<size_t>(keep[k]) * dim + d];
  return out;
}

// |x - y|^p in R^dim. D > 0 fixes the dimension at compile time for the common cases.
template <int D>
struct EuclideanCost {
  static constexpr bool kPrunable = true;
  std::vector<double> xs, ys;
  int dim;
  double p;
  EuclideanCost(const double* x, const double* y, int dim_, double p_, const std::vector<int32_t>& si,
                const std::vector<int32_t>& tj)
      : xs(gather_points(x, dim_, si)), ys(gather_points(y, dim_, tj)), dim(dim_), p(p_) {}
  double operator()(int32_t i, int32_t j) const {
    const int d_count = D > 0 ? D : dim;
    const double* a = &xs[static_cast<size_t>(i) * d_count];
    const double* b = &ys[static_cast<size_t>(j) * d_count];
    double s = 0.0;
    for (int d = 0; d < d_count; ++d) {
      const double t = a[d] - b[d];
      s += t * t;
    }
    if (p == 2.0) return s;
    return power_p(std::sqrt(s), p);
  }
  double upper_bound() const {
    const int d_count = D > 0 ? D : dim;
    double s = 0.0;
    for (int d = 0; d < d_count; ++d) {
      double lo = INFINITY, hi = -INFINITY;
      for (size_t k = d; k < xs.size(); k += d_count) lo = std::min(lo, xs[k]), hi = std::max(hi, xs[k]);
      for (size_t k = d; k < ys.size(); k += d_count) lo = std::min(lo, ys[k]), hi = std::max(hi, ys[k]);
      if (hi > lo) s += (hi - lo) * (hi - lo);
    }
    return power_p(std::sqrt(s), p) * (1.0 + 1e-12);
  }
  // Pruning interface: points embedded in R^embed_dim(), and a lower bound of the cost from
  // source point x to any target inside the box [lo, hi].
  int embed_dim() const { return D > 0 ? D : dim; }
  const double* source_points() const { return xs.data(); }
  const double* target_points() const { return ys.data(); }
  DI_HOT double box_bound(const double* x, const double* lo, const double* hi) const {
    const double s = box_gap2(x, lo, hi, D > 0 ? D : dim);
    return p == 2.0 ? s : shaved(power_p(std::sqrt(s), p));
  }
  // A lower bound of the cost from any point of the box [alo, ahi] to any of [lo, hi].
  DI_HOT double box_box_bound(const double* alo, const double* ahi, const double* lo, const double* hi) const {
    const double s = box_box_gap2(alo, ahi, lo, hi, D > 0 ? D : dim);
    return p == 2.0 ? s : shaved(power_p(std::sqrt(s), p));
  }
  // With heights h >= alpha + beta . (y - o) over the box, o its centre (KdTree::plane):
  // |x - y|^2 + h >= |y - x'|^2 + alpha + beta . (x - o) - |beta|^2 / 4 with x' = x - beta / 2,
  // so the box distance from the shifted point bounds cost plus height. The terms cancel,
  // so the bound is lowered by far more than their rounding: 1e-10 of their magnitudes,
  // and for the rounding of x' (an ulp of |x| + |beta|) times the distance.
  bool uses_planes() const { return p == 2.0 && (D > 0 ? D : dim) <= KdTree::kMaxPlaneDim; }
  DI_HOT double plane_bound(const double* x, const double* lo, const double* hi, const double* plane) const {
    const int d_count = D > 0 ? D : dim;
    double shifted[D > 0 ? D : KdTree::kMaxPlaneDim], tilt = 0.0, tilt_size = 0.0, bb = 0.0, coords = 0.0;
    const double* beta = plane + 1;
    for (int d = 0; d < d_count; ++d) {
      shifted[d] = x[d] - 0.5 * beta[d];
      const double t = beta[d] * (x[d] - 0.5 * (lo[d] + hi[d]));
      tilt += t, tilt_size += std::fabs(t), bb += beta[d] * beta[d], coords += std::fabs(x[d]) + std::fabs(beta[d]);
    }
    const double gap = box_gap2(shifted, lo, hi, d_count), alpha = plane[0], size = plane[d_count + 1];
    const double slack = 1e-10 * (gap + std::fabs(alpha) + tilt_size + 0.25 * bb + size) + 1e-13 * (std::sqrt(gap) + coords) * coords;
    return gap + alpha + tilt - 0.25 * bb - slack;
  }
};

// Geodesic (great-circle) distance^p between unit vectors of R^dim (S^{dim-1}).
struct SphereCost {
  static constexpr bool kPrunable = true;
  std::vector<double> xs, ys;
  int dim;
  double p;
  SphereCost(const double* x, const double* y, int dim_, double p_, const std::vector<int32_t>& si,
             const std::vector<int32_t>& tj)
      : xs(gather_points(x, dim_, si)), ys(gather_points(y, dim_, tj)), dim(dim_), p(p_) {}
  double operator()(int32_t i, int32_t j) const {
    const double* a = &xs[static_cast<size_t>(i) * dim];
    const double* b = &ys[static_cast<size_t>(j) * dim];
    // 2 atan2(|a - b|, |a + b|) is accurate near 0 and pi, unlike acos of the dot product.
    double diff2 = 0.0, sum2 = 0.0;
    for (int d = 0; d < dim; ++d) {
      const double m = a[d] - b[d], s = a[d] + b[d];
      diff2 += m * m;
      sum2 += s * s;
    }
    const double angle = 2.0 * std::atan2(std::sqrt(diff2), std::sqrt(sum2));
    return power_p(angle, p);
  }
  double upper_bound() const { return power_p(M_PI, p) * (1.0 + 1e-12); }
  bool uses_planes() const { return false; }
  double plane_bound(const double*, const double*, const double*, const double*) const { return -INFINITY; }
  // The chord |a - b| >= the box distance, and the angle 2 asin(chord / 2) grows with it.
  int embed_dim() const { return dim; }
  const double* source_points() const { return xs.data(); }
  const double* target_points() const { return ys.data(); }
  DI_HOT double box_bound(const double* x, const double* lo, const double* hi) const {
    // Points pass validation with norms within 1e-6 of 1, which moves the atan2 angle of
    // the cost by about that much relative: shave the bound by more.
    const double chord = std::sqrt(box_gap2(x, lo, hi, dim));
    return power_p(2.0 * std::asin(std::min(1.0, 0.5 * chord)), p) * (1.0 - 1e-5);
  }
  // The same from any point of the box [alo, ahi]: the chord is at least the boxes' gap.
  DI_HOT double box_box_bound(const double* alo, const double* ahi, const double* lo, const double* hi) const {
    const double chord = std::sqrt(box_box_gap2(alo, ahi, lo, hi, dim));
    return power_p(2.0 * std::asin(std::min(1.0, 0.5 * chord)), p) * (1.0 - 1e-5);
  }
};

// Flat torus with the given periods: each coordinate difference wraps to the short way round.
struct TorusCost {
  static constexpr bool kPrunable = true;
  std::vector<double> xs, ys, periods;
  int dim;
  double p;
  std::vector<double> xw, yw;  // coordinates wrapped into [0, period): the pruning embedding
  TorusCost(const double* x, const double* y, int dim_, const double* periods_, double p_,
            const std::vector<int32_t>& si, const std::vector<int32_t>& tj)
      : xs(gather_points(x, dim_, si)), ys(gather_points(y, dim_, tj)), periods(periods_, periods_ + dim_),
        dim(dim_), p(p_), xw(wrap(xs)), yw(wrap(ys)) {}
  std::vector<double> wrap(std::vector<double> pts) const {
    for (size_t k = 0; k < pts.size(); ++k) {
      const double L = periods[k % dim];
      double t = std::fmod(pts[k], L);
      pts[k] = t < 0 ? t + L : t;
    }
    return pts;
  }
  double operator()(int32_t i, int32_t j) const {
    const double* a = &xs[static_cast<size_t>(i) * dim];
    const double* b = &ys[static_cast<size_t>(j) * dim];
    double s = 0.0;
    for (int d = 0; d < dim; ++d) {
      const double L = periods[d];
      double t = std::fabs(a[d] - b[d]);
      t = std::fmod(t, L);
      t = std::min(t, L - t);
      s += t * t;
    }
    if (p == 2.0) return s;
    return power_p(std::sqrt(s), p);
  }
  double upper_bound() const {
    double s = 0.0;
    for (double L : periods) s += 0.25 * L * L;
    return power_p(std::sqrt(s), p) * (1.0 + 1e-12);
  }
  bool uses_planes() const { return false; }
  double plane_bound(const double*, const double*, const double*, const double*) const { return -INFINITY; }
  // Per coordinate, the way round the circle from x to the arc [lo, hi] (all in [0, L)).
  int embed_dim() const { return dim; }
  const double* source_points() const { return xw.data(); }
  const double* target_points() const { return yw.data(); }
  DI_HOT double box_bound(const double* x, const double* lo, const double* hi) const {
    double s = 0.0;
    for (int d = 0; d < dim; ++d) {
      if (x[d] >= lo[d] && x[d] <= hi[d]) continue;
      const double L = periods[d];
      const double a = std::fabs(x[d] - lo[d]), b = std::fabs(x[d] - hi[d]);
      // Wrapping moved coordinates by up to an ulp of L: keep the bound below the cost.
      const double g = std::max(0.0, std::min(std::min(a, L - a), std::min(b, L - b)) - 1e-12 * L);
      s += g * g;
    }
    return shaved(power_p(std::sqrt(s), p));
  }
  // Per coordinate, the way round the circle between the arcs [alo, ahi] and [lo, hi].
  DI_HOT double box_box_bound(const double* alo, const double* ahi, const double* lo, const double* hi) const {
    double s = 0.0;
    for (int d = 0; d < dim; ++d) {
      if (ahi[d] >= lo[d] && alo[d] <= hi[d]) continue;  // the arcs overlap
      const double L = periods[d];
      const double a = lo[d] > ahi[d] ? lo[d] - ahi[d] : alo[d] - hi[d];        // the gap one way
      const double b = lo[d] > ahi[d] ? L - hi[d] + alo[d] : L - ahi[d] + lo[d];  // the other
      const double g = std::max(0.0, std::min(a, b) - 1e-12 * L);
      s += g * g;
    }
    return shaved(power_p(std::sqrt(s), p));
  }
};

// A lower bound of cost + height from xq to the points of a tree node: the box's distance
// plus the node's least height, or through the plane under its heights where the tree
// keeps planes and the cost can use them. Where the first already reaches `limit` (the
// node will be skipped), the plane is not tried.
template <class Cost>
DI_HOT double node_lower_bound(const Cost& cost, const KdTree& tree, const double* xq, int32_t node,
                               double limit = std::numeric_limits<double>::infinity()) {
  const double plain = cost.box_bound(xq, tree.lo(node), tree.hi(node)) + tree.least(node);
  if (!tree.has_planes() || plain >= limit) return plain;
  return std::max(plain, cost.plane_bound(xq, tree.lo(node), tree.hi(node), tree.plane(node)));
}

}  // namespace di
