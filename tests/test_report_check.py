"""`rodload report --check`: a moved figure is reported with how far it moved, an unchanged
one passes; the tolerances as docs/study.md states them; CSV values at rounding level print 0."""

import copy
import csv

import pytest

from scenarios import RTOL, check_summary
from scenarios._check import ATOL, SPREAD_FRACTION, tolerance
from scenarios.studies._common import write_csv

REFERENCE = {
    "fig11_cantilevers": {
        "cases": 20, "loads": 5, "failures": [],
        "methods": {"stereo": {"kirchhoff": {"estimates": 15, "flagged": 0,
                                             "force_mean_pct": 2.11651,
                                             "moment_max_Nm": 0.0, "note": "ok"}}}},
    "coverage": {"smoke": False, "complete": True, "cases": 20, "stored": 20,
                 "studies": ["fig11_cantilevers"], "left_out": []},
}
MEAN = "fig11_cantilevers.methods.stereo.kirchhoff.force_mean_pct"


def moved_paths(reference, current, spreads=None):
    moved, _ = check_summary(reference, current, spreads)
    return {m.path: m for m in moved}


def test_an_unchanged_summary_passes_and_every_figure_is_compared():
    moved, compared = check_summary(REFERENCE, copy.deepcopy(REFERENCE))
    assert moved == []
    assert compared == 12  # the leaves: 2 + 5 (the method) + 5 (coverage); lists by element


def test_rounding_below_the_tolerance_passes():
    current = copy.deepcopy(REFERENCE)
    m = current["fig11_cantilevers"]["methods"]["stereo"]["kirchhoff"]
    m["force_mean_pct"] *= 1 + 0.5 * RTOL
    m["moment_max_Nm"] = 3e-17  # a zero that is zero up to the last digits
    assert moved_paths(REFERENCE, current) == {}


def test_a_moved_figure_is_reported_with_how_far_it_moved():
    current = copy.deepcopy(REFERENCE)
    current["fig11_cantilevers"]["methods"]["stereo"]["kirchhoff"]["force_mean_pct"] = 2.2
    moved = moved_paths(REFERENCE, current)
    assert list(moved) == [MEAN]
    text = str(moved[MEAN])
    assert text.startswith(f"{MEAN}: 2.11651 -> 2.2 (moved by +0.0835")
    assert "tolerance 0.00212" in text


@pytest.mark.parametrize("edit, path", [
    (lambda s: s["fig11_cantilevers"]["methods"]["stereo"]["kirchhoff"].update(flagged=1),
     "fig11_cantilevers.methods.stereo.kirchhoff.flagged"),
    (lambda s: s["fig11_cantilevers"].update(loads=6), "fig11_cantilevers.loads"),
    (lambda s: s["fig11_cantilevers"]["methods"]["stereo"]["kirchhoff"].pop("note"),
     "fig11_cantilevers.methods.stereo.kirchhoff.note"),
    (lambda s: s["fig11_cantilevers"].update(failures=["case x"]),
     "fig11_cantilevers.failures"),
    (lambda s: s["coverage"].update(smoke=True), "coverage.smoke"),
    (lambda s: s["fig11_cantilevers"]["methods"]["stereo"]["kirchhoff"].update(note="no"),
     "fig11_cantilevers.methods.stereo.kirchhoff.note"),
])
def test_counts_words_and_missing_figures_must_be_equal(edit, path):
    current = copy.deepcopy(REFERENCE)
    edit(current)
    assert list(moved_paths(REFERENCE, current)) == [path]


def test_a_new_figure_is_not_a_regression():
    current = copy.deepcopy(REFERENCE)
    current["fig11_cantilevers"]["methods"]["stereo"]["kirchhoff"]["new_mean"] = 1.0
    assert moved_paths(REFERENCE, current) == {}


def test_a_headline_mean_moves_less_than_a_tenth_of_its_seed_spread():
    ref = REFERENCE["fig11_cantilevers"]["methods"]["stereo"]["kirchhoff"]["force_mean_pct"]
    spread = 0.005  # smaller than RTOL * ref / SPREAD_FRACTION: the spread decides
    assert tolerance(ref, spread) == pytest.approx(SPREAD_FRACTION * spread)
    assert tolerance(ref, 1.0) == pytest.approx(RTOL * ref)  # a wide spread: RTOL decides
    assert tolerance(0.0) == ATOL
    current = copy.deepcopy(REFERENCE)
    current["fig11_cantilevers"]["methods"]["stereo"]["kirchhoff"]["force_mean_pct"] = \
        ref + 0.8 * RTOL * ref  # within RTOL, beyond a tenth of the spread
    assert moved_paths(REFERENCE, current) == {}
    assert list(moved_paths(REFERENCE, current, {MEAN: spread})) == [MEAN]


def test_csv_values_at_rounding_level_print_as_zero(tmp_path):
    rows = [{"est": 1.25, "small": 2e-9}, {"est": -3.2e-17, "small": 1e-9},
            {"est": 0.0, "small": None}]
    write_csv(tmp_path / "t.csv", rows)
    got = list(csv.DictReader((tmp_path / "t.csv").read_text().splitlines()))
    assert [r["est"] for r in got] == ["1.25", "0", "0"]
    assert [r["small"] for r in got] == ["2e-09", "1e-09", ""]  # its own column's scale


@pytest.fixture(scope="module")
def singular_smoke(tmp_path_factory):
    """The smoke singular-configurations study in a store, and its report."""
    from rodload_cli.main import main

    root = tmp_path_factory.mktemp("check")
    assert main(["study", "--smoke", "--only", "singular_configurations", "--workers", "1",
                 "--no-progress", "--store", str(root / "r.sqlite"), "--out",
                 str(root / "rep"), "--cache", str(root / "cache")]) == 0
    return root


def check(root, reference, capsys, *extra):
    from rodload_cli.main import main

    status = main(["report", "--smoke", "--store", str(root / "r.sqlite"), "--only",
                   "singular_configurations", "--check", str(reference), *extra])
    out, err = capsys.readouterr()
    return status, out, err


def test_report_check_passes_on_its_own_report_and_lists_what_moved(singular_smoke, capsys,
                                                                    tmp_path):
    import json

    reference = singular_smoke / "rep" / "summary.json"
    before = sorted(p.name for p in (singular_smoke / "rep").iterdir())
    status, out, _ = check(singular_smoke, reference, capsys)
    assert status == 0, out
    assert " 0 moved " in out
    assert sorted(p.name for p in (singular_smoke / "rep").iterdir()) == before  # nothing written
    data = json.loads(reference.read_text())
    rates = data["singular_configurations"]["no_estimate_rates"]
    rates[0]["no_estimate_rate"] = 0.5 if rates[0]["no_estimate_rate"] != 0.5 else 0.25
    moved = tmp_path / "moved.json"
    moved.write_text(json.dumps(data))
    status, out, _ = check(singular_smoke, moved, capsys)
    assert status == 6
    assert " 1 moved " in out
    assert "moved: singular_configurations.no_estimate_rates[0].no_estimate_rate: 0.5" in out \
        or "moved: singular_configurations.no_estimate_rates[0].no_estimate_rate: 0.25" in out


@pytest.mark.parametrize("content, message", [
    (None, "--check: cannot read"),
    ("not json", "expected a summary.json, got"),
    ("[1, 2]", "expected a report's summary.json"),
])
def test_report_check_refuses_a_reference_it_cannot_use(singular_smoke, capsys, tmp_path,
                                                        content, message):
    reference = tmp_path / "ref.json"
    if content is not None:
        reference.write_text(content)
    status, _, err = check(singular_smoke, reference, capsys)
    assert status == 2 and message in err
