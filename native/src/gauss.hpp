// Sums of truncated Gaussians, out[q] += sum_i w_i exp(-d(c_i, p_q)^2 / (2 sigma_i^2)) over
// the kernels with d <= cutoff * sigma_i, for many query points at once: a uniform grid
// over the query points, and each kernel visits only the cells its ball overlaps, so the
// work is O((N + K) * support) rather than O(N * K). Distances: Euclidean in R^dim, or the
// great-circle distance between unit vectors (the grid is then over their 3-D embedding
// and the ball's chord radius 2 sin(r / 2) bounds the search).
//
// Speed: the points are stored in cell order, one array per coordinate, so that the cells a
// ball overlaps along the first axis are one contiguous run; a kernel walks one run per row
// of cells, trimmed to the ball, and the run's loop is branch-free and vectorises, with an
// exp of its own (exp_nonpositive) because the library's exp does not vectorise.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <vector>

#include "threads.hpp"

namespace di {

struct GaussRequest {
  int dim;
  bool sphere;
  int64_t kernels, points;
  const double* centers;  // kernels x dim
  const double* sigma;    // kernels
  const double* weight;   // kernels x channels (normalisation folded in)
  const double* query;    // points x dim
  double cutoff;
  int threads;
  int channels = 1;       // weights per kernel: out is points x channels
};

// theta^2 = (2 asin(sqrt(d) / 2))^2 for the squared chord d between unit vectors, as its power
// series sum_n c_n d^n, c_n = 2 / (n^2 C(2n, n)) (from the series of asin^2): a polynomial
// the run loops vectorise, where atan2 and asin do not. Terms shrink like (d / 4)^n.
struct ChordToAngle {
  static constexpr int kTerms = 80;
  double c[kTerms + 1];
  ChordToAngle() {
    double binom = 1.0;  // C(2n, n)
    c[0] = 0.0;
    for (int n = 1; n <= kTerms; ++n) {
      binom *= (2.0 * n) * (2.0 * n - 1.0) / (static_cast<double>(n) * n);
      c[n] = 2.0 / (static_cast<double>(n) * n * binom);
    }
  }
  // Terms enough for ~1e-17 relative accuracy up to squared chord d_max (< 4).
  static int terms_for(double d_max) {
    const double r = std::max(d_max / 4.0, 1e-300);
    return std::min(kTerms, std::max(2, static_cast<int>(std::ceil(-39.1 / std::log(r))) + 1));
  }
};

inline uint64_t bits_of(double x) { uint64_t b; std::memcpy(&b, &x, sizeof b); return b; }
inline double from_bits(uint64_t b) { double x; std::memcpy(&x, &b, sizeof x); return x; }

// a where u >= +0 (its sign bit clear), else b: bit masks, not a compare and a branch, so
// that the loops using it vectorise (a compare of doubles keeps GCC from vectorising them).
inline double select_nonnegative(double u, double a, double b) {
  const uint64_t keep = (bits_of(u) >> 63) - 1;
  return from_bits((bits_of(a) & keep) | (bits_of(b) & ~keep));
}

// exp(x) for x <= 0 to ~2 ulp, branch-free: x = n ln2 + r with |r| <= ln2 / 2 (ln2 split in
// a 32-bit head and a tail, so n * head is exact), the Taylor series of exp(r) to r^12
// (remainder < 2e-16 relative), times 2^n built in the exponent bits. Below -700 the value
// (< 1e-304) is clamped there, which no sum of weights can see.
inline double exp_nonpositive(double x) {
  const double shift = 6755399441055744.0;  // 1.5 * 2^52: adding it rounds to an integer
  x = select_nonnegative(x + 700.0, x, -700.0);
  const double kd = x * 1.4426950408889634 + shift;
  const double n = kd - shift;
  const double r = (x - n * 6.93147180369123816490e-01) - n * 1.90821492927058770002e-10;
  double p = 1.0 / 479001600.0;  // 1 / 12!
  p = p * r + 1.0 / 39916800.0;
  p = p * r + 1.0 / 3628800.0;
  p = p * r + 1.0 / 362880.0;
  p = p * r + 1.0 / 40320.0;
  p = p * r + 1.0 / 5040.0;
  p = p * r + 1.0 / 720.0;
  p = p * r + 1.0 / 120.0;
  p = p * r + 1.0 / 24.0;
  p = p * r + 1.0 / 6.0;
  p = p * r + 0.5;
  p = p * r + 1.0;
  p = p * r + 1.0;
  // The low bits of kd hold n; 2^n is n + 1023 in the exponent field.
  return p * from_bits((bits_of(kd) - 0x4338000000000000ull + 1023) << 52);
}

class QueryGrid {
 public:
  // cell: the wanted cell width; it is widened until the grid has at most max_cells cells.
  QueryGrid(const double* pts, int64_t n, int dim, double cell, int64_t max_cells) : dim_(dim) {
    lo_.assign(dim, INFINITY);
    std::vector<double> hi(dim, -INFINITY);
    for (int64_t q = 0; q < n; ++q)
      for (int d = 0; d < dim; ++d) lo_[d] = std::min(lo_[d], pts[q * dim + d]), hi[d] = std::max(hi[d], pts[q * dim + d]);
    size_.resize(dim);
    for (;; cell *= 1.5) {
      double total = 1;
      for (int d = 0; d < dim; ++d) total *= std::floor((hi[d] - lo_[d]) / cell) + 1;
      if (total <= static_cast<double>(max_cells)) break;
    }
    cell_ = cell;
    // Slack for rounding in the cell bounds, so that a row's trim never drops a point.
    margin_ = 1e-9 * cell_;
    for (int d = 0; d < dim; ++d) margin_ += 1e-15 * (std::fabs(lo_[d]) + std::fabs(hi[d]));
    int64_t total = 1;
    for (int d = 0; d < dim; ++d) {
      size_[d] = static_cast<int64_t>((hi[d] - lo_[d]) / cell_) + 1;
      total *= size_[d];
    }
    start_.assign(total + 1, 0);
    std::vector<int64_t> cell_of(n);
    for (int64_t q = 0; q < n; ++q) cell_of[q] = index_of(pts + q * dim), ++start_[cell_of[q] + 1];
    for (int64_t c = 0; c < total; ++c) start_[c + 1] += start_[c];
    order_.resize(n);
    std::vector<int64_t> fill(start_.begin(), start_.end() - 1);
    for (int64_t q = 0; q < n; ++q) order_[fill[cell_of[q]]++] = q;
    coord_.assign(dim, std::vector<double>(n));
    for (int64_t k = 0; k < n; ++k)
      for (int d = 0; d < dim; ++d) coord_[d][k] = pts[order_[k] * dim + d];
  }

  const double* coord(int d) const { return coord_[d].data(); }
  int64_t original(int64_t k) const { return order_[k]; }

  // Call run(begin, end) for runs of points (in cell order) that cover every point within
  // distance r of x: one run per row of cells, trimmed along the first axis to the ball.
  template <class Run>
  void ball(const double* x, double r, Run run) const {
    int64_t a[8], b[8], c[8];
    for (int d = 1; d < dim_; ++d) {
      a[d] = std::max<int64_t>(0, cell_index(x[d] - r, d));
      b[d] = std::min<int64_t>(size_[d] - 1, cell_index(x[d] + r, d));
      if (a[d] > b[d]) return;
      c[d] = a[d];
    }
    for (;;) {
      // The squared distance from x to this row's cells in the axes other than the first.
      double gap = 0.0;
      int64_t row = 0;
      for (int d = dim_ - 1; d >= 1; --d) {
        const double below = lo_[d] + c[d] * cell_ - margin_ - x[d], above = x[d] - (lo_[d] + (c[d] + 1) * cell_ + margin_);
        const double g = std::max(0.0, std::max(below, above));
        gap += g * g;
        row = row * size_[d] + c[d];
      }
      if (gap <= r * r) {
        const double half = std::sqrt(r * r - gap) * (1 + 1e-12) + margin_;
        const int64_t from = std::max<int64_t>(0, cell_index(x[0] - half, 0));
        const int64_t to = std::min<int64_t>(size_[0] - 1, cell_index(x[0] + half, 0));
        if (from <= to) {
          const int64_t begin = start_[row * size_[0] + from], end = start_[row * size_[0] + to + 1];
          if (begin < end) run(begin, end);
        }
      }
      int d = 1;
      while (d < dim_ && ++c[d] > b[d]) c[d] = a[d], ++d;
      if (d >= dim_) return;
    }
  }

 private:
  // The same rounding for points and for search bounds, so a bound never misses a point.
  int64_t cell_index(double v, int d) const {
    const double f = std::floor((v - lo_[d]) / cell_);
    return f < -1.0 ? -1 : f > static_cast<double>(size_[d]) ? size_[d] : static_cast<int64_t>(f);
  }
  int64_t index_of(const double* p) const {
    int64_t flat = 0;
    for (int d = dim_ - 1; d >= 0; --d)
      flat = flat * size_[d] + std::min<int64_t>(size_[d] - 1, std::max<int64_t>(0, cell_index(p[d], d)));
    return flat;
  }
  int dim_;
  double cell_ = 1, margin_ = 0;
  std::vector<double> lo_;
  std::vector<int64_t> size_, start_, order_;
  std::vector<std::vector<double>> coord_;  // per axis, in cell order
};

// e[k - begin] = exp(inv |c - p_k|^2) for the points k in [begin, end) with |c - p_k|^2 <= limit2,
// else 0; on the sphere (|c - p_k|^2 the squared chord d) exp(inv theta(d)^2) with the series
// of ChordToAngle to `terms` terms and limit2 the chord^2 of the angular limit.
template <int Dim, bool Sphere>
void kernel_run(const double* const* coord, int64_t begin, int64_t end, const double* c, double inv, double limit2,
                const double* series, int terms, double* __restrict e) {
  double centre[Dim];
  for (int d = 0; d < Dim; ++d) centre[d] = c[d];
  for (int64_t k = begin; k < end; ++k) {
    double dd = 0.0;
    for (int d = 0; d < Dim; ++d) {
      const double m = centre[d] - coord[d][k];
      dd += m * m;
    }
    double x = dd;
    if (Sphere) {
      double poly = series[terms];
      for (int n = terms - 1; n >= 1; --n) poly = poly * dd + series[n];
      x = poly * dd;  // theta^2
    }
    e[k - begin] = select_nonnegative(limit2 - dd, exp_nonpositive(x * inv), 0.0);  // dd <= limit2
  }
}

template <int Dim, bool Sphere>
void add_kernels(const GaussRequest& rq, const QueryGrid& grid, const std::vector<double>& radius, int first,
                 int stride, double* acc) {
  static const ChordToAngle chord;
  const double* coord[Dim];
  for (int d = 0; d < Dim; ++d) coord[d] = grid.coord(d);
  const int C = rq.channels;
  std::vector<double> e;
  for (int64_t i = first; i < rq.kernels; i += stride) {
    const double* c = rq.centers + i * Dim;
    const double* w = rq.weight + i * C;
    bool any = false;
    for (int ch = 0; ch < C; ++ch) any = any || w[ch] != 0.0;
    if (!any) continue;
    const double s = rq.sigma[i], limit = rq.cutoff * s, inv = -0.5 / (s * s);
    // Beyond 100 degrees the series needs too many terms: the exact angle, point by point.
    const bool exact = Sphere && limit > 1.745;
    const double chord_limit = Sphere ? 2.0 * std::sin(0.5 * std::min(limit, M_PI)) : limit;
    const int terms = Sphere && !exact ? ChordToAngle::terms_for(chord_limit * chord_limit) : 0;
    grid.ball(c, radius[i], [&](int64_t begin, int64_t end) {
      e.resize(static_cast<size_t>(end - begin));
      if (exact) {
        for (int64_t k = begin; k < end; ++k) {
          double diff = 0.0, sum = 0.0;
          for (int d = 0; d < Dim; ++d) {
            const double m = c[d] - coord[d][k], a = c[d] + coord[d][k];
            diff += m * m, sum += a * a;
          }
          const double angle = 2.0 * std::atan2(std::sqrt(diff), std::sqrt(sum));
          e[k - begin] = angle <= limit ? exp_nonpositive(angle * angle * inv) : 0.0;
        }
      } else {
        kernel_run<Dim, Sphere>(coord, begin, end, c, inv, chord_limit * chord_limit, chord.c, terms, e.data());
      }
      for (int ch = 0; ch < C; ++ch) {
        const double wc = w[ch];
        double* __restrict a = acc + static_cast<size_t>(ch) * rq.points;
        for (int64_t k = begin; k < end; ++k) a[k] += wc * e[k - begin];
      }
    });
  }
}

template <int Dim, bool Sphere>
void gaussian_sum_in(const GaussRequest& rq, double* out) {
  // Search radii; cells a fraction of the median radius, so a ball's runs waste little
  // beyond its edge (in 2-D about the ball plus one cell); in more dimensions the rows
  // multiply, so cells stay wider.
  std::vector<double> radius(rq.kernels);
  for (int64_t i = 0; i < rq.kernels; ++i) {
    const double r = rq.cutoff * rq.sigma[i];
    radius[i] = Sphere ? 2.0 * std::sin(0.5 * std::min(r, M_PI)) * (1 + 1e-12) + 1e-15 : r;
  }
  std::vector<double> sorted(radius);
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  const double fraction = Dim <= 2 ? 0.25 : Dim == 3 ? 0.5 : 1.0;
  const int64_t max_cells = std::max<int64_t>(1024, 4 * rq.points);
  const QueryGrid grid(rq.query, rq.points, Dim, std::max(fraction * sorted[sorted.size() / 2], 1e-300), max_cells);
  const int threads = resolve_threads(rq.threads);
  const size_t cells = static_cast<size_t>(rq.points) * rq.channels;  // channel-major per thread
  std::vector<std::vector<double>> acc(threads, std::vector<double>(cells, 0.0));
  on_threads(threads, [&](int t) { add_kernels<Dim, Sphere>(rq, grid, radius, t, threads, acc[t].data()); });
  for (int t = 1; t < threads; ++t)
    for (size_t k = 0; k < cells; ++k) acc[0][k] += acc[t][k];
  for (int ch = 0; ch < rq.channels; ++ch)
    for (int64_t k = 0; k < rq.points; ++k)
      out[grid.original(k) * rq.channels + ch] = acc[0][static_cast<size_t>(ch) * rq.points + k];
}

inline void gaussian_sum(const GaussRequest& rq, double* out) {
  if (rq.dim < 1 || rq.dim > 8) throw std::invalid_argument("dimension must be 1 to 8");
  if (rq.sphere && rq.dim != 3) throw std::invalid_argument("sphere points must be 3-D unit vectors");
  std::fill(out, out + rq.points * rq.channels, 0.0);
  if (rq.kernels == 0 || rq.points == 0) return;
  switch (rq.sphere ? 0 : rq.dim) {
    case 0: return gaussian_sum_in<3, true>(rq, out);
    case 1: return gaussian_sum_in<1, false>(rq, out);
    case 2: return gaussian_sum_in<2, false>(rq, out);
    case 3: return gaussian_sum_in<3, false>(rq, out);
    case 4: return gaussian_sum_in<4, false>(rq, out);
    case 5: return gaussian_sum_in<5, false>(rq, out);
    case 6: return gaussian_sum_in<6, false>(rq, out);
    case 7: return gaussian_sum_in<7, false>(rq, out);
    default: return gaussian_sum_in<8, false>(rq, out);
  }
}

}  // namespace di
