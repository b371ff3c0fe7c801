"""Stepped and tapered rods: every method with the rod's sections and with a uniform rod.

From the flat rows (one per case, estimator and model; the stored estimate as ``_est`` with
its ``model`` name, "sections" or "uniform mean EI"). Per rod (the load's name up to its
first "-"), measurement (exact 50 and 100 points, 20 um noise), model and method: the mean
force and moment errors, the share of wrench components inside their 95 % intervals and the
force's RMS error over the Cramer-Rao bound (of the true rod, noisy cases).
"""

from __future__ import annotations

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

TABLE = "stepped_rods"
"""Stem of the study's table and figure."""
SECTIONS, UNIFORM = "sections", "uniform mean EI"
ROD_LABELS = {"three": "three sections (EI 9.3 : 3.1 : 1)", "tapered": "tapered (EI 9.4 : 1)"}


def _cell(r: dict) -> str:
    return f"exact {r['n_points']} points" if r["kind"] == "exact" else (
        f"{r['label']}, {r['n_points']} points")


def stepped_table(rows: list[dict]) -> list[dict]:
    """One row per rod, measurement, model and method: counts, mean errors, coverage.

    Returns
    -------
    list of dict
        rod, measurement, model, method, estimates, no_estimate, force_pct_mean,
        moment_pct_mean [%], components_inside (fraction of the six components within their
        95 % intervals, noisy cases; None for exact points or without uncertainties),
        force_rms_over_bound (the sections' model, noisy cases; None without a bound).
    """
    cells = defaultdict(list)
    place = {}  # measurement label -> (exact first, point count)
    for r in rows:
        model = (r.get("_est") or {}).get("model", SECTIONS)
        cells[(r["load"].split("-")[0], _cell(r), model, r["method"])].append(r)
        place[_cell(r)] = (r["kind"] != "exact", r["n_points"])
    order = {m: i for i, m in enumerate(METHOD_ORDER)}
    table = []
    for key in sorted(cells, key=lambda k: (k[0], place[k[1]], k[2] != SECTIONS,
                                            order.get(k[3], 99))):
        sel = cells[key]
        ok = [r for r in sel if r["ok"]]
        inside, sq, bound_sq = [], [], []
        for r in ok:
            est, t = r["_est"], r["_truth"]
            err = np.r_[est["force"], est["moment"]] - np.r_[t["force"], t["moment"]]
            if r["kind"] != "exact" and est.get("std") is not None:
                inside.extend(np.abs(err) <= Z95 * np.asarray(est["std"]))
            if r.get("bound_force_err") is not None:
                sq.append(float(np.sum(err[:3] ** 2)))
                bound_sq.append(r["bound_force_err"] ** 2)
        f = [r["force_pct"] for r in ok if r["force_pct"] is not None]
        m = [r["moment_pct"] for r in ok if r["moment_pct"] is not None]
        table.append({
            "rod": ROD_LABELS.get(key[0], key[0]), "measurement": key[1], "model": key[2],
            "method": key[3], "estimates": len(ok), "no_estimate": len(sel) - len(ok),
            "force_pct_mean": float(np.mean(f)) if f else None,
            "moment_pct_mean": float(np.mean(m)) if m else None,
            "components_inside": float(np.mean(inside)) if inside else None,
            "force_rms_over_bound": (float(np.sqrt(np.mean(sq) / np.mean(bound_sq)))
                                     if sq and key[2] == SECTIONS else None)})
    return table


def cost_of_ignoring(table: list[dict]) -> list[dict]:
    """The uniform rod's mean force error over the sections', per rod, measurement, method.

    Only where both have estimates.
    """
    by = {(t["rod"], t["measurement"], t["model"], t["method"]): t for t in table}
    out = []
    for (rod, cell, model, method), t in by.items():
        u = by.get((rod, cell, UNIFORM, method))
        if model != SECTIONS or u is None or not t["force_pct_mean"] \
                or u["force_pct_mean"] is None:
            continue
        out.append({"rod": rod, "measurement": cell, "method": method,
                    "sections_force_pct": t["force_pct_mean"],
                    "uniform_force_pct": u["force_pct_mean"],
                    "ratio": u["force_pct_mean"] / t["force_pct_mean"]})
    return out


def stepped_figure(table: list[dict], path: Path) -> None:
    """Mean force error per method, with the sections and with the uniform rod, per rod."""
    plt = pyplot()
    rods = list(dict.fromkeys(t["rod"] for t in table))
    cells = list(dict.fromkeys(t["measurement"] for t in table))
    methods = [m for m in METHOD_ORDER if any(t["method"] == m for t in table)]
    fig, axes = plt.subplots(1, len(rods), figsize=(5.5 * len(rods), 3.8), squeeze=False)
    width = 0.8 / (2 * len(cells))
    for ax, rod in zip(axes[0], rods, strict=True):
        for j, (cell, model) in enumerate((c, m) for c in cells for m in (SECTIONS, UNIFORM)):
            values = [next((t["force_pct_mean"] for t in table if t["rod"] == rod
                            and t["measurement"] == cell and t["model"] == model
                            and t["method"] == meth), None) for meth in methods]
            x = np.arange(len(methods)) + (j - len(cells) + 0.5) * width
            ax.bar(x, [np.nan if v is None else max(v, 1e-4) for v in values], width,
                   label=f"{cell}, {model}", hatch="//" if model == UNIFORM else None,
                   alpha=0.9)
        ax.set_yscale("log")
        ax.set_xticks(range(len(methods)), methods)
        ax.set_ylabel("mean tip-force error [%]")
        ax.set_title(rod, fontsize=10)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=7)
    save_figure(fig, path)


def _pct(v) -> str:
    return "" if v is None else f"{v:.3g}"


def stepped_markdown(table: list[dict], cost: list[dict]) -> list[str]:
    """Markdown: per rod a table of the errors with and without the sections."""
    lines = []
    for rod in dict.fromkeys(t["rod"] for t in table):
        lines += [f"**{rod}**", "",
                  "| measurement | method | sections: force / moment [%] | uniform mean EI: "
                  "force / moment [%] | sections: components in 95 % intervals | sections: "
                  "force RMS / bound |", "| --- | --- | --- | --- | --- | --- |"]
        by = {(t["measurement"], t["model"], t["method"]): t for t in table if t["rod"] == rod}
        for (cell, model, method), t in by.items():
            if model != SECTIONS:
                continue
            u = by.get((cell, UNIFORM, method), {})
            inside = t["components_inside"]
            coverage = ("" if inside is None
                        else f"{100 * inside:.3g} % ({t['estimates']} estimates)")
            lines.append(
                f"| {cell} | {method} | {_pct(t['force_pct_mean'])} / "
                f"{_pct(t['moment_pct_mean'])} | {_pct(u.get('force_pct_mean'))} / "
                f"{_pct(u.get('moment_pct_mean'))} | {coverage} | "
                f"{_pct(t['force_rms_over_bound'])} |")
        lines.append("")
    return lines


class SteppedRods(Study):
    """Rods whose stiffness changes along them, with and without their sections."""

    name = "stepped_rods"

    def summarise(self, data: StudyData) -> dict:
        """The default summary, the table (`stepped_table`), the cost of ignoring sections.

        The default summary pools both rod models' estimates, as the model-mismatch study's.
        """
        out = super().summarise(data)
        table = stepped_table(data.rows)
        out["stepped"] = table
        out["cost_of_ignoring"] = cost_of_ignoring(table)
        return out

    def tables(self, data: StudyData) -> dict[str, list[dict]]:
        """The table "stepped_rods" (`stepped_table`)."""
        return {TABLE: stepped_table(data.rows)}

    def figures(self, data: StudyData, tables: dict[str, list[dict]], out: Path) -> list[str]:
        """Mean force errors with and without the sections (`stepped_figure`)."""
        if not tables[TABLE]:
            return []
        stepped_figure(tables[TABLE], out / f"{TABLE}.png")
        return [f"![stepped rods]({TABLE}.png) ([table]({TABLE}.csv))"]

    def results(self, data: StudyData, summary: dict, tables: dict[str, list[dict]]
                ) -> list[str]:
        """Per rod, the errors with the sections and with the uniform rod."""
        return stepped_markdown(summary["stepped"], summary["cost_of_ignoring"])

    def discussion(self, data: StudyData, summary: dict) -> list[str]:
        """What ignoring the sections costs, per method, from the numbers."""
        cost = [c for c in summary["cost_of_ignoring"]
                if c["measurement"].startswith("exact") and c["method"] in ("kirchhoff", "model")]
        if not cost:
            return []
        parts = [f"{c['method']} on the {c['rod'].split(' (')[0]} rod, {c['measurement']}: "
                 f"{_pct(c['uniform_force_pct'])} % instead of {_pct(c['sections_force_pct'])} %"
                 for c in cost]
        return ["What ignoring the sections costs (the uniform rod of the mean EI, the same "
                "length and mass, against the rod's sections; mean tip-force error on exact "
                "points): " + "; ".join(parts) + ". The soft parts' curvature taken with the "
                "mean EI gives internal moments several times too large there and too small "
                "at the stiff base, which no tip wrench reconciles: every method is then off "
                "by several times the force, the model fit included."]
