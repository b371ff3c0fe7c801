"""A case of any kind, and the shared work to do before a sweep.

The static studies' cases are `scenarios._measure`'s, the moving rods' are
`scenarios._measure_dynamic`'s.

`measure_case`, `prepare_items` and `prepare` are what the runner and the command line call;
a case of a kind of `scenarios._scenario.DYNAMIC_KINDS` goes to the moving rods' module (its
load's motion simulated once, in `prepare`), every other to the static one.
"""

from __future__ import annotations

from scenarios import _measure
from scenarios._measure import DEFAULT_CACHE
from scenarios._measure_dynamic import measure_dynamic_case, motion_key, simulate_motion
from scenarios._runner import InfrastructureError
from scenarios._scenario import DYNAMIC_KINDS


def measure_case(case: dict, cache_dir=DEFAULT_CACHE) -> dict:
    """Run one case (`scenarios._measure.measure_case` or `measure_dynamic_case`)."""
    if case["measurement"]["kind"] in DYNAMIC_KINDS:
        return measure_dynamic_case(case, cache_dir)
    return _measure.measure_case(case, cache_dir)


def prepare_items(cases: list[dict]) -> list[dict]:
    """The work to do before the cases: one item per shape, motion, rig and calibration.

    The static cases' items (`scenarios._measure.prepare_items`) and one per motion and per
    rig and calibration of the moving rods' cases, the longest first (`_longest_first`).
    """
    items = _measure.prepare_items([c for c in cases
                                    if c["measurement"]["kind"] not in DYNAMIC_KINDS])
    seen = {"rig" + _measure._calibration_key(i["case"]["measurement"]) for i in items
            if i["what"] == "calibration"}
    for case in cases:
        if case["measurement"]["kind"] not in DYNAMIC_KINDS:
            continue
        key = "motion" + motion_key(case)
        if key not in seen:
            seen.add(key)
            items.append({"what": "motion", "case": case})
        if "rig" in case["measurement"]:  # the tracker's frames are rendered and calibrated
            rkey = "rig" + _measure._calibration_key(case["measurement"])
            if rkey not in seen:
                seen.add(rkey)
                items.append({"what": "calibration", "case": case})
    return sorted(items, key=_longest_first)


def _longest_first(item: dict) -> tuple:
    """The sort key of a preparation item: the longest first.

    The calibrations by their pixels (the board renders), the motions, then the shapes, so
    that the workers finish the preparation together.
    """
    if item["what"] == "calibration":
        try:
            rig = _measure.stereo_rig(item["case"]["measurement"])
        except InfrastructureError:  # met again, and reported, by its preparation
            return (0, 0)
        return (0, -sum(w * h for w, h in (cam.image_size for cam in rig.cameras)))
    return (1 if item["what"] == "motion" else 2, 0)


def prepare(item: dict, cache_dir=DEFAULT_CACHE) -> None:
    """Simulate one motion into the cache, or `scenarios._measure.prepare` the item."""
    if item["what"] == "motion":
        simulate_motion(item["case"], cache_dir)
    else:
        _measure.prepare(item, cache_dir)
