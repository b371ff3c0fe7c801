"""The estimators on stepped and tapered rods: exact points and 20 um noise (seeded).

Run from the project's folder: ``python docs/stepped_rods/measure.py [SHAPES] [DRAWS]``.
Ground truth: Exudyn (32 elements, Richardson). Prints, per rod, the mean force error of
each method on exact points (50 and 100 points, the rod's sections and the uniform rod of
the mean EI), and for `model` at 20 um noise (50 points) the force RMS error against the
Cramer-Rao bound and the share of components whose 95 % interval holds the true value.
"""

import sys

import numpy as np

import sim
from rodload import Rod, RodSection, estimate_tip_wrench, tip_wrench_bound

SHAPES = int(sys.argv[1]) if len(sys.argv) > 1 else 6
DRAWS = int(sys.argv[2]) if len(sys.argv) > 2 else 100
NOISE = 20e-6
G = np.array([0.0, 0.0, -9.81])
CFRP = dict(young_modulus=81e9, shear_modulus=32e9, density=2000.0)
RODS = {
    # a concentric-tube-like rod: stiff base, middle, soft tip, EI 9.3 : 3.1 : 1
    "three sections": Rod(sections=[RodSection(0.10, 0.75e-3, **CFRP),
                                     RodSection(0.09, 0.57e-3, **CFRP),
                                     RodSection(0.07, 0.43e-3, **CFRP)]),
    # one section, the radius 0.7 to 0.4 mm (EI 9.4 : 1 from the clamp to the tip)
    "tapered": Rod(sections=[RodSection(0.26, 0.7e-3, **CFRP, end_radius=0.4e-3)]),
}


def loads(rng, n):
    """3D tip wrenches: force 0.05 to 0.25 N, moment up to 0.01 N m, random directions."""
    out = []
    for _ in range(n):
        f, m = rng.normal(size=3), rng.normal(size=3)
        out.append((f / np.linalg.norm(f) * rng.uniform(0.05, 0.25),
                    m / np.linalg.norm(m) * rng.uniform(0.0, 0.01)))
    return out


def main():
    """Print each rod's errors, bound ratio and coverage over seeded loads."""
    rng = np.random.default_rng(20260421)
    for name, rod in RODS.items():
        uniform = rod.uniform_equivalent()
        exact = {}
        z_all, sq, bound_sq = [], [], []
        for force, moment in loads(rng, SHAPES):
            eq = sim.solve_rod(rod, force, moment, G, solver="exudyn")
            for n in (50, 100):
                points = eq.sample(n).positions
                for method in ("kirchhoff", "paper", "bspline", "model"):
                    for label, r in (("sections", rod), ("uniform mean EI", uniform)):
                        est = estimate_tip_wrench(points, r, G, method=method)
                        err = np.linalg.norm(est.force - force) / np.linalg.norm(force)
                        exact.setdefault((method, n, label), []).append(100 * err)
            points = eq.sample(50).positions
            bound = tip_wrench_bound(rod, NOISE, force, moment, G, n_points=50)
            bound_sq.append(bound.force_error**2)
            for _ in range(DRAWS):
                noisy = points + rng.normal(scale=NOISE, size=points.shape)
                est = estimate_tip_wrench(noisy, rod, G, method="model", noise=NOISE)
                z_all.append((est.wrench - np.concatenate([force, moment])) / est.std)
                sq.append(np.sum((est.force - force) ** 2))
        print(f"## {name}: EI at the clamp, the tip {rod.bending_stiffness_at(0.0):.3g}, "
              f"{rod.bending_stiffness_at(rod.length):.3g} N m^2, mean "
              f"{rod.mean_bending_stiffness:.3g}; {SHAPES} shapes")
        for (method, n, label), v in exact.items():
            print(f"exact, {n} points, {method:9s} {label:15s}: mean force error "
                  f"{np.mean(v):.3g} %, largest {np.max(v):.3g} %")
        z = np.array(z_all)
        inside = np.abs(z) <= 1.959964
        ratio = np.sqrt(np.mean(sq)) / np.sqrt(np.mean(bound_sq))
        print(f"model at {NOISE * 1e6:g} um, 50 points, {len(z)} estimates: force RMS / bound "
              f"{ratio:.3f}; 95 % intervals hold {100 * inside.mean():.2f} % of components "
              f"(per component {np.round(100 * inside.mean(axis=0), 1).tolist()})")


if __name__ == "__main__":
    main()
