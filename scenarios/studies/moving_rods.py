"""Moving rods: each static method's dynamic error against f / f1 and the frame rate.

From the flat rows (one per case and estimator; the stored estimate as ``_est`` with its
per-frame series ``frames``, the truth as ``_truth`` with f1 and the load's ratio f / f1,
the measurement as ``_measurement`` with fps, exposure and the simulation's settings). A
frame's dynamic error is the method's relative error on the frame's shape (``mid``: at
mid-exposure; ``blur``: averaged over the exposure) minus its error on the static shape of
the frame's instantaneous wrench; a load's is the largest over its frames. The loads on a
rod of sections (the truth's ``rod_sections`` > 1, the stepped group) are summarised apart
from those on the uniform rod (`rod_groups`): their f / f1 refers to their own f1.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from scenarios.studies._common import (
    COLOURS,
    METHOD_ORDER,
    Study,
    StudyData,
)
from scenarios.studies._figures import pyplot, save_figure

TABLE = "moving_rods"
BREAK_EVEN = "moving_rods_break_even"
TRACKER = "moving_rods_tracker"
SERIES = "moving_rods_series"
LEVELS = (1.0, 5.0)
"""The dynamic errors [%] whose crossing ratios f / f1 the report gives."""
SHAPES = ("mid", "blur")


def break_even(ratios, errors, level: float) -> dict:
    """The ratio f / f1 at which a dynamic error first reaches `level`.

    Linear interpolation of the error against log(f / f1) between the two ratios that
    bracket the first crossing.

    Parameters
    ----------
    ratios : array_like, shape (n,)
        Frequency ratios f / f1 (> 0), any order.
    errors : array_like, shape (n,)
        The dynamic error at each ratio [%]; NaN or None where there is none (left out).
    level : float
        The error [%].

    Returns
    -------
    dict
        ``ratio`` (float or None) and ``status``: "interpolated", "below the range" (already
        at or above `level` at the smallest ratio; ``ratio`` is that ratio, an upper bound),
        "not reached" (below `level` at every ratio; ``ratio`` None) or "no data".
    """
    r = np.asarray(ratios, float)
    e = np.array([np.nan if v is None else v for v in errors], float)
    if r.shape != e.shape:
        raise ValueError(f"errors: expected one per ratio, shape {r.shape}, got shape {e.shape}")
    if np.any(~(r > 0)):
        raise ValueError(f"ratios: expected numbers > 0, got {r.tolist()}")
    keep = np.isfinite(e)
    r, e = r[keep], e[keep]
    if len(r) == 0:
        return {"ratio": None, "status": "no data"}
    order = np.argsort(r)
    r, e = r[order], e[order]
    if e[0] >= level:
        return {"ratio": float(r[0]), "status": "below the range"}
    for i in range(1, len(r)):
        if e[i] >= level:
            x0, x1 = math.log(r[i - 1]), math.log(r[i])
            a = (level - e[i - 1]) / (e[i] - e[i - 1])
            return {"ratio": float(math.exp(x0 + a * (x1 - x0))), "status": "interpolated"}
    return {"ratio": None, "status": "not reached"}


def rod_groups(rows: list[dict]) -> tuple[list[dict], list[dict]]:
    """The rows of the uniform rod's loads and those of the rod of sections' (stepped)."""
    def sections(r):
        return r["_truth"].get("rod_sections", 1)
    return [r for r in rows if sections(r) == 1], [r for r in rows if sections(r) > 1]


def _methods(rows) -> list[str]:
    present = {r["method"] for r in rows}
    return [m for m in METHOD_ORDER if m in present] + sorted(present - set(METHOD_ORDER))


def dynamic_table(rows: list[dict]) -> list[dict]:
    """One row per (load, fps, method, shape) of the ``dynamic`` cases, from the store."""
    out = []
    for r in rows:
        if r["kind"] != "dynamic":
            continue
        est, truth, meas = r["_est"], r["_truth"], r["_measurement"]
        frames = (est.get("frames") or {}).get("time") or []
        for shape in SHAPES:
            out.append({
                "load": r["load"], "rod_sections": truth.get("rod_sections", 1),
                "motion": truth["kind"], "ratio": truth.get("ratio"),
                "frequency": truth.get("frequency"), "fps": meas["fps"],
                "exposure": meas["exposure"], "method": r["method"], "shape": shape,
                "frames": len(frames), "no_estimate_frames": est.get("no_estimate_frames"),
                "dynamic_force_pct": est.get(f"dynamic_force_pct_{shape}"),
                "dynamic_moment_pct": est.get(f"dynamic_moment_pct_{shape}"),
                "force_pct": est.get(f"force_pct_{shape}"),
                "static_force_pct": est.get("force_pct_static"),
                "lag_ms": None if est.get(f"lag_{shape}") is None
                else 1e3 * est[f"lag_{shape}"]})
    return out


def tracker_table(rows: list[dict]) -> list[dict]:
    """One row per tracked frame of the ``dynamic_images`` cases."""
    out = []
    for r in rows:
        if r["kind"] != "dynamic_images":
            continue
        est, truth = r["_est"], r["_truth"]
        fr = est.get("frames") or {}
        img = fr.get("image") or {}
        for k, t in enumerate(fr.get("time") or []):
            w = np.asarray(fr["wrench_true"][k], float)
            force = img["force"][k]
            out.append({"load": r["load"], "ratio": truth.get("ratio"),
                        "fps": r["_measurement"]["fps"], "frame": k, "time": t,
                        "fx_true": w[0], "fy_true": w[1], "fz_true": w[2],
                        "fx": None if force is None else force[0],
                        "fy": None if force is None else force[1],
                        "fz": None if force is None else force[2],
                        "force_pct": img["force_pct"][k], "moment_pct": img["moment_pct"][k],
                        "reliable": img["reliable"][k], "warm": img["warm"][k],
                        "reason": img["reason"][k]})
    return out


def _sine_series(table, method, fps, shape, key="dynamic_force_pct"):
    rows = sorted((t for t in table if t["motion"] == "sine" and t["method"] == method
                   and t["fps"] == fps and t["shape"] == shape), key=lambda t: t["ratio"])
    return [t["ratio"] for t in rows], [t[key] for t in rows]


def force_series(rows: list[dict], loads: int = 2) -> list[dict]:
    """The true and the `kirchhoff` (mid-exposure) tip force of the fastest sines' frames.

    From the ``dynamic`` cases at the highest frame rate, for the `loads` sines of the
    highest ratio that the tracker ran on too.
    """
    dyn = [r for r in rows if r["kind"] == "dynamic" and r["method"] == "kirchhoff"
           and r["_truth"]["kind"] == "sine"]
    tracked = {r["load"] for r in rows if r["kind"] == "dynamic_images"}
    if not dyn:
        return []
    top = max(r["_measurement"]["fps"] for r in dyn)
    dyn = sorted((r for r in dyn if r["_measurement"]["fps"] == top
                  and (r["load"] in tracked or not tracked)),
                 key=lambda r: -r["_truth"]["ratio"])[:loads]
    out = []
    for r in dyn:
        fr = r["_est"]["frames"]
        for k, t in enumerate(fr["time"]):
            f = fr["mid"]["force"][k]
            out.append({"load": r["load"], "fps": top, "time": t,
                        "fz_true": fr["wrench_true"][k][2],
                        "fz": None if f is None else f[2]})
    return out


def break_even_table(table: list[dict]) -> list[dict]:
    """Per (method, fps, shape, what, level) the crossing ratio (`break_even`).

    Of one rod's loads (`rod_groups`); each row names the rod's section count.
    """
    out = []
    sections = table[0]["rod_sections"] if table else 1
    for method in _methods(table):
        for fps in sorted({t["fps"] for t in table}):
            for shape in SHAPES:
                for what in ("force", "moment"):
                    ratios, errors = _sine_series(table, method, fps, shape,
                                                  f"dynamic_{what}_pct")
                    if not ratios:
                        continue
                    for level in LEVELS:
                        b = break_even(ratios, errors, level)
                        out.append({"rod_sections": sections, "method": method,
                                    "fps": fps, "shape": shape,
                                    "what": what, "level_pct": level, "ratio": b["ratio"],
                                    "status": b["status"], "ratios": len(ratios)})
    return out


def summary_of(rows: list[dict]) -> dict:
    """The study's numbers: f1, loaded f1, per-load simulation, break-even ratios, lags."""
    table = dynamic_table(rows)
    dyn = [r for r in rows if r["kind"] == "dynamic"]
    out = {"f1": dyn[0]["_truth"]["f1"] if dyn else None,
           "loaded_f1": next((r["_truth"]["loaded_f1"] for r in dyn
                              if r["_truth"].get("loaded_f1")), None),
           "damping_ratio": dyn[0]["_measurement"]["simulation"]["damping_ratio"] if dyn
           else None}
    loads = {}
    for r in rows:
        t, s = r["_truth"], r["_measurement"].get("simulation", {})
        loads.setdefault(r["load"], {"motion": t["kind"], "ratio": t.get("ratio"),
                                     "frequency": t.get("frequency"),
                                     "steps": s.get("steps"), "time_step": s.get("time_step"),
                                     "simulated": s.get("simulated")})
    out["loads"] = loads
    out["frames"] = {str(fps): max((t["frames"] for t in table if t["fps"] == fps), default=0)
                     for fps in sorted({t["fps"] for t in table})}
    out["break_even"] = break_even_table(table)
    lags = {}
    for t in table:
        if t["shape"] == "mid" and t["lag_ms"] is not None:
            lags.setdefault(t["method"], {}).setdefault(t["load"], {})[str(t["fps"])] = \
                t["lag_ms"]
    out["lag_ms"] = lags
    out["lag_one_mode_ms"] = {
        load: one_mode_lag(v["frequency"], out["loaded_f1"], out["f1"], out["damping_ratio"])
        for load, v in loads.items() if v["motion"] == "sine" and out["loaded_f1"]}
    tracker = {}
    for r in rows:
        if r["kind"] != "dynamic_images":
            continue
        est = r["_est"]
        img = (est.get("frames") or {}).get("image") or {}
        f = [v for v in img.get("force_pct", []) if v is not None]
        m = [v for v in img.get("moment_pct", []) if v is not None]
        tracker[r["load"]] = {
            "ratio": r["_truth"].get("ratio"), "fps": r["_measurement"]["fps"],
            "exposure": r["_measurement"]["exposure"],
            "frames": len(img.get("force_pct", [])), "estimated": len(f),
            "reliable": sum(bool(v) for v in img.get("reliable", [])),
            "warm": sum(bool(v) for v in img.get("warm", [])),
            "force_pct_max": max(f) if f else None, "moment_pct_max": max(m) if m else None,
            "lag_ms": None if est.get("lag_image") is None else 1e3 * est["lag_image"]}
    out["tracker"] = tracker
    top = max((t["fps"] for t in table), default=None)
    out["static_force_pct"] = {
        m: max((t["static_force_pct"] for t in table if t["method"] == m and t["fps"] == top
                and t["static_force_pct"] is not None), default=None)
        for m in _methods(table)}
    return out


def one_mode_lag(frequency: float, loaded_f1: float, f1: float, zeta: float) -> float:
    """The lag [ms] of a damped one-mode oscillator of frequency `loaded_f1` behind a sine.

    phi = atan2(2 zeta_l r, 1 - r^2) / (2 pi f), r = f / loaded_f1, with the damping ratio
    at the loaded frequency zeta_l = zeta loaded_f1 / f1 (stiffness-proportional damping:
    the ratio grows with the frequency).
    """
    r = frequency / loaded_f1
    zeta_l = zeta * loaded_f1 / f1
    return 1e3 * math.atan2(2 * zeta_l * r, 1 - r * r) / (2 * math.pi * frequency)


def _cell(v, digits=3) -> str:
    return "" if v is None else f"{v:.{digits}g}"


def _ratio_cell(b: dict) -> str:
    if b["status"] == "interpolated":
        return f"{b['ratio']:.3g}"
    if b["status"] == "below the range":
        return f"< {b['ratio']:.3g}"
    return b["status"]


def results_markdown(summary: dict, table: list[dict]) -> list[str]:
    """Markdown: the simulations, the dynamic errors, the break-even ratios, the lags.

    Frequencies are written in 1/s: the report holds no rate in hertz, which would read as
    a timing (tests/test_study_smoke.py).
    """
    lines = []
    f1, f1l = summary["f1"], summary["loaded_f1"]
    if f1 is not None:
        loaded = (f"{f1l:.3g} 1/s loaded (the ramp's end load; the undamped frequency of a "
                  "damped cosine fitted to the tip's ringing after the ramp)"
                  if f1l else "loaded: not measured (no ramp case)")
        lines += [f"f1 = {f1:.3g} 1/s unloaded (Euler-Bernoulli), {loaded}; damping ratio "
                  f"{summary['damping_ratio']:g} in the first mode.", ""]
    frames = ", ".join(f"{n} at {float(fps):g} fps" for fps, n in summary["frames"].items())
    if frames:
        lines += [f"Frames per load: {frames} (each load's observed window).", ""]
    methods = _methods(table)
    fps_all = sorted({t["fps"] for t in table})
    lines += ["Dynamic force error [%] (the largest over a load's frames of the error above "
              "the same method's error on the static shape of the frame's wrench), exact "
              "points of the mid-exposure shape / of the exposure-averaged shape:", ""]
    head = "| load | f / f1 | " + " | ".join(f"{m} {float(f):g} fps" for m in methods
                                          for f in fps_all) + " |"
    lines += [head, "| --- | --- | " + " | ".join("---" for _ in methods for _ in fps_all)
              + " |"]
    loads = list(dict.fromkeys(t["load"] for t in sorted(
        table, key=lambda t: (t["motion"] != "sine", t["ratio"] or 0))))
    for load in loads:
        cells = []
        ratio = None
        for m in methods:
            for f in fps_all:
                got = {t["shape"]: t for t in table if t["load"] == load and t["method"] == m
                       and t["fps"] == f}
                if got:
                    ratio = got["mid"]["ratio"]
                cells.append(" / ".join(_cell(got[s]["dynamic_force_pct"]) if s in got else ""
                                        for s in SHAPES))
        lines.append(f"| {load} | {_cell(ratio) or 'ramp'} | " + " | ".join(cells) + " |")
    lines.append("")
    be = [b for b in summary["break_even"] if b["what"] == "force"]
    if be:
        lines += ["The ratio f / f1 at which the dynamic force error passes 1 % and 5 % "
                  "(interpolated in log f / f1 between the sines' ratios; \"< r\": already "
                  "there at the smallest ratio):", "",
                  "| method | fps | shape | 1 % | 5 % |", "| --- | --- | --- | --- | --- |"]
        keys = list(dict.fromkeys((b["method"], b["fps"], b["shape"]) for b in be))
        for k in keys:
            got = {b["level_pct"]: b for b in be if (b["method"], b["fps"], b["shape"]) == k}
            lines.append(f"| {k[0]} | {k[1]:g} | {k[2]} | "
                         + " | ".join(_ratio_cell(got[lv]) if lv in got else ""
                                      for lv in LEVELS) + " |")
        lines.append("")
    lag = summary["lag_ms"]
    if lag:
        fps_top = str(max(fps_all))
        lines += [f"Lag [ms] of each method's force series (mid-exposure shapes at "
                  f"{float(fps_top):g} fps) behind the true tip force along the force's "
                  "amplitude: the shift that best aligns them (least squares, with an offset "
                  "and a scale fitted with it); empty where the frames do not determine it "
                  "(they span less than a quarter of a sine's period, or do not cover a "
                  "ramp's start and end):", "",
                  "| method | " + " | ".join(loads) + " |",
                  "| --- | " + " | ".join("---" for _ in loads) + " |"]
        for m in methods:
            lines.append(f"| {m} | " + " | ".join(_cell(lag.get(m, {}).get(ld, {})
                                                        .get(fps_top)) for ld in loads) + " |")
        one = summary.get("lag_one_mode_ms") or {}
        if one:
            lines.append("| one damped mode at the loaded f1 | "
                         + " | ".join(_cell(one.get(ld)) for ld in loads) + " |")
        lines.append("")
    if summary["tracker"]:
        lines += ["The tracker (the image fit, warm-started) on rendered, motion-blurred "
                  "frames:", "",
                  "| load | f / f1 | fps | exposure [ms] | frames | estimated | reliable | warm "
                  "| largest force error [%] | largest moment error [%] | lag [ms] |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for load, t in summary["tracker"].items():
            lines.append(f"| {load} | {_cell(t['ratio'])} | {t['fps']:g} | "
                         f"{1e3 * t['exposure']:.3g} | {t['frames']} | {t['estimated']} | "
                         f"{t['reliable']} | {t['warm']} | {_cell(t['force_pct_max'])} | "
                         f"{_cell(t['moment_pct_max'])} | {_cell(t['lag_ms'])} |")
        lines.append("")
    return lines


def _positive(x, y):
    keep = [i for i, v in enumerate(y) if v is not None and v > 0]
    return [x[i] for i in keep], [y[i] for i in keep]


def discussion_paragraphs(summary: dict) -> list[str]:
    """Paragraphs from the summary: the break-even ratios and the exposure's effect.

    The ratios at the highest frame rate on the mid-exposure shape, beside the loaded
    frequency; the exposure-averaged shape's at the lowest.
    """
    be = [b for b in summary["break_even"] if b["what"] == "force"]
    if not be:
        return []
    fps_all = sorted({b["fps"] for b in be})
    top, low = fps_all[-1], fps_all[0]

    def ratio(method, fps, shape, level):
        b = next((b for b in be if (b["method"], b["fps"], b["shape"], b["level_pct"])
                  == (method, fps, shape, level)), None)
        return "no value" if b is None else _ratio_cell(b)

    methods = _methods(be)
    parts = [f"{m} at f / f1 = {ratio(m, top, 'mid', 1.0)} (1 %) and "
             f"{ratio(m, top, 'mid', 5.0)} (5 %)" for m in methods]
    text = ("On the mid-exposure shape the dynamic force error passes 1 % and 5 %: "
            + "; ".join(parts) + ".")
    if summary.get("loaded_f1") and summary.get("f1"):
        k = summary["f1"] / summary["loaded_f1"]
        text += (f" Against the loaded rod's first frequency ({summary['loaded_f1']:.3g} 1/s) "
                 f"these ratios are {k:.3g} times as large.")
    blur = [f"{m} {ratio(m, low, 'blur', 1.0)} / {ratio(m, low, 'blur', 5.0)}"
            for m in methods]
    text2 = (f"At {low:g} fps, exposed half the frame period, the exposure-averaged shape "
             "moves the 1 % / 5 % ratios to " + "; ".join(blur) + " (the average over the "
             "exposure smooths the motion's extremes); the largest error over a load's "
             "frames also rests on fewer frames there.")
    static = summary.get("static_force_pct") or {}
    if static:
        text3 = ("The dynamic error is a difference of two error norms, the moving shape's "
                 "and the static shape's, not the norm of the difference of the estimates: "
                 "a method whose static error is large (the largest over the frames here: "
                 + "; ".join(f"{m} {_cell(v)} %" for m, v in static.items())
                 + ") can show a smaller dynamic error than one that is exact on static "
                 "small.")
        parts = [text, text2, text3]
    else:
        parts = [text, text2]
    tracker = summary.get("tracker") or {}
    slow = min((t for t in tracker.values() if t["ratio"] is not None and
                t["force_pct_max"] is not None), key=lambda t: t["ratio"], default=None)
    if slow:
        base = slow["force_pct_max"]
        above = "; ".join(f"{_cell(t['ratio'])}: {_cell(t['force_pct_max'] - base)}"
                          for t in sorted(tracker.values(), key=lambda t: t["ratio"] or 0)
                          if t["ratio"] is not None and t["force_pct_max"] is not None)
        parts.append("The tracker's static error is not measured here (no static frames "
                     "through the cameras); its largest force error at the slowest sine, "
                     f"f / f1 = {_cell(slow['ratio'])}, {_cell(slow['force_pct_max'])} %, is "
                     "close to it, and its largest error above that one, per f / f1, is "
                     f"{above} percentage points.")
    return parts


def stepped_paragraph(stepped: dict, uniform: dict) -> str | None:
    """Where the static estimate holds on the rod of sections: f / f1 at 1 % and 5 %.

    The ratios of its own f1 (the stepped rod's Euler-Bernoulli frequency) at its highest
    frame rate, on the mid-exposure shape; None without stepped loads.
    """
    be = [b for b in stepped.get("break_even", []) if b["what"] == "force"
          and b["shape"] == "mid"]
    if not be or stepped.get("f1") is None:
        return None
    top = max(b["fps"] for b in be)
    parts = []
    for m in _methods(be):
        got = {b["level_pct"]: b for b in be if b["method"] == m and b["fps"] == top}
        parts.append(f"{m} at f / f1 = " + " and ".join(
            f"{_ratio_cell(got[lv]) if lv in got else 'no value'} ({lv:g} %)"
            for lv in LEVELS))
    ratios = sorted({v["ratio"] for v in stepped["loads"].values() if v["ratio"]})
    text = (f"On the rod of {stepped['rod_sections']} sections (f1 = {stepped['f1']:.3g} 1/s, "
            "the stepped "
            "Euler-Bernoulli cantilever's"
            + (f"; the uniform rod's {uniform['f1']:.3g} 1/s" if uniform.get("f1") else "")
            + f"), sines at f / f1 = {', '.join(f'{r:g}' for r in ratios)}, {top:g} fps, "
            "every method given the rod's sections, the dynamic force error on the "
            "mid-exposure shape passes 1 % and 5 %: " + "; ".join(parts) + ".")
    return text


def moving_figure(table: list[dict], tracker: list[dict], series: list[dict],
                  path: Path, stepped: list[dict] | None = None) -> None:
    """Dynamic force error against f / f1 (per method; per frame rate) and the tracker.

    `series` are the rows of `force_series` (the truth and `kirchhoff` at the highest
    frame rate) for the loads the third panel shows beside the tracked frames; `stepped`
    the `dynamic_table` rows of the rod of sections, dashed in the first panel.
    """
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    fps_all = sorted({t["fps"] for t in table})
    top = max(fps_all) if fps_all else None
    ax = axes[0]
    for m in _methods(table):
        x, y = _positive(*_sine_series(table, m, top, "mid"))
        if x:
            ax.plot(x, y, "o-", color=COLOURS.get(m), label=m)
    if stepped:
        top_s = max(t["fps"] for t in stepped)
        for m in _methods(stepped):
            x, y = _positive(*_sine_series(stepped, m, top_s, "mid"))
            if x:
                ax.plot(x, y, "x--", color=COLOURS.get(m),
                        label=f"{m}, {stepped[0]['rod_sections']} sections ({top_s:g} fps)")
    ax.set_title(f"mid-exposure shape ({top:g} fps frames)" if top else "")
    ax = axes[1]
    for fps, style in zip(fps_all, ("s--", "^-.", "o-"), strict=False):
        for m in ("kirchhoff", "model"):
            x, y = _positive(*_sine_series(table, m, fps, "blur"))
            if x:
                ax.plot(x, y, style, color=COLOURS.get(m), label=f"{m}, {fps:g} fps")
    ax.set_title("exposure-averaged shape (half-period exposure)")
    for ax in axes[:2]:
        ax.set_xscale("log")
        ax.set_yscale("log")
        for level in LEVELS:
            ax.axhline(level, color="0.6", lw=0.8, ls=":")
        ax.set_xlabel("f / f1")
        ax.set_ylabel("dynamic force error [%]")
        ax.legend(fontsize=7)
    ax = axes[2]
    for load in dict.fromkeys(t["load"] for t in series):
        rows = [t for t in series if t["load"] == load]
        line, = ax.plot([t["time"] for t in rows], [t["fz_true"] for t in rows], "-",
                        label=f"{load}: true")
        ax.plot([t["time"] for t in rows], [t["fz"] for t in rows], "--",
                color=line.get_color(), label=f"{load}: kirchhoff, exact points")
        tracked = [t for t in tracker if t["load"] == load]
        ax.plot([t["time"] for t in tracked],
                [np.nan if t["fz"] is None else t["fz"] for t in tracked], "o",
                color=line.get_color(), label=f"{load}: tracker, images")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("tip force fz [N]")
    ax.set_title("the fastest two sines, mid-exposure")
    if tracker:
        ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path)


class MovingRods(Study):
    """Static estimates on a moving rod: dynamic error, break-even ratios, lag."""

    name = "moving_rods"

    def summarise(self, data: StudyData) -> dict:
        """The default counts, ``moving`` and ``moving_stepped`` (`summary_of` of each rod)."""
        out = super().summarise(data)
        uniform, stepped = rod_groups(data.rows)
        out["moving"] = summary_of(uniform)
        out["moving_stepped"] = None
        if stepped:
            out["moving_stepped"] = {**summary_of(stepped),
                                     "rod_sections": stepped[0]["_truth"]["rod_sections"]}
        return out

    def tables(self, data: StudyData) -> dict[str, list[dict]]:
        """The dynamic errors, the break-even ratios and the tracked frames (both rods)."""
        uniform, stepped = rod_groups(data.rows)
        table_u, table_s = dynamic_table(uniform), dynamic_table(stepped)
        return {TABLE: table_u + table_s,
                BREAK_EVEN: break_even_table(table_u) + break_even_table(table_s),
                TRACKER: tracker_table(data.rows), SERIES: force_series(uniform)}

    def figures(self, data: StudyData, tables: dict[str, list[dict]], out: Path) -> list[str]:
        """The dynamic errors against f / f1 and the tracker's series (`moving_figure`)."""
        tracker = [t for t in tables[TRACKER] if t["load"] in
                   {s["load"] for s in tables[SERIES]}]
        uniform = [t for t in tables[TABLE] if t["rod_sections"] == 1]
        stepped = [t for t in tables[TABLE] if t["rod_sections"] > 1]
        moving_figure(uniform, tracker, tables[SERIES], out / f"{TABLE}.png", stepped)
        return [f"![moving rods]({TABLE}.png) ([table]({TABLE}.csv), "
                f"[break-even]({BREAK_EVEN}.csv), [tracker]({TRACKER}.csv), "
                f"[series]({SERIES}.csv))"]

    def results(self, data: StudyData, summary: dict, tables: dict[str, list[dict]]
                ) -> list[str]:
        """The tables of `results_markdown`, the uniform rod's and then the stepped rod's."""
        uniform = [t for t in tables[TABLE] if t["rod_sections"] == 1]
        stepped = [t for t in tables[TABLE] if t["rod_sections"] > 1]
        lines = results_markdown(summary["moving"], uniform)
        if summary.get("moving_stepped") and stepped:
            lines += [f"The stepped group, the rod of "
                      f"{summary['moving_stepped']['rod_sections']} sections (its own f1; "
                      "every method given the sections):", ""]
            lines += results_markdown(summary["moving_stepped"], stepped)
        return lines

    def discussion(self, data: StudyData, summary: dict) -> list[str]:
        """Where each method's static estimate stops holding, from the break-even table."""
        parts = discussion_paragraphs(summary["moving"])
        stepped = summary.get("moving_stepped")
        text = stepped_paragraph(stepped, summary["moving"]) if stepped else None
        return parts + ([text] if text else [])
