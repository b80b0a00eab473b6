// One Lloyd step of weighted Voronoi stippling: every sample of a density image goes to its
// nearest point, and each point gets the density-weighted sums (mass, sum w x, sum w y) of
// the samples it owns, from which the caller takes the centroids.
//
// The image is never turned into a list of samples. Its samples (pixel centres, s x s per
// pixel) are visited in square tiles, and each tile carries the few points that can be
// nearest to any of its samples: with q0 the point nearest the tile's centre c (distance d0)
// and r the tile's half-diagonal, the nearest point of any sample p is within
// |p - q0| <= r + d0 of p, so within d0 + 2r of c. A tile with many candidates is split in
// four and each quarter keeps the parent's candidates within its own, tighter radius; small
// tiles compare their samples with their few candidates directly. So a sample costs a
// handful of distances wherever the points are dense or sparse, and only the large tiles
// look the points up, in a k-d tree over them. Where a tile's ball holds too many points
// to list (points crowded far from the samples), its quarters look them up themselves, and
// single samples ask the tree for their nearest point.
//
// Exact: candidates are filtered with a small relative slack, and the nearest is the one of
// least squared distance, the lowest index among equals (candidate lists are kept in index
// order). Deterministic whatever the thread count: the image is cut into a fixed number of
// bands, each summed in sample order into its own accumulators, and the bands are added in
// order.
#pragma once

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <vector>

#include "threads.hpp"

namespace di {

struct LloydSums {
  double* mass;  // per point: the density it owns
  double* sx;    // sum of density x sample x
  double* sy;    // sum of density x sample y
  double energy; // sum of density x squared distance to the owner
};

class VoronoiSampler {
 public:
  // rho: h x w density (row-major, >= 0); samples at ((c + 0.5) / s, (r + 0.5) / s) for
  // sample column c in [0, w s), row r in [0, h s), weight rho[r / s][c / s].
  VoronoiSampler(const double* rho, int64_t h, int64_t w, int s, const double* points, int64_t n)
      : rho_(rho), h_(h), w_(w), s_(s), n_(n) {
    build_tree(points);
    build_occupancy();
  }

  void sums(int threads, LloydSums& out) const {
    const int64_t tiles_y = (h_ * s_ + kTop - 1) / kTop;
    // A fixed band count (not the thread count) so the sums do not depend on the threads.
    const int64_t bytes_per_band = 3 * n_ * int64_t(sizeof(double));
    const int64_t bands = std::max<int64_t>(1, std::min<int64_t>({kMaxBands, tiles_y, (int64_t(64) << 20) / bytes_per_band}));
    std::vector<std::vector<double>> acc(bands - 1, std::vector<double>(3 * n_, 0.0));
    std::vector<double> energy(bands, 0.0);
    std::fill(out.mass, out.mass + n_, 0.0);
    std::fill(out.sx, out.sx + n_, 0.0);
    std::fill(out.sy, out.sy + n_, 0.0);
    std::atomic<int64_t> next{0};
    auto work = [&] {
      Scratch scratch;
      for (int64_t b; (b = next.fetch_add(1)) < bands;) {
        Accumulator a = b == 0 ? Accumulator{out.mass, out.sx, out.sy, 0.0}
                               : Accumulator{acc[b - 1].data(), acc[b - 1].data() + n_, acc[b - 1].data() + 2 * n_, 0.0};
        for (int64_t ty = tiles_y * b / bands; ty < tiles_y * (b + 1) / bands; ++ty)
          for (int64_t x0 = 0; x0 < w_ * s_; x0 += kTop) looked_up(Tile{x0, std::min(x0 + kTop, w_ * s_), ty * kTop, std::min((ty + 1) * kTop, h_ * s_)}, scratch, a);
        energy[b] = a.energy;
      }
    };
    on_threads(static_cast<int>(std::min<int64_t>(resolve_threads(threads), bands)), [&](int) { work(); });
    out.energy = energy[0];
    for (int64_t b = 1; b < bands; ++b) {
      const double* p = acc[b - 1].data();
      for (int64_t i = 0; i < n_; ++i) out.mass[i] += p[i], out.sx[i] += p[n_ + i], out.sy[i] += p[2 * n_ + i];
      out.energy += energy[b];
    }
  }

 private:
  static constexpr int64_t kTop = 32;      // samples per side of the tiles that use the tree
  static constexpr int64_t kBlock = 4;     // pixels per side of an occupancy block
  static constexpr size_t kLeaf = 8;       // candidates below which a tile is not split
  static constexpr size_t kMaxCandidates = 256;  // a tile listing more is split first
  static constexpr int32_t kTreeLeaf = 8;
  static constexpr int64_t kMaxBands = 16;
  static constexpr double kSlack = 1e-9;   // relative, on candidate radii

  struct Accumulator { double *mass, *sx, *sy; double energy; };
  struct Candidates { std::vector<double> x, y; std::vector<int32_t> id; void clear() { x.clear(); y.clear(); id.clear(); } };
  struct Scratch { std::vector<Candidates> level; std::vector<double> d2; std::vector<int32_t> picked; };
  struct Node { int32_t begin, end, child; double lo[2], hi[2]; };
  struct Tile { int64_t x0, x1, y0, y1; };  // samples [x0, x1) x [y0, y1)

  // Unique points (the lowest index of each set of equal points: equal points are tied
  // everywhere and the tie goes to the lowest index) in a k-d tree: a node's points are a
  // contiguous run of px_, py_, id_.
  void build_tree(const double* p) {
    std::vector<int32_t> order(n_);
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(), [&](int32_t a, int32_t b) {
      if (p[2 * a] != p[2 * b]) return p[2 * a] < p[2 * b];
      if (p[2 * a + 1] != p[2 * b + 1]) return p[2 * a + 1] < p[2 * b + 1];
      return a < b;
    });
    for (int64_t k = 0; k < n_; ++k) {
      const int32_t i = order[k];
      if (k > 0 && p[2 * i] == px_.back() && p[2 * i + 1] == py_.back()) continue;
      px_.push_back(p[2 * i]), py_.push_back(p[2 * i + 1]), id_.push_back(i);
    }
    nodes_.push_back(Node{0, static_cast<int32_t>(id_.size()), -1, {}, {}});
    for (size_t k = 0; k < nodes_.size(); ++k) {
      Node nd = nodes_[k];
      nd.lo[0] = nd.lo[1] = INFINITY, nd.hi[0] = nd.hi[1] = -INFINITY;
      for (int32_t q = nd.begin; q < nd.end; ++q) {
        nd.lo[0] = std::min(nd.lo[0], px_[q]), nd.hi[0] = std::max(nd.hi[0], px_[q]);
        nd.lo[1] = std::min(nd.lo[1], py_[q]), nd.hi[1] = std::max(nd.hi[1], py_[q]);
      }
      if (nd.end - nd.begin > kTreeLeaf) {
        const int axis = nd.hi[0] - nd.lo[0] >= nd.hi[1] - nd.lo[1] ? 0 : 1;
        const std::vector<double>& key = axis == 0 ? px_ : py_;
        const int32_t mid = nd.begin + (nd.end - nd.begin) / 2;
        std::vector<int32_t> run(nd.end - nd.begin);
        std::iota(run.begin(), run.end(), nd.begin);
        std::nth_element(run.begin(), run.begin() + (mid - nd.begin), run.end(), [&](int32_t a, int32_t b) { return key[a] < key[b]; });
        std::vector<double> x(run.size()), y(run.size());
        std::vector<int32_t> id(run.size());
        for (size_t q = 0; q < run.size(); ++q) x[q] = px_[run[q]], y[q] = py_[run[q]], id[q] = id_[run[q]];
        std::copy(x.begin(), x.end(), px_.begin() + nd.begin);
        std::copy(y.begin(), y.end(), py_.begin() + nd.begin);
        std::copy(id.begin(), id.end(), id_.begin() + nd.begin);
        nd.child = static_cast<int32_t>(nodes_.size());
        nodes_.push_back(Node{nd.begin, mid, -1, {}, {}});
        nodes_.push_back(Node{mid, nd.end, -1, {}, {}});
      }
      nodes_[k] = nd;
    }
  }

  double box_d2(const Node& nd, double cx, double cy) const {
    const double dx = std::max({nd.lo[0] - cx, 0.0, cx - nd.hi[0]}), dy = std::max({nd.lo[1] - cy, 0.0, cy - nd.hi[1]});
    return dx * dx + dy * dy;
  }

  // The squared distance from (cx, cy) to its nearest point, and (with `owner`) that point's
  // tree position, the lowest index among equals.
  double nearest(double cx, double cy, int32_t* owner = nullptr) const {
    double best = INFINITY;
    int32_t who = -1;
    int32_t stack[128];
    int top = 0;
    stack[top++] = 0;
    while (top > 0) {
      const Node& nd = nodes_[stack[--top]];
      const double bound = box_d2(nd, cx, cy);
      if (bound > best || (!owner && bound == best)) continue;
      if (nd.child < 0) {
        for (int32_t q = nd.begin; q < nd.end; ++q) {
          const double dx = px_[q] - cx, dy = py_[q] - cy, d = dx * dx + dy * dy;
          if (d < best || (d == best && owner && id_[q] < id_[who])) best = d, who = q;
        }
        continue;
      }
      const Node &a = nodes_[nd.child], &b = nodes_[nd.child + 1];
      const bool a_first = box_d2(a, cx, cy) <= box_d2(b, cx, cy);
      stack[top++] = a_first ? nd.child + 1 : nd.child;  // the farther child waits
      stack[top++] = a_first ? nd.child : nd.child + 1;
    }
    if (owner) *owner = who;
    return best;
  }

  // The tree positions of the points within `limit` (squared) of (cx, cy), or false when
  // there are more than `cap`.
  bool ball(double cx, double cy, double limit, size_t cap, std::vector<int32_t>& out) const {
    out.clear();
    int32_t stack[128];
    int top = 0;
    stack[top++] = 0;
    while (top > 0) {
      const Node& nd = nodes_[stack[--top]];
      if (box_d2(nd, cx, cy) > limit) continue;
      if (nd.child >= 0) {
        stack[top++] = nd.child, stack[top++] = nd.child + 1;
        continue;
      }
      for (int32_t q = nd.begin; q < nd.end; ++q) {
        const double dx = px_[q] - cx, dy = py_[q] - cy;
        if (dx * dx + dy * dy <= limit) out.push_back(q);
      }
      if (out.size() > cap) return false;
    }
    return true;
  }

  // Which kBlock x kBlock pixel blocks hold any density, as a prefix table for any-tile queries.
  void build_occupancy() {
    bx_ = (w_ + kBlock - 1) / kBlock, by_ = (h_ + kBlock - 1) / kBlock;
    const int64_t W = bx_ + 1;
    occupied_.assign(W * (by_ + 1), 0);
    for (int64_t r = 0; r < h_; ++r)
      for (int64_t c = 0; c < w_; ++c)
        if (rho_[r * w_ + c] > 0) occupied_[(r / kBlock + 1) * W + c / kBlock + 1] = 1;
    for (int64_t j = 1; j <= by_; ++j)
      for (int64_t i = 1; i <= bx_; ++i)
        occupied_[j * W + i] += occupied_[(j - 1) * W + i] + occupied_[j * W + i - 1] - occupied_[(j - 1) * W + i - 1];
  }

  bool any_density(const Tile& t) const {  // conservative: the pixel blocks the tile touches
    const int64_t i0 = t.x0 / s_ / kBlock, i1 = (t.x1 - 1) / s_ / kBlock + 1;
    const int64_t j0 = t.y0 / s_ / kBlock, j1 = (t.y1 - 1) / s_ / kBlock + 1;
    const int64_t W = bx_ + 1;
    return occupied_[j1 * W + i1] - occupied_[j0 * W + i1] - occupied_[j1 * W + i0] + occupied_[j0 * W + i0] > 0;
  }

  void centre(const Tile& t, double& cx, double& cy, double& r) const {
    cx = 0.5 * double(t.x0 + t.x1) / s_, cy = 0.5 * double(t.y0 + t.y1) / s_;
    r = std::hypot(0.5 * double(t.x1 - t.x0 - 1), 0.5 * double(t.y1 - t.y0 - 1)) / s_;
  }

  static double padded(double radius) { return radius * (1 + kSlack) + kSlack; }

  // A tile whose candidates come from the tree.
  void looked_up(const Tile& t, Scratch& scratch, Accumulator& acc) const {
    if (!any_density(t)) return;
    double cx, cy, r;
    centre(t, cx, cy, r);
    if (t.x1 - t.x0 == 1 && t.y1 - t.y0 == 1) {
      const double weight = rho_[(t.y0 / s_) * w_ + t.x0 / s_];
      int32_t q;
      const double d2 = nearest(cx, cy, &q);
      if (weight > 0) add(acc, id_[q], weight, cx, cy, d2);
      return;
    }
    const double radius = padded(std::sqrt(nearest(cx, cy)) + 2 * r);
    std::vector<int32_t>& picked = scratch.picked;
    if (!ball(cx, cy, radius * radius, kMaxCandidates, picked)) {
      for (const Tile& part : quarters(t))
        if (part.x0 < part.x1 && part.y0 < part.y1) looked_up(part, scratch, acc);
      return;
    }
    std::sort(picked.begin(), picked.end(), [&](int32_t a, int32_t b) { return id_[a] < id_[b]; });
    if (scratch.level.empty()) scratch.level.resize(16);
    Candidates& c = scratch.level[0];
    c.clear();
    for (int32_t q : picked) c.x.push_back(px_[q]), c.y.push_back(py_[q]), c.id.push_back(id_[q]);
    tile(t, 0, scratch, acc);
  }

  static std::array<Tile, 4> quarters(const Tile& t) {
    const int64_t mx = t.x1 - t.x0 > 1 ? (t.x0 + t.x1) / 2 : t.x1, my = t.y1 - t.y0 > 1 ? (t.y0 + t.y1) / 2 : t.y1;
    return {Tile{t.x0, mx, t.y0, my}, Tile{mx, t.x1, t.y0, my}, Tile{t.x0, mx, my, t.y1}, Tile{mx, t.x1, my, t.y1}};
  }

  static void add(Accumulator& acc, int32_t i, double weight, double x, double y, double d2) {
    acc.mass[i] += weight;
    acc.sx[i] += weight * x;
    acc.sy[i] += weight * y;
    acc.energy += weight * d2;
  }

  void tile(const Tile& t, int depth, Scratch& scratch, Accumulator& acc) const {
    const Candidates& c = scratch.level[depth];
    if (c.id.size() <= kLeaf || (t.x1 - t.x0 == 1 && t.y1 - t.y0 == 1)) return leaf(t, c, acc);
    Candidates& sub = scratch.level[depth + 1];
    std::vector<double>& d2 = scratch.d2;
    const size_t k = c.id.size();
    for (const Tile& part : quarters(t)) {
      if (part.x0 >= part.x1 || part.y0 >= part.y1 || !any_density(part)) continue;
      double cx, cy, r;
      centre(part, cx, cy, r);
      d2.resize(k);
      double best = INFINITY;
      for (size_t q = 0; q < k; ++q) {
        const double dx = c.x[q] - cx, dy = c.y[q] - cy;
        d2[q] = dx * dx + dy * dy;
        best = std::min(best, d2[q]);
      }
      const double radius = padded(std::sqrt(best) + 2 * r), limit = radius * radius;
      sub.clear();
      for (size_t q = 0; q < k; ++q)
        if (d2[q] <= limit) sub.x.push_back(c.x[q]), sub.y.push_back(c.y[q]), sub.id.push_back(c.id[q]);
      tile(part, depth + 1, scratch, acc);
    }
  }

  void leaf(const Tile& t, const Candidates& c, Accumulator& acc) const {
    const size_t k = c.id.size();
    for (int64_t r = t.y0; r < t.y1; ++r) {
      const double* row = rho_ + (r / s_) * w_;
      const double y = (double(r) + 0.5) / s_;
      for (int64_t col = t.x0; col < t.x1; ++col) {
        const double weight = row[col / s_];
        if (!(weight > 0)) continue;
        const double x = (double(col) + 0.5) / s_;
        double best = INFINITY;
        size_t owner = 0;
        for (size_t q = 0; q < k; ++q) {
          const double dx = c.x[q] - x, dy = c.y[q] - y, d = dx * dx + dy * dy;
          if (d < best) best = d, owner = q;  // strict: the lowest index wins a tie
        }
        add(acc, c.id[owner], weight, x, y, best);
      }
    }
  }

  const double* rho_;
  int64_t h_, w_;
  int s_;
  int64_t n_;
  int64_t bx_ = 0, by_ = 0;
  std::vector<Node> nodes_;
  std::vector<double> px_, py_;
  std::vector<int32_t> id_;
  std::vector<int32_t> occupied_;
};

inline void lloyd_sums(const double* rho, int64_t h, int64_t w, int s, const double* points, int64_t n, int threads,
                       LloydSums& out) {
  VoronoiSampler(rho, h, w, s, points, n).sums(threads, out);
}

}  // namespace di
