"""The benchmark's own certificate check (bench/transport.py) fails on a broken result, so
a broken solver cannot publish a speed figure."""
import copy
import os
import sys

import numpy as np

from helpers import ROOT
from displacement_interpolation.core import transport as tr

sys.path.insert(0, os.path.join(ROOT, "bench"))
import transport as bench_transport  # noqa: E402


def test_bench_certificate_passes_a_good_result_and_fails_broken_ones(rng):
    n = 600
    for kind in ("uniform 2D", "sphere"):
        x, y, a, b = bench_transport.problem(kind, n, rng)
        res = bench_transport.run_ours(kind, x, y, a, b, threads=1)
        worst, failures = bench_transport.certify(kind, res, x, y, a, b)
        assert failures == [] and worst > -1e-12
        broken = copy.deepcopy(res)
        broken.v = broken.v + 0.01 * np.abs(broken.v).max()  # duals no longer feasible
        assert any("dual infeasible" in f or "duality gap" in f for f in bench_transport.certify(kind, broken, x, y, a, b)[1])
        moved = copy.deepcopy(res)
        moved.target = np.roll(moved.target, 1)  # another plan with the same masses
        assert any("slackness" in f or "cost" in f for f in bench_transport.certify(kind, moved, x, y, a, b)[1])
        cheat = copy.deepcopy(res)
        cheat.cost *= 0.9  # a reported cost that is not the plan's
        assert any("reported cost" in f for f in bench_transport.certify(kind, cheat, x, y, a, b)[1])
    assert isinstance(res, tr.TransportResult)
