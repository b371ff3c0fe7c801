"""How well the image fit's 95 % intervals hold on random shapes (docs/image_fit.md).

Random tip wrenches (seeded) on the paper's simulated rod, the Kirchhoff solver's shapes
(the fit's own model: the numbers measure the images, not the model), rendered grey (sensor
noise and blur) or as silhouettes, seen through the rig's true cameras; the image fit with
the default clamp prior. Prints per rig and image kind: the cases, the failures, the RMS of
(estimate - truth) / std per component and the share of components inside the 95 % interval.

    python docs/image_fit/measure_intervals.py [--cases 12] [--seed 11]
"""

import argparse

import numpy as np

import sim
from rodload import load_rod
from rodload.vision import estimate_from_images

FLAT = sim.RenderOptions(ambient=1.0, specular=0.0, noise=False, blur_sigma=0.0)


def images(rig, points, radius, kind, seed):
    """One grey image (sensor noise, blur) or silhouette of the rod per camera."""
    if kind == "grey":
        return sim.render_views(rig, points, radius, seed=seed)
    out = []
    for cam in rig.cameras:
        im = sim.render_rod(cam, points, radius, FLAT)
        out.append(np.where(im > 0.5 * (im.min() + im.max()), 255, 0).astype(np.uint8))
    return out


def main():
    """The interval check over random wrenches, per rig and image kind."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=int, default=12)
    parser.add_argument("--seed", type=int, default=11)
    args = parser.parse_args()
    rod = load_rod("scenarios/rods/paper_sim.toml")
    for rig_name in ("paper", "biplane"):
        rig = sim.load_rig(rig_name)
        cams = rig.camera_set()
        for kind in ("grey", "silhouette"):
            rng = np.random.default_rng(args.seed)
            z, failures = [], []
            for k in range(args.cases):
                force = rng.uniform(-0.6, 0.6, 3)
                moment = rng.uniform(-0.03, 0.03, 3)
                try:
                    eq = sim.solve_rod(rod, force=force, moment=moment, gravity=(0, 0, -9.81),
                                       solver="kirchhoff")
                    ims = images(rig, eq.sample(4001).positions, rod.radius, kind, k)
                    est = estimate_from_images(ims, cams, rod, extensible=False)
                except (ValueError, sim.SolverDidNotConverge) as exc:
                    failures.append(f"case {k}: {type(exc).__name__}: {str(exc)[:120]}")
                    continue
                z.append((est.wrench - np.concatenate([force, moment])) / est.std)
            z = np.array(z)
            print(f"{rig_name} {kind}: {len(z)} fits of {args.cases} ({len(failures)} failed)")
            if len(z):
                print("  RMS z (fx fy fz mx my mz):", np.round(np.sqrt(np.mean(z**2, 0)), 2))
                print("  inside 95 %:", np.round(np.mean(np.abs(z) < 1.96, 0), 2),
                      f"all components: {np.mean(np.abs(z) < 1.96):.3f}")
            for f in failures:
                print("  ", f)


if __name__ == "__main__":
    main()
