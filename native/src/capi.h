/* The C interface of the native transport solver (libdi_transport / di_transport.dll).
 *
 * Plain C types only, so any language can call it; Python loads it with ctypes (which
 * releases the GIL for the call), and core/_native.py mirrors these structs field by field.
 * A solve is one call: fill a di_request, give a di_result with buffers of the documented
 * capacities, and a control block that another thread may use to cancel or read progress.
 */
#ifndef DI_CAPI_H
#define DI_CAPI_H

#include <stdint.h>

#if defined(_WIN32)
#define DI_API __declspec(dllexport)
#else
#define DI_API __attribute__((visibility("default")))
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* Ground costs: a dense row-major n x m matrix, |x - y|^p in R^dim, the great-circle
 * distance^p between unit vectors of R^dim, or the wrapped distance^p on a flat torus. */
enum di_metric { DI_DENSE = 0, DI_EUCLIDEAN = 1, DI_SPHERE = 2, DI_TORUS = 3 };

/* Return values of di_solve: a status (>= 0), or an error with a message in result.error.
 * Every entry point checks its arguments first (null pointers, counts, dimensions, declared
 * capacities, finite values) and returns DI_INPUT_ERROR for anything it cannot use: no
 * argument values make it read or write outside the arrays as their sizes are declared. */
enum di_status {
  DI_OPTIMAL = 0,          /* solved; the result holds the plan, its cost and certified duals */
  DI_ITERATION_LIMIT = 1,  /* stopped at max_iterations pivots (no plan returned) */
  DI_TIME_LIMIT = 2,       /* stopped at max_seconds (no plan returned) */
  DI_CANCELLED = 3,        /* di_control_cancel was called during the solve */
  DI_INPUT_ERROR = -1,     /* bad arguments (the message says which) */
  DI_OUT_OF_MEMORY = -2,   /* an allocation failed */
  DI_INTERNAL_ERROR = -3   /* a bug in the solver */
};

struct di_request {
  int32_t n, m;             /* sources, targets (>= 1 each) */
  const double* a;          /* n source masses, finite, >= 0 */
  const double* b;          /* m target masses, finite, >= 0, same total as a */
  int32_t metric, dim;      /* enum di_metric; point dimension (unused for DI_DENSE) */
  const double* x;          /* n * dim source points, row-major (null for DI_DENSE) */
  const double* y;          /* m * dim target points */
  const double* cost;       /* n * m costs for DI_DENSE, else null */
  const double* periods;    /* dim torus periods for DI_TORUS, else null */
  double p;                 /* cost exponent, >= 1 (1 for DI_DENSE) */
  int64_t max_iterations;   /* 0: no limit */
  double max_seconds;       /* 0: no limit */
  int32_t threads;          /* pricing threads; 0: all hardware threads */
  int32_t shortlist;        /* candidate targets per source; 0: automatic */
  double tolerance;         /* relative pricing tolerance; 0: the default 1e-14 */
  const double* guide;      /* m target heights choosing the first candidates, or null */
  /* Optional warm start: warm_count arcs source -> target of a feasible plan whose support
   * is a forest (in the units of a). Rounded to exact fixed point; ignored (a cold start)
   * when it cannot give a strongly feasible basis. Null / 0: a cold start. */
  const int32_t* warm_source;
  const int32_t* warm_target;
  const double* warm_mass;
  int64_t warm_count;
};

struct di_result {
  int32_t* source;          /* plan entry k moves mass[k] from source[k] to target[k] */
  int32_t* target;
  double* mass;
  int64_t capacity;         /* entries each of source, target, mass holds: >= max(n + m - 1, 1) */
  double* u;                /* n source duals */
  double* v;                /* m target duals: u_i + v_j <= c_ij for all pairs, = on the plan */
  int64_t nnz;              /* plan entries written */
  double cost;              /* sum of mass * cost over the plan */
  int64_t iterations;       /* simplex pivots */
  int64_t rounds;           /* pricing passes over all n * m pairs */
  int32_t warm_started;     /* 1 when the warm start was used */
  char* error;              /* message buffer for errors */
  int32_t error_size;
};

/* Sums of truncated Gaussians at many query points (displacement interpolation's evaluation):
 * out[q][c] = sum_i weight[i][c] exp(-d(centers_i, query_q)^2 / (2 sigma_i^2)) over d <= cutoff
 * sigma_i, d Euclidean in R^dim (metric DI_EUCLIDEAN) or great-circle between unit vectors
 * (DI_SPHERE), for `channels` weights per kernel at once. O((points + kernels) x support). */
struct di_gauss_request {
  int32_t dim, metric;
  int64_t kernels, points;
  const double* centers;    /* kernels * dim */
  const double* sigma;      /* kernels, > 0 */
  const double* weight;     /* kernels * channels, row-major (any normalisation folded in) */
  const double* query;      /* points * query_dim */
  int32_t query_dim;        /* must equal dim (the call refuses otherwise) */
  double cutoff;            /* > 0 */
  int32_t threads;          /* 0: all hardware threads */
  int32_t channels;         /* weights per kernel, 1 to 16; out holds points * channels */
};

/* 10 for this layout of di_request/di_result/di_gauss_request, di_kd_cells, di_north_west and
 * di_lloyd_sums;
 * callers check it first. */
DI_API int32_t di_abi_version(void);

/* A control block for one solve at a time: cancel flag and progress counters, safe to use
 * from another thread while di_solve runs. Null when out of memory. The accessors ignore a
 * null control (and return 0 / -1). di_solve accepts a null control (no cancel, no progress). */
DI_API void* di_control_new(void);
DI_API void di_control_free(void* control);
DI_API void di_control_cancel(void* control);
DI_API int64_t di_control_iterations(void* control);
DI_API int64_t di_control_rounds(void* control);
DI_API int64_t di_control_violations(void* control);
DI_API int32_t di_control_phase(void* control); /* 0 setup, 1 shortlist, 2 pivoting, 3 pricing, 4 done */

/* Solve the transportation problem exactly. The solve ends only when a pricing pass over
 * all n * m pairs finds no violated dual constraint, so an optimal result is certified. */
DI_API int32_t di_solve(const struct di_request* request, struct di_result* result, void* control);

/* 0, or DI_INPUT_ERROR / DI_OUT_OF_MEMORY / DI_INTERNAL_ERROR with a message in `error`. */
DI_API int32_t di_gaussian_sum(const struct di_gauss_request* request, double* out, char* error, int32_t error_size);

/* The k-d cells of a multiscale level (the points of one side, count * dim, row-major,
 * finite):
 * `rounds` times every cell of more than max_cell (>= 1) points is split along its widest
 * extent at its median (the lower half taking floor(cell size / 2) points), moved to the
 * nearest boundary between different values of that coordinate (the lower one when both are
 * as near) unless every point of the cell has the median's; ties keep their earlier order. labels[k]
 * receives the cell of point k (0 .. cells - 1, cells in split order). 0, or
 * DI_INPUT_ERROR / DI_OUT_OF_MEMORY with a message in `error`. */
DI_API int32_t di_kd_cells(const double* points, int64_t count, int32_t dim, int32_t rounds, int64_t max_cell,
                           int64_t* labels, char* error, int32_t error_size);

/* The north-west corner rule in every cell at once (the refinement of a coarse plan): per
 * cell, list A (na entries: cell, key, mass) against list B (nb entries), each ordered by
 * key, B's masses rescaled to A's total in the cell. Writes up to na + nb pieces (index into
 * A, index into B, mass > 0) and their number into *count; `capacity` is what out_a, out_b
 * and out_mass hold (at least na + nb). Cells in [0, cells); keys and masses finite, masses
 * >= 0. 0, or DI_INPUT_ERROR / DI_OUT_OF_MEMORY with a message in `error`. */
DI_API int32_t di_north_west(int64_t na, const int64_t* cell_a, const double* key_a, const double* mass_a,
                             int64_t nb, const int64_t* cell_b, const double* key_b, const double* mass_b,
                             int64_t cells, int64_t capacity, int64_t* out_a, int64_t* out_b, double* out_mass,
                             int64_t* count, char* error, int32_t error_size);

/* One Lloyd step of weighted Voronoi stippling: each sample of a height x width density
 * image (row-major, finite, >= 0; `supersample` x `supersample` samples a pixel, 1 to 64, at
 * ((c + 0.5) / s, (r + 0.5) / s) in pixel units for sample column c and row r, weighted by
 * its pixel's density) goes to its nearest of `count` points (count * 2 values, x then y,
 * finite, |value| <= 1e12; the lowest index wins a tie). Writes, per point, the density it
 * owns (mass), the density-weighted sums of its samples' x and y (sum_x, sum_y; the centroid
 * is sum / mass), and into *energy the sum of density x squared distance. Exact, and the same
 * for any thread count (0: all hardware threads). height * width <= 2^34 pixels and
 * height * s, width * s <= 2^31. 0, or DI_INPUT_ERROR / DI_OUT_OF_MEMORY with a message. */
DI_API int32_t di_lloyd_sums(const double* density, int64_t height, int64_t width, int32_t supersample,
                             const double* points, int64_t count, int32_t threads, double* mass, double* sum_x,
                             double* sum_y, double* energy, char* error, int32_t error_size);

#ifdef __cplusplus
}
#endif

#endif /* DI_CAPI_H */
