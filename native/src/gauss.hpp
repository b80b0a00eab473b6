// Sums of truncated Gaussians, out[q] += sum_i w_i exp(-d(c_i, p_q)^2 / (2 sigma_i^2)) over
// the kernels with d <= cutoff * sigma_i, for many query points at once: a uniform grid
// over the query points, and each kernel visits only the cells its ball overlaps, so the
// work is O((N + K) * support) rather than O(N * K). Distances: Euclidean in R^dim, or the
// great-circle distance between unit vectors (the grid is then over their 3-D embedding
// and the ball's chord radius 2 sin(r / 2) bounds the search).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <thread>
#include <unordered_map>
#include <vector>

namespace di {

struct GaussRequest {
  int dim;
  bool sphere;
  int64_t kernels, points;
  const double* centers;  // kernels x dim
  const double* sigma;    // kernels
  const double* weight;   // kernels (normalisation folded in)
  const double* query;    // points x dim
  double cutoff;
  int threads;
};

class QueryGrid {
 public:
  QueryGrid(const double* pts, int64_t n, int dim, double cell) : dim_(dim), cell_(cell) {
    lo_.assign(dim, INFINITY);
    std::vector<double> hi(dim, -INFINITY);
    for (int64_t q = 0; q < n; ++q)
      for (int d = 0; d < dim; ++d) lo_[d] = std::min(lo_[d], pts[q * dim + d]), hi[d] = std::max(hi[d], pts[q * dim + d]);
    size_.resize(dim);
    int64_t total = 1;
    for (int d = 0; d < dim; ++d) {
      size_[d] = std::max<int64_t>(1, static_cast<int64_t>((hi[d] - lo_[d]) / cell_) + 1);
      total *= size_[d];
      if (total > (int64_t(1) << 26)) throw std::invalid_argument("query grid too fine");
    }
    start_.assign(total + 1, 0);
    std::vector<int64_t> cell_of(n);
    for (int64_t q = 0; q < n; ++q) cell_of[q] = index_of(pts + q * dim), ++start_[cell_of[q] + 1];
    for (int64_t c = 0; c < total; ++c) start_[c + 1] += start_[c];
    order_.resize(n);
    std::vector<int64_t> fill(start_.begin(), start_.end() - 1);
    for (int64_t q = 0; q < n; ++q) order_[fill[cell_of[q]]++] = q;
  }

  // Visit every query point in the cells that overlap the box [x - r, x + r].
  template <class Visit>
  void around(const double* x, double r, Visit visit) const {
    int64_t a[8], b[8], c[8];
    for (int d = 0; d < dim_; ++d) {
      a[d] = std::max<int64_t>(0, static_cast<int64_t>(std::floor((x[d] - r - lo_[d]) / cell_)));
      b[d] = std::min<int64_t>(size_[d] - 1, static_cast<int64_t>(std::floor((x[d] + r - lo_[d]) / cell_)));
      if (a[d] > b[d]) return;
      c[d] = a[d];
    }
    for (;;) {
      int64_t flat = 0;
      for (int d = dim_ - 1; d >= 0; --d) flat = flat * size_[d] + c[d];
      for (int64_t k = start_[flat]; k < start_[flat + 1]; ++k) visit(order_[k]);
      int d = 0;
      while (d < dim_ && ++c[d] > b[d]) c[d] = a[d], ++d;
      if (d == dim_) return;
    }
  }

 private:
  int64_t index_of(const double* p) const {
    int64_t flat = 0;
    for (int d = dim_ - 1; d >= 0; --d) {
      const int64_t i = std::min<int64_t>(size_[d] - 1, std::max<int64_t>(0, static_cast<int64_t>((p[d] - lo_[d]) / cell_)));
      flat = flat * size_[d] + i;
    }
    return flat;
  }
  int dim_;
  double cell_;
  std::vector<double> lo_;
  std::vector<int64_t> size_, start_, order_;
};

inline void gaussian_sum(const GaussRequest& rq, double* out) {
  const int dim = rq.dim;
  if (dim < 1 || dim > 8) throw std::invalid_argument("dimension must be 1 to 8");
  std::fill(out, out + rq.points, 0.0);
  if (rq.kernels == 0 || rq.points == 0) return;
  // Cells about the median search radius: a kernel then visits a few cells.
  std::vector<double> radius(rq.kernels);
  for (int64_t i = 0; i < rq.kernels; ++i) {
    const double r = rq.cutoff * rq.sigma[i];
    radius[i] = rq.sphere ? 2.0 * std::sin(0.5 * std::min(r, M_PI)) * (1 + 1e-12) + 1e-15 : r;
  }
  std::vector<double> sorted(radius);
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  const QueryGrid grid(rq.query, rq.points, dim, std::max(sorted[sorted.size() / 2], 1e-300));
  const int threads = std::max(1, rq.threads > 0 ? rq.threads : static_cast<int>(std::thread::hardware_concurrency()));
  std::vector<std::vector<double>> partial(threads - 1, std::vector<double>(rq.points, 0.0));
  auto run = [&](int t) {
    double* acc = t == 0 ? out : partial[t - 1].data();
    for (int64_t i = t; i < rq.kernels; i += threads) {
      const double* c = rq.centers + i * dim;
      const double s = rq.sigma[i], w = rq.weight[i], limit = rq.cutoff * s, inv = -0.5 / (s * s);
      if (w == 0.0) continue;
      grid.around(c, radius[i], [&](int64_t q) {
        const double* p = rq.query + q * dim;
        double dd = 0.0;
        if (rq.sphere) {
          double diff = 0.0, sum = 0.0;
          for (int d = 0; d < dim; ++d) {
            const double m = c[d] - p[d], a = c[d] + p[d];
            diff += m * m, sum += a * a;
          }
          const double angle = 2.0 * std::atan2(std::sqrt(diff), std::sqrt(sum));
          if (angle > limit) return;
          dd = angle * angle;
        } else {
          for (int d = 0; d < dim; ++d) {
            const double m = c[d] - p[d];
            dd += m * m;
          }
          if (dd > limit * limit) return;
        }
        acc[q] += w * std::exp(dd * inv);
      });
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(run, t);
  run(0);
  for (auto& th : pool) th.join();
  for (const auto& p : partial)
    for (int64_t q = 0; q < rq.points; ++q) out[q] += p[q];
}

}  // namespace di
