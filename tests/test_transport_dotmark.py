"""DOTmark-style problems (bench/dotmark.py: grey images on a grid, masses = intensities,
squared Euclidean cost): every class against POT at 32^2 and 64^2, and certificates over all
pairs (every plan entry's slackness, the cost recomputed from the plan) on the classes with
zero bins and on random masses at 20k."""
import os
import sys

import numpy as np
import ot
import pytest

from helpers import ROOT, certified, random_masses
from displacement_interpolation.core import transport as tr

sys.path.insert(0, os.path.join(ROOT, "bench"))
import dotmark  # noqa: E402


@pytest.mark.parametrize("kind", dotmark.CLASSES)
def test_dotmark_classes_match_pot(kind):
    pts, a, b = dotmark.problem(kind, 32)
    res = tr.solve(a, b, pts, pts)
    pot = ot.emd2(a, b, ot.dist(pts, pts), numItermax=10**9)
    assert abs(res.cost - pot) <= 1e-9 * pot, (kind, res.cost, pot)


@pytest.mark.parametrize("kind", dotmark.CLASSES)
def test_dotmark_classes_certified_at_64(kind):
    # 4096 bins a side, where POT's dense solve is most of a minute per class: the
    # certificate over all pairs is the oracle here (POT checks the 32^2 pairs above, and
    # bench/dotmark.py races it at 64^2).
    pts, a, b = dotmark.problem(kind, 64)
    res = tr.solve(a, b, pts, pts)
    on = min(np.count_nonzero(a), np.count_nonzero(b))
    assert res.warm_started == (on >= tr.MULTISCALE_MIN)  # the multiscale start where enough bins carry mass
    certified(res, a, b, pts, pts)


def test_shapes_have_many_zero_bins_and_certify():
    pts, a, b = dotmark.problem("Shapes", 64)
    assert (a == 0).mean() > 0.5 and (b == 0).mean() > 0.5
    res = tr.solve(a, b, pts, pts)
    certified(res, a, b, pts, pts)


def eight_bit(img):
    """As DOTmark stores its images: 0-255 grey levels (many equal masses, zeros where dark),
    with a black border (whole rows and columns of zero bins)."""
    side = int(round(np.sqrt(img.size)))
    q = np.round(255 * img / img.max()).reshape(side, side)
    q[:6], q[:, :6] = 0, 0
    return (q / q.sum()).ravel()


@pytest.mark.parametrize("kind", ["WhiteNoise", "CauchyDensity", "Shapes", "GRFrough"])
def test_eight_bit_pairs_certified_at_96(kind):
    """The 512^2 instances' traits at 96^2: 8-bit masses (thousands of exact ties in mass on
    top of the lattice's ties in cost), zero bins and empty rows, and the multiscale start
    five levels deep; the plan and duals certified over all 85 million pairs."""
    pts, a, b = dotmark.problem(kind, 96)
    a, b = eight_bit(a), eight_bit(b)
    assert np.unique(a).size <= 256 and (a == 0).sum() >= 96 * 6 * 2 - 36
    res = tr.solve(a, b, pts, pts)
    assert res.warm_started
    certified(res, a, b, pts, pts)


def test_20k_random_masses_certified(rng):
    n = 20000
    x, y, a, b = random_masses(rng, n, n, 0.01)
    res = tr.solve(a, b, x, y)
    assert res.warm_started
    certified(res, a, b, x, y)


@pytest.mark.parametrize("seed", [1, 2])
def test_long_tails_certified(seed):
    # CauchyDensity pairs whose solves end in a dozen or more light passes, each skipping
    # the k-d nodes that moved with the source since the last one: the last of them is the
    # certificate, so the duals must hold over all 128^4 pairs to far below the solver's
    # pricing noise, not only to the 1e-9 of the other checks.
    pts, a, b = dotmark.problem("CauchyDensity", 128, seed)
    res = tr.solve(a, b, pts, pts)
    assert res.rounds >= 8
    certified(res, a, b, pts, pts, rtol=1e-12)


@pytest.mark.parametrize("metric", ["torus", "sphere", "euclidean"])
def test_late_passes_on_every_geometry_certified(metric):
    # A CauchyDensity pair on the torus, the sphere and under |x - y|: solves that end in
    # several light passes, where the arcs of the sources that have not moved are found
    # from the targets whose potentials fell (a search over the sources' tree with the
    # cost's own bounds). Its last pass is the certificate: it must hold over all pairs.
    pts, a, b = dotmark.problem("CauchyDensity", 48, 1)
    pts = pts / pts.max()
    kw = {"metric": metric}
    if metric == "torus":
        kw["periods"] = np.array([1.0, 1.0])
    elif metric == "sphere":
        theta, phi = 0.05 + 0.9 * np.pi * pts[:, 0], 2 * np.pi * pts[:, 1]
        pts = np.c_[np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)]
    else:
        kw["p"] = 1.0
    res = tr.solve(a, b, pts, pts, **kw)
    assert res.rounds >= 3  # two light passes at least (how many depends on the pivots' path)
    certified(res, a, b, pts, pts, rtol=1e-12, **kw)
    pot = ot.emd2(a, b, tr.cost_matrix(pts, pts, **kw), numItermax=10**9)
    assert abs(res.cost - pot) <= 1e-9 * pot
