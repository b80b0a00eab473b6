// Test driver for the shipped solver library through its C API alone (capi.h), loaded at
// run time exactly as the binding loads it. Cross-compiled for Windows and run under wine
// by tests/test_native_platforms.py; it builds for the host too.
//
//   c_api_driver <library> <problems.txt>
//
// problems.txt: a count, then per problem "metric n m dim p" and the numbers of a, b and
// either x, y (point metrics) or the n*m cost matrix (metric 0). Prints one line per
// problem, "status cost nnz", then "cancelled <status>" and "invalid <status> <message>".
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "../src/capi.h"

#if defined(_WIN32)
#include <windows.h>
static void* open_library(const char* path) { return (void*)LoadLibraryA(path); }
static void* symbol(void* lib, const char* name) { return (void*)GetProcAddress((HMODULE)lib, name); }
#else
#include <dlfcn.h>
static void* open_library(const char* path) { return dlopen(path, RTLD_NOW); }
static void* symbol(void* lib, const char* name) { return dlsym(lib, name); }
#endif

typedef int32_t (*abi_fn)(void);
typedef void* (*new_fn)(void);
typedef void (*control_fn)(void*);
typedef int32_t (*solve_fn)(const di_request*, di_result*, void*);

struct Api {
  abi_fn abi;
  new_fn control_new;
  control_fn control_free, control_cancel;
  solve_fn solve;
};

static int32_t run(const Api& api, di_request& rq, double* cost, int64_t* nnz, bool cancel, char* err, int err_size) {
  const int cap = rq.n + rq.m > 1 ? rq.n + rq.m - 1 : 1;
  std::vector<int32_t> src(cap), tgt(cap);
  std::vector<double> mass(cap), u(rq.n > 0 ? rq.n : 1), v(rq.m > 0 ? rq.m : 1);
  di_result out = {src.data(), tgt.data(), mass.data(), cap, u.data(), v.data(), 0, 0.0, 0, 0, 0, err, err_size};
  void* control = api.control_new();
  if (cancel) api.control_cancel(control);
  const int32_t status = api.solve(&rq, &out, control);
  api.control_free(control);
  *cost = out.cost;
  *nnz = out.nnz;
  return status;
}

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: %s library problems.txt\n", argv[0]);
    return 2;
  }
  void* lib = open_library(argv[1]);
  if (!lib) {
    std::fprintf(stderr, "cannot load %s\n", argv[1]);
    return 3;
  }
  Api api = {(abi_fn)symbol(lib, "di_abi_version"), (new_fn)symbol(lib, "di_control_new"),
             (control_fn)symbol(lib, "di_control_free"), (control_fn)symbol(lib, "di_control_cancel"),
             (solve_fn)symbol(lib, "di_solve")};
  if (!api.abi || !api.control_new || !api.control_free || !api.control_cancel || !api.solve) {
    std::fprintf(stderr, "missing C API symbols\n");
    return 4;
  }
  std::printf("abi %d\n", api.abi());
  FILE* in = std::fopen(argv[2], "r");
  if (!in) return 5;
  int count = 0;
  if (std::fscanf(in, "%d", &count) != 1) return 6;
  std::vector<double> keep_x, keep_y;
  di_request last = {};
  for (int k = 0; k < count; ++k) {
    int metric, n, m, dim;
    double p;
    if (std::fscanf(in, "%d %d %d %d %lf", &metric, &n, &m, &dim, &p) != 5) return 7;
    std::vector<double> a(n), b(m), x, y, c;
    for (double& w : a) std::fscanf(in, "%lf", &w);
    for (double& w : b) std::fscanf(in, "%lf", &w);
    if (metric == DI_DENSE) {
      c.resize((size_t)n * m);
      for (double& w : c) std::fscanf(in, "%lf", &w);
    } else {
      x.resize((size_t)n * dim);
      y.resize((size_t)m * dim);
      for (double& w : x) std::fscanf(in, "%lf", &w);
      for (double& w : y) std::fscanf(in, "%lf", &w);
    }
    di_request rq = {n, m, a.data(), b.data(), metric, dim, x.empty() ? nullptr : x.data(),
                     y.empty() ? nullptr : y.data(), c.empty() ? nullptr : c.data(), nullptr, p,
                     0, 0.0, 0, 0, 0.0, nullptr, nullptr, nullptr, nullptr, 0};
    double cost = 0.0;
    int64_t nnz = 0;
    char err[256] = {0};
    const int32_t status = run(api, rq, &cost, &nnz, false, err, sizeof err);
    std::printf("%d %.17g %lld\n", status, cost, (long long)nnz);
    if (k == count - 1 && metric != DI_DENSE) {
      // A cancelled solve on the last problem, and an invalid request.
      const int32_t cancelled = run(api, rq, &cost, &nnz, true, err, sizeof err);
      std::printf("cancelled %d\n", cancelled);
      di_request bad = rq;
      bad.n = 0;
      const int32_t invalid = run(api, bad, &cost, &nnz, false, err, sizeof err);
      std::printf("invalid %d %s\n", invalid, err);
    }
  }
  std::fclose(in);
  return 0;
}
