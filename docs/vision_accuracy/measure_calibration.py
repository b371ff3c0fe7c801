"""The calibration's share of the curve method's point error (docs/vision.md, "Accuracy").

Run from the repository's root: ``python docs/vision_accuracy/measure_calibration.py``
(about a minute). The paper rig is calibrated from its rendered boards as the studies do
(`scenarios._measure.calibration`, cached); then:

1. 300 points drawn uniformly in the working volume (x 0 to 0.26 m, y and z -0.15 to
   0.15 m) are projected by the true cameras and triangulated by the calibrated ones: the
   calibration's own 3D error, whole and after the best rigid motion (what the world
   board's registration adds is a motion of the whole frame);
2. the world board's corners found (`find_board_corners`) in six renderings with fresh
   sensor noise, against their true projections: per-frame mean offset, and the RMS per
   corner of the six frames' average (noise averages out of it, a bias does not).
"""

import numpy as np

import sim
from rodload import vision
from rodload.vision._multiview import triangulate
from scenarios import _measure as M
from sim._boards import _board_image, board_corners_world
from sim._render import RenderOptions

MEASUREMENT = {"kind": "stereo", "rig": "paper", "resolution": 1.0, "stereo_angle": None}


def main() -> None:
    """Print the two measurements of the module docstring."""
    rig = sim.load_rig("paper")
    true, calibrated = rig.camera_set(), M.calibration(MEASUREMENT)
    points = np.random.default_rng(1).uniform([0, -0.15, -0.15], [0.26, 0.15, 0.15], (300, 3))
    seen = np.array([triangulate(calibrated.cameras, [c.project(p) for c in true.cameras])[0]
                     for p in points])
    whole = np.sqrt(np.mean(np.sum((seen - points) ** 2, axis=1)))
    moved = M.rigidly_aligned(seen, points)
    shape = np.sqrt(np.mean(np.sum((moved - points) ** 2, axis=1)))
    print(f"calibrated triangulation, 300 points: {1e6 * whole:.1f} um RMS, "
          f"{1e6 * shape:.1f} um after the best rigid motion")

    views = sim.render_calibration_views(rig, n_views=1, seed=0)
    board = vision.Checkerboard(views.board.columns, views.board.rows, views.board.square)
    rng = np.random.default_rng(5)
    for name, cam in zip(rig.names, rig.cameras, strict=True):
        truth = cam.project(board_corners_world(views.board, views.world_pose))
        errors = np.array([vision.find_board_corners(
            _board_image(cam, views.board, views.world_pose, RenderOptions(), rng), board)
            - truth for _ in range(6)])
        offsets = ", ".join(f"({x:+.4f}, {y:+.4f})" for x, y in errors.mean(axis=1))
        single = np.sqrt(np.mean(np.sum(errors**2, axis=2)))
        averaged = np.sqrt(np.mean(np.sum(errors.mean(axis=0) ** 2, axis=1)))
        print(f"world board, {name}: mean offset per frame [px] {offsets}; RMS per corner "
              f"{single:.4f} px in one frame, {averaged:.4f} px averaged over six")


if __name__ == "__main__":
    main()
