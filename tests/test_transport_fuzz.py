"""Property-based fuzzing of the native solver against POT and the certificate."""
import numpy as np
import ot
from hypothesis import given, settings, strategies as st

from helpers import FUZZ_EXAMPLES, certified
from displacement_interpolation.core import transport as tr


@st.composite
def problems(draw):
    n = draw(st.integers(1, 12))
    m = draw(st.integers(1, 12))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    a = rng.integers(0, 4, n).astype(float)
    b = rng.integers(0, 4, m).astype(float)
    a[rng.integers(n)] += 1
    b[rng.integers(m)] += 1
    a /= a.sum()
    b /= b.sum()
    exponent = draw(st.sampled_from([0, 3, 100, 300]))  # up to costs of 1e-300 .. 1e300
    C = rng.integers(0, 5, (n, m)).astype(float) * 10.0 ** rng.uniform(-exponent, exponent, (n, m))
    return a, b, C


@settings(max_examples=FUZZ_EXAMPLES)
@given(problems())
def test_fuzz_against_pot(problem):
    a, b, C = problem
    res = tr.solve(a, b, cost=C)
    certified(res, a, b, cost=C)
    # POT's absolute float tolerances break down on tiny or huge costs (it returned 0.75 * c
    # where 0.5 * c is optimal on a 2x2 case with c ~ 1e-37); there the certificate decides.
    if 1e-3 <= np.abs(C).max() <= 1e6:
        assert abs(res.cost - ot.emd2(a, b, C, numItermax=10**7)) <= 1e-9 * max(np.abs(C).max(), 1e-300)
