// Ground costs for the transport solver. Each cost works on compacted indices
// (zero-mass nodes removed) and is evaluated on the fly: no per-arc storage.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

namespace di {

inline double power_p(double d, double p) {
  if (p == 1.0) return d;
  if (p == 2.0) return d * d;
  return std::pow(d, p);
}

// A cost matrix supplied by the caller (row-major, original shape rows x cols).
struct DenseCost {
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
};

// Geodesic (great-circle) distance^p between unit vectors of R^dim (S^{dim-1}).
struct SphereCost {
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
};

// Flat torus with the given periods: each coordinate difference wraps to the short way round.
struct TorusCost {
  std::vector<double> xs, ys, periods;
  int dim;
  double p;
  TorusCost(const double* x, const double* y, int dim_, const double* periods_, double p_,
            const std::vector<int32_t>& si, const std::vector<int32_t>& tj)
      : xs(gather_points(x, dim_, si)), ys(gather_points(y, dim_, tj)), periods(periods_, periods_ + dim_),
        dim(dim_), p(p_) {}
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
};

}  // namespace di
