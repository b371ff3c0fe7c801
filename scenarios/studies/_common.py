"""What every study of the report shares: the `Study` interface and its helpers.

The helpers, one module a concept, and the names the studies import from here: the rows of
a study's stored cases and the methods' order, colours and labels
(`scenarios.studies._rows`), their statistics (`scenarios.studies._statistics`), the
markdown tables, CSV files and shared text (`scenarios.studies._tables`); the figures'
helpers are `scenarios.studies._figures`.

A study (one module of `scenarios.studies`) subclasses `Study`; the report writer
(`scenarios._report`) calls, for each study of `scenarios.studies.STUDIES` in turn:

1. ``summarise(data)``: the study's entry of summary.json (a dict of plain values);
2. ``tables(data)``: the CSV tables behind its figures, ``{file stem: rows}``;
3. ``figures(data, tables, out)``: draws its PNGs into `out` from those tables and returns one
   markdown line per figure (the image and links to its tables);
4. ``results(data, summary, tables)`` and ``discussion(data, summary)``: the markdown lines
   before the figures and the paragraphs after them;
5. ``comparison(summary)`` and ``comparison_notes()``: its rows and notes of the report's
   "Paper vs ours" table.

None of these writes into `data` or `summary`: whatever the text states is computed in
`summarise` or `tables`.
"""

from __future__ import annotations

from pathlib import Path

from scenarios._scenario import WINDOWLESS_METHODS
from scenarios.studies._rows import (
    CASE_COLUMNS,
    COLOURS,
    DEFAULT_METHOD,
    HEADLINE_ERRORS,
    LABELS,
    MEASUREMENT_COLUMNS,
    METHOD_ORDER,
    WINDOWED_METHODS,
    StudyData,
    _model_holds,
    case_label,
    flagged,
    flat_rows,
    values,
)
from scenarios.studies._statistics import (
    by_method,
    case_counts,
    efficiency,
    efficiency_by_method,
    headline,
    point_error,
    rms,
    short_reason,
)
from scenarios.studies._tables import (
    EFFICIENCY_NOTE,
    HEADLINE_SUBSET_NOTE,
    STEREO_EFFICIENCY_NOTE,
    ZERO_BELOW,
    comparison_row,
    efficiency_cell,
    efficiency_sections,
    efficiency_table_md,
    exact_frames_paragraph,
    failed_note,
    fmt,
    headline_comparison_rows,
    headline_sections,
    headline_table_md,
    label_cases,
    label_heading,
    noise_against_stereo,
    point_error_sentence,
    stereo_tip_paragraph,
    verdict,
    write_csv,
)

__all__ = [
    "CASE_COLUMNS", "COLOURS", "DEFAULT_METHOD", "EFFICIENCY_NOTE", "HEADLINE_ERRORS",
    "HEADLINE_SUBSET_NOTE", "LABELS", "MEASUREMENT_COLUMNS", "METHOD_ORDER",
    "STEREO_EFFICIENCY_NOTE", "WINDOWED_METHODS", "WINDOWLESS_METHODS", "ZERO_BELOW", "Study",
    "StudyData", "_model_holds", "by_method", "case_counts", "case_label", "comparison_row",
    "efficiency", "efficiency_by_method", "efficiency_cell", "efficiency_sections",
    "efficiency_table_md", "exact_frames_paragraph", "failed_note", "flagged", "flat_rows",
    "fmt", "headline", "headline_comparison_rows", "headline_sections", "headline_table_md",
    "label_cases", "label_heading", "noise_against_stereo", "point_error",
    "point_error_sentence", "rms", "short_reason", "stereo_tip_paragraph", "values", "verdict",
    "write_csv",
]


# ----------------------------------------------------------------------------- the interface


class Study:
    """One study of the report: its summary, tables, figures and text (see the module notes).

    A subclass sets `name` (its scenario file's stem) and overrides what it adds; the
    defaults give the case counts and the headline numbers per measurement label, and no
    table, figure or text. Every method is pure but `figures`, which only writes PNG files.
    """

    name: str = ""
    """The scenario it reads: ``scenarios/<name>.toml``; its outputs are named after it."""
    case_columns: tuple = CASE_COLUMNS
    """Columns of ``<name>_cases.csv``."""
    case_digits: int = 6
    """Significant digits of the floats in ``<name>_cases.csv``."""

    def summarise(self, data: StudyData) -> dict:
        """Return the study's entry of summary.json.

        The default: `case_counts` and, per measurement label, the `headline` numbers of
        each method (``methods[label][method]``) and, for the labels whose cases have a
        Cramer-Rao bound, each method's `efficiency` (``efficiency[label][method]``).
        """
        out = case_counts(data)
        labels = list(dict.fromkeys(r["label"] for r in data.rows))
        out["methods"] = {label: by_method(data.rows, label=label) for label in labels}
        bounded = [label for label in labels if any(r["label"] == label
                                                    and r.get("bound_force_err") is not None
                                                    for r in data.rows)]
        if bounded:
            out["efficiency"] = {label: efficiency_by_method(data.rows, label=label)
                                 for label in bounded}
        return out

    def tables(self, data: StudyData) -> dict[str, list[dict]]:
        """The tables behind the figures, ``{file stem: rows}``, written as ``<stem>.csv``."""
        return {}

    def figures(self, data: StudyData, tables: dict[str, list[dict]], out: Path) -> list[str]:
        """Draw the figures into `out` (PNG) and return one markdown line for each."""
        return []

    def results(self, data: StudyData, summary: dict, tables: dict[str, list[dict]]
                ) -> list[str]:
        """Markdown lines of the section's results, before its figures."""
        return []

    def discussion(self, data: StudyData, summary: dict) -> list[str]:
        """Paragraphs after the figures: how ours differs from the paper, from the numbers."""
        return []

    def comparison(self, summary: dict) -> list[dict]:
        """Rows of the "Paper vs ours" table from this study's summary (`comparison_row`)."""
        return []

    def comparison_notes(self) -> list[str]:
        """Notes (markdown list items) under the "Paper vs ours" table."""
        return []
