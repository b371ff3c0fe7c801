"""The curve reconstruction's limits: a rod too thin is refused, weakly fixed stretches flagged.

- A rod narrower than 1.5 px (at half contrast) in a silhouette is refused (`RodTooThin`,
  exit 2 in the CLI) with its measured width and the width needed, not reconstructed
  incomplete; a grey image's blur lets the ridge find a thinner rod.
- A stretch bent within an epipolar plane of the views is named (`epipolar_stretches`);
  one bent across it, or straight in it, is not.
- Without the clamp's pose, the curve's slide along the rod is flagged.
"""

import re

import cv2
import numpy as np
import pytest

from rodload.vision import RodTooThin, reconstruct, save_calibration
from rodload.vision._weak_stretches import epipolar_stretches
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


def test_a_stretch_bent_in_an_epipolar_plane_is_named():
    """An arc lying in the epipolar plane through both cameras' centres and a point of the
    working volume is flagged with its whole length; the same arc turned a quarter about
    its chord (bent across the plane) and a straight segment in the plane are not."""
    cams = sim.load_rig("paper").camera_set()
    a, b = cams[0].center, cams[1].center
    p = np.array([0.1, 0.0, -0.03])
    e1 = (b - a) / np.linalg.norm(b - a)
    normal = np.cross(p - a, b - a)
    normal /= np.linalg.norm(normal)
    e2 = np.cross(normal, e1)  # in the plane, across the baseline
    # 100 mm of arc turning 1 rad: sagitta 100 mm (1 - cos 0.5) = 12.2 mm, about 55 px at
    # 0.22 mm per px, far above EPIPOLAR_SAG_PX
    arc = _arc(p, e1, e2, 0.1, 1.0)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(arc, axis=0), axis=1))])
    flags = epipolar_stretches(cams, arc, s)
    assert len(flags) == 1, flags
    m = re.match(r"s = (\d+\.\d) to (\d+\.\d) mm lie within 10 degrees of an epipolar plane "
                 r"of views 'left', 'right', bent in it by (\d+\.\d) mm", flags[0])
    assert m, flags[0]
    assert float(m.group(1)) == 0.0 and abs(float(m.group(2)) - 1e3 * s[-1]) < 0.6
    sagitta = 1e3 * 0.1 * (1 - np.cos(0.5))
    assert abs(float(m.group(3)) - sagitta) < 0.1
    across = _arc(p, e1, normal, 0.1, 1.0)  # the same arc bent across the plane
    assert epipolar_stretches(cams, across, s) == []
    straight = p + np.outer(s, e1)
    assert epipolar_stretches(cams, straight, s) == []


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
