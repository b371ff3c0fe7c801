"""What verify.py and bench.py share: rodload on the path, the paper's rod, the bench shape."""
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]  # the repository
sys.path[:0] = [str(ROOT), str(Path(__file__).resolve().parent)]

import kernel  # noqa: E402

import rodload  # noqa: E402

ROD = rodload.load_rod(ROOT / "scenarios" / "rods" / "paper_sim.toml")
L, EI, GJ, q = kernel.rod_args(ROD)


def bench_shapes(count: int, seed: int = 0) -> np.ndarray:
    """`count` noisy copies (20 um) of the shape `rodload bench` uses, shape (count, 50, 3) [m]."""
    s = np.linspace(0, ROD.length, 50)
    th = 6 * s
    base = np.stack([np.sin(th) / 6, (1 - np.cos(th)) / 6, 0.3 * s**2], -1)
    return base + np.random.default_rng(seed).normal(0, 20e-6, (count, 50, 3))
