"""Render the rod as a tube seen by a camera: exact perspective, shading, blur, sensor noise.

The tube is the set of points within `radius` of the centreline (the swept sphere, which for
a smooth centreline is the swept circle): the centreline is resampled densely with a cubic
spline and each ray is intersected with the capsules (cylinder + end spheres) of the nearby
segments; the nearest hit along the ray wins, so the rod hides itself where it crosses. Rays
come from undistorting each (sub)pixel with OpenCV's distortion model, so the image matches
`cv2.projectPoints` exactly.

The radius may change along the rod (a rod of sections, a taper): one radius a centreline
point, interpolated linearly in arc length onto the dense samples; each capsule takes the
mean of its ends' (a step is drawn as a change over one dense segment, a fraction of the
radius long).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from sim._camera import Camera


@dataclass(frozen=True)
class RenderOptions:
    """How images are rendered; intensities are fractions of the sensor's full scale.

    Parameters
    ----------
    supersampling : int
        Subsamples per pixel side (anti-aliasing by a box filter of s x s rays).
    blur_sigma : float
        Defocus blur, standard deviation of a Gaussian [px]; 0 for none.
    noise : bool
        Poisson-Gaussian sensor noise (shot noise of `full_well` electrons at full scale
        plus Gaussian read noise), then 8-bit quantisation. False: quantisation only.
    full_well : float
        Electrons at full scale [e-] (the gain is full_well / 255 e- per grey level).
    read_noise : float
        Read noise standard deviation [e-].
    background : float
        Background level (fraction of full scale).
    background_gradient : tuple of float
        Change of the background level across the image's width and height.
    background_texture : float
        Amplitude of a smooth random texture on the background (fraction of full scale).
    texture_seed : int
        Seed of the background texture (the same texture for every image).
    rod_albedo : float
        Brightness of the rod facing the camera (Lambert term with light along the camera
        axis: intensity = albedo (ambient + (1 - ambient) cos) + specular cos^shininess).
    ambient, specular, shininess : float
        Shading terms (see `rod_albedo`).
    clamp : bool
        Draw the clamp as a block at the base (x in [-clamp_size[0], 0], |y|, |z| <= half
        of clamp_size[1:] in the world frame).
    clamp_size : tuple of float
        Block size along x, y, z [m].
    clamp_albedo : float
        Brightness of the clamp.
    silhouette : bool
        A binary image instead (a segmentation mask, or a thresholded X-ray): 255 where at
        least half of a pixel's s x s subsamples hit the rod (or the clamp), 0 elsewhere.
        Shading, background, blur and noise do not apply.
    """

    supersampling: int = 4
    blur_sigma: float = 0.7
    noise: bool = True
    full_well: float = 6000.0
    read_noise: float = 5.0
    background: float = 0.12
    background_gradient: tuple[float, float] = (0.0, 0.0)
    background_texture: float = 0.0
    texture_seed: int = 0
    rod_albedo: float = 0.8
    ambient: float = 0.15
    specular: float = 0.1
    shininess: float = 20.0
    clamp: bool = False
    clamp_size: tuple[float, float, float] = (0.02, 0.02, 0.02)
    clamp_albedo: float = 0.4
    silhouette: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.supersampling, int) or not 1 <= self.supersampling <= 16:
            raise ValueError("RenderOptions.supersampling: expected a whole number in [1, 16],"
                             f" got {self.supersampling!r}")
        for name in ("blur_sigma", "read_noise", "background_texture", "ambient", "specular"):
            if not float(getattr(self, name)) >= 0:
                raise ValueError(f"RenderOptions.{name}: expected a number >= 0,"
                                 f" got {getattr(self, name)!r}")
        for name in ("full_well", "shininess"):
            if not float(getattr(self, name)) > 0:
                raise ValueError(f"RenderOptions.{name}: expected a number > 0,"
                                 f" got {getattr(self, name)!r}")
        for name in ("background", "rod_albedo", "clamp_albedo"):
            if not 0 <= float(getattr(self, name)) <= 1:
                raise ValueError(f"RenderOptions.{name}: expected a fraction in [0, 1],"
                                 f" got {getattr(self, name)!r}")


def resample_centerline(centerline: npt.ArrayLike, spacing: float) -> np.ndarray:
    """Resample a polyline densely along a cubic spline through its points.

    Parameters
    ----------
    centerline : array_like, shape (n, 3)
        Points ordered from the clamp to the tip [m], n >= 2.
    spacing : float
        Largest distance between consecutive output points [m].

    Returns
    -------
    np.ndarray, shape (m, 3)
        Points on the spline through the input points (chord-length parametrised;
        a straight line for n = 2), equally spaced in the parameter.
    """
    from scipy.interpolate import CubicSpline

    pts = np.asarray(centerline, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2:
        raise ValueError(f"centerline: expected shape (n, 3) with n >= 2, got shape {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError("centerline: expected finite coordinates, got NaN or inf")
    chord = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    keep = np.concatenate([[True], chord > 0])
    pts, chord = pts[keep], chord[chord > 0]
    if len(pts) < 2:
        raise ValueError("centerline: expected at least two distinct points")
    u = np.concatenate([[0.0], np.cumsum(chord)])
    m = int(np.ceil(u[-1] / spacing)) + 1
    uu = np.linspace(0, u[-1], m)
    if len(pts) == 2:
        return pts[0] + np.outer(uu / u[-1], pts[1] - pts[0])
    return CubicSpline(u, pts, bc_type="not-a-knot")(uu)


def _background(camera: Camera, options: RenderOptions) -> np.ndarray:
    w, h = camera.image_size
    img = np.full((h, w), options.background, dtype=np.float32)
    gx, gy = options.background_gradient
    if gx or gy:
        img += (gx * (np.arange(w, dtype=np.float32) / (w - 1) - 0.5))[None, :]
        img += (gy * (np.arange(h, dtype=np.float32) / (h - 1) - 0.5))[:, None]
    if options.background_texture:
        import cv2

        rng = np.random.default_rng(options.texture_seed)
        coarse = rng.standard_normal((h // 32 + 2, w // 32 + 2)).astype(np.float32)
        img += options.background_texture * cv2.resize(coarse, (w, h),
                                                        interpolation=cv2.INTER_CUBIC)
    return img


def _subsample_rays(camera: Camera, pixels: np.ndarray, s: int) -> np.ndarray:
    """Unit world rays of the s x s subsamples of each pixel, shape (n, s*s, 3).

    The subsample offsets are mapped through the exact undistortion at the pixel centre and
    its Jacobian (the map is smooth: the second-order error is far below 1e-6 px).
    """
    if s == 1:
        norm = camera.normalized_from_pixels(pixels)[:, None, :]
    else:
        centre, jac = camera.normalized_from_pixels(pixels, with_jacobian=True)
        off = (np.arange(s) + 0.5) / s - 0.5
        ox, oy = np.meshgrid(off, off)
        offsets = np.stack([ox.ravel(), oy.ravel()], axis=1)  # (s*s, 2) [px]
        norm = centre[:, None, :] + np.einsum("nij,kj->nki", jac, offsets)
    d = np.concatenate([norm, np.ones(norm.shape[:2] + (1,))], axis=2) @ camera.R
    return d / np.linalg.norm(d, axis=2, keepdims=True)


def _dot(p: tuple, q: tuple) -> np.ndarray:
    return p[0] * q[0] + p[1] * q[1] + p[2] * q[2]


def _capsule_hits(o: np.ndarray, u: tuple, a: tuple, axis: tuple, length: np.ndarray,
                  radius) -> np.ndarray:
    """Distance along unit rays o + lam u to their first hit of capsules (inf: a miss).

    Arrays are given by components (structure of arrays, each of shape (m,)).

    Parameters
    ----------
    o : (3,) ray origin [m]; u : unit directions; a : segment starts [m]; axis : unit
    segment directions; length : segment lengths [m]; radius : capsule radius [m] (one, or
    one a segment).
    """
    r2 = radius * radius
    w = (o[0] - a[0], o[1] - a[1], o[2] - a[2])
    ua = _dot(u, axis)
    wa = _dot(w, axis)
    uw = _dot(u, w)
    ww = _dot(w, w)
    # cylinder: |w_perp + lam u_perp|^2 = r^2
    qa = 1.0 - ua * ua
    qb = uw - ua * wa
    qc = ww - wa * wa - r2
    disc = qb * qb - qa * qc
    with np.errstate(invalid="ignore", divide="ignore"):
        lam = (-qb - np.sqrt(disc)) / qa
    h = wa + lam * ua
    lam = np.where((disc >= 0) & (h >= 0) & (h <= length), lam, np.inf)
    # sphere at the start: |w + lam u|^2 = r^2
    dc = uw * uw - (ww - r2)
    with np.errstate(invalid="ignore"):
        lam = np.minimum(lam, np.where(dc >= 0, -uw - np.sqrt(dc), np.inf))
    # sphere at the end: w_end = w - length axis
    ue = uw - length * ua
    we = ww - 2 * length * wa + length * length
    de = ue * ue - (we - r2)
    with np.errstate(invalid="ignore"):
        lam = np.minimum(lam, np.where(de >= 0, -ue - np.sqrt(de), np.inf))
    return np.where(lam > 0, lam, np.inf)


RAY_CHUNK = 2048
"""Pixels whose subsample rays are made at a time (each pixel's rays do not depend on the
others: the chunk only keeps the temporaries in cache)."""

PAIR_CHUNK = 32768
"""(subsample, segment) pairs intersected at a time: the capsule test's dozens of temporary
arrays then stay in the processor's cache (each pair's result does not depend on the chunk)."""


def _pair_hits(o: np.ndarray, rays: np.ndarray, sub: np.ndarray, segq: np.ndarray,
               dense: np.ndarray, seg_axis: np.ndarray, seg_len: np.ndarray,
               radius) -> np.ndarray:
    """`_capsule_hits` of each pair (ray rays[sub[i]], segment segq[i]), shape (q,) [m].

    rays (n, 3) unit directions; dense (m + 1, 3) the segments' starts [m]; seg_axis (m, 3)
    unit directions; seg_len (m,) [m]; radius one [m] or one a dense point (m + 1,), each
    capsule taking the mean of its ends'.
    """
    rays_t, dense_t, axis_t = (np.ascontiguousarray(a.T) for a in (rays, dense, seg_axis))
    seg_radius = None if isinstance(radius, float) else 0.5 * (radius[:-1] + radius[1:])
    lam = np.empty(len(sub))
    for start in range(0, len(sub), PAIR_CHUNK):
        part = slice(start, start + PAIR_CHUNK)
        sq = segq[part]
        lam[part] = _capsule_hits(o, tuple(np.take(rays_t, sub[part], axis=1)),
                                  tuple(np.take(dense_t, sq, axis=1)),
                                  tuple(np.take(axis_t, sq, axis=1)), seg_len[sq],
                                  radius if seg_radius is None else seg_radius[sq])
    return lam


def _box_hits(o: np.ndarray, u: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """Slab intersection of rays o + lam u with an axis-aligned box: (lam (m,), normal (m, 3))."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (lo - o) / u
        t2 = (hi - o) / u
    tmin = np.minimum(t1, t2)
    tmax = np.maximum(t1, t2)
    enter = np.max(tmin, axis=1)
    leave = np.min(tmax, axis=1)
    hit = (enter <= leave) & (enter > 0)
    axis = np.argmax(tmin, axis=1)
    normal = np.zeros_like(u)
    normal[np.arange(len(u)), axis] = -np.sign(u[np.arange(len(u)), axis])
    return np.where(hit, enter, np.inf), normal


def _shade(cos: np.ndarray, albedo: float, options: RenderOptions) -> np.ndarray:
    cos = np.clip(cos, 0.0, 1.0)
    return (albedo * (options.ambient + (1 - options.ambient) * cos)
            + options.specular * cos**options.shininess)


def _band(camera: Camera, dense: np.ndarray, radius):
    """(pixel ids (p,), pair pixel index (q,), pair segment index (q,)) near the projected rod."""
    w, h = camera.image_size
    uv = camera.project(dense)
    depth = camera.to_camera(dense)[:, 2]
    if np.any(~(depth > 0)):
        raise ValueError("centerline: expected every point in front of the camera, got a point"
                         f" at depth {depth.min():.4g} m")
    rpx = camera.K[0, 0] * radius / depth * 1.1 + 0.5  # projected radius + distortion margin
    a, b = uv[:-1], uv[1:]
    ra = np.maximum(rpx[:-1], rpx[1:])
    lo = np.floor(np.minimum(a, b) - ra[:, None]).astype(int)
    hi = np.ceil(np.maximum(a, b) + ra[:, None]).astype(int)
    lo = np.clip(lo, 0, [w - 1, h - 1])
    hi = np.clip(hi, -1, [w - 1, h - 1])
    bw = np.maximum(hi[:, 0] - lo[:, 0] + 1, 0)
    bh = np.maximum(hi[:, 1] - lo[:, 1] + 1, 0)
    count = bw * bh
    seg = np.repeat(np.arange(len(a)), count)
    local = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    px = lo[seg, 0] + local % bw[seg]
    py = lo[seg, 1] + local // bw[seg]
    # keep the pairs whose pixel lies near the projected segment
    ab = b[seg] - a[seg]
    ap = np.stack([px, py], axis=1) - a[seg]
    tt = np.clip(np.einsum("ij,ij->i", ap, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab),
                                                            1e-12), 0, 1)
    dist = np.linalg.norm(ap - tt[:, None] * ab, axis=1)
    near = dist <= ra[seg] + 0.75  # + the subsamples' reach
    seg, ids = seg[near], (py * w + px)[near]
    pixel_ids, pair_pixel = np.unique(ids, return_inverse=True)
    return pixel_ids, pair_pixel, seg


def render_radiance(camera: Camera, centerline: npt.ArrayLike, radius: float | npt.ArrayLike,
                    options: RenderOptions | None = None) -> np.ndarray:
    """The noise-free, unblurred image of the rod (float32, fractions of full scale).

    Parameters
    ----------
    camera : Camera
    centerline : array_like, shape (n, 3)
        Centreline in the world frame [m], ordered from the clamp to the tip.
    radius : float or array_like, shape (n,)
        Rod radius [m], or one a centreline point (a radius that changes along the rod).
    options : RenderOptions or None

    Returns
    -------
    np.ndarray, shape (height, width), float32
    """
    return _radiance(camera, centerline, radius, options)[0]


def radius_along(rod, centerline: npt.ArrayLike) -> float | np.ndarray:
    """The radius to draw `rod` with along `centerline`: a float, or one a point [m].

    A uniform rod's radius; on a rod of sections or a taper, `Rod.radius_at` of each point's
    arc length from the first (the chords' sum, at most the rod's length).
    """
    if rod.uniform:
        return rod.radius
    pts = np.asarray(centerline, dtype=float)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    return rod.radius_at(np.clip(s, 0.0, rod.length))


def _radii(radius, n: int) -> np.ndarray | float:
    """`radius` checked: a float, or one radius a centreline point, shape (n,) [m]."""
    r = np.asarray(radius, dtype=float) if not isinstance(radius, str) else None
    if r is not None and r.ndim == 0 and float(r) > 0:
        return float(r)
    if r is None or r.shape != (n,) or not np.all(r > 0):
        raise ValueError(f"radius: expected a number > 0 or one a centreline point ({n}), all "
                         f"> 0 [m], got {radius!r}")
    return r


def _radiance(camera: Camera, centerline, radius, options: RenderOptions | None):
    """`render_radiance` and the box (x0, y0, x1, y1) of the pixels drawn (None: none)."""
    options = options or RenderOptions()
    pts = np.asarray(centerline, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2:
        raise ValueError(f"centerline: expected shape (n, 3) with n >= 2, got shape {pts.shape}")
    radius = _radii(radius, len(pts))
    chords = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    length = np.sum(chords)
    smallest = float(np.min(radius))
    spacing = float(np.clip(smallest, length / 4000, length / 100)) if length > 0 else smallest
    dense = resample_centerline(pts, spacing)
    if not isinstance(radius, float):  # the radius at the dense points, by arc length
        s_pts = np.concatenate([[0.0], np.cumsum(chords)])
        s_dense = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0),
                                                                  axis=1))])
        s_dense *= s_pts[-1] / s_dense[-1] if s_dense[-1] > 0 else 1.0
        radius = np.interp(s_dense, s_pts, radius)
    if options.silhouette:  # coverage: 1 for a subsample that hits, 0 for one that misses
        img = np.zeros((camera.height, camera.width), dtype=np.float32)
    else:
        img = _background(camera, options)
    w = camera.width
    pixel_ids, pair_pixel, seg = _band(camera, dense, radius)
    if options.clamp:
        cpix = _clamp_pixels(camera, options)
        merged = np.union1d(pixel_ids, cpix)
        pair_pixel = np.searchsorted(merged, pixel_ids[pair_pixel])
        pixel_ids = merged
    if len(pixel_ids) == 0:
        return img, None
    s = options.supersampling
    ns = s * s
    pixels = np.stack([pixel_ids % w, pixel_ids // w], axis=1).astype(float)
    rays = np.concatenate([_subsample_rays(camera, pixels[i:i + RAY_CHUNK], s)  # (p, ns, 3)
                           for i in range(0, len(pixels), RAY_CHUNK)])
    o = camera.center
    # every (pair, subsample): the ray of that subsample of the pair's pixel, and the segment
    sub = (pair_pixel[:, None] * ns + np.arange(ns)[None, :]).ravel()
    segq = np.repeat(seg, ns)
    flat = rays.reshape(-1, 3)
    seg_axis = dense[1:] - dense[:-1]
    seg_len = np.sqrt(np.einsum("ij,ij->i", seg_axis, seg_axis))
    seg_axis /= seg_len[:, None]
    lam = _pair_hits(o, flat, sub, segq, dense, seg_axis, seg_len, radius)
    best = np.full(len(flat), np.inf)
    np.minimum.at(best, sub, lam)
    # the segment giving the nearest hit of each subsample (self-occlusion)
    win = np.isfinite(lam) & (lam == best[sub])
    hit_sub, hit_seg = sub[win], segq[win]
    hit_sub, first = np.unique(hit_sub, return_index=True)
    hit_seg = hit_seg[first]
    value = np.repeat(img.ravel()[pixel_ids], ns).astype(float)
    p = o + best[hit_sub, None] * flat[hit_sub]
    a, b = dense[hit_seg], dense[hit_seg + 1]
    ab = b - a
    tt = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.einsum("ij,ij->i", ab, ab), 0, 1)
    normal = p - (a + tt[:, None] * ab)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    cos = -np.einsum("ij,ij->i", normal, flat[hit_sub])
    value[hit_sub] = 1.0 if options.silhouette else _shade(cos, options.rod_albedo, options)
    if options.clamp:
        lo = np.array([-options.clamp_size[0], -options.clamp_size[1] / 2,
                       -options.clamp_size[2] / 2])
        hi = np.array([0.0, options.clamp_size[1] / 2, options.clamp_size[2] / 2])
        boxes = [_box_hits(o, flat[i:i + PAIR_CHUNK], lo, hi)
                 for i in range(0, len(flat), PAIR_CHUNK)]  # chunked as the capsules
        lam_c = np.concatenate([lam for lam, _ in boxes])
        n_c = np.concatenate([normal for _, normal in boxes])
        front = lam_c < best
        cos_c = -np.einsum("ij,ij->i", n_c[front], flat[front])
        value[front] = 1.0 if options.silhouette else _shade(cos_c, options.clamp_albedo,
                                                             options)
    img.ravel()[pixel_ids] = value.reshape(-1, ns).mean(axis=1)
    rows, cols = pixel_ids // w, pixel_ids % w
    return img, (int(cols.min()), int(rows.min()), int(cols.max()), int(rows.max()))


def _clamp_pixels(camera: Camera, options: RenderOptions) -> np.ndarray:
    sx, sy, sz = options.clamp_size
    corners = np.array([[x, y, z] for x in (-sx, 0) for y in (-sy / 2, sy / 2)
                        for z in (-sz / 2, sz / 2)])
    uv = camera.project(corners)
    if not np.all(np.isfinite(uv)):
        return np.zeros(0, dtype=int)
    w, h = camera.image_size
    x0, y0 = np.clip(np.floor(uv.min(axis=0)).astype(int) - 2, 0, [w - 1, h - 1])
    x1, y1 = np.clip(np.ceil(uv.max(axis=0)).astype(int) + 2, 0, [w - 1, h - 1])
    yy, xx = np.mgrid[y0:y1 + 1, x0:x1 + 1]
    return (yy * w + xx).ravel()


def finish_image(img: np.ndarray, options: RenderOptions, rng: np.random.Generator,
                 roi: tuple[int, int, int, int] | None = None) -> np.ndarray:
    """Defocus blur, Poisson-Gaussian sensor noise and 8-bit quantisation.

    Parameters
    ----------
    img : np.ndarray, shape (height, width), float
        Irradiance as a fraction of full scale.
    options : RenderOptions
    rng : numpy.random.Generator
        Source of the noise.
    roi : (x0, y0, x1, y1) or None
        Only this region needs blurring (the rest is smooth background).

    Returns
    -------
    np.ndarray, shape (height, width), uint8
    """
    import cv2

    img = np.asarray(img, dtype=np.float32)
    if options.blur_sigma > 0:
        sigma = options.blur_sigma
        if roi is None:
            img = cv2.GaussianBlur(img, (0, 0), sigma, borderType=cv2.BORDER_REPLICATE)
        else:
            pad = int(np.ceil(4 * sigma)) + 1
            h, w = img.shape
            x0, y0 = max(roi[0] - 2 * pad, 0), max(roi[1] - 2 * pad, 0)
            x1, y1 = min(roi[2] + 2 * pad, w - 1), min(roi[3] + 2 * pad, h - 1)
            part = cv2.GaussianBlur(img[y0:y1 + 1, x0:x1 + 1], (0, 0), sigma,
                                    borderType=cv2.BORDER_REPLICATE)
            # keep the part that the cut does not affect (at the image's border the cut is
            # the border, replicated as by a blur of the whole image)
            a0 = 0 if x0 == 0 else pad
            b0 = 0 if y0 == 0 else pad
            a1 = part.shape[1] - (0 if x1 == w - 1 else pad)
            b1 = part.shape[0] - (0 if y1 == h - 1 else pad)
            img = img.copy()
            img[y0 + b0:y0 + b1, x0 + a0:x0 + a1] = part[b0:b1, a0:a1]
    scale = 255.0
    if options.noise:
        mean = np.maximum(img, np.float32(0))
        mean *= np.float32(options.full_well)  # [e-]
        # shot noise (Poisson) plus read noise (normal): where the mean exceeds 100 e- the
        # Poisson law is drawn from its normal limit (skewness 1/sqrt(mean) < 0.1, below one
        # grey level), so the sum is one normal of variance mean + read^2; exact below
        dn = mean + np.float32(options.read_noise**2)
        np.sqrt(dn, out=dn)
        dn *= rng.standard_normal(img.shape, dtype=np.float32)
        dn += mean
        low = mean < 100
        if np.any(low):
            m = mean[low]
            dn[low] = (rng.poisson(m).astype(np.float32) + np.float32(options.read_noise)
                       * rng.standard_normal(m.shape, dtype=np.float32))
        dn *= np.float32(scale / options.full_well)
    else:
        dn = img * np.float32(scale)
    np.rint(dn, out=dn)
    return np.clip(dn, 0, 255, out=dn).astype(np.uint8)


def render_rod(camera: Camera, centerline: npt.ArrayLike, radius: float | npt.ArrayLike,
               options: RenderOptions | None = None,
               rng: np.random.Generator | int | None = 0) -> np.ndarray:
    """One camera's 8-bit image of the rod.

    Parameters
    ----------
    camera : Camera
    centerline : array_like, shape (n, 3)
        Centreline in the world frame [m], ordered from the clamp to the tip.
    radius : float or array_like, shape (n,)
        Rod radius [m], or one a centreline point (a radius that changes along the rod).
    options : RenderOptions or None
    rng : numpy.random.Generator or int
        Noise source or its seed.

    Returns
    -------
    np.ndarray, shape (height, width), uint8
    """
    options = options or RenderOptions()
    return finish_rod_image(*_radiance(camera, centerline, radius, options), options,
                            np.random.default_rng(rng))


def finish_rod_image(img: np.ndarray, roi, options: RenderOptions,
                     rng: np.random.Generator) -> np.ndarray:
    """The 8-bit image from a rod's radiance and drawn box (`rod_radiances`), as `render_rod`.

    `img` is not changed (a cached radiance can be finished with many noise draws).
    """
    if options.silhouette:
        return np.where(img >= 0.5, np.uint8(255), np.uint8(0))
    if options.background_gradient != (0.0, 0.0) or options.background_texture:
        roi = None  # blur the whole (non-uniform) background
    elif roi is None:
        roi = (0, 0, 0, 0)  # nothing drawn: uniform background, nothing to blur
    return finish_image(img, options, rng, roi=roi)


def render_views(rig, centerline: npt.ArrayLike, radius: float | npt.ArrayLike,
                 options: RenderOptions | None = None, seed: int = 0,
                 radiances: list | None = None) -> list[np.ndarray]:
    """One image of the rod per camera of the rig.

    Parameters
    ----------
    rig : Rig
    centerline : array_like, shape (n, 3)
        Centreline in the world frame [m], ordered from the clamp to the tip.
    radius : float or array_like, shape (n,)
        Rod radius [m], or one a centreline point (a radius that changes along the rod).
    options : RenderOptions or None
    seed : int
        Seed of the sensor noise: one `numpy.random.default_rng(seed)` drawn from camera
        after camera, in the rig's order (so a rig's first two images equal
        `render_stereo`'s pair of a rig with those two cameras).
    radiances : list, optional
        `rod_radiances` of the same rig, centreline, radius and options (None: computed
        here); the noise is drawn on them.

    Returns
    -------
    list of np.ndarray, shape (height, width), uint8
        In the order of ``rig.cameras`` (names ``rig.names``).
    """
    options = options or RenderOptions()
    if radiances is None:
        radiances = rod_radiances(rig, centerline, radius, options)
    rng = np.random.default_rng(seed)
    return [finish_rod_image(img, roi, options, rng) for img, roi in radiances]


def rod_radiances(rig, centerline: npt.ArrayLike, radius: float | npt.ArrayLike,
                  options: RenderOptions | None = None) -> list:
    """Every camera's noise-free radiance of the rod and the box of the pixels drawn.

    What `render_views` draws its noise on: ``render_views(..., radiances=...)`` with the
    same rig, centreline, radius and options gives the same images, so that the images of
    one shape under many noise seeds are rendered once. Returns a list, in the rig's camera
    order, of (radiance (height, width) float32, read-only; (x0, y0, x1, y1) or None).
    """
    out = []
    for cam in rig.cameras:
        img, roi = _radiance(cam, centerline, radius, options or RenderOptions())
        img.flags.writeable = False
        out.append((img, roi))
    return out


def render_stereo(rig, centerline: npt.ArrayLike, radius: float | npt.ArrayLike,
                  options: RenderOptions | None = None, seed: int = 0):
    """The stereo pair of the rod: the images of ``rig.left`` and ``rig.right``.

    Parameters
    ----------
    rig : Rig
    centerline : array_like, shape (n, 3)
        Centreline in the world frame [m], ordered from the clamp to the tip.
    radius : float or array_like, shape (n,)
        Rod radius [m], or one a centreline point (a radius that changes along the rod).
    options : RenderOptions or None
    seed : int
        Seed of the sensor noise (`numpy.random.default_rng(seed)`, left then right).

    Returns
    -------
    left, right : np.ndarray, shape (height, width), uint8
    """
    rng = np.random.default_rng(seed)
    return (render_rod(rig.left, centerline, radius, options, rng),
            render_rod(rig.right, centerline, radius, options, rng))
