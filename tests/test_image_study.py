"""The image fit in the study: its row, its failures, its table's numbers, the calibration seed."""

import numpy as np
import pytest

import rodload
from rodload import vision
from scenarios import _measure, _measure_stereo
from scenarios._measure_images import image_row
from scenarios.studies._images import components_within, image_summary, method_cell

TRUTH = (np.array([0.1, 0.2, -0.3]), np.array([0.01, 0.0, 0.02]), 0.0224)


@pytest.mark.parametrize(("error", "reason"), [
    (rodload.DidNotConverge("stopped after 200 evaluations"), "did not converge: stopped"),
    (rodload.PartialShapeError("the tip is out of view"), "partial shape: the tip"),
    (ValueError("images: expected one per camera"), "rejected: images: expected"),
])
def test_an_image_fit_failure_is_a_row_without_an_estimate_and_its_reason(monkeypatch, error,
                                                                          reason):
    def fail(*args, **kwargs):
        raise error

    monkeypatch.setattr(vision, "estimate_from_images", fail)
    views = _measure.StereoViews(rig=None, cameras=None, images=[], in_view=[], render_time=0)
    row = image_row(views, rodload.Rod(length=0.2, radius=5e-4, young_modulus=2e11,
                                       shear_modulus=8e10, density=7800.0),
                    [0, 0, -9.81], TRUTH, None)
    assert row["method"] == "image" and row["window"] is None
    assert row["ok"] is False and row["reason"].startswith(reason) and row["time"] >= 0


def _row(method, err, std, ok=True, bound=None, reliable=True, shape="C"):
    """A flat stereo row whose wrench is the truth plus `err` (6,) with standard deviations."""
    truth = {"force": TRUTH[0].tolist(), "moment": TRUTH[1].tolist()}
    wrench = np.r_[TRUTH[0], TRUTH[1]] + np.asarray(err, float)
    est = {"force": wrench[:3].tolist(), "moment": wrench[3:].tolist(),
           "std": list(std)} if ok else {}
    e = np.asarray(err, float)
    return {"kind": "stereo", "method": method, "shape": shape, "ok": ok,
            "reason": None if ok else "did not converge: x", "reliable": reliable if ok else None,
            "force_err": float(np.linalg.norm(e[:3])) if ok else None,
            "moment_err": float(np.linalg.norm(e[3:])) if ok else None,
            "force_pct": None, "moment_pct": None, "_est": est, "_truth": truth,
            "bound_force_err": None if bound is None else bound[0],
            "bound_moment_err": None if bound is None else bound[1]}


def test_the_image_table_counts_coverage_and_efficiency_from_known_rows():
    std = [1.0] * 6
    rows = [
        # 5 of 6 components within 1.96 std; force error 3 (a 3-4-0 triangle gives 5: no)
        _row("image", [0.5, 0.5, 3.0, 0.0, 0.0, 0.0], std, bound=(1.5, 1.0)),
        # all 6 within; flagged
        _row("image", [0.0, 0.0, 0.0, 0.0, 0.0, 1.0], std, bound=(1.5, 1.0), reliable=False),
        _row("image", None, std, ok=False, bound=(1.5, 1.0)),  # no estimate: counted
        _row("kirchhoff", [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], std, bound=(1.5, 1.0)),
    ]
    assert components_within(rows[0]).tolist() == [True, True, False, True, True, True]
    assert components_within(rows[2]) is None
    c = method_cell([r for r in rows if r["method"] == "image"])
    assert (c["cases"], c["estimates"], c["flagged"], c["no_estimate"]) == (3, 2, 1, 1)
    assert c["failures"] == ["did not converge"]
    assert c["components"] == 12 and c["coverage"] == pytest.approx(11 / 12)
    f0 = np.sqrt(0.5**2 + 0.5**2 + 3**2)
    assert c["force_mean_N"] == pytest.approx(f0 / 2)
    # RMS over the two estimates against the RMS bound of the same two cases
    assert c["force_rms_N"] == pytest.approx(np.sqrt(f0**2 / 2))
    assert c["force_efficiency"] == pytest.approx(np.sqrt(f0**2 / 2) / 1.5)
    assert c["moment_efficiency"] == pytest.approx(np.sqrt(1 / 2) / 1.0)
    # the bound relative to the load: the mean over the cases that have one
    for r, rel in zip(rows, (0.01, 0.03, None, 0.02), strict=True):
        r["_bound"] = None if rel is None else {"relative_force_error": rel,
                                                "relative_moment_error": rel / 2}
    c = method_cell([r for r in rows if r["method"] == "image"])
    assert c["bound_force_mean_pct"] == pytest.approx(2.0)
    assert c["bound_moment_mean_pct"] == pytest.approx(1.0)
    s = image_summary(rows)
    assert list(s["all"]) == ["kirchhoff", "image"] and list(s["by_shape"]) == ["C"]
    assert image_summary([r for r in rows if r["method"] != "image"]) is None


def test_the_calibration_seed_seeds_the_boards_and_keys_the_cache(tmp_path, monkeypatch):
    import sim

    seeds = []
    board = sim.load_rig("paper").board

    def views(rig, seed=0, **kwargs):
        seeds.append(seed)
        return type("V", (), {"board": board, "views": {}, "world": {}, "world_pose": None})()

    calib = sim.load_rig("paper").camera_set()
    monkeypatch.setattr(sim, "render_calibration_views", views)
    monkeypatch.setattr(vision, "calibrate_cameras", lambda *a, **k: calib)
    monkeypatch.setattr(_measure_stereo, "_CALIBRATIONS", {})
    m = {"rig": "paper", "resolution": 1.0, "stereo_angle": None}
    _measure.calibration(m, tmp_path)
    _measure.calibration({**m, "calibration_seed": 3}, tmp_path)
    _measure.calibration({**m, "calibration_seed": 0}, tmp_path)  # the default's entry
    assert seeds == [0, 3]
    assert len(list((tmp_path / "calibrations").glob("*.json"))) == 2
    items = _measure.prepare_items([{"load": {"force": [0, 0, 1], "moment": [0, 0, 0]},
                                     "rod": {}, "gravity": [0, 0, 0], "measurement":
                                     {"kind": "stereo", **m, "calibration_seed": s}}
                                    for s in (0, 3, 3)])
    assert [i["what"] for i in items] == ["shape", "calibration", "calibration"]


def test_cases_on_their_own_calibrations_see_their_own_image_noise():
    from scenarios._measure import image_seed

    def case(seed, calibration_seed):
        m = {"kind": "stereo"} | ({"calibration_seed": calibration_seed}
                                  if calibration_seed else {})
        return {"seed": seed, "measurement": m}

    # the default calibration keeps the case's seed (a sweep's cases stay paired) ...
    assert [image_seed(case(s, 0)) for s in range(3)] == [0, 1, 2]
    # ... every other (seed, calibration seed) draws its own, the same on every run
    seeds = {image_seed(case(s, c)) for s in range(5) for c in range(1, 14)}
    assert len(seeds) == 5 * 13 and not seeds & {0, 1, 2, 3, 4}
    assert image_seed(case(3, 7)) == image_seed(case(3, 7))
