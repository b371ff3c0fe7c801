"""The image fit beside the two-stage methods on a study's stereo cases.

Per method (the two-stage ones, which estimate from the reconstructed points, and "image",
which fits the rod model to every view's centreline samples of the same images): the case
count, estimates, flagged and no-estimate counts, the mean force and moment errors, the
coverage of the 95 % intervals (the fraction of the estimates' wrench components within
their wrench -/+ 1.96 standard deviations of the truth) and the RMS errors against the
Cramer-Rao bound of the same images (`scenarios._measure_images.image_bound`: calibration and
clamp prior included), over the study and per shape group. A study with stereo cases
subclasses `ImageFitStudy` (its summary gets ``image_fit``) and puts `image_sections` in its
results.
"""

from __future__ import annotations

import numpy as np

from rodload._estimate import Z95
from scenarios.studies._common import (
    METHOD_ORDER,
    Study,
    StudyData,
    efficiency,
    flagged,
    fmt,
    values,
)

IMAGE_METHOD = "image"


def components_within(row: dict) -> np.ndarray | None:
    """Which of the six wrench components lie within the estimate's 95 % interval.

    None without an estimate or without its standard deviations.
    """
    est = row.get("_est") or {}
    if not row["ok"] or est.get("std") is None:
        return None
    err = np.r_[est["force"], est["moment"]] - np.r_[row["_truth"]["force"],
                                                     row["_truth"]["moment"]]
    return np.abs(err) <= Z95 * np.asarray(est["std"], dtype=float)


def method_cell(rows: list[dict]) -> dict:
    """The numbers of one method over `rows` (flat rows of stereo cases).

    Returns
    -------
    dict
        cases, estimates, flagged, no_estimate; force_mean_N, moment_mean_Nm,
        force_mean_pct, moment_mean_pct (over every estimate, flagged ones included; None
        without one); coverage (fraction of the components within their 95 % interval, over
        the estimates with an uncertainty), components (their count); and `efficiency`'s
        entries against the image bound (bound cases, RMS errors, RMS bound, ratios).
    """
    ok = [r for r in rows if r["ok"]]
    inside = [w for w in map(components_within, ok) if w is not None]
    out = {"cases": len(rows), "estimates": len(ok), "flagged": sum(map(flagged, ok)),
           "no_estimate": len(rows) - len(ok),
           "failures": sorted({str(r["reason"]).split(":")[0] for r in rows if not r["ok"]})}
    for key, name in (("force_err", "force_mean_N"), ("moment_err", "moment_mean_Nm"),
                      ("force_pct", "force_mean_pct"), ("moment_pct", "moment_mean_pct")):
        v = values(ok, key)
        out[name] = float(v.mean()) if v.size else None
    out["components"] = 6 * len(inside)
    out["coverage"] = float(np.mean(inside)) if inside else None
    e = efficiency(rows)
    out.update({"bound_cases": e["cases"], **{k: e[k] for k in (
        "force_rms_N", "moment_rms_Nm", "force_bound_N", "moment_bound_Nm",
        "force_efficiency", "moment_efficiency")}})
    # the bound's RMS error relative to the load, per case, averaged over the cases
    for key, name in (("relative_force_error", "bound_force_mean_pct"),
                      ("relative_moment_error", "bound_moment_mean_pct")):
        v = [100 * r["_bound"][key] for r in rows
             if r.get("_bound") and r["_bound"].get(key) is not None]
        out[name] = float(np.mean(v)) if v else None
    return out


def image_summary(rows: list[dict]) -> dict | None:
    """Per method, `method_cell` of a study's stereo rows, overall and per shape group.

    Returns
    -------
    dict or None
        ``{"all": {method: cell}, "by_shape": {shape: {method: cell}}}``; None when no
        stereo case ran the image fit.
    """
    stereo = [r for r in rows if r["kind"] == "stereo"]
    if not any(r["method"] == IMAGE_METHOD for r in stereo):
        return None

    def per_method(sel):
        return {m: method_cell([r for r in sel if r["method"] == m])
                for m in METHOD_ORDER if any(r["method"] == m for r in sel)}

    shapes = list(dict.fromkeys(r["shape"] for r in stereo))
    return {"all": per_method(stereo),
            "by_shape": {s: per_method([r for r in stereo if r["shape"] == s]) for s in shapes}}


def _pct(value) -> str:
    return "" if value is None else f"{100 * value:.1f} %"


def _ratio(rms, ratio, digits: int = 3) -> str:
    return "" if rms is None or ratio is None else f"{rms:.{digits}g} ({ratio:.3g}x)"


def image_table_md(summary: dict) -> list[str]:
    """Markdown lines: the image fit beside the two-stage methods (`image_summary`)."""
    head = ["group", "method", "cases", "estimates", "flagged", "no estimate",
            "force mean [N]", "moment mean [N m]", "force mean [%]", "moment mean [%]",
            "within 95 % (components)", "bound cases", "force RMS [N] (x bound)",
            "moment RMS [N m] (x bound)"]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    groups = [("all stereo cases", summary["all"])] + [
        (f"shape {s}", per) for s, per in summary["by_shape"].items()]
    if len(summary["by_shape"]) == 1:
        groups = groups[:1]
    for group, per in groups:
        for method, c in per.items():
            cover = (f"{_pct(c['coverage'])} of {c['components']}"
                     if c["coverage"] is not None else "")
            cells = [group, method, str(c["cases"]), str(c["estimates"]), str(c["flagged"]),
                     str(c["no_estimate"]), fmt(c["force_mean_N"], 3),
                     fmt(c["moment_mean_Nm"], 3), fmt(c["force_mean_pct"], 3),
                     fmt(c["moment_mean_pct"], 3), cover, str(c["bound_cases"]),
                     _ratio(c["force_rms_N"], c["force_efficiency"]),
                     _ratio(c["moment_rms_Nm"], c["moment_efficiency"])]
            lines.append("| " + " | ".join(cells) + " |")
    return lines


IMAGE_NOTE = (
    "The two-stage methods estimate from the points reconstructed from the images; `image` "
    "fits the rod model to every view's centreline samples of the same images and cameras "
    "(the clamp pose of the conventions as a prior of 0.5 mm and 1 degree). Within 95 %: the "
    "fraction of the estimates' wrench components (six each) within 1.96 of their own "
    "standard deviations of the truth, over the estimates with an uncertainty. Bound: the "
    "Cramér-Rao bound of the tip wrench from these images and calibrated cameras "
    "(`image_wrench_bound`: the true rod, wrench and clamp, the same clamp prior, the "
    "calibration's covariance where the cameras carry one), RMS over the cases estimated, "
    "flagged estimates included; in brackets the RMS error over the RMS bound (the "
    "efficiency). No estimate: the fit did not converge or saw the rod only in part; such "
    "cases count in every column but the errors.")


def image_paragraph(summary: dict) -> list[str]:
    """One paragraph from the numbers: the image fit against the best two-stage method."""
    per = summary["all"]
    img = per.get(IMAGE_METHOD)
    others = {m: c for m, c in per.items() if m != IMAGE_METHOD
              and c["force_mean_N"] is not None}
    if not img or img["force_mean_N"] is None or not others:
        return []
    best = min(others, key=lambda m: others[m]["force_mean_N"])
    b = others[best]
    text = (f"On the {img['cases']} stereo cases the image fit's mean force error is "
            f"{img['force_mean_N']:.3g} N over {img['estimates']} estimates "
            f"({img['flagged']} flagged, {img['no_estimate']} without an estimate), against "
            f"{b['force_mean_N']:.3g} N for the best two-stage method, `{best}` "
            f"({b['estimates']} estimates); mean moment error {img['moment_mean_Nm']:.3g} "
            f"against {b['moment_mean_Nm']:.3g} N m.")
    if img["coverage"] is not None:
        text += (f" Its 95 % intervals hold {100 * img['coverage']:.1f} % of "
                 f"{img['components']} components")
        if b["coverage"] is not None:
            text += f" (`{best}`: {100 * b['coverage']:.1f} % of {b['components']})"
        text += "."
    if img["force_efficiency"] is not None:
        text += (f" Its RMS force error is {img['force_efficiency']:.3g} times the images' "
                 f"bound, its moment error {img['moment_efficiency']:.3g} times, over "
                 f"{img['estimates']} estimates of {img['bound_cases']} cases with a bound.")
    if img.get("bound_force_mean_pct") is not None:
        text += (f" The bound itself is on average {img['bound_force_mean_pct']:.3g} % of the "
                 f"force" + (f" and {img['bound_moment_mean_pct']:.3g} % of the moment"
                             if img.get("bound_moment_mean_pct") is not None else "")
                 + " (its RMS error over the applied load, per case): no unbiased estimate "
                 "from these images has a smaller RMS error, nor a mean error much smaller "
                 "(a Gaussian error's mean is 0.80 to 0.92 of its RMS).")
    return [text]


def image_sections(summary: dict) -> list[str]:
    """The study summary's ``image_fit`` as a heading, its table, note and paragraph."""
    s = summary.get("image_fit")
    if not s:
        return []
    return ["**The image fit beside the two-stage methods (stereo cases)**", "",
            *image_table_md(s), "", IMAGE_NOTE, "", *image_paragraph(s), ""]


class ImageFitStudy(Study):
    """A study with stereo cases: its summary has ``image_fit`` (`image_summary`)."""

    def summarise(self, data: StudyData) -> dict:
        """The default summary and, with image fits, ``image_fit`` (`image_summary`)."""
        out = super().summarise(data)
        images = image_summary(data.rows)
        if images is not None:
            out["image_fit"] = images
        return out
