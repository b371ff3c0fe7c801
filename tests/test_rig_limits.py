"""The curve reconstruction's limits: a rod too thin is refused, weakly fixed stretches flagged.

- A rod narrower than 1.5 px (at half contrast) in a silhouette is refused (`RodTooThin`,
  exit 2 in the CLI) with its measured width and the width needed, not reconstructed
  incomplete; a grey image's blur lets the ridge find a thinner rod.
- A stretch whose bend within an epipolar plane the views do not see is named
  (`unseen_bends`); the same stretch bent across the plane is not.
- Without the clamp's pose, the curve's slide along the rod is flagged.
"""

import re

import cv2
import numpy as np
import pytest

from rodload.vision import RodTooThin, reconstruct, save_calibration
from rodload.vision._centreline import Centreline2D
from rodload.vision._view_residuals import ViewResiduals
from rodload.vision._weak_stretches import BEND_CHI2, unseen_bends
from rodload_cli.main import main

sim = pytest.importorskip("sim")

S = np.linspace(0.0, 0.2, 201)
CURVE = np.column_stack([S, 0.02 * (S / 0.2) ** 2, -0.01 * (S / 0.2) ** 2])  # [m]
RADIUS = 0.0005  # [m]
# the paper's rig at a quarter of its pixels: the 1 mm rod is 1.14 px wide at 0.5 m
# (2272.7 / 4 px focal length), below the 1.5 px the centreline needs
THIN = sim.scaled_rig(sim.load_rig("paper"), 0.25)
THIN_WIDTH_PX = 2 * RADIUS * 2272.7 / 4 / 0.5


def test_a_silhouette_under_two_pixels_is_refused_with_its_width():
    """The width measured is the true one (1.14 px) within 0.2 px (the rod's depth varies
    by +-10 % along it; measured 1.01 px)."""
    options = sim.RenderOptions(silhouette=True)
    images = sim.render_views(THIN, CURVE, RADIUS, options, seed=0)
    with pytest.raises(RodTooThin) as info:
        reconstruct(images, THIN.camera_set(), "curve", length=0.2,
                    clamp_position=(0.0, 0.0, 0.0), clamp_direction=(1.0, 0.0, 0.0))
    m = re.search(r"view '(left|right)': the rod is (\d+\.\d+) px wide in the silhouette, "
                  r"narrower than the 1.5 px the centreline needs", str(info.value))
    assert m, str(info.value)
    assert abs(float(m.group(2)) - THIN_WIDTH_PX) < 0.2, m.group(2)


def test_a_grey_rod_of_one_pixel_is_found_through_its_blur():
    """The same rod in grey images (the default blur, 0.7 px): its blur spreads it over
    enough pixels for the ridge, and the curve is reconstructed complete and reliable."""
    images = sim.render_views(THIN, CURVE, RADIUS, sim.RenderOptions(), seed=0)
    rec = reconstruct(images, THIN.camera_set(), "curve", length=0.2,
                      clamp_position=(0.0, 0.0, 0.0), clamp_direction=(1.0, 0.0, 0.0))
    assert rec.complete and rec.reliable, (rec.missing, rec.flags)


def test_a_rod_of_two_pixels_and_more_is_reconstructed():
    """At half the paper rig's pixels the rod is 2.3 px wide: reconstructed, complete."""
    rig = sim.scaled_rig(sim.load_rig("paper"), 0.5)
    images = sim.render_views(rig, CURVE, RADIUS, sim.RenderOptions(silhouette=True), seed=0)
    rec = reconstruct(images, rig.camera_set(), "curve", length=0.2,
                      clamp_position=(0.0, 0.0, 0.0), clamp_direction=(1.0, 0.0, 0.0))
    assert rec.complete, rec.missing


def test_the_cli_refuses_a_rod_too_thin_with_exit_2(tmp_path, capsys):
    images = sim.render_views(THIN, CURVE, RADIUS, sim.RenderOptions(silhouette=True), seed=0)
    paths = []
    for name, image in zip(THIN.names, images, strict=True):
        paths += ["--image", str(tmp_path / f"{name}.png")]
        cv2.imwrite(paths[-1], image)
    save_calibration(tmp_path / "calib.json", THIN.camera_set())
    status = main(["reconstruct", "--calib", str(tmp_path / "calib.json"), *paths,
                   "-o", str(tmp_path / "p.csv")])
    assert status == 2
    assert re.search(r"the rod is \d\.\d\d px wide in the silhouette, narrower than the 1.5 px",
                     capsys.readouterr().err)


def _arc(start, tangent, side, radius, turn, n=201):
    """A circular arc [m] from `start` along `tangent`, bending towards `side` by `turn` [rad]."""
    a = np.linspace(0.0, turn, n)[:, None]
    return start + radius * (np.sin(a) * tangent + (1.0 - np.cos(a)) * side)


def _samples(cam, curve, noise, rng):
    """A view's centreline samples of `curve` (n, 3) [m]: its projection every pixel or so,
    normals across it, seeded normal noise of `noise` px along them."""
    u = cam.project(curve)
    step = np.linalg.norm(np.diff(u, axis=0), axis=1)
    where = np.concatenate([[0.0], np.cumsum(step)])
    at = np.arange(0.0, where[-1], 1.0)
    q = np.column_stack([np.interp(at, where, u[:, k]) for k in range(2)])
    t = np.gradient(q, axis=0)
    n = np.column_stack([-t[:, 1], t[:, 0]]) / np.linalg.norm(t, axis=1)[:, None]
    q = q + n * noise * rng.standard_normal(len(q))[:, None]
    w, h = cam.image_size
    return Centreline2D(points=q, normals=n, strength=np.ones(len(q)), half_width=2.0,
                        sigma=1.5, coarse_mask=np.zeros((h // 4, w // 4), dtype=bool),
                        border=np.zeros((0, 2)), image_size=(w, h))


def test_a_bend_the_views_do_not_see_is_named():
    """An arc lying in the epipolar plane through both cameras' centres and a point of the
    working volume, seen by its exact samples (0.05 px of noise): bent half a pixel more
    within the plane, its images move along themselves, so its bend is named unseen, the
    stretch lying within the arc. A straight 100 mm 15 degrees off the plane (probed, as
    within 20 degrees of it) is not: bent within the plane its images move across
    themselves by sin(15 deg) of the bend (0.13 px, over some 450 samples per view)."""
    cams = sim.load_rig("paper").camera_set()
    a, b = cams[0].center, cams[1].center
    p = np.array([0.1, 0.0, -0.03])
    e1 = (b - a) / np.linalg.norm(b - a)
    normal = np.cross(p - a, b - a)
    normal /= np.linalg.norm(normal)
    e2 = np.cross(normal, e1)  # in the plane, across the baseline
    rng = np.random.default_rng(0)
    said = {}
    s = np.linspace(0.0, 0.1, 401)
    tilted = np.cos(np.radians(15.0)) * e1 + np.sin(np.radians(15.0)) * normal
    shapes = {"in": _arc(p, e1, e2, 0.1, 1.0, n=len(s)),  # 100 mm of arc turning 1 rad
              "tilted": p + np.outer(s, tilted)}
    for name, arc in shapes.items():
        views = [ViewResiduals(cam, _samples(cam, arc, 0.05, rng), fixed_length=True)
                 for cam in cams]
        said[name] = unseen_bends(cams, views, arc, s)
    assert len(said["in"]) == 1, said["in"]
    m = re.match(r"views 'left', 'right': s = (\d+\.\d) to (\d+\.\d) mm lie within 20 "
                 r"degrees of an epipolar plane of the views, and a bend of 0.5 px within "
                 r"it there changes their fit's chi-square by (-?\d+\.\d) \(less than 4\)",
                 said["in"][0])
    assert m, said["in"][0]
    assert 0.0 <= float(m.group(1)) < float(m.group(2)) <= 100.0
    assert float(m.group(3)) < BEND_CHI2
    assert said["tilted"] == [], said["tilted"]


def test_without_the_clamp_pose_the_slide_along_the_rod_is_flagged():
    """The paper rig at half its pixels, no clamp pose: the slide's std is the rod's half-width
    in the finest view over sqrt(3) (0.5 mm / sqrt(3) times the half-width found over the
    true one, within 30 %), flagged; with the pose given, no such flag."""
    rig = sim.scaled_rig(sim.load_rig("paper"), 0.5)
    images = sim.render_views(rig, CURVE, RADIUS, sim.RenderOptions(silhouette=True), seed=0)
    free = reconstruct(images, rig.camera_set(), "curve", length=0.2)
    said = [f for f in free.flags if f.startswith("the clamp's pose was not given")]
    assert len(said) == 1 and not free.reliable, free.flags
    std = float(re.search(r"a standard deviation of (\d+\.\d+) mm along the rod", said[0])[1])
    assert abs(std - 0.5 / np.sqrt(3)) < 0.3 * 0.5 / np.sqrt(3), std
    given = reconstruct(images, rig.camera_set(), "curve", length=0.2,
                        clamp_position=(0.0, 0.0, 0.0), clamp_direction=(1.0, 0.0, 0.0))
    assert not any(f.startswith("the clamp's pose") for f in given.flags), given.flags
