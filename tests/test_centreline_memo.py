"""`centreline_from_image` keeps its latest results: the same image gives the computed
centreline to the bit, as a copy the caller may change, and another image its own."""

import dataclasses

import numpy as np
import pytest

from rodload import load_rod
from rodload.vision import _centreline, centreline_from_image

sim = pytest.importorskip("sim")

ROD = load_rod("scenarios/rods/paper_sim.toml")


def _images(seed):
    rig = sim.scaled_rig(sim.load_rig("paper"), 0.5)
    eq = sim.solve_rod(ROD, force=(0.0, -0.5, -1.0), moment=(0.02, 0.0, 0.01),
                       gravity=(0, 0, -9.81), solver="kirchhoff")
    return sim.render_views(rig, eq.sample(2001).positions, ROD.radius, seed=seed)


def _same(a, b):
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.shape == y.shape and np.array_equal(x, y), f.name
        else:
            assert x == y, f.name


def test_the_memo_returns_the_computed_centreline_as_a_copy():
    image, other = _images(3)
    _centreline._MEMO.clear()
    computed = _centreline._centreline(image, None, "left")  # no memo
    first = centreline_from_image(image, None, view="left")
    _same(first, computed)
    first.points[:] = 0.0  # the caller's copy: the memo keeps its own
    again = centreline_from_image(image.copy(), None, view="left")  # equal bytes, new array
    _same(again, computed)
    assert len(_centreline._MEMO) == 1
    # another image (another view of the same rod) is computed, not taken from the memo
    _same(centreline_from_image(other, None, view="left"),
          _centreline._centreline(other, None, "left"))
    assert len(_centreline._MEMO) == 2
    # a mask is part of the key: the masked image is computed again
    mask = np.ones(image.shape, dtype=bool)
    mask[:, : image.shape[1] // 2] = False
    masked = centreline_from_image(image, mask, view="left")
    _same(masked, _centreline._centreline(image, mask, "left"))
    assert masked.points[:, 0].min() >= image.shape[1] // 2 - 1
    assert len(_centreline._MEMO) == 3


def test_the_memo_keeps_only_the_latest():
    image, _ = _images(4)
    _centreline._MEMO.clear()
    for k in range(_centreline.MEMO_SIZE + 3):
        shifted = np.roll(image, k, axis=1)
        centreline_from_image(shifted, None, view="left")
    assert len(_centreline._MEMO) == _centreline.MEMO_SIZE


def test_a_failure_is_not_kept():
    blank = np.full((120, 160), 40, dtype=np.uint8)
    _centreline._MEMO.clear()
    for _ in range(2):
        with pytest.raises(ValueError, match="no rod visible"):
            centreline_from_image(blank, None, view="left")
    assert not _centreline._MEMO


def _levels_by_histogram(img):
    return int(np.count_nonzero(np.bincount(img.ravel(), minlength=256))) <= 2


def test_binary_images_are_told_as_by_their_histogram():
    rng = np.random.default_rng(8)
    image, _ = _images(5)
    cases = [image, np.where(image > 128, 255, 0).astype(np.uint8), np.zeros((0, 4), np.uint8),
             np.full((30, 40), 7, np.uint8)]
    for levels in ([3, 9], [0, 255], [0, 1], [4, 5, 6], [0, 128, 255], [200]):
        cases.append(rng.choice(np.array(levels, np.uint8), size=(50, 60)))
    two = np.full((50, 60), 10, np.uint8)
    two[3, 4] = 200
    three = two.copy()
    three[7, 7] = 11  # one pixel of a third level, next to the minimum
    cases += [two, three]
    got = [_centreline._is_binary(c) for c in cases]
    assert got == [_levels_by_histogram(c) for c in cases]
    assert got[-2:] == [True, False] and not got[0] and got[1]
