// The C interface (capi.h) over the solver. No Python or numpy headers: one binary serves
// every Python, and any other caller.
#include <cstring>
#include <exception>
#include <new>
#include <string>

#include "costs.hpp"
#include "gauss.hpp"
#include "multiscale.hpp"
#include "network_simplex.hpp"

#include "capi.h"

int32_t di_abi_version() { return 6; }

void* di_control_new() { return new (std::nothrow) di::Control(); }
void di_control_free(void* c) { delete static_cast<di::Control*>(c); }
void di_control_cancel(void* c) { static_cast<di::Control*>(c)->cancel.store(1); }
int64_t di_control_iterations(void* c) { return static_cast<di::Control*>(c)->iterations.load(); }
int64_t di_control_rounds(void* c) { return static_cast<di::Control*>(c)->rounds.load(); }
int64_t di_control_violations(void* c) { return static_cast<di::Control*>(c)->violations.load(); }
int32_t di_control_phase(void* c) { return static_cast<di::Control*>(c)->phase.load(); }

namespace {

void copy_message(char* buffer, int32_t size, const char* msg) {
  if (!buffer || size <= 0) return;
  std::strncpy(buffer, msg, size - 1);
  buffer[size - 1] = '\0';
}

void set_error(di_result* out, const char* msg) { copy_message(out->error, out->error_size, msg); }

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
  std::memcpy(out->source, r.source.data(), nnz * sizeof(int32_t));
  std::memcpy(out->target, r.target.data(), nnz * sizeof(int32_t));
  std::memcpy(out->mass, r.mass.data(), nnz * sizeof(double));
  std::memcpy(out->u, r.u.data(), r.u.size() * sizeof(double));
  std::memcpy(out->v, r.v.data(), r.v.size() * sizeof(double));
  out->nnz = static_cast<int64_t>(nnz);
  out->cost = r.cost;
  return di::OPTIMAL;
}

}  // namespace

// Returns a di_status: see capi.h.
int32_t di_solve(const di_request* rq, di_result* out, void* control) {
  try {
    auto* ctl = static_cast<di::Control*>(control);
    if (rq->n < 1 || rq->m < 1) throw di::InputError("need at least one source and one target");
    for (int32_t i = 0; i < rq->n; ++i)
      if (!(rq->a[i] >= 0) || !std::isfinite(rq->a[i])) throw di::InputError("source masses must be finite and >= 0");
    for (int32_t j = 0; j < rq->m; ++j)
      if (!(rq->b[j] >= 0) || !std::isfinite(rq->b[j])) throw di::InputError("target masses must be finite and >= 0");
    if (!(rq->p >= 1.0) || !std::isfinite(rq->p)) throw di::InputError("p must be finite and >= 1");
    if (rq->guide)
      for (int32_t j = 0; j < rq->m; ++j)
        if (!std::isfinite(rq->guide[j])) throw di::InputError("guide heights must be finite");
    if (rq->warm_count < 0 || (rq->warm_count > 0 && (!rq->warm_source || !rq->warm_target || !rq->warm_mass)))
      throw di::InputError("warm start arrays are missing");
    switch (rq->metric) {
      case DI_DENSE: {
        if (!rq->cost) throw di::InputError("dense metric needs a cost matrix");
        auto make = [&](const std::vector<int32_t>& si, const std::vector<int32_t>& tj) {
          return di::DenseCost(rq->cost, rq->m, si, tj);
        };
        return run<di::DenseCost>(make, rq, out, ctl);
      }
      case DI_EUCLIDEAN: {
        if (!rq->x || !rq->y || rq->dim < 1) throw di::InputError("euclidean metric needs points");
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
        if (!rq->x || !rq->y || rq->dim < 2) throw di::InputError("sphere metric needs unit vectors");
        auto make = [&](const std::vector<int32_t>& si, const std::vector<int32_t>& tj) {
          return di::SphereCost(rq->x, rq->y, rq->dim, rq->p, si, tj);
        };
        return run<di::SphereCost>(make, rq, out, ctl);
      }
      case DI_TORUS: {
        if (!rq->x || !rq->y || !rq->periods || rq->dim < 1) throw di::InputError("torus metric needs points and periods");
        for (int32_t d = 0; d < rq->dim; ++d)
          if (!(rq->periods[d] > 0) || !std::isfinite(rq->periods[d])) throw di::InputError("torus periods must be finite and > 0");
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
    if (rq->kernels < 0 || rq->points < 0 || !(rq->cutoff > 0) || (rq->metric != DI_EUCLIDEAN && rq->metric != DI_SPHERE))
      throw di::InputError("gaussian sum: bad sizes, cutoff or metric");
    for (int64_t i = 0; i < rq->kernels; ++i)
      if (!(rq->sigma[i] > 0) || !std::isfinite(rq->sigma[i]) || !std::isfinite(rq->weight[i]))
        throw di::InputError("gaussian sum: widths must be finite and > 0, weights finite");
    di::GaussRequest g{rq->dim, rq->metric == DI_SPHERE, rq->kernels, rq->points, rq->centers, rq->sigma,
                       rq->weight, rq->query, rq->cutoff, rq->threads};
    di::gaussian_sum(g, out);
  });
}

int32_t di_kd_cells(const double* points, int64_t count, int32_t dim, int32_t rounds, int64_t* labels, char* error,
                    int32_t error_size) {
  return guarded("the k-d cells", error, error_size, [&] {
    if (count < 0 || dim < 1 || rounds < 0 || rounds > 62) throw di::InputError("k-d cells: bad count, dimension or rounds");
    di::kd_cell_labels(points, count, dim, rounds, labels);
  });
}

int32_t di_north_west(int64_t na, const int64_t* cell_a, const double* key_a, const double* mass_a, int64_t nb,
                      const int64_t* cell_b, const double* key_b, const double* mass_b, int64_t cells, int64_t* out_a,
                      int64_t* out_b, double* out_mass, int64_t* count, char* error, int32_t error_size) {
  return guarded("the north-west rule", error, error_size, [&] {
    if (na < 0 || nb < 0 || cells < 0) throw di::InputError("north-west rule: negative sizes");
    for (int64_t i = 0; i < na; ++i)
      if (cell_a[i] < 0 || cell_a[i] >= cells) throw di::InputError("north-west rule: a cell index of list A is out of range");
    for (int64_t j = 0; j < nb; ++j)
      if (cell_b[j] < 0 || cell_b[j] >= cells) throw di::InputError("north-west rule: a cell index of list B is out of range");
    *count = di::north_west_cells(na, cell_a, key_a, mass_a, nb, cell_b, key_b, mass_b, cells, out_a, out_b, out_mass);
  });
}
