"""The pair loops of mpsph.pairwise written out for two dimensions give the general loops' sums to the bit."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mpsph import pairwise
from mpsph.neighbours import NeighbourSearch


def cloud(seed: int):
    """Pairs of a random 2D cloud within 0.15 (CSR, rij, r), kinds 0/1/2, a pair factor with some zeros."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.0, 1.0, (300, 2))
    indptr, indices, rij, r = NeighbourSearch(0.15, 0.0).pairs(x, 0.15)
    kind = rng.choice(np.array([0, 1, 2], dtype=np.int8), size=len(x), p=[0.6, 0.25, 0.15])
    f = rng.uniform(0.5, 2.0, r.size) / r**2
    f[rng.random(r.size) < 0.05] = 0.0
    return rng, x, indptr, indices, rij, r, kind, f


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), use_min=st.booleans(), wall_rows=st.booleans())
def test_the_2d_pair_loops_are_the_general_ones(seed, use_min, wall_rows):
    rng, x, indptr, indices, rij, r, kind, f = cloud(seed)
    phi = rng.normal(size=(len(x), 2))
    u = rng.normal(size=(len(x), 2))
    np.testing.assert_array_equal(pairwise._gradient_2d(indptr, indices, rij, f, kind, phi, use_min, wall_rows),
                                  pairwise._gradient_nd(indptr, indices, rij, f, kind, phi, use_min, wall_rows))
    np.testing.assert_array_equal(pairwise._divergence_2d(indptr, indices, rij, f, kind, u),
                                  pairwise._divergence_nd(indptr, indices, rij, f, kind, u))
    np.testing.assert_array_equal(pairwise._apply_pairwise_2d(indptr, indices, kind, f, u, wall_rows),
                                  pairwise._apply_pairwise_nd(indptr, indices, kind, f, u, wall_rows))


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), scale=st.floats(0.1, 10.0))
def test_skip_dummy_scales_and_zeroes_dummy_pairs(seed, scale):
    _, _, indptr, indices, _, r, kind, f = cloud(seed)
    rows = np.repeat(np.arange(indptr.size - 1), np.diff(indptr))
    want = np.where((kind[rows] == 2) | (kind[indices] == 2), 0.0, scale * f)
    np.testing.assert_array_equal(pairwise.skip_dummy(indptr, indices, kind, f, scale), want)
