"""The calibration's covariance against its error, in the parameters and in the tip wrench.

Run from the repository's root: ``python docs/vision_accuracy/measure_calibration_wrench.py
[--seeds 10] [--wrench-seeds 10] [--images DIR] [--cache DIR]``. Each seed's boards are
rendered by ``sim.render_calibration_views(paper rig, seed=seed)`` (poses and noise per
seed; about 40 s per seed) and their corners kept in DIR (default
``/tmp/rodload-calibration-seeds/corners``, one ``seedNNN.npz`` each, with the true board
poses); then calibrated from the corners (`calibrate_cameras_from_corners`) under both
error models of `calibration_covariance` (``"white"``, ``"view offset"``). Printed:

- per seed and model, the squared Mahalanobis distance of the calibration's error against
  the rig's true cameras (about n = 30 when the covariance describes the error), and over
  the seeds the per-parameter RMS of the error in predicted std (about 1);
- the same with tau_w set to the RMS of the world board's true offsets (the mean of its
  corners' true errors per camera): what the "view offset" model gives when it knows the
  offset's size, a diagnosis (the truth is not there in a calibration);
- the decomposition of each seed's first-order error ``A e`` (e the corners' true errors,
  detected minus the true cameras' projections) into the board views' and the world
  board's parts, each as a squared Mahalanobis distance under the white model;
- for the first ``--wrench-seeds`` seeds, the wrench of the image fit
  (`fit_rod_to_centrelines`, restarted from its own state until its chi-square stops
  falling) of the rod images in DIR/{left,right}.png through the calibrated cameras, minus
  the image fit through the true cameras started from that fit's state (the image fit has
  more than one minimum on these images: comparing the two in the same minimum measures the
  calibration's effect), in units of ``ImageFit.covariance_calibration``'s std, per
  component and as RMS over the seeds, for both error models.
"""

import argparse
from pathlib import Path

import cv2
import numpy as np

import sim
from rodload import load_rod
from rodload.vision import (
    CameraSet,
    Checkerboard,
    centreline_from_image,
    find_board_corners,
    fit_rod_to_centrelines,
)
from rodload.vision._calibration import world_board_corners
from rodload.vision._calibration_covariance import calibration_covariance, calibration_sensitivity
from rodload.vision._camera_calibration import _calibrate
from rodload.vision._estimate_images import _quick_start

GRAVITY = np.array([0.0, 0.0, -9.81])


def _corners(rig, board, seed, cache):
    """One seed's corners (rendered and found, or read back), sizes, world corners, truth."""
    path = cache / f"seed{seed:03d}.npz"
    if not path.exists():
        v = sim.render_calibration_views(rig, seed=seed)
        d = {}
        for n in rig.names:
            for k, img in enumerate(v.views[n]):
                c = find_board_corners(img, board)
                missing = np.full((len(board.object_points), 2), np.nan)
                d[f"c_{n}_{k}"] = missing if c is None else c
            d[f"size_{n}"] = np.array(v.views[n][0].shape[::-1])
        for n, c in world_board_corners(v.world, board):
            d[f"w_{n}"] = c
        d["world_R"], d["world_t"] = v.world_pose
        d["poses_R"] = np.array([R for R, _ in v.poses])
        d["poses_t"] = np.array([t for _, t in v.poses])
        np.savez(path, **d)
    d = np.load(path)
    n_views = len(d["poses_R"])
    corners = {n: [None if np.isnan(d[f"c_{n}_{k}"]).any() else d[f"c_{n}_{k}"]
                   for k in range(n_views)] for n in rig.names}
    sizes = {n: tuple(int(x) for x in d[f"size_{n}"]) for n in rig.names}
    world = [(n, d[f"w_{n}"]) for n in rig.names if f"w_{n}" in d]
    return d, corners, sizes, world


def _true_errors(true, board, d, corners, world):
    """The corners' errors against the true cameras, in `calibration_sensitivity`'s y order."""
    def project(cam, R, t):
        return cv2.projectPoints(board.object_points, cv2.Rodrigues(cam.R @ R)[0],
                                 cam.R @ t + cam.t, cam.K, cam.dist)[0].reshape(-1)

    e = [c.ravel() - project(cam, d["poses_R"][k], d["poses_t"][k])
         for cam in true for k, c in enumerate(corners[cam.name]) if c is not None]
    n_boards = sum(len(x) for x in e)
    e += [c.ravel() - project(true[true.names.index(n)], d["world_R"], d["world_t"])
          for n, c in world]
    return np.concatenate(e), n_boards


def _converged_fit(cams, lines, rod, start, distant):
    """The image fit restarted from its own state until chi-square falls by < 1e-4."""
    f = fit_rod_to_centrelines(cams, lines, rod, start=start, gravity=GRAVITY,
                               distant_start=distant)
    for _ in range(10):
        f2 = fit_rod_to_centrelines(cams, lines, rod, start=f.state, gravity=GRAVITY)
        done = f2.chi2 > f.chi2 * (1 - 1e-4)
        f = f2 if f2.chi2 < f.chi2 else f
        if done:
            break
    return f


def main() -> None:
    """Calibrate each seed under both error models and print the comparison."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--wrench-seeds", type=int, default=10)
    parser.add_argument("--images", default="/tmp/work/work/images")
    parser.add_argument("--rod", default="scenarios/rods/paper_sim.toml")
    parser.add_argument("--cache", default="/tmp/rodload-calibration-seeds/corners")
    args = parser.parse_args()
    cache = Path(args.cache)
    cache.mkdir(parents=True, exist_ok=True)
    rig = sim.load_rig("paper")
    board = Checkerboard(rig.board.columns, rig.board.rows, rig.board.square)
    true = rig.camera_set()
    truth, names = true.calibration_vector(), true.calibration_names()
    models = ("white", "view offset")
    oracle = "view offset, tau_w of the true offsets"  # a diagnosis, not an estimator
    z = {m: [] for m in (*models, oracle)}
    m2 = {m: [] for m in (*models, oracle)}
    zw = {m: [] for m in models}
    rod = load_rod(args.rod)
    imgs = [cv2.imread(str(Path(args.images) / f"{n}.png"), cv2.IMREAD_GRAYSCALE)
            for n in true.names]
    lines = [centreline_from_image(im, None, view=n) for n, im in zip(true.names, imgs,
                                                                        strict=True)]
    for seed in range(args.seeds):
        d, corners, sizes, world = _corners(rig, board, seed, cache)
        cams, record = _calibrate(corners, sizes, board, world, (d["world_R"], d["world_t"]),
                                  3)
        dx = cams.calibration_vector() - truth
        A, _, _ = calibration_sensitivity(record)
        e, n_boards = _true_errors(true, board, d, corners, world)
        world_offsets = e[n_boards:].reshape(len(world), -1, 2).mean(1)
        cov, wstd = {}, None
        line = f"seed {seed:3d}: Mahalanobis^2"
        for m in (*models, oracle):
            if m == oracle:
                cov[m], _, _ = calibration_covariance(
                    record, "view offset", float(np.sqrt(np.mean(world_offsets**2))))
            else:
                cov[m], _, ws = calibration_covariance(record, m)
                wstd = ws if ws is not None else wstd
            z[m].append(dx / np.sqrt(np.diag(cov[m])))
            m2[m].append(float(dx @ np.linalg.solve(cov[m], dx)))
            line += f"  {m} {m2[m][-1]:6.1f}"
        parts = [A[:, :n_boards] @ e[:n_boards], A[:, n_boards:] @ e[n_boards:]]
        line += "   first-order error's parts, boards / world board:"
        for m in (*models, oracle):
            line += (f" {m} {parts[0] @ np.linalg.solve(cov[m], parts[0]):5.1f} / "
                     f"{parts[1] @ np.linalg.solve(cov[m], parts[1]):5.1f};")
        line += (" "
                 + f"tau_boards {wstd['board offset']:.4f} px, s_world {wstd['world']:.4f} px, "
                 f"tau_world {wstd['world offset']:.4f} px")
        print(line, flush=True)
        if seed >= args.wrench_seeds:
            continue
        start = _quick_start(lines, cams, rod, GRAVITY, np.zeros(3), np.array([1.0, 0, 0]), 50)
        fc = _converged_fit(cams, lines, rod, start, True)
        ft = _converged_fit(true, lines, rod, fc.state, False)
        out = (f"           wrench (calibrated - true) / calibration std, chi2 {fc.chi2:.1f} "
               f"/ {ft.chi2:.1f}:")
        for m in models:
            fm = fit_rod_to_centrelines(CameraSet(tuple(cams), cams.notes, cov[m]), lines, rod,
                                        start=fc.state, gravity=GRAVITY)
            zw[m].append((fc.wrench - ft.wrench) / np.sqrt(np.diag(fm.covariance_calibration)))
            out += f"  {m} {np.array2string(zw[m][-1], precision=2)}"
        print(out, flush=True)
    n, n_seeds = len(names), len(m2["white"])
    for m in (*models, oracle):
        r = np.sqrt(np.mean(np.array(z[m]) ** 2, axis=0))
        print(f"{m}: {n_seeds} seeds, mean squared Mahalanobis distance {np.mean(m2[m]):.1f} "
              f"(expected n = {n}); error / predicted std RMS over all "
              f"{np.sqrt(np.mean(np.array(z[m]) ** 2)):.2f}, per parameter median "
              f"{np.median(r):.2f}, {r.min():.2f} ({names[int(np.argmin(r))]}) to "
              f"{r.max():.2f} ({names[int(np.argmax(r))]})")
        if zw.get(m):
            w = np.array(zw[m])
            print(f"   wrench over {len(w)} seeds, RMS of (calibrated - true) / calibration std"
                  f" per component (fx, fy, fz, mx, my, mz): "
                  f"{np.array2string(np.sqrt(np.mean(w**2, axis=0)), precision=2)}, all "
                  f"{np.sqrt(np.mean(w**2)):.2f}")


if __name__ == "__main__":
    main()
