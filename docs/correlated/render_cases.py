"""Stage 1: render and reconstruct the fig5/fig6 stereo cases for seeds; save npz per case."""

import sys
import time
from pathlib import Path

import numpy as np

import sim
from rodload import vision
from scenarios import _measure
from scenarios._scenario import expand_cases, load_scenario

seeds = [int(s) for s in sys.argv[1].split(",")]
outdir = Path("/tmp/rodload_correlated_cases")
outdir.mkdir(exist_ok=True)
sc = load_scenario("scenarios/fig5_fig6_simulated_rods.toml")
cases = [c for c in expand_cases(sc) if c["measurement"]["kind"] == "stereo"]
for seed in seeds:
    for case in cases:
        f = outdir / f"{case['load']['name']}_{seed}.npz"
        if f.exists():
            continue
        t0 = time.time()
        case = dict(case, seed=seed)
        rod = _measure.truth_rod(case)
        eq = _measure.ground_truth(case, _measure.DEFAULT_CACHE)
        m = case["measurement"]
        rig = _measure.stereo_rig(m)
        cams = _measure.calibration(m, _measure.DEFAULT_CACHE)
        dense = eq.sample(_measure.DENSE_POINTS).positions
        images = sim.render_views(
            rig, dense, case["rod"]["radius"], _measure._render_options(m), seed=seed
        )
        rec = vision.reconstruct_curve(
            images,
            cams,
            n_points=m["n_points"],
            length=rod.length,
            clamp_position=(0, 0, 0),
            clamp_direction=(1, 0, 0),
        )
        truth = np.concatenate([case["load"]["force"], case["load"]["moment"]])
        np.savez(
            f,
            points=rec.points,
            std=rec.std,
            cov=rec.covariance,
            truth=truth,
            gravity=np.array(case["gravity"]),
            rod=np.array(
                [rod.length, rod.radius, rod.young_modulus, rod.shear_modulus, rod.density]
            ),
            reliable=rec.reliable,
            complete=rec.complete,
            true_points=eq.at(rec.s).positions,
        )
        print(f.name, f"{time.time() - t0:.1f}s", flush=True)
