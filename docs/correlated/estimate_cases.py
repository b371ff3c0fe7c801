"""Stage 2: estimate on the saved reconstructions; coverage and flags per method."""

import glob
import sys

import numpy as np

import rodload
import rodload._correlated as corr

methods = sys.argv[1].split(",") if len(sys.argv) > 1 else ["model"]
if len(sys.argv) > 2:
    corr.COVARIANCE_FLOOR = float(sys.argv[2])
rows = []
for f in sorted(glob.glob("/tmp/rodload_correlated_cases/*.npz")):
    d = np.load(f)
    L, r, E, G, rho = d["rod"]
    rod = rodload.Rod(L, r, E, G, rho)
    for meth in methods:
        try:
            est = rodload.estimate_tip_wrench(
                d["points"], rod, d["gravity"], method=meth, point_covariance=d["cov"]
            )
        except Exception as exc:
            print("FAILED", f, meth, str(exc)[:100])
            continue
        z = (est.wrench - d["truth"]) / est.std
        extra = ""
        if meth == "model":
            extra = f"chi2/dof {est.fit.chi2 / est.fit.dof:.3g}"
        rows.append(
            (meth, np.abs(z), bool(est.flags), f.split("/")[-1], extra, bool(d["reliable"]))
        )
for meth in methods:
    sel = [x for x in rows if x[0] == meth]
    z = np.array([x[1] for x in sel])
    fl = np.array([x[2] for x in sel])
    w2 = (z <= 2).all(axis=1)
    print(
        meth,
        len(sel),
        "coverage %",
        np.round(100 * (z <= 1.959964).mean(axis=0), 1),
        "flagged",
        fl.sum(),
        "flagged & within 2 sd",
        (fl & w2).sum(),
        "/",
        w2.sum(),
    )
    for x in sel:
        print(
            "  ",
            x[3],
            np.round(x[1], 1),
            "flag" if x[2] else "",
            x[4],
            "" if x[5] else "REC UNRELIABLE",
        )
