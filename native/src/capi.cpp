// The C interface (capi.h) over the solver. No Python or numpy headers: one binary serves
// every Python, and any other caller.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <exception>
#include <new>
#include <string>

#include "costs.hpp"
#include "gauss.hpp"
#include "lloyd.hpp"
#include "multiscale.hpp"
#include "network_simplex.hpp"

#include "capi.h"

int32_t di_abi_version() { return 10; }

void* di_control_new() { return new (std::nothrow) di::Control(); }
void di_control_free(void* c) { delete static_cast<di::Control*>(c); }
void di_control_cancel(void* c) {
  if (c) static_cast<di::Control*>(c)->cancel.store(1);
}
int64_t di_control_iterations(void* c) { return c ? static_cast<di::Control*>(c)->iterations.load() : 0; }
int64_t di_control_rounds(void* c) { return c ? static_cast<di::Control*>(c)->rounds.load() : 0; }
int64_t di_control_violations(void* c) { return c ? static_cast<di::Control*>(c)->violations.load() : -1; }
int32_t di_control_phase(void* c) { return c ? static_cast<di::Control*>(c)->phase.load() : 0; }

namespace {

void copy_message(char* buffer, int32_t size, const char* msg) {
  if (!buffer || size <= 0) return;
  std::strncpy(buffer, msg, size - 1);
  buffer[size - 1] = '\0';
}

void set_error(di_result* out, const char* msg) { copy_message(out->error, out->error_size, msg); }

void require(bool ok, const char* msg) {
  if (!ok) throw di::InputError(msg);
}

// Every entry finite (and, with `nonnegative`, >= 0); a null array only when it is empty.
void require_values(const double* v, int64_t count, const char* what, bool nonnegative = false) {
  if (count <= 0) return;
  if (!v) throw di::InputError(std::string(what) + ": the array is missing (null pointer)");
  for (int64_t k = 0; k < count; ++k)
    if (!std::isfinite(v[k]) || (nonnegative && v[k] < 0))
      throw di::InputError(std::string(what) + (nonnegative ? " must be finite and >= 0" : " must be finite") +
                           " (entry " + std::to_string(k) + ")");
}

// The largest point dimension any entry point accepts (far above any use; keeps n * dim
// products and per-point buffers in range).
constexpr int32_t kMaxDim = 4096;

// The helpers' entry points: 0, or -1 (bad input), -2 (out of memory), -3 (a bug) with the
// message in `error`.
template <class Body>
int32_t guarded(const char* what, char* error, int32_t error_size, Body body) {
  try {
    body();
    return 0;
  } catch (const di::InputError& e) {
    copy_message(error, error_size, e.what());
    return -1;
  } catch (const std::invalid_argument& e) {
    copy_message(error, error_size, e.what());
    return -1;
  } catch (const std::bad_alloc&) {
    copy_message(error, error_size, (std::string("out of memory in ") + what).c_str());
    return -2;
  } catch (const std::exception& e) {
    copy_message(error, error_size, e.what());
  }
  return -3;
}

template <class Cost, class Make>
int32_t run(Make make, const di_request* rq, di_result* out, di::Control* ctl) {
  di::Options opt;
  opt.max_iterations = rq->max_iterations;
  opt.max_seconds = rq->max_seconds;
  opt.threads = rq->threads;
  opt.shortlist = rq->shortlist;
  if (rq->tolerance > 0) opt.tolerance = rq->tolerance;
  opt.guide = rq->guide;
  opt.warm_source = rq->warm_source;
  opt.warm_target = rq->warm_target;
  opt.warm_mass = rq->warm_mass;
  opt.warm_count = rq->warm_count;
  di::Result r = di::solve_transport<Cost>(make, rq->n, rq->m, rq->a, rq->b, opt, ctl);
  out->iterations = r.iterations;
  out->rounds = r.rounds;
  out->warm_started = r.warm_started ? 1 : 0;
  if (r.status != di::OPTIMAL) return r.status;
  const size_t nnz = r.source.size();
  if (static_cast<int64_t>(nnz) > out->capacity) throw std::logic_error("the plan has more entries than a basis");
  if (nnz > 0) {  // an empty plan (no mass at all) has no data() to copy from
    std::memcpy(out->source, r.source.data(), nnz * sizeof(int32_t));
    std::memcpy(out->target, r.target.data(), nnz * sizeof(int32_t));
    std::memcpy(out->mass, r.mass.data(), nnz * sizeof(double));
  }
  std::memcpy(out->u, r.u.data(), r.u.size() * sizeof(double));
  std::memcpy(out->v, r.v.data(), r.v.size() * sizeof(double));
  out->nnz = static_cast<int64_t>(nnz);
  out->cost = r.cost;
  return di::OPTIMAL;
}

}  // namespace

// Returns a di_status: see capi.h.
int32_t di_solve(const di_request* rq, di_result* out, void* control) {
  if (!out) return -1;  // nowhere to write a message, or a result
  try {
    auto* ctl = static_cast<di::Control*>(control);
    require(rq != nullptr, "the request is missing (null pointer)");
    require(rq->n >= 1 && rq->m >= 1, "need at least one source and one target");
    const int64_t need = std::max<int64_t>(int64_t(rq->n) + rq->m - 1, 1);
    require(out->source && out->target && out->mass && out->u && out->v, "a result buffer is missing (null pointer)");
    require(out->capacity >= need, "the result's plan buffers are smaller than n + m - 1 entries");
    require_values(rq->a, rq->n, "source masses", true);
    require_values(rq->b, rq->m, "target masses", true);
    long double sa = 0.0L, sb = 0.0L;
    for (int32_t i = 0; i < rq->n; ++i) sa += rq->a[i];
    for (int32_t j = 0; j < rq->m; ++j) sb += rq->b[j];
    require(std::isfinite(static_cast<double>(sa)) && std::isfinite(static_cast<double>(sb)), "total masses overflow");
    require(std::fabs(static_cast<double>(sa - sb)) <= 1e-6 * static_cast<double>(std::max(sa, sb)),
            "source and target masses must have the same total (to 1e-6 relative)");
    require(std::isfinite(rq->p) && rq->p >= 1.0 && rq->p <= 64.0, "p must be finite, from 1 to 64");
    require(rq->max_iterations >= 0, "max_iterations must be >= 0");
    require(std::isfinite(rq->max_seconds) && rq->max_seconds >= 0, "max_seconds must be finite and >= 0");
    require(rq->threads >= 0 && rq->threads <= 1024, "threads must be from 0 to 1024");
    require(rq->shortlist >= 0 && rq->shortlist <= 1000000, "shortlist must be from 0 to 1000000");
    require(std::isfinite(rq->tolerance) && rq->tolerance >= 0 && rq->tolerance < 1e-3,
            "tolerance must be finite, >= 0 and < 1e-3");
    if (rq->guide) require_values(rq->guide, rq->m, "guide heights");
    require(rq->warm_count >= 0 && rq->warm_count <= int64_t(rq->n) * rq->m, "warm_count must be from 0 to n * m");
    require(rq->warm_count == 0 || (rq->warm_source && rq->warm_target && rq->warm_mass), "warm start arrays are missing");
    require_values(rq->warm_mass, rq->warm_count, "warm start masses", true);
    if (rq->metric != DI_DENSE) {
      require(rq->dim >= 1 && rq->dim <= kMaxDim, "point dimension must be from 1 to 4096");
      require_values(rq->x, int64_t(rq->n) * rq->dim, "source points");
      require_values(rq->y, int64_t(rq->m) * rq->dim, "target points");
    }
    switch (rq->metric) {
      case DI_DENSE: {
        require_values(rq->cost, int64_t(rq->n) * rq->m, "the cost matrix");
        auto make = [&](const std::vector<int32_t>& si, const std::vector<int32_t>& tj) {
          return di::DenseCost(rq->cost, rq->m, si, tj);
        };
        return run<di::DenseCost>(make, rq, out, ctl);
      }
      case DI_EUCLIDEAN: {
        if (rq->dim == 2) {
          auto make = [&](const std::vector<int32_t>& si, const std::vector<int32_t>& tj) {
            return di::EuclideanCost<2>(rq->x, rq->y, 2, rq->p, si, tj);
          };
          return run<di::EuclideanCost<2>>(make, rq, out, ctl);
        }
        if (rq->dim == 3) {
          auto make = [&](const std::vector<int32_t>& si, const std::vector<int32_t>& tj) {
            return di::EuclideanCost<3>(rq->x, rq->y, 3, rq->p, si, tj);
          };
          return run<di::EuclideanCost<3>>(make, rq, out, ctl);
        }
        auto make = [&](const std::vector<int32_t>& si, const std::vector<int32_t>& tj) {
          return di::EuclideanCost<0>(rq->x, rq->y, rq->dim, rq->p, si, tj);
        };
        return run<di::EuclideanCost<0>>(make, rq, out, ctl);
      }
      case DI_SPHERE: {
        require(rq->dim >= 2, "sphere points must be unit vectors of R^d, d >= 2");
        for (const auto& side : {std::make_pair(rq->x, rq->n), std::make_pair(rq->y, rq->m)})
          for (int64_t k = 0; k < side.second; ++k) {
            double norm2 = 0.0;
            for (int32_t d = 0; d < rq->dim; ++d) norm2 += side.first[k * rq->dim + d] * side.first[k * rq->dim + d];
            require(std::fabs(norm2 - 1.0) <= 4e-6, "sphere points must be unit vectors (norm 1 to 2e-6)");
          }
        auto make = [&](const std::vector<int32_t>& si, const std::vector<int32_t>& tj) {
          return di::SphereCost(rq->x, rq->y, rq->dim, rq->p, si, tj);
        };
        return run<di::SphereCost>(make, rq, out, ctl);
      }
      case DI_TORUS: {
        require(rq->periods != nullptr, "torus metric needs periods");
        for (int32_t d = 0; d < rq->dim; ++d)
          require(std::isfinite(rq->periods[d]) && rq->periods[d] > 0, "torus periods must be finite and > 0");
        auto make = [&](const std::vector<int32_t>& si, const std::vector<int32_t>& tj) {
          return di::TorusCost(rq->x, rq->y, rq->dim, rq->periods, rq->p, si, tj);
        };
        return run<di::TorusCost>(make, rq, out, ctl);
      }
      default:
        throw di::InputError("unknown metric code");
    }
  } catch (const di::InputError& e) {
    set_error(out, e.what());
    return -1;
  } catch (const std::bad_alloc&) {
    set_error(out, "out of memory in the native solver");
    return -2;
  } catch (const std::exception& e) {
    set_error(out, e.what());
  } catch (...) {
    set_error(out, "unknown native error");
  }
  return -3;
}

int32_t di_gaussian_sum(const di_gauss_request* rq, double* out, char* error, int32_t error_size) {
  return guarded("the gaussian sum", error, error_size, [&] {
    require(rq != nullptr, "gaussian sum: the request is missing (null pointer)");
    require(rq->kernels >= 0 && rq->points >= 0, "gaussian sum: negative kernel or point count");
    require(rq->metric == DI_EUCLIDEAN || rq->metric == DI_SPHERE, "gaussian sum: metric must be euclidean or sphere");
    require(rq->dim >= 1 && rq->dim <= 8, "gaussian sum: dimension must be from 1 to 8");
    require(rq->query_dim == rq->dim, "gaussian sum: the query points' dimension differs from the kernels'");
    require(rq->metric != DI_SPHERE || rq->dim == 3, "gaussian sum: sphere points must be 3-D unit vectors");
    require(std::isfinite(rq->cutoff) && rq->cutoff > 0 && rq->cutoff <= 1e3, "gaussian sum: cutoff must be in (0, 1000]");
    require(rq->threads >= 0 && rq->threads <= 1024, "gaussian sum: threads must be from 0 to 1024");
    require(rq->channels >= 1 && rq->channels <= 16, "gaussian sum: channels must be from 1 to 16");
    require(out != nullptr || rq->points == 0, "gaussian sum: the output array is missing (null pointer)");
    require_values(rq->centers, rq->kernels * rq->dim, "gaussian sum: kernel centres");
    require_values(rq->weight, rq->kernels * rq->channels, "gaussian sum: kernel weights");
    require_values(rq->query, rq->points * rq->dim, "gaussian sum: query points");
    require_values(rq->sigma, rq->kernels, "gaussian sum: kernel widths", true);
    for (int64_t i = 0; i < rq->kernels; ++i)  // 1 / (2 sigma^2) and cutoff * sigma stay finite
      require(rq->sigma[i] >= 1e-150 && rq->sigma[i] <= 1e150, "gaussian sum: kernel widths must be in [1e-150, 1e150]");
    // The query grid spans the points' extent: it must be finite.
    for (int d = 0; d < rq->dim; ++d) {
      double lo = INFINITY, hi = -INFINITY;
      for (int64_t q = 0; q < rq->points; ++q) lo = std::min(lo, rq->query[q * rq->dim + d]), hi = std::max(hi, rq->query[q * rq->dim + d]);
      require(rq->points == 0 || std::isfinite(hi - lo), "gaussian sum: the query points' extent overflows");
    }
    di::GaussRequest g{rq->dim, rq->metric == DI_SPHERE, rq->kernels, rq->points, rq->centers, rq->sigma,
                       rq->weight, rq->query, rq->cutoff, rq->threads, rq->channels};
    di::gaussian_sum(g, out);
  });
}

int32_t di_kd_cells(const double* points, int64_t count, int32_t dim, int32_t rounds, int64_t max_cell,
                    int64_t* labels, char* error, int32_t error_size) {
  return guarded("the k-d cells", error, error_size, [&] {
    require(count >= 0 && dim >= 1 && dim <= kMaxDim && rounds >= 0 && rounds <= 62 && max_cell >= 1,
            "k-d cells: bad count, dimension, rounds or cell size");
    require(labels != nullptr || count == 0, "k-d cells: the labels array is missing (null pointer)");
    require_values(points, count * dim, "k-d cells: points");
    di::kd_cell_labels(points, count, dim, rounds, max_cell, labels);
  });
}

int32_t di_north_west(int64_t na, const int64_t* cell_a, const double* key_a, const double* mass_a, int64_t nb,
                      const int64_t* cell_b, const double* key_b, const double* mass_b, int64_t cells, int64_t capacity,
                      int64_t* out_a, int64_t* out_b, double* out_mass, int64_t* count, char* error, int32_t error_size) {
  return guarded("the north-west rule", error, error_size, [&] {
    require(na >= 0 && nb >= 0 && cells >= 0 && cells <= (int64_t(1) << 40), "north-west rule: bad sizes");
    require(count != nullptr, "north-west rule: the count is missing (null pointer)");
    require(capacity >= na + nb, "north-west rule: the output arrays hold fewer than na + nb pieces");
    require((out_a && out_b && out_mass) || na + nb == 0, "north-west rule: an output array is missing (null pointer)");
    require((cell_a != nullptr || na == 0) && (cell_b != nullptr || nb == 0), "north-west rule: a cell array is missing");
    require_values(key_a, na, "north-west rule: keys of list A");
    require_values(key_b, nb, "north-west rule: keys of list B");
    require_values(mass_a, na, "north-west rule: masses of list A", true);
    require_values(mass_b, nb, "north-west rule: masses of list B", true);
    for (int64_t i = 0; i < na; ++i) require(cell_a[i] >= 0 && cell_a[i] < cells, "north-west rule: a cell index of list A is out of range");
    for (int64_t j = 0; j < nb; ++j) require(cell_b[j] >= 0 && cell_b[j] < cells, "north-west rule: a cell index of list B is out of range");
    *count = di::north_west_cells(na, cell_a, key_a, mass_a, nb, cell_b, key_b, mass_b, cells, out_a, out_b, out_mass);
  });
}

int32_t di_lloyd_sums(const double* density, int64_t height, int64_t width, int32_t supersample, const double* points,
                      int64_t count, int32_t threads, double* mass, double* sum_x, double* sum_y, double* energy,
                      char* error, int32_t error_size) {
  return guarded("the Lloyd step", error, error_size, [&] {
    require(height >= 1 && width >= 1, "Lloyd step: the image must be at least 1 x 1 pixels");
    require(height <= (int64_t(1) << 34) / width, "Lloyd step: the image has more than 2^34 pixels");
    require(supersample >= 1 && supersample <= 64, "Lloyd step: supersample must be from 1 to 64");
    require(height * supersample <= (int64_t(1) << 31) && width * supersample <= (int64_t(1) << 31),
            "Lloyd step: more than 2^31 samples along a side");
    require(count >= 1 && count <= INT32_MAX, "Lloyd step: the point count must be from 1 to 2^31 - 1");
    require(threads >= 0 && threads <= 1024, "Lloyd step: threads must be from 0 to 1024");
    require(mass && sum_x && sum_y && energy, "Lloyd step: an output array is missing (null pointer)");
    require_values(density, height * width, "Lloyd step: density", true);
    require_values(points, count * 2, "Lloyd step: points");
    for (int64_t k = 0; k < count * 2; ++k)
      require(std::fabs(points[k]) <= 1e12, "Lloyd step: point coordinates must be within +-1e12");
    di::LloydSums out{mass, sum_x, sum_y, 0.0};
    di::lloyd_sums(density, height, width, supersample, points, count, threads, out);
    *energy = out.energy;
  });
}
