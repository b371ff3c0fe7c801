"""Fig. 11: five cantilevers under hanging masses, through the stereo rig and on exact points."""

from __future__ import annotations

from pathlib import Path

from scenarios.studies._common import (
    StudyData,
    headline_comparison_rows,
    headline_sections,
    label_cases,
)
from scenarios.studies._figures import per_load_figure, per_load_table_with_failures
from scenarios.studies._images import ImageFitStudy, image_sections

PAPER = {"force_mean_pct": 2.2, "force_max_pct": 4.4, "moment_mean_pct": 2.7,
         "moment_max_pct": 5.1}
"""The paper's Fig. 11 errors on its cantilevers (docs/references.md, "The
paper") [% of the applied force and moment]."""
KINDS = ("stereo", "exact")
TITLE = "Fig. 11: tip force and moment errors on the cantilevers"


class Cantilevers(ImageFitStudy):
    """Fig. 11: tip force and moment errors [%] per cantilever (load), stereo and exact."""

    name = "fig11_cantilevers"

    def tables(self, data: StudyData) -> dict[str, list[dict]]:
        """fig11_cantilevers: mean and spread of the % errors per kind, load and method."""
        table = per_load_table_with_failures(data.rows, data.failures, kinds=KINDS)
        return {self.name: table} if table else {}

    def figures(self, data: StudyData, tables: dict[str, list[dict]], out: Path) -> list[str]:
        """Bars of the mean % errors per load, one row of panels per kind."""
        return per_load_figure(tables.get(self.name, []), out, self.name, TITLE)

    def results(self, data: StudyData, summary: dict, tables: dict[str, list[dict]]
                ) -> list[str]:
        """The headline table per kind (stereo first)."""
        return headline_sections(summary, KINDS) + image_sections(summary)

    def comparison(self, summary: dict) -> list[dict]:
        """Mean and max force and moment errors [%] per kind against Fig. 11's."""
        rows = []
        for kind in KINDS:
            ours = summary.get("methods", {}).get(kind)
            if ours is None:
                continue
            label = f"Fig. 11, {summary['loads']} cantilevers, {kind} points"
            rows += headline_comparison_rows(label, PAPER, ours, ("_pct", "%"), ("_pct", "%"),
                                             cases=label_cases(summary, kind))
        return rows

    def comparison_notes(self) -> list[str]:
        """The reference of the moment error in %."""
        return ["- The moment error in % on the cantilevers is taken against the load's "
                "moment about the clamp (the tip moment of a hanging mass is zero)."]
