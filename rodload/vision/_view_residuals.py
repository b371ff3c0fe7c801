"""One view's residuals of a 3D curve against the rod's centreline samples, in pixels.

Shared by the curve reconstruction (`rodload.vision._curve`) and the rod model's fit to the
images (`rodload.vision._image_fit`): both give a polyline of nodes in the world frame and
their derivatives by the fit's parameters, and get back, per view,

- data to curve: for each centreline sample q, the distance along the sample's normal from q
  to the projection of the polyline (OpenCV's lens model, `CameraModel.project_jacobian`);
  beyond either end of the curve the distance along the rod as well, so that the curve does
  not stop short; where the projection runs along or across itself (`ViewResiduals.overlapped`)
  the samples are of a merged profile and their distance across the rod is left out;
- curve to data: for each node, how far its projection lies beyond COVER_PX of the nearest
  centreline sample, or of a rod pixel without samples near it (a crossing, an end-on blob),
  so that the curve does not run off the rod;

with their Jacobian by the parameters (the chain rule through the projection).

The rod's ends, two ways. ``ends="pull"`` (the curve reconstruction): a sample beyond an end
of the curve has its distance across the rod left out and its distance along the rod beyond
END_HALF_WIDTHS half-widths and END_EXTRA_PX pulls the end out to it (a dead zone of about a
pixel, where the curve's length is free or the clamp end unknown). ``ends="taper"`` (the
image fit, whose rod model has its length and clamp): the samples' weights fall smoothly to
zero at both ends (no residual switches on or off as the curve moves), and the tip's place
along the rod is one residual of its own, the samples' run past the projected tip less
TIP_OFFSET_HALF_WIDTHS half-widths; the clamp end, which a laboratory's clamp may hide, is
held by the clamp pose and the shape.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from rodload.vision._centreline import Centreline2D

LOSS_SCALE = 0.5  # [px] soft-L1 scale: residuals beyond are outliers (crossings, ends)
OVERLAP_PATH = 3.0  # image path between two near nodes longer than this many times
#   their reach: two stretches of the curve (it left the reach and came back)
COVER_PX = 1.5  # [px] a node this near a centreline sample is on the rod
END_HALF_WIDTHS = 1.0  # the rounded end: samples run on this many half-widths ...
END_EXTRA_PX = 1.0  # ... and this many pixels beyond the rod's end
END_TAPER_HALF_WIDTHS = 2.0  # ends "taper": samples' weight rises from 0 at an end of the
#   curve to 1 this many half-widths inside it (the rounded end's samples, whose normals turn)
TIP_OFFSET_HALF_WIDTHS = 1.0  # ends "taper": the samples run on this many half-widths past
#   the rod's tip (measured 0.7 to 1.4 half-widths on the paper rig's grey images)
TIP_REACH_PX = 10.0  # [px] the tip's samples are sought within this (plus 4 half-widths)


class ViewResiduals:
    """One view's centreline samples and the residuals of the curve against them."""

    def __init__(self, camera, centreline: Centreline2D, fixed_length: bool, stride: int = 1,
                 ends: str = "pull", fixed_start: bool = True):
        if ends not in ("pull", "taper"):
            raise ValueError(f"ends: expected 'pull' or 'taper', got {ends!r}")
        self.ends = ends
        self.camera = camera
        self.fixed_length = fixed_length
        # a curve of known length whose start is free (no clamp position) slides along the
        # rod within the allowance at both ends: its ends then allow for the rounded end
        # alone (its half-width there), not the pixel more
        self.fixed_start = fixed_start
        self.c = centreline
        self.stride = stride
        self.q = centreline.points[::stride]
        self.n = centreline.normals[::stride]
        half = centreline.half_width if np.isfinite(centreline.half_width) else 2.0
        # the curve is on the rod where it is near a sample, or over the rod's body where
        # the ridge detector gives none (a self-crossing, a stretch running along itself in
        # this view, where two ridges merge): those rod pixels count as cover too
        bare = _bare_body(centreline, half + COVER_PX)
        self.tree = cKDTree(np.vstack([self.q, bare]) if len(bare) else self.q)
        # where two stretches of the curve overlap in this view, their cover is the rod's
        # body (the merged ridge lies between them): `body_tree`, of all rod pixels
        self._body_tree = None
        self.cover = COVER_PX
        # two stretches of the curve nearer than this in the view make one merged profile
        # whose ridge is the centre of neither: the rod's width and the ridge smoothing
        self.overlap_px = 2.0 * (half + centreline.sigma)
        # the rounded end's samples run on about a half-width past it: the half-width where
        # each sample lies (a rod end near the camera looks wider than the rod's median)
        local = centreline.local_half_width
        ends_half = (np.maximum(local[::stride], half) if local is not None
                     and len(local) == len(centreline.points) else half)
        self.end_allowance = END_HALF_WIDTHS * ends_half + END_EXTRA_PX
        self.free_end_allowance = END_HALF_WIDTHS * ends_half
        self.taper_px = END_TAPER_HALF_WIDTHS * half
        self.tip_offset = TIP_OFFSET_HALF_WIDTHS * half
        self.tip_reach = TIP_REACH_PX + 4.0 * half
        self._sample_tree = None
        self._last = None  # (nodes' bytes, geometry) of the last call

    @property
    def body_tree(self) -> cKDTree | None:
        """A tree of all the rod's pixels (built when first asked for), None without any."""
        if self._body_tree is None and len(self.c.rod_pixels):
            self._body_tree = cKDTree(self.c.rod_pixels)
        return self._body_tree

    def residuals(self, nodes: np.ndarray, dnodes: np.ndarray | None):
        """Residuals [px] of the curve's nodes (N, 3) [m] against this view's samples.

        Returns the residuals (one per sample, then one per node), their Jacobian by the
        parameters when `dnodes` (d nodes / d x, shape (N, 3, n_par)) is given (else None),
        and (u, r_n, dist, foot position along the curve in [0, 1]).
        """
        g = self.geometry(nodes)
        jac = None if dnodes is None else self.jacobian(g, nodes, dnodes)
        return g["res"], jac, (g["u"], g["r_n"], g["dist"], (g["seg"] + g["alpha"]) / g["m"])

    def geometry(self, nodes: np.ndarray) -> dict:
        """The residuals of the nodes (N, 3) [m] and what their Jacobian needs.

        The last result is kept: the checks of the fitted curve ask again for its nodes.
        """
        key = nodes.tobytes()
        if self._last is not None and self._last[0] == key:
            return self._last[1]
        g = self._geometry(nodes)
        self._last = (key, g)
        return g

    def _geometry(self, nodes: np.ndarray, like: dict | None = None) -> dict:
        """`geometry`, computed.

        `like`: the geometry of nodes that project within a tiny fraction of a pixel of
        these (a central difference's step), whose nearest neighbours are kept: each
        sample's nearest node, the overlapped nodes and each node's nearest cover point
        (the tree searches are skipped; the residuals are otherwise those computed afresh).
        """
        u = self.camera.project(nodes)  # (N, 2)
        m = len(u) - 1
        # foot of each sample on the projected polyline: nearest node, then its segments
        if like is None:
            node_tree = cKDTree(u)
            _, j = node_tree.query(self.q)
        else:
            j = like["node"]
        # the two segments at the nearest node (j in [0, m]): starts j - 1 and j, within
        # [0, m - 1]; the foot on each, and the nearer of the two (the first on a tie)
        s0 = np.stack([np.maximum(j - 1, 0), np.minimum(j, m - 1)], 1)  # (n, 2)
        p, e = u[s0], u[s0 + 1] - u[s0]  # (n, 2, 2): candidate, coordinate
        q = self.q[:, None, :]
        al = np.einsum("ncj,ncj->nc", q - p, e) / np.maximum(np.einsum("ncj,ncj->nc", e, e),
                                                               1e-12)
        al = np.clip(al, 0.0, 1.0)
        d = np.linalg.norm(p + al[:, :, None] * e - q, axis=2)
        second = d[:, 1] < np.where(d[:, 0] < np.inf, d[:, 0], np.inf)
        first_ok = d[:, 0] < np.inf
        seg = np.where(second, s0[:, 1], np.where(first_ok, s0[:, 0], 0))
        alpha = np.where(second, al[:, 1], np.where(first_ok, al[:, 0], 0.0))
        foot = (1 - alpha)[:, None] * u[seg] + alpha[:, None] * u[seg + 1]
        diff = foot - self.q
        at_end = ((seg == 0) & (alpha <= 0.0)) | ((seg == m - 1) & (alpha >= 1.0))
        # beyond the ends of the curve lie the samples of the rod's rounded ends, whose
        # normals turn along the rod: their distance across the rod is left out, and their
        # distance along it beyond the curve's end pulls the end out to them (less the
        # rounded end, END_ALLOWANCE: half-width and a pixel, for a curve of known length),
        # so that the curve neither stops short nor, where a view sees a stretch along its
        # epipolar lines, ends anywhere but at the rod's image end
        e = u[seg + 1] - u[seg]
        e /= np.maximum(np.linalg.norm(e, axis=1), 1e-12)[:, None]
        along = np.einsum("ij,ij->i", e, diff)
        allowance = (0.0 if not self.fixed_length else self.end_allowance if self.fixed_start
                     else self.free_end_allowance)
        pull = at_end & (np.abs(along) > allowance)
        # where the curve's projection runs along or across itself (two stretches within
        # overlap_px), the samples there are of the merged profile: their distance across
        # the rod is left out (the curve is held by the cover term and the other views)
        overlap = self.overlapped(u, node_tree) if like is None else like["overlap"]
        if self.ends == "taper":
            # no switch at the ends: a sample's weight falls smoothly to 0 as its foot nears
            # an end of the curve (the rounded end's samples have turning normals), and the
            # tip's place along the rod is one residual of its own (`_tip_row`)
            seg_len = np.linalg.norm(np.diff(u, axis=0), axis=1)
            path = np.concatenate([[0.0], np.cumsum(seg_len)])
            pos = path[seg] + alpha * seg_len[seg]
            to_tip = path[-1] - pos
            ramp = np.minimum(pos, to_tip) / self.taper_px
            free = np.clip(ramp, 0.0, 1.0) * ~overlap[seg]
            # where the weight ramps, its slope by the foot's distance along the curve from
            # the nearer end; that distance changes, to first order over a few pixels, by
            # the end node's move along the curve's end tangent (the foot's own move cancels:
            # the sample is fixed): -e_0 . du_0 from the base, +e_M . du_M to the tip
            out_ramp = np.where((ramp > 0) & (ramp < 1) & ~overlap[seg],
                                np.where(pos <= to_tip, -1.0, 1.0) / self.taper_px, 0.0)
            near_base = pos <= to_tip
            pull = np.zeros(len(seg), dtype=bool)
        else:
            free = (~at_end & ~overlap[seg]).astype(float)
        r_n = np.einsum("ij,ij->i", self.n, diff) * free
        r_t = np.where(pull, along - np.sign(along) * allowance, 0.0)
        # curve to data: nodes farther than `cover` from every sample
        if like is None:
            dist, k = self.tree.query(u)
            target = self.tree.data[k]
            if np.any(overlap) and self.body_tree is not None:
                dist[overlap], kb = self.body_tree.query(u[overlap])
                target[overlap] = self.body_tree.data[kb]
        else:
            target = like["target"]
            dist = np.sqrt(np.sum((u - target) ** 2, axis=1))
        over = np.maximum(dist - self.cover, 0.0)
        # r_n is zero at the ends and r_t elsewhere: one residual per sample
        parts = [r_n + r_t, over]
        out = {"u": u, "m": m, "seg": seg, "alpha": alpha, "e": e, "free": free, "pull": pull,
               "r_n": r_n, "dist": dist, "target": target, "over": over, "node": j,
               "overlap": overlap}
        if self.ends == "taper":
            out["tip"] = self._tip_row(u)
            out["ramp_slope"] = out_ramp * np.einsum("ij,ij->i", self.n, diff)
            out["near_base"] = near_base
            parts.append([out["tip"][0]])
        out["res"] = np.concatenate(parts)
        return out

    def moved_geometries(self, u: np.ndarray, like: dict) -> list[dict]:
        """`_geometry` of B projections of the nodes, each near `like`'s, in one pass.

        `u` (B, N, 2) [px]: the nodes projected by B slightly moved cameras (a central
        difference's steps); `like` the geometry at the unmoved camera, whose nearest
        neighbours are kept (as `_geometry`'s `like`). The same arithmetic as `_geometry`,
        element by element, with the B projections along a leading axis. Returns one
        geometry dict per projection.
        """
        B, n_nodes = u.shape[0], u.shape[1]
        m = n_nodes - 1
        j = like["node"]
        s0 = np.stack([np.maximum(j - 1, 0), np.minimum(j, m - 1)], 1)  # (n, 2)
        p, e = u[:, s0], u[:, s0 + 1] - u[:, s0]  # (B, n, 2, 2)
        q = self.q[None, :, None, :]
        al = np.einsum("bncj,bncj->bnc", q - p, e) / np.maximum(
            np.einsum("bncj,bncj->bnc", e, e), 1e-12)
        al = np.clip(al, 0.0, 1.0)
        d = np.linalg.norm(p + al[..., None] * e - q, axis=3)
        second = d[..., 1] < np.where(d[..., 0] < np.inf, d[..., 0], np.inf)
        first_ok = d[..., 0] < np.inf
        seg = np.where(second, s0[:, 1], np.where(first_ok, s0[:, 0], 0))  # (B, n)
        alpha = np.where(second, al[..., 1], np.where(first_ok, al[..., 0], 0.0))
        rows = np.arange(B)[:, None]
        u0, u1 = u[rows, seg], u[rows, seg + 1]  # (B, n, 2)
        foot = (1 - alpha)[..., None] * u0 + alpha[..., None] * u1
        diff = foot - self.q
        at_end = ((seg == 0) & (alpha <= 0.0)) | ((seg == m - 1) & (alpha >= 1.0))
        e = u1 - u0
        e /= np.maximum(np.linalg.norm(e, axis=2), 1e-12)[..., None]
        along = np.einsum("bij,bij->bi", e, diff)
        allowance = (0.0 if not self.fixed_length else self.end_allowance if self.fixed_start
                     else self.free_end_allowance)
        pull = at_end & (np.abs(along) > allowance)
        overlap = like["overlap"]
        if self.ends == "taper":
            seg_len = np.linalg.norm(np.diff(u, axis=1), axis=2)  # (B, N - 1)
            path = np.concatenate([np.zeros((B, 1)), np.cumsum(seg_len, axis=1)], axis=1)
            pos = path[rows, seg] + alpha * seg_len[rows, seg]
            to_tip = path[:, -1:] - pos
            ramp = np.minimum(pos, to_tip) / self.taper_px
            free = np.clip(ramp, 0.0, 1.0) * ~overlap[seg]
            out_ramp = np.where((ramp > 0) & (ramp < 1) & ~overlap[seg],
                                np.where(pos <= to_tip, -1.0, 1.0) / self.taper_px, 0.0)
            near_base = pos <= to_tip
            pull = np.zeros(seg.shape, dtype=bool)
        else:
            free = (~at_end & ~overlap[seg]).astype(float)
        normal_diff = np.einsum("ij,bij->bi", self.n, diff)
        r_n = normal_diff * free
        r_t = np.where(pull, along - np.sign(along) * allowance, 0.0)
        target = like["target"]
        dist = np.sqrt(np.sum((u - target) ** 2, axis=2))
        over = np.maximum(dist - self.cover, 0.0)
        out = []
        for b in range(B):
            g = {"u": u[b], "m": m, "seg": seg[b], "alpha": alpha[b], "e": e[b],
                 "free": free[b], "pull": pull[b], "r_n": r_n[b], "dist": dist[b],
                 "target": target, "over": over[b], "node": j, "overlap": overlap}
            parts = [r_n[b] + r_t[b], over[b]]
            if self.ends == "taper":
                g["tip"] = self._tip_row(u[b])
                g["ramp_slope"] = out_ramp[b] * normal_diff[b]
                g["near_base"] = near_base[b]
                parts.append([g["tip"][0]])
            g["res"] = np.concatenate(parts)
            out.append(g)
        return out

    def _tip_row(self, u: np.ndarray):
        """The tip's residual [px]: how far the samples run past the curve's projected tip.

        (q - u_tip) . e, the farthest sample q within `tip_reach` of the projected tip u_tip
        along the curve's outward tangent e there, less `tip_offset` (the rounded end's
        samples run on past the rod's end). A maximum of linear functions: continuous in the
        curve. Returns (residual, the sample's index or -1 when none is near: residual 0).
        """
        if self._sample_tree is None:
            self._sample_tree = cKDTree(self.q)
        tip = u[-1]
        e = tip - u[-2]
        length = float(np.linalg.norm(e))
        if not np.isfinite(length) or length == 0:
            return 0.0, -1
        e /= length
        near = self._sample_tree.query_ball_point(tip, self.tip_reach)
        if not near:
            return 0.0, -1
        near = np.asarray(near)
        along = (self.q[near] - tip) @ e
        k = int(np.argmax(along))
        return float(along[k] - self.tip_offset), int(near[k])

    def jacobian(self, g: dict, nodes: np.ndarray, dnodes: np.ndarray) -> np.ndarray:
        """The Jacobian of `geometry`'s residuals by the parameters, (n_samples + N, n_par)."""
        _, J = self.camera.project_jacobian(nodes)  # (N, 2, 3)
        du = J @ dnodes  # pixel derivatives of the nodes, (N, 2, n_par)
        # each sample's residual is w . foot (w the normal where free, the curve's direction
        # where pulled at an end, else 0), foot = (1 - alpha) u[seg] + alpha u[seg + 1]
        w = self.n * g["free"][:, None] + g["e"] * g["pull"][:, None]
        alpha, seg = g["alpha"][:, None], g["seg"]
        js = ((1 - alpha) * w)[:, None, :] @ du[seg] + (alpha * w)[:, None, :] @ du[seg + 1]
        if self.ends == "taper":
            # plus the foot's slide along its segment, w . (u1 - u0) d alpha, with
            # alpha = (q - u0) . e / |e|^2, e = u1 - u0 (nil where alpha is clipped at an end):
            # d alpha = ((q - u0) . de - e . du0 - 2 alpha e . de) / |e|^2, de = du1 - du0
            u = g["u"]
            e = u[seg + 1] - u[seg]
            ee = np.maximum(np.einsum("ij,ij->i", e, e), 1e-12)
            inside = (g["alpha"] > 0.0) & (g["alpha"] < 1.0)
            c = np.where(inside, np.einsum("ij,ij->i", w, e) / ee, 0.0)
            de = du[seg + 1] - du[seg]
            rel = self.q - u[seg] - 2 * g["alpha"][:, None] * e
            dalpha = (rel[:, None, :] @ de - e[:, None, :] @ du[seg])[:, 0]
            js = js + (c[:, None] * dalpha)[:, None, :]
            # plus (n . (foot - q)) d free: the weight's slope times the move of the nearer
            # end along the end tangent (`_geometry`'s "ramp_slope")
            u = g["u"]
            e0 = (u[1] - u[0]) / max(float(np.linalg.norm(u[1] - u[0])), 1e-12)
            em = (u[-1] - u[-2]) / max(float(np.linalg.norm(u[-1] - u[-2])), 1e-12)
            end_move = np.where(g["near_base"][:, None], (e0 @ du[0])[None, :],
                                (em @ du[-1])[None, :])
            js = js + (g["ramp_slope"][:, None] * end_move)[:, None, :]
        with np.errstate(invalid="ignore", divide="ignore"):
            dirn = (g["u"] - g["target"]) / np.maximum(g["dist"], 1e-12)[:, None]
        dirn *= (g["over"] > 0)[:, None]
        jo = dirn[:, None, :] @ du
        rows = [js[:, 0], jo[:, 0]]
        if self.ends == "taper":
            jt = np.zeros((1, du.shape[2]))
            k = g["tip"][1]
            if k >= 0:
                # r = (q - u_M) . e - offset, e = (u_M - u_M-1) / |.|:
                # dr = -e . du_M + (q - u_M) . (I - e e^T) (du_M - du_M-1) / |u_M - u_M-1|
                u = g["u"]
                e = u[-1] - u[-2]
                length = float(np.linalg.norm(e))
                e = e / length
                rel = self.q[k] - u[-1]
                perp = (rel - (rel @ e) * e) / length
                jt[0] = -e @ du[-1] + perp @ (du[-1] - du[-2])
            rows.append(jt)
        return np.vstack(rows)

    @property
    def n_rows(self) -> int:
        """Residual rows for a curve of N nodes: samples, nodes (add N), [the tip]."""
        return len(self.q) + (1 if self.ends == "taper" else 0)

    def overlapped(self, u: np.ndarray, tree: cKDTree | None = None) -> np.ndarray:
        """Whether each projected node (N, 2) [px] lies near another stretch of the curve.

        Two nodes within `overlap_px` are of two stretches when the curve's image path
        between them is longer than OVERLAP_PATH times that reach (it left and came back).
        `tree`: a cKDTree of `u`, when one is at hand.
        """
        tree = cKDTree(u) if tree is None else tree
        pairs = tree.query_pairs(self.overlap_px, output_type="ndarray")
        out = np.zeros(len(u), dtype=bool)
        if len(pairs):
            path = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(u, axis=0),
                                                                   axis=1))])
            far = np.abs(path[pairs[:, 1]] - path[pairs[:, 0]]) > OVERLAP_PATH * self.overlap_px
            out[pairs[far].ravel()] = True
        return out


_BARE: list = []  # (centreline, reach, its bare rod pixels) of the last few, latest last
_N_BARE = 8  # the views of the last few reconstructions (each fit reuses them)


def _bare_body(centreline: Centreline2D, reach: float) -> np.ndarray:
    """The rod pixels farther than `reach` [px] from every centreline sample, (k, 2) [px].

    They depend on the centreline alone and are kept for the last few centrelines, so that
    the fits of one reconstruction (quick pass, full fit, a second growth) find them once.
    """
    for c, r, bare in _BARE:
        if c is centreline and r == reach:
            return bare
    pixels = centreline.rod_pixels
    if len(pixels):
        # the nearest sample within `reach`: none found (distance inf) is a bare pixel
        near = cKDTree(centreline.points).query(pixels, distance_upper_bound=reach)[0]
        pixels = pixels[near > reach]
    _BARE.append((centreline, reach, pixels))
    del _BARE[:-_N_BARE]
    return pixels


CALIBRATION_STEP = 1e-6
"""Relative step of the central differences in the calibration parameters."""


def calibration_jacobian(cameras, views: list, nodes: np.ndarray, rows=None):
    """d(every view's residual rows)/d(calibration vector) at the nodes, and its covariance.

    The views' rows stacked in order (each `ViewResiduals.n_rows` plus one a node), shape
    (rows, n_calibration) [px per parameter unit], by central differences of each camera's
    parameters (`CameraSet.calibration_vector`), only its own view's rows changing; and the
    calibration's covariance (`CameraSet.covariance`). None when the cameras carry none.
    `rows(v, geometry)`, if given, makes view v's rows from its `geometry` (default its
    ``"res"``).
    """
    cov = getattr(cameras, "covariance", None)
    if cov is None:
        return None
    c0 = cameras.calibration_vector()
    names = cameras.calibration_names()
    offsets = np.cumsum([0] + [v.n_rows + len(nodes) for v in views])
    D = np.zeros((offsets[-1], len(c0)))
    # each camera's slice of the calibration vector: a step in it moves that camera alone
    owner = [cameras.names.index(name.rsplit(".", 1)[0]) for name in names]
    first = {v: owner.index(v) for v in set(owner)}
    # the steps move the projections by ~1e-6 px: each view's nearest neighbours at the
    # unmoved cameras are kept (`ViewResiduals._geometry`'s `like`)
    base = [view.geometry(nodes) for view in views]
    steps = np.array([CALIBRATION_STEP * max(abs(c), 1.0) for c in c0])
    for v, view in enumerate(views):
        mine = [j for j in range(len(names)) if owner[j] == v]
        # every step of this camera's parameters, + then -, projected at once
        u = []
        for j in mine:
            for sign in (1.0, -1.0):
                c = c0.copy()
                c[j] += sign * steps[j]
                u.append(_camera_with_parameters(cameras[v], c[first[v]:]).project(nodes))
        moved = view.moved_geometries(np.array(u), base[v])
        for i, j in enumerate(mine):
            plus, minus = (g["res"] if rows is None else rows(v, g)
                           for g in moved[2 * i:2 * i + 2])
            D[offsets[v]:offsets[v + 1], j] = (plus - minus) / (2 * steps[j])
    return D, np.asarray(cov, dtype=float)


def _camera_with_parameters(camera, x: np.ndarray):
    """The camera with its calibration parameters from the start of `x`.

    `x` begins with the camera's own slice of `CameraSet.calibration_vector` (fx, fy, cx,
    cy, its distortion coefficients, the Rodrigues vector, t); the same camera as
    ``CameraSet.with_calibration_vector(...)[v]`` makes, without building the whole set and
    without `CameraModel`'s checks of its input (the values are a valid camera's, a step
    apart: finite, R a rotation by construction).
    """
    import cv2

    n_dist = camera.dist.size
    fx, fy, cx, cy = x[:4]
    rvec, t = x[4 + n_dist:7 + n_dist], x[7 + n_dist:10 + n_dist]
    moved = object.__new__(type(camera))
    moved.__dict__.update(camera.__dict__)
    moved.__dict__.update(
        K=np.array([[fx, camera.K[0, 1], cx], [0.0, fy, cy], [0.0, 0.0, 1.0]]),
        dist=np.array(x[4:4 + n_dist], dtype=float), R=cv2.Rodrigues(rvec)[0],
        t=np.array(t, dtype=float))
    return moved
