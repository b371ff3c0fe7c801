"""The calibration's covariance against the spread of calibrations (docs/vision.md).

Run from the repository's root: ``python docs/vision_accuracy/measure_calibration_covariance.py
[--seeds 30] [--cache DIR]`` (about 15 s per seed on one core, after a minute of rendering).
The paper rig's 16 board poses and its world board (`sim.calibration_plan`, seed 0, as
`sim.render_calibration_views` places them) are rendered once; each seed draws fresh sensor
noise on them (`sim._render.finish_image`), and `rodload.vision.calibrate_cameras`
calibrates, writing its covariance. Printed: per parameter the predicted std (the mean of
the seeds' covariances) over the seeds' std; the mean squared Mahalanobis distance of the
seeds' calibration vectors from their mean under the predicted covariance (about n (M - 1)
/ M for n parameters and M seeds when the covariance is right); and the seeds' mean against
the rig's true cameras, in predicted standard deviations (a bias the noise does not explain:
the corner detection's on the oblique world board, docs/vision.md "Accuracy"). Each seed's
calibration is kept in the cache folder (default ``/tmp/rodload-calibration-seeds``) and read
back on a second run.
"""

import argparse
import time
from pathlib import Path

import numpy as np

import sim
from rodload import vision
from sim._boards import WORLD_BOARD_ROTATION, calibration_plan, render_board_radiance
from sim._render import RenderOptions, finish_image


def _radiance(rig):
    """The noise-free radiance of every board view and of the world board, per camera."""
    board = rig.board
    options = RenderOptions()
    plan = calibration_plan(rig, board, 16, seed=0)
    rotation = (WORLD_BOARD_ROTATION if rig.world_board_rotation is None
                else rig.world_board_rotation)
    origin = rig.world_board_origin
    if origin is None:  # as sim.render_calibration_views places it
        centre = np.array([(board.columns - 1) / 2, (board.rows - 1) / 2, 0]) * board.square
        origin = np.round(rig.fixation - rotation @ centre, 3)
    world_pose = (rotation, np.asarray(origin, dtype=float))
    views = {name: [render_board_radiance(cam, board, pose, options) if k in seen else None
                    for pose, seen in plan]
             for k, (name, cam) in enumerate(zip(rig.names, rig.cameras, strict=True))}
    world = {name: render_board_radiance(cam, board, world_pose, options)
             for name, cam in zip(rig.names, rig.cameras, strict=True)}
    return views, world, world_pose


def _finish(img, options, rng):
    rows, cols = np.nonzero(img != np.float32(options.background))
    roi = (int(cols.min()), int(rows.min()), int(cols.max()), int(rows.max()))
    return finish_image(img, options, rng, roi=roi)


def main() -> None:
    """Calibrate each seed (or read it from the cache) and print the comparison."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=30)
    parser.add_argument("--cache", default="/tmp/rodload-calibration-seeds")
    args = parser.parse_args()
    cache = Path(args.cache)
    cache.mkdir(parents=True, exist_ok=True)
    rig = sim.load_rig("paper")
    board = vision.Checkerboard(rig.board.columns, rig.board.rows, rig.board.square)
    options = RenderOptions()
    radiance, sets, times = None, [], []
    for seed in range(args.seeds):
        path = cache / f"seed{seed:03d}.json"
        if not path.exists():
            if radiance is None:
                radiance = _radiance(rig)
            views, world, world_pose = radiance
            rng = np.random.default_rng(1000 + seed)
            noisy = {n: [None if img is None else _finish(img, options, rng) for img in imgs]
                     for n, imgs in views.items()}
            noisy_world = {n: _finish(img, options, rng) for n, img in world.items()}
            start = time.process_time()
            cams = vision.calibrate_cameras(noisy, board, noisy_world,
                                            world_board_pose=world_pose)
            times.append(time.process_time() - start)
            vision.save_calibration(path, cams)
        sets.append(vision.load_calibration(path))
    names = sets[0].calibration_names()
    X = np.array([s.calibration_vector() for s in sets])
    predicted = np.mean([s.covariance for s in sets], axis=0)
    empirical = np.cov(X.T)
    ratio = np.sqrt(np.diag(predicted) / np.diag(empirical))
    if times:
        print(f"calibrate_cameras (16 views x 2 cameras + world board, 2560 x 1920 px): "
              f"{np.mean(times):.1f} s CPU per calibration over {len(times)}")
    truth = rig.camera_set()
    bias = None
    if truth.calibration_names() == names:
        bias = (X.mean(0) - truth.calibration_vector()) / np.sqrt(np.diag(predicted))
    print(f"{len(sets)} seeds, {len(names)} parameters")
    print(f"{'parameter':12s} {'predicted std':>14s} {'seeds std':>12s} {'ratio':>7s}"
          + (f" {'mean - truth [pred. std]':>25s}" if bias is not None else ""))
    for i, name in enumerate(names):
        print(f"{name:12s} {np.sqrt(predicted[i, i]):14.4g} {np.sqrt(empirical[i, i]):12.4g} "
              f"{ratio[i]:7.3f}" + (f" {bias[i]:25.2f}" if bias is not None else ""))
    d = X - X.mean(0)
    m2 = np.einsum("ij,jk,ik->i", d, np.linalg.inv(predicted), d)
    n, M = len(names), len(sets)
    print(f"std ratio predicted / seeds: median {np.median(ratio):.3f}, min {ratio.min():.3f}"
          f" ({names[int(np.argmin(ratio))]}), max {ratio.max():.3f} "
          f"({names[int(np.argmax(ratio))]}); its sampling error with {M} seeds: "
          f"+-{1 / np.sqrt(2 * (M - 1)):.3f} (1 sigma)")
    print(f"mean squared Mahalanobis distance from the seeds' mean: {m2.mean():.1f} "
          f"(expected n (M - 1) / M = {n * (M - 1) / M:.1f} for n = {n}, M = {M})")
    spread = np.array([s.notes["residual_std"][c] for s in sets for c in s.names])
    print(f"corner residual std per coordinate: {spread.min():.4f} to {spread.max():.4f} px")


if __name__ == "__main__":
    main()
