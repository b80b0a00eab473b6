"""ctypes binding of the native transport solver (no Python C API, so any Python 3 works).

Callers hand validated, C-contiguous arrays; every native status is turned into the
library's errors in one place (:func:`raise_for_status`)."""
import ctypes
import threading

import numpy as np

from .errors import (InputError, NativeError, NativeUnavailable, ResourceError, SolverCancelled,
                     SolverLimitReached)

_c_double_p = ctypes.POINTER(ctypes.c_double)
_c_int32_p = ctypes.POINTER(ctypes.c_int32)
_c_int64_p = ctypes.POINTER(ctypes.c_int64)

ABI_VERSION = 10
METRIC_CODES = {"dense": 0, "euclidean": 1, "sphere": 2, "torus": 3}
STATUS_NAMES = {0: "optimal", 1: "iteration_limit", 2: "time_limit", 3: "cancelled",
                -1: "input_error", -2: "out_of_memory", -3: "internal_error"}
PHASE_NAMES = {0: "setup", 1: "shortlist", 2: "pivoting", 3: "full pricing", 4: "done"}
# How often the caller's thread looks at a running solve (cancel, deadline, progress).
POLL_SECONDS = 0.05


class _Request(ctypes.Structure):
    _fields_ = [
        ("n", ctypes.c_int32), ("m", ctypes.c_int32),
        ("a", _c_double_p), ("b", _c_double_p),
        ("metric", ctypes.c_int32), ("dim", ctypes.c_int32),
        ("x", _c_double_p), ("y", _c_double_p),
        ("cost", _c_double_p), ("periods", _c_double_p),
        ("p", ctypes.c_double),
        ("max_iterations", ctypes.c_int64), ("max_seconds", ctypes.c_double),
        ("threads", ctypes.c_int32), ("shortlist", ctypes.c_int32),
        ("tolerance", ctypes.c_double),
        ("guide", _c_double_p),
        ("warm_source", _c_int32_p), ("warm_target", _c_int32_p), ("warm_mass", _c_double_p),
        ("warm_count", ctypes.c_int64),
    ]


class _GaussRequest(ctypes.Structure):
    _fields_ = [
        ("dim", ctypes.c_int32), ("metric", ctypes.c_int32),
        ("kernels", ctypes.c_int64), ("points", ctypes.c_int64),
        ("centers", _c_double_p), ("sigma", _c_double_p), ("weight", _c_double_p), ("query", _c_double_p),
        ("query_dim", ctypes.c_int32), ("cutoff", ctypes.c_double), ("threads", ctypes.c_int32),
        ("channels", ctypes.c_int32),
    ]


class _Result(ctypes.Structure):
    _fields_ = [
        ("source", _c_int32_p), ("target", _c_int32_p), ("mass", _c_double_p), ("capacity", ctypes.c_int64),
        ("u", _c_double_p), ("v", _c_double_p),
        ("nnz", ctypes.c_int64), ("cost", ctypes.c_double),
        ("iterations", ctypes.c_int64), ("rounds", ctypes.c_int64), ("warm_started", ctypes.c_int32),
        ("error", ctypes.c_char_p), ("error_size", ctypes.c_int32),
    ]


_lib = None
_lib_lock = threading.Lock()


def library():
    """Load the shared library once; raise NativeUnavailable with the reason otherwise."""
    global _lib
    with _lib_lock:
        if _lib is not None:
            return _lib
        try:
            import displacement_interpolation_native as pkg
        except ImportError as exc:
            raise NativeUnavailable(
                "the native solver package 'displacement_interpolation_native' is not installed "
                "(build it with 'make native')") from exc
        try:
            path = pkg.library_path()
        except OSError as exc:
            raise NativeUnavailable(str(exc)) from exc
        _lib = load_library(path)
        return _lib


def use_library(path):
    """Make the native library at ``path`` the one every later call uses (bench/native_ab.py
    times two builds in one process); the path must hold a build of this ABI."""
    global _lib
    lib = load_library(path)
    with _lib_lock:
        _lib = lib


def load_library(path):
    """The shared library at ``path`` with its functions' signatures set; NativeUnavailable
    when it cannot be loaded or has another ABI."""
    try:
        lib = ctypes.CDLL(path)
    except OSError as exc:
        raise NativeUnavailable(f"cannot load the native solver {path}: {exc}") from exc
    lib.di_abi_version.restype = ctypes.c_int32
    if lib.di_abi_version() != ABI_VERSION:
        raise NativeUnavailable(
            f"native solver {path} has ABI {lib.di_abi_version()}, expected {ABI_VERSION} (rebuild it with 'make native')")
    lib.di_control_new.restype = ctypes.c_void_p
    for name in ("di_control_free", "di_control_cancel"):
        getattr(lib, name).argtypes = [ctypes.c_void_p]
        getattr(lib, name).restype = None
    for name in ("di_control_iterations", "di_control_rounds", "di_control_violations"):
        getattr(lib, name).argtypes = [ctypes.c_void_p]
        getattr(lib, name).restype = ctypes.c_int64
    lib.di_control_phase.argtypes = [ctypes.c_void_p]
    lib.di_control_phase.restype = ctypes.c_int32
    lib.di_solve.argtypes = [ctypes.POINTER(_Request), ctypes.POINTER(_Result), ctypes.c_void_p]
    lib.di_solve.restype = ctypes.c_int32
    lib.di_gaussian_sum.argtypes = [ctypes.POINTER(_GaussRequest), _c_double_p, ctypes.c_char_p, ctypes.c_int32]
    lib.di_gaussian_sum.restype = ctypes.c_int32
    lib.di_kd_cells.argtypes = [_c_double_p, ctypes.c_int64, ctypes.c_int32, ctypes.c_int32, ctypes.c_int64, _c_int64_p,
                                ctypes.c_char_p, ctypes.c_int32]
    lib.di_kd_cells.restype = ctypes.c_int32
    lib.di_north_west.argtypes = [ctypes.c_int64, _c_int64_p, _c_double_p, _c_double_p, ctypes.c_int64, _c_int64_p,
                                  _c_double_p, _c_double_p, ctypes.c_int64, ctypes.c_int64, _c_int64_p, _c_int64_p,
                                  _c_double_p, _c_int64_p, ctypes.c_char_p, ctypes.c_int32]
    lib.di_north_west.restype = ctypes.c_int32
    lib.di_lloyd_sums.argtypes = [_c_double_p, ctypes.c_int64, ctypes.c_int64, ctypes.c_int32, _c_double_p,
                                  ctypes.c_int64, ctypes.c_int32, _c_double_p, _c_double_p, _c_double_p,
                                  _c_double_p, ctypes.c_char_p, ctypes.c_int32]
    lib.di_lloyd_sums.restype = ctypes.c_int32
    return lib


def _ptr(arr, ctype):
    return None if arr is None else arr.ctypes.data_as(ctypes.POINTER(ctype))


def raise_for_status(code, message, what, input_error=InputError):
    """The one mapping from a native status to the library's errors (0 returns)."""
    name = STATUS_NAMES.get(code, "internal_error")
    if name == "optimal":
        return
    if name == "input_error":  # the binding validates first: what is left is the C API's own check
        raise input_error(f"{what}: {message}")
    if name == "out_of_memory":
        raise ResourceError(f"{what}: the native library ran out of memory")
    if name == "cancelled":
        raise SolverCancelled(f"{what} was cancelled{message}")
    if name in ("iteration_limit", "time_limit"):
        raise SolverLimitReached(f"{what} stopped on its {name.replace('_', ' ')}{message} before reaching the optimum")
    raise NativeError(f"internal error in the native solver ({what}): {message or 'no message'}")


class Control:
    """Cancel flag and progress counters shared with a running native solve."""

    def __init__(self):
        self._lib = library()
        self._handle = self._lib.di_control_new()
        if not self._handle:
            raise ResourceError("cannot allocate the native solver's control block")

    def cancel(self):
        self._lib.di_control_cancel(self._handle)

    def progress(self):
        return {
            "iterations": int(self._lib.di_control_iterations(self._handle)),
            "rounds": int(self._lib.di_control_rounds(self._handle)),
            "violations": int(self._lib.di_control_violations(self._handle)),
            "phase": PHASE_NAMES.get(int(self._lib.di_control_phase(self._handle)), "unknown"),
        }

    def __del__(self):
        handle, self._handle = getattr(self, "_handle", None), None
        if handle:
            self._lib.di_control_free(handle)


def solve(a, b, metric, x, y, cost, periods, p, threads, shortlist, tolerance, budget, guide=None, warm=None,
          input_error=InputError):
    """One native solve on validated, C-contiguous float64 arrays, run in a worker thread
    while this one polls the budget (cancel, deadline, progress). Whatever ends the wait (the
    result, a raising progress callback, Ctrl-C), the solve is cancelled and joined before
    this returns: no solver thread outlives its caller. Returns a dict of the result;
    raises through :func:`raise_for_status`."""
    lib = library()
    n, m = a.shape[0], b.shape[0]
    cap = max(n + m - 1, 1)
    source = np.empty(cap, np.int32)
    target = np.empty(cap, np.int32)
    mass = np.empty(cap, np.float64)
    u = np.empty(n, np.float64)
    v = np.empty(m, np.float64)
    err = ctypes.create_string_buffer(512)
    dim = 0 if x is None else x.shape[1]
    ws, wt, wm = (None, None, None) if warm is None else (
        np.ascontiguousarray(warm[0], np.int32), np.ascontiguousarray(warm[1], np.int32),
        np.ascontiguousarray(warm[2], np.float64))
    left = budget.remaining()
    req = _Request(
        n, m, _ptr(a, ctypes.c_double), _ptr(b, ctypes.c_double), METRIC_CODES[metric], dim,
        _ptr(x, ctypes.c_double), _ptr(y, ctypes.c_double), _ptr(cost, ctypes.c_double),
        _ptr(periods, ctypes.c_double), float(p), int(budget.iterations_left or 0),
        0.0 if left is None else max(left, 1e-3), int(threads), int(shortlist), float(tolerance),
        _ptr(guide, ctypes.c_double), _ptr(ws, ctypes.c_int32), _ptr(wt, ctypes.c_int32), _ptr(wm, ctypes.c_double),
        0 if ws is None else len(ws))
    res = _Result(_ptr(source, ctypes.c_int32), _ptr(target, ctypes.c_int32), _ptr(mass, ctypes.c_double), cap,
                  _ptr(u, ctypes.c_double), _ptr(v, ctypes.c_double), 0, 0.0, 0, 0, 0,
                  ctypes.cast(err, ctypes.c_char_p), len(err))
    control = Control()
    outcome = {}
    done = threading.Event()
    keep = (a, b, x, y, cost, periods, guide, ws, wt, wm)  # alive until the solve has returned

    def work():
        try:
            outcome["code"] = lib.di_solve(ctypes.byref(req), ctypes.byref(res), control._handle)
        finally:
            done.set()

    # The wait is on an Event, not on Thread.join: a Ctrl-C that interrupts join can leave
    # the thread reported as ended while it runs on (Python 3.11), and then no cancel is sent.
    worker = threading.Thread(target=work, name="di-transport", daemon=True)
    worker.start()
    stopped_by = None

    def report():
        info = control.progress()
        budget.report("transport", None, f"{info['phase']}: {info['iterations']} pivots, {info['rounds']} pricing rounds")

    try:
        reported = False
        while not done.wait(POLL_SECONDS):
            if budget.cancelled():
                control.cancel()
            elif budget.deadline is not None and budget.remaining() <= 0:
                stopped_by = "time_limit"
                control.cancel()
            if budget.progress is not None:
                report()
                reported = True
        # A solve shorter than one poll still reports once, when it is done.
        if budget.progress is not None and not reported:
            report()
    finally:
        if not done.is_set():
            control.cancel()
            while True:
                try:
                    if done.wait(POLL_SECONDS):
                        break
                except KeyboardInterrupt:  # a second Ctrl-C: keep waiting, the solve is stopping
                    control.cancel()
        worker.join()  # the solve has returned: the thread ends at once
    del keep
    code = outcome.get("code", -3)
    if stopped_by == "time_limit" and STATUS_NAMES.get(code) == "cancelled":
        code = 2
    if budget.iterations_left is not None:
        budget.iterations_left = max(budget.iterations_left - int(res.iterations), 0)
    detail = f" after {int(res.iterations)} pivots" if code in (1, 2, 3) else ""
    raise_for_status(code, detail if code in (1, 2, 3) else err.value.decode("utf-8", "replace"), "transport solve",
                     input_error)
    k = int(res.nnz)
    return {
        "source": source[:k].astype(np.intp), "target": target[:k].astype(np.intp), "mass": mass[:k].copy(),
        "u": u, "v": v, "cost": float(res.cost),
        "iterations": int(res.iterations), "rounds": int(res.rounds), "warm_started": bool(res.warm_started),
    }


def gaussian_sum(centers, sigma, weight, query, cutoff, metric, threads=0):
    """sum_i weight_i exp(-d(c_i, q)^2 / 2 sigma_i^2) over d <= cutoff sigma_i at every query
    point (metric 'euclidean' or 'sphere'). ``weight``: (kernels,), or (kernels, C) for C
    channels at once (then the result is (points, C)). The arrays' own shapes are what the
    library is told, so it refuses any mismatch."""
    lib = library()
    centers, query = np.ascontiguousarray(centers, np.float64), np.ascontiguousarray(query, np.float64)
    sigma, weight = np.ascontiguousarray(sigma, np.float64), np.ascontiguousarray(weight, np.float64)
    channels = 1 if weight.ndim == 1 else weight.shape[1]
    if centers.ndim != 2 or query.ndim != 2 or sigma.shape != (centers.shape[0],) or \
            weight.shape[0] != sigma.shape[0] or weight.ndim not in (1, 2):
        raise InputError(f"gaussian sum: centres {centers.shape}, widths {sigma.shape}, weights {weight.shape} "
                         f"and queries {query.shape} do not fit together")
    out = np.empty((query.shape[0], channels), np.float64)
    err = ctypes.create_string_buffer(512)
    req = _GaussRequest(centers.shape[1], METRIC_CODES[metric], centers.shape[0], query.shape[0],
                        _ptr(centers, ctypes.c_double), _ptr(sigma, ctypes.c_double), _ptr(weight, ctypes.c_double),
                        _ptr(query, ctypes.c_double), query.shape[1], float(cutoff), int(threads), channels)
    code = lib.di_gaussian_sum(ctypes.byref(req), _ptr(out, ctypes.c_double), err, len(err))
    raise_for_status(code, err.value.decode("utf-8", "replace"), "gaussian sum")
    return out[:, 0] if weight.ndim == 1 else out


def kd_cells(points, rounds, max_cell):
    """Cell labels (int64, one per point) of `rounds` median splits along the widest extent
    of every cell of more than `max_cell` points (see di_kd_cells), for (count, dim) float64
    points."""
    lib = library()
    points = np.ascontiguousarray(points, np.float64)
    labels = np.empty(points.shape[0], np.int64)
    err = ctypes.create_string_buffer(512)
    code = lib.di_kd_cells(_ptr(points, ctypes.c_double), points.shape[0], points.shape[1], int(rounds),
                           int(max_cell), _ptr(labels, ctypes.c_int64), err, len(err))
    raise_for_status(code, err.value.decode("utf-8", "replace"), "k-d cells")
    return labels


def north_west(cell_a, key_a, mass_a, cell_b, key_b, mass_b, cells):
    """The north-west corner rule in every cell at once (see di_north_west): pieces
    (index into A, index into B, mass) as three arrays."""
    lib = library()
    i64 = ctypes.c_int64
    ca, cb = np.ascontiguousarray(cell_a, np.int64), np.ascontiguousarray(cell_b, np.int64)
    ka, kb = np.ascontiguousarray(key_a, np.float64), np.ascontiguousarray(key_b, np.float64)
    ma, mb = np.ascontiguousarray(mass_a, np.float64), np.ascontiguousarray(mass_b, np.float64)
    if not (ca.shape == ka.shape == ma.shape and cb.shape == kb.shape == mb.shape and ca.ndim == cb.ndim == 1):
        raise InputError("north-west rule: each list's cells, keys and masses must be 1-D and of one length")
    cap = ca.shape[0] + cb.shape[0]
    out_a, out_b, out_m = np.empty(cap, np.int64), np.empty(cap, np.int64), np.empty(cap, np.float64)
    count = ctypes.c_int64(0)
    err = ctypes.create_string_buffer(512)
    code = lib.di_north_west(ca.shape[0], _ptr(ca, i64), _ptr(ka, ctypes.c_double), _ptr(ma, ctypes.c_double),
                             cb.shape[0], _ptr(cb, i64), _ptr(kb, ctypes.c_double), _ptr(mb, ctypes.c_double),
                             int(cells), cap, _ptr(out_a, i64), _ptr(out_b, i64), _ptr(out_m, ctypes.c_double),
                             ctypes.byref(count), err, len(err))
    raise_for_status(code, err.value.decode("utf-8", "replace"), "north-west rule")
    k = count.value
    return out_a[:k], out_b[:k], out_m[:k]


def lloyd_sums(density, supersample, points, threads=0):
    """One Lloyd step (see di_lloyd_sums): every sample of the (H, W) float64 density goes to
    its nearest of the (n, 2) points; returns per point the mass it owns and its weighted
    sums of x and y, and the Lloyd energy."""
    lib = library()
    density = np.ascontiguousarray(density, np.float64)
    points = np.ascontiguousarray(points, np.float64)
    if density.ndim != 2 or points.ndim != 2 or points.shape[1] != 2:
        raise InputError(f"Lloyd step: density {density.shape} must be 2-D and points {points.shape} (n, 2)")
    n = points.shape[0]
    mass, sx, sy = np.empty(n), np.empty(n), np.empty(n)
    energy = ctypes.c_double(0.0)
    err = ctypes.create_string_buffer(512)
    code = lib.di_lloyd_sums(_ptr(density, ctypes.c_double), density.shape[0], density.shape[1], int(supersample),
                             _ptr(points, ctypes.c_double), n, int(threads), _ptr(mass, ctypes.c_double),
                             _ptr(sx, ctypes.c_double), _ptr(sy, ctypes.c_double), ctypes.byref(energy), err, len(err))
    raise_for_status(code, err.value.decode("utf-8", "replace"), "Lloyd step")
    return mass, sx, sy, float(energy.value)
