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

from rodload._kirchhoff_model import KirchhoffShape, kirchhoff_shape, perpendicular_axes
from rodload._kirchhoff_shooting import MAX_LOAD
from rodload._rod import Rod
from rodload.vision._cameras import CameraSet
from rodload.vision._centreline import Centreline2D
from rodload.vision._curve import FIT_STRIDE, NODE_PIXELS, node_count
from rodload.vision._view_residuals import ViewResiduals

LOSS_SIGMAS = 3.0
"""Soft-L1 scale in units of a view's noise: residuals beyond are down-weighted (crossings,
the rod's ends, a stray sample)."""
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

    def shape(self, x: np.ndarray, sensitivities: bool = True) -> KirchhoffShape:
        """The forward model at x."""
        p0, d0, _ = self.pose(x)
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
        sh = self.shape(x)
        nodes, dp = sh.positions_and_jacobian(self.s_nodes)  # (N, 3), (N, 3, 8) [m, m/SI]
        jac = np.empty((len(nodes), 3, self.k))
        jac[:, :, 0:6] = dp[:, :, 0:6] * self.units[0:6]
        if not self.fix_clamp:
            _, _, tilt = self.pose(x)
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

    def prior_rows(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The clamp prior's residuals (5,) and Jacobian (5, k); empty with ``fix_clamp``."""
        if self.fix_clamp:
            return np.zeros(0), np.zeros((0, self.k))
        sp, sa = self.prior
        w = np.array([self.L / sp] * 3 + [1.0 / sa] * 2)
        jac = np.zeros((5, self.k))
        jac[np.arange(5), 6 + np.arange(5)] = w
        return w * x[6:11], jac

    def evaluate(self, x: np.ndarray):
        """Weighted residuals and Jacobian at x, and the views' geometry.

        The samples where the weight ramps at the curve's ends by `bounded_ends`; the
        views' geometry as `ViewResiduals.geometry` has it (the checks' and the noise's).
        The forward model is kept for the last x: a new sigma costs no integration.
        """
        key = x.tobytes() + self.sigma.tobytes()  # the ends' samples are bounded in sigmas
        if key != self._key:
            raw = None
            if not self.beyond_bound(x):
                nodes, dnodes, sh = self.nodes(x)
                res, jac, geometry = [], [], []
                for view, sigma in zip(self.views, self.sigma, strict=True):
                    g = view.geometry(nodes)
                    geometry.append(g)
                    bounded = bounded_ends(g, LOSS_SIGMAS * sigma)
                    res.append(bounded["res"])
                    jac.append(view.jacobian(bounded, nodes, dnodes))
                raw = (res, jac, sh, geometry)
            self._key, self._value = key, raw
        if self._value is None:
            n = self.n_rows()
            return np.full(n, 1e8), np.zeros((n, self.k)), None, None
        res, jac, sh, geometry = self._value
        scales = [self.row_scale(view, sig)
                  for view, sig in zip(self.views, self.sigma, strict=True)]
        r_p, j_p = self.prior_rows(x)
        r = np.concatenate([v * c for v, c in zip(res, scales, strict=True)] + [r_p])
        J = np.vstack([v * c[:, None] for v, c in zip(jac, scales, strict=True)] + [j_p])
        return r, J, sh, geometry

    def fit(self, x0: np.ndarray, max_nfev: int = MAX_NFEV, robust: bool = True,
            hold_clamp: bool = False):
        """Least squares from x0, robust or plain.

        Trust-region reflective with the soft-L1 loss over every unknown (`robust`), or
        Levenberg-Marquardt on the plain squares (fewer steps from a distant start), over
        every unknown or, with `hold_clamp`, the clamp wrench alone, the pose held at x0's
        (no pose wandering off with the wrench while the start is far).
        """
        if robust:
            return least_squares(lambda x: self.evaluate(x)[0], x0,
                                 jac=lambda x: self.evaluate(x)[1], max_nfev=max_nfev,
                                 xtol=FIT_TOL, ftol=FIT_TOL, gtol=FIT_TOL,
                                 method="trf", loss="soft_l1", f_scale=LOSS_SIGMAS,
                                 x_scale="jac")

        free = slice(0, self.k) if not hold_clamp else slice(0, 6)

        def full(w):
            return np.concatenate([w, x0[free.stop:]])

        result = least_squares(lambda w: self.evaluate(full(w))[0], x0[free],
                               jac=lambda w: self.evaluate(full(w))[1][:, free],
                               max_nfev=max_nfev, xtol=FIT_TOL, ftol=FIT_TOL, gtol=FIT_TOL,
                               method="lm")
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


def _soft_l1_weights(r: np.ndarray) -> np.ndarray:
    """The soft-L1 loss's Gauss-Newton weights rho'(z) of residuals r (in sigmas)."""
    return 1.0 / np.sqrt(1.0 + (r / LOSS_SIGMAS) ** 2)

