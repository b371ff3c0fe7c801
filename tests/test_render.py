"""The rod renderer: perspective-exact silhouette, centre line, anti-aliasing, occlusion, noise."""

import dataclasses

import numpy as np
import pytest

import sim
from sim._render import render_radiance

BG = 0.2
FLAT = sim.RenderOptions(noise=False, blur_sigma=0.0, supersampling=8, ambient=1.0,
                         specular=0.0, background=BG, rod_albedo=0.8)


def _pinhole(f=1500.0, size=(241, 241), dist=(0.0,) * 5):
    """A camera at the world origin looking along +z (world = camera frame)."""
    w, h = size
    K = [[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1]]
    return sim.Camera(size, K, dist, np.eye(3), np.zeros(3))


def _coverage(img, options=FLAT):
    """Fraction of each pixel the (uniformly shaded) rod covers."""
    value = img.astype(float) / 255
    return (value - options.background) / (options.rod_albedo - options.background)


@pytest.mark.parametrize("depth", [0.37, 0.61])
def test_silhouette_width_is_the_perspective_one(depth):
    cam = _pinhole()
    r = 0.5e-3
    tilt = np.radians(4.0)  # edges cross the pixel grid: every row samples another phase
    t = np.linspace(-0.05, 0.05, 11)
    line = np.stack([np.sin(tilt) * t, np.cos(tilt) * t, np.full_like(t, depth)], axis=1)
    options = dataclasses.replace(FLAT, supersampling=16)
    width = _coverage(sim.render_rod(cam, line, r, options))[100:141].sum(axis=1)
    # silhouette of a cylinder at distance D: half-angle asin(r / D), so 2 f r / sqrt(D^2 - r^2)
    # across the rod, 1 / cos(tilt) times that along a row
    expected = 2 * cam.K[0, 0] * r / np.sqrt(depth**2 - r**2) / np.cos(tilt)
    assert abs(width.mean() - expected) < 0.01
    np.testing.assert_allclose(width, expected, atol=1 / 16 + 0.02)  # 16 subsamples per row


def test_edges_are_anti_aliased():
    cam = _pinhole()
    y = np.linspace(-0.05, 0.05, 11)
    line = np.stack([np.full_like(y, 0.3e-3), y, np.full_like(y, 0.5)], axis=1)
    row = sim.render_rod(cam, line, 0.5e-3, FLAT)[120].astype(int)
    lo, hi = round(BG * 255), round(0.8 * 255)
    between = (row > lo + 2) & (row < hi - 2)
    assert between.sum() >= 2  # one partly covered pixel at each edge
    aliased = sim.render_rod(cam, line, 0.5e-3, dataclasses.replace(FLAT, supersampling=1))[120]
    assert set(np.unique(aliased)) == {lo, hi}


def test_rendered_centre_line_matches_the_projected_centreline():
    """Noise-free full-size render on the paper rig (distortion and blur included)."""
    rig = sim.load_rig("paper")
    s = np.linspace(0, 0.26, 60)
    line = np.stack([0.3 * np.sin(s / 0.3), 0.3 * s**2, -0.9 * s**2], axis=1)
    options = sim.RenderOptions(noise=False)
    left, right = sim.render_stereo(rig, line, 0.5e-3, options)
    from sim._render import resample_centerline

    dense = resample_centerline(line, 1e-4)
    for cam, img in ((rig.left, left), (rig.right, right)):
        uv = cam.project(dense)
        rows = np.arange(int(uv[5, 1]) + 5, int(uv[-5, 1]) - 5, 7)
        xs = np.interp(rows, uv[:, 1], uv[:, 0])  # rows grow monotonically along this rod
        value = img.astype(float) - round(options.background * 255)
        err = []
        for row, x in zip(rows, xs, strict=True):
            c = int(round(x))
            cols = np.arange(c - 8, c + 9)
            wgt = value[row, cols]
            err.append((wgt @ cols) / wgt.sum() - x)
        err = np.array(err)
        assert len(err) > 100
        assert np.sqrt(np.mean(err**2)) < 0.02
        assert np.max(np.abs(err)) < 0.06


def _strands(near_depth, far_depth):
    """A centreline whose image crosses itself: a horizontal strand, then a vertical one."""
    t = np.linspace(-0.03, 0.03, 61)
    a = np.stack([t, np.zeros_like(t), np.full_like(t, near_depth)], axis=1)
    c = np.stack([np.zeros_like(t), t, np.full_like(t, far_depth)], axis=1)
    join = np.linspace(a[-1], c[0], 40)[1:-1]
    return np.concatenate([a, join, c]), a, c


@pytest.mark.parametrize(("first", "second"), [(0.45, 0.55), (0.55, 0.45)])
def test_the_nearer_part_hides_the_farther_one(first, second):
    cam = _pinhole()
    options = sim.RenderOptions(noise=False, blur_sigma=0.0)
    line, horizontal, vertical = _strands(first, second)
    both = sim.render_rod(cam, line, 1e-3, options).astype(int)
    only_h = sim.render_rod(cam, horizontal, 1e-3, options).astype(int)
    only_v = sim.render_rod(cam, vertical, 1e-3, options).astype(int)
    near, far = (only_h, only_v) if first < second else (only_v, only_h)
    window = (slice(110, 131), slice(110, 131))  # around the crossing at the image centre
    bg = round(options.background * 255)
    covered_by_both = (near[window] != bg) & (far[window] != bg)
    assert covered_by_both.sum() > 10
    # where both strands cover a pixel the nearer one is drawn (the strands are smooth here;
    # edge pixels mix both, so compare the pixels the near strand covers fully)
    inner = covered_by_both & (np.abs(near[window] - np.max(near[window])) < 60)
    np.testing.assert_array_equal(both[window][inner], near[window][inner])
    assert np.any(np.abs(both[window][inner] - far[window][inner]) > 20)


def test_noise_is_seeded():
    rig = sim.load_rig("paper")
    small = sim.Camera((320, 240), rig.left.K / [[8, 1, 8], [1, 8, 8], [1, 1, 1]],
                       rig.left.dist, rig.left.R, rig.left.t)
    tiny = sim.StereoRig(small, small)
    s = np.linspace(0, 0.26, 20)
    line = np.stack([s, 0 * s, -0.2 * s**2], axis=1)
    a = sim.render_stereo(tiny, line, 0.5e-3, seed=3)
    b = sim.render_stereo(tiny, line, 0.5e-3, seed=3)
    c = sim.render_stereo(tiny, line, 0.5e-3, seed=4)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert np.any(a[0] != c[0])
    assert np.any(a[0] != a[1])  # left and right draw different noise


@pytest.mark.parametrize(("background", "read_noise"), [(0.05, 0.0), (0.6, 3.0)])
def test_noise_statistics_are_poisson_gaussian(background, read_noise):
    """Gain 1 e-/grey level (full well 255 e-): the grey levels count electrons."""
    cam = _pinhole(size=(400, 400))
    options = sim.RenderOptions(full_well=255.0, read_noise=read_noise, background=background,
                                blur_sigma=0.0)
    line = [[10.0, 10.0, 1.0], [10.1, 10.0, 1.0]]  # out of view: background only
    img = sim.render_rod(cam, line, 1e-3, options, rng=0).astype(float)
    mean = background * 255
    assert img.mean() == pytest.approx(mean, rel=0.01)
    # Poisson variance = mean [e-^2], plus read noise, plus rounding (1/12) where continuous
    expected = mean + read_noise**2 + (1 / 12 if read_noise else 0)
    assert img.var() == pytest.approx(expected, rel=0.03)


def test_background_gradient_texture_and_clamp():
    cam = _pinhole(size=(200, 150))
    options = sim.RenderOptions(noise=False, blur_sigma=0.0, background_gradient=(0.2, 0.0))
    line = [[10.0, 10.0, 1.0], [10.1, 10.0, 1.0]]
    img = sim.render_rod(cam, line, 1e-3, options).astype(int)
    assert img[75, 0] == round((0.12 - 0.1) * 255) and img[75, -1] == round((0.12 + 0.1) * 255)
    textured = sim.render_rod(cam, line, 1e-3, dataclasses.replace(
        options, background_gradient=(0.0, 0.0), background_texture=0.03))
    assert 2 < textured.std() < 20
    # the clamp block at the origin, seen head-on from 0.3 m along +x
    R = np.array([[0.0, 1, 0], [0, 0, -1], [-1, 0, 0]])  # camera z along world -x
    front = sim.Camera((200, 150), [[300.0, 0, 99.5], [0, 300, 74.5], [0, 0, 1]], np.zeros(5),
                       R, -R @ [0.3, 0, 0])
    rod = np.stack([np.linspace(0, 0.05, 10), np.zeros(10), np.full(10, -0.02)], axis=1)
    plain = sim.render_rod(front, rod, 1e-3, dataclasses.replace(options, background_gradient=(
        0, 0)))
    clamped = sim.render_rod(front, rod, 1e-3, dataclasses.replace(
        options, background_gradient=(0, 0), clamp=True))
    # a 0.02 m block at 0.3 m is 20 px wide: its centre pixel shows the clamp's face
    assert plain[74, 99] == round(0.12 * 255)
    assert abs(int(clamped[74, 99]) - (0.4 * (0.15 + 0.85) + 0.1) * 255) <= 1  # cos = 1


@pytest.mark.parametrize("x", [0.0, 0.04])  # across the top border; and the right one
def test_blurring_only_around_the_rod_equals_blurring_everything(x):
    from sim._render import finish_image, render_radiance

    cam = _pinhole()
    options = sim.RenderOptions(noise=False, blur_sigma=1.5)
    y = np.linspace(-0.2, 0.01, 11)
    line = np.stack([np.full_like(y, x) + 0.1 * y, y, np.full_like(y, 0.5)], axis=1)
    img = render_radiance(cam, line, 1e-3, options)
    rows, cols = np.nonzero(img != np.float32(options.background))
    roi = (cols.min(), rows.min(), cols.max(), rows.max())
    rng = np.random.default_rng(0)
    np.testing.assert_array_equal(finish_image(img, options, rng, roi=roi),
                                  finish_image(img, options, rng, roi=None))
    np.testing.assert_array_equal(sim.render_rod(cam, line, 1e-3, options),
                                  finish_image(img, options, rng, roi=None))


def test_bad_input_is_rejected():
    cam = _pinhole()
    with pytest.raises(ValueError, match=r"centerline: expected shape \(n, 3\) with n >= 2"):
        sim.render_rod(cam, [[0, 0, 1.0]], 1e-3)
    with pytest.raises(ValueError, match=r"radius: expected a number > 0"):
        sim.render_rod(cam, [[0, 0, 1.0], [0, 0.1, 1.0]], 0.0)
    with pytest.raises(ValueError, match=r"every point in front of the camera"):
        sim.render_rod(cam, [[0, 0, 1.0], [0, 0.1, -1.0]], 1e-3)
    with pytest.raises(ValueError, match=r"RenderOptions.supersampling: expected a whole"):
        sim.RenderOptions(supersampling=0)


def test_render_views_is_the_single_camera_renderer_per_camera():
    rig = sim.scaled_rig(sim.load_rig("trinocular"), 0.25)
    s = np.linspace(0, 0.26, 40)
    line = np.stack([0.3 * np.sin(s / 0.3), 0.2 * s**2, -0.9 * s**2], axis=1)
    images = sim.render_views(rig, line, 0.5e-3, seed=4)
    assert len(images) == 3
    rng = np.random.default_rng(4)  # one generator drawn camera after camera, in order
    for cam, image in zip(rig.cameras, images, strict=True):
        np.testing.assert_array_equal(image, sim.render_rod(cam, line, 0.5e-3, rng=rng))
        assert image.max() > 80  # the rod, about a pixel wide at this resolution, on 31
    # the first two are render_stereo's pair of the rig's left and right cameras
    left, right = sim.render_stereo(rig, line, 0.5e-3, seed=4)
    np.testing.assert_array_equal(left, images[0])
    np.testing.assert_array_equal(right, images[1])


@pytest.mark.parametrize("depth", [0.37, 0.61])
def test_silhouettes_are_binary_and_as_wide_as_the_rod(depth):
    cam = _pinhole()
    r = 1.0e-3
    tilt = np.radians(4.0)
    t = np.linspace(-0.05, 0.05, 11)
    line = np.stack([np.sin(tilt) * t, np.cos(tilt) * t, np.full_like(t, depth)], axis=1)
    options = dataclasses.replace(FLAT, supersampling=16, silhouette=True)
    mask = sim.render_rod(cam, line, r, options)
    assert mask.dtype == np.uint8 and set(np.unique(mask)) == {0, 255}
    # exactly the pixels that the rod covers by half or more (the grey renderer's coverage)
    coverage = (render_radiance(cam, line, r, dataclasses.replace(options, silhouette=False))
                - BG) / (0.8 - BG)
    sure = np.abs(coverage - 0.5) > 1e-6
    np.testing.assert_array_equal((mask == 255)[sure], (coverage >= 0.5)[sure])
    # the rod's projected width along a row, 2 f r / sqrt(D^2 - r^2) / cos(tilt): each row
    # within a pixel (each edge rounds to a whole pixel), their mean within 0.05 px (41 rows,
    # the edges' rounding errors averaging out: measured 0.006 and 0.021 px)
    width = (mask[100:141] == 255).sum(axis=1)
    expected = 2 * cam.K[0, 0] * r / np.sqrt(depth**2 - r**2) / np.cos(tilt)
    assert np.all(np.abs(width - expected) <= 1.0)
    assert abs(width.mean() - expected) < 0.05


def test_silhouettes_ignore_noise_blur_and_background():
    rig = sim.scaled_rig(sim.load_rig("biplane"), 0.25)
    s = np.linspace(0, 0.26, 30)
    line = np.stack([s, 0.1 * s**2, -0.5 * s**2], axis=1)
    plain = dataclasses.replace(sim.RenderOptions(), silhouette=True)
    noisy = dataclasses.replace(plain, blur_sigma=3.0, background=0.7, read_noise=50.0)
    a = sim.render_views(rig, line, 0.5e-3, plain, seed=0)
    b = sim.render_views(rig, line, 0.5e-3, noisy, seed=1)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
        assert 0 < (x == 255).sum() < x.size // 50
