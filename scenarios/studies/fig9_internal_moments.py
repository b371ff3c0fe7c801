"""Fig. 9: the internal moment along a rod under a tip force, from noisy and stereo points."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from scenarios.studies._common import (
    COLOURS,
    DEFAULT_METHOD,
    METHOD_ORDER,
    StudyData,
    comparison_row,
    efficiency_by_method,
    efficiency_sections,
    headline_table_md,
    label_cases,
    label_heading,
    noise_against_stereo,
)
from scenarios.studies._figures import pyplot, save_figure
from scenarios.studies._images import ImageFitStudy, image_sections

PAPER = {"paper": {"mean_mNm": 0.54, "max_mNm": 0.99},
         "bspline": {"mean_mNm": 1.47, "max_mNm": 3.02}}
"""The paper's Fig. 9 internal moment errors, its method and its B-spline baseline
(docs/references.md, "The paper") [mN m]."""
MODEL_TARGET = {20e-6: 1.5}
"""The target for `model` per noise level [m]: its RMS tip-force error within this
factor of the Cramer-Rao bound (a goal set for the method, not a measurement)."""


def moment_errors(rows: list[dict]) -> tuple[list[dict], dict]:
    """Per-point internal moment errors of every (case, method), and per-method summaries.

    Returns
    -------
    table : list of dict
        One row per point used: kind (the measurement label), seed, method, s [m], m_true,
        m_est and error = |m_est - m_true| [N m].
    summary : dict
        ``summary[label][method]``: measurements, the mean error over all points and the
        largest error of the median and of the worst measurement [mN m].
    """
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


def bound_summary(rows: list[dict]) -> dict:
    """The tip wrench against the Cramer-Rao bound per noise level, and `model`'s target.

    Returns
    -------
    dict
        ``efficiency[label][method]`` (`efficiency_by_method`); ``bound[label]``: the
        bound's force error [N] and its share of |f| [-], the force components' bounds on
        the standard deviation along and across the clamp's axis [N], the moment error [N m]
        and the tip deflection [-] of the case; ``model_target[label]`` where `MODEL_TARGET`
        has the label's noise. Empty without cases with a bound.
    """
    bounded = [r for r in rows if r.get("_bound") and "force_error" in r["_bound"]]
    if not bounded:
        return {}
    out = {"efficiency": {}, "bound": {}, "model_target": {}}
    for label in dict.fromkeys(r["label"] for r in bounded):
        sel = [r for r in bounded if r["label"] == label]
        out["efficiency"][label] = efficiency_by_method(sel)
        b, truth = sel[0]["_bound"], sel[0]["_truth"]
        std = np.asarray(b["std"][:3])
        force = np.asarray(truth["force"], float)
        # the clamp's axis is x (docs/conventions.md); across: the largest of y and z
        out["bound"][label] = {"cases": len({r["case"] for r in sel}),
                               "force_error_N": b["force_error"],
                               "relative_force_error": b["relative_force_error"],
                               "force_std_axial_N": float(std[0]),
                               "force_std_across_N": float(std[1:].max()),
                               "moment_error_Nm": b["moment_error"],
                               "force_N": float(np.linalg.norm(force)),
                               "deflection_ratio": truth["deflection_ratio"]}
        target = MODEL_TARGET.get(sel[0]["noise"])
        e = out["efficiency"][label].get("model")
        if target is not None and e and e["force_efficiency"] is not None:
            out["model_target"][label] = {"target": target,
                                          "force_efficiency": e["force_efficiency"],
                                          "estimates": e["estimates"],
                                          "met": e["force_efficiency"] <= target}
    return out


def bound_lines(summary: dict) -> list[str]:
    """The tip wrench against the bound, the target of `model`, and why the bound is large."""
    if not summary.get("efficiency"):
        return []
    lines = efficiency_sections(summary)
    for label, t in summary["model_target"].items():
        lines += [f"**Target** (`model`'s RMS force error within {t['target']:g} times the "
                  f"bound, {label}): {'met' if t['met'] else 'not met'}, "
                  f"{t['force_efficiency']:.3g} times over {t['estimates']} estimates.", ""]
    parts = []
    for label, b in summary["bound"].items():
        parts.append(f"{label}: {b['force_error_N']:.3g} N, {100 * b['relative_force_error']:.3g}"
                     f" % of the {b['force_N']:.3g} N force (standard deviation "
                     f"{b['force_std_axial_N']:.3g} N along the clamp's axis against "
                     f"{b['force_std_across_N']:.3g} N across it)")
    first = next(iter(summary["bound"].values()))
    ratio = first["force_std_axial_N"] / first["force_std_across_N"]
    lines += ["Why the bound is large here: the best any unbiased estimator can do with the "
              "force is " + "; ".join(parts) + ". It is the force along the clamp's axis that "
              "the points barely tell. That force bends the rod only through its lever arm, "
              "the rod's transverse deflection (at most "
              f"{100 * first['deflection_ratio']:.2g} % of the length here, at the tip), where "
              "the transverse force's lever arm is the distance along the rod; the ratio of the "
              f"two standard deviations is {ratio:.2g}, that of the lever arms about "
              f"{1 / first['deflection_ratio']:.2g}. The less a cantilever deflects, the less "
              "its points tell of the axial force.", ""]
    return lines


class InternalMoments(ImageFitStudy):
    """Fig. 9: internal moment errors along the rod, and the tip wrench, per measurement."""

    name = "fig9_internal_moments"

    def summarise(self, data: StudyData) -> dict:
        """The default summary and ``internal_moments[label][method]`` (`moment_errors`)."""
        out = super().summarise(data)
        if data.rows:
            out["internal_moments"] = moment_errors(data.rows)[1]
        out.update(bound_summary(data.rows))
        return out

    def tables(self, data: StudyData) -> dict[str, list[dict]]:
        """fig9_moments: the per-point moment errors."""
        table = moment_errors(data.rows)[0]
        return {"fig9_moments": table} if table else {}

    def figures(self, data: StudyData, tables: dict[str, list[dict]], out: Path) -> list[str]:
        """|m(s)| of the truth and of each method, one panel per measurement (first seed)."""
        table = tables.get("fig9_moments")
        if not table:
            return []
        plt = pyplot()
        kinds = list(dict.fromkeys(t["kind"] for t in table))
        fig, axes = plt.subplots(1, len(kinds), figsize=(4.2 * len(kinds) + 1.6, 4.0),
                                 squeeze=False, sharey=False)
        for j, (ax, kind) in enumerate(zip(axes[0], kinds, strict=True)):
            seed = min(t["seed"] for t in table if t["kind"] == kind)
            per = {m: [t for t in table if t["kind"] == kind and t["method"] == m
                       and t["seed"] == seed] for m in METHOD_ORDER}
            longest = max(per.values(), key=len)       # the truth at the most points used
            ax.plot([1e3 * t["s"] for t in longest], [1e3 * t["m_true"] for t in longest],
                    color="0.55", lw=4, label="truth (simulator)", zorder=1)
            for method, sel in per.items():
                if sel:
                    ax.plot([1e3 * t["s"] for t in sel], [1e3 * t["m_est"] for t in sel], "o-",
                            ms=2.5, lw=1.1, color=COLOURS[method], label=method)
            top = 1.6e3 * max(t["m_true"] for t in table if t["kind"] == kind)
            ax.set_ylim(0, top)
            ax.grid(color="0.92", lw=0.6)
            ax.set_axisbelow(True)
            ax.set_xlabel("arc length s [mm]")
            if j == 0:
                ax.set_ylabel("|m(s)| [mN m]")
            ax.set_title(f"{kind.replace(' um', ' µm')} points (seed {seed})", fontsize=10)
        handles, labels = axes[0, 0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="upper left", bbox_to_anchor=(0.86, 0.88),
                   fontsize=9, frameon=False)
        fig.suptitle("Fig. 9: internal bending moment along the rod, one measurement each "
                     "(y clipped at 1.6 x the largest true moment)", fontsize=10)
        fig.tight_layout(rect=(0, 0, 0.86, 1))
        save_figure(fig, out / "fig9_moments.png")
        return ["![Fig. 9 moments](fig9_moments.png) ([table](fig9_moments.csv))"]

    def results(self, data: StudyData, summary: dict, tables: dict[str, list[dict]]
                ) -> list[str]:
        """The internal moment errors per measurement and method; the tip wrench tables."""
        lines = ["| measurement | method | measurements | mean error [mN m] | "
                 "max error, median seed [mN m] | max error, worst seed [mN m] |",
                 "| --- | --- | --- | --- | --- | --- |"]
        for kind, per in summary["internal_moments"].items():
            for m in METHOD_ORDER:
                if m in per:
                    v = per[m]
                    lines.append(f"| {kind} | {m} | {v['measurements']} | "
                                 f"{v['mean_mNm']:.3g} | {v['max_mNm_median_seed']:.3g} | "
                                 f"{v['max_mNm_worst_seed']:.3g} |")
        text = ["Internal moment error |m_est(s) - m_true(s)| at the points each "
                "estimator uses. The per-point moments of `kirchhoff` are the robust "
                "Frenet bending moments EI kappa b (the same frames as `paper`, without "
                "the GJ tau t term of Eq. (11)); on a planar rod the true twisting moment "
                "is zero, so whatever torsion the noise makes the frames turn by adds "
                "straight to the error of `paper` and `bspline`.", "", *lines, ""]
        for kind in summary.get("methods", {}):
            text += ["Tip wrench, " + label_heading(summary, kind) + ":", "",
                     headline_table_md(summary["methods"][kind]), ""]
        return text + bound_lines(summary) + image_sections(summary)

    def discussion(self, data: StudyData, summary: dict) -> list[str]:
        """The default method's bending-only moments against Eq. (11)'s, and why."""
        moments = summary.get("internal_moments", {})
        parts = []
        for label, per in moments.items():
            if DEFAULT_METHOD in per and "paper" in per:
                parts.append(f"{label}: {per[DEFAULT_METHOD]['mean_mNm']:.3g} mN m bending "
                             f"only against {per['paper']['mean_mNm']:.3g} mN m with Eq. (11)")
        near = [label for label, per in moments.items() if DEFAULT_METHOD in per
                and per[DEFAULT_METHOD]["mean_mNm"] <= 2 * PAPER["paper"]["mean_mNm"]]
        if not parts:
            return noise_against_stereo(summary, data.rows)
        return noise_against_stereo(summary, data.rows) + [
            "Mean internal moment errors, robust frames (" + "; ".join(parts) + "). "
            + (f"With {' and with '.join(near)} points the bending moments EI kappa b "
               f"alone come within a factor 2 of the paper's {PAPER['paper']['mean_mNm']:g} "
               "mN m. " if near else "")
            + "The GJ tau t term of Eq. (11) adds the torsion that point noise makes the "
            "frames turn by (the true torsion of this planar rod is zero), and that term "
            "dominates the error of `paper` and `bspline`. The paper does not say whether "
            "its Fig. 9 includes the twisting part."]

    def comparison(self, summary: dict) -> list[dict]:
        """Mean and (median-seed) max internal moment errors per measurement [mN m]."""
        rows = []
        for kind, per in summary.get("internal_moments", {}).items():
            cases = label_cases(summary, kind)
            estimated = per[DEFAULT_METHOD]["measurements"] if DEFAULT_METHOD in per else 0
            for stat, key, what in (("mean", "mean_mNm", f"{kind} points"),
                                    ("max", "max_mNm_median_seed", f"{kind}, median seed")):
                rows.append(comparison_row(
                    f"Fig. 9, internal moment error {stat} ({what}; the paper's B-spline: "
                    f"{PAPER['bspline'][stat + '_mNm']:g})", PAPER["paper"][stat + "_mNm"],
                    per, key, "mN m", cases=cases, estimated=estimated))
        return rows

    def comparison_notes(self) -> list[str]:
        """Real rods in the paper, simulated ones here (shared with Fig. 11)."""
        return [
            "- Fig. 9 and Fig. 11 in the paper are real images of real rods; ours are "
            "simulated (Fig. 9: Gaussian point noise, and the rendered stereo pipeline; "
            "Fig. 11: the rendered stereo pipeline). Simulation has no rod "
            "straightness error, no unknown material constants and no clamp compliance,"
            " which the paper's experiment had; ours is therefore the error of the "
            "method and the vision pipeline alone."]
