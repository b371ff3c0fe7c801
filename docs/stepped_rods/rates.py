"""kirchhoff on random stepped rods: the bias correction's rates from kappa and tau or from B.

Run from the project's folder: ``python docs/stepped_rods/rates.py [RODS] [SEED]``.
Ground truth: the Kirchhoff solver. Each rod has 2 to 4 sections (radius ratio 0.6 to 0.95 a
step, 0.2 to 0.35 m), a random 3D tip wrench (force 0.3 to 1.5 mean EI / L^2, moment up to
mean EI / L) and self-weight. Prints, at 50 and 100 exact points, the mean and largest force
error of the rates from kappa and tau everywhere ("scalar"), from the bending vector on every
section ("vector"), and as the estimator takes them (`_bending_vector`: "estimator").
"""

import sys

import numpy as np

import rodload._estimate_curvature as ec
import sim
from rodload import Rod, RodSection, estimate_tip_wrench

RODS = int(sys.argv[1]) if len(sys.argv) > 1 else 60
SEED = int(sys.argv[2]) if len(sys.argv) > 2 else 1
G = np.array([0.0, 0.0, -9.81])
CFRP = dict(young_modulus=81e9, shear_modulus=32e9, density=2000.0)
RULES = {"scalar": lambda rod, n_points, k: False,
         "vector": lambda rod, n_points, k: True,
         "estimator": ec._bending_vector}


def random_rod(rng):
    """2 to 4 sections, each thinner than the one before it."""
    count = int(rng.integers(2, 5))
    lengths = rng.uniform(0.4, 1.0, count)
    lengths *= rng.uniform(0.2, 0.35) / lengths.sum()
    radii = rng.uniform(0.5e-3, 0.9e-3) * np.cumprod(np.r_[1, rng.uniform(0.6, 0.95, count - 1)])
    return Rod(sections=[RodSection(float(a), float(r), **CFRP)
                         for a, r in zip(lengths, radii, strict=True)])


def main():
    """Print each rule's mean and largest force error at 50 and 100 points."""
    rng = np.random.default_rng(SEED)
    errors = {}
    for _ in range(RODS):
        rod = random_rod(rng)
        ei, length = rod.mean_bending_stiffness, rod.length
        f, m = rng.normal(size=3), rng.normal(size=3)
        force = f / np.linalg.norm(f) * rng.uniform(0.2, 1) * 1.5 * ei / length**2
        moment = m / np.linalg.norm(m) * rng.uniform(0, 1) * ei / length
        eq = sim.solve_rod(rod, force, moment, G, solver="kirchhoff")
        for n in (50, 100):
            points = eq.sample(n).positions
            for name, rule in RULES.items():
                ec._bending_vector = rule
                est = estimate_tip_wrench(points, rod, G, method="kirchhoff")
                err = np.linalg.norm(est.force - force) / np.linalg.norm(force)
                errors.setdefault((n, name), []).append(100 * err)
    ec._bending_vector = RULES["estimator"]
    for (n, name), v in sorted(errors.items()):
        print(f"{n} points, {name:9s}: {len(v)} rods, mean force error {np.mean(v):.3g} %, "
              f"largest {np.max(v):.3g} %")


if __name__ == "__main__":
    main()
