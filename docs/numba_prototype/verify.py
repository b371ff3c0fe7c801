"""Check the numba prototype against rodload: forces, moments, covariance, condition, errors."""
# ruff: noqa: E402, E702  (sys.path is set before the imports; short checks on one line)
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
t0 = time.perf_counter()
from _setup import EI, GJ, ROD, L, bench_shapes, kernel, q

t_import = time.perf_counter() - t0
import numpy as np

import rodload

rod = ROD
s = np.linspace(0, rod.length, 50)
rng = np.random.default_rng(0)
shapes = [bench_shapes(1)[0]]
# 20 other noisy shapes: random planar/3D bends, other noise levels
rng2 = np.random.default_rng(1)
for _ in range(20):
    a, b, c = rng2.uniform(2, 10), rng2.uniform(-0.5, 0.5), rng2.uniform(-2, 2)
    th = a * s + c * s**2
    shp = np.stack([np.sin(th) / a, (1 - np.cos(th)) / a, b * s**2 + 0.1 * c * s**3], -1)
    R, _ = np.linalg.qr(rng2.normal(size=(3, 3)))
    shapes.append(shp @ R.T + rng2.normal(0, rng2.uniform(5e-6, 30e-6), (50, 3)))

t0 = time.perf_counter()
kernel.estimate(shapes[0], 4, False, L, EI, GJ, q, 0.002)
t_first_paper = time.perf_counter() - t0
t0 = time.perf_counter()
kernel.estimate(shapes[0], 4, True, L, EI, GJ, q, 0.002)
t_first_k = time.perf_counter() - t0
print(f"import {t_import:.2f}s first call paper {t_first_paper:.2f}s kirchhoff {t_first_k:.3f}s")

for method, kir in (("paper", False), ("kirchhoff", True)):
    worst_f = worst_m = worst_c = worst_cond = worst_res = 0.0
    for P in shapes:
        ref = rodload.estimate_tip_wrench(P, rod, method=method)
        st, wr, res, cond, cov, ratio = kernel.estimate(P, 4, kir, L, EI, GJ, q, 0.002)
        assert st == 0 and bool(ref), (st, ref)
        worst_f = max(worst_f, np.abs(wr[:3] - ref.force).max() / np.abs(ref.force).max())
        worst_m = max(worst_m, np.abs(wr[3:] - ref.moment).max() / np.abs(ref.moment).max())
        ref_cov = ref.residual_covariance
        worst_c = max(worst_c, np.abs(cov - ref_cov).max() / np.abs(ref_cov).max())
        worst_cond = max(worst_cond, abs(cond / ref.condition - 1))
        worst_res = max(worst_res, abs(res / ref.residual - 1))
    print(f"{method}: worst rel diff force {worst_f:.2e} moment {worst_m:.2e} cov {worst_c:.2e} "
          f"cond {worst_cond:.2e} residual {worst_res:.2e}")
    # batched agreement
    Ps = np.array(shapes)
    stb, wb, rb, cb, covb = kernel.estimate_batch(Ps, 4, kir, L, EI, GJ, q, 0.002)
    refs = rodload.estimate_tip_wrenches(Ps, rod, method=method)
    d = max(np.abs(wb[i] - r.wrench).max() / np.abs(r.wrench).max() for i, r in enumerate(refs))
    print(f"  batch vs rodload batch: worst rel {d:.2e}")
# singular / error cases
P = shapes[0].copy(); P[3] = np.nan
print("nan ->", kernel.estimate(P, 4, False, L, EI, GJ, q, 0.002)[0])
P = shapes[0].copy(); P[4] = P[3]
print("repeat ->", kernel.estimate(P, 4, False, L, EI, GJ, q, 0.002)[0])
P = shapes[0].copy(); P[[4, 5]] = P[[5, 4]]
print("order ->", kernel.estimate(P, 4, False, L, EI, GJ, q, 0.002)[0])
Pst = np.stack([np.zeros(50), np.zeros(50), s], -1) + rng.normal(0, 1e-6, (50, 3))
print("straight ->", kernel.estimate(Pst, 4, False, L, EI, GJ, q, 0.002)[0],
      rodload.estimate_tip_wrench(Pst, rod, method="paper"))
