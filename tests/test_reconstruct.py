"""The rod's centreline from rendered stereo pairs of the paper's rig (sim renderer)."""

import cv2
import numpy as np
import pytest
from scipy.spatial import cKDTree

from rodload.vision import (
    Rectifier,
    StereoCalibration,
    reconstruct_rod,
    triangulate_points,
)

sim = pytest.importorskip("sim")

LENGTH, RADIUS = 0.158, 0.5e-3  # the paper's rod (docs/references.md)


def planar_curve(angle, length=LENGTH, n=2001):
    """Curve in the world x-z plane with tangent angle `angle(s)` from +x (down is -z)."""
    s = np.linspace(0.0, length, n)
    th = angle(s)
    mid = 0.5 * (th[1:] + th[:-1])
    ds = np.diff(s)
    x = np.concatenate([[0.0], np.cumsum(np.cos(mid) * ds)])
    z = np.concatenate([[0.0], np.cumsum(np.sin(mid) * ds)])
    return np.column_stack([x, np.zeros(n), z])


SHAPES = {
    # cantilever bent by a tip load: curvature falling linearly to zero at the tip
    "cantilever": lambda s: -6.0 * (s - 0.5 * s**2 / LENGTH),
    # C: a half circle (the rod turns back; a row meets it twice)
    "C": lambda s: -np.pi * s / LENGTH,
    # S: the rod turns one way then the other (its image meets each row once on this rig)
    "S": lambda s: 1.2 * np.sin(2 * np.pi * s / LENGTH),
    # an inclined S that goes back along x: some rows meet it three times
    "S_thrice": lambda s: -1.0 + 0.9 * np.sin(2 * np.pi * s / LENGTH),
}


def truth_calibration(rig):
    """The rig's own parameters as a StereoCalibration (to test the pipeline alone)."""
    left, right = rig.left, rig.right
    R = right.R @ left.R.T
    return StereoCalibration(
        image_size=left.image_size, K_left=left.K, dist_left=left.dist, K_right=right.K,
        dist_right=right.dist, R=R, T=right.t - R @ left.t, world2left_R=left.R,
        world2left_t=left.t,
    )


def rms_to_curve(points, curve):
    """RMS distance of points to a polyline sampled every 2 micrometres [m]."""
    seg = np.linalg.norm(np.diff(curve, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    fine = np.linspace(0.0, s[-1], int(s[-1] / 2e-6) + 1)
    dense = np.column_stack([np.interp(fine, s, curve[:, k]) for k in range(3)])
    return float(np.sqrt(np.mean(cKDTree(dense).query(points)[0] ** 2)))


@pytest.fixture(scope="module")
def rig():
    return sim.load_rig("paper")


@pytest.fixture(scope="module")
def renders(rig):
    out = {}
    for k, (name, angle) in enumerate(SHAPES.items()):
        curve = planar_curve(angle)
        out[name] = (curve, *sim.render_stereo(rig, curve, RADIUS, seed=10 + k))
    return out


@pytest.mark.parametrize("name", ["cantilever", "C", "S"])
def test_reconstruction_within_50_micrometres(rig, renders, name):
    curve, left, right = renders[name]
    rec = reconstruct_rod(left, right, truth_calibration(rig), n_points=50)
    assert rec.points.shape == (50, 3)
    assert rec.complete
    # issue 4: RMS distance to the true centreline under 50 micrometres at default noise
    assert rms_to_curve(rec.points, curve) < 50e-6
    assert rms_to_curve(rec.dense_points, curve) < 50e-6
    # ordered from the clamp to the tip, equally spaced in arc length
    assert np.linalg.norm(rec.points[0]) < 1e-3
    assert np.linalg.norm(rec.points[-1] - curve[-1]) < 1e-3
    np.testing.assert_allclose(np.diff(rec.s), np.diff(rec.s).mean(), rtol=1e-9)
    assert rec.length == pytest.approx(LENGTH, abs=1.5e-3)  # the rounded ends trimmed
    # the apparent radius (half width at half contrast) is about 0.87 of the radius
    assert 0.6 * RADIUS < rec.radius < 1.1 * RADIUS


def test_c_and_s_shapes_meet_rows_more_than_once(rig):
    # the premise of the hard cases: rows of the rectified image that meet the rod 2 or 3 times
    rect = Rectifier(truth_calibration(rig))
    for name, times in (("C", 2), ("S_thrice", 3)):
        y = rect.project_world(planar_curve(SHAPES[name]), "left")[:, 1]
        rows = np.arange(np.ceil(y.min()), np.floor(y.max()))
        met = [np.count_nonzero(np.diff(np.sign(y - row)) != 0) for row in rows]
        assert max(met) == times


def test_c_and_s_shapes_drop_the_stretches_along_the_rows(rig, renders):
    calibration = truth_calibration(rig)
    for name in ("C", "S"):
        _, left, right = renders[name]
        rec = reconstruct_rod(left, right, calibration)
        assert rec.dropped["parallel"] > 0
        assert len(rec.gaps) >= 1
        for a, b in rec.gaps:
            assert 0 < a < b < rec.s[-1]
    _, left, right = renders["cantilever"]
    rec = reconstruct_rod(left, right, calibration)
    assert rec.gaps == []
    assert rec.dropped["parallel"] == 0


def test_long_stretch_along_the_rows_is_bridged_and_said(rig, renders):
    # the inclined S: a long stretch of it runs within 20 degrees of the rows (depth
    # ill-conditioned); it is dropped, counted and bridged, and the measured parts are right
    curve, left, right = renders["S_thrice"]
    rec = reconstruct_rod(left, right, truth_calibration(rig))
    assert rec.dropped["parallel"] > 20
    assert max(b - a for a, b in rec.gaps) > 0.02
    measured = np.ones(len(rec.s), dtype=bool)
    for a, b in rec.gaps:
        measured &= (rec.s < a) | (rec.s > b)
    assert np.count_nonzero(measured) > 20
    assert rms_to_curve(rec.points[measured], curve) < 50e-6
    assert rms_to_curve(rec.dense_points, curve) < 50e-6


def test_rod_leaving_the_image_is_reconstructed_where_visible(rig):
    # a straight rod 0.45 m long, inclined 0.2 rad down: its tip is out of both views
    curve = planar_curve(lambda s: -0.2 + 0 * s, length=0.45)
    left, right = sim.render_stereo(rig, curve, RADIUS, seed=3)
    rec = reconstruct_rod(left, right, truth_calibration(rig))
    assert not rec.complete
    assert rms_to_curve(rec.points, curve) < 50e-6
    assert 0.2 < rec.length < 0.44


def test_dark_rod_on_bright_background(rig, renders):
    curve, left, right = renders["cantilever"]
    rec = reconstruct_rod(255 - left, 255 - right, truth_calibration(rig))
    assert rms_to_curve(rec.points, curve) < 50e-6


def test_no_rod_and_wrong_size_say_which(rig):
    calibration = truth_calibration(rig)
    rng = np.random.default_rng(0)
    blank = rng.normal(30, 2, (1920, 2560)).clip(0, 255).astype(np.uint8)
    with pytest.raises(ValueError, match="no rod visible in the left image"):
        reconstruct_rod(blank, blank, calibration)
    with pytest.raises(ValueError, match=r"wrong size: expected the right image 2560 x 1920 px"
                       r".*got 1280 x 960 px"):
        reconstruct_rod(blank, blank[::2, ::2], calibration)
    with pytest.raises(ValueError, match="n_points a whole number >= 4, got 2"):
        reconstruct_rod(blank, blank, calibration, n_points=2)


def _synthetic_calibration():
    """Two verged cameras with lens distortion, defined here with plain numbers."""
    K = np.array([[2300.0, 0, 640], [0, 2300.0, 480], [0, 0, 1]])
    R_l = cv2.Rodrigues(np.array([0.0, 0.25, 0.0]))[0]
    R_r = cv2.Rodrigues(np.array([0.0, -0.25, 0.0]))[0]
    t_l = -R_l @ np.array([-0.12, 0.0, -0.45])
    t_r = -R_r @ np.array([0.12, 0.0, -0.45])
    R = R_r @ R_l.T
    return StereoCalibration(
        image_size=(1280, 960), K_left=K, dist_left=[-0.1, 0.02, 3e-4, -2e-4, 0],
        K_right=K * [[1.001], [1.001], [1]], dist_right=[-0.09, 0.01, -1e-4, 2e-4, 0],
        R=R, T=t_r - R @ t_l, world2left_R=R_l, world2left_t=t_l,
    )


def test_rectified_rows_agree_and_triangulation_returns_the_points():
    calibration = _synthetic_calibration()
    rect = Rectifier(calibration)
    rng = np.random.default_rng(7)
    points = rng.uniform([-0.05, -0.04, -0.03], [0.05, 0.04, 0.03], size=(300, 3))
    raw = {}
    for cam, K, d, (R, t) in (
        ("left", calibration.K_left, calibration.dist_left,
         (calibration.world2left_R, calibration.world2left_t)),
        ("right", calibration.K_right, calibration.dist_right, calibration.world2right),
    ):
        pix, _ = cv2.projectPoints(points, cv2.Rodrigues(R)[0], t, K, d)
        raw[cam] = pix.reshape(-1, 2)
    xl = rect.rectify_pixels(raw["left"], "left")
    xr = rect.rectify_pixels(raw["right"], "right")
    # epipolar lines are the rows: a world point lies on the same row in both images
    np.testing.assert_allclose(xl[:, 1], xr[:, 1], atol=1e-6)
    np.testing.assert_allclose(xl, rect.project_world(points, "left"), atol=1e-6)
    back = rect.rectified_to_world(triangulate_points(rect.P_left, rect.P_right, xl, xr))
    np.testing.assert_allclose(back, points, atol=1e-9)
    assert rect.baseline == pytest.approx(np.linalg.norm(calibration.T))


def test_rectified_image_puts_a_spot_where_the_maps_say():
    calibration = _synthetic_calibration()
    rect = Rectifier(calibration)
    image = np.zeros((960, 1280), np.uint8)
    spot = np.array([900.0, 300.0])
    yy, xx = np.mgrid[0:960, 0:1280]
    image[:] = np.clip(250 * np.exp(-((xx - spot[0]) ** 2 + (yy - spot[1]) ** 2) / 8.0), 0, 255)
    rectified = rect.rectify(image, "right").astype(float)
    expected = rect.rectify_pixels(spot[None], "right")[0]
    y, x = np.mgrid[0 : rectified.shape[0], 0 : rectified.shape[1]]
    w = rectified * (rectified > 20)
    centre = np.array([(w * x).sum(), (w * y).sum()]) / w.sum()
    np.testing.assert_allclose(centre, expected, atol=0.05)
    # a region of the rectified image equals the same region of the whole one
    region = rect.rectify(image, "right", slice(100, 200), slice(300, 500))
    np.testing.assert_array_equal(region, rect.rectify(image, "right")[100:200, 300:500])


def test_equal_calibrations_share_their_rectifier(rig):
    from rodload.vision import rectifier_for

    a = truth_calibration(rig)
    b = StereoCalibration.from_dict(a.to_dict())
    assert rectifier_for(a) is rectifier_for(b)
    other = b.with_world_pose(np.eye(3), np.array([0.0, 0.0, 0.5]))
    assert rectifier_for(other) is not rectifier_for(b)


# The paper's simulated rod of Fig. 5 (L 260 mm) under four of the study's loads, with
# self-weight; solved once. Rows of the study's "stereo points" table that the pipeline
# used to lose part-way while saying complete.
PAPER_ROD = dict(length=0.26, radius=0.5e-3, young_modulus=81e9, shear_modulus=32e9,
                 density=2000.0)
FIG5_LOADS = {
    "C-2": ((0.2, 0.3, 0.0), (0.0, 0.0, 0.05)),
    "planar-1": ((0.0, 0.0, -0.3), (0.0, 0.02, 0.0)),
    "3d-1": ((-0.6, 0.5, -0.4), (0.06, 0.03, -0.04)),
    "3d-4": ((-0.2, 1.2, -1.3), (-0.065, -0.02, 0.03)),
}


@pytest.fixture(scope="module")
def fig5_renders(rig):
    from rodload import Rod

    rod = Rod(**PAPER_ROD)
    out = {}
    for name, (force, moment) in FIG5_LOADS.items():
        shape = sim.solve_rod(rod, force, moment, (0.0, 0.0, -9.81)).sample(400).positions
        out[name] = (shape, *sim.render_stereo(rig, shape, rod.radius, seed=0))
    return out


def _arc(points):
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])


def test_rod_dimmer_than_half_its_peak_is_followed_to_the_tip(rig, fig5_renders):
    # C-2: the shading falls to a third of the peak along the rod (54 of 183 grey levels in
    # the left image); a single threshold at half the median peak lost it from s = 136 mm on
    shape, left, right = fig5_renders["C-2"]
    rec = reconstruct_rod(left, right, truth_calibration(rig), n_points=50,
                          length=PAPER_ROD["length"])
    assert rec.complete, rec.missing
    assert rec.missing == ()
    assert rms_to_curve(rec.points, shape) < 50e-6
    assert np.linalg.norm(rec.points[-1] - shape[-1]) < 1.5e-3  # the rounded end trimmed
    assert rec.length == pytest.approx(PAPER_ROD["length"], abs=3e-3)


def test_tip_stretch_along_the_epipolar_lines_is_measured_at_lower_angles(rig, fig5_renders):
    # planar-1: the last 110 mm run within 20 degrees of the rows in the left image (median
    # 9 degrees) and turn back along them; no measured stretch beyond to bridge to, so the
    # curve used to end at s = 133 mm
    shape, left, right = fig5_renders["planar-1"]
    rec = reconstruct_rod(left, right, truth_calibration(rig), n_points=50,
                          length=PAPER_ROD["length"])
    assert rec.complete, rec.missing
    assert rec.length == pytest.approx(PAPER_ROD["length"], abs=3e-3)
    assert np.linalg.norm(rec.points[-1] - shape[-1]) < 2e-3
    # the part measured at 20 degrees as before; the tip stretch less precise (the bridged
    # turn back along the rows: 0.35 mm at most)
    assert rms_to_curve(rec.points[rec.s < 0.14], shape) < 50e-6
    assert rms_to_curve(rec.points, shape) < 0.25e-3


def test_track_split_at_a_self_crossing_is_matched_past_it(rig, fig5_renders):
    # 3d-1: the left image crosses itself at s = 48 mm (tracks split there), the right one
    # does not; the stretch past the crossing was left unmatched (54 mm reconstructed)
    shape, left, right = fig5_renders["3d-1"]
    rec = reconstruct_rod(left, right, truth_calibration(rig), n_points=50,
                          length=PAPER_ROD["length"])
    assert rec.length > 0.22
    assert rms_to_curve(rec.points[rec.s < 0.17], shape) < 50e-6
    assert rms_to_curve(rec.points, shape) < 0.15e-3
    # its last 30 mm run within a few degrees of the rows: not measured, and said so
    assert not rec.complete
    assert any("rod pixels of the right image" in m and "lie off the curve" in m
               for m in rec.missing)
    assert any(m.startswith("the curve reaches ") and m.endswith("of the rod's 260.0 mm")
               for m in rec.missing)


def test_tip_exactly_along_the_epipolar_lines_is_incomplete_and_said(rig, fig5_renders):
    # 3d-4: the last 145 mm lie within 2 degrees (median) of the rows in the left image
    shape, left, right = fig5_renders["3d-4"]
    rec = reconstruct_rod(left, right, truth_calibration(rig), n_points=50,
                          length=PAPER_ROD["length"])
    assert not rec.complete
    assert rms_to_curve(rec.points, shape) < 50e-6
    assert any(m.startswith("the curve reaches ") for m in rec.missing)
    assert any("rod pixels of the left image" in m for m in rec.missing)
    # without the length, the images still say it
    assert not reconstruct_rod(left, right, truth_calibration(rig)).complete


def test_length_must_be_positive(rig, renders):
    _, left, right = renders["cantilever"]
    with pytest.raises(ValueError, match="length a positive number of metres, got -0.1"):
        reconstruct_rod(left, right, truth_calibration(rig), length=-0.1)
