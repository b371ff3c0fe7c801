"""The rod as one inextensible 3D curve fitted to its centreline in every view at once.

The curve is parametrised by arc length s in [0, L]: its unit tangent is t(s) = v(s) / |v(s)|,
v a cubic B-spline of 3D coefficients, and its points p(s) = p0 + integral of t from 0 to s
(midpoint rule on `n_nodes` segments). Every such curve has length L exactly, and with the
clamp's pose known it starts at the clamp (p0) along the clamp's direction (v(0)).

The fit (`scipy.optimize.least_squares`, soft-L1 loss) minimises, in pixels,

- every view's residuals of the curve's nodes against its centreline samples
  (`rodload.vision._view_residuals`: data to curve along the samples' normals and beyond
  the ends, curve to data where a node leaves the rod);
- a weak smoothness term (third differences of the tangent coefficients, i.e. of the
  curvature's rate of change) and the gauge |v| = 1 of the coefficients.

Each point's standard deviation comes from the fit's Jacobian (Gauss-Newton covariance
scaled by the residuals): where the views constrain a stretch weakly (it lies in an epipolar
plane of a two-camera rig) the smoothness term holds it and the deviation grows.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import BSpline
from scipy.optimize import least_squares
from scipy.spatial import cKDTree

from rodload.vision._cameras import CameraSet
from rodload.vision._centreline import Centreline2D
from rodload.vision._view_residuals import LOSS_SCALE, ViewResiduals

KNOT_SPACING = 0.012  # [m] between the knots of the tangent spline
NODE_PIXELS = 4.0  # [px] between the curve's nodes in the view of finest scale
COARSE_NODE_PIXELS = 8.0  # [px] the same, in the quick first pass from a distant start
COARSE_STRIDE = 4  # every this many centreline samples in the quick first pass
FIT_STRIDE = 2  # every this many centreline samples in the full fit
FIT_XTOL = 1e-6  # least_squares tolerances of the full fit: a step of 1e-6 in the tangent
FIT_FTOL = 1e-6  # coefficients moves the tip by well under a micrometre
MIN_NODES, MAX_NODES = 64, 600
SMOOTH_ORDER = 3  # differences of this order of the tangent coefficients are penalised
SMOOTH_WEIGHT = 20.0  # [px] per unit third difference of the tangent coefficients
PRIOR_STD = 0.03  # the prior's belief: a third difference's standard deviation (a bend of
#   radius R has about (KNOT_SPACING / R)^3: 0.027 at R = 40 mm)
GAUGE_WEIGHT = 10.0  # [px] per unit of |v| - 1
GROW_STEP_PX = 16.0  # [px] growth step of the starting curve in the view of finest scale
GROW_GRID = (7, 5)  # directions per axis: over the cone, then around the best one
GROW_FINE = np.radians(8.0)  # half-width of the second, finer set of directions
INITIAL_DIRECTIONS = 1600  # directions over the sphere for the rod's direction at a clamp
INITIAL_STEPS = 3  # growth steps along which a direction at the clamp is scored
GROW_END_PX = 4.0  # [px] mean distance from the rod that ends a growth of free length
GROW_MAX_TURN = np.radians(45.0)  # largest turn in one growth step
GROW_FIRST = 9  # candidate directions of least turn whose cost is found first
GROW_MEMORY = 3  # growth steps after which the samples passed are used up
GROW_USED_PX = 3.0  # [px] the distance a used-up sample counts as (a self-crossing)
GROW_TURN_DEG = 10.0  # [deg] a turn in one step that costs as 1 px^2 off the rod
GROW_TURN_COMPLIANT_DEG = 30.0  # [deg] the same, of the second growth (`reconstruct_curve`)
PRIOR_HELD_SHARE = 0.5  # nodes whose position owes more than this to the smoothness prior ...
PRIOR_HELD_FRACTION = 0.2  # ... over more than this fraction of the curve: unreliable
MISFIT_WINDOW = 41  # samples (80 px of rod at FIT_STRIDE 2) the systematic misfit averages
SYSTEMATIC_MISFIT = 5.0  # a view whose averaged residuals exceed this many times the noise's
UNRELIABLE_RMS_PX = 1.0  # [px] a view's reprojection RMS above this: calibration suspect
MISFIT_PX = 1.0  # [px] samples this far from the curve (about 10 times the noise) ...
MISFIT_FRACTION = 0.02  # ... making more than this fraction of a view: unreliable
ASTRAY_FRACTION = 0.03  # curve nodes beyond COVER_PX of the rod in a view: unreliable above
GAP_PX = 6.0  # [px] of the curve in a view with no rod beyond this (plus width): missing
MIN_GAP_FRACTION = 0.02  # uncovered stretches shorter than this fraction of L are ignored
OFF_CURVE_PX = 4.0  # [px] centreline samples farther than this from the curve are off it
MIN_OFF_CURVE_PX = 15.0  # [px] of rod off the curve (in one place) that make it incomplete


@dataclass(frozen=True)
class CurveState:
    """The fitted curve's parameters, for warm-starting the next frame.

    Attributes
    ----------
    coefficients : ndarray, shape (n_coefficients, 3)
        Tangent spline coefficients (world frame).
    p0 : ndarray, shape (3,)
        Start of the curve (the clamp) [m].
    length : float
        Curve length [m].
    """

    coefficients: np.ndarray
    p0: np.ndarray
    length: float


@dataclass(frozen=True)
class CurveReconstruction:
    """The rod's centreline reconstructed from two or more views.

    Attributes
    ----------
    points : ndarray, shape (n_points, 3)
        Centreline in the calibration's world frame [m], clamp to tip, equally spaced in
        arc length.
    s : ndarray, shape (n_points,)
        Arc length of the points from the clamp [m].
    std : ndarray, shape (n_points,) or None
        Standard deviation of each point per coordinate [m] from the fit's Jacobian.
    view_rms : dict of str to float
        Reprojection RMS of each view's centreline samples from the curve [px].
    complete : bool
        True if the curve covers the rod from clamp to tip in every view.
    missing : tuple of str
        What is missing and where, one sentence each (empty when complete).
    reliable : bool
        False if the fit does not fit the images as it should (reprojection RMS above
        UNRELIABLE_RMS_PX: the calibration is inconsistent with them) or did not converge.
    flags : tuple of str
        Why it is not reliable, one sentence each.
    clamp_position, clamp_direction : ndarray, shape (3,)
        Start and start tangent of the curve (given, or found in the images).
    clamp_given : bool
        Whether the clamp's pose was given (else the clamp end was found by the rule of
        `reconstruct_curve`).
    method : str
        "curve" or "epipolar".
    state : CurveState or None
        The fitted parameters (to warm-start the next frame).
    n_samples : dict of str to int
        Centreline samples of each view.
    covariance : ndarray, shape (n_points, 3, n_points, 3) or None
        Covariance of the points' coordinates [m^2] (point i's coordinate a with point j's
        coordinate b, world frame) from the fit's Gauss-Newton covariance: their errors are
        correlated along the rod; `std` is the square root of each point's mean diagonal.
        None for the epipolar method.
    """

    points: np.ndarray
    s: np.ndarray
    std: np.ndarray | None
    view_rms: dict
    complete: bool
    missing: tuple = ()
    reliable: bool = True
    flags: tuple = ()
    clamp_position: np.ndarray | None = None
    clamp_direction: np.ndarray | None = None
    clamp_given: bool = False
    method: str = "curve"
    state: CurveState | None = None
    n_samples: dict = field(default_factory=dict)
    covariance: np.ndarray | None = None

    @property
    def length(self) -> float:
        """Length of the reconstructed curve [m]."""
        return float(self.s[-1] - self.s[0])


class _Model:
    """The inextensible curve: nodes and their derivatives by the parameters."""

    def __init__(self, length: float, n_nodes: int, n_intervals: int, fix_start: bool,
                 fix_direction: bool, fix_length: bool, p0: np.ndarray, d0: np.ndarray):
        self.n_nodes = n_nodes
        k = 3
        knots = np.concatenate([np.zeros(k), np.linspace(0, 1, n_intervals + 1), np.ones(k)])
        self.n_coef = n_intervals + k
        u_mid = (np.arange(n_nodes) + 0.5) / n_nodes
        self.basis = BSpline.design_matrix(u_mid, knots, k).toarray()  # (M, n_coef)
        self.knots = knots
        self.fix_start, self.fix_direction, self.fix_length = fix_start, fix_direction, fix_length
        self.p0, self.d0, self.length = p0, d0, length
        self.first = 1 if fix_direction else 0  # coefficient 0 is v(0) = d0 when fixed
        self.n_par = 3 * (self.n_coef - self.first) + (0 if fix_start else 3) + (
            0 if fix_length else 1)

    def pack(self, state: CurveState) -> np.ndarray:
        parts = [state.coefficients[self.first:].ravel()]
        if not self.fix_start:
            parts.append(state.p0)
        if not self.fix_length:
            parts.append([state.length])
        return np.concatenate(parts)

    def unpack(self, x: np.ndarray) -> CurveState:
        nc = 3 * (self.n_coef - self.first)
        coef = x[:nc].reshape(-1, 3)
        if self.fix_direction:
            coef = np.vstack([self.d0, coef])
        i = nc
        p0 = self.p0
        if not self.fix_start:
            p0 = x[i:i + 3]
            i += 3
        length = self.length if self.fix_length else float(x[i])
        return CurveState(coef, np.asarray(p0, dtype=float), length)

    def nodes(self, x: np.ndarray, jacobian: bool = True):
        """Nodes (M + 1, 3) [m] and d nodes / d x, shape (M + 1, 3, n_par)."""
        st = self.unpack(x)
        v = self.basis @ st.coefficients  # (M, 3)
        norm = np.linalg.norm(v, axis=1)
        t = v / norm[:, None]
        h = st.length / self.n_nodes
        nodes = st.p0 + np.vstack([np.zeros(3), np.cumsum(t, axis=0) * h])
        if not jacobian:
            return nodes, None, st
        # d t / d v = (I - t t^T) / |v|; d v / d coefficient_k = basis[:, k]
        proj = (np.eye(3)[None] - t[:, :, None] * t[:, None, :]) / norm[:, None, None]
        b = self.basis[:, self.first:]  # (M, n_free)
        dt = proj[:, :, :, None] * b[:, None, None, :]  # (M, 3, 3, n_free)
        dt = dt.transpose(0, 1, 3, 2).reshape(self.n_nodes, 3, -1)  # (M, 3, n_free * 3)
        jac = np.zeros((self.n_nodes + 1, 3, self.n_par))
        jac[1:, :, : dt.shape[2]] = np.cumsum(dt, axis=0) * h
        i = dt.shape[2]
        if not self.fix_start:
            jac[:, :, i:i + 3] = np.eye(3)[None]
            i += 3
        if not self.fix_length:
            jac[1:, :, i] = np.cumsum(t, axis=0) / self.n_nodes
        return nodes, jac, st

    def n_smooth_rows(self) -> int:
        """Rows of the smoothness residual, the first of `regulariser`'s."""
        return 3 * max(self.n_coef - SMOOTH_ORDER, 0)

    def regulariser(self, x: np.ndarray):
        """Smoothness and gauge residuals and their Jacobian."""
        st = self.unpack(x)
        c = st.coefficients
        n = self.n_coef
        k = SMOOTH_ORDER
        stencil = np.diff(np.eye(k + 1), n=k, axis=0)[0]  # (-1)^k binomial coefficients
        d3 = np.zeros((max(n - k, 0), n))
        for i in range(n - k):
            d3[i, i:i + k + 1] = stencil
        smooth = SMOOTH_WEIGHT * (d3 @ c)  # (n - 3, 3)
        norm = np.linalg.norm(c, axis=1)
        gauge = GAUGE_WEIGHT * (norm - 1.0)
        res = np.concatenate([smooth.ravel(), gauge])
        jac = np.zeros((len(res), self.n_par))
        free = slice(self.first, n)
        # smooth: d (d3 @ c)[i, a] / d c[k, a] = d3[i, k]
        js = SMOOTH_WEIGHT * np.einsum("ik,ab->iakb", d3[:, free], np.eye(3))
        jac[: smooth.size, : 3 * (n - self.first)] = js.reshape(smooth.size, -1)
        jg = np.zeros((n, n, 3))
        jg[np.arange(n), np.arange(n)] = GAUGE_WEIGHT * c / norm[:, None]
        jac[smooth.size:, : 3 * (n - self.first)] = jg[:, free].reshape(n, -1)
        return res, jac


def node_count(cameras: CameraSet, length: float, where: np.ndarray,
               pixels: float = 3.0) -> int:
    """Nodes so that consecutive ones are about `pixels` apart in the finest view."""
    return int(np.clip(np.ceil(length / metres_per_pixel(cameras, where) / pixels),
                       MIN_NODES, MAX_NODES))


def metres_per_pixel(cameras: CameraSet, where: np.ndarray) -> float:
    """The smallest size of one pixel at `where` over the views [m]."""
    sizes = []
    for cam in cameras:
        z = float(cam.to_camera(where)[2])
        sizes.append(abs(z) / cam.K[0, 0] if z > 0 else np.inf)
    return float(min(sizes))


def fit_curve(cameras: CameraSet, centrelines: list[Centreline2D], start: CurveState, *,
              fix_start: bool, fix_direction: bool, fix_length: bool,
              max_nfev: int = 60, coarse: bool = False):
    """Least-squares fit of the curve to every view's centreline samples (module docstring).

    ``coarse``: a quick first pass from a distant start (every COARSE_STRIDE-th sample,
    nodes COARSE_NODE_PIXELS apart, looser tolerances); the full fit then starts from it.

    Returns
    -------
    state : CurveState
    model : _Model
    result : scipy.optimize.OptimizeResult
    views : list of ViewResiduals
    """
    n_nodes = node_count(cameras, start.length, start.p0,
                         COARSE_NODE_PIXELS if coarse else NODE_PIXELS)
    n_int = int(np.clip(round(start.length / KNOT_SPACING), 4, 40))
    model = _Model(start.length, n_nodes, n_int, fix_start, fix_direction, fix_length,
                   start.p0, start.coefficients[0] / np.linalg.norm(start.coefficients[0]))
    start = resample_state(start, model)
    stride = COARSE_STRIDE if coarse else FIT_STRIDE
    views = [ViewResiduals(cam, c, fix_length, stride, fixed_start=fix_start)
             for cam, c in zip(cameras, centrelines, strict=True)]
    # least_squares asks for the residuals at a trial point, then, if it takes the step,
    # for their Jacobian there: the residuals' geometry is kept for it, and the Jacobian is
    # not computed at trial points it rejects
    last = {}

    def residuals(x):
        key = x.tobytes()
        if last.get("key") != key:
            nodes = model.nodes(x, jacobian=False)[0]
            geometry = [v.geometry(nodes) for v in views]
            regulariser = model.regulariser(x)
            last.update(key=key, nodes=nodes, geometry=geometry, regulariser=regulariser,
                        res=np.concatenate([g["res"] for g in geometry] + [regulariser[0]]))
        return last["res"].copy()  # least_squares scales its copy in place

    def jacobian(x):
        residuals(x)
        dnodes = model.nodes(x)[1]
        jacs = [v.jacobian(g, last["nodes"], dnodes)
                for v, g in zip(views, last["geometry"], strict=True)]
        return np.vstack(jacs + [last["regulariser"][1]])

    x0 = model.pack(start)
    result = least_squares(residuals, x0, jac=jacobian,
                           loss="soft_l1", f_scale=LOSS_SCALE, method="trf", x_scale="jac",
                           max_nfev=max_nfev, xtol=1e-3 if coarse else FIT_XTOL,
                           ftol=1e-3 if coarse else FIT_FTOL, gtol=1e-8)
    return model.unpack(result.x), model, result, views


def resample_state(state: CurveState, model: _Model) -> CurveState:
    """`state` on `model`'s spline: the same tangent, refitted (coefficients count differs)."""
    if len(state.coefficients) == model.n_coef:
        return state
    n = len(state.coefficients)
    k = 3
    knots = np.concatenate([np.zeros(k), np.linspace(0, 1, n - k + 1), np.ones(k)])
    u = np.linspace(0, 1, 4 * model.n_coef)
    tangent = BSpline(knots, state.coefficients, k)(u)
    tangent /= np.linalg.norm(tangent, axis=1)[:, None]
    b = BSpline.design_matrix(u, model.knots, k).toarray()
    coef = np.linalg.lstsq(b, tangent, rcond=None)[0]
    return CurveState(coef, state.p0, state.length)


def truncated_state(state: CurveState, length: float) -> CurveState:
    """The curve of `state` cut (or run on along its spline) at arc length `length` [m]."""
    n = len(state.coefficients)
    k = 3
    knots = np.concatenate([np.zeros(k), np.linspace(0, 1, n - k + 1), np.ones(k)])
    u = np.linspace(0, 1, 4 * n)
    tangent = BSpline(knots, state.coefficients, k, extrapolate=True)(u * length / state.length)
    tangent /= np.linalg.norm(tangent, axis=1)[:, None]
    b = BSpline.design_matrix(u, knots, k).toarray()
    return CurveState(np.linalg.lstsq(b, tangent, rcond=None)[0], state.p0, float(length))


def state_from_polyline(polyline: np.ndarray, n_coefficients: int) -> CurveState:
    """Tangent coefficients that follow a polyline (clamp first) [m]."""
    seg = np.diff(polyline, axis=0)
    ds = np.linalg.norm(seg, axis=1)
    keep = ds > 0
    seg, ds = seg[keep], ds[keep]
    s_mid = (np.cumsum(ds) - 0.5 * ds) / ds.sum()
    tangent = seg / ds[:, None]
    k = 3
    knots = np.concatenate([np.zeros(k), np.linspace(0, 1, n_coefficients - k + 1), np.ones(k)])
    u = np.linspace(0, 1, 4 * n_coefficients)
    t = np.column_stack([np.interp(u, s_mid, tangent[:, a]) for a in range(3)])
    t /= np.linalg.norm(t, axis=1)[:, None]
    b = BSpline.design_matrix(u, knots, k).toarray()
    coef = np.linalg.lstsq(b, t, rcond=None)[0]
    return CurveState(coef, polyline[0].copy(), float(ds.sum()))


VIEW_SEPARATION = 1e7  # [px] the views' samples in one tree: view v at height v times this


def _samples_tree(centrelines: list[Centreline2D]) -> cKDTree:
    """One tree of every view's samples, (x, y, v * VIEW_SEPARATION) for view v.

    A query point (x, y, v * VIEW_SEPARATION) finds the samples of view v only (the other
    views are farther than any distance asked for), at their distances in the image.
    """
    return cKDTree(np.vstack([np.column_stack([c.points, np.full(len(c.points),
                                                                 v * VIEW_SEPARATION)])
                              for v, c in enumerate(centrelines)]))


def _sample_cost(cameras: CameraSet, tree: cKDTree, points: np.ndarray, used: np.ndarray,
                 step: int = 0, clip: float = 60.0, pixels: tuple | None = None) -> np.ndarray:
    """Squared distance [px^2] of world points' projections from the nearest samples.

    Summed over the views; each distance clipped at `clip` px, and `clip` outside a view.
    `tree` holds every view's samples (`_samples_tree`), `used` the growth step at which
    each was passed: samples passed more than GROW_MEMORY steps before `step` do not count
    (the rod does not run along itself; where it crosses itself, such a sample costs
    GROW_USED_PX instead). `pixels`: the points' projections in each view and their depths
    there (`_project`), when at hand.
    """
    shape = points.shape[:-1]
    flat = points.reshape(-1, 3)
    if pixels is None:
        pixels, z = _project(cameras, flat, depth=True)
    else:
        pixels, z = pixels
    size = np.array([cam.image_size for cam in cameras], dtype=float)[:, None, :] - 1
    inside = ((pixels >= 0) & (pixels <= size)).all(axis=2) & (z > 0)  # (n_views, n)
    # query points (x, y, v * VIEW_SEPARATION) of the projections inside each view
    height = np.broadcast_to((np.arange(len(pixels)) * VIEW_SEPARATION)[:, None, None],
                             (*pixels.shape[:2], 1))
    q = np.concatenate([pixels, height], axis=2)[inside]
    n = tree.n
    # the nearest sample within `clip` (none: distance inf); where it is used up, the 8
    # nearest: the nearest of them not used up, and the nearest used up (as GROW_USED_PX)
    d, i = tree.query(q, distance_upper_bound=clip)
    old = (used[np.minimum(i, n - 1)] < step - GROW_MEMORY) & (i < n)
    d = np.minimum(d, clip)
    if np.any(old):
        dk, ik = tree.query(q[old], k=8, distance_upper_bound=clip)
        old_k = (used[np.minimum(ik, n - 1)] < step - GROW_MEMORY) & (ik < n)
        first = np.where(old_k, np.inf, dk).min(axis=1)
        passed = np.maximum(np.where(old_k, dk, np.inf).min(axis=1), GROW_USED_PX)
        d[old] = np.minimum(np.minimum(first, passed), clip)
    dv = np.full(inside.shape, clip)
    dv[inside] = d
    cost = dv[0] ** 2
    for v in range(1, len(dv)):  # summed view by view
        cost = cost + dv[v] ** 2
    return cost.reshape(shape)


def _project(cameras: CameraSet, points: np.ndarray, depth: bool = False):
    """Pixels (n_views, n, 2) of world points (n, 3) [m] (inf or nan behind a camera).

    With `depth`, also the points' depths in the views (n_views, n) [m].
    """
    with np.errstate(invalid="ignore", divide="ignore"):
        return cameras.project(points, depth=depth)


def _mark_used(tree: cKDTree, used: np.ndarray, pixels: np.ndarray, reach: list, step: int):
    """Marks, in place, the samples near each view's pixels (n_views, k, 2) as used at `step`.

    Near: within that view's `reach` [px].
    """
    around = np.vstack([np.column_stack([u, np.full(len(u), v * VIEW_SEPARATION)])
                        for v, u in enumerate(pixels)])
    radius = np.concatenate([np.full(len(u), r) for u, r in zip(pixels, reach, strict=True)])
    for near in tree.query_ball_point(around, radius):
        used[near] = np.minimum(used[near], step)


def _normals(d: np.ndarray) -> np.ndarray:
    """Two unit vectors normal to the unit vector d and to each other, shape (2, 3).

    The first is d x (1, 0, 0), or d x (0, 1, 0) when d is near the x axis; the second is
    d x (the first). The cross products written out: numpy's `cross` costs more on 3-vectors.
    """
    x, y, z = (float(c) for c in d)
    e1 = np.array([0.0, z, -y]) if abs(x) < 0.9 else np.array([-z, 0.0, x])
    e1 /= np.linalg.norm(e1)
    a, b, c = e1
    return np.array([e1, [y * c - z * b, z * a - x * c, x * b - y * a]])


def initial_direction(cameras: CameraSet, centrelines: list[Centreline2D],
                      p0: np.ndarray) -> np.ndarray:
    """The rod's unit direction at a clamp p0 [m] on it, from the views alone.

    It is the direction whose short segment from p0 lies nearest the rod in every view.

    Directions of a Fibonacci sphere (INITIAL_DIRECTIONS of them, about 5 degrees apart) are
    scored by the views' squared distances of points 1 to INITIAL_STEPS growth steps along
    them (`_sample_cost`), the best refined on a finer grid around it. No chord or guess
    enters: a C-shaped rod's tip may lie 90 degrees or more off its clamp's direction.
    """
    step = GROW_STEP_PX * metres_per_pixel(cameras, p0)
    tree = _samples_tree(centrelines)
    unused = np.full(tree.n, np.iinfo(np.int64).max)
    k = np.arange(INITIAL_DIRECTIONS) + 0.5
    z = 1.0 - 2.0 * k / INITIAL_DIRECTIONS
    phi = np.pi * (1.0 + np.sqrt(5.0)) * k
    r = np.sqrt(1.0 - z * z)
    cand = np.column_stack([r * np.cos(phi), r * np.sin(phi), z])
    reach = step * np.arange(1, INITIAL_STEPS + 1)
    for _ in range(2):
        points = p0 + reach[None, :, None] * cand[:, None, :]
        best = cand[int(np.argmin(_sample_cost(cameras, tree, points, unused).sum(axis=1)))]
        a, b = np.meshgrid(*[np.tan(np.linspace(-GROW_FINE, GROW_FINE, 2 * GROW_GRID[1]))] * 2,
                           indexing="ij")
        cand = best + np.column_stack([a.ravel(), b.ravel()]) @ _normals(best)
        cand /= np.linalg.norm(cand, axis=1)[:, None]
    points = p0 + reach[None, :, None] * cand[:, None, :]
    return cand[int(np.argmin(_sample_cost(cameras, tree, points, unused).sum(axis=1)))]


def grow_curve(cameras: CameraSet, centrelines: list[Centreline2D], p0: np.ndarray,
               d0: np.ndarray,
               length: float | None, cone: float = np.radians(40.0),
               turn_deg: float = GROW_TURN_DEG) -> np.ndarray:
    """A polyline grown from the clamp along the rod in every view at once [m].

    From (p0, d0), each step of GROW_STEP_PX (in the finest view) takes the direction within
    `cone` of the last step's whose points lie nearest the rod in all views together
    (distance to the views' centreline samples), a turn of `turn_deg` costing as 1 px^2.
    A self-crossing in one view is passed by the other views; a stretch along the epipolar
    lines (the views leave the direction in that plane open) goes straight on, which the fit
    then bends. The growth stops at `length`, or, when it is None, where the rod ends in
    the views.
    """
    tree = _samples_tree(centrelines)
    used = np.full(tree.n, np.iinfo(np.int64).max)
    reach = [max(2.0, 1.5 * (c.half_width if np.isfinite(c.half_width) else 2.0))
             for c in centrelines]
    n_step = 0
    step = GROW_STEP_PX * metres_per_pixel(cameras, p0)
    max_len = length if length is not None else 20.0 * np.max(
        [np.hypot(*c.image_size) for c in cameras]) * step / GROW_STEP_PX
    pts = [np.asarray(p0, dtype=float)]
    d = np.asarray(d0, dtype=float) / np.linalg.norm(d0)
    # the candidate directions' offsets (a, b) along two normals of the current direction
    offsets = []
    for n_grid, half in ((GROW_GRID[0], cone), (GROW_GRID[1], GROW_FINE)):
        g = np.tan(np.linspace(-half, half, n_grid))
        a, b = np.meshgrid(g, g, indexing="ij")
        offsets.append(np.column_stack([a.ravel(), b.ravel()]))
    done = 0.0
    bad = 0
    frac = np.array([0.5, 1.0])
    cos_max_turn = np.cos(GROW_MAX_TURN)
    passed = None  # the points the last step passed: their samples are marked used
    while done < max_len - 1e-12:
        h = min(step, max_len - done)
        pred = d  # straight on: where the views leave the direction open (a stretch in an
        # epipolar plane) the rod goes straight, not on along a guessed curvature
        best = pred
        for ab in offsets:
            cand = best + ab @ _normals(best)
            cand /= np.linalg.norm(cand, axis=-1)[:, None]
            dev = np.arccos(np.clip(cand @ pred, -1, 1))
            turn = (dev / np.radians(turn_deg)) ** 2
            allowed = cand @ d >= cos_max_turn  # no folding back
            # the cost (distance from the rod, plus the turn) of the candidates of least
            # turn first; of the others, only those whose turn alone costs no more than
            # the best so far (the rest cannot be the best)
            cost = np.full(len(cand), np.inf)
            first = np.argsort(turn, kind="stable")[:GROW_FIRST]
            for k, sub in enumerate((first, None)):
                if k:
                    todo = allowed & (turn <= cost.min())
                    todo[first] = False
                    sub = np.flatnonzero(todo)
                sub = sub[allowed[sub]]
                if len(sub) or passed is not None:
                    p = pts[-1] + h * frac[None, :, None] * cand[sub][:, None, :]
                    pixels = None
                    if passed is not None:  # projected with the first costed points
                        pixels, z = _project(cameras, np.vstack([passed, p.reshape(-1, 3)]),
                                             depth=True)
                        _mark_used(tree, used, pixels[:, :len(passed)], reach, n_step - 1)
                        pixels = pixels[:, len(passed):], z[:, len(passed):]
                        passed = None
                    if len(sub):
                        cost[sub] = (_sample_cost(cameras, tree, p, used, n_step,
                                                  pixels=pixels).sum(axis=1) + turn[sub])
            best = cand[int(np.argmin(cost))]
        if length is None:  # a growth of free length stops where the rod ends
            mean_d = np.sqrt(_sample_cost(cameras, tree, pts[-1] + h * best[None], used,
                                          n_step).sum() / len(cameras))
            bad = bad + 1 if mean_d > GROW_END_PX else 0
            if bad >= 2:
                pts = pts[:-1]
                break
        new = pts[-1] + h * best
        passed = np.stack([0.5 * (pts[-1] + new), new])  # marked at the next step's start
        n_step += 1
        d = best
        pts.append(new)
        done += h
    return np.array(pts)
