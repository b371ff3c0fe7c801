"""Fig. 5 and Fig. 6: the ten simulated rods, their shapes and the estimated tip wrenches."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from scenarios.studies._common import (
    COLOURS,
    METHOD_ORDER,
    StudyData,
    exact_frames_paragraph,
    headline_comparison_rows,
    headline_table_md,
    label_cases,
    label_heading,
    short_reason,
    stereo_tip_paragraph,
    values,
)
from scenarios.studies._figures import pyplot, save_figure
from scenarios.studies._images import ImageFitStudy, image_sections

PAPER = {"force_mean_N": 0.062, "force_max_N": 0.26, "moment_mean_Nm": 0.0044,
         "moment_max_Nm": 0.0068}
"""The paper's Fig. 6 errors on its simulated rods (docs/references.md, "The paper")
[N, N m]."""
KINDS = ("exact", "stereo")


def shapes_table(rows: list[dict]) -> list[dict]:
    """The true centreline of each load, one row per point (load, shape, i, x, y, z [m])."""
    shapes, table = {}, []
    for r in rows:
        pts = r["_truth"].get("points")
        if pts is not None and r["load"] not in shapes:
            shapes[r["load"]] = (r["shape"], np.asarray(pts))
    for name, (shape, p) in shapes.items():
        table += [{"load": name, "shape": shape, "i": i, "x": x, "y": y, "z": z}
                  for i, (x, y, z) in enumerate(p)]
    return table


def wrench_table(rows: list[dict]) -> list[dict]:
    """True and estimated wrench components per kind, load and method (estimates only)."""
    table = []
    for kind in KINDS:
        for what in ("force", "moment"):
            for method in METHOD_ORDER:
                sel = [r for r in rows if r["kind"] == kind and r["method"] == method and r["ok"]]
                for r in sel:
                    for c, axis in enumerate("xyz"):
                        table.append({"kind": kind, "load": r["load"], "method": method,
                                      "quantity": f"{what}_{axis}",
                                      "true": r["_truth"][what][c], "est": r["_est"][what][c]})
    return table


def _shapes_figure(table: list[dict], out: Path) -> list[str]:
    plt = pyplot()
    fig = plt.figure(figsize=(8.6, 6))
    ax = fig.add_subplot(projection="3d")
    names = list(dict.fromkeys(t["load"] for t in table))
    for name in names:
        sel = [t for t in table if t["load"] == name]
        p = np.array([[t["x"], t["y"], t["z"]] for t in sel])
        ax.plot(p[:, 0] * 1e3, p[:, 1] * 1e3, p[:, 2] * 1e3, label=f"{name} ({sel[0]['shape']})")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_zlabel("z [mm]")
    ax.set_title(f"Fig. 5: the {len(names)} simulated rods (clamp at the origin)")
    # beside the axes, where it covers no curve
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.08, 1.0))
    save_figure(fig, out / "fig5_shapes.png")
    return ["![Fig. 5 shapes](fig5_shapes.png) ([table](fig5_shapes.csv))"]


WRENCH_MARKERS = {"paper": dict(marker="s", s=22), "bspline": dict(marker="^", s=26),
                  "kirchhoff": dict(marker="o", s=70, facecolors="none", linewidths=1.4),
                  "model": dict(marker="o", s=14), "image": dict(marker="x", s=40,
                                                                 linewidths=1.4)}
"""Fig. 6's marker per method: `kirchhoff` a ring around `model`'s dot where both are exact."""


def _wrench_figure(kinds: list[str], table: list[dict], counts: dict, out: Path) -> list[str]:
    """Estimated against true components; `counts[kind]` = (rods estimated, rods in all).

    Each method has its own marker (`WRENCH_MARKERS`), so that methods on the diagonal
    together stay apart; one legend, right of the panels, of every method drawn.
    """
    from matplotlib.ticker import MaxNLocator

    plt = pyplot()
    fig, axes = plt.subplots(len(kinds), 2, figsize=(10.5, 4.3 * len(kinds) + 0.4),
                             squeeze=False)
    handles = {}
    for i, kind in enumerate(kinds):
        for j, (what, unit, scale) in enumerate((("force", "N", 1.0),
                                                 ("moment", "mN m", 1e3))):
            ax = axes[i, j]
            lim = 0.0
            for method in METHOD_ORDER:
                sel = [t for t in table if t["kind"] == kind and t["method"] == method
                       and t["quantity"].startswith(what + "_")]
                if not sel:
                    continue
                true = scale * np.array([t["true"] for t in sel])
                est = scale * np.array([t["est"] for t in sel])
                lim = max(lim, np.abs(true).max(), np.abs(est).max())
                style = dict(WRENCH_MARKERS.get(method, {"marker": "o", "s": 14}))
                colour = COLOURS[method]
                if style.get("facecolors") == "none":
                    style["edgecolors"] = colour
                else:
                    style["color"] = colour
                handles[method] = ax.scatter(true, est, alpha=0.85, zorder=3, **style)
            lim = 1.1 * lim or 1.0
            ax.plot([-lim, lim], [-lim, lim], color="grey", lw=0.8, zorder=1)
            ax.set_xlim(-lim, lim)
            ax.set_ylim(-lim, lim)
            ax.set_aspect("equal")
            ax.xaxis.set_major_locator(MaxNLocator(nbins=6))
            ax.yaxis.set_major_locator(MaxNLocator(nbins=6))
            ax.grid(color="0.93", lw=0.6)
            ax.set_axisbelow(True)
            ax.set_xlabel(f"true {what} component [{unit}]")
            ax.set_ylabel(f"estimated {what} component [{unit}]")
            done, total = counts[kind]
            ax.set_title(f"{what}, {kind} points: {done} of {total} rods"
                         + (f" ({total - done} failed)" if done < total else ""), fontsize=10)
    fig.suptitle("Fig. 6: estimated against true tip wrench components (3 per rod)")
    names = [m for m in METHOD_ORDER if m in handles]
    fig.legend([handles[m] for m in names] + [axes[0, 0].get_lines()[0]],
               names + ["estimate = truth"], loc="upper left", fontsize=9, frameon=False,
               bbox_to_anchor=(0.85, 0.93), markerscale=1.3)
    fig.tight_layout(rect=(0, 0, 0.85, 0.96), h_pad=1.5, w_pad=1.5)
    save_figure(fig, out / "fig6_wrench.png")
    return ["![Fig. 6 wrench](fig6_wrench.png) ([table](fig6_wrench.csv))"]


def per_rod_table_md(data: StudyData, kind: str) -> str:
    """Markdown: per rod, the mean force [N] / moment [N m] error of each method.

    For stereo points also the point RMS error [µm] and the reconstructed length error [mm].
    """
    rows, failures = data.rows, data.failures
    order = [ld["name"] for ld in data.scenario.loads]
    stereo = kind == "stereo"
    methods = [m for m in METHOD_ORDER if any(r["kind"] == kind and r["method"] == m
                                              for r in rows)] or list(METHOD_ORDER)
    extra = " points RMS [µm] | reconstructed length error [mm] |" if stereo else ""
    lines = ["| load | shape | " + " | ".join(f"{m} force [N] / moment [N m]"
                                             for m in methods) + " |" + extra,
             "| --- | --- |" + " --- |" * (len(methods) + (2 if stereo else 0))]
    failed = {f["load"]: f for f in failures if f["kind"] == kind}
    present = {r["load"] for r in rows + list(failures) if r["kind"] == kind}
    loads = [n for n in order if n in present] or list(present)
    for load in loads:
        sel = [r for r in rows if r["kind"] == kind and r["load"] == load]
        if not sel:
            f = failed[load]
            lines.append(f"| {load} | {f['shape']} | {f['status']}: {short_reason(f['reason'])} |"
                         + " |" * (len(methods) - 1 + (2 if stereo else 0)))
            continue
        cells = []
        for m in methods:
            ms = [r for r in sel if r["method"] == m]
            if not ms:
                cells.append("")
                continue
            ok = [r for r in ms if r["ok"]]
            if not ok:
                cells.append("no estimate")
                continue
            cells.append(f"{values(ok, 'force_err').mean():.3g} / "
                         f"{values(ok, 'moment_err').mean():.3g}")
        if stereo:
            meas = [r["_measurement"] for r in sel]
            cells.append(f"{1e6 * np.mean([m['point_rms'] for m in meas]):.3g}")
            cells.append(f"{1e3 * np.mean([m['length_error'] for m in meas]):.3g}")
        lines.append(f"| {load} | {sel[0]['shape']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


class SimulatedRods(ImageFitStudy):
    """Fig. 5 (shapes) and Fig. 6 (estimated against true wrench) on exact and stereo points."""

    name = "fig5_fig6_simulated_rods"

    def tables(self, data: StudyData) -> dict[str, list[dict]]:
        """fig5_shapes (the true centrelines) and fig6_wrench (wrench components)."""
        out = {}
        shapes = shapes_table(data.rows)
        if shapes:
            out["fig5_shapes"] = shapes
        if any(r["kind"] in KINDS for r in data.rows):
            out["fig6_wrench"] = wrench_table(data.rows)
        return out

    def figures(self, data: StudyData, tables: dict[str, list[dict]], out: Path) -> list[str]:
        """The shapes in 3D; estimated against true components per kind (rows) and quantity."""
        links = []
        if "fig5_shapes" in tables:
            links += _shapes_figure(tables["fig5_shapes"], out)
        if "fig6_wrench" in tables:
            kinds = [k for k in KINDS if any(r["kind"] == k for r in data.rows)]
            counts = {}
            for k in kinds:
                done = {r["load"] for r in data.rows if r["kind"] == k}
                lost = {f["load"] for f in data.failures if f["kind"] == k}
                counts[k] = (len(done), len(done | lost))
            links += _wrench_figure(kinds, tables["fig6_wrench"], counts, out)
        return links

    def results(self, data: StudyData, summary: dict, tables: dict[str, list[dict]]
                ) -> list[str]:
        """Per kind: the headline table and the per-rod table."""
        text = []
        for kind in KINDS:
            if kind in summary["methods"]:
                text += [label_heading(summary, kind), "",
                         headline_table_md(summary["methods"][kind], pct=True), "",
                         "Per rod, mean error (force [N] / moment [N m]):", "",
                         per_rod_table_md(data, kind), ""]
        return text + image_sections(summary)

    def discussion(self, data: StudyData, summary: dict) -> list[str]:
        """The reconstructions short of the tip; the `paper` method against the default."""
        return stereo_tip_paragraph(data.rows) + exact_frames_paragraph(summary, data.rows)

    def comparison(self, summary: dict) -> list[dict]:
        """Mean and max force [N] and moment [N m] errors per kind against Fig. 6's."""
        rows = []
        for kind in KINDS:
            ours = summary.get("methods", {}).get(kind)
            if ours is None:
                continue
            label = f"Fig. 6, {summary['loads']} rods, {kind} points"
            rows += headline_comparison_rows(label, PAPER, ours, ("_N", "N"), ("_Nm", "N m"),
                                             cases=label_cases(summary, kind))
        return rows

    def comparison_notes(self) -> list[str]:
        """What the paper's Fig. 6 numbers are, and what ours are."""
        return [
            "- The paper's Fig. 6 numbers are on its simulated shapes directly (no "
            "cameras): our exact-points rows are the like-for-like comparison; the "
            "stereo rows (the same rods rendered, calibrated and reconstructed) go "
            "beyond the paper.",
            "- The paper's Fig. 6 numbers come from SOFA shapes of rods it does not "
            "list; ours from the scenario file's Exudyn shapes, with wrenches spanning the "
            "same ranges. Our `paper` method is the paper as written: its robust "
            "frames (Eq. 14 torsion, no bias correction) and Eq. (11); its error on the "
            "twisted 3D rods is the known limit of Eq. (11) (docs/references.md, \"The limit of "
            "Eq. (11) in 3D\"): the Frenet "
            "torsion is not the material twist. How much correcting its frames changes "
            "is measured in docs/estimator.md, \"Literal or corrected frames\"."]
