"""Random laboratory cases for the rig-robustness study: draw, reconstruct, score.

A case is drawn from one seed (`draw_case`): a rod (the paper's simulated 260 mm rod or a
stiffer 190 mm one), a tip wrench of a kind (C, J, S, hook, 3D) solved by the Kirchhoff
solver, a random rig around that shape (`sim.random_rig`: 2 to 4 cameras, vergence 20 to
120 degrees, 1000 to 4000 px, the rod 2 to 15 px wide, from every side, mild distortion,
the clamp end near an image's border in some views; a share aimed at a stretch in an
epipolar plane or seen end-on), grey images with a laboratory's effects (uneven lighting,
a backdrop gradient and texture, a stronger specular highlight, the clamp's mount in view)
or binary silhouettes, and what is known of the clamp (its pose, its position only, or
nothing). `measure_case` reconstructs it by the curve method through the rig's true cameras
and scores it (`outcome`) against the truth:

- *ok*: complete, reliable, and the point RMS within 0.25 px at the rod in the coarsest
  view times the depth factor (max(1, 1 / sin(vergence)) for two cameras, 1 for more) and
  the largest error within 3 px times it;
- *true alarm*: flagged, incomplete or refused, and in fact off (or no result at all);
- *false alarm* / *false incomplete*: flagged / incomplete but within those bounds;
- *silent wrong*: complete and reliable but off.

The features the outcome is tabulated by (`features`): grey or silhouette, the clamp's
information, the rod's width, the camera count, and from the truth the arc length of the rod
in an epipolar plane of every pair of cameras (its tangent within 10 degrees of it), seen
end-on by a camera (within 20 degrees of the line of sight), and whether the rod crosses
itself in a view.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass

import numpy as np

from rodload import Rod

RODS = {
    "paper": Rod(length=0.26, radius=0.0005, young_modulus=81e9, shear_modulus=32e9,
                 density=2000.0),
    "stiff": Rod(length=0.19, radius=0.00075, young_modulus=200e9, shear_modulus=77e9,
                 density=7850.0),
}
SHAPES = ("C", "J", "S", "hook", "3D")
CLAMPS = ("pose", "position", "none")
OK_PX = 0.25  # [px at the rod, coarsest view] times the depth factor
OFF_MAX_PX = 3.0  # [px] largest error beyond which a result is off, times the depth factor
EPIPOLAR_DEG = 10.0
END_ON_DEG = 20.0


@dataclass(frozen=True)
class RigCase:
    """One drawn case: the truth, the rig, the images' kind and the clamp known."""

    seed: int
    rod_name: str
    shape: str
    force: tuple
    moment: tuple
    s: np.ndarray
    points: np.ndarray
    rig: object
    draw: object
    silhouette: bool
    options: object
    clamp: str


def _wrench(rod: Rod, shape: str, rng: np.random.Generator):
    """A tip force [N] and moment [N m] of the kind `shape`, scaled to the rod."""
    ei = rod.young_modulus * math.pi * rod.radius**4 / 4
    L = rod.length
    turn = rng.uniform(0.6, 2.2)  # the tip's turn [rad] a moment alone would give
    side = _unit_perp_x(rng)
    if shape == "C":
        return np.zeros(3), ei * turn / L * np.cross([1, 0, 0], side)
    if shape == "J":
        return ei * turn * 2 / L**2 * side, np.zeros(3)
    if shape == "S":
        f = ei * turn * 3 / L**2 * side
        return f, -0.5 * L * np.cross([1, 0, 0], f) * rng.uniform(0.8, 1.2)
    if shape == "hook":
        # a strong tip moment whose bending near the clamp a force undoes: the tip curls
        m = ei * rng.uniform(2.5, 5.0) / L * np.cross([1, 0, 0], side)
        f = -np.cross([1, 0, 0], m) / L * rng.uniform(0.6, 1.0)
        return f, m
    f = ei * rng.uniform(0.5, 2.0) / L**2 * rng.standard_normal(3)
    m = ei * rng.uniform(0.5, 2.0) / L * rng.standard_normal(3)
    return f, m


def _unit_perp_x(rng: np.random.Generator) -> np.ndarray:
    a = rng.uniform(0, 2 * math.pi)
    return np.array([0.0, math.cos(a), math.sin(a)])


def draw_case(seed: int, *, silhouette: bool | None = None, clamp: str | None = None,
              aim: str | None = None, max_size: int = 4000) -> RigCase:
    """The case of `seed` (every choice from `numpy.random.default_rng([seed, 18])`).

    `silhouette`, `clamp` and `aim` fix those choices (None: half silhouettes, a third
    each of the clamp's pose, position, nothing; 20 % of rigs aimed at an epipolar
    stretch, 15 % at an end-on one); `max_size` bounds the images' width [px].
    """
    import sim

    rng = np.random.default_rng([seed, 18])
    rod_name = "paper" if rng.random() < 0.6 else "stiff"
    rod = RODS[rod_name]
    shape = str(rng.choice(SHAPES))
    for attempt in range(6):
        force, moment = _wrench(rod, shape, rng)
        scale = 0.7**attempt
        try:
            eq = sim.solve_rod(rod, force * scale, moment * scale, solver="kirchhoff",
                               elements=96)
        except sim.SolverDidNotConverge:
            continue
        force, moment = force * scale, moment * scale
        break
    else:
        raise ValueError(f"seed {seed}: no shape solved")
    s, points = np.asarray(eq.knot_s), np.asarray(eq.knot_positions)
    u = rng.random()
    aim = aim or ("epipolar" if u < 0.2 else "end-on" if u < 0.35 else "random")
    rig, draw = sim.random_rig(points, rod.radius, int(rng.integers(2**31)), aim=aim,
                               max_size=max_size)
    silhouette = bool(rng.random() < 0.5) if silhouette is None else silhouette
    show_clamp = bool(rng.random() < 0.25)
    if silhouette:
        options = sim.RenderOptions(silhouette=True, clamp=show_clamp)
    else:
        options = sim.RenderOptions(
            blur_sigma=float(rng.uniform(0.4, 1.3)), read_noise=float(rng.uniform(3, 12)),
            background=float(rng.uniform(0.06, 0.3)),
            background_gradient=(float(rng.uniform(-0.12, 0.12)),
                                 float(rng.uniform(-0.12, 0.12))),
            background_texture=float(rng.uniform(0, 0.02)),
            texture_seed=int(rng.integers(1000)), rod_albedo=float(rng.uniform(0.55, 0.9)),
            specular=float(rng.uniform(0.05, 0.4)), clamp=show_clamp)
    clamp = clamp or str(rng.choice(CLAMPS))
    return RigCase(seed=seed, rod_name=rod_name, shape=shape, force=tuple(force.tolist()),
                   moment=tuple(moment.tolist()), s=s, points=points, rig=rig, draw=draw,
                   silhouette=silhouette, options=options, clamp=clamp)


def _angle_to_plane(t: np.ndarray, normal: np.ndarray) -> np.ndarray:
    return np.degrees(np.arcsin(np.clip(np.abs(np.einsum("ij,ij->i", t, normal)), 0, 1)))


def _crosses(uv: np.ndarray, gap: int) -> bool:
    """Whether the polyline `uv` (n, 2) crosses itself (segments `gap` or more apart)."""
    a, b = uv[:-1], uv[1:]
    n = len(a)
    for i in range(n - gap):
        p, r = a[i], b[i] - a[i]
        q, sv = a[i + gap:], b[i + gap:] - a[i + gap:]
        den = r[0] * sv[:, 1] - r[1] * sv[:, 0]
        qp = q - p
        with np.errstate(divide="ignore", invalid="ignore"):
            tt = (qp[:, 0] * sv[:, 1] - qp[:, 1] * sv[:, 0]) / den
            uu = (qp[:, 0] * r[1] - qp[:, 1] * r[0]) / den
        if np.any((den != 0) & (tt >= 0) & (tt <= 1) & (uu >= 0) & (uu <= 1)):
            return True
    return False


def features(case: RigCase) -> dict:
    """The case's features from the truth: see the module's docstring."""
    pts, s = case.points, case.s
    mid = 0.5 * (pts[1:] + pts[:-1])
    t = np.diff(pts, axis=0)
    ds = np.linalg.norm(t, axis=1)
    t = t / ds[:, None]
    cams = case.rig.cameras
    epi = np.ones(len(t), dtype=bool)
    for a, b in itertools.combinations(cams, 2):
        normal = np.cross(mid - a.center, b.center - a.center)
        normal /= np.linalg.norm(normal, axis=1)[:, None]
        epi &= _angle_to_plane(t, normal) < EPIPOLAR_DEG
    end_on = np.zeros(len(t), dtype=bool)
    for cam in cams:
        sight = mid - cam.center
        sight /= np.linalg.norm(sight, axis=1)[:, None]
        end_on |= np.degrees(np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", t, sight)),
                                               0, 1))) < END_ON_DEG
    gap = max(2, int(round(0.01 / (s[1] - s[0]))))
    cross = any(_crosses(cam.project(pts), gap) for cam in cams)
    verg = case.draw.vergence
    depth = max(1.0, 1.0 / math.sin(verg)) if len(cams) == 2 else 1.0
    centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    mpp = max(cam.to_camera(centre[None])[0, 2] / cam.K[0, 0] for cam in cams)
    return {"cameras": len(cams), "vergence_deg": math.degrees(verg),
            "width_px": min(case.draw.width_px), "size_px": min(c.width for c in cams),
            "silhouette": case.silhouette, "clamp": case.clamp, "aim": case.draw.aim,
            "shape": case.shape, "rod": case.rod_name, "clamp_shown": case.options.clamp,
            "border": any(case.draw.border),
            "epipolar_mm": float(1e3 * ds[epi].sum()), "end_on_mm": float(1e3 * ds[end_on].sum()),
            "crossing": bool(cross), "depth_factor": depth, "metres_per_px": float(mpp)}


def outcome(result: dict, feats: dict) -> str:
    """The case's outcome (module docstring) from its reconstruction's `result` row."""
    if result.get("refused") is not None or result.get("rms_px") is None:
        return "true alarm" if feats["width_px"] < 2.0 else "false incomplete"
    off = (result["rms_px"] > OK_PX * feats["depth_factor"]
           or result["max_px"] > OFF_MAX_PX * feats["depth_factor"])
    if not result["complete"]:
        return "true alarm" if off else "false incomplete"
    if not result["reliable"]:
        return "true alarm" if off else "false alarm"
    return "silent wrong" if off else "ok"


def images_of(case: RigCase, seed: int | None = None) -> list:
    """The case's rendered images, one per camera."""
    import sim

    return sim.render_views(case.rig, case.points, RODS[case.rod_name].radius, case.options,
                            seed=case.seed if seed is None else seed)


def measure_case(case: RigCase) -> dict:
    """Reconstruct the case by the curve method (the true cameras) and score it.

    Returns a row: the features, the outcome, the point RMS and largest error [px at the
    rod, coarsest view], the largest error over the reported std, complete, reliable, the
    messages (missing, flags, or the refusal), the time [s]; where the clamp pose is given,
    ``image_fit``, the image fit's row (`image_fit_row`).
    """
    import rodload
    from rodload.vision import reconstruct

    feats = features(case)
    rod = RODS[case.rod_name]
    start = time.perf_counter()
    images = images_of(case)
    render_time = time.perf_counter() - start
    kw = {}
    if case.clamp in ("pose", "position"):
        kw["clamp_position"] = (0.0, 0.0, 0.0)
    if case.clamp == "pose":
        kw["clamp_direction"] = (1.0, 0.0, 0.0)
    row = {"seed": case.seed, **feats, "refused": None, "rms_px": None, "max_px": None}
    start = time.perf_counter()
    try:
        rec = reconstruct(images, case.rig.camera_set(), "curve", length=rod.length, **kw)
    except rodload.PartialShapeError as exc:
        row.update(complete=False, reliable=False, missing=[str(exc)], flags=[])
    except ValueError as exc:
        row.update(refused=str(exc), complete=False, reliable=False, missing=[], flags=[])
    else:
        truth = np.column_stack([np.interp(rec.s, case.s, case.points[:, a])
                                 for a in range(3)])
        err = np.linalg.norm(rec.points - truth, axis=1)
        mpp = feats["metres_per_px"]
        std = np.asarray(rec.std) * math.sqrt(3) if rec.std is not None else None
        row.update(rms_px=float(np.sqrt(np.mean(err**2)) / mpp), max_px=float(err.max() / mpp),
                   worst_s_mm=float(1e3 * rec.s[int(np.argmax(err))]),
                   z_max=float(np.max(err / np.maximum(std, 1e-12))) if std is not None
                   else None,
                   complete=bool(rec.complete), reliable=bool(rec.reliable),
                   missing=list(rec.missing), flags=list(rec.flags))
    row["time"] = time.perf_counter() - start
    row["render_time"] = render_time
    row["outcome"] = outcome(row, feats)
    if case.clamp == "pose":
        row["image_fit"] = image_fit_row(case, images)
    return row


OUTCOMES = ("ok", "true alarm", "false alarm", "false incomplete", "silent wrong")
IMAGE_OUTCOMES = ("ok", "true alarm", "false alarm", "no estimate", "silent wrong")
IMAGE_OFF_SIGMAS = 4.0
"""An image-fit wrench component more than this many of its std from the truth is off (a
Gaussian component lands there once in 16,000)."""


def image_fit_row(case: RigCase, images: list) -> dict:
    """The image fit (`rodload.vision.estimate_from_images`) of a case, scored.

    The fit is given the rig's true cameras and the clamp's true pose as its prior (the
    defaults' 0.5 mm and 1 degree), so it runs on cases whose clamp pose is known. Outcome
    (`IMAGE_OUTCOMES`): *ok* = an unflagged estimate whose every component lies within
    `IMAGE_OFF_SIGMAS` of its std from the truth; *true alarm* / *false alarm* = flagged
    and off / within; *silent wrong* = unflagged and off; *no estimate* = refused, partial or
    not converged (with the reason).

    Returns
    -------
    dict
        outcome, reason (None with an estimate), force_pct and moment_pct [%] (the moment
        against the larger of |M| and |F| L, the clamp moment's scale), z_max (the largest
        component error over its std), reliable, flags, time [s].
    """
    from types import SimpleNamespace

    from scenarios._measure_images import image_row

    rod = RODS[case.rod_name]
    force, moment = np.asarray(case.force), np.asarray(case.moment)
    moment_ref = max(float(np.linalg.norm(moment)), float(np.linalg.norm(force)) * rod.length)
    views = SimpleNamespace(images=images, cameras=case.rig.camera_set())
    row = image_row(views, rod, (0.0, 0.0, -9.81), (force, moment, moment_ref), None)
    out = {"reason": row.get("reason"), "time": row["time"], "force_pct": None,
           "moment_pct": None, "z_max": None, "reliable": False, "flags": []}
    if not row.get("ok"):
        return {**out, "outcome": "no estimate"}
    err = np.concatenate([row["force"], row["moment"]]) - np.concatenate([force, moment])
    z_max = float(np.max(np.abs(err) / np.maximum(row["std"], 1e-300)))
    off = z_max > IMAGE_OFF_SIGMAS
    reliable = bool(row["reliable"])
    outcome = (("silent wrong" if off else "ok") if reliable
               else ("true alarm" if off else "false alarm"))
    return {**out, "outcome": outcome, "force_pct": row["force_pct"],
            "moment_pct": row["moment_pct"], "z_max": z_max, "reliable": reliable,
            "flags": list(row["flags"])}


def feature_groups(row: dict) -> list[tuple[str, str]]:
    """The (feature, value) groups a case counts in for the table by feature."""
    w = row["width_px"]
    width = "< 2.75 px" if w < 2.75 else "2.75 to 5 px" if w < 5 else ">= 5 px"
    epi = row["epipolar_mm"]
    return [("all", "all"), ("images", "silhouette" if row["silhouette"] else "grey"),
            ("clamp", row["clamp"]),
            ("images x clamp", ("silhouette" if row["silhouette"] else "grey") + ", "
             + row["clamp"]),
            ("rod width", width), ("cameras", str(row["cameras"])),
            ("epipolar stretch", "none" if epi == 0 else "<= 50 mm" if epi <= 50 else "> 50 mm"),
            ("end-on stretch", "> 30 mm" if row["end_on_mm"] > 30 else "<= 30 mm"),
            ("crossing in a view", "yes" if row["crossing"] else "no"),
            ("shape", row["shape"]), ("aim", row["aim"])]


def outcome_table(rows: list[dict], outcomes: tuple = OUTCOMES,
                  outcome_of=lambda row: row["outcome"]) -> list[dict]:
    """Counts of each outcome per feature group, in the features' order.

    `outcome_of(row)` is the row's outcome, one of `outcomes` (the reconstruction's by
    default; the image fit's: ``outcome_of=lambda r: r["image_fit"]["outcome"]``,
    `IMAGE_OUTCOMES`).
    """
    table: dict = {}
    for row in rows:
        for key in feature_groups(row):
            entry = table.setdefault(key, {"feature": key[0], "value": key[1], "cases": 0,
                                           **dict.fromkeys(outcomes, 0)})
            entry["cases"] += 1
            entry[outcome_of(row)] += 1
    order = {k: i for i, k in enumerate(["all", "images", "clamp", "images x clamp",
                                         "rod width", "cameras", "epipolar stretch",
                                         "end-on stretch", "crossing in a view", "shape",
                                         "aim"])}
    return sorted(table.values(), key=lambda e: (order[e["feature"]], e["value"]))


def measure_rig_case(case: dict) -> dict:
    """A study case of kind "rig" (`scenarios._scenario`): the case of its seed, scored.

    The case's seed draws everything (`draw_case`), the images at most its measurement's
    ``max_size`` wide [px]. The result has the study framework's layout: ``truth`` (the
    drawn wrench), ``measurement`` (the row of `measure_case`) and one ``estimates`` row,
    method "reconstruction", carrying the outcome.
    """
    drawn = draw_case(int(case["seed"]), max_size=int(case["measurement"]["max_size"]))
    row = measure_case(drawn)
    rod = RODS[drawn.rod_name]
    force, moment = np.asarray(drawn.force), np.asarray(drawn.moment)
    truth = {"force": force.tolist(), "moment": moment.tolist(),
             "moment_ref": float(np.linalg.norm(moment)) or 1.0, "length": rod.length,
             "deflection_ratio": float(np.max(np.hypot(drawn.points[:, 1], drawn.points[:, 2]))
                                       / rod.length)}
    estimate = {"method": "reconstruction", "window": None, "ok": row["rms_px"] is not None,
                "reason": row["refused"], "outcome": row["outcome"]}
    return {"status": "ok", "reason": None,
            "result": {"truth": truth, "measurement": row, "estimates": [estimate]}}
