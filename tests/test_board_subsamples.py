"""The board renderer's in-place subsample arithmetic (`sim._boards._subsamples`,
`_edge_values`) gives the numbers of the plain expressions, to the bit: on random board
coordinates, on the squares' edges exactly and off the printed area."""

import numpy as np
import pytest

sim = pytest.importorskip("sim")
from sim import _boards  # noqa: E402


def _plain_value(uu, vv, board, shade, black, white, background):
    """The radiance as written plainly (the expressions `_edge_values` computes in place)."""
    sq = board.square
    iu, iv = np.floor(uu / sq), np.floor(vv / sq)
    inside = ((uu >= -2 * sq) & (uu <= (board.columns + 1) * sq)
              & (vv >= -2 * sq) & (vv <= (board.rows + 1) * sq))
    pattern = (iu >= -1) & (iu <= board.columns - 1) & (iv >= -1) & (iv <= board.rows - 1)
    dark = pattern & ((iu + iv) % 2 == 0)
    return np.where(inside, np.where(dark, black, white) * shade, background)


def test_the_in_place_arithmetic_is_the_plain_one():
    board = sim.load_rig("paper").board
    sq = board.square
    rng = np.random.default_rng(5)
    n, s = 4000, 8
    off = (np.arange(s) + 0.5) / s - 0.5
    ox, oy = (a.ravel() for a in np.meshgrid(off, off))
    # float32 pixel values as the renderer has them, over and beyond the printed area
    u = rng.uniform(-4 * sq, (board.columns + 3) * sq, n).astype(np.float32)
    v = rng.uniform(-4 * sq, (board.rows + 3) * sq, n).astype(np.float32)
    u[:200] = np.float32(sq) * rng.integers(-3, board.columns + 3, 200)  # on square edges
    v[200:400] = np.float32(sq) * rng.integers(-3, board.rows + 3, 200)
    du = rng.normal(0, 0.2 * sq, (2, n)).astype(np.float32)
    dv = rng.normal(0, 0.2 * sq, (2, n)).astype(np.float32)
    du[:, :100] = 0.0  # every subsample on the edge itself
    uu = _boards._subsamples(u, du[0], du[1], ox, oy)
    vv = _boards._subsamples(v, dv[0], dv[1], ox, oy)
    plain_uu = u[:, None] + du[0][:, None] * ox + du[1][:, None] * oy
    plain_vv = v[:, None] + dv[0][:, None] * ox + dv[1][:, None] * oy
    assert uu.dtype == plain_uu.dtype == np.float64
    assert np.array_equal(uu, plain_uu) and np.array_equal(vv, plain_vv)
    shade = (0.3 + 0.7 * rng.uniform(0, 1, n).astype(np.float32))[:, None]
    background = rng.uniform(0, 0.2, n).astype(np.float32)[:, None]
    got = _boards._edge_values(uu, vv, board, shade, 0.054, 0.9, background)
    want = _plain_value(uu, vv, board, shade, 0.054, 0.9, background)
    assert got.dtype == want.dtype
    assert np.array_equal(got, want)
    # all three outcomes occur: dark squares, white squares, off the printed area
    assert np.any(got == background)
    assert np.any(np.isclose(got / shade, 0.054)) and np.any(np.isclose(got / shade, 0.9))
