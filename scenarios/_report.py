"""The report: figures (PNG, Agg), a CSV behind every figure, study.md and summary.json.

Everything here is computed from the result store alone, so `rodload report` rebuilds the
same report without recomputing a case. Headline numbers per study and method: mean and max
force error [N] and [% of the applied force], the same for moments; they sit beside the
paper's own numbers (REFERENCES.md) in a "paper vs ours" table.
"""

from __future__ import annotations

import csv
import json
import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from scenarios._scenario import case_hash, load_scenario, scenario_paths
from scenarios._store import ResultStore

METHOD_ORDER = ("paper", "bspline", "kirchhoff")
DEFAULT_METHOD = "kirchhoff"
COLOURS = {"paper": "tab:orange", "bspline": "tab:green", "kirchhoff": "tab:blue",
           "truth": "black"}
LABELS = {"paper": "paper (its robust Frenet frames + Eq. 11, as written)",
          "bspline": "bspline (B-spline + Eq. 11)",
          "kirchhoff": "kirchhoff (bias-corrected robust frames, bending-only balance)"}
# The paper's numbers (REFERENCES.md, "The paper's headline numbers").
PAPER = {
    "fig5": {"force_mean_N": 0.062, "force_max_N": 0.26, "moment_mean_Nm": 0.0044,
             "moment_max_Nm": 0.0068},
    "fig9": {"paper": {"mean_mNm": 0.54, "max_mNm": 0.99},
             "bspline": {"mean_mNm": 1.47, "max_mNm": 3.02}},
    "fig11": {"force_mean_pct": 2.2, "force_max_pct": 4.4, "moment_mean_pct": 2.7,
              "moment_max_pct": 5.1},
    "singular_threshold_pct": 0.2,
    "speed_hz": 37.0,
}
STUDY_ORDER = ("fig5_fig6_simulated_rods", "fig9_internal_moments", "fig11_cantilevers",
               "fig12_c_s_shapes", "sensitivity_noise_window", "vision_sensitivity",
               "singular_configurations")
# [m]: of the order of our stereo pipeline's point error (the vision studies measure it)
RECOMMEND_NOISE_UM = (5.0, 10.0, 20.0)  # [um] the default window is chosen over these
REPRESENTATIVE_NOISE = 5e-6


# ----------------------------------------------------------------------------- tables


def _fmt(value, digits=4):
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return ""
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


def write_csv(path: Path, rows: list[dict], columns: list[str] | None = None,
              digits: int = 6) -> None:
    """Write rows (dicts) as CSV; floats with `digits` significant digits."""
    columns = columns or (list(rows[0]) if rows else [])
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns)
        for row in rows:
            w.writerow([_fmt(row.get(c), digits) for c in columns])


def flat_rows(scenario, stored: dict) -> tuple[list[dict], list[dict]]:
    """One row per (case, estimator) of a scenario, and one per failed or missing case.

    Columns: study, load, shape, kind, n_points, noise, pixel_noise, blur, resolution,
    stereo_angle, calibration_error, seed, method, window, ok, reason, force_true [N],
    moment_true [N m], moment_ref [N m], force_err, force_pct, force_angle, moment_err,
    moment_pct, moment_angle, time [s], condition, point_rms [m], deflection_ratio.
    """
    rows, failures = [], []
    for case in scenario.cases:
        key = case_hash(case)
        m = case["measurement"]
        label = m["kind"] + (f" {m['noise'] * 1e6:g} um" if m["kind"] == "noisy" else "")
        base = {"study": scenario.name, "case": key, "load": case["load"]["name"],
                "shape": case["load"]["shape"], "kind": m["kind"], "label": label,
                "n_points": m["n_points"],
                "noise": m.get("noise"), "pixel_noise": m.get("pixel_noise"),
                "blur": m.get("blur"), "resolution": m.get("resolution"),
                "stereo_angle": m.get("stereo_angle"),
                "calibration_error": m.get("calibration_error"), "seed": case["seed"]}
        row = stored.get(key)
        if row is None or row["status"] != "ok":
            status = "missing" if row is None else row["status"]
            failures.append({**base, "status": status,
                             "reason": None if row is None else row["reason"]})
            continue
        res = row["result"]
        truth = res["truth"]
        for est in res["estimates"]:
            rows.append({
                **base, "method": est["method"], "window": est.get("window"),
                "ok": bool(est.get("ok")), "reason": est.get("reason"),
                "force_true": float(np.linalg.norm(truth["force"])),
                "moment_true": float(np.linalg.norm(truth["moment"])),
                "moment_ref": truth["moment_ref"],
                "force_err": est.get("force_err"), "force_pct": est.get("force_pct"),
                "force_angle": est.get("force_angle"), "moment_err": est.get("moment_err"),
                "moment_pct": est.get("moment_pct"), "moment_angle": est.get("moment_angle"),
                "time": est.get("time"), "condition": est.get("condition"),
                "point_rms": res["measurement"].get("point_rms"),
                "tip_error": res["measurement"].get("tip_error"),
                "length_error": res["measurement"].get("length_error"),
                "dropped_parallel": res["measurement"].get("dropped", {}).get("parallel"),
                "dropped_unmatched": res["measurement"].get("dropped", {}).get("unmatched"),
                "deflection_ratio": truth["deflection_ratio"],
                "chord_deflection_ratio": truth.get("chord_deflection_ratio"),
                "rod_length": case["rod"]["length"],
                "_est": est, "_truth": truth, "_measurement": res["measurement"]})
    return rows, failures


SENSITIVITY_COLUMNS = ["load", "n_points", "noise", "seed", "method", "window", "ok",
                       "force_err", "force_pct", "force_angle", "moment_err", "moment_pct",
                       "moment_angle"]
CSV_COLUMNS = [
    "study", "case", "load", "shape", "kind", "label", "n_points", "noise", "pixel_noise",
    "blur", "resolution", "stereo_angle", "calibration_error", "seed", "method", "window", "ok",
    "reason", "force_true", "moment_true", "moment_ref", "force_err", "force_pct",
    "force_angle", "moment_err", "moment_pct", "moment_angle", "time", "condition",
    "point_rms", "tip_error", "length_error", "dropped_parallel", "dropped_unmatched",
    "deflection_ratio", "chord_deflection_ratio"]


def _values(rows, key):
    return np.array([r[key] for r in rows if r.get(key) is not None], dtype=float)


def headline(rows: list[dict]) -> dict:
    """Mean and max errors of the estimated rows (ok only), and the no-estimate count."""
    ok = [r for r in rows if r["ok"]]
    out = {"estimates": len(ok), "no_estimate": len(rows) - len(ok)}
    for key, name in (("force_err", "force_%s_N"), ("force_pct", "force_%s_pct"),
                      ("moment_err", "moment_%s_Nm"), ("moment_pct", "moment_%s_pct"),
                      ("force_angle", "force_angle_%s_deg"),
                      ("moment_angle", "moment_angle_%s_deg")):
        v = _values(ok, key)
        out[name % "mean"] = float(v.mean()) if v.size else None
        out[name % "max"] = float(v.max()) if v.size else None
    t = _values(ok, "time")
    out["time_median_s"] = float(np.median(t)) if t.size else None
    return out


def by_method(rows, **where) -> dict:
    """Headline numbers per method of the rows matching `where` (column == value)."""
    sel = [r for r in rows if all(r.get(k) == v for k, v in where.items())]
    return {m: headline([r for r in sel if r["method"] == m])
            for m in METHOD_ORDER if any(r["method"] == m for r in sel)}


def _md_headline_table(summary: dict, pct: bool = True) -> str:
    head = "| method | estimates | no estimate | force mean [N] | force max [N] |"
    sep = "| --- | --- | --- | --- | --- |"
    if pct:
        head += " force mean [%] | force max [%] |"
        sep += " --- | --- |"
    head += " moment mean [N m] | moment max [N m] |"
    sep += " --- | --- |"
    if pct:
        head += " moment mean [%] | moment max [%] |"
        sep += " --- | --- |"
    lines = [head, sep]
    for method, h in summary.items():
        cells = [method, str(h["estimates"]), str(h["no_estimate"]),
                 _fmt(h["force_mean_N"]), _fmt(h["force_max_N"])]
        if pct:
            cells += [_fmt(h["force_mean_pct"], 3), _fmt(h["force_max_pct"], 3)]
        cells += [_fmt(h["moment_mean_Nm"]), _fmt(h["moment_max_Nm"])]
        if pct:
            cells += [_fmt(h["moment_mean_pct"], 3), _fmt(h["moment_max_pct"], 3)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- figures


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> None:
    fig.savefig(path, dpi=110, bbox_inches="tight", metadata={"Software": None})
    _plt().close(fig)


def _log_scale(ax) -> None:
    """A log y axis when the axes hold positive data (an empty panel stays linear)."""
    values = [np.asarray(line.get_ydata(), float) for line in ax.get_lines()]
    values += [np.array([p.get_height() for p in ax.patches], float)]
    data = np.concatenate([v.ravel() for v in values]) if values else np.array([])
    if np.any(np.isfinite(data) & (data > 0)):
        ax.set_yscale("log")


def _fig5(rows, out: Path, notes: list) -> None:
    plt = _plt()
    shapes, table = {}, []
    for r in rows:
        pts = r["_truth"].get("points")
        if pts is not None and r["load"] not in shapes:
            shapes[r["load"]] = (r["shape"], np.asarray(pts))
    if not shapes:
        return
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    for name, (shape, p) in shapes.items():
        ax.plot(p[:, 0] * 1e3, p[:, 1] * 1e3, p[:, 2] * 1e3, label=f"{name} ({shape})")
        table += [{"load": name, "shape": shape, "i": i, "x": x, "y": y, "z": z}
                  for i, (x, y, z) in enumerate(p)]
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_zlabel("z [mm]")
    ax.set_title("Fig. 5: the ten simulated rods (clamp at the origin)")
    ax.legend(fontsize=7, loc="upper left")
    _save(fig, out / "fig5_shapes.png")
    write_csv(out / "fig5_shapes.csv", table)
    notes.append("![Fig. 5 shapes](fig5_shapes.png) ([table](fig5_shapes.csv))")


def _fig6(rows, out: Path, notes: list) -> None:
    plt = _plt()
    table = []
    kinds = [k for k in ("exact", "stereo") if any(r["kind"] == k for r in rows)]
    if not kinds:
        return
    fig, axes = plt.subplots(len(kinds), 2, figsize=(10, 4.5 * len(kinds)), squeeze=False)
    for i, kind in enumerate(kinds):
        for j, (what, unit) in enumerate((("force", "N"), ("moment", "N m"))):
            ax = axes[i, j]
            lim = 0.0
            for method in METHOD_ORDER:
                sel = [r for r in rows if r["kind"] == kind and r["method"] == method and r["ok"]]
                if not sel:
                    continue
                true = np.array([r["_truth"][what] for r in sel])
                est = np.array([r["_est"][what] for r in sel])
                lim = max(lim, np.abs(true).max(), np.abs(est).max())
                ax.scatter(true.ravel(), est.ravel(), s=14, color=COLOURS[method],
                           label=method, alpha=0.8)
                for r, t, e in zip(sel, true, est, strict=True):
                    for c, axis in enumerate("xyz"):
                        table.append({"kind": kind, "load": r["load"], "method": method,
                                      "quantity": f"{what}_{axis}", "true": t[c], "est": e[c]})
            lim *= 1.1
            ax.plot([-lim, lim], [-lim, lim], color="grey", lw=0.8)
            ax.set_xlim(-lim, lim)
            ax.set_ylim(-lim, lim)
            ax.set_xlabel(f"true {what} component [{unit}]")
            ax.set_ylabel(f"estimated [{unit}]")
            ax.set_title(f"{what}, {kind} points")
            ax.legend(fontsize=8)
    fig.suptitle("Fig. 6: estimated against true tip wrench components (10 rods)")
    _save(fig, out / "fig6_wrench.png")
    write_csv(out / "fig6_wrench.csv", table)
    notes.append("![Fig. 6 wrench](fig6_wrench.png) ([table](fig6_wrench.csv))")


def _fig9_errors(rows) -> tuple[list[dict], dict]:
    """Per-point internal moment errors of every (case, method), and per-method summaries."""
    table, per = [], defaultdict(list)
    for r in rows:
        if not r["ok"] or "moments" not in r["_est"]:
            continue
        truth = r["_truth"]
        used = np.asarray(r["_est"]["used"], dtype=int)
        s = np.asarray(truth["s"])[used]
        m_true = np.asarray(truth["moments"])[used]
        m_est = np.asarray(r["_est"]["moments"])
        err = np.linalg.norm(m_est - m_true, axis=1)
        per[(r["label"], r["method"])].append(err)
        for si, mt, me, e in zip(s, m_true, m_est, err, strict=True):
            table.append({"kind": r["label"], "seed": r["seed"], "method": r["method"],
                          "s": si, "m_true": float(np.linalg.norm(mt)),
                          "m_est": float(np.linalg.norm(me)), "error": float(e)})
    summary = defaultdict(dict)
    for (kind, method), errs in per.items():
        pooled = np.concatenate(errs)
        maxima = np.array([e.max() for e in errs])
        summary[kind][method] = {"measurements": len(errs),
                                 "mean_mNm": 1e3 * float(pooled.mean()),
                                 "max_mNm_median_seed": 1e3 * float(np.median(maxima)),
                                 "max_mNm_worst_seed": 1e3 * float(maxima.max())}
    return table, dict(summary)


def _fig9(rows, out: Path, notes: list) -> dict:
    plt = _plt()
    table, summary = _fig9_errors(rows)
    if not table:
        return summary
    write_csv(out / "fig9_moments.csv", table)
    kinds = list(dict.fromkeys(t["kind"] for t in table))
    fig, axes = plt.subplots(1, len(kinds), figsize=(6 * len(kinds), 4.5), squeeze=False)
    for ax, kind in zip(axes[0], kinds, strict=True):
        seed = min(t["seed"] for t in table if t["kind"] == kind)
        per = {m: [t for t in table if t["kind"] == kind and t["method"] == m
                   and t["seed"] == seed] for m in METHOD_ORDER}
        longest = max(per.values(), key=len)       # the truth at the most points used
        ax.plot([1e3 * t["s"] for t in longest], [1e3 * t["m_true"] for t in longest],
                color="black", lw=2, label="truth (simulator)")
        for method, sel in per.items():
            if sel:
                ax.plot([1e3 * t["s"] for t in sel], [1e3 * t["m_est"] for t in sel], "o-",
                        ms=3, color=COLOURS[method], label=method)
        top = 1.6e3 * max(t["m_true"] for t in table if t["kind"] == kind)
        ax.set_ylim(0, top)
        ax.set_xlabel("arc length s [mm]")
        ax.set_ylabel("|m(s)| [mN m] (clipped at 1.6 x the largest true moment)")
        ax.set_title(f"Fig. 9: internal moment, {kind} points (seed {seed})")
        ax.legend(fontsize=8)
    _save(fig, out / "fig9_moments.png")
    notes.append("![Fig. 9 moments](fig9_moments.png) ([table](fig9_moments.csv))")
    return summary


def _per_load_figure(rows, out: Path, notes: list, name: str, title: str, xkey="load",
                     kinds=("stereo", "exact")) -> None:
    plt = _plt()
    kinds = [k for k in kinds if any(r["kind"] == k for r in rows)]
    if not kinds:
        return
    loads = list(dict.fromkeys(r[xkey] for r in rows))
    table = []
    fig, axes = plt.subplots(len(kinds), 2, figsize=(11, 3.8 * len(kinds)), squeeze=False)
    width = 0.8 / len(METHOD_ORDER)
    for i, kind in enumerate(kinds):
        for j, key in enumerate(("force_pct", "moment_pct")):
            ax = axes[i, j]
            for mi, method in enumerate(METHOD_ORDER):
                means, stds = [], []
                for load in loads:
                    v = _values([r for r in rows if r["kind"] == kind and r["method"] == method
                                 and r[xkey] == load and r["ok"]], key)
                    means.append(v.mean() if v.size else np.nan)
                    stds.append(v.std() if v.size > 1 else 0.0)
                    table.append({"kind": kind, xkey: load, "method": method,
                                  "quantity": key, "mean": means[-1], "std": stds[-1],
                                  "n": int(v.size)})
                x = np.arange(len(loads)) + (mi - 1) * width
                ax.bar(x, means, width, yerr=stds, color=COLOURS[method], label=method)
            ax.set_xticks(np.arange(len(loads)), loads, rotation=30, fontsize=8)
            ax.set_ylabel(("force" if j == 0 else "moment") + " error [% of applied]")
            _log_scale(ax)
            ax.set_title(f"{kind} points")
            ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    _save(fig, out / f"{name}.png")
    write_csv(out / f"{name}.csv", table)
    notes.append(f"![{title}]({name}.png) ([table]({name}.csv))")


def _sensitivity(rows, out: Path, notes: list) -> dict:
    plt = _plt()
    cells = defaultdict(list)
    for r in rows:
        cells[(r["noise"], r["n_points"], r["method"], r["window"])].append(r)
    table = []
    for (noise, n, method, window), sel in sorted(cells.items(), key=lambda kv: (
            kv[0][0], kv[0][1], kv[0][2], -1 if kv[0][3] is None else kv[0][3])):
        ok = [r for r in sel if r["ok"]]
        f = _values(ok, "force_pct")
        mo = _values(ok, "moment_err")
        table.append({"noise_um": noise * 1e6, "n_points": n, "method": method,
                      "window": window, "cases": len(sel), "no_estimate": len(sel) - len(ok),
                      "force_pct_mean": f.mean() if f.size else None,
                      "force_pct_median": float(np.median(f)) if f.size else None,
                      "moment_Nm_mean": mo.mean() if mo.size else None})
    write_csv(out / "sensitivity_cells.csv", table)
    # The best window per noise level, point count and method: least mean force error.
    best = []
    for noise in sorted({t["noise_um"] for t in table}):
        for n in sorted({t["n_points"] for t in table}):
            for method in ("paper", "kirchhoff"):
                sel = [t for t in table if t["noise_um"] == noise and t["n_points"] == n
                       and t["method"] == method and t["force_pct_mean"] is not None
                       and t["no_estimate"] == 0]
                if not sel:
                    continue
                b = min(sel, key=lambda t: t["force_pct_mean"])
                spline = [t for t in table if t["noise_um"] == noise and t["n_points"] == n
                          and t["method"] == "bspline"]
                best.append({"noise_um": noise, "n_points": n, "method": method,
                             "best_window": b["window"], "force_pct_mean": b["force_pct_mean"],
                             "bspline_force_pct_mean": spline[0]["force_pct_mean"]
                             if spline else None})
    write_csv(out / "sensitivity_best_window.csv", best)
    noises = sorted({t["noise_um"] for t in table})
    counts = sorted({t["n_points"] for t in table})
    fig, axes = plt.subplots(2, len(counts), figsize=(4 * len(counts), 7), squeeze=False)
    for j, n in enumerate(counts):
        for i, method in enumerate(("paper", "kirchhoff")):
            ax = axes[i, j]
            windows = sorted({t["window"] for t in table if t["method"] == method})
            grid = np.full((len(noises), len(windows)), np.nan)
            for t in table:
                if t["method"] == method and t["n_points"] == n and t["force_pct_mean"]:
                    grid[noises.index(t["noise_um"]), windows.index(t["window"])] = \
                        t["force_pct_mean"]
            im = ax.imshow(np.log10(grid), aspect="auto", origin="lower", cmap="viridis")
            ax.set_xticks(range(len(windows)), windows)
            ax.set_yticks(range(len(noises)), [f"{x:g}" for x in noises])
            for b in best:
                if b["method"] == method and b["n_points"] == n:
                    ax.plot(windows.index(b["best_window"]), noises.index(b["noise_um"]),
                            "r*", ms=10)
            ax.set_title(f"{method}, n = {n}", fontsize=9)
            ax.set_xlabel("window half-width k")
            ax.set_ylabel("noise sigma [um]")
            fig.colorbar(im, ax=ax, label="log10 mean force error [%]")
    fig.suptitle("Sensitivity: mean force error [% of applied] (red star: best window)")
    fig.tight_layout()
    _save(fig, out / "sensitivity.png")
    notes.append("![sensitivity](sensitivity.png) ([cells](sensitivity_cells.csv), "
                 "[best windows](sensitivity_best_window.csv))")
    return {"best": best, "table": table}


def _vision(rows, out: Path, notes: list) -> None:
    plt = _plt()
    factors = [("pixel_noise", "image noise sigma [grey levels]"),
               ("blur", "blur sigma [px]"), ("resolution", "resolution scale"),
               ("stereo_angle", "stereo angle [deg]"),
               ("calibration_error", "calibration error [px]")]
    defaults = {"pixel_noise": None, "blur": None, "resolution": 1.0, "stereo_angle": None,
                "calibration_error": 0.0}
    # Where the defaults sit on each axis: the renderer's and the paper rig's own values.
    import sim

    options = sim.RenderOptions()
    at_default = {"pixel_noise": options.read_noise * 255.0 / options.full_well,
                  "blur": options.blur_sigma, "resolution": 1.0,
                  "stereo_angle": math.degrees(sim.load_rig("paper").vergence),
                  "calibration_error": 0.0}
    table = []
    fig, axes = plt.subplots(2, len(factors), figsize=(4 * len(factors), 7), squeeze=False)
    for j, (factor, label) in enumerate(factors):
        # The rows varying this factor (every other factor at its default).
        sel = [r for r in rows if all(r[f] == d for f, d in defaults.items() if f != factor)]
        levels = sorted({r[factor] for r in sel}, key=lambda v: at_default[factor]
                        if v is None else v)
        for method in METHOD_ORDER:
            fm, rms = [], []
            for lv in levels:
                cell = [r for r in sel if r[factor] == lv and r["method"] == method]
                ok = [r for r in cell if r["ok"]]
                f = _values(ok, "force_pct")
                p = _values(cell, "point_rms")
                fm.append(f.mean() if f.size else np.nan)
                rms.append(p.mean() * 1e6 if p.size else np.nan)
                table.append({"factor": factor,
                              "level": at_default[factor] if lv is None else lv,
                              "default": lv == defaults[factor], "method": method,
                              "cases": len(cell), "no_estimate": len(cell) - len(ok),
                              "force_pct_mean": fm[-1],
                              "moment_pct_mean": float(_values(ok, "moment_pct").mean())
                              if ok else None, "point_rms_um": rms[-1]})
            x = [at_default[factor] if lv is None else lv for lv in levels]
            axes[0, j].plot(x, fm, "o-", color=COLOURS[method], label=method)
            if method == DEFAULT_METHOD:
                axes[1, j].plot(x, rms, "o-", color="black")
        _log_scale(axes[0, j])
        for ax in axes[:, j]:
            ax.axvline(at_default[factor], color="grey", ls=":", lw=0.8)
        axes[0, j].set_xlabel(label)
        axes[0, j].set_ylabel("mean force error [%]")
        axes[0, j].legend(fontsize=7)
        axes[1, j].set_xlabel(label)
        axes[1, j].set_ylabel("point RMS error [um]")
    fig.suptitle("Vision sensitivity (one factor at a time around the paper's rig; dotted: "
                 "the default)")
    fig.tight_layout()
    _save(fig, out / "vision_sensitivity.png")
    write_csv(out / "vision_sensitivity.csv", table)
    notes.append("![vision sensitivity](vision_sensitivity.png) "
                 "([table](vision_sensitivity.csv))")
    return table


def _vision_text(table) -> list[str]:
    lines = ["| factor | level | cases | " + " | ".join(f"{m}: force [%]" for m in METHOD_ORDER)
             + " | kirchhoff: moment [%] | point RMS [um] |",
             "| --- | --- | --- |" + " --- |" * (len(METHOD_ORDER) + 2)]
    keys = list(dict.fromkeys((t["factor"], t["level"], t["default"]) for t in table))
    for factor, level, default in keys:
        per = {t["method"]: t for t in table if t["factor"] == factor and t["level"] == level}
        k = per.get(DEFAULT_METHOD, next(iter(per.values())))
        lines.append(f"| {factor} | {level:.3g}{' (default)' if default else ''} | "
                     f"{k['cases']} | "
                     + " | ".join(_fmt(per[m]["force_pct_mean"], 3) if m in per else ""
                                  for m in METHOD_ORDER)
                     + f" | {_fmt(k['moment_pct_mean'], 3)} | {_fmt(k['point_rms_um'], 3)} |")
    return ["Mean errors per factor level (every other factor at its default):", "", *lines,
            ""]


def _singular(rows, out: Path, notes: list) -> list[dict]:
    plt = _plt()
    table = []
    groups = list(dict.fromkeys((r["shape"], r["load"]) for r in rows))
    for shape, load in groups:
        for kind in ("exact", "noisy"):
            for method in METHOD_ORDER:
                cell = [r for r in rows if r["load"] == load and r["kind"] == kind
                        and r["method"] == method]
                if not cell:
                    continue
                ok = [r for r in cell if r["ok"]]
                f = _values(ok, "force_pct")
                table.append({"shape": shape, "load": load, "kind": kind, "method": method,
                              "deflection_ratio_pct": 100 * cell[0]["deflection_ratio"],
                              "chord_deflection_pct": None
                              if cell[0]["chord_deflection_ratio"] is None
                              else 100 * cell[0]["chord_deflection_ratio"],
                              "cases": len(cell),
                              "no_estimate_rate": 1 - len(ok) / len(cell),
                              "force_pct_mean": f.mean() if f.size else None,
                              "reasons": "; ".join(sorted({str(r["reason"]) for r in cell
                                                           if not r["ok"]}))[:200]})
    write_csv(out / "singular.csv", table)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    for kind, style in (("exact", "o-"), ("noisy", "s--")):
        for method in METHOD_ORDER:
            sel = [t for t in table if t["kind"] == kind and t["method"] == method
                   and t["shape"] == "nearly straight"]
            if sel:
                axes[0].plot([t["deflection_ratio_pct"] for t in sel],
                             [t["no_estimate_rate"] for t in sel], style,
                             color=COLOURS[method], label=f"{method}, {kind}")
            comp = [t for t in table if t["kind"] == kind and t["method"] == method
                    and t["shape"] != "nearly straight"]
            if comp:
                axes[1].plot(range(len(comp)), [t["no_estimate_rate"] for t in comp], style,
                             color=COLOURS[method], label=f"{method}, {kind}")
                axes[1].set_xticks(range(len(comp)), [t["load"] for t in comp], rotation=40,
                                   fontsize=7)
    axes[0].axvline(PAPER["singular_threshold_pct"], color="grey", ls=":",
                    label="paper's 0.2 % threshold")
    axes[0].set_xscale("log")
    axes[0].set_xlabel("true deflection [% of length]")
    axes[0].set_ylabel('"no estimate" rate')
    axes[0].set_title("nearly straight rods")
    axes[0].legend(fontsize=7)
    for ax in axes:
        ax.set_ylim(-0.05, 1.05)
    axes[1].set_ylabel('"no estimate" rate')
    axes[1].set_title("axial compression (fraction of the Euler load)")
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    _save(fig, out / "singular.png")
    notes.append("![singular](singular.png) ([table](singular.csv))")
    return table


# ----------------------------------------------------------------------------- the report


def _load_study(path: Path, store: ResultStore, smoke: bool):
    scenario = load_scenario(path, smoke=smoke)
    stored = store.get(case_hash(c) for c in scenario.cases)
    rows, failures = flat_rows(scenario, stored)
    return scenario, rows, failures, stored


def _short_reason(reason) -> str:
    """The first clause of a failure's reason (details stay in the *_failed.csv table)."""
    text = str(reason)
    return text.split(" (dropped rows")[0]


def _label_heading(study: dict, label: str) -> str:
    counts = study.get("cases_by_label", {}).get(label)
    head = f"**{label} points**"
    if counts and counts["failed"]:
        head += (f" ({counts['failed']} of {counts['cases']} cases failed and have no estimate;"
                 " the errors below are over the others)")
    return head


def _study_summary(scenario, rows, failures) -> dict:
    name = scenario.name
    out = {"title": scenario.title, "reproduces": scenario.reproduces,
           "cases": len(scenario.cases), "failed_cases": len(failures),
           "failures": sorted({f"{f['status']}: {_short_reason(f['reason'])}"
                               for f in failures})[:10]}
    by_label = defaultdict(lambda: {"cases": 0, "failed": 0})
    for label, _ in {(r["label"], r["case"]) for r in rows}:
        by_label[label]["cases"] += 1
    for f in failures:
        label = f["kind"] + (f" {f['noise'] * 1e6:g} um" if f["kind"] == "noisy" else "")
        by_label[label]["cases"] += 1
        by_label[label]["failed"] += 1
    out["cases_by_label"] = dict(by_label)
    if name == "sensitivity_noise_window":
        out["best_window_50_points"] = {}
        for noise in sorted({r["noise"] for r in rows}):
            sel = [r for r in rows if r["noise"] == noise and r["n_points"] == 50]
            by = defaultdict(list)
            for r in sel:
                by[(r["method"], r["window"])].append(r)
            best = {}
            for method in METHOD_ORDER:
                cands = {w: headline(v) for (m, w), v in by.items() if m == method}
                cands = {w: h for w, h in cands.items() if h["force_mean_pct"] is not None
                         and h["no_estimate"] == 0}
                if cands:
                    w = min(cands, key=lambda w: cands[w]["force_mean_pct"])
                    best[method] = {"window": w, **cands[w]}
            out["best_window_50_points"][f"{noise * 1e6:g} um"] = best
        return out
    labels = list(dict.fromkeys(r["label"] for r in rows))
    out["methods"] = {label: by_method(rows, label=label) for label in labels}
    return out


def _explain(name: str, summary: dict, rows=()) -> list[str]:
    """Words on how ours differs from the paper, from the numbers (regenerated each time)."""
    lines = []
    stereo = [r for r in rows if r["kind"] == "stereo" and r["method"] == DEFAULT_METHOD
              and r["ok"]]
    if name in ("fig5_fig6_simulated_rods", "fig12_c_s_shapes") and stereo:
        short = [r for r in stereo if r["_measurement"].get("tip_error", 0.0)
                 > 0.05 * r["rod_length"]]
        f_all = _values(stereo, "force_err").mean()
        if short:
            rest = [r for r in stereo if r not in short]
            f_short = _values(short, "force_err").mean()
            f_rest = _values(rest, "force_err").mean() if rest else float("nan")
            lines.append(
                f"Through the cameras the `{DEFAULT_METHOD}` force error is {f_all:.3g} N on "
                f"average. {len(short)} of {len(stereo)} reconstructions end more than 5 % of "
                "the rod's length away from the true tip ("
                + ", ".join(f"{r['load']}: {1e3 * r['_measurement']['tip_error']:.0f} mm"
                            for r in short)
                + f") although the pipeline reports them complete; their mean force error is "
                f"{f_short:.3g} N against {f_rest:.3g} N for the others. A reconstruction "
                "that stops short of the tip puts the tip, and so the lever arm of every "
                "balance, in the wrong place (a stretch missing at the clamp end costs "
                "little: the balance (4) at a point only uses the rod beyond it). This is a "
                "limit of the vision pipeline (the rows it dropped, by reason, are in the "
                "cases table: `dropped_parallel` are rows where the rod runs along the "
                "epipolar lines, `dropped_unmatched` rows without a match), not of the "
                "estimator, whose error on the exact points is in the table above.")
    moments = summary.get("internal_moments", {})
    if name == "fig9_internal_moments" and moments:
        parts = []
        for label, per in moments.items():
            if DEFAULT_METHOD in per and "paper" in per:
                parts.append(f"{label}: {per[DEFAULT_METHOD]['mean_mNm']:.3g} mN m bending "
                             f"only against {per['paper']['mean_mNm']:.3g} mN m with Eq. (11)")
        near = [label for label, per in moments.items() if DEFAULT_METHOD in per
                and per[DEFAULT_METHOD]["mean_mNm"] <= 2 * PAPER["fig9"]["paper"]["mean_mNm"]]
        if parts:
            lines.append(
                "Mean internal moment errors, robust frames (" + "; ".join(parts) + "). "
                + (f"With {' and with '.join(near)} points the bending moments EI kappa b "
                   "alone come within a factor 2 of the paper's 0.54 mN m; " if near else "")
                + "the GJ tau t term of Eq. (11) adds the torsion that point noise makes the "
                "frames turn by (the true torsion of this planar rod is zero), and that term "
                "dominates the error of `paper` and `bspline`. The paper does not say whether "
                "its Fig. 9 includes the twisting part.")
    methods = summary.get("methods", {})
    exact = methods.get("exact", {})
    if (name in ("fig5_fig6_simulated_rods", "fig12_c_s_shapes") and "paper" in exact
            and DEFAULT_METHOD in exact):
        p, k = exact["paper"], exact[DEFAULT_METHOD]
        if p["force_mean_N"] and k["force_mean_N"] and p["force_mean_N"] > k["force_mean_N"]:
            def mean_err(method, planar):
                v = _values([r for r in rows if r["kind"] == "exact" and r["ok"]
                             and r["method"] == method
                             and (r["shape"] == "planar") == planar], "force_err")
                return v.mean() if v.size else None

            text = (f"On exact points the `paper` method's mean force error is "
                    f"{p['force_mean_N'] / k['force_mean_N']:.0f} times the `kirchhoff` one "
                    f"({p['force_mean_N']:.3g} N against {k['force_mean_N']:.3g} N), its "
                    f"mean moment error {p['moment_mean_Nm']:.3g} N m against "
                    f"{k['moment_mean_Nm']:.3g} N m. ")
            flat_p, flat_k = mean_err("paper", True), mean_err(DEFAULT_METHOD, True)
            bent_p, bent_k = mean_err("paper", False), mean_err(DEFAULT_METHOD, False)
            if flat_p is not None and bent_p is not None:
                text += (f"On the planar rods (zero torsion): {flat_p:.3g} N (`paper`) against "
                         f"{flat_k:.3g} N (`kirchhoff`), the difference there being the "
                         "frames (`paper` runs on the paper's literal robust frames, "
                         "`kirchhoff` on bias-corrected ones: docs/estimator.md, \"Literal or "
                         f"corrected frames\"); on the non-planar rods: {bent_p:.3g} N "
                         f"against {bent_k:.3g} N. ")
            text += ("Why: Eq. (11) takes the twisting moment as GJ times the Frenet torsion "
                     "of the centreline, but for an isotropic rod the twisting moment is "
                     "constant along the rod (the axial part of the tip moment) while the "
                     "Frenet torsion varies and is undefined where the curvature vanishes "
                     "(REFERENCES.md, \"A known limit of the paper's moment model\"). On a "
                     "planar shape the torsion is zero and Eq. (11) is exact; `kirchhoff` "
                     "balances only the bending moment EI kappa b, normal to the tangent, and "
                     "carries the constant twist in the unknown tip moment.")
            lines.append(text)
    return lines


def _per_load_table(rows, kind, failures=(), order=()) -> str:
    stereo = kind == "stereo"
    extra = " points RMS [um] | reconstructed length error [mm] |" if stereo else ""
    lines = ["| load | shape | " + " | ".join(f"{m} force [N] / moment [N m]"
                                             for m in METHOD_ORDER) + " |" + extra,
             "| --- | --- |" + " --- |" * (len(METHOD_ORDER) + (2 if stereo else 0))]
    failed = {f["load"]: f for f in failures if f["kind"] == kind}
    present = {r["load"] for r in rows + list(failures) if r["kind"] == kind}
    loads = [n for n in order if n in present] or list(present)
    for load in loads:
        sel = [r for r in rows if r["kind"] == kind and r["load"] == load]
        if not sel:
            f = failed[load]
            lines.append(f"| {load} | {f['shape']} | {f['status']}: {_short_reason(f['reason'])} |"
                         + " |" * (len(METHOD_ORDER) - 1 + (2 if stereo else 0)))
            continue
        cells = []
        for m in METHOD_ORDER:
            ms = [r for r in sel if r["method"] == m]
            if not ms:
                cells.append("")
                continue
            ok = [r for r in ms if r["ok"]]
            if not ok:
                cells.append("no estimate")
                continue
            cells.append(f"{_values(ok, 'force_err').mean():.3g} / "
                         f"{_values(ok, 'moment_err').mean():.3g}")
        if stereo:
            meas = [r["_measurement"] for r in sel]
            cells.append(f"{1e6 * np.mean([m['point_rms'] for m in meas]):.3g}")
            cells.append(f"{1e3 * np.mean([m['length_error'] for m in meas]):.3g}")
        lines.append(f"| {load} | {sel[0]['shape']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_report(store: ResultStore, out_dir: str | Path = "reports", *, smoke: bool = False,
                 only=None, timing: dict | None = None) -> dict:
    """Write reports/: study.md, summary.json, a PNG and a CSV per figure, cases CSVs.

    Parameters
    ----------
    store : ResultStore
    out_dir : str or Path
    smoke : bool
        Report on the smoke versions of the studies (the test suite).
    only : iterable of str, optional
        Study names to include (default: all).
    timing : dict, optional
        Wall times of the `rodload study` run to record (kept in timing.json).

    Returns
    -------
    dict
        The summary (as written to summary.json).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    timing_path = out / "timing.json"
    previous = json.loads(timing_path.read_text()) if timing_path.exists() else {}
    if timing is not None:
        # Keep the last run that computed cases beside the last run (which may reuse all).
        history = {"last": timing,
                   "last_computing": timing if timing.get("computed") else
                   previous.get("last_computing")}
        timing_path.write_text(json.dumps(history, indent=2, sort_keys=True) + "\n")
    timing = json.loads(timing_path.read_text()) if timing_path.exists() else None
    summary, sections, comparison = {}, [], []
    all_rows = []
    names = [n for n in STUDY_ORDER if not only or n in only]
    paths = {p.stem: p for p in scenario_paths()}
    for name in names:
        scenario, rows, failures, _ = _load_study(paths[name], store, smoke)
        all_rows += rows
        study = _study_summary(scenario, rows, failures)
        if not rows:  # nothing stored yet (e.g. `rodload study --only` another study)
            sections.append(f"## {scenario.title}\n\nNo results in the store for this study "
                            f"yet: run `rodload study --only {name}`.\n")
            summary[name] = study
            continue
        if name == "sensitivity_noise_window":   # 17 000 estimates: the columns that vary
            write_csv(out / f"{name}_cases.csv", rows, SENSITIVITY_COLUMNS, digits=4)
        else:
            write_csv(out / f"{name}_cases.csv", rows, CSV_COLUMNS)
        if failures:
            write_csv(out / f"{name}_failed.csv", failures)
        notes = []
        text = [f"## {scenario.title}", "",
                f"*Reproduces:* {scenario.reproduces}. *Scenario:* "
                f"[`scenarios/{name}.toml`](../scenarios/{name}.toml). "
                f"{len(scenario.cases)} cases, {len(failures)} failed or missing"
                + (f" ([list]({name}_failed.csv))" if failures else "") +
                f"; every estimate in [{name}_cases.csv]({name}_cases.csv).", "",
                scenario.description, ""]
        if name == "fig5_fig6_simulated_rods":
            _fig5(rows, out, notes)
            _fig6(rows, out, notes)
            for kind in ("exact", "stereo"):
                if kind in study["methods"]:
                    text += [_label_heading(study, kind), "",
                             _md_headline_table(study["methods"][kind], pct=True), "",
                             "Per rod, mean error (force [N] / moment [N m]):", "",
                             _per_load_table(rows, kind, failures,
                                             [ld["name"] for ld in scenario.loads]), ""]
        elif name == "fig9_internal_moments":
            moments = _fig9(rows, out, notes)
            study["internal_moments"] = moments
            lines = ["| measurement | method | measurements | mean error [mN m] | "
                     "max error, median seed [mN m] | max error, worst seed [mN m] |",
                     "| --- | --- | --- | --- | --- | --- |"]
            for kind, per in moments.items():
                for m in METHOD_ORDER:
                    if m in per:
                        v = per[m]
                        lines.append(f"| {kind} | {m} | {v['measurements']} | "
                                     f"{v['mean_mNm']:.3g} | {v['max_mNm_median_seed']:.3g} | "
                                     f"{v['max_mNm_worst_seed']:.3g} |")
            text += ["Internal moment error |m_est(s) - m_true(s)| at the points each "
                     "estimator uses. The per-point moments of `kirchhoff` are the robust "
                     "Frenet bending moments EI kappa b (the same frames as `paper`, without "
                     "the GJ tau t term of Eq. (11)); on a planar rod the true twisting moment "
                     "is zero, so whatever torsion the noise makes the frames turn by adds "
                     "straight to the error of `paper` and `bspline`.", "", *lines, ""]
            for kind in study.get("methods", {}):
                text += ["Tip wrench, " + _label_heading(study, kind) + ":", "",
                         _md_headline_table(study["methods"][kind]), ""]
        elif name == "fig11_cantilevers":
            _per_load_figure(rows, out, notes, "fig11_cantilevers",
                             "Fig. 11: tip force and moment errors on the cantilevers")
            for kind in ("stereo", "exact"):
                if kind in study["methods"]:
                    text += [_label_heading(study, kind), "",
                             _md_headline_table(study["methods"][kind]), ""]
        elif name == "fig12_c_s_shapes":
            _per_load_figure(rows, out, notes, "fig12_c_s_shapes",
                             "Fig. 12: C and S shapes under 3D wrenches",
                             kinds=("exact", "noisy", "stereo"))
            for kind in study["methods"]:
                text += [_label_heading(study, kind), "",
                         _md_headline_table(study["methods"][kind]), ""]
        elif name == "sensitivity_noise_window":
            sens = _sensitivity(rows, out, notes)
            text += _sensitivity_text(sens, study)
        elif name == "vision_sensitivity":
            text += _vision_text(_vision(rows, out, notes))
            for kind in study.get("methods", {}):
                text += ["All vision-sensitivity cases together:", "",
                         _md_headline_table(study["methods"][kind]), ""]
        elif name == "singular_configurations":
            table = _singular(rows, out, notes)
            study["no_estimate_rates"] = [{k: t[k] for k in ("load", "kind", "method",
                                                              "deflection_ratio_pct",
                                                              "no_estimate_rate")}
                                          for t in table]
            text += _singular_text(table)
        text += notes + [""]
        for paragraph in _explain(name, study, rows):
            text += [paragraph, ""]
        sections.append("\n".join(text))
        summary[name] = study
    summary["speed"] = _speed(all_rows)
    comparison = _comparison(summary)
    (out / "summary.json").write_text(json.dumps(_clean(summary), indent=2, sort_keys=True)
                                      + "\n")
    (out / "study.md").write_text(_study_md(summary, sections, comparison, timing, smoke))
    return summary


def _clean(value):
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if isinstance(value, float):
        return None if not math.isfinite(value) else float(f"{value:.6g}")
    if isinstance(value, np.generic):
        return _clean(value.item())
    return value


def _speed(rows) -> dict:
    out = {}
    for m in METHOD_ORDER:
        t = _values([r for r in rows if r["method"] == m and r["ok"]
                     and r["n_points"] == 50], "time")
        if t.size:
            out[m] = {"median_s": float(np.median(t)), "rate_hz": float(1 / np.median(t))}
    return out


def _sensitivity_text(sens, study) -> list[str]:
    import rodload

    default = getattr(rodload, "DEFAULT_WINDOW", None)
    if default is None:
        try:
            from rodload._frames import DEFAULT_WINDOW as default
        except ImportError:
            default = None
    best = sens["best"]
    lines = ["Best window half-width k (least mean force error) per noise level and point "
             "count:", "", "| noise [um] | n points | paper: best k | paper: error [%] | "
             "kirchhoff: best k | kirchhoff: error [%] | bspline: error [%] |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    keys = sorted({(b["noise_um"], b["n_points"]) for b in best})
    for noise, n in keys:
        p = next((b for b in best if b["method"] == "paper" and b["noise_um"] == noise
                  and b["n_points"] == n), None)
        k = next((b for b in best if b["method"] == "kirchhoff" and b["noise_um"] == noise
                  and b["n_points"] == n), None)
        ref = k or p
        lines.append(f"| {noise:g} | {n} | {p['best_window'] if p else ''} | "
                     f"{_fmt(p['force_pct_mean'], 3) if p else ''} | "
                     f"{k['best_window'] if k else ''} | "
                     f"{_fmt(k['force_pct_mean'], 3) if k else ''} | "
                     f"{_fmt(ref['bspline_force_pct_mean'], 3) if ref else ''} |")
    noise_label = f"{REPRESENTATIVE_NOISE * 1e6:g} um"
    at_one = study.get("best_window_50_points", {}).get(noise_label, {}).get(DEFAULT_METHOD)
    # The default window: least worst-case mean force error over the noise range the stereo
    # pipeline can produce (RECOMMEND_NOISE_UM), at 50 points, for the default method.
    cells = {}
    for t in sens["table"]:
        if (t["method"] == DEFAULT_METHOD and t["n_points"] == 50 and t["window"] is not None
                and t["noise_um"] in RECOMMEND_NOISE_UM and t["force_pct_mean"] is not None):
            cells.setdefault(int(t["window"]), {})[t["noise_um"]] = t["force_pct_mean"]
    worst = {k: max(v.values()) for k, v in cells.items() if len(v) == len(RECOMMEND_NOISE_UM)}
    lines.append("")
    if worst:
        rec = min(worst, key=worst.get)
        levels = ", ".join(f"{v:g}" for v in RECOMMEND_NOISE_UM)
        lines.append(
            f"**Recommendation.** The default window is the one whose worst mean force error "
            f"over point noise of {levels} um (our stereo pipeline's point error is about "
            f"{noise_label} on the paper's rig, more with noisier or blurred images) is least, "
            f"at 50 points, for the default method ({DEFAULT_METHOD}): k = {rec} (worst "
            f"{worst[rec]:.3g} %; k = " + ", k = ".join(
                f"{k}: {w:.3g} %" for k, w in sorted(worst.items()) if k != rec) + "). "
            + (f"At {noise_label} alone the best is k = {at_one['window']} "
               f"({at_one['force_mean_pct']:.3g} %, against "
               f"{cells.get(rec, {}).get(REPRESENTATIVE_NOISE * 1e6, float('nan')):.3g} % for "
               f"k = {rec}). " if at_one else "")
            + f"The estimator's `DEFAULT_WINDOW` is {default}"
            + (": it comes from this study." if default == rec else
               f"; this study recommends {rec}.")
            + " The best window grows with the noise and, roughly in proportion, with the "
            "point count (table above): pass a larger `window` for noisier or denser points.")
        study["recommended_window"] = rec
        study["recommended_window_worst_force_pct"] = worst[rec]
        study["default_window"] = default
    return lines + [""]


def _singular_text(table) -> list[str]:
    lines = ['"No estimate" rate per configuration (1 = the estimator always declined):', "",
             "| configuration | measurement | tip deflection [% L] | chord deflection [% L] | "
             + " | ".join(METHOD_ORDER) + " |", "| --- | --- | --- | --- |" + " --- |" * 3]
    for load in dict.fromkeys(t["load"] for t in table):
        for kind in ("exact", "noisy"):
            sel = {t["method"]: t for t in table if t["load"] == load and t["kind"] == kind}
            if not sel:
                continue
            first = next(iter(sel.values()))
            cells = []
            for m in METHOD_ORDER:
                t = sel.get(m)
                if t is None:
                    cells.append("")
                elif t["force_pct_mean"] is None:
                    cells.append(f"{t['no_estimate_rate']:.2f}")
                else:
                    cells.append(f"{t['no_estimate_rate']:.2f} ({t['force_pct_mean']:.3g} %)")
            lines.append(f"| {load} | {kind} | {first['deflection_ratio_pct']:.3g} | "
                         f"{_fmt(first['chord_deflection_pct'], 3)} | "
                         + " | ".join(cells) + " |")
    return lines + ["", "In brackets: the mean force error of the estimates that were made. "
                    "Tip deflection: the true rod's largest distance from the clamp's axis; "
                    "chord deflection: its largest distance from the base-tip chord. The "
                    "estimator declines when the chord deflection of the measured points is "
                    "below 0.2 % of the length (the paper's threshold, Section VI); a "
                    "cantilever's chord deflection is 0.19 of its tip deflection at small "
                    "deflection, so tip deflections up to about 1 % get no estimate. Noise "
                    "adds apparent deflection and lets estimates through, with large errors.",
                    ""]


def _cmp_row(what, paper_value, ours: dict | None, key, unit) -> dict:
    vals = {m: (None if ours is None or m not in ours else ours[m].get(key))
            for m in METHOD_ORDER}
    return {"what": what, "paper_value": paper_value, "unit": unit, "ours": vals}


def _headline_rows(label, paper: dict, ours: dict, force_unit, moment_unit) -> list[dict]:
    """Mean and max force and moment error rows; a unit is (key suffix, label)."""
    return [_cmp_row(f"{label}: {what} error {stat}", paper[f"{what}_{stat}{suffix}"], ours,
                     f"{what}_{stat}{suffix}", unit)
            for what, (suffix, unit) in (("force", force_unit), ("moment", moment_unit))
            for stat in ("mean", "max")]


def _comparison(summary) -> list[dict]:
    rows = []
    fig5 = summary.get("fig5_fig6_simulated_rods", {}).get("methods", {})
    for kind in ("exact", "stereo"):
        ours = fig5.get(kind)
        if ours is None:
            continue
        label = f"Fig. 6, 10 rods, {kind} points" + _failed_note(
            summary["fig5_fig6_simulated_rods"], kind)
        rows += _headline_rows(label, PAPER["fig5"], ours, ("_N", "N"), ("_Nm", "N m"))
    fig9 = summary.get("fig9_internal_moments", {}).get("internal_moments", {})
    for kind, per in fig9.items():
        rows.append({"what": f"Fig. 9, internal moment error mean ({kind} points; the "
                             "paper's B-spline: 1.47)",
                     "paper_value": 0.54, "unit": "mN m",
                     "ours": {m: per[m]["mean_mNm"] if m in per else None
                              for m in METHOD_ORDER}})
        rows.append({"what": f"Fig. 9, internal moment error max ({kind}, median seed; the "
                             "paper's B-spline: 3.02)",
                     "paper_value": 0.99, "unit": "mN m",
                     "ours": {m: per[m]["max_mNm_median_seed"] if m in per else None
                              for m in METHOD_ORDER}})
    fig11 = summary.get("fig11_cantilevers", {}).get("methods", {})
    for kind in ("stereo", "exact"):
        ours = fig11.get(kind)
        if ours is None:
            continue
        label = f"Fig. 11, 5 cantilevers, {kind} points" + _failed_note(
            summary["fig11_cantilevers"], kind)
        rows += _headline_rows(label, PAPER["fig11"], ours, ("_pct", "%"), ("_pct", "%"))
    speed = summary.get("speed", {})
    if speed:
        rows.append({"what": "estimation rate, 50 points (one process)",
                     "paper_value": PAPER["speed_hz"], "unit": "Hz",
                     "ours": {m: speed[m]["rate_hz"] if m in speed else None
                              for m in METHOD_ORDER}})
    return rows


def _failed_note(study: dict, label: str) -> str:
    counts = study.get("cases_by_label", {}).get(label)
    if not counts or not counts["failed"]:
        return ""
    return f" ({counts['failed']} of {counts['cases']} cases failed, no estimate)"


def _verdict(row) -> str:
    paper, ours = row["paper_value"], row["ours"].get(DEFAULT_METHOD)
    if not isinstance(paper, float | int) or ours is None:
        return ""
    if row["unit"] == "Hz":
        return "faster" if ours >= paper else "slower"
    return "at or below the paper" if ours <= paper else f"above the paper ({ours / paper:.2g}x)"


def _study_md(summary, sections, comparison, timing, smoke) -> str:
    lines = ["# rodload validation study", "",
             "Generated by `rodload study` (or `rodload report` from the stored results); do "
             "not edit by hand. Every number below comes from the result store "
             "(`.rodload/results.sqlite` by default) and can be regenerated exactly: seeds are "
             "part of every case (see the `*_cases.csv` tables).", ""]
    if smoke:
        lines += ["**Smoke version** (the reduced studies of the test suite).", ""]
    timing = timing or {}
    for key, what in (("last_computing", "Last `rodload study` run that computed cases"),
                      ("last", "Last `rodload study` run")):
        t = timing.get(key)
        if t and (key == "last_computing" or t != timing.get("last_computing")):
            lines += [f"{what}: sweep {t.get('seconds', 0):.0f} s wall time, "
                      f"{t.get('computed', 0)} cases computed, {t.get('reused', 0)} reused "
                      f"from the store, on {t.get('workers', '?')} worker processes (code "
                      f"fingerprint `{t.get('code', '?')}`).", ""]
    lines += ["Methods scored side by side: " + "; ".join(f"`{m}`: {LABELS[m]}"
                                                        for m in METHOD_ORDER) +
              f". The default method is `{DEFAULT_METHOD}`.", "",
              "## Paper vs ours", "",
              "| what | unit | paper | ours: paper | ours: bspline | ours: kirchhoff | "
              "kirchhoff vs paper |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for row in comparison:
        lines.append(f"| {row['what']} | {row['unit']} | {_fmt(row['paper_value'], 3)} | "
                     + " | ".join(_fmt(row["ours"].get(m), 3) for m in METHOD_ORDER)
                     + f" | {_verdict(row)} |")
    lines += ["", *_comparison_notes(summary), ""]
    return "\n".join(lines + sections) + "\n"


def _comparison_notes(summary) -> list[str]:
    notes = ["Notes on the comparison:", ""]
    notes.append("- The paper's Fig. 6 numbers are on its simulated shapes directly (no "
                 "cameras): our exact-points rows are the like-for-like comparison; the "
                 "stereo rows (the same rods rendered, calibrated and reconstructed) go "
                 "beyond the paper.")
    notes.append("- The paper's Fig. 6 numbers come from SOFA shapes of rods it does not "
                 "list; ours from ten Exudyn shapes with wrenches spanning the same ranges "
                 "(scenario file). Our `paper` method is the paper as written: its robust "
                 "frames (Eq. 14 torsion, no bias correction) and Eq. (11); its error on the "
                 "twisted 3D rods is the known limit of Eq. (11) (REFERENCES.md): the Frenet "
                 "torsion is not the material twist. Correcting its frames moves that error "
                 "by about half a percent of twenty (docs/estimator.md).")
    notes.append("- Fig. 9 and Fig. 11 in the paper are real images of real rods; ours are "
                 "simulated (Fig. 9: Gaussian point noise of 5 and 20 um, and the rendered stereo "
                 "pipeline; Fig. 11: the rendered stereo pipeline). Simulation has no rod "
                 "straightness error, no unknown material constants and no clamp compliance,"
                 " which the paper's experiment had; ours is therefore the error of the "
                 "method and the vision pipeline alone.")
    notes.append("- The moment error in % on the cantilevers is taken against the load's "
                 "moment about the clamp (the tip moment of a hanging mass is zero).")
    notes.append("- Speed: the median time of one estimate inside the sweep (a shared 2-core "
                 "machine; `rodload bench` measures it alone) against the paper's MATLAB on an "
                 "Intel Core i5.")
    notes.append("- For scale, later work (REFERENCES.md): Zeng, Sadati and Bergeles (ISMR "
                 "2023, simulation) tip force 10.47 % and moment 2.25 % mean; Xiao and Chen "
                 "(FBG curvature) 5.25 % to 12.87 % of the applied force.")
    return notes
