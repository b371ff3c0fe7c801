"""The report: study.md, summary.json, and each study's figures, tables and cases CSVs.

Every figure (PNG) has the CSV table it was drawn from beside it. The numbers come from the
result store (and the vision study's axes from the default settings of `sim`'s renderer and
rig), so `rodload report` rebuilds the same report without recomputing a case. The studies
(`scenarios.studies.STUDIES`, one module each) write their own summaries, tables, figures
and text; this module composes them in order under a "Paper vs ours" table of the rows
they contribute, and writes the files.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from scenarios._scenario import SCENARIO_DIR, case_hash, load_scenario
from scenarios._store import ResultStore
from scenarios.studies import STUDIES, Study, StudyData
from scenarios.studies._common import (
    DEFAULT_METHOD,
    LABELS,
    METHOD_ORDER,
    flat_rows,
    fmt,
    values,
    write_csv,
)

PAPER_SPEED_HZ = 37.0
"""The paper's estimation rate (MATLAB, Intel Core i5; REFERENCES.md) [Hz]."""
SPEED_POINTS = 50
"""Point count of the estimates whose median time is the estimation rate."""


def load_study(study: Study, store: ResultStore, smoke: bool = False) -> StudyData:
    """The study's scenario (``scenarios/<name>.toml``) and its stored results, flattened."""
    scenario = load_scenario(SCENARIO_DIR / f"{study.name}.toml", smoke=smoke)
    stored = store.get(case_hash(c) for c in scenario.cases)
    return StudyData(scenario, *flat_rows(scenario, stored))


def _section(study: Study, data: StudyData, summary: dict, out: Path) -> str:
    """Write the study's CSVs and figures; return its markdown section."""
    name, scenario, failures = study.name, data.scenario, data.failures
    if not data.rows:  # nothing stored yet (e.g. `rodload study --only` another study)
        return (f"## {scenario.title}\n\nNo results in the store for this study "
                f"yet: run `rodload study --only {name}`.\n")
    write_csv(out / f"{name}_cases.csv", data.rows, study.case_columns, study.case_digits)
    if failures:
        write_csv(out / f"{name}_failed.csv", failures)
    tables = study.tables(data)
    for stem, table in tables.items():
        write_csv(out / f"{stem}.csv", table)
    links = study.figures(data, tables, out)
    text = [f"## {scenario.title}", "",
            f"*Reproduces:* {scenario.reproduces}. *Scenario:* "
            f"[`scenarios/{name}.toml`](../scenarios/{name}.toml). "
            f"{len(scenario.cases)} cases, {len(failures)} failed or missing"
            + (f" ([list]({name}_failed.csv))" if failures else "") +
            f"; every estimate in [{name}_cases.csv]({name}_cases.csv).", "",
            scenario.description, ""]
    text += study.results(data, summary, tables)
    text += links + [""]
    for paragraph in study.discussion(data, summary):
        text += [paragraph, ""]
    return "\n".join(text)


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
    summary, sections, comparison, all_rows = {}, [], [], []
    for study in STUDIES:
        if only and study.name not in only:
            continue
        data = load_study(study, store, smoke)
        all_rows += data.rows
        summary[study.name] = study.summarise(data)
        sections.append(_section(study, data, summary[study.name], out))
        comparison += study.comparison(summary[study.name])
    summary["speed"] = _speed(all_rows)
    comparison += _speed_comparison(summary["speed"])
    notes = [note for study in STUDIES for note in study.comparison_notes()]
    (out / "summary.json").write_text(json.dumps(_clean(summary), indent=2, sort_keys=True)
                                      + "\n")
    (out / "study.md").write_text(_study_md(sections, comparison, notes, timing, smoke))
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
    """Median time [s] and rate [Hz] of one estimate at `SPEED_POINTS` points, per method."""
    out = {}
    for m in METHOD_ORDER:
        t = values([r for r in rows if r["method"] == m and r["ok"]
                    and r["n_points"] == SPEED_POINTS], "time")
        if t.size:
            out[m] = {"median_s": float(np.median(t)), "rate_hz": float(1 / np.median(t))}
    return out


def _speed_comparison(speed: dict) -> list[dict]:
    if not speed:
        return []
    return [{"what": "estimation rate, 50 points (one process)",
             "paper_value": PAPER_SPEED_HZ, "unit": "Hz",
             "ours": {m: speed[m]["rate_hz"] if m in speed else None for m in METHOD_ORDER}}]


def _verdict(row) -> str:
    paper, ours = row["paper_value"], row["ours"].get(DEFAULT_METHOD)
    if not isinstance(paper, float | int) or ours is None:
        return ""
    if row["unit"] == "Hz":
        return "faster" if ours >= paper else "slower"
    return "at or below the paper" if ours <= paper else f"above the paper ({ours / paper:.2g}x)"


def _study_md(sections, comparison, notes, timing, smoke) -> str:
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
    header = ["what", "unit", "paper", *(f"ours: {m}" for m in METHOD_ORDER),
              f"{DEFAULT_METHOD} vs paper"]
    lines += ["Methods scored side by side: " + "; ".join(f"`{m}`: {LABELS[m]}"
                                                        for m in METHOD_ORDER) +
              f". The default method is `{DEFAULT_METHOD}`.", "",
              "## Paper vs ours", "",
              "| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    for row in comparison:
        lines.append(f"| {row['what']} | {row['unit']} | {fmt(row['paper_value'], 3)} | "
                     + " | ".join(fmt(row["ours"].get(m), 3) for m in METHOD_ORDER)
                     + f" | {_verdict(row)} |")
    lines += ["", *_comparison_notes(notes), ""]
    return "\n".join(lines + sections) + "\n"


def _comparison_notes(notes: list[str]) -> list[str]:
    return ["Notes on the comparison:", "", *notes,
            "- Speed: the median time of one estimate inside the sweep (a shared 2-core "
            "machine; `rodload bench` measures it alone) against the paper's MATLAB on an "
            "Intel Core i5.",
            "- For scale, later work (REFERENCES.md): Zeng, Sadati and Bergeles (ISMR "
            "2023, simulation) tip force 10.47 % and moment 2.25 % mean; Xiao and Chen "
            "(FBG curvature) 5.25 % to 12.87 % of the applied force."]
