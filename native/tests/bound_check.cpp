// Property check of the pricing bounds (tests/test_native_bounds.py builds and runs it): for
// every k-d node and every query point, the node's bounds on cost + height -- the box
// distance plus the least height, and the plane under the heights (squared Euclidean) --
// must not exceed the least key c(x, y_j) + h_j over the node's points, computed as the
// solver computes it. Height fields: smooth (like potentials near optimum, where the plane
// should be the tighter bound), rough random, and smooth with a few huge values (targets on
// the artificial root arcs); and that each node's plane lies under its heights. Each field
// is set four times on one tree (planes fitted, then shifted where the heights rose
// together). The bound between boxes (a pass settles groups of sources with it) must not
// exceed the point bound of any query in the box, and, on the sphere and the torus, the
// cost of any pair in the two boxes.
//
//   bound_check            prints "field dim offset nodes*queries violations tighter shifted
//                          loosened" lines (shifted: planes kept by a shift over the later
//                          settings; loosened: of those, heights that did not rise together)
//                          and exits 1 if any bound exceeded a key.
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "../src/costs.hpp"
#include "../src/kdtree.hpp"

template <int D>
static int check(int field, double offset, std::mt19937_64& rng) {
  const int n = 300, m = 2000;
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<double> x(n * D), y(m * D);
  for (double& v : x) v = u(rng) * 1.2 - 0.1 + offset;
  for (double& v : y) v = u(rng) + offset;
  std::vector<int32_t> all_x(n), all_y(m);
  for (int i = 0; i < n; ++i) all_x[i] = i;
  for (int j = 0; j < m; ++j) all_y[j] = j;
  di::KdTree tree;
  {
    const di::EuclideanCost<D> first(x.data(), y.data(), D, 2.0, all_x, all_y);
    tree.build(first.target_points(), m, D);
  }
  const di::EuclideanCost<D> cost(x.data(), y.data(), D, 2.0, all_x, tree.order());
  std::vector<double> h(m);
  for (int j = 0; j < m; ++j) {
    const double* p = cost.target_points() + static_cast<size_t>(j) * D;
    double q = 0.0, lin = 0.0;
    for (int d = 0; d < D; ++d) q += (p[d] - offset - 0.3) * (p[d] - offset - 0.3), lin += (d + 1) * (p[d] - offset);
    if (field == 1) h[j] = u(rng) * 3.0 - 1.5;
    else h[j] = -0.8 * q + 0.7 * lin + 1e-4 * u(rng) + (field == 2 && j % 97 == 0 ? 1e6 : 0.0);
  }
  long checked = 0, violations = 0, tighter = 0, shifted = 0, loosened = 0, grouped = 0;
  // Four settings of the heights on one tree: the planes fitted, then shifted where the
  // heights rose together (the part below a cut by one amount, the rest by another, as a
  // pivot shifts a subtree; ulps of noise on some), once more, then every height by its own
  // rise of at most 1e-3: so little that the root's plane (2,000 points) is shifted by the
  // least though its heights did not rise together.
  for (int round = 0; round < 4; ++round) {
  if (round > 0) {
    const double steps[4][2] = {{0, 0}, {1.87, -3.5}, {-0.5e3, 0.0}, {0, 0}};  // round 3 draws a rise per height
    const double cut = 0.3 + 0.2 * round + offset, below = steps[round][0], above = steps[round][1];
    for (int j = 0; j < m; ++j) {
      const double* p = cost.target_points() + static_cast<size_t>(j) * D;
      h[j] += round == 3 ? 1e-3 * u(rng) : p[0] < cut ? below : above;
      if (j % 5 == 0) h[j] = std::nextafter(h[j], -INFINITY);
    }
  }
  tree.set_heights(h.data(), cost.target_points());
  shifted += tree.shifted_planes(), loosened += tree.loosened_planes();
  // Every plane lies under its node's heights, to within the slack plane_bound allows.
  for (int32_t node = 0; node < tree.nodes(); ++node) {
    const double* pl = tree.plane(node);
    for (int32_t j = tree.begin(node); j < tree.end(node); ++j) {
      const double* p = cost.target_points() + static_cast<size_t>(j) * D;
      double under = pl[0];
      for (int d = 0; d < D; ++d) under += pl[1 + d] * (p[d] - 0.5 * (tree.lo(node)[d] + tree.hi(node)[d]));
      if (h[j] < under - 1e-10 * (std::fabs(pl[0]) + pl[D + 1])) {
        if (violations < 5) std::printf("plane above a height: node %d point %d by %.3g\n", node, j, under - h[j]);
        ++violations;
      }
    }
  }
  for (int i = 0; i < n; ++i) {
    const double* xq = cost.source_points() + static_cast<size_t>(i) * D;
    for (int32_t node = 0; node < tree.nodes(); ++node) {
      double least = INFINITY;
      for (int32_t j = tree.begin(node); j < tree.end(node); ++j) least = std::fmin(least, cost(i, j) + h[j]);
      const double plain = cost.box_bound(xq, tree.lo(node), tree.hi(node)) + tree.least(node);
      const double plane = cost.plane_bound(xq, tree.lo(node), tree.hi(node), tree.plane(node));
      ++checked;
      if (plain > least || plane > least) {
        if (violations < 5) std::printf("bound above key: node %d query %d plain %.17g plane %.17g least %.17g\n", node, i, plain, plane, least);
        ++violations;
      }
      tighter += plane > plain;
    }
  }
  // The bound between boxes: for runs of 1-16 consecutive queries, the box around them
  // against every node must not exceed the point bound of any query inside it.
  for (int i = 0; i < n;) {
    const int run = 1 + static_cast<int>(u(rng) * 16);
    double blo[D], bhi[D];
    for (int d = 0; d < D; ++d) blo[d] = INFINITY, bhi[d] = -INFINITY;
    const int end = std::min(n, i + run);
    for (int q = i; q < end; ++q)
      for (int d = 0; d < D; ++d) {
        const double v = cost.source_points()[static_cast<size_t>(q) * D + d];
        blo[d] = std::fmin(blo[d], v), bhi[d] = std::fmax(bhi[d], v);
      }
    for (int32_t node = 0; node < tree.nodes(); ++node) {
      const double group = cost.box_box_bound(blo, bhi, tree.lo(node), tree.hi(node));
      for (int q = i; q < end; ++q) {
        const double point = cost.box_bound(cost.source_points() + static_cast<size_t>(q) * D, tree.lo(node), tree.hi(node));
        ++grouped;
        if (group > point) {
          if (violations < 5) std::printf("box bound above point bound: node %d queries %d-%d %.17g > %.17g\n", node, i, end, group, point);
          ++violations;
        }
      }
    }
    i = end;
  }
  }
  std::printf("field %d dim %d offset %g checked %ld violations %ld tighter %ld shifted %ld loosened %ld grouped %ld\n",
              field, D, offset, checked, violations, tighter, shifted, loosened, grouped);
  return violations > 0;
}

// The bound between boxes of the sphere and the torus (passes settle groups of sources
// with it): for random groups of points and boxes of targets, below every pair's cost.
template <class Cost>
static long check_group_bound(const Cost& cost, int n, int m, int dim, std::mt19937_64& rng, const char* name) {
  std::uniform_int_distribution<int> pick_x(0, n - 1), pick_y(0, m - 1), size(1, 16);
  long checked = 0, violations = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    std::vector<int> xs(size(rng)), ys(size(rng));
    for (int& i : xs) i = pick_x(rng);
    // Targets near one another half the time (tight boxes), anywhere otherwise.
    const int first = pick_y(rng);
    for (size_t q = 0; q < ys.size(); ++q) ys[q] = trial % 2 ? (first + static_cast<int>(q)) % m : pick_y(rng);
    std::vector<double> alo(dim, INFINITY), ahi(dim, -INFINITY), lo(dim, INFINITY), hi(dim, -INFINITY);
    for (int i : xs)
      for (int d = 0; d < dim; ++d) {
        const double v = cost.source_points()[static_cast<size_t>(i) * dim + d];
        alo[d] = std::fmin(alo[d], v), ahi[d] = std::fmax(ahi[d], v);
      }
    for (int j : ys)
      for (int d = 0; d < dim; ++d) {
        const double v = cost.target_points()[static_cast<size_t>(j) * dim + d];
        lo[d] = std::fmin(lo[d], v), hi[d] = std::fmax(hi[d], v);
      }
    const double bound = cost.box_box_bound(alo.data(), ahi.data(), lo.data(), hi.data());
    for (int i : xs)
      for (int j : ys) {
        ++checked;
        if (bound > cost(i, j)) {
          if (violations < 5) std::printf("%s: box bound %.17g above cost %.17g\n", name, bound, cost(i, j));
          ++violations;
        }
      }
  }
  std::printf("group %s checked %ld violations %ld\n", name, checked, violations);
  return violations;
}

static int check_sphere_and_torus(std::mt19937_64& rng) {
  const int n = 400, m = 400, dim = 3;
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<double> x(n * dim), y(m * dim), tx(n * 2), ty(m * 2);
  for (int k = 0; k < n + m; ++k) {
    double* p = k < n ? &x[k * dim] : &y[(k - n) * dim];
    double norm = 0.0;
    for (int d = 0; d < dim; ++d) p[d] = g(rng), norm += p[d] * p[d];
    for (int d = 0; d < dim; ++d) p[d] /= std::sqrt(norm);
  }
  // Torus points anywhere, some outside [0, L) (the cost wraps them).
  for (double& v : tx) v = u(rng) * 3.0 - 1.0;
  for (double& v : ty) v = u(rng) * 3.0 - 1.0;
  std::vector<int32_t> all_x(n), all_y(m);
  for (int i = 0; i < n; ++i) all_x[i] = i;
  for (int j = 0; j < m; ++j) all_y[j] = j;
  const double periods[2] = {1.0, 0.75};
  long bad = 0;
  for (double p : {1.0, 2.0}) {
    bad += check_group_bound(di::SphereCost(x.data(), y.data(), dim, p, all_x, all_y), n, m, dim, rng, "sphere");
    bad += check_group_bound(di::TorusCost(tx.data(), ty.data(), 2, periods, p, all_x, all_y), n, m, 2, rng, "torus");
    bad += check_group_bound(di::EuclideanCost<0>(tx.data(), ty.data(), 2, p == 2.0 ? 2.0 : 1.5, all_x, all_y), n, m, 2,
                             rng, "euclidean");
  }
  return bad > 0;
}

int main() {
  std::mt19937_64 rng(2026);
  int bad = 0;
  for (int field = 0; field < 3; ++field)
    for (double offset : {0.0, 1e4}) bad |= check<2>(field, offset, rng) | check<3>(field, offset, rng);
  bad |= check_sphere_and_torus(rng);
  return bad;
}
