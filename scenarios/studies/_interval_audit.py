"""Across every study: whether the estimates' intervals and flags say what their errors are.

Three counts over every scored estimate that carries a standard deviation, per method:

- *far off, unflagged*: components of estimates not flagged unreliable whose error exceeds
  4 standard deviations (a Gaussian gives 6.3e-5 of them);
- *flagged, yet within 2 std*: estimates whose six components all lie within 2 standard
  deviations of the truth but that are flagged unreliable (a flag a user heeds for nothing);
- *smoothed-points flags on independent noise*: estimates of exact or independently noisy
  points flagged as smoothed (`rodload._smoothed_points`), which those points are not, where
  the estimator's rod model is the truth's (``model_holds``: elsewhere, the model-mismatch
  study's imperfect truths and wrong models, a rod model that does not hold leaves the same
  smooth residual, and the flag says so).
"""

from __future__ import annotations

import numpy as np

FAR = 4.0
"""Standard deviations beyond which an unflagged component counts as far off."""

NEAR = 2.0
"""Standard deviations within which every component of a flagged estimate counts as near."""

SMOOTHED_FLAG = "smoothed points:"
"""How `TipWrench.flags` begins the smoothed-points flag."""


def _z(row: dict) -> np.ndarray | None:
    est = row.get("_est") or {}
    if not row["ok"] or est.get("std") is None:
        return None
    truth = np.r_[row["_truth"]["force"], row["_truth"]["moment"]]
    err = np.r_[est["force"], est["moment"]] - truth
    std = np.asarray(est["std"], dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(std > 0, np.abs(err) / std, np.where(err == 0, 0.0, np.inf))


def interval_audit(rows: list[dict]) -> dict:
    """The three counts per method over the flat rows of every study (`flat_rows`).

    Returns
    -------
    dict
        Per method: ``estimates`` (with a std), ``components`` and ``unflagged_components``
        (6 a estimate), ``far_unflagged`` (count) and ``far_unflagged_fraction`` (of the
        unflagged components), ``near`` (estimates within `NEAR` std in every component),
        ``near_flagged`` and its fraction of ``near``, ``independent`` (estimates of exact
        or noisy points whose rod model holds), ``smoothed_flagged`` and its fraction of
        ``independent``, ``calibrated`` (the method's covariance is calibrated; "bspline"'s
        is not, and every one of its estimates is flagged for it). Fractions are None over nothing.
    """
    out: dict = {}
    for row in rows:
        z = _z(row)
        if z is None:
            continue
        cell = out.setdefault(row["method"], {
            "estimates": 0, "components": 0, "unflagged_components": 0, "far_unflagged": 0,
            "near": 0, "near_flagged": 0, "independent": 0, "smoothed_flagged": 0,
            "calibrated": True})
        flagged = row.get("reliable") is False
        cell["estimates"] += 1
        cell["components"] += len(z)
        cell["calibrated"] &= bool(row["_est"].get("calibrated", True))
        if not flagged:
            cell["unflagged_components"] += len(z)
            cell["far_unflagged"] += int(np.sum(z > FAR))
        if np.all(z <= NEAR):
            cell["near"] += 1
            cell["near_flagged"] += int(flagged)
        if row["kind"] in ("exact", "noisy") and row.get("model_holds", True):
            cell["independent"] += 1
            cell["smoothed_flagged"] += int(SMOOTHED_FLAG in (row.get("flags") or ""))
    for cell in out.values():
        for count, of in (("far_unflagged", "unflagged_components"), ("near_flagged", "near"),
                          ("smoothed_flagged", "independent")):
            cell[f"{count}_fraction"] = cell[count] / cell[of] if cell[of] else None
    return out


def _share(count: int, of: int) -> str:
    return f"{count} of {of:,}" + (f" ({100 * count / of:.2g} %)" if of else "")


def interval_audit_markdown(audit: dict, order) -> list[str]:
    """Markdown lines: the audit's table, methods in `order` first, and what it counts."""
    methods = [m for m in order if m in audit] + sorted(set(audit) - set(order))
    lines = ["## Intervals and flags across every study", "",
             "| method | estimates | unflagged components beyond 4 std | flagged, yet within "
             "2 std in every component | smoothed-points flag on exact or independent-noise "
             "points |", "| --- | --- | --- | --- | --- |"]
    for m in methods:
        c = audit[m]
        mark = "" if c["calibrated"] else " (not calibrated: every estimate flagged)"
        lines.append(f"| {m}{mark} | {c['estimates']:,} | "
                     f"{_share(c['far_unflagged'], c['unflagged_components'])} | "
                     f"{_share(c['near_flagged'], c['near'])} | "
                     f"{_share(c['smoothed_flagged'], c['independent'])} |")
    return lines + [
        "", f"Every scored estimate with a standard deviation, of every study: a component is "
        f"beyond {FAR:g} std when its error exceeds {FAR:g} of its standard deviation (a "
        f"Gaussian puts 6.3e-5 of them there); an estimate is within {NEAR:g} std when all "
        "six components are; the smoothed-points flag says the points' errors are smooth "
        "along the rod, which exact and independently noisy points are not (counted where the "
        "estimator's rod model is the truth's: with an imperfect truth or a wrong model, the "
        "model-mismatch and stepped-rods studies', the flag is right to say the rod model "
        "does not hold). Flagged means "
        "the estimate's own `reliable` is false (a two-stage estimate also when the "
        "reconstruction flagged its points).", ""]
