"""The cross-study audit of intervals and flags, on rows of known errors."""

import numpy as np

from scenarios.studies._interval_audit import interval_audit, interval_audit_markdown


def row(z, method="model", reliable=True, kind="noisy", flags=None, calibrated=True):
    """An estimate whose components lie z standard deviations (of 0.01) off a zero truth."""
    z = np.asarray(z, dtype=float)
    return {"ok": True, "method": method, "kind": kind, "reliable": reliable, "flags": flags,
            "_truth": {"force": [0.0] * 3, "moment": [0.0] * 3},
            "_est": {"force": (0.01 * z[:3]).tolist(), "moment": (0.01 * z[3:]).tolist(),
                     "std": [0.01] * 6, "calibrated": calibrated}}


def test_the_audit_counts_far_components_near_flags_and_smoothed_flags():
    rows = [row([0.5] * 6), row([4.5, 0, 0, 0, 0, -5.0]),  # 2 far components, unflagged
            row([9.0] * 6, reliable=False),  # far but flagged: not counted as far
            row([1.0] * 6, reliable=False, flags="uncertain force: ..."),  # near, flagged
            row([0.1] * 6, reliable=False, kind="exact",
                flags="smoothed points: the rod model leaves ..."),
            row([0.1] * 6, kind="stereo", reliable=False, flags="smoothed points: ..."),
            {"ok": False, "method": "model", "_est": {}}]  # no estimate: left out
    a = interval_audit(rows)["model"]
    assert a["estimates"] == 6 and a["components"] == 36
    assert a["unflagged_components"] == 12 and a["far_unflagged"] == 2
    assert a["far_unflagged_fraction"] == 2 / 12
    # near: the first, the fourth, the fifth and the sixth; flagged: the last three
    assert (a["near"], a["near_flagged"]) == (4, 3)
    # the smoothed flag counts on exact and noisy points only (the stereo one is right)
    assert (a["independent"], a["smoothed_flagged"]) == (5, 1)
    lines = interval_audit_markdown({"model": a}, ["paper", "model"])
    assert any(line.startswith("| model | 6 | 2 of 12 (17 %) | 3 of 4 (75 %) | 1 of 5 (20 %) |")
               for line in lines)


def test_an_uncalibrated_method_is_marked_and_empty_counts_have_no_fraction():
    a = interval_audit([row([0.0] * 6, method="bspline", reliable=False, calibrated=False)])
    assert a["bspline"]["calibrated"] is False
    assert a["bspline"]["far_unflagged_fraction"] is None  # no unflagged component
    assert "(not calibrated: every estimate flagged)" in "\n".join(
        interval_audit_markdown(a, ["bspline"]))


def test_smoothed_flags_count_only_where_the_rod_model_holds():
    flagged = {"reliable": False, "flags": "smoothed points: the rod model leaves ..."}
    rows = [row([0.1] * 6, kind="noisy", **flagged) | {"model_holds": False},
            row([0.1] * 6, kind="exact", **flagged) | {"model_holds": True},
            row([0.1] * 6, kind="noisy")]  # no key: an estimate of the truth's own model
    a = interval_audit(rows)["model"]
    assert (a["independent"], a["smoothed_flagged"]) == (2, 1)


def test_the_model_holds_only_for_the_truths_own_rod_model():
    from scenarios.studies._common import _model_holds

    case = {"models": [{"name": "nominal", "young_modulus_scale": 1.0, "self_weight": True,
                        "clamp_angle": 0.0, "clamp_offset": 0.0},
                       {"name": "E +5 %", "young_modulus_scale": 1.05, "self_weight": True},
                       {"name": "uniform mean EI", "uniform": True}]}
    assert _model_holds(case, {}, "nominal")
    assert not _model_holds(case, {}, "E +5 %") and not _model_holds(case, {}, "uniform mean EI")
    assert not _model_holds(case, {"imperfections": {"mid_force": [0, 0.1, 0]}}, "nominal")
    assert _model_holds({}, {}, None)  # a study without models
