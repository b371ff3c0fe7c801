"""Scenario files, the sweep runner and the validation study.

`load_scenario` reads and validates a study's TOML file and expands it into cases;
`run_cases` computes the cases not yet in a `ResultStore` (on Dask, or in this process);
`measure_case` is the measurement of one case (truth, measurement, estimators, scores), with
`prepare_items` and `prepare` the shared work (shapes, calibrations) to do before a sweep;
`write_report` turns the stored results into reports/, one section per study of
`scenarios.studies.STUDIES`, and refuses (`PartialReportRefused`) to replace a report with
one that covers less; `summary_from_store` and `check_summary` compare a store's figures
with a reference summary (`rodload report --check`).
"""

from scenarios._cases import measure_case, prepare, prepare_items
from scenarios._check import RTOL, Moved, check_summary, summary_from_store
from scenarios._report import PartialReportRefused, write_report
from scenarios._runner import (
    InfrastructureError,
    SweepSummary,
    code_fingerprint,
    run_cases,
    run_one,
)
from scenarios._scenario import (
    CASE_SCHEMA,
    METHODS,
    SCENARIO_DIR,
    Scenario,
    ScenarioError,
    case_hash,
    expand_cases,
    load_scenario,
    scenario_paths,
)
from scenarios._store import ResultStore, StoreError

__all__ = [
    "RTOL",
    "Moved",
    "check_summary",
    "summary_from_store",
    "CASE_SCHEMA",
    "InfrastructureError",
    "METHODS",
    "PartialReportRefused",
    "SCENARIO_DIR",
    "ResultStore",
    "Scenario",
    "ScenarioError",
    "StoreError",
    "SweepSummary",
    "case_hash",
    "code_fingerprint",
    "expand_cases",
    "load_scenario",
    "measure_case",
    "prepare",
    "prepare_items",
    "run_cases",
    "run_one",
    "scenario_paths",
    "write_report",
]
