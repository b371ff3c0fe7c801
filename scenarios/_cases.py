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
from scenarios._scenario import DYNAMIC_KINDS


def measure_case(case: dict, cache_dir=DEFAULT_CACHE) -> dict:
    """Run one case (`scenarios._measure.measure_case` or `measure_dynamic_case`)."""
    if case["measurement"]["kind"] in DYNAMIC_KINDS:
        return measure_dynamic_case(case, cache_dir)
    return _measure.measure_case(case, cache_dir)


def prepare_items(cases: list[dict]) -> list[dict]:
    """The work to do before the cases: one item per shape, motion, rig and calibration.

    The static cases' items (`scenarios._measure.prepare_items`), then one per motion and
    per rig and calibration of the moving rods' cases.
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
    return items


def prepare(item: dict, cache_dir=DEFAULT_CACHE) -> None:
    """Simulate one motion into the cache, or `scenarios._measure.prepare` the item."""
    if item["what"] == "motion":
        simulate_motion(item["case"], cache_dir)
    else:
        _measure.prepare(item, cache_dir)
