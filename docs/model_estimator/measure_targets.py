"""The "model" estimator's targets (docs/estimator.md), measured over the API (not the study).

Cases: the noise-window sensitivity shapes (scenarios/sensitivity_noise_window.toml: the
paper's simulated rod, loads planar-2 and 3d-2, 25 to 200 points, independent Gaussian noise
5 to 100 um, clamp known) and the Fig. 9 steel cantilever (scenarios/fig9_internal_moments.toml,
50 points, 5 and 20 um). Ground truth: Exudyn (`sim.solve_rod`, default elements), as in the
study; noise seeded with default_rng(seed), seeds 0 to SEEDS - 1. Per cell: the root mean
square force and moment error of `model` (sigma given, as a points file's std would) and of
`kirchhoff` (default window), the Cramer-Rao bound's expected errors (`tip_wrench_bound` on
the Kirchhoff model's shape of the same tip wrench), their ratio, the flagged fraction and
the median CPU time of a fit.

Run: PYTHONPATH=. OMP_NUM_THREADS=1 python docs/model_estimator/measure_targets.py [SEEDS]
"""

import sys
import time
from pathlib import Path

import numpy as np

import rodload
import sim

ROOT = Path(__file__).parents[2]
SEEDS = int(sys.argv[1]) if len(sys.argv) > 1 else 20
GRAVITY = np.array([0.0, 0.0, -9.81])
CELLS = [
    ("planar-2", "paper_sim", (0.4, 0.0, 0.7), (0.0, -0.03, 0.0), [25, 50, 100, 200],
     [5e-6, 1e-5, 2e-5, 5e-5, 1e-4]),
    ("3d-2", "paper_sim", (0.3, -1.0, 0.6), (-0.05, 0.06, 0.02), [25, 50, 100, 200],
     [5e-6, 1e-5, 2e-5, 5e-5, 1e-4]),
    ("fig9 tip-0.24N", "steel_cantilever", (0.0, 0.0, -0.24), (0.0, 0.0, 0.0), [50],
     [5e-6, 2e-5]),
]


def rms(errors: np.ndarray) -> float:
    """Root mean square of the error vectors' norms, errors of shape (seeds, 3)."""
    return float(np.sqrt(np.mean(np.sum(errors**2, axis=1))))


def main() -> None:
    """Print the table of every cell and the worst ratio per shape and noise."""
    print(f"seeds per cell: {SEEDS}")
    print("| shape | n | noise um | model F rms / CRB | model M rms / CRB | CRB F % | model F % "
          "| kirchhoff F % | flagged | ms a fit |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    worst = {}
    for name, rod_name, force, moment, counts, noises in CELLS:
        rod = rodload.load_rod(ROOT / "scenarios" / "rods" / f"{rod_name}.toml")
        force, moment = np.array(force), np.array(moment)
        eq = sim.solve_rod(rod, force, moment, GRAVITY)
        for n in counts:
            exact = eq.sample(n).positions
            for sigma in noises:
                bound = rodload.tip_wrench_bound(rod, sigma, force, moment, GRAVITY, n_points=n)
                model, kirch, flagged, times = [], [], 0, []
                for seed in range(SEEDS):
                    points = exact + np.random.default_rng(seed).normal(0, sigma, exact.shape)
                    t0 = time.process_time()
                    est = rodload.estimate_tip_wrench(points, rod, GRAVITY, method="model",
                                                      noise=sigma)
                    times.append(time.process_time() - t0)
                    model.append(est.wrench - np.r_[force, moment])
                    flagged += bool(est.flags)
                    k = rodload.estimate_tip_wrench(points, rod, GRAVITY, method="kirchhoff")
                    kirch.append(k.wrench - np.r_[force, moment] if k else np.full(6, np.nan))
                model, kirch = np.array(model), np.array(kirch)
                f_ratio = rms(model[:, :3]) / bound.force_error
                m_ratio = rms(model[:, 3:]) / bound.moment_error if np.any(moment) else np.nan
                fn = np.linalg.norm(force)
                key = (name, sigma)
                worst[key] = max(worst.get(key, 0.0), f_ratio)
                print(f"| {name} | {n} | {sigma * 1e6:g} | {f_ratio:.3f} | {m_ratio:.3f} "
                      f"| {100 * bound.force_error / fn:.3g} | {100 * rms(model[:, :3]) / fn:.3g} "
                      f"| {100 * rms(kirch[:, :3]) / fn:.3g} | {flagged}/{SEEDS} "
                      f"| {1e3 * np.median(times):.1f} |", flush=True)
    print("\nworst force rms / CRB per shape and noise (over point counts):")
    for (name, sigma), ratio in worst.items():
        print(f"  {name} {sigma * 1e6:g} um: {ratio:.3f}")


if __name__ == "__main__":
    main()
