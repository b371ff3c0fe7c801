"""The report: study.md, summary.json, and each study's figures, tables and cases CSVs.

Every figure (PNG) has the CSV table it was drawn from beside it. The numbers come from the
result store and the scenario files (the vision study also places the renderer's and the
rig's default settings on its axes, read from `sim`: see `scenarios.studies.
vision_sensitivity`), so `rodload report` rebuilds the same report without recomputing a
case, and the same store gives the same study.md, summary.json and CSVs, byte for byte:
nothing in them is timed. Speed comes from a benchmark file, ``bench.json`` in the report
folder, written by ``rodload bench -o`` with the machine it was measured on; the report cites
it when it is there.

The studies (`scenarios.studies.STUDIES`, one module each) write their own summaries,
tables, figures and text; this module composes them in order under a "Paper vs ours" table
of the rows they contribute, and writes the files. A report that would cover less than the
one already in its folder (cases missing from the store, studies left out, a smoke report
over a full one) is refused (`PartialReportRefused`) unless asked for (``partial=True``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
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
    point_error_sentence,
    verdict,
    write_csv,
)
from scenarios.studies._interval_audit import interval_audit, interval_audit_markdown

PAPER_SPEED_HZ = 37.0
"""The paper's estimation rate (MATLAB, Intel Core i5; docs/references.md, "The paper") [Hz]."""
BENCH_FILE = "bench.json"
"""The benchmark file the report cites, in the report folder (``rodload bench -o``)."""
BENCH_SINGLE_SHAPE = "estimate {method}: single shape, n = 50"
"""The name of a benchmark row with one estimate's CPU time [us] (`rodload_cli.estimate`)."""


class PartialReportRefused(ValueError):
    """The report would replace a larger one in its folder (see `write_report`)."""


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
    else:  # an earlier report's list of failures is not this one's
        (out / f"{name}_failed.csv").unlink(missing_ok=True)
    tables = study.tables(data)
    for stem, table in tables.items():
        write_csv(out / f"{stem}.csv", table)
    links = study.figures(data, tables, out)
    stereo_failed = summary.get("cases_by_label", {}).get("stereo", {}).get("failed", 0)
    point_error = point_error_sentence(summary.get("stereo_point_rms_um"), stereo_failed)
    text = [f"## {scenario.title}", "",
            f"*Reproduces:* {scenario.reproduces}. *Scenario:* "
            f"[`scenarios/{name}.toml`](../scenarios/{name}.toml). "
            f"{len(scenario.cases)} cases, {len(failures)} failed or missing"
            + (f" ([list]({name}_failed.csv))" if failures else "") +
            f"; every estimate in [{name}_cases.csv]({name}_cases.csv).", "",
            scenario.description, ""]
    if point_error:
        text += [point_error, ""]
    text += study.results(data, summary, tables)
    text += links + [""]
    for paragraph in study.discussion(data, summary):
        text += [paragraph, ""]
    return "\n".join(text)


def coverage(datas: dict[str, StudyData], smoke: bool) -> dict:
    """What a report covers: its studies, their cases and how many of them are stored.

    ``complete`` is true when every study of `STUDIES` is in and none has a case missing
    from the store (failed cases are stored results, and count as covered).
    """
    cases = sum(len(d.scenario.cases) for d in datas.values())
    missing = sum(f["status"] == "missing" for d in datas.values() for f in d.failures)
    left_out = [s.name for s in STUDIES if s.name not in datas]
    return {"smoke": smoke, "studies": sorted(datas), "left_out": left_out, "cases": cases,
            "stored": cases - missing, "complete": not missing and not left_out}


def _smaller_than_existing(new: dict, out: Path) -> str | None:
    """Why the report `new` (a `coverage`) covers less than the one in `out`, or None."""
    study_md, summary_json = out / "study.md", out / "summary.json"
    if not study_md.exists() and not summary_json.exists():
        return None
    try:
        old = json.loads(summary_json.read_text())["coverage"]
    except (OSError, ValueError, KeyError, TypeError):
        old = None
    if new["smoke"] and (old is None or not old.get("smoke")):
        return "it is a smoke report and the folder holds a full one"
    if new["complete"]:
        return None
    if old is None or old.get("complete") or old.get("stored", 0) > new["stored"] \
            or set(old.get("studies", ())) - set(new["studies"]):
        what = (f"{new['cases'] - new['stored']} of {new['cases']} cases are not in the "
                "store" if new["stored"] < new["cases"] else "")
        if new["left_out"]:
            what += ("; " if what else "") + f"it leaves out {', '.join(new['left_out'])}"
        return what + " and the folder holds a report that covers more"
    return None


def write_report(store: ResultStore, out_dir: str | Path = "reports", *, smoke: bool = False,
                 only=None, partial: bool = False,
                 progress: Callable[[int, int, str], None] | None = None) -> dict:
    """Write reports/: study.md, summary.json, a PNG and a CSV per figure, cases CSVs.

    Parameters
    ----------
    store : ResultStore
    out_dir : str or Path
    smoke : bool
        Report on the smoke versions of the studies (the test suite).
    only : iterable of str, optional
        Study names to include (default: all).
    partial : bool
        Write even if the report covers less than the one already in `out_dir`.
    progress : callable, optional
        Called as ``progress(i, n, name)`` before the i-th of n studies is written.

    Returns
    -------
    dict
        The summary (as written to summary.json).

    Raises
    ------
    PartialReportRefused
        The report would cover less than the one in `out_dir` (cases of its studies missing
        from the store, studies left out, or a smoke report over a full one) and `partial`
        is false. Nothing is written.
    """
    out = Path(out_dir)
    studies = [s for s in STUDIES if not only or s.name in only]
    datas = {s.name: load_study(s, store, smoke) for s in studies}
    cover = coverage(datas, smoke)
    why = None if partial else _smaller_than_existing(cover, out)
    if why:
        raise PartialReportRefused(
            f"not replacing the report in {out}: {why}. Write it elsewhere (--out DIR), "
            "pass --allow-partial to replace it anyway, or run the missing cases first "
            "(`rodload study`)")
    out.mkdir(parents=True, exist_ok=True)
    summary, sections, comparison = {}, [], []
    for i, study in enumerate(studies):
        if progress is not None:
            progress(i + 1, len(studies), study.name)
        data = datas[study.name]
        summary[study.name] = study.summarise(data)
        sections.append(_section(study, data, summary[study.name], out))
        comparison += study.comparison(summary[study.name])
    summary["coverage"] = cover
    summary["intervals"] = interval_audit([r for d in datas.values() for r in d.rows])
    bench = _read_bench(out / BENCH_FILE)
    comparison += _speed_comparison(bench)
    notes = [note for study in STUDIES for note in study.comparison_notes()]
    (out / "summary.json").write_text(json.dumps(_clean(summary), indent=2, sort_keys=True)
                                      + "\n")
    (out / "study.md").write_text(_study_md(sections, comparison, notes, bench, cover,
                                             summary))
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


def _read_bench(path: Path) -> dict | None:
    """The benchmark file (``{"machine": ..., "rows": [...]}``); None if absent or unreadable."""
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or not isinstance(record.get("rows"), list):
        return None
    return record


def _single_shape_rates(bench: dict | None) -> dict[str, float]:
    """Estimates per second of one 50-point shape, per method, from the benchmark rows [Hz]."""
    rates = {}
    for row in (bench or {}).get("rows", []):
        for m in METHOD_ORDER:
            if row.get("name") == BENCH_SINGLE_SHAPE.format(method=m) and row.get("value"):
                rates[m] = 1e6 / float(row["value"])
    return rates


def _speed_comparison(bench: dict | None) -> list[dict]:
    rates = _single_shape_rates(bench)
    if not rates:
        return []
    return [{"what": f"estimation rate, one 50-point shape, one core ({BENCH_FILE})",
             "paper_value": PAPER_SPEED_HZ, "unit": "Hz",
             "ours": {m: rates.get(m) for m in METHOD_ORDER}}]


def _verdict(row) -> str:
    if row["unit"] == "Hz":
        ours = row["ours"].get(DEFAULT_METHOD)
        return "" if ours is None else ("faster" if ours >= row["paper_value"] else "slower")
    return verdict(row)


def _cases_cell(row) -> str:
    cases, estimated = row.get("cases"), row.get("estimated")
    if cases is None:
        return ""
    return f"{cases}" if estimated is None or estimated == cases else f"{estimated} of {cases}"


def _study_md(sections, comparison, notes, bench, cover, summary) -> str:
    lines = ["# rodload validation study", "",
             "Generated by `rodload study` (or `rodload report` from the stored results); do "
             "not edit by hand. Every number below is computed from the result store "
             "(`.rodload/results.sqlite` by default) and the scenario files, where it is "
             "printed, and can be regenerated exactly: seeds are part of every case (see the "
             "`*_cases.csv` tables), and nothing here is timed (speed: the benchmark file, "
             "below).", ""]
    if cover["smoke"]:
        lines += ["**Smoke version** (the reduced studies of the test suite).", ""]
    if not cover["complete"]:
        lines += [f"**Partial report**: {cover['stored']} of {cover['cases']} cases of its "
                  "studies are in the store"
                  + (f"; left out: {', '.join(cover['left_out'])}" if cover["left_out"] else "")
                  + ".", ""]
    header = ["what", "unit", "cases", "paper", *(f"ours: {m}" for m in METHOD_ORDER),
              f"{DEFAULT_METHOD} vs paper"]
    lines += ["Methods scored side by side: " + "; ".join(f"`{m}`: {LABELS[m]}"
                                                        for m in METHOD_ORDER) +
              f". The default method is `{DEFAULT_METHOD}`.", "",
              "## Paper vs ours", "",
              "| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    for row in comparison:
        lines.append(f"| {row['what']} | {row['unit']} | {_cases_cell(row)} | "
                     f"{fmt(row['paper_value'], 3)} | "
                     + " | ".join(fmt(row["ours"].get(m), 3) for m in METHOD_ORDER)
                     + f" | {_verdict(row)} |")
    lines += ["", "Cases: those the row rests on; \"7 of 10\" where only 7 have an estimate "
              f"of `{DEFAULT_METHOD}` (a failed reconstruction or a declined estimate). A row "
              "with cases lacking an estimate is not called at or below the paper.", ""]
    lines += [*_comparison_notes(notes, bench), "", *_point_error_table(summary),
              *interval_audit_markdown(summary["intervals"], METHOD_ORDER),
              *_speed_section(bench), ""]
    return "\n".join(lines + sections) + "\n"


def _comparison_notes(notes: list[str], bench: dict | None) -> list[str]:
    speed = ("- Speed: the CPU time of one estimate on one core, from the benchmark file "
             f"`{BENCH_FILE}` (section \"Speed\" below, with its machine), against the "
             "paper's MATLAB on an Intel Core i5." if _single_shape_rates(bench) else
             f"- Speed: no benchmark file (`{BENCH_FILE}` in this folder; `rodload bench -o "
             f"reports/{BENCH_FILE}` writes one), so no speed row.")
    return ["Notes on the comparison:", "", *notes, speed,
            "- For scale, later work (docs/references.md, \"Later literature the report "
            "cites for scale\"): Zeng, Sadati and Bergeles (ISMR 2023, simulation) tip force "
            "10.47 % and moment 2.25 % mean; Xiao and Chen (FBG curvature) 5.25 % to "
            "12.87 % of the applied force."]


def _point_error_table(summary: dict) -> list[str]:
    """Per study with stereo cases: the measured point error of its reconstructions [um]."""
    rows = []
    for name, entry in summary.items():
        stats = entry.get("stereo_point_rms_um") if isinstance(entry, dict) else None
        if stats:
            failed = entry.get("cases_by_label", {}).get("stereo", {}).get("failed", 0)
            shape = ("" if stats.get("shape_median") is None else
                     f"{stats['shape_median']:.3g} | {stats['shape_max']:.3g}")
            rows.append(f"| {name} | {stats['cases']} | {failed} | {stats.get('flagged', 0)} | "
                        f"{stats['median']:.3g} | {stats['min']:.3g} | {stats['max']:.3g} | "
                        f"{shape or ' | '} |")
    if not rows:
        return []
    return ["## Measured point error of the stereo pipeline", "",
            "Every statement of the report on the pipeline's accuracy rests on these: the RMS "
            "distance of each case's reconstructed points to the true centreline, over the "
            "cases it reconstructed (failed: no reconstruction, so no point error; flagged: "
            "complete, but the reconstruction flagged its points unreliable, counted in the "
            "figures too). The shape columns: the same distance after the best rigid motion "
            "of the points onto the true centreline, the shape's error without the world "
            "frame's, which the calibration's world board sets (docs/vision.md, "
            "\"Accuracy\").", "",
            "| study | stereo cases reconstructed | failed | flagged | median [µm] | least [µm] | "
            "largest [µm] | shape: median [µm] | shape: largest [µm] |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- |", *rows, ""]


def _speed_section(bench: dict | None) -> list[str]:
    """The benchmark file's rows and machine, as measured by `rodload bench -o`."""
    if bench is None:
        return []
    m = bench.get("machine") or {}
    machine = ", ".join(f"{k} {m[k]}" for k in ("processor", "cores", "memory", "system",
                                                   "python", "numpy", "scipy", "load_average",
                                                   "date") if m.get(k) is not None)
    lines = ["## Speed", "",
             f"From [`{BENCH_FILE}`]({BENCH_FILE}) (`rodload bench -o`), measured on: "
             f"{machine or 'a machine it does not name'}.", "",
             "| section | what | value | unit | goal |", "| --- | --- | --- | --- | --- |"]
    for row in bench["rows"]:
        lines.append(f"| {row.get('section', '')} | {row.get('name', '')} | "
                     f"{fmt(row.get('value'), 4)} | {row.get('unit', '')} | "
                     f"{row.get('goal', '')} |")
    return lines
