"""The image fit's least-squares problem: unknowns, weighted residuals, analytic Jacobian.

The unknowns are the clamp wrench (n(0), m(0)) and the clamp pose (position p(0), direction
d(0): two tilts; the roll does not move an isotropic rod's centreline), dimensionless. The
model centreline p(s) is the forward model of `rodload._kirchhoff_model` (the extensible,
shearable rod by default, as `fit_rod_model`), evaluated at nodes a few pixels apart; its
residuals against each view's sub-pixel centreline samples are those of the curve
reconstruction (`rodload.vision._view_residuals`: distances along the samples' normals to
the projected model curve, the rod's ends, the nodes that leave the rod), in pixels, divided
by each view's noise; where a sample's weight ramps at an end of the curve its distance is
bounded at the robust loss's scale (`bounded_ends`). The given clamp pose enters as a prior
of a stated tolerance, or is held fixed. The Jacobian is analytic: the forward model's
variational equations (`KirchhoffShape.position_jacobian`) through
`CameraModel.project_jacobian`. The solve is `rodload.vision._image_fit`'s.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial import cKDTree

from rodload._kirchhoff_model import KirchhoffShape, kirchhoff_shape, perpendicular_axes
from rodload._kirchhoff_shooting import MAX_LOAD
from rodload._rod import Rod
from rodload.vision._cameras import CameraSet
from rodload.vision._centreline import Centreline2D
from rodload.vision._curve import FIT_STRIDE, NODE_PIXELS, node_count
from rodload.vision._view_residuals import ViewResiduals

LOSS_SIGMAS = 3.0
"""Soft-L1 scale in units of a view's noise: residuals beyond are down-weighted (crossings,
the rod's ends, a stray sample). The loss is the samples' and the nodes' only
(`_ImageProblem.robust_rows`): the tip's rows and the clamp prior's stay quadratic."""
MAX_NFEV = 60
"""Model evaluations of one fit before it counts as not converged."""
FIT_TOL = 1e-6
"""xtol, ftol and gtol of the fit: a relative change of 1e-6 in the dimensionless clamp wrench
is a hundredth of its standard deviation (about 1e-4 of it on the paper's rigs)."""
FIT_RTOL = 1e-7
"""DOP853 tolerance of the forward model inside the fit (as `rodload._model_fit`)."""
TIP_STD_PX = 0.5
"""[px] standard deviation of the tip's residual (the samples' run past the tip less
`TIP_OFFSET_LOCAL_HALF_WIDTHS` local half-widths: 0.37 px RMS where measured)."""
HIDDEN_REACH_PX = 2.0
"""[px] a node within the rod's half-width and this of a blob may be hidden by it (as
`_multiview._hidden`)."""
TIP_OFFSET_LOCAL_HALF_WIDTHS = 0.71
TIP_WIDTH_REACH_PX = 12.0
"""The samples run past the rod's projected tip by this many of the rod's local half-widths
there (the median of the samples' `local_half_width` within TIP_WIDTH_REACH_PX of the
projected tip): the rounded end's image is as wide as the rod is where it ends, which a tip
nearer the camera than the rest of the rod makes wider than the view's one half-width.
Measured at the truth through the true cameras on 28 views (the Fig. 5/6 and Fig. 12
shapes, paper rig): the run over the local half-width 0.71 +/- 0.12 (RMS of the tip's
residual 0.37 px), over the view's half-width 1.16 +/- 0.25 (0.49 px; Fig. 6's 3d-2 tip
1.07 px off in both views, which moved its tip moment 5 to 7 standard deviations)."""


class _ImageProblem:
    """Weighted residuals and Jacobian of the image fit in dimensionless unknowns (internal).

    x = (n(0) L^2 / EI, m(0) L / EI, (p(0) - p_ref) / L, a, b) with the direction
    d(0) = (d_ref + a e_a + b e_b) / |...|, (e_a, e_b) = `perpendicular_axes(d_ref)`; the
    position and tilts are left out (fixed) with ``fix_clamp``. Rows: each view's sample
    and node residuals [px] over its sigma, then the prior's (position over its standard
    deviation, the tilts over theirs).
    """

    def __init__(self, cameras: CameraSet, lines: list[Centreline2D], rod: Rod,
                 gravity: np.ndarray, p_ref: np.ndarray, d_ref: np.ndarray, *,
                 fix_clamp: bool, prior: tuple[float, float], extensible: bool,
                 sigma: np.ndarray):
        self.cameras, self.rod, self.g = cameras, rod, gravity
        self.L = rod.length
        self.force_unit = rod.mean_bending_stiffness / self.L**2
        self.moment_unit = rod.mean_bending_stiffness / self.L
        self.p_ref, self.d_ref = p_ref, d_ref
        self.axes = perpendicular_axes(d_ref)
        self.fix_clamp, self.prior, self.extensible = fix_clamp, prior, extensible
        self.k = 6 if fix_clamp else 11
        self.units = np.array([self.force_unit] * 3 + [self.moment_unit] * 3
                              + ([] if fix_clamp else [self.L] * 3 + [1.0, 1.0]))
        self.names = ("force0_x", "force0_y", "force0_z", "moment0_x", "moment0_y",
                      "moment0_z") + (() if fix_clamp else (
                          "position0_x", "position0_y", "position0_z", "direction_a",
                          "direction_b"))
        n_nodes = node_count(cameras, self.L, p_ref, NODE_PIXELS)
        self.s_nodes = np.linspace(0.0, self.L, n_nodes + 1)
        self.views = [ViewResiduals(cam, line, True, FIT_STRIDE, ends="taper")
                      for cam, line in zip(cameras, lines, strict=True)]
        # what may hide the rod in each view (the clamp's block, a mount: `blob_pixels`)
        self.blobs = [(cKDTree(line.blob_pixels), (line.half_width if np.isfinite(
            line.half_width) else 0.0) + HIDDEN_REACH_PX) if len(line.blob_pixels) else None
            for line in lines]
        self.sigma = np.asarray(sigma, dtype=float)  # (n_views,) [px]
        self.nfev = 0
        self._key = None
        self._value = None
        self._nodes = None  # (x's bytes, the last `nodes`)

    def set_tip_offsets(self, x: np.ndarray) -> None:
        """Each view's tip offset from the rod's local half-width near x's projected tip.

        `TIP_OFFSET_LOCAL_HALF_WIDTHS` times the median `local_half_width` of the samples
        within TIP_WIDTH_REACH_PX of the tip's projection (at the start, held through the
        fit: the residual stays continuous); the view's own where no width is near.
        """
        tip = self.nodes(x)[0][-1]
        for view in self.views:
            line = view.c
            if line.local_half_width is None or len(line.local_half_width) != len(line.points):
                continue
            u = view.camera.project(tip[None, :])[0]
            near = np.linalg.norm(line.points - u, axis=1) < TIP_WIDTH_REACH_PX
            if np.any(near):
                view.tip_offset = TIP_OFFSET_LOCAL_HALF_WIDTHS * float(
                    np.median(line.local_half_width[near]))
                view._last = None
        self._key = None

    def pose(self, x: np.ndarray):
        """(p(0), d(0), d d(0)/d(a, b) in the shape's tilt axes, shape (2, 2))."""
        if self.fix_clamp:
            return self.p_ref, self.d_ref, np.eye(2)
        p0 = self.p_ref + self.L * x[6:9]
        v = self.d_ref + x[9] * self.axes[0] + x[10] * self.axes[1]
        norm = float(np.linalg.norm(v))
        d0 = v / norm
        dd = (self.axes - np.outer(self.axes @ d0, d0)) / norm
        return p0, d0, dd @ perpendicular_axes(d0).T

    def beyond_bound(self, x: np.ndarray) -> bool:
        """Whether x's clamp wrench is beyond the shooting's `MAX_LOAD` (not integrated)."""
        return float(np.linalg.norm(x[0:3]) + np.linalg.norm(x[3:6])) > MAX_LOAD

    def shape(self, x: np.ndarray, sensitivities: bool = True,
              pose: tuple | None = None) -> KirchhoffShape:
        """The forward model at x; `pose` is x's `pose`, when already at hand."""
        p0, d0, _ = self.pose(x) if pose is None else pose
        self.nfev += 1
        return kirchhoff_shape(self.rod, x[0:3] * self.force_unit, x[3:6] * self.moment_unit,
                               self.g, clamp_position=p0, clamp_direction=d0,
                               sensitivities=("wrench+direction" if sensitivities else None),
                               rtol=FIT_RTOL, extensible=self.extensible)

    def nodes(self, x: np.ndarray):
        """Model nodes (N, 3) [m], their Jacobian by x (N, 3, k) [m], and the shape.

        The last result is kept: the covariance and the checks ask again at the optimum.
        """
        key = x.tobytes()
        if self._nodes is not None and self._nodes[0] == key:
            return self._nodes[1]
        self._nodes = (key, self._integrated_nodes(x))
        return self._nodes[1]

    def _integrated_nodes(self, x: np.ndarray):
        """`nodes`, computed: the forward model and its sensitivities at x."""
        pose = self.pose(x)
        sh = self.shape(x, pose=pose)
        nodes, dp = sh.positions_and_jacobian(self.s_nodes)  # (N, 3), (N, 3, 8) [m, m/SI]
        jac = np.empty((len(nodes), 3, self.k))
        jac[:, :, 0:6] = dp[:, :, 0:6] * self.units[0:6]
        if not self.fix_clamp:
            tilt = pose[2]
            jac[:, :, 6:9] = self.L * np.eye(3)
            jac[:, :, 9:11] = dp[:, :, 6:8] @ tilt.T
        return nodes, jac, sh

    def row_scale(self, view: ViewResiduals, sigma: float) -> np.ndarray:
        """1 / standard deviation of each of a view's rows: samples and nodes, the tip [1/px]."""
        scale = np.full(view.n_rows + len(self.s_nodes), 1.0 / sigma)
        scale[-1] = 1.0 / TIP_STD_PX
        return scale

    def n_rows(self) -> int:
        """Residual rows of all views and the prior."""
        return sum(v.n_rows + len(self.s_nodes) for v in self.views) + (
            0 if self.fix_clamp else 5)

    def robust_rows(self) -> np.ndarray:
        """Which rows the robust loss applies to (n_rows,): the samples' and the nodes'.

        Not the tip's row of each view nor the clamp prior's: each is one residual that
        holds a direction the samples fix weakly (the rod's slide along itself, the clamp
        pose), a Gaussian term by its stated standard deviation. Under the robust loss a
        tip residual many standard deviations off costs little more than one of a few,
        and the fit slides the rod along itself past its tip (seen: 13 px past it in both
        views of a random rig, from a start 0.6 px off).
        """
        mask = np.ones(self.n_rows(), dtype=bool)
        end = 0
        for view in self.views:
            end += view.n_rows + len(self.s_nodes)
            mask[end - 1] = False  # the view's tip row, its last
        mask[end:] = False  # the prior's rows
        return mask

    def prior_rows(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The clamp prior's residuals (5,) and Jacobian (5, k); empty with ``fix_clamp``."""
        if self.fix_clamp:
            return np.zeros(0), np.zeros((0, self.k))
        sp, sa = self.prior
        w = np.array([self.L / sp] * 3 + [1.0 / sa] * 2)
        jac = np.zeros((5, self.k))
        jac[np.arange(5), 6 + np.arange(5)] = w
        return w * x[6:11], jac

    def evaluate(self, x: np.ndarray, jacobian: bool = True, columns: int | None = None):
        """Weighted residuals and Jacobian at x, and the views' geometry.

        The samples where the weight ramps at the curve's ends by `bounded_ends`; the
        views' geometry as `ViewResiduals.geometry` has it (the checks' and the noise's).
        The forward model and the views' rows are kept for the last x: a new sigma costs no
        integration. With `jacobian` False the Jacobian is neither formed nor returned
        (None): a trial step the solver rejects needs only the residuals; it is formed
        when next asked at the same x. `columns`: the Jacobian's first columns only (the
        clamp wrench's 6 while the pose is held), shape (n_rows, columns); default all k.
        """
        key = x.tobytes() + self.sigma.tobytes()  # the ends' samples are bounded in sigmas
        if key != self._key:
            raw = None
            if not self.beyond_bound(x):
                nodes, dnodes, sh = self.nodes(x)
                res, bounded_views, geometry = [], [], []
                for v, view in enumerate(self.views):
                    g = hidden_nodes(view.geometry(nodes), self.blobs[v])
                    geometry.append(g)
                    bounded = bounded_ends(g, LOSS_SIGMAS * self.sigma[v])
                    bounded_views.append(bounded)
                    res.append(bounded["res"])
                raw = {"res": res, "bounded": bounded_views, "nodes": nodes,
                       "dnodes": dnodes, "shape": sh, "geometry": geometry, "jac": None}
            self._key, self._value = key, raw
        if self._value is None:
            n = self.n_rows()
            return (np.full(n, 1e8), np.zeros((n, self.k)) if jacobian else None, None,
                    None)
        raw = self._value
        scales = [self.row_scale(view, sig)
                  for view, sig in zip(self.views, self.sigma, strict=True)]
        r_p, j_p = self.prior_rows(x)
        r = np.concatenate([v * c for v, c in zip(raw["res"], scales, strict=True)] + [r_p])
        if not jacobian:
            return r, None, raw["shape"], raw["geometry"]
        cols = self.k if columns is None else columns
        if raw["jac"] is None or raw["jac"][0] < cols:
            # each column is that of the whole Jacobian: the views' rows are linear in the
            # nodes' derivatives column by column
            dnodes = raw["dnodes"][:, :, :cols]
            raw["jac"] = (cols, [view.jacobian(bounded, raw["nodes"], dnodes)
                                 for view, bounded in zip(self.views, raw["bounded"],
                                                          strict=True)])
        J = np.vstack([v[:, :cols] * c[:, None]
                       for v, c in zip(raw["jac"][1], scales, strict=True)] + [j_p[:, :cols]])
        return r, J, raw["shape"], raw["geometry"]

    def view_rows(self, v: int, g: dict) -> np.ndarray:
        """View v's residual rows from its raw geometry `g` [px] (hidden nodes, bounded ends)."""
        return bounded_ends(hidden_nodes(g, self.blobs[v]), LOSS_SIGMAS * self.sigma[v])["res"]

    def fit(self, x0: np.ndarray, max_nfev: int = MAX_NFEV, robust: bool = True,
            hold_clamp: bool = False, method: str = "trf"):
        """Least squares from x0, the samples' and nodes' rows under the soft-L1 loss.

        `robust` False: plain squares for every row. `method` "trf" (trust-region
        reflective, `x_scale="jac"`) or "lm" (Levenberg-Marquardt: fewer steps from a
        distant start); over every unknown or, with `hold_clamp`, the clamp wrench alone,
        the pose held at x0's (no pose wandering off with the wrench while the start is
        far). The loss enters as a plain sum of squares of transformed rows
        (`_soft_l1_rows`), which either method minimises.
        """
        mask = self.robust_rows() if robust else np.zeros(self.n_rows(), dtype=bool)
        free = slice(0, self.k) if not hold_clamp else slice(0, 6)

        def full(w):
            return np.concatenate([w, x0[free.stop:]])

        def residuals(w):
            return _soft_l1_rows(self.evaluate(full(w), jacobian=False)[0], mask)[0]

        def jacobian(w):
            r, J = self.evaluate(full(w), columns=free.stop)[:2]
            return J[:, free] * _soft_l1_rows(r, mask)[1][:, None]

        options = {"x_scale": "jac"} if method == "trf" else {}
        result = least_squares(residuals, x0[free], jac=jacobian, max_nfev=max_nfev,
                               xtol=FIT_TOL, ftol=FIT_TOL, gtol=FIT_TOL, method=method,
                               **options)
        result.x = full(result.x)
        return result

    def pack(self, clamp_force, clamp_moment, clamp_position, clamp_direction) -> np.ndarray:
        """The unknowns of a clamp wrench and pose (the direction as tilts about d_ref)."""
        x = np.zeros(self.k)
        x[0:3] = np.asarray(clamp_force, float) / self.force_unit
        x[3:6] = np.asarray(clamp_moment, float) / self.moment_unit
        if not self.fix_clamp:
            x[6:9] = (np.asarray(clamp_position, float) - self.p_ref) / self.L
            d = np.asarray(clamp_direction, float)
            d = d / np.linalg.norm(d)
            c = float(d @ self.d_ref)
            x[9:11] = (self.axes @ d) / max(c, 1e-6)  # d ~ d_ref + a e_a + b e_b
        return x


def hidden_nodes(g: dict, blob) -> dict:
    """A view's geometry with the nodes that a blob may hide kept off the off-rod term.

    `blob` is (a tree of the view's blob pixels, the reach [px]) or None. A node that
    projects within the reach (the rod's half-width and HIDDEN_REACH_PX) of a blob, the
    clamp's block or a mount, may lie behind it: its distance beyond the cover of the rod's
    samples is no evidence against the curve (as the completeness check,
    `_multiview.missing_in_view`, counts it hidden). Left in, the nodes of a rod end hidden
    by the clamp's mount pull the model along itself out of the block (seen: 1.6 mm on a
    random rig, 9 px past the tip in both views). Adds ``"hidden"`` (N,) bool.
    """
    hidden = np.zeros(len(g["over"]), dtype=bool)
    if blob is not None:
        tree, reach = blob
        with np.errstate(invalid="ignore"):
            d, _ = tree.query(np.nan_to_num(g["u"], nan=-1e9), k=1)
        hidden = d <= reach
    out = dict(g)
    out["hidden"] = hidden
    if not np.any(hidden & (g["over"] > 0)):
        return out
    n_samples = len(g["r_n"])
    out["over"] = np.where(hidden, 0.0, g["over"])
    out["res"] = g["res"].copy()
    out["res"][n_samples:n_samples + len(hidden)] = out["over"]
    return out


def bounded_ends(g: dict, scale: float) -> dict:
    """A view's geometry with the distances of the samples where the weight ramps bounded.

    At the curve's ends a sample's residual is w d, its weight w falling from 1 to 0 over
    the taper (`_view_residuals`, ends "taper") and d its distance across the rod [px]. The
    robust loss sees w d, not d: a stray sample a pixel off (the rounded end's samples,
    whose normals turn), entering the taper, has a small residual but the slope d dw of a
    sample at full weight 70 noise standard deviations off, and held where the tip ends
    (on Fig. 6's 3d-2 one such sample carried half the information on the tip moment). Here
    d becomes scale tanh(d / scale) (scale: the loss's, in px): the inliers' as they are,
    a stray one's bounded; the Jacobian's terms alike (w tanh' on the distance's, the
    bounded d on the weight's slope). The samples at full weight are the loss's.
    """
    free = g["free"]
    ramp = (free > 0) & (free < 1)
    if not np.any(ramp):
        return g
    d = g["r_n"][ramp] / free[ramp]
    t = np.tanh(d / scale)
    bounded = scale * t
    out = dict(g)
    out["r_n"] = g["r_n"].copy()
    out["r_n"][ramp] = free[ramp] * bounded
    out["free"] = free.copy()
    out["free"][ramp] = free[ramp] * (1.0 - t**2)
    out["ramp_slope"] = g["ramp_slope"].copy()
    ratio = np.divide(bounded, d, out=np.ones_like(d), where=np.abs(d) > 1e-12)
    out["ramp_slope"][ramp] = g["ramp_slope"][ramp] * ratio
    out["res"] = g["res"].copy()
    out["res"][:len(free)] = out["r_n"]
    return out


def _soft_l1_weights(r: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """The soft-L1 loss's Gauss-Newton weights rho'(z) of residuals r (in sigmas).

    1 for the rows outside `mask` (those the loss does not apply to), when given.
    """
    w = 1.0 / np.sqrt(1.0 + (r / LOSS_SIGMAS) ** 2)
    return w if mask is None else np.where(mask, w, 1.0)


def _soft_l1_rows(r: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rows in `mask` under the soft-L1 loss as residuals of a plain sum of squares.

    With z = (r / c)^2, c = LOSS_SIGMAS, the loss c^2 rho(z), rho(z) = 2 (sqrt(1 + z) - 1),
    is the square of r~ = r sqrt(2 / (sqrt(1 + z) + 1)), whose slope dr~/dr =
    sqrt((sqrt(1 + z) + 1) / 2) / sqrt(1 + z) scales the rows of the Jacobian (Gauss-Newton
    on r~: the cost is scipy's ``loss="soft_l1"``, with its curvature always positive). Rows
    outside `mask` are returned as they are (slope 1). Returns (r~, the slopes).
    """
    root = np.sqrt(1.0 + (r / LOSS_SIGMAS) ** 2)
    out = np.where(mask, r * np.sqrt(2.0 / (root + 1.0)), r)
    slope = np.where(mask, np.sqrt((root + 1.0) / 2.0) / root, 1.0)
    return out, slope

