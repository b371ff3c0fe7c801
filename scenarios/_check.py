"""The regression check: a study's figures against committed reference figures.

`summary_from_store` computes the report's summary (summary.json's content) from the store
alone, writing nothing; `check_summary` compares it with a reference summary (the committed
``reports/summary.json``, or a smoke report's) figure by figure and returns what moved.

Tolerances (docs/study.md, "Regression check"):

- counts (integers: cases, estimates, flagged, failed) and words (strings, booleans) must be
  equal;
- a number may move by ``RTOL`` of its reference value, at least ``ATOL`` (a figure that is
  zero stays zero); summary.json stores 6 significant digits, so RTOL is 200 times its
  rounding, and far above the rounding a machine's BLAS or thread count makes (the 17th
  digit, through an iterative fit the 5th at most);
- a headline mean over cases that differ by their seeds may move by at most
  ``SPREAD_FRACTION`` of its seed-to-seed spread where that is smaller: the standard error
  of the mean over its cases, sigma / sqrt(n), the spread a redraw of the seeds gives it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from scenarios._report import _clean, coverage, load_study
from scenarios._store import ResultStore
from scenarios.studies import STUDIES
from scenarios.studies._common import HEADLINE_ERRORS, flagged, values

RTOL = 1e-3
"""Relative tolerance of a number."""
ATOL = 1e-12
"""Absolute tolerance of a number (a figure that is zero, in SI units)."""
SPREAD_FRACTION = 0.1
"""The largest move of a headline mean, as a fraction of its seed-to-seed spread."""


@dataclass(frozen=True)
class Moved:
    """A figure that moved: where in the summary, its reference and current values."""

    path: str
    reference: object
    current: object
    tolerance: float | None = None

    def __str__(self) -> str:
        if self.current is _MISSING:
            return f"{self.path}: {_short(self.reference)} in the reference, missing now"
        if _number(self.reference) and _number(self.current) and self.tolerance is not None:
            diff = self.current - self.reference
            rel = (f", {abs(diff) / abs(self.reference):.2g} of it" if self.reference
                   else "")
            return (f"{self.path}: {self.reference:.6g} -> {self.current:.6g} (moved by "
                    f"{diff:+.3g}{rel}; tolerance {self.tolerance:.3g})")
        return f"{self.path}: {_short(self.reference)} -> {_short(self.current)}"


def _short(v) -> str:
    if isinstance(v, dict | list):
        return f"({type(v).__name__} of {len(v)})"
    return repr(v)


class _Missing:
    def __repr__(self) -> str:
        return "missing"


_MISSING = _Missing()


def _number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def summary_from_store(store: ResultStore, smoke: bool = False, only=None
                       ) -> tuple[dict, dict[str, float]]:
    """The report's summary from the store (nothing written), and the measurable spreads.

    Returns
    -------
    summary : dict
        As `write_report` writes it to summary.json (6 significant digits).
    spreads : dict of str to float
        Per headline mean whose cases differ by their seeds (``"study.methods.label.method.
        force_mean_pct"``, ...): the standard error of the mean over those cases, in the
        figure's unit.
    """
    studies = [s for s in STUDIES if not only or s.name in only]
    datas = {s.name: load_study(s, store, smoke) for s in studies}
    summary, spreads = {}, {}
    for study in studies:
        data = datas[study.name]
        summary[study.name] = study.summarise(data)
        for label, per in summary[study.name].get("methods", {}).items():
            for method in per:
                rows = [r for r in data.rows if r["label"] == label and r["method"] == method
                        and r["ok"]]
                if len({(r.get("seed"), r.get("calibration_seed")) for r in rows}) < 2:
                    continue  # one seed: no seed-to-seed spread to measure
                unflagged = [r for r in rows if not flagged(r)]
                for subset, suffix in ((rows, ""), (unflagged, "_unflagged")):
                    for key, name in HEADLINE_ERRORS:
                        v = values(subset, key)
                        if v.size > 1:
                            spreads[f"{study.name}.methods.{label}.{method}."
                                    f"{name % 'mean'}{suffix}"] = float(
                                        v.std(ddof=1) / math.sqrt(v.size))
    summary["coverage"] = coverage(datas, smoke)
    return _clean(summary), spreads


def tolerance(reference: float, spread: float | None = None, rtol: float = RTOL,
              atol: float = ATOL) -> float:
    """How far a number may move: `rtol` of it (at least `atol`), within a tenth of its spread.

    A spread of zero (every case the same error) leaves the relative tolerance.
    """
    tol = max(rtol * abs(reference), atol)
    if spread:
        tol = min(tol, SPREAD_FRACTION * spread)
    return tol


def check_summary(reference: dict, current: dict, spreads: dict | None = None, *,
                  rtol: float = RTOL, atol: float = ATOL) -> tuple[list[Moved], int]:
    """The figures of `current` that moved from `reference`, and how many were compared.

    Every figure of the reference is compared (a figure missing now has moved); figures new
    in `current` are not (they have no reference). Only the studies in `current` are
    compared when it has fewer than the reference (``rodload report --check --only``).
    """
    spreads = spreads or {}
    moved: list[Moved] = []
    count = 0

    def walk(ref, cur, path):
        nonlocal count
        if isinstance(ref, dict):
            if not isinstance(cur, dict):
                moved.append(Moved(path, ref, cur))
                return
            for key in sorted(ref):
                walk(ref[key], cur.get(key, _MISSING), f"{path}.{key}" if path else key)
            return
        if isinstance(ref, list):
            if not isinstance(cur, list) or len(cur) != len(ref):
                moved.append(Moved(path, ref, cur))
                return
            for i, (a, b) in enumerate(zip(ref, cur, strict=True)):
                walk(a, b, f"{path}[{i}]")
            return
        count += 1
        if cur is _MISSING:
            moved.append(Moved(path, ref, cur))
        elif isinstance(ref, float) and _number(cur):
            tol = tolerance(ref, spreads.get(path), rtol, atol)
            if not abs(cur - ref) <= tol:
                moved.append(Moved(path, ref, float(cur), tol))
        elif isinstance(ref, int) and not isinstance(ref, bool) and _number(cur) \
                and not isinstance(cur, bool):
            if cur != ref:
                moved.append(Moved(path, ref, cur, 0.0))
        elif ref != cur or type(ref) is not type(cur):
            moved.append(Moved(path, ref, cur))

    studies = [k for k in reference if k in current] if set(current) < set(reference) \
        else list(reference)
    for key in studies:
        walk(reference[key], current.get(key, _MISSING), key)
    return moved, count
