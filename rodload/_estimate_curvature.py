"""The curvature methods' vectorised pass: frames, moments and the solved system of a batch.

"kirchhoff" and "paper" on the robust frames (`rodload._frames`), section by section on a rod
of sections; "bspline" on the smoothing B-spline's frames (`rodload._bspline`); and the
finite-difference Jacobian of the wrench through them.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import numpy.typing as npt

from rodload._bspline import SPLINE_DEGREE, _smoothing_fit, frames_from_bspline
from rodload._estimate_checks import _check_inputs, _Checked, _checked, _literal
from rodload._frames import _ONE, _ZERO, _RawFrames, _robust_frames, add_reduce
from rodload._rod import Rod
from rodload._selfweight import _selfweight_cf, _selfweight_mass_cf
from rodload._wrench import _kirchhoff_system_cf, _paper_system_cf, _solve_augmented

CHUNK = 256  # shapes per vectorised pass (the temporaries stay within the cache)


def wrench_jacobian(points: npt.ArrayLike, rod: Rod, gravity: npt.ArrayLike = (0, 0, -9.81),
                    method: str = "kirchhoff", window: int | None = None, *,
                    frames: str | None = None,
                    literal_frames: bool | None = None, step: float | None = None,
                    s_start: float = 0.0
                    ) -> np.ndarray:
    """Derivative of the estimated tip wrench with respect to the measured points.

    Forward differences through the vectorised estimator: the shape and the 3 n shapes with
    one coordinate moved by `step` go through one batched estimate.

    Parameters
    ----------
    points : array_like, shape (n_points, 3)
        Centreline, clamp to tip [m].
    rod, gravity, method, window, frames
        As in `estimate_tip_wrench`. For "bspline" the derivative also follows the choice of
        the smoothing weight by generalised cross-validation (`TipWrench.covariance` uses a
        bootstrap instead).
    literal_frames : bool, optional
        Overrides `frames` (internal use: the flag the estimate ran with).
    step : float, optional
        Finite-difference step [m]; default 1e-7 of the rod length (on the paper's rods the
        derivative agrees with central differences of ten times the step to about 1e-6
        relative: the truncation error, of order step / point spacing).
    s_start : float
        The rod's arc length at the first point [m] (a rod of sections: where the points sit
        on it); default 0, the clamp.

    Returns
    -------
    ndarray, shape (6, n_points, 3)
        d(fx, fy, fz, mx, my, mz) / d(point i, coordinate j) [N/m, N m/m].
    """
    p = np.asarray(points, dtype=float)
    if p.ndim != 2:
        raise ValueError(f"points: expected an array of shape (n_points, 3), got shape {p.shape}")
    _, g, k = _check_inputs(p, rod, gravity, method, window, 0.0)
    literal = _literal(method, frames) if literal_frames is None else literal_frames
    h = 1e-7 * rod.length if step is None else float(step)
    n = len(p)
    # forward differences: the shape itself, then the 3 n shapes with one coordinate moved
    moves = np.zeros((3 * n + 1, 3 * n))
    moves[1:] = h * np.eye(3 * n)
    P = (p + moves.reshape(-1, n, 3)).transpose(2, 0, 1).copy()
    wrenches = np.empty((3 * n + 1, 6))
    for start in range(0, 3 * n + 1, CHUNK):
        c = _checked(P[:, start:start + CHUNK])
        wrenches[start:start + CHUNK] = _solve_chunk(c, rod, g, method, k, literal,
                                                     s_start=s_start)[1].wrench
    return ((wrenches[1:] - wrenches[0]) / h).T.reshape(6, n, 3)


def _deflection_ratio(c: _Checked, length: float) -> np.ndarray:
    """Largest distance from the base-tip chord over the length, shape (B,)."""
    chord = c.rel[..., -1]  # (3, B)
    norm2 = add_reduce(chord * chord, axis=0)
    unit = chord / np.sqrt(np.where(norm2 > _ZERO, norm2, _ONE))  # a tip on the base: |rel|
    along = add_reduce(c.rel * unit[..., None], axis=0)
    off2 = (c.rel2 - along * along).max(axis=-1)  # Pythagoras: |rel|^2 - (rel . unit)^2
    return np.sqrt(np.maximum(off2, _ZERO)) / length


def _solve_chunk(c, rod, g, method, k, literal_frames, spline_noise=None, s_start=0.0):
    """The frames, moments and solved system of checked shapes (component-first inside).

    `spline_noise` (None or one sigma a shape, (B,) [m]) is the noise the B-spline's
    smoothing is chosen for (`frames_from_bspline`: the unbiased risk estimate); None chooses
    it by generalised cross-validation. `s_start` (scalar or (B,) [m]) is the rod's arc length
    at the first point: on a rod of sections the points' material arc length is s_start plus
    their own (`_section_terms`).

    Returns (deflection ratios (B,), WrenchSolution of the batch, curvature (B, m),
    torsion (B, m), internal moments (3, B, m), used point indices (m,)).
    """
    P = c.P
    ratio = _deflection_ratio(c, rod.length)
    if method == "bspline":
        if rod.uniform or len(rod.sections) == 1:
            frames = _bspline_frames(P.transpose(1, 2, 0), spline_noise)
        else:
            frames = _sectioned_bspline_frames(P.transpose(1, 2, 0), c.ds, spline_noise, rod,
                                               s_start)
        s, used = frames.s, frames.used
        t, nrm, b = (a.transpose(2, 0, 1) for a in (frames.tangent, frames.normal,
                                                    frames.binormal))
        kappa, tau = frames.curvature, frames.torsion
    else:
        if rod.uniform or len(rod.sections) == 1:
            raw = _robust_frames(P, k, bias_correction=not literal_frames, ds=c.ds,
                                 bending_vector=_bending_vector(rod, P.shape[-1], k))
        else:
            raw = _sectioned_frames(P, c.ds, k, not literal_frames, rod, s_start)
        s, used, t, nrm, b = raw.s, raw.used, raw.tangent, raw.normal, raw.binormal
        kappa, tau = raw.curvature, raw.torsion
    first, last = int(used[0]), int(used[-1]) + 1
    pu = P[..., first:last] if last - first == len(used) else P[..., used]
    if rod.uniform:
        q = (rod.mass_per_length * g).reshape(3, 1, 1)
        w = _selfweight_cf(P, s, q)[..., first:last]
        ei, gj = rod.bending_stiffness, rod.torsional_stiffness
    else:
        ei, gj, w = _section_terms(rod, g, P, s, used, s_start)
    bend = ei * kappa
    if method == "kirchhoff":
        moments = bend * b
        Ay = _kirchhoff_system_cf(pu, P[..., -1], nrm, b, bend, w)
    else:
        moments = bend * b + (gj * tau) * t  # Eq. (11)
        Ay = _paper_system_cf(pu, P[..., -1], moments, w)
    return ratio, _solve_augmented(Ay, rod.length), kappa, tau, moments, used


def _material_s(rod, s, s_start):
    """The points' material arc length s_start + s (their chords' sum), clipped to [0, L]."""
    start = np.broadcast_to(np.asarray(s_start, dtype=float), s.shape[:-1])
    return np.clip(start[..., None] + s, 0.0, rod.length)


def _bending_vector(rod, n_points, k):
    """Whether the bias correction on a curve of `n_points` takes the bending vector's rates.

    On a rod whose EI changes (sections, taper) the rates come from the bending vector kappa b
    (`_bending_vector_rates` in rodload/_frames.py) on a curve of at least 4 k + 2 points
    (its second divided differences over +-k frames fit at two frames or more), else from
    kappa and tau (exact on a helix). Over random stepped rods (docs/estimator.md) the
    bending vector takes a third to a half off the mean force error; on curves of fewer points
    its differences, repeated beyond one frame, raise the largest errors.
    """
    return not rod.uniform and n_points >= 4 * k + 2


def _sectioned_frames(P, ds, k, bias_correction, rod, s_start):
    """`_robust_frames` section by section on a rod of sections.

    The curvature jumps at a section boundary (EI kappa is continuous, kappa is not), so a
    window of points that holds a boundary fits a blend of the two sections' curvatures, and
    the bias correction's divided differences of kappa spread the jump further. Each section's
    points (by their material arc length s_start + s, that of the batch's first shape) are
    taken as a curve of their own: its windows and corrections never cross a boundary, and its
    first and last k points get no frame, like a whole rod's ends. A section of fewer than
    2 k + 2 points contributes none (the torsion is a rate between neighbouring frames: one
    frame has none).

    Returns a `_RawFrames` with `s` the chords' sum over all points and `used` the points
    with a frame (indices into all points).
    """
    s, sections = _section_points(rod, ds, s_start)
    parts = []
    for idx in sections:
        if len(idx) < 2 * k + 2:
            continue
        raw = _robust_frames(P[..., idx[0]:idx[-1] + 1], k, bias_correction=bias_correction,
                             ds=ds[..., idx[0]:idx[-1]],
                             bending_vector=_bending_vector(rod, len(idx), k))
        parts.append((idx[0] + raw.used, raw))
    if not parts:
        raise ValueError(f"points: no section of the rod holds the {2 * k + 2} points of two "
                         f"windows (window {k}); give more points or a smaller window")
    used = np.concatenate([u for u, _ in parts])
    join = {name: np.concatenate([getattr(r, name) for _, r in parts], axis=-1)
            for name in ("tangent", "normal", "binormal", "curvature", "torsion")}
    return _RawFrames(s=s, used=used, **join)


def _section_points(rod, ds, s_start):
    """The points' chords' sum s (B, n) [m] and each section's point indices (a list).

    A point belongs to the section that holds its material arc length s_start + s (that of
    the batch's first shape).
    """
    s = np.zeros(ds.shape[:-1] + (ds.shape[-1] + 1,))
    np.cumsum(ds, axis=-1, out=s[..., 1:])
    index = rod.section_index(_material_s(rod, s, s_start)[(0,) * (s.ndim - 1)])
    return s, [np.flatnonzero(index == j) for j in range(len(rod.sections))]


def _sectioned_bspline_frames(points, ds, noise, rod, s_start):
    """`frames_from_bspline` section by section on a rod of sections (points (B, n, 3)).

    A smoothing spline through a step would smooth the jump of the curvature (EI kappa is
    continuous, kappa is not) over the neighbouring points, where no single EI turns it into
    the moment; so each section's points are fitted as a curve of their own (each its own
    smoothing weight), as `_sectioned_frames` does for the robust frames. A section of fewer
    than `SPLINE_DEGREE` + 2 points contributes none.

    Returns a `Frames` with `s` the chords' sum over all points (B, n) and `used` the points
    with a frame (indices into all points).
    """
    s, sections = _section_points(rod, ds, s_start)
    parts = [(idx, _bspline_frames(points[:, idx[0]:idx[-1] + 1], noise))
             for idx in sections if len(idx) >= SPLINE_DEGREE + 2]
    if not parts:
        raise ValueError(f"points: no section of the rod holds the {SPLINE_DEGREE + 2} points "
                         f"of a B-spline fit; give more points")
    join = {name: np.concatenate([getattr(f, name) for _, f in parts], axis=-2)
            for name in ("tangent", "normal", "binormal")}
    join |= {name: np.concatenate([getattr(f, name) for _, f in parts], axis=-1)
             for name in ("curvature", "torsion")}
    return dataclasses.replace(parts[0][1], s=s, used=np.concatenate([i for i, _ in parts]),
                               **join)


def spline_fit(points, noise, rod, s_start):
    """The smoothing spline at the points (n, 3) [m], as the "bspline" method fits it.

    `_smoothing_fit` of the whole shape; on a rod of sections, of each section's points
    (`_sectioned_bspline_frames`), a section too short to fit keeping its points.
    """
    if rod.uniform or len(rod.sections) == 1:
        return _smoothing_fit(points, noise)[0][0]
    seg = np.diff(points, axis=0)
    _, sections = _section_points(rod, np.sqrt(np.sum(seg * seg, axis=1)), s_start)
    fit = np.array(points, dtype=float)
    for idx in sections:
        if len(idx) >= SPLINE_DEGREE + 2:
            fit[idx[0]:idx[-1] + 1] = _smoothing_fit(points[idx[0]:idx[-1] + 1], noise)[0][0]
    return fit


def _section_terms(rod, g, P, s, used, s_start):
    """EI and GJ at the used points and the weight's moments w on a rod of sections.

    The points' material arc length is s_start + s (their chords' sum); EI(s), GJ(s) at each
    used point; w(s) of paper Eq. (4) with each chord's mass M(s_{i+1}) - M(s_i) exact
    (`Rod.mass_from_clamp`), at its chord's midpoint.

    Returns EI (B, m), GJ (B, m), w (3, B, m).
    """
    sm = _material_s(rod, s, s_start)
    su = sm[..., used]
    ei, gj = rod.bending_stiffness_at(su), rod.torsional_stiffness_at(su)
    mass = np.diff(rod.mass_from_clamp(sm), axis=-1)  # (B, n - 1) [kg]
    w = _selfweight_mass_cf(P, mass, g)[..., used]
    return ei, gj, w


def _bspline_frames(points: np.ndarray, noise: np.ndarray | None):
    """`frames_from_bspline` of shapes (B, n, 3), each smoothed for its own noise (B,) or None.

    The smoother takes one noise level a call: the shapes are grouped by theirs.
    """
    if noise is None:
        return frames_from_bspline(points)
    levels, group = np.unique(noise, return_inverse=True)
    if len(levels) == 1:
        return frames_from_bspline(points, float(levels[0]))
    parts = [frames_from_bspline(points[group == i], float(v)) for i, v in enumerate(levels)]
    whole = {}
    for name in ("s", "tangent", "normal", "binormal", "curvature", "torsion"):
        a = np.empty((len(points),) + getattr(parts[0], name).shape[1:])
        for i, part in enumerate(parts):
            a[group == i] = getattr(part, name)
        whole[name] = a
    return dataclasses.replace(parts[0], **whole)
