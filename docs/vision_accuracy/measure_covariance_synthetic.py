"""The calibration's covariance against a Monte-Carlo spread on synthetic corners.

Run from the repository's root: ``python docs/vision_accuracy/measure_covariance_synthetic.py
[--trials 300]`` (about half a second per trial). Two cameras 0.2 m apart (640 x 480 px,
f about 800 px, k1 -0.1) see a 9 x 6 board of 40 mm squares in 10 poses 0.65 to 0.85 m away,
and a world board; the corners are their exact projections plus Gaussian noise of 0.1 px per
coordinate, drawn afresh per trial (the poses fixed). Each trial is calibrated by
`calibrate_cameras_from_corners`; printed: per parameter the predicted std (the mean of the
trials' covariances) over the trials' std, the mean squared Mahalanobis distance of the
trials' vectors from their mean (about n (M - 1) / M when the covariance is right), and the
same for a joint bundle adjustment's covariance (`measure_calibration_covariance.py`'s
`joint_covariance`), which the staged calibration does not reach.
"""

import argparse
import importlib.util
from pathlib import Path

import cv2
import numpy as np

from rodload.vision import CameraModel, Checkerboard
from rodload.vision._camera_calibration import _calibrate

BOARD = Checkerboard(9, 6, 0.04)
SIGMA = 0.1  # [px]


def _setup():
    K = np.array([[800.0, 0, 320], [0, 805, 240], [0, 0, 1]])
    dist = np.array([-0.1, 0.05, 1e-3, -5e-4, 0.0])
    R1 = cv2.Rodrigues(np.array([0, -0.11, 0]))[0]
    R2 = cv2.Rodrigues(np.array([0, 0.11, 0]))[0]
    cams = [CameraModel("a", (640, 480), K, dist, R1, [0, 0, 0]),
            CameraModel("b", (640, 480), K * [[1.01], [1.01], [1]], dist * 0.8, R2,
                        -R2 @ [0.2, 0, 0])]
    rng = np.random.default_rng(0)
    centre = BOARD.object_points.mean(0)
    poses = []
    for _ in range(10):
        R = cv2.Rodrigues(rng.normal(0, 0.25, 3))[0]
        t = np.array([0.1, 0, 0.75]) + rng.uniform(-1, 1, 3) * [0.06, 0.04, 0.1] - R @ centre
        poses.append((R, t))
    Rw = cv2.Rodrigues(np.array([0.4, 0.1, 0.0]))[0]
    world_pose = (Rw, np.array([0.1, 0, 0.75]) - Rw @ centre)
    clean = [[c.project(BOARD.object_points @ R.T + t) for c in cams] for R, t in poses]
    world = [c.project(BOARD.object_points @ world_pose[0].T + world_pose[1]) for c in cams]
    return cams, clean, world, world_pose


def main() -> None:
    """Calibrate the trials and print the comparison."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=300)
    args = parser.parse_args()
    path = Path(__file__).with_name("measure_calibration_covariance.py")
    spec = importlib.util.spec_from_file_location("measure_calibration_covariance", path)
    seeds_script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(seeds_script)
    cams, clean, world, world_pose = _setup()
    sizes = {c.name: c.image_size for c in cams}
    sets, joint = [], None
    for trial in range(args.trials):
        rng = np.random.default_rng(trial)
        corners = {c.name: [v[i] + rng.normal(0, SIGMA, v[i].shape) for v in clean]
                   for i, c in enumerate(cams)}
        seen = [(c.name, world[i] + rng.normal(0, SIGMA, world[i].shape))
                for i, c in enumerate(cams)]
        cameras, record = _calibrate(corners, sizes, BOARD, seen, world_pose, 3)
        sets.append(cameras)
        if joint is None:
            joint = seeds_script.joint_covariance(cameras, record)
    names = sets[0].calibration_names()
    X = np.array([s.calibration_vector() for s in sets])
    predicted = np.mean([s.covariance for s in sets], axis=0)
    empirical = np.cov(X.T)
    ratio = np.sqrt(np.diag(predicted) / np.diag(empirical))
    ratio_joint = np.sqrt(np.diag(joint) / np.diag(empirical))
    print(f"{args.trials} trials, {len(names)} parameters, noise {SIGMA} px")
    print(f"{'parameter':10s} {'seeds std':>10s} {'staged/trials':>14s} {'joint/trials':>13s}")
    for i, name in enumerate(names):
        print(f"{name:10s} {np.sqrt(empirical[i, i]):10.4g} {ratio[i]:14.3f} "
              f"{ratio_joint[i]:13.3f}")
    d = X - X.mean(0)
    n, M = len(names), len(sets)
    for label, C in (("staged", predicted), ("joint", joint)):
        m2 = np.einsum("ij,jk,ik->i", d, np.linalg.inv(C), d)
        median = np.median(np.sqrt(np.diag(C) / np.diag(empirical)))
        print(f"{label}: std ratio median {median:.3f}"
              f", mean squared Mahalanobis distance {m2.mean():.1f} (expected "
              f"{n * (M - 1) / M:.1f})")


if __name__ == "__main__":
    main()
