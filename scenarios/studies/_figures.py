"""The report's figures: matplotlib on the Agg backend, log axes, the per-load error panels.

Shared by the study modules of `scenarios.studies`, which draw their own figures with these.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from scenarios.studies._common import COLOURS, METHOD_ORDER, flagged, values


def pyplot():
    """matplotlib.pyplot on the Agg backend (imported only when a figure is drawn)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: Path) -> None:
    """Save a figure as PNG (no software tag, so the file depends on its data only); close it."""
    fig.savefig(path, dpi=110, bbox_inches="tight", metadata={"Software": None})
    pyplot().close(fig)


def decade_log_axis(ax, data, axis: str = "y") -> None:
    """Make a log axis spanning whole decades around the data, labelled at powers of ten.

    From the decade below half the data's least positive value to the one above its largest (an
    axis without positive data stays linear). Whole decades keep every bar inside the axes
    and give every log axis of the report the same ticks, 10^k.
    """
    from matplotlib.ticker import LogFormatterSciNotation, LogLocator, NullFormatter

    v = np.asarray([x for x in np.ravel(np.asarray(data, dtype=float))
                    if np.isfinite(x) and x > 0])
    if not v.size:
        return
    # at least a factor 2 below the least value, so that its bar shows
    lo, hi = np.floor(np.log10(v.min() / 2)), np.ceil(np.log10(v.max()))
    hi = max(hi, lo + 1)
    target = ax.yaxis if axis == "y" else ax.xaxis
    (ax.set_yscale if axis == "y" else ax.set_xscale)("log")
    (ax.set_ylim if axis == "y" else ax.set_xlim)(10.0**lo, 10.0**hi)
    target.set_major_locator(LogLocator(base=10.0, numticks=20))
    target.set_major_formatter(LogFormatterSciNotation(base=10.0))
    target.set_minor_formatter(NullFormatter())


def log_scale(ax) -> None:
    """`decade_log_axis` on the y data the axes hold (lines and bars)."""
    data = [np.asarray(line.get_ydata(), float).ravel() for line in ax.get_lines()]
    data += [np.array([p.get_height() for p in ax.patches], float)]
    decade_log_axis(ax, np.concatenate(data) if data else [])


def per_load_table(rows: list[dict], xkey: str = "load", kinds=("stereo", "exact")
                   ) -> list[dict]:
    """Mean, standard deviation, range and count of the % errors per kind, key and method.

    Kinds without rows are left out (empty list when none has rows). ``n`` counts the
    estimates (flagged ones included), ``flagged`` those of them flagged unreliable,
    ``cases`` the cases of that kind and `xkey` (failed ones included, when
    `failures` are given to `per_load_table_with_failures`).
    """
    return per_load_table_with_failures(rows, [], xkey, kinds)


def per_load_table_with_failures(rows: list[dict], failures: list[dict], xkey: str = "load",
                                 kinds=("stereo", "exact")) -> list[dict]:
    """`per_load_table`, with ``cases`` counting the failed or missing cases too."""
    kinds = [k for k in kinds if any(r["kind"] == k for r in rows)]
    loads = list(dict.fromkeys(r[xkey] for r in rows))
    table = []
    for kind in kinds:
        for key in ("force_pct", "moment_pct"):
            for method in METHOD_ORDER:
                for load in loads:
                    cell = [r for r in rows if r["kind"] == kind and r["method"] == method
                            and r[xkey] == load]
                    lost = sum(f["kind"] == kind and f[xkey] == load for f in failures)
                    ok = [r for r in cell if r["ok"]]
                    v = values(ok, key)
                    table.append({"kind": kind, xkey: load, "method": method, "quantity": key,
                                  "mean": v.mean() if v.size else np.nan,
                                  "std": v.std() if v.size > 1 else 0.0,
                                  "min": v.min() if v.size else np.nan,
                                  "max": v.max() if v.size else np.nan, "n": int(v.size),
                                  "flagged": sum(flagged(r) for r in ok
                                                 if r.get(key) is not None),
                                  "cases": len(cell) + lost})
    return table


PER_LOAD_CAPTION = ("Markers: the mean error over the estimates of each load (log axis); "
                    "whiskers: their least and largest error. Hollow: some of the estimates "
                    "are flagged unreliable (the counts in the legend; they are in the mean "
                    "too); red \"n/cases\": fewer estimates than cases there.")


def load_label(name) -> str:
    """A load's tick label: a mass written ``12.80g`` as ``12.8 g``; anything else as is."""
    m = re.fullmatch(r"(\d+(?:\.\d+)?)\s*([a-zA-Z]+)", str(name))
    return f"{float(m.group(1)):g} {m.group(2)}" if m else str(name)


def per_load_figure(table: list[dict], out: Path, name: str, title: str, xkey: str = "load"
                    ) -> list[str]:
    """The mean % errors of `per_load_table` per load and method, with their range and counts.

    One row of panels per kind, force left and moment right, on log axes (errors span
    decades), the methods side by side at each load; the row's legend sits right of its
    panels with each method's estimate and flagged counts for that kind. A method without
    any estimate of a kind (the image fit on exact points) is left out of that row and named
    in its title.
    """
    if not table:
        return []
    plt = pyplot()
    kinds = list(dict.fromkeys(t["kind"] for t in table))
    loads = list(dict.fromkeys(t[xkey] for t in table))
    fig, axes = plt.subplots(len(kinds), 2, figsize=(12, 3.4 * len(kinds) + 0.9),
                             squeeze=False)
    for i, kind in enumerate(kinds):
        rows = [t for t in table if t["kind"] == kind]
        methods = [m for m in METHOD_ORDER if any(t["method"] == m and t["n"] for t in rows)]
        absent = [m for m in METHOD_ORDER if m not in methods
                  and any(t["method"] == m for t in rows)]
        step = 0.8 / max(len(methods), 1)
        cases = sorted({t["cases"] for t in rows if t["method"] in methods})
        per = (f"{cases[0]} case{'s' * (cases[0] != 1)} per load" if len(cases) == 1
               else f"{cases[0]} to {cases[-1]} cases per load")
        for j, key in enumerate(("force_pct", "moment_pct")):
            ax = axes[i, j]
            spans = []
            for mi, method in enumerate(methods):
                cell = {t[xkey]: t for t in rows if t["quantity"] == key
                        and t["method"] == method}
                x = np.arange(len(loads)) + (mi - (len(methods) - 1) / 2) * step
                mean = np.array([cell[ld]["mean"] for ld in loads], float)
                lo = np.array([cell[ld].get("min", cell[ld]["mean"]) for ld in loads], float)
                hi = np.array([cell[ld].get("max", cell[ld]["mean"]) for ld in loads], float)
                some = np.array([bool(cell[ld].get("flagged")) for ld in loads])
                n = sum(cell[ld]["n"] for ld in loads)
                k = sum(cell[ld].get("flagged", 0) for ld in loads)
                label = f"{method} ({n} estimates" + (f", {k} flagged)" if k else ")")
                colour = COLOURS[method]
                ax.vlines(x, lo, hi, color=colour, lw=1.2)
                ax.plot(x[~some], mean[~some], "o", ms=6, color=colour,
                        label=label if j == 0 and not some.all() else None)
                ax.plot(x[some], mean[some], "o", ms=6, mfc="white", mec=colour, mew=1.5,
                        label=label if j == 0 and some.all() else None)
                spans += list(lo) + list(hi)
                for xi, ld in zip(x, loads, strict=True):
                    c = cell[ld]
                    if c["n"] != c.get("cases", c["n"]):
                        y = c["max"] if c["n"] else None
                        if y is None or not np.isfinite(y):
                            ax.text(xi, 0.03, f"{c['n']}/{c['cases']}", color="red",
                                    transform=ax.get_xaxis_transform(), ha="center",
                                    fontsize=7)
                        else:
                            ax.annotate(f"{c['n']}/{c['cases']}", (xi, y), xytext=(0, 3),
                                        textcoords="offset points", ha="center",
                                        va="bottom", fontsize=7, color="red")
            ax.set_xticks(np.arange(len(loads)), [load_label(ld) for ld in loads],
                          fontsize=9)
            for edge in np.arange(len(loads) - 1) + 0.5:
                ax.axvline(edge, color="0.9", lw=0.8, zorder=0)
            ax.set_xlim(-0.5, len(loads) - 0.5)
            ax.set_ylabel(("force" if j == 0 else "moment") + " error [% of applied]")
            finite = [v for v in spans if np.isfinite(v) and v > 0]
            decade_log_axis(ax, finite + ([3 * max(finite)] if finite else []))
            ax.grid(axis="y", which="major", color="0.92", lw=0.6)
            ax.set_axisbelow(True)
            head = f"{'force' if j == 0 else 'moment'}, {kind} points: {per}"
            if absent:
                head += f"\n({', '.join(absent)}: no estimate of {kind} points)"
            ax.set_title(head, fontsize=10)
        axes[i, 0].figure.legend(*axes[i, 0].get_legend_handles_labels(), fontsize=8,
                                 loc="upper left", frameon=False,
                                 bbox_to_anchor=(0.86, 1 - (i + 0.15) / len(kinds)
                                                 * 0.93))
    fig.suptitle(title)
    fig.text(0.43, 0.005, PER_LOAD_CAPTION, ha="center", va="bottom", fontsize=8, wrap=True)
    fig.tight_layout(rect=(0, 0.05, 0.86, 0.97))
    save_figure(fig, out / f"{name}.png")
    return [f"![{title}]({name}.png) ([table]({name}.csv)). {PER_LOAD_CAPTION}"]
