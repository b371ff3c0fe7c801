"""Single-shape latency and batched throughput of the numba prototype and of rodload."""
# ruff: noqa: E402, E702, B023  (sys.path is set before the imports; closures run in their loop)
import os

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[var] = "1"
import time

import numba
import numpy as np
from _setup import EI, GJ, ROD, L, bench_shapes, kernel, q
from numba import njit

import rodload

rod = ROD
rng = np.random.default_rng(0)
shapes = bench_shapes(4000)
single = np.ascontiguousarray(shapes[0])

def best_of(fn, reps, runs=5):
    """Best CPU time of `runs` runs of `reps` calls of fn, per call [s]."""
    fn()
    best = np.inf
    for _ in range(runs):
        t0 = time.process_time()
        for _ in range(reps):
            fn()
        best = min(best, (time.process_time() - t0) / reps)
    return best

@njit(cache=True)
def svd_only(R):
    """Singular values by numba's LAPACK SVD (to time it)."""
    return np.linalg.svd(R)[1]

print("numba", numba.__version__, "numpy", np.__version__)
R = np.triu(rng.normal(size=(6, 6))) + 3 * np.eye(6)
svd_us = best_of(lambda: svd_only(R), 20000) * 1e6
print(f"np.linalg.svd 6x6 inside numba: {svd_us:.2f} us/call (incl. dispatch)")
for method, kir in (("paper", False), ("kirchhoff", True)):
    kn = best_of(lambda: kernel.estimate(single, 4, kir, L, EI, GJ, q, 0.002), 2000)
    npy = best_of(lambda: rodload.estimate_tip_wrench(single, rod, method=method), 2000)
    from rodload._estimate import TipWrench, _frozen
    def wrapped(points):
        """What a drop-in estimate_tip_wrench would add around the kernel."""
        p = np.ascontiguousarray(points, dtype=float)
        st, wr, res, cond, cov, ratio = kernel.estimate(p, 4, kir, L, EI, GJ, q, 0.002)
        if st < 0:
            raise ValueError("bad points")
        return _frozen(TipWrench, force=wr[:3], moment=wr[3:], residual=res, condition=cond,
                       residual_covariance=cov, curvature=None, torsion=None, moments=None,
                       used=None,
                       method=method, window=4, frames="literal" if not kir else "corrected")
    kw = best_of(lambda: wrapped(single), 2000)
    print(f"{method:9s}: numba single incl. Python wrapper building a TipWrench: {kw*1e6:.1f} us")
    kernel.estimate_batch(shapes[:2], 4, kir, L, EI, GJ, q, 0.002)
    bt = best_of(lambda: kernel.estimate_batch(shapes, 4, kir, L, EI, GJ, q, 0.002), 1)
    nbt = best_of(lambda: rodload.estimate_tip_wrenches(shapes, rod, method=method), 1, runs=3)
    print(f"{method:9s}: numba single {kn*1e6:7.1f} us | numpy single {npy*1e6:7.1f} us | "
          f"numba batched {4000/bt:9.0f} shapes/s | numpy batched {4000/nbt:8.0f} shapes/s")
