"""Every function of the native C API called with generated arguments, through ctypes: sizes
at and past their edges, null pointers, NaN, infinite and negative values, capacities too
small, indices out of range, unknown metric codes. Each array is allocated at exactly the
size the call declares, so under `make sanitize` (ASan + UBSan) a read or write outside it
is an error; in every build the call must return a documented status and never crash. A
well-formed call must succeed."""
import ctypes

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from helpers import FUZZ_EXAMPLES
from displacement_interpolation.core import _native

LIB = _native.library()
DOUBLE, INT32, INT64 = ctypes.c_double, ctypes.c_int32, ctypes.c_int64
STATUSES = {0, 1, 2, 3, -1, -2, -3}


def ptr(arr, ctype):
    return None if arr is None else arr.ctypes.data_as(ctypes.POINTER(ctype))


@st.composite
def spoiled(draw, rng, count, low=0.0, high=1.0, kind="mass"):
    """An array of `count` values, or None (a null pointer), or with one value spoilt."""
    if draw(st.integers(0, 9)) == 0:
        return None, True
    arr = rng.uniform(low, high, max(count, 0))
    spoil = draw(st.sampled_from([None, None, None, np.nan, np.inf, -np.inf, -1.0]))
    bad = spoil is not None and count > 0 and not (kind == "coord" and spoil == -1.0)
    if spoil is not None and count > 0:
        arr[draw(st.integers(0, count - 1))] = spoil
    return np.ascontiguousarray(arr), bad


@st.composite
def solve_calls(draw):
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    n, m = draw(st.integers(-1, 9)), draw(st.integers(-1, 9))
    metric = draw(st.sampled_from([0, 1, 1, 2, 3, 7, -1]))
    dim = draw(st.sampled_from([1, 2, 3, 0, -2, 5000]))
    nn, mm, dd = max(n, 0), max(m, 0), max(min(dim, 8), 0)
    a, bad_a = draw(spoiled(rng, nn))
    b, bad_b = draw(spoiled(rng, mm))
    if a is not None and b is not None and not (bad_a or bad_b) and a.sum() > 0 and b.sum() > 0 \
            and draw(st.booleans()):
        b = b * (a.sum() / b.sum())  # a balanced problem, often
    x, bad_x = draw(spoiled(rng, nn * dd, -1, 1, "coord"))
    y, bad_y = draw(spoiled(rng, mm * dd, -1, 1, "coord"))
    if metric == 2 and x is not None and y is not None and dd >= 2 and not draw(st.integers(0, 3)) == 0:
        x = np.nan_to_num(x.reshape(nn, dd))
        y = np.nan_to_num(y.reshape(mm, dd))
        x = np.ascontiguousarray((x + 1e-3) / np.linalg.norm(x + 1e-3, axis=1, keepdims=True)).ravel()
        y = np.ascontiguousarray((y + 1e-3) / np.linalg.norm(y + 1e-3, axis=1, keepdims=True)).ravel()
    cost, _ = draw(spoiled(rng, nn * mm, 0, 10, "coord")) if metric == 0 else (None, False)
    periods, _ = draw(spoiled(rng, dd, 0.5, 2.0)) if metric == 3 else (None, False)
    guide, _ = draw(spoiled(rng, mm, -1, 1, "coord")) if draw(st.booleans()) else (None, False)
    # Warm arcs: none; arrays of k arcs (indices and masses at and past their ranges); or a
    # count with no arrays.
    warm_count = draw(st.integers(0, 4))
    warm = (None, None, None)
    if warm_count and draw(st.integers(0, 4)):
        warm = (np.ascontiguousarray(rng.integers(-1, nn + 2, warm_count), np.int32),
                np.ascontiguousarray(rng.integers(-1, mm + 2, warm_count), np.int32),
                np.ascontiguousarray(rng.uniform(-0.1, 1.0, warm_count)))
    declared = draw(st.integers(-1, 1)) + max(nn + mm - 1, 1)
    return dict(n=n, m=m, a=a, b=b, metric=metric, dim=dim, x=x, y=y, cost=cost, periods=periods,
                p=draw(st.sampled_from([1.0, 2.0, 0.5, np.nan, 70.0])),
                max_iterations=draw(st.sampled_from([0, 3, -1])), max_seconds=draw(st.sampled_from([0.0, -1.0, np.nan])),
                threads=draw(st.sampled_from([0, 1, 2, -1])), shortlist=draw(st.sampled_from([0, 2, -3])),
                tolerance=draw(st.sampled_from([0.0, 1e-12, -1.0, np.nan])), guide=guide, warm=warm,
                warm_count=warm_count, capacity=max(declared, 0), null_result=draw(st.integers(0, 19)) == 0,
                null_request=draw(st.integers(0, 29)) == 0)


@settings(max_examples=FUZZ_EXAMPLES)
@given(solve_calls())
def test_di_solve_refuses_what_it_cannot_use(call):
    n, m, cap = max(call["n"], 0), max(call["m"], 0), call["capacity"]
    source, target = np.empty(cap, np.int32), np.empty(cap, np.int32)
    mass, u, v = np.empty(cap), np.empty(n), np.empty(m)
    err = ctypes.create_string_buffer(256)
    warm = call["warm"]
    req = _native._Request(
        call["n"], call["m"], ptr(call["a"], DOUBLE), ptr(call["b"], DOUBLE), call["metric"], call["dim"],
        ptr(call["x"], DOUBLE), ptr(call["y"], DOUBLE), ptr(call["cost"], DOUBLE), ptr(call["periods"], DOUBLE),
        call["p"], call["max_iterations"], call["max_seconds"], call["threads"], call["shortlist"], call["tolerance"],
        ptr(call["guide"], DOUBLE), ptr(warm[0], INT32), ptr(warm[1], INT32), ptr(warm[2], DOUBLE), call["warm_count"])
    res = _native._Result(ptr(source, INT32), ptr(target, INT32), ptr(mass, DOUBLE), cap, ptr(u, DOUBLE),
                          ptr(v, DOUBLE), 0, 0.0, 0, 0, 0, ctypes.cast(err, ctypes.c_char_p), 256)
    # A dimension beyond what x and y hold (5000) must be refused before they are read.
    code = LIB.di_solve(None if call["null_request"] else ctypes.byref(req),
                        None if call["null_result"] else ctypes.byref(res), None)
    assert code in STATUSES
    if code < 0 and not call["null_result"]:
        assert err.value, "an error comes with a message"
    if code == 0:
        k = res.nnz
        assert 0 <= k <= cap and (mass[:k] >= 0).all()


@st.composite
def gauss_calls(draw):
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    kernels, points = draw(st.integers(-1, 30)), draw(st.integers(-1, 60))
    dim = draw(st.sampled_from([1, 2, 3, 9, 0]))
    query_dim = dim if draw(st.integers(0, 3)) else draw(st.sampled_from([1, 2, 3]))
    k, q, d = max(kernels, 0), max(points, 0), max(min(dim, 8), 1)
    centers, _ = draw(spoiled(rng, k * d, -1, 1, "coord"))
    sigma, _ = draw(spoiled(rng, k, 1e-3, 0.5))
    if sigma is not None and draw(st.integers(0, 5)) == 0:
        sigma[...] = draw(st.sampled_from([0.0, 1e-300, 1e300]))
    channels = draw(st.sampled_from([1, 1, 3, 0, 17]))
    weight, _ = draw(spoiled(rng, k * max(min(channels, 16), 1), -1, 1, "coord"))
    query, _ = draw(spoiled(rng, q * d, -1, 1, "coord"))
    if query is not None and q and draw(st.integers(0, 9)) == 0:
        query[0] = draw(st.sampled_from([1e308, -1e308]))
    return dict(kernels=kernels, points=points, dim=dim, query_dim=query_dim, metric=draw(st.sampled_from([1, 2, 0, 9])),
                centers=centers, sigma=sigma, weight=weight, query=query,
                cutoff=draw(st.sampled_from([3.0, 0.0, -1.0, np.nan, 1e9, 100.0])),
                threads=draw(st.sampled_from([0, 1, -2])), channels=channels, null_out=draw(st.integers(0, 9)) == 0)


@settings(max_examples=FUZZ_EXAMPLES)
@given(gauss_calls())
def test_di_gaussian_sum_refuses_what_it_cannot_use(call):
    q = max(call["points"], 0)
    out = np.empty(q * max(min(call["channels"], 16), 1))  # channels beyond 16 (or 0) must be refused unwritten
    err = ctypes.create_string_buffer(256)
    # The arrays hold min(dim, 8) coordinates a point: a dimension of 9, or a query dimension
    # other than dim, must be refused before they are read.
    req = _native._GaussRequest(call["dim"], call["metric"], call["kernels"], call["points"],
                                ptr(call["centers"], DOUBLE), ptr(call["sigma"], DOUBLE), ptr(call["weight"], DOUBLE),
                                ptr(call["query"], DOUBLE), call["query_dim"], call["cutoff"], call["threads"],
                                call["channels"])
    code = LIB.di_gaussian_sum(ctypes.byref(req), None if call["null_out"] else ptr(out, DOUBLE), err, 256)
    assert code in (0, -1, -2, -3)
    if code == 0:
        assert np.isfinite(out).all()


@settings(max_examples=FUZZ_EXAMPLES)
@given(st.integers(0, 2**31 - 1), st.integers(-1, 50), st.sampled_from([1, 2, 3, 0, 5000]), st.integers(-1, 70),
       st.integers(-1, 5), st.booleans(), st.sampled_from([None, np.nan, np.inf]))
def test_di_kd_cells_refuses_what_it_cannot_use(seed, count, dim, rounds, max_cell, null_labels, spoil):
    rng = np.random.default_rng(seed)
    d = max(min(dim, 3), 1)
    pts = rng.random(max(count, 0) * d)
    if spoil is not None and pts.size:
        pts[rng.integers(pts.size)] = spoil
    labels = np.full(max(count, 0), -7, np.int64)
    err = ctypes.create_string_buffer(256)
    # pts holds min(dim, 3) coordinates a point: a dimension of 5000 must be refused unread.
    code = LIB.di_kd_cells(ptr(pts, DOUBLE), count, dim, rounds, max_cell, None if null_labels else ptr(labels, INT64),
                           err, 256)
    assert code in (0, -1, -2, -3)
    if code == 0 and count > 0:
        assert labels.min() >= 0 and labels.max() < max(count, 1)


@settings(max_examples=FUZZ_EXAMPLES)
@given(st.integers(0, 2**31 - 1), st.integers(-1, 20), st.integers(-1, 20), st.integers(-1, 6), st.integers(-3, 1),
       st.sampled_from([None, np.nan, -1.0, np.inf]), st.booleans())
def test_di_north_west_refuses_what_it_cannot_use(seed, na, nb, cells, slack, spoil, null_count):
    rng = np.random.default_rng(seed)
    ka, kb, c = max(na, 0), max(nb, 0), max(cells, 1)
    cell_a = np.ascontiguousarray(rng.integers(-1, c + 1, ka), np.int64)
    cell_b = np.ascontiguousarray(rng.integers(-1, c + 1, kb), np.int64)
    key_a, key_b = rng.random(ka), rng.random(kb)
    mass_a, mass_b = rng.random(ka), rng.random(kb)
    if spoil is not None and ka:
        (mass_a if rng.random() < 0.5 else key_a)[rng.integers(ka)] = spoil
    capacity = max(ka + kb + slack, 0)
    out_a, out_b, out_m = np.empty(capacity, np.int64), np.empty(capacity, np.int64), np.empty(capacity)
    count = ctypes.c_int64(-1)
    err = ctypes.create_string_buffer(256)
    code = LIB.di_north_west(na, ptr(cell_a, INT64), ptr(key_a, DOUBLE), ptr(mass_a, DOUBLE), nb, ptr(cell_b, INT64),
                             ptr(key_b, DOUBLE), ptr(mass_b, DOUBLE), cells, capacity, ptr(out_a, INT64),
                             ptr(out_b, INT64), ptr(out_m, DOUBLE), None if null_count else ctypes.byref(count), err, 256)
    assert code in (0, -1, -2, -3)
    if code == 0:
        assert 0 <= count.value <= capacity and (out_m[:count.value] > 0).all()


@settings(max_examples=FUZZ_EXAMPLES)
@given(st.integers(0, 2**31 - 1), st.integers(-1, 12), st.integers(-1, 12), st.sampled_from([1, 2, 3, 0, -1, 65]),
       st.integers(-1, 30), st.sampled_from([0, 1, 2, -1, 2000]),
       st.sampled_from([None, "density", "points", "mass", "sum_x", "sum_y", "energy"]),
       st.sampled_from([None, np.nan, np.inf, -1.0, 1e13]))
def test_di_lloyd_sums_refuses_what_it_cannot_use(seed, height, width, supersample, count, threads, null, spoil):
    rng = np.random.default_rng(seed)
    h, w, n = max(height, 0), max(width, 0), max(count, 0)
    arrays = {"density": rng.random(h * w), "points": rng.uniform(-2, 14, 2 * n),
              "mass": np.full(n, -7.0), "sum_x": np.full(n, -7.0), "sum_y": np.full(n, -7.0), "energy": np.full(1, -7.0)}
    target = arrays["density" if rng.random() < 0.5 else "points"]
    if spoil is not None and target.size:
        target[rng.integers(target.size)] = spoil
    if null is not None:
        arrays[null] = None
    err = ctypes.create_string_buffer(256)
    code = LIB.di_lloyd_sums(ptr(arrays["density"], DOUBLE), height, width, supersample, ptr(arrays["points"], DOUBLE),
                             count, threads, ptr(arrays["mass"], DOUBLE), ptr(arrays["sum_x"], DOUBLE),
                             ptr(arrays["sum_y"], DOUBLE), ptr(arrays["energy"], DOUBLE), err, 256)
    assert code in (0, -1, -2, -3)
    if code == 0:  # every sample's density is owned by one point
        total = arrays["density"].sum() * supersample ** 2
        assert arrays["mass"].sum() == pytest.approx(total) and arrays["energy"][0] >= 0
        assert np.isfinite(arrays["sum_x"]).all() and np.isfinite(arrays["sum_y"]).all()
    else:
        assert err.value, "a refusal names its reason"


def test_control_accessors_accept_a_null_control():
    assert LIB.di_control_iterations(None) == 0
    assert LIB.di_control_rounds(None) == 0
    assert LIB.di_control_violations(None) == -1
    assert LIB.di_control_phase(None) == 0
    LIB.di_control_cancel(None)
    LIB.di_control_free(None)


def test_a_well_formed_call_still_solves():
    rng = np.random.default_rng(0)
    n, m = 30, 40
    x, y = rng.random((n, 2)), rng.random((m, 2))
    a, b = np.full(n, 1 / n), np.full(m, 1 / m)
    cap = n + m - 1
    source, target, mass, u, v = np.empty(cap, np.int32), np.empty(cap, np.int32), np.empty(cap), np.empty(n), np.empty(m)
    err = ctypes.create_string_buffer(256)
    req = _native._Request(n, m, ptr(a, DOUBLE), ptr(b, DOUBLE), 1, 2, ptr(x, DOUBLE), ptr(y, DOUBLE), None, None, 2.0,
                           0, 0.0, 1, 0, 0.0, None, None, None, None, 0)
    res = _native._Result(ptr(source, INT32), ptr(target, INT32), ptr(mass, DOUBLE), cap, ptr(u, DOUBLE),
                          ptr(v, DOUBLE), 0, 0.0, 0, 0, 0, ctypes.cast(err, ctypes.c_char_p), 256)
    assert LIB.di_solve(ctypes.byref(req), ctypes.byref(res), None) == 0
    k = res.nnz
    assert abs(mass[:k].sum() - 1.0) < 1e-12
    res.capacity = cap - 1
    assert LIB.di_solve(ctypes.byref(req), ctypes.byref(res), None) == -1
    assert b"smaller than n + m - 1" in err.value
