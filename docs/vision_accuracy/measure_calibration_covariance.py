"""The calibration's covariance against the spread of calibrations (docs/vision.md).

Run from the repository's root: ``python docs/vision_accuracy/measure_calibration_covariance.py
[--seeds 30] [--mode noise|poses] [--cache DIR]``. Each seed is calibrated by
`rodload.vision.calibrate_cameras` from the paper rig's rendered boards (16 views and the
world board, full resolution), which writes its covariance:

- ``--mode noise`` (default): the 16 board poses and the world board of
  `sim.render_calibration_views` (seed 0) rendered once, fresh sensor noise per seed
  (`sim._render.finish_image`; about a minute of rendering, then the noise and a
  calibration per seed).
  Printed: per parameter the predicted std (the mean of the seeds' covariances) over the
  seeds' std; the mean squared Mahalanobis distance of the seeds' calibration vectors from
  their mean under the predicted covariance (about n (M - 1) / M for n parameters and M seeds
  when the covariance describes the spread); and, on seed 0, the covariance a joint bundle
  adjustment of the same corners would have (`joint_covariance`).
- ``--mode poses``: ``sim.render_calibration_views(rig, seed=seed)``, poses and noise drawn
  per seed, as `rodload render-calibration --seed` and the studies' calibration cache make
  them (about 40 s of rendering per seed).

Both print each seed's error against the rig's true cameras in its own predicted standard
deviations (RMS over the seeds per parameter, about 1 when the covariance describes the
error) and the mean squared Mahalanobis distance from the truth (about n). Each seed's
calibration is kept in DIR/MODE (default ``/tmp/rodload-calibration-seeds``) and read back on
a second run.
"""

import argparse
import time
from pathlib import Path

import cv2
import numpy as np

import sim
from rodload import vision
from rodload.vision._calibration_covariance import compose_poses, project_with_jacobian
from rodload.vision._camera_calibration import _calibrate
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


def _invert(pose):
    R = cv2.Rodrigues(pose[:3])[0]
    return np.concatenate([cv2.Rodrigues(R.T)[0].ravel(), -R.T @ pose[3:]])


def joint_covariance(cameras, record):
    """The covariance a joint bundle adjustment of the same corners would have.

    Gauss-Newton at the calibration's values: every camera's calibration vector and a
    board2world pose per view (at the first camera's own view of it), every board view's and
    the world board's corners at once, the board poses eliminated (Schur complement), each
    camera's corners weighted by its residual variance.
    """
    names, obj = record.names, record.object_points
    x = cameras.calibration_vector()
    n_intr = [4 + cam.dist.size for cam in cameras]  # then 6 for the pose, per camera
    start = np.cumsum([0, *(k + 6 for k in n_intr)])
    n_cam = start[-1]
    n_views = len(record.corners[names[0]])
    world2cam = {c: x[start[i] + n_intr[i] : start[i + 1]] for i, c in enumerate(names)}
    boards = {}
    for k in range(n_views):
        for c in names:
            if k in record.board_poses[c]:
                boards[k] = compose_poses([record.board_poses[c][k],
                                           _invert(world2cam[c])])[0]
                break
    n = n_cam + 6 * len(boards)
    col = {k: n_cam + 6 * v for v, k in enumerate(sorted(boards))}
    H = np.zeros((n, n))
    for i, c in enumerate(names):
        K, dist = cameras[i].K, cameras[i].dist
        w = 1 / cameras.notes["residual_std"][c] ** 2
        blocks = [(k, boards[k]) for k in sorted(boards) if record.corners[c][k] is not None]
        for k, board in blocks + [("world", None)]:
            if k == "world":
                if c not in [n for n, _ in record.world_corners]:
                    continue
                _, d_intr, (d_cam,) = project_with_jacobian(record.world_points,
                                                            [world2cam[c]], K, dist)
                J = np.zeros((len(d_intr), n))
            else:
                _, d_intr, (d_board, d_cam) = project_with_jacobian(obj, [board, world2cam[c]],
                                                                    K, dist)
                J = np.zeros((len(d_intr), n))
                J[:, col[k] : col[k] + 6] = d_board
            J[:, start[i] : start[i] + n_intr[i]] = d_intr
            J[:, start[i] + n_intr[i] : start[i + 1]] = d_cam
            H += w * J.T @ J
    # the world frame is fixed by the world board only: H is regular with it
    A, B, D = H[:n_cam, :n_cam], H[:n_cam, n_cam:], H[n_cam:, n_cam:]
    return np.linalg.inv(A - B @ np.linalg.solve(D, B.T))


def _finish(img, options, rng):
    rows, cols = np.nonzero(img != np.float32(options.background))
    roi = (int(cols.min()), int(rows.min()), int(cols.max()), int(rows.max()))
    return finish_image(img, options, rng, roi=roi)


def _noisy(radiance, seed, options):
    """Seed `seed`'s images: the radiance with fresh blur and sensor noise."""
    views, world, _ = radiance
    rng = np.random.default_rng(1000 + seed)
    noisy = {n: [None if img is None else _finish(img, options, rng) for img in imgs]
             for n, imgs in views.items()}
    return noisy, {n: _finish(img, options, rng) for n, img in world.items()}


def _joint_against_staged(rig, board, options, radiance):
    """Seed 0 calibrated again with its record: the joint covariance and the staged one."""
    from rodload.vision._calibration import world_board_corners

    if radiance is None:
        radiance = _radiance(rig)
    noisy, noisy_world = _noisy(radiance, 0, options)
    corners = {n: [None if img is None else vision.find_board_corners(img, board)
                   for img in imgs] for n, imgs in noisy.items()}
    sizes = {n: next(img for img in imgs if img is not None).shape[::-1]
             for n, imgs in noisy.items()}
    cams, record = _calibrate(corners, sizes, board, world_board_corners(noisy_world, board),
                              radiance[2], 3)
    return joint_covariance(cams, record), cams.covariance


def _seed_calibration(mode, seed, rig, board, options, radiance):
    """One seed's calibration and its CPU time: fixed poses and fresh noise, or both fresh."""
    if mode == "noise":
        noisy, noisy_world = _noisy(radiance, seed, options)
        world_pose = radiance[2]
    else:  # what `rodload render-calibration --seed` and the studies' cache render
        views = sim.render_calibration_views(rig, seed=seed)
        noisy, noisy_world, world_pose = views.views, views.world, views.world_pose
    start = time.process_time()
    cams = vision.calibrate_cameras(noisy, board, noisy_world, world_board_pose=world_pose)
    return cams, time.process_time() - start


def main() -> None:
    """Calibrate each seed (or read it from the cache) and print the comparison."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=30)
    parser.add_argument("--mode", choices=("noise", "poses"), default="noise",
                        help="noise: the same 16 poses, fresh sensor noise per seed; poses: "
                             "sim.render_calibration_views(seed), poses and noise per seed")
    parser.add_argument("--cache", default="/tmp/rodload-calibration-seeds")
    args = parser.parse_args()
    cache = Path(args.cache) / args.mode
    cache.mkdir(parents=True, exist_ok=True)
    rig = sim.load_rig("paper")
    board = vision.Checkerboard(rig.board.columns, rig.board.rows, rig.board.square)
    options = RenderOptions()
    radiance, sets, times = None, [], []
    for seed in range(args.seeds):
        path = cache / f"seed{seed:03d}.json"
        if not path.exists():
            if radiance is None and args.mode == "noise":
                radiance = _radiance(rig)
            cams, cpu = _seed_calibration(args.mode, seed, rig, board, options, radiance)
            times.append(cpu)
            vision.save_calibration(path, cams)
        sets.append(vision.load_calibration(path))
    names = sets[0].calibration_names()
    n, M = len(names), len(sets)
    X = np.array([s.calibration_vector() for s in sets])
    if times:
        print(f"calibrate_cameras (16 views x 2 cameras + world board, 2560 x 1920 px): "
              f"{np.mean(times):.1f} s CPU per calibration over {len(times)}")
    print(f"{M} seeds ({args.mode}), {n} parameters")
    spread = np.array([s.notes["residual_std"][c] for s in sets for c in s.names])
    print(f"corner residual std per coordinate: {spread.min():.4f} to {spread.max():.4f} px")
    # against the truth: each seed's error in its own predicted standard deviations
    truth = rig.camera_set().calibration_vector()
    z = np.array([(x - truth) / np.sqrt(np.diag(s.covariance)) for x, s in zip(X, sets,
                                                                               strict=True)])
    m2_truth = np.array([(x - truth) @ np.linalg.solve(s.covariance, x - truth)
                         for x, s in zip(X, sets, strict=True)])
    rms_z = np.sqrt(np.mean(z**2, axis=0))
    print("error against the rig's true cameras, in each seed's predicted std (RMS over "
          f"the seeds; 1 when the covariance is right): all {np.sqrt(np.mean(z**2)):.2f}, "
          f"median {np.median(rms_z):.2f}, {rms_z.min():.2f} ({names[int(np.argmin(rms_z))]}) "
          f"to {rms_z.max():.2f} ({names[int(np.argmax(rms_z))]}); mean squared Mahalanobis "
          f"distance from the truth {m2_truth.mean():.1f} (expected n = {n})")
    if args.mode == "poses":
        for i, name in enumerate(names):
            print(f"{name:12s} RMS error / predicted std {rms_z[i]:6.2f}")
        return
    # the spread over the noise: the seeds' std against the predicted one
    predicted = np.mean([s.covariance for s in sets], axis=0)
    empirical = np.cov(X.T)
    ratio = np.sqrt(np.diag(predicted) / np.diag(empirical))
    print(f"{'parameter':12s} {'predicted std':>14s} {'seeds std':>12s} {'ratio':>7s} "
          f"{'RMS error / predicted':>22s}")
    for i, name in enumerate(names):
        print(f"{name:12s} {np.sqrt(predicted[i, i]):14.4g} {np.sqrt(empirical[i, i]):12.4g} "
              f"{ratio[i]:7.3f} {rms_z[i]:22.2f}")
    d = X - X.mean(0)
    m2 = np.einsum("ij,jk,ik->i", d, np.linalg.inv(predicted), d)
    print(f"std ratio predicted / seeds: median {np.median(ratio):.3f}, min {ratio.min():.3f}"
          f" ({names[int(np.argmin(ratio))]}), max {ratio.max():.3f} "
          f"({names[int(np.argmax(ratio))]}); its sampling error with {M} seeds: "
          f"+-{1 / np.sqrt(2 * (M - 1)):.3f} (1 sigma)")
    print(f"mean squared Mahalanobis distance from the seeds' mean: {m2.mean():.1f} "
          f"(expected n (M - 1) / M = {n * (M - 1) / M:.1f} for n = {n}, M = {M})")
    joint, staged = _joint_against_staged(rig, board, options, radiance)
    print("a joint bundle adjustment's Gauss-Newton covariance (seed 0), its std against the "
          "staged one's and the seeds':")
    for i, name in enumerate(names):
        print(f"{name:12s} joint / staged {np.sqrt(joint[i, i] / staged[i, i]):7.3f}   "
              f"joint / seeds {np.sqrt(joint[i, i] / empirical[i, i]):7.3f}")
    m2j = np.einsum("ij,jk,ik->i", d, np.linalg.inv(joint), d)
    print(f"mean squared Mahalanobis distance under the joint covariance: {m2j.mean():.1f}")

if __name__ == "__main__":
    main()
