"""The single-shape fast paths compute the same values, bit for bit, as the general code.

One shape of 50 points spends most of its time in numpy's per-call overhead, so a few steps
take another route for it: the root of the B-spline criterion's slope in Python floats, the
windows of the robust frames from one cached take instead of a strided copy. Each must give
exactly the general route's numbers (the estimates do not move); these tests compare them on
seeded data, including the special values the float path has to treat as numpy does.
"""

import numpy as np
import pytest

from rodload._bspline import _divide, _root, _root_one
from rodload._frames import _robust_frames


def test_float_division_as_numpy_divides():
    values = [0.0, -0.0, 1.5, -2.0, np.inf, -np.inf, np.nan, 1e-300, 1e300]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for x in values:
            for y in values:
                want = np.float64(x) / np.float64(y)
                got = _divide(x, y)
                assert (np.isnan(want) and np.isnan(got)) or (got == want and np.signbit(got)
                                                             == np.signbit(want)), (x, y)


def test_root_of_one_shape_equals_the_vectorised_root():
    # an increasing slope with the shape of the criterion's (f, f') in ln(lambda); the
    # vectorised `_root` on 40 brackets against `_root_one` on each
    rng = np.random.default_rng(3)
    c = rng.uniform(-2, 2, 40)

    def slope(x):
        return np.sinh(x - c[:len(x)]) + 0.1 * (x - c[:len(x)]) ** 3, \
            np.cosh(x - c[:len(x)]) + 0.3 * (x - c[:len(x)]) ** 2

    a = c - rng.uniform(0.05, 1.0, 40)
    b = c + rng.uniform(0.05, 1.0, 40)
    fa, da = slope(a)
    fb, db = slope(b)
    whole = _root(slope, a, b, fa, fb, da, db)
    for i in range(40):
        def one(x, i=i):
            return tuple(v for v in (np.sinh(x - c[i]) + 0.1 * (x - c[i]) ** 3,
                                     np.cosh(x - c[i]) + 0.3 * (x - c[i]) ** 2))

        got = _root_one(one, a[i], b[i], fa[i], fb[i], da[i], db[i])
        assert got == whole[i], i
    np.testing.assert_allclose(whole, c, atol=1e-12)  # and it is the root


@pytest.mark.parametrize("correction", [True, False])
def test_windows_of_one_shape_equal_the_strided_copy(correction):
    # one shape (3, 1, n) takes the cached index; two shapes the strided copy
    rng = np.random.default_rng(4)
    s = np.linspace(0, 0.26, 50)
    curve = np.stack([np.sin(5 * s) / 5, (1 - np.cos(5 * s)) / 5, 0.2 * s ** 2], -1)
    P = (curve + rng.normal(0, 20e-6, (2, 50, 3))).transpose(2, 0, 1).copy()
    pair = _robust_frames(P, 4, correction)
    one = _robust_frames(P[:, :1].copy(), 4, correction)
    for name in ("tangent", "normal", "binormal"):
        np.testing.assert_array_equal(getattr(one, name), getattr(pair, name)[:, :1])
    for name in ("curvature", "torsion", "s"):
        np.testing.assert_array_equal(getattr(one, name), getattr(pair, name)[:1])
