"""The routines written out in ``coverage.kernels`` (instead of numba's generic ones, which cost seconds
of compile) against numpy's: the stable argsort that orders a cell's clipping, and the bounding box.

Equal keys are the case that matters: neighbours at equal distance are clipped in index order, as
``np.argsort(kind="mergesort")`` did, so cells keep their vertices to the last bit.
"""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from zenswarm.coverage import kernels

FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=64)
#: few distinct values: most keys tie with others (and NaN ties with NaN)
TIED = st.sampled_from([0.0, -0.0, 1.0, 2.5, np.inf, -np.inf, np.nan])


@settings(max_examples=300, deadline=None)
@given(arrays(np.float64, st.integers(0, 80), elements=FLOATS))
def test_stable_argsort_equals_numpy_on_any_floats(keys):
    assert kernels.stable_argsort(keys).tolist() == np.argsort(keys, kind="stable").tolist()


@settings(max_examples=300, deadline=None)
@given(arrays(np.float64, st.integers(0, 80), elements=TIED))
def test_stable_argsort_keeps_index_order_among_ties(keys):
    assert kernels.stable_argsort(keys).tolist() == np.argsort(keys, kind="mergesort").tolist()


def test_stable_argsort_on_random_and_tied_distances_of_every_length():
    rng = np.random.default_rng(7)
    for n in range(0, 300, 7):      # runs that end short of a power of two, and ones that do not
        for keys in (rng.uniform(0, 1, n), rng.integers(0, 4, n).astype(float), np.hypot(*rng.integers(-3, 4, (2, n)))):
            assert kernels.stable_argsort(keys).tolist() == np.argsort(keys, kind="mergesort").tolist()


@settings(max_examples=200, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(1, 30), st.just(2)),
              elements=st.floats(-1e6, 1e6, allow_nan=False)), st.data())
def test_extent_equals_the_bounding_box_of_the_first_rows(pts, data):
    n = data.draw(st.integers(1, len(pts)))
    head = pts[:n]
    want = max(head[:, 0].max() - head[:, 0].min(), head[:, 1].max() - head[:, 1].min())
    assert kernels._extent(pts, n) == want


def test_a_lattice_cell_with_equidistant_neighbours_is_clipped_in_index_order():
    """Eight neighbours at two distances around the centre of a 3 x 3 lattice: the cell is the
    centre square, its edges labelled with the four nearest neighbours in the order numpy sorts them."""
    domain = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 3.0], [0.0, 3.0]])
    nbrs = np.array([[x + 0.5, y + 0.5] for x in range(3) for y in range(3) if (x, y) != (1, 1)])
    verts, labels = np.empty((len(domain) + len(nbrs) + 1, 2)), np.empty(len(domain) + len(nbrs) + 1, np.int64)
    nv, status, _ = kernels.clip_cell(domain, np.array([1.5, 1.5]), nbrs, verts, labels)
    assert (nv, status) == (4, kernels.OK)
    assert sorted(map(tuple, verts[:nv].tolist())) == [(1.0, 1.0), (1.0, 2.0), (2.0, 1.0), (2.0, 2.0)]
    dist = np.hypot(*(nbrs - 1.5).T)
    assert sorted(labels[:nv].tolist()) == sorted(np.argsort(dist, kind="mergesort")[:4].tolist())
