"""The camera model against OpenCV, and the rig file (preset, round trip, errors)."""

import cv2
import numpy as np
import pytest

import sim
from sim._camera import look_at

RNG = np.random.default_rng(7)


def _camera(dist=(-0.25, 0.12, 1e-3, -2e-3, -0.03)):
    R, t = look_at([0.1, -0.4, 0.3], [0.1, 0.0, 0.0])
    K = np.array([[1800.0, 0, 645.2], [0, 1790.0, 478.9], [0, 0, 1]])
    return sim.Camera((1280, 960), K, dist, R, t)


@pytest.mark.parametrize("which", ["paper-left", "paper-right", "strong"])
def test_project_matches_cv2_projectPoints(which):
    rig = sim.load_rig("paper")
    cam = {"paper-left": rig.left, "paper-right": rig.right, "strong": _camera()}[which]
    points = cam.center + RNG.uniform(-0.15, 0.15, (500, 3)) + 0.5 * cam.R[2]
    ref = cv2.projectPoints(points, cam.rvec, cam.t, cam.K, cam.dist)[0].reshape(-1, 2)
    np.testing.assert_allclose(cam.project(points), ref, rtol=0, atol=1e-6)


def test_undistortion_inverts_projection_and_gives_its_jacobian():
    cam = _camera()
    points = cam.center + RNG.uniform(-0.1, 0.1, (300, 3)) + 0.5 * cam.R[2]
    pix = cam.project(points)
    pc = cam.to_camera(points)
    norm, jac = cam.normalized_from_pixels(pix, with_jacobian=True)
    np.testing.assert_allclose(norm, pc[:, :2] / pc[:, 2:], rtol=0, atol=1e-12)
    # rays through the pixels pass through the points
    rays = cam.rays(pix)
    d = points - cam.center
    along = np.einsum("ij,ij->i", d, rays)
    np.testing.assert_allclose(np.linalg.norm(d - along[:, None] * rays, axis=1), 0, atol=1e-12)
    # Jacobian d(normalised)/d(pixel) against central differences
    h = 1e-3
    for k in range(2):
        step = np.zeros(2)
        step[k] = h
        fd = (cam.normalized_from_pixels(pix + step) - cam.normalized_from_pixels(pix - step))
        np.testing.assert_allclose(jac[:, :, k], fd / (2 * h), rtol=0, atol=1e-10)


def test_look_at_puts_the_target_at_the_principal_point():
    R, t = look_at([0.3, -0.2, 0.4], [0.0, 0.1, -0.05])
    cam = sim.Camera((640, 480), [[500.0, 0, 320.5], [0, 500.0, 240.5], [0, 0, 1]],
                     [-0.1, 0.01, 0.001, 0.001, 0], R, t)
    np.testing.assert_allclose(cam.project([[0.0, 0.1, -0.05]]), [[320.5, 240.5]], atol=1e-9)
    np.testing.assert_allclose(cam.center, [0.3, -0.2, 0.4], atol=1e-15)
    # the image's y axis (down) is +x made perpendicular to the optical axis
    z = cam.R[2]
    down = np.array([1.0, 0, 0]) - z[0] * z
    np.testing.assert_allclose(cam.R[1], down / np.linalg.norm(down), atol=1e-15)


def test_points_behind_the_camera_project_to_nan():
    cam = _camera()
    behind = cam.center - 0.3 * cam.R[2]
    assert np.all(np.isnan(cam.project([behind])))


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"K": np.eye(3) * [1, 1, 0]}, r"Camera.K: expected \[\[fx, 0, cx\]"),
    ({"R": np.diag([1.0, 1.0, 2.0])}, "Camera.R: expected a rotation matrix"),
    ({"dist": [0.1, 0.2]}, r"Camera.dist: expected shape \(5,\), got shape \(2,\)"),
    ({"image_size": (640.5, 480)}, "Camera.image_size: expected"),
])
def test_camera_rejects_bad_parameters(kwargs, message):
    args = {"image_size": (640, 480), "K": [[500.0, 0, 320], [0, 500, 240], [0, 0, 1]],
            "dist": np.zeros(5), "R": np.eye(3), "t": np.zeros(3)}
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        sim.Camera(**args)
    with pytest.raises(ValueError, match=r"points: expected shape \(n, 3\)"):
        _camera().project(np.zeros((4, 2)))


# --- the paper's rig --------------------------------------------------------------------


def test_paper_preset_geometry():
    rig = sim.load_rig("paper")
    for cam in (rig.left, rig.right):
        assert cam.image_size == (2560, 1920)
        assert cam.K[0, 0] == pytest.approx(5e-3 / 2.2e-6, rel=2e-3)  # 5 mm lens, 2.2 um pixels
        assert np.linalg.norm(cam.center - rig.fixation) == pytest.approx(0.5, abs=1e-6)
    assert rig.baseline == pytest.approx(0.30, abs=1e-6)
    assert 30 <= np.degrees(rig.vergence) <= 36
    # the baseline is perpendicular to the undeformed rod (+x): the rod crosses epipolar lines
    b = rig.right.center - rig.left.center
    assert abs(b @ [1, 0, 0]) < 1e-9
    # the rod runs down both images from the clamp (top) to the tip (bottom)
    for cam in (rig.left, rig.right):
        uv = cam.project([[0, 0, 0], [0.26, 0, 0]])
        assert uv[1, 1] - uv[0, 1] > 1000 and abs(uv[1, 0] - uv[0, 0]) < 50


def test_paper_preset_keeps_the_working_volume_in_view():
    """Every point within 0.26 m of the clamp, x >= 0, at most 0.2 m off the rod's axis."""
    rig = sim.load_rig("paper")
    pts = RNG.uniform([0, -0.26, -0.26], [0.26, 0.26, 0.26], (100_000, 3))
    keep = (np.linalg.norm(pts, axis=1) <= 0.26) & (np.hypot(pts[:, 1], pts[:, 2]) <= 0.2)
    pts = pts[keep]
    for cam in (rig.left, rig.right):
        uv = cam.project(pts)
        assert np.all(uv >= 20) and np.all(uv <= np.array(cam.image_size) - 21)


def test_rig_file_round_trip(tmp_path):
    rig = sim.load_rig("paper")
    path = tmp_path / "rig.toml"
    path.write_text(sim.rig_to_toml(rig))
    back = sim.load_rig(path)
    for name in ("left", "right"):
        a, b = getattr(rig, name), getattr(back, name)
        assert a.image_size == b.image_size
        for attr in ("K", "dist", "R", "t"):
            np.testing.assert_array_equal(getattr(a, attr), getattr(b, attr))
    assert back.board == rig.board
    np.testing.assert_array_equal(back.world_board_origin, rig.world_board_origin)


BASE = """
[left]
image_size = [640, 480]
fx = 500.0
fy = 500.0
cx = 320.0
cy = 240.0
dist = [0.0, 0.0, 0.0, 0.0, 0.0]
position = [0.0, -0.5, 0.0]
look_at = [0.0, 0.0, 0.0]

[right]
image_size = [640, 480]
fx = 500.0
fy = 500.0
cx = 320.0
cy = 240.0
dist = [0.0, 0.0, 0.0, 0.0, 0.0]
R = [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]
t = [-0.1, 0.0, 0.5]
"""


@pytest.mark.parametrize(("edit", "message"), [
    (("fx = 500.0\nfy", "fy", 1), r"left: missing key 'fx'"),
    (("fx = 500.0", "fx = -5.0", 1), r"left: key 'fx': expected a number > 0, got -5.0"),
    (("dist = [0.0, 0.0, 0.0, 0.0, 0.0]", "dist = [0.0]", 1), r"left: key 'dist': expected"),
    (("cx = 320.0", "cx = 320.0\nfocal = 3.0", 1), r"left: unknown key\(s\) \['focal'\]"),
    (("image_size = [640, 480]", "image_size = [640]", 1), r"left: key 'image_size'"),
    (("position = [0.0, -0.5, 0.0]\n", "", 1), r"left: missing key 'position'"),
    (("look_at = [0.0, 0.0, 0.0]", "R = [[1.0, 0, 0], [0, 1, 0], [0, 0, 1]]", 1),
     r"left: expected the pose as either 'position' and 'look_at' or 'R' and 't'"),
    (("t = [-0.1, 0.0, 0.5]", "", 1), r"right: missing key 't'"),
    (("[right]", "[middle]", 1), r"unknown table\(s\) \['middle'\]"),
    (("[left]", "[left\n", 1), r"not valid TOML"),
])
def test_rig_file_errors_name_the_key(tmp_path, edit, message):
    old, new, count = edit
    text = BASE.replace(old, new, count)
    path = tmp_path / "rig.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        sim.load_rig(path)


def test_rig_file_accepts_both_pose_forms_and_a_board(tmp_path):
    path = tmp_path / "rig.toml"
    path.write_text(BASE + "\n[board]\ncolumns = 9\nrows = 6\nsquare = 0.015\n")
    rig = sim.load_rig(path)
    assert rig.board == sim.BoardSpec(9, 6, 0.015)
    np.testing.assert_allclose(rig.left.center, [0, -0.5, 0], atol=1e-15)
    np.testing.assert_allclose(rig.right.center, [0.1, -0.5, 0.0], atol=1e-15)
    path.write_text(BASE + "\n[board]\ncolumns = 1\nrows = 6\nsquare = 0.015\n")
    with pytest.raises(ValueError, match=r"board: key 'columns': expected a whole number >= 2"):
        sim.load_rig(path)
    with pytest.raises(ValueError, match=r"cannot read rig file"):
        sim.load_rig(tmp_path / "missing.toml")
