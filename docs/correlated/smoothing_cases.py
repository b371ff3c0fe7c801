import glob
import sys
import time

import numpy as np

import rodload
import sim
from rodload._correlated import smoothing_statistic
from tests.test_estimate_groundtruth import LOADS_3D, LOADS_PLANAR, ROD, G

rng = np.random.default_rng(2024)
res = []
t0 = time.time()
for solver in (sys.argv[1],):
    for i, (f, m) in enumerate(LOADS_3D[:3] + LOADS_PLANAR[:3]):
        g = G if i < 3 else np.zeros(3)
        eq = sim.solve_rod(ROD, f, m, g, solver=solver)
        for n in (25, 50, 100, 200):
            p = eq.sample(n).positions
            for s, seed in [(0, 0)] + [
                (a, b) for a in (5e-6, 20e-6, 50e-6, 100e-6) for b in (0, 1)
            ]:
                q = p + rng.normal(0, s, p.shape) if s else p
                est = rodload.estimate_tip_wrench(q, ROD, g)
                ratio, rho, sig = smoothing_statistic(q, ROD, g, start=est.wrench if est else None)
                res.append((solver, i, n, s, ratio, rho))
                print(
                    solver,
                    i,
                    n,
                    s,
                    seed,
                    f"ratio {ratio:.3g} rho {rho:.3g} sig/L {sig / ROD.length:.3g}",
                    flush=True,
                )
for f in (
    sorted(glob.glob("/tmp/rodload_correlated_cases/*.npz")) if sys.argv[1] == "exudyn" else []
):
    d = np.load(f)
    L, r, E, Gm, rho_ = d["rod"]
    rod = rodload.Rod(L, r, E, Gm, rho_)
    ratio, rho, sig = smoothing_statistic(d["points"], rod, d["gravity"])
    print(
        f.split("/")[-1], f"rec ratio {ratio:.3g} rho {rho:.3g} sig/L {sig / L:.3g}", flush=True
    )
print(time.time() - t0)
