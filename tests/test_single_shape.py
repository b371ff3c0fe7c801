"""One shape's estimate and plausibility check equal the batched ones.

A single shape runs code of its own where numpy's call overhead would dominate (the solve of
one system, the coverage check in Python floats, permuted copies for few cross products); a
batch of more than `FEW_WINDOWS` windows runs the vectorised code. Both must give the same
results: the curvature methods to RTOL on seeded noisy Kirchhoff shapes, the coverage check the
same decisions, values and error messages.
"""

from pathlib import Path

import numpy as np
import pytest

import rodload
from rodload import PartialShapeError, clamp_pose, coverage_of_points
from rodload._frames import FEW_WINDOWS

ROOT = Path(__file__).parents[1] / "scenarios" / "rods"
G = np.array([0.0, 0.0, -9.81])
N = 50
N_SHAPES = 30  # 30 x 42 windows, above FEW_WINDOWS: the batch takes the vectorised code
RTOL = 6e-14
"""Relative to each field's largest entry. Measured on these shapes and variants: at most
3.1e-14 (paper's force, the rotated clamp), 2.6e-14 for bspline, 1.9e-15 for kirchhoff: the
rounding of one QR and SVD against the batched LAPACK calls (the robust frames are equal bit
for bit); about twice that."""
FIELDS = ("force", "moment", "residual", "condition", "curvature", "torsion", "moments",
          "residual_covariance", "s_start")


def _rotation(rng):
    a = rng.normal(size=3)
    a /= np.linalg.norm(a)
    th = rng.uniform(0, np.pi)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K


def _shapes(rod, seed):
    """N_SHAPES noisy (20 um) shapes of `rod` under random tip wrenches, (N_SHAPES, N, 3)."""
    rng = np.random.default_rng(seed)
    scale = 1.0 if rod.uniform else 0.3  # the stepped rod's soft tip bends further
    out = []
    for _ in range(N_SHAPES):
        shape = rodload.kirchhoff_shape_from_tip_wrench(
            rod, rng.normal(0, 0.3 * scale, 3), rng.normal(0, 0.01 * scale, 3), G)
        out.append(shape.positions(np.linspace(0, rod.length, N)))
    return np.array(out) + rng.normal(0, 20e-6, (N_SHAPES, N, 3))


def _variants(points):
    """The shapes whole, partial, in another frame: {name: (points, keyword arguments)}."""
    rng = np.random.default_rng(8)
    R, c = _rotation(rng), rng.normal(0, 0.05, 3)
    return {
        "whole": (points, {}),
        "no base": (points[:, 6:], {}),
        "no tip, allowed": (points[:, :-8], {"allow_partial": True}),
        "clamp unknown": (points, {"clamp_position": "unknown"}),
        "rotated clamp, no base": (points[:, 5:] @ R.T + c,
                                   {"clamp_position": c, "clamp_direction": R[:, 0]}),
        "noise given": (points, {"noise": 20e-6}),
    }


def _assert_same(single, batched):
    assert bool(single) == bool(batched)
    if not single:
        assert single.reason == batched.reason
        return
    assert single.at_tip == batched.at_tip
    np.testing.assert_array_equal(single.used, batched.used)
    for name in FIELDS:
        a, b = np.asarray(getattr(single, name)), np.asarray(getattr(batched, name))
        np.testing.assert_allclose(a, b, rtol=0, atol=RTOL * np.max(np.abs(b)), err_msg=name)


@pytest.mark.parametrize("rod_file", ["paper_sim.toml", "stepped_three.toml"])
@pytest.mark.parametrize("method", ["kirchhoff", "paper", "bspline"])
def test_single_shapes_equal_the_batch(rod_file, method):
    rod = rodload.load_rod(ROOT / rod_file)
    points = _shapes(rod, seed=7)
    assert N_SHAPES * (N - 2 * rodload.DEFAULT_WINDOW) > FEW_WINDOWS
    for name, (pts, kw) in _variants(points).items():
        batched = rodload.estimate_tip_wrenches(pts, rod, G, method=method, **kw)
        for i in range(0, N_SHAPES, 3):
            try:
                _assert_same(rodload.estimate_tip_wrench(pts[i], rod, G, method=method, **kw),
                             batched[i])
            except AssertionError as exc:
                raise AssertionError(f"{name}, shape {i}: {exc}") from None


def _cases(length):
    """Points of a 0.26 m rod (n = 50) that pass or fail the coverage check in each way."""
    rng = np.random.default_rng(3)
    s = np.linspace(0, length, N)
    bent = np.stack([np.sin(3 * s) / 3, (1 - np.cos(3 * s)) / 3, 0.2 * s ** 2], -1)
    bent += rng.normal(0, 20e-6, bent.shape)
    r = length / (2 * np.pi)  # curled back to the clamp: a circle of about the rod's length
    ph = np.linspace(0, 2 * np.pi * 0.985, N)
    curl = np.stack([r * np.sin(ph), r * (1 - np.cos(ph)), 0.0004 * ph], -1)
    curl += rng.normal(0, 20e-6, curl.shape)
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # +x to +y
    default, unknown = clamp_pose(), clamp_pose("unknown")
    turned = clamp_pose((0.01, 0.02, -0.03), (0.0, 1.0, 0.0))
    return {
        "whole": (bent, default, False),
        "no base": (bent[6:], default, False),
        "no base, direction unknown": (bent[6:], clamp_pose(None, "unknown"), False),
        "no tip": (bent[:-8], default, False),
        "no tip, allowed": (bent[:-8], default, True),
        "reversed": (bent[::-1], default, False),
        "millimetres": (bent * 1e3, default, False),
        "rod in millimetres": (bent * 1e-3, default, False),
        "starts too far": (bent[3:] + [0.0, 0.05, 0.0], default, False),
        "clamp unknown": (bent, unknown, False),
        "clamp unknown, short": (bent[:-8], unknown, False),
        "clamp unknown, short, allowed": (bent[:-8], unknown, True),
        "curled": (curl, default, False),
        "curled, reversed": (curl[::-1], default, False),
        "turned clamp, no base": (bent[4:] @ R.T + turned.position, turned, False),
        "turned clamp, reversed": ((bent @ R.T + turned.position)[::-1], turned, False),
    }


def _outcome(points, length, clamp, allow_partial):
    try:
        return coverage_of_points(points, length, clamp, allow_partial)
    except (ValueError, PartialShapeError) as exc:
        return type(exc), str(exc)


def test_coverage_of_one_shape_equals_the_vectorised_check():
    # A batch of two copies takes the vectorised code; its messages name the shape
    # ("points: shape 0: ..."), its decisions and values are the single shape's.
    length = 0.26
    outcomes = set()
    for name, (pts, clamp, allow) in _cases(length).items():
        one = _outcome(pts[None], length, clamp, allow)
        two = _outcome(np.stack([pts, pts]), length, clamp, allow)
        if isinstance(one, tuple):
            assert isinstance(two, tuple), name
            assert one[0] is two[0], name
            assert two[1] == one[1].replace("points: ", "points: shape 0: ", 1), name
            outcomes.add(one[1].split(":")[1][:30])
            continue
        assert not isinstance(two, tuple), (name, two)
        np.testing.assert_array_equal(one.at_tip, two.at_tip[:1], err_msg=name)
        np.testing.assert_array_equal(np.isnan(one.s_start), np.isnan(two.s_start[:1]))
        np.testing.assert_allclose(one.s_start, two.s_start[:1], rtol=1e-12, atol=1e-15,
                                   err_msg=name)
        np.testing.assert_array_equal(one.length, two.length[:1], err_msg=name)
        outcomes.add(("at tip" if one.at_tip[0] else "partial", bool(one.s_start[0] > 0)))
    # the cases reach every outcome: accepted whole, without a base, without a tip, and each
    # kind of refusal (longer, a unit, reversed, partial, too far from the clamp)
    assert {("at tip", False), ("at tip", True), ("partial", False)} <= outcomes
    assert len([o for o in outcomes if isinstance(o, str)]) >= 5, outcomes
