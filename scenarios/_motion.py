"""A load's motion in a scenario file: a ``[load.motion]`` table and its `sim.TipLoad`.

A load of the moving-rods study carries, beside its static part (the load's ``force`` and
``moment``, the offset about which it moves), a ``motion`` table::

    [load.motion]
    kind = "sine"                  # or "ramp"
    frequency_ratio = 0.3          # sine: f / f1, f1 the unloaded rod's first bending
                                   #   frequency (Euler-Bernoulli, `sim.bending_frequencies`;
                                   #   a rod of sections: its own, stepped)
    force = [0.0, 0.0, 0.01]       # amplitude of the tip force [N], world frame
    moment = [0.0, 0.0, 0.0]       # amplitude of the tip moment [N m]
    damping_ratio = 0.1            # zeta of the first mode (`sim.Damping`)
    settle = 0.5                   # sine: time before the observed window [s]
    window = 0.25                  # the observed window's length [s]
    start = 0.05                   # ramp: its start [s] (the window starts there)
    duration = 0.1                 # ramp: its duration [s]

The sine's phase puts its maximum at the window's centre (the load's largest acceleration
there); the rod starts at rest at t = 0 in the static equilibrium of the load at that time.
"""

from __future__ import annotations

import math

MOTION_KINDS = ("sine", "ramp")
_MOTION_KEYS = {"kind", "frequency_ratio", "force", "moment", "damping_ratio", "settle",
                "window", "start", "duration"}
_DEFAULTS = {"moment": [0.0, 0.0, 0.0], "damping_ratio": 0.1, "settle": 0.5, "window": 0.25,
             "start": 0.05, "duration": 0.1}


def motion_table(path, where: str, table, fail, number, vector) -> dict:
    """Validate a ``[load.motion]`` table (the `scenarios._scenario` checkers passed in).

    Returns
    -------
    dict
        Every key of the table with its default filled in (``frequency_ratio`` only for a
        sine; ``start`` and ``duration`` only for a ramp).
    """
    if not isinstance(table, dict):
        raise fail(path, where, "a table", table)
    extra = sorted(set(table) - _MOTION_KEYS)
    if extra:
        raise fail(path, where, f"some of the keys {sorted(_MOTION_KEYS)}", extra)
    kind = table.get("kind")
    if kind not in MOTION_KINDS:
        raise fail(path, f"{where}.kind", f"one of {list(MOTION_KINDS)}", kind)
    if "force" not in table:
        raise fail(path, f"{where}.force", "the amplitude of the tip force, 3 numbers [N]",
                   None)
    out = {"kind": kind, "force": list(vector(path, f"{where}.force", table["force"])),
           "moment": list(vector(path, f"{where}.moment",
                                 table.get("moment", _DEFAULTS["moment"])))}
    ratio = table.get("damping_ratio", _DEFAULTS["damping_ratio"])
    out["damping_ratio"] = number(path, f"{where}.damping_ratio", ratio, minimum=0.0)
    if out["damping_ratio"] >= 1.0:
        raise fail(path, f"{where}.damping_ratio", "a damping ratio in [0, 1)", ratio)
    out["window"] = number(path, f"{where}.window", table.get("window", _DEFAULTS["window"]),
                           positive=True)
    if kind == "sine":
        if "frequency_ratio" not in table:
            raise fail(path, f"{where}.frequency_ratio", "f / f1 of the sine, a number > 0",
                       None)
        out["frequency_ratio"] = number(path, f"{where}.frequency_ratio",
                                        table["frequency_ratio"], positive=True)
        out["settle"] = number(path, f"{where}.settle", table.get("settle", _DEFAULTS["settle"]),
                               minimum=0.0)
    else:
        out["start"] = number(path, f"{where}.start", table.get("start", _DEFAULTS["start"]),
                              minimum=0.0)
        out["duration"] = number(path, f"{where}.duration",
                                 table.get("duration", _DEFAULTS["duration"]), positive=True)
    return out


def first_frequency(rod_values: dict) -> float:
    """f1 [Hz]: the unloaded rod's first bending frequency (Euler-Bernoulli, clamped-free).

    `rod_values` are a rod file's keys (uniform, or ``section`` tables: the stepped rod's
    frequency equation, `sim.bending_frequencies`).
    """
    import sim
    from rodload import rod_from_dict

    return float(sim.bending_frequencies(rod_from_dict(rod_values), 1)[0])


def window_start(motion: dict) -> float:
    """The observed window's first time [s]: after the settling (sine), the ramp's start."""
    return motion["settle"] if motion["kind"] == "sine" else motion["start"]


def tip_load(load: dict, f1: float):
    """The `sim.TipLoad` of a load with a ``motion`` table (offset: the load's wrench).

    Parameters
    ----------
    load : dict
        A scenario's load (``force``, ``moment``, ``motion``).
    f1 : float
        The first bending frequency the ratio refers to [Hz].
    """
    import sim

    motion = load["motion"]
    common = {"force": motion["force"], "moment": motion["moment"],
              "offset_force": load["force"], "offset_moment": load["moment"]}
    if motion["kind"] == "ramp":
        return sim.TipLoad("ramp", start=motion["start"], duration=motion["duration"], **common)
    f = motion["frequency_ratio"] * f1
    centre = window_start(motion) + motion["window"] / 2
    phase = math.remainder(math.pi / 2 - 2 * math.pi * f * centre, 2 * math.pi)
    return sim.TipLoad("sine", frequency=f, phase=phase, **common)
