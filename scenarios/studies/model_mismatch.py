"""Model mismatch: what each method makes of a rod model that is wrong.

From the flat rows (one per case and estimator, the stored estimate as ``_est`` with its
``model`` name, the truth as ``_truth`` with its ``imperfections``). A mismatch is either in
the ground truth (what the laboratory's model leaves out: a natural curvature, a point force
at mid-length, a compliant clamp) or in the model the estimator is given (Young's modulus, no
self-weight, the clamp pose). The summary takes one mismatch at a time against the nominal
pair, on exact points (the mismatch alone) and on noisy points (with the flags and coverage).
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from rodload._estimate import Z95
from scenarios.studies._common import (
    METHOD_ORDER,
    Study,
    StudyData,
)
from scenarios.studies._figures import pyplot, save_figure

NOMINAL_MODEL = "nominal"
NO_MISMATCH = "none"
TABLE = "model_mismatch"
"""Stem of the study's table and figure (``model_mismatch.csv``, ``model_mismatch.png``)."""


def truth_mismatch(truth: dict) -> str:
    """A label of what a case's ground truth adds to the nominal rod ("none" if nothing)."""
    imp = truth.get("imperfections") or {}
    parts = []
    if any(imp.get("natural_curvature", [0, 0])):
        k = math.hypot(*imp["natural_curvature"])
        parts.append(f"natural curvature {k:.3g} 1/m")
    if any(imp.get("mid_force", [0, 0, 0])):
        ratio = np.linalg.norm(imp["mid_force"]) / max(np.linalg.norm(truth["force"]), 1e-300)
        parts.append(f"mid-length force {100 * ratio:.3g} %")
    if imp.get("clamp_stiffness") is not None:
        parts.append(f"clamp spring {imp['clamp_stiffness']:g} N m/rad")
    return ", ".join(parts) or NO_MISMATCH


def _methods(rows) -> list[str]:
    present = {r["method"] for r in rows}
    return [m for m in METHOD_ORDER if m in present] + sorted(present - set(METHOD_ORDER))


def mismatch_rows(rows: list[dict]) -> list[dict]:
    """One row per estimate: its mismatches, errors, flag and interval coverage.

    Returns
    -------
    list of dict
        base (the load's name up to its first space), truth (`truth_mismatch`), model,
        method, kind, seed, ok, force_pct, moment_pct [%], reliable, inside (all six
        components within their 95 % intervals).
    """
    out = []
    for r in rows:
        est = r.get("_est") or {}
        inside = None
        if r["ok"] and est.get("std") is not None:
            t = r["_truth"]
            err = np.r_[est["force"], est["moment"]] - np.r_[t["force"], t["moment"]]
            inside = bool(np.all(np.abs(err) <= Z95 * np.asarray(est["std"])))
        out.append({"base": r["load"].split(" ")[0], "truth": truth_mismatch(r["_truth"]),
                    "model": est.get("model", NOMINAL_MODEL), "method": r["method"],
                    "kind": r["kind"], "seed": r["seed"], "ok": bool(r["ok"]),
                    "force_pct": r.get("force_pct"), "moment_pct": r.get("moment_pct"),
                    "reliable": r.get("reliable", est.get("reliable")), "inside": inside})
    return out


def mismatch_table(rows: list[dict]) -> list[dict]:
    """Per kind, truth, model and method (from `mismatch_rows`): counts and mean errors.

    Returns
    -------
    list of dict
        kind, truth, model, method, estimates, no_estimate, force_pct_mean,
        moment_pct_mean [%], unflagged, all_inside (fraction of estimates whose six 95 %
        intervals all hold the truth; None without uncertainties).
    """
    cells = defaultdict(list)
    for r in rows:
        cells[(r["kind"], r["truth"], r["model"], r["method"])].append(r)
    order = {m: i for i, m in enumerate(_methods(rows))}
    table = []
    for key in sorted(cells, key=lambda k: (k[0], k[1] != NO_MISMATCH, k[1],
                                            k[2] != NOMINAL_MODEL, k[2], order[k[3]])):
        sel = cells[key]
        ok = [r for r in sel if r["ok"]]
        f = [r["force_pct"] for r in ok if r["force_pct"] is not None]
        m = [r["moment_pct"] for r in ok if r["moment_pct"] is not None]
        inside = [r["inside"] for r in ok if r["inside"] is not None]
        table.append({"kind": key[0], "truth": key[1], "model": key[2], "method": key[3],
                      "estimates": len(ok), "no_estimate": len(sel) - len(ok),
                      "force_pct_mean": float(np.mean(f)) if f else None,
                      "moment_pct_mean": float(np.mean(m)) if m else None,
                      "unflagged": sum(1 for r in ok if r["reliable"]),
                      "all_inside": float(np.mean(inside)) if inside else None})
    return table


def one_at_a_time(table: list[dict], kind: str = "exact") -> list[dict]:
    """The rows of `table` with one mismatch against the nominal pair, plus the nominal."""
    return [t for t in table if t["kind"] == kind
            and (t["truth"] == NO_MISMATCH or t["model"] == NOMINAL_MODEL)]


def _label(t: dict) -> str:
    if t["truth"] == NO_MISMATCH and t["model"] == NOMINAL_MODEL:
        return "no mismatch"
    return t["truth"] if t["model"] == NOMINAL_MODEL else f"model: {t['model']}"


def mismatch_summary(rows: list[dict]) -> dict:
    """The study's numbers, JSON-able.

    Per kind and mismatch (one at a time), per method the mean errors; and per mismatch the
    method with the smallest mean force error on exact points (``trust``).
    """
    table = mismatch_table(mismatch_rows(rows))
    out: dict = {"kinds": {}, "trust": {}}
    for kind in sorted({t["kind"] for t in table}):
        cells = out["kinds"].setdefault(kind, {})
        for t in one_at_a_time(table, kind):
            cells.setdefault(_label(t), {})[t["method"]] = {
                k: t[k] for k in ("estimates", "no_estimate", "force_pct_mean",
                                  "moment_pct_mean", "unflagged", "all_inside")}
    for label, by_method in out["kinds"].get("exact", {}).items():
        scored = {m: v["force_pct_mean"] for m, v in by_method.items()
                  if v["force_pct_mean"] is not None}
        if scored:
            best = min(scored, key=scored.get)
            out["trust"][label] = {"method": best, "force_pct_mean": scored[best]}
    return out


def mismatch_figure(table: list[dict], path: Path) -> None:
    """Mean force error per mismatch (one at a time, exact points) and method, log scale."""
    plt = pyplot()
    rows = one_at_a_time(table)
    labels = list(dict.fromkeys(_label(t) for t in rows))
    methods = _methods(rows)
    grid = np.full((len(labels), len(methods)), np.nan)
    for t in rows:
        if t["force_pct_mean"] is not None:
            grid[labels.index(_label(t)), methods.index(t["method"])] = t["force_pct_mean"]
    from matplotlib.colors import LogNorm

    fig, ax = plt.subplots(figsize=(7, 0.4 * len(labels) + 1.5))
    positive = grid[np.isfinite(grid) & (grid > 0)]
    lo = 10.0 ** np.floor(np.log10(positive.min())) if positive.size else 1e-3
    hi = 10.0 ** np.ceil(np.log10(positive.max())) if positive.size else 1e2
    norm = LogNorm(vmin=lo, vmax=max(hi, 10 * lo))
    im = ax.imshow(np.clip(grid, lo, None), aspect="auto", cmap="viridis", norm=norm)
    for i in range(len(labels)):
        for j in range(len(methods)):
            if np.isfinite(grid[i, j]):
                ax.text(j, i, f"{grid[i, j]:.3g}", ha="center", va="center", fontsize=7,
                        color="w" if norm(max(grid[i, j], lo)) < 0.5 else "k")
            else:
                ax.text(j, i, "no estimate", ha="center", va="center", fontsize=7)
    counts = sorted({t["estimates"] for t in rows if t.get("estimates")})
    ax.set_xticks(range(len(methods)), methods)
    ax.set_yticks(range(len(labels)), labels, fontsize=8)
    fig.colorbar(im, ax=ax, label="mean force error [% of applied]")
    ax.set_title("Mean tip-force error under one mismatch, exact points"
                 + (f"\n(each cell the mean over {' or '.join(map(str, counts))} estimates)"
                    if counts else ""), fontsize=10)
    fig.tight_layout()
    save_figure(fig, path)


def mismatch_markdown(summary: dict) -> list[str]:
    """Markdown lines: the one-at-a-time table (exact points) and which method to trust."""
    exact = summary["kinds"].get("exact", {})
    methods = _methods([{"method": m} for cell in exact.values() for m in cell])
    lines = ["| mismatch | " + " | ".join(f"{m} force / moment [%]" for m in methods) + " |",
             "| --- | " + " | ".join("---" for _ in methods) + " |"]

    def cell(v):
        if v is None or v["force_pct_mean"] is None:
            return "no estimate"
        return f"{v['force_pct_mean']:.3g} / {v['moment_pct_mean']:.3g}"

    for label, by_method in exact.items():
        lines.append(f"| {label} | " + " | ".join(cell(by_method.get(m)) for m in methods)
                     + " |")
    lines.append("")
    for label, best in summary["trust"].items():
        lines.append(f"- {label}: trust {best['method']} (mean force error "
                     f"{best['force_pct_mean']:.3g} %).")
    return lines + [""]


class ModelMismatch(Study):
    """Each method's error under one mismatch of the rod model at a time."""

    name = "model_mismatch"

    def summarise(self, data: StudyData) -> dict:
        """The default summary and ``mismatch`` (`mismatch_summary`)."""
        out = super().summarise(data)
        out["mismatch"] = mismatch_summary(data.rows)
        return out

    def tables(self, data: StudyData) -> dict[str, list[dict]]:
        """The table "model_mismatch" (`mismatch_table`: every kind, truth, model, method)."""
        return {TABLE: mismatch_table(mismatch_rows(data.rows))}

    def figures(self, data: StudyData, tables: dict[str, list[dict]], out: Path) -> list[str]:
        """The one-at-a-time force errors (`mismatch_figure`)."""
        mismatch_figure(tables[TABLE], out / f"{TABLE}.png")
        return [f"![model mismatch]({TABLE}.png) ([table]({TABLE}.csv))"]

    def results(self, data: StudyData, summary: dict, tables: dict[str, list[dict]]
                ) -> list[str]:
        """The one-at-a-time table and the method to trust (`mismatch_markdown`)."""
        return mismatch_markdown(summary["mismatch"])
