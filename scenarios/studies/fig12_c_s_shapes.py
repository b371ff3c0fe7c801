"""Fig. 12: C and S shapes under 3D tip wrenches, on exact, noisy and stereo points."""

from __future__ import annotations

from pathlib import Path

from scenarios.studies._common import (
    StudyData,
    efficiency_sections,
    exact_frames_paragraph,
    headline_sections,
    noise_against_stereo,
    stereo_tip_paragraph,
)
from scenarios.studies._figures import per_load_figure, per_load_table_with_failures
from scenarios.studies._images import ImageFitStudy, image_sections

KINDS = ("exact", "noisy", "stereo")
TITLE = "Fig. 12: C and S shapes under 3D wrenches"


class CSShapes(ImageFitStudy):
    """Fig. 12: tip force and moment errors [%] per shape (load), per measurement kind."""

    name = "fig12_c_s_shapes"

    def tables(self, data: StudyData) -> dict[str, list[dict]]:
        """fig12_c_s_shapes: mean and spread of the % errors per kind, load and method."""
        table = per_load_table_with_failures(data.rows, data.failures, kinds=KINDS)
        return {self.name: table} if table else {}

    def figures(self, data: StudyData, tables: dict[str, list[dict]], out: Path) -> list[str]:
        """Bars of the mean % errors per load, one row of panels per kind."""
        return per_load_figure(tables.get(self.name, []), out, self.name, TITLE)

    def results(self, data: StudyData, summary: dict, tables: dict[str, list[dict]]
                ) -> list[str]:
        """The headline table per measurement label; the errors against the bound."""
        return (headline_sections(summary, summary["methods"])
                + efficiency_sections(summary) + image_sections(summary))

    def discussion(self, data: StudyData, summary: dict) -> list[str]:
        """Noise against the stereo point error; short reconstructions; `paper` against default."""
        return (noise_against_stereo(summary, data.rows) + stereo_tip_paragraph(data.rows)
                + exact_frames_paragraph(summary, data.rows))
