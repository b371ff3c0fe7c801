"""`rodload estimate --plot FILE.png`: one picture of a single estimate, to check it by eye.

The points and the fitted shape in 3D; for an estimate from images, every view with the
rod's centreline samples and the fitted curve projected into it; the six wrench components
with their 95 % intervals. Drawn with matplotlib (imported only here, only when asked).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rodload_cli._common import CliError, check_output_file

DPI = 100
"""The figure's resolution: 12 x 8 inches, 1200 x 800 pixels at most."""


@dataclass
class View:
    """One camera's image, the rod's samples in it and the fitted curve projected [px]."""

    name: str
    image: np.ndarray
    samples: np.ndarray
    curve: np.ndarray


@dataclass
class EstimatePicture:
    """What `estimate_png` draws.

    Attributes
    ----------
    force, moment, force_std, moment_std : array_like, shape (3,)
        The tip wrench and its standard deviations [N, N m].
    method : str
    points : ndarray, shape (n, 3), optional
        The measured (or reconstructed) points [m].
    fitted : ndarray, shape (m, 3), optional
        The rod model's centreline under the estimate [m].
    fitted_label : str
    views : list of View
    title : str
    """

    force: np.ndarray
    moment: np.ndarray
    force_std: np.ndarray
    moment_std: np.ndarray
    method: str
    points: np.ndarray | None = None
    fitted: np.ndarray | None = None
    fitted_label: str = "the rod model under the estimate"
    views: list = field(default_factory=list)
    title: str = ""


def check_plot_path(path: str | None, inputs=()) -> Path | None:
    """The --plot file, checked before any work: a new .png file in a writable folder."""
    if path is None:
        return None
    if Path(path).suffix.lower() != ".png":
        raise CliError(f"--plot: expected a file name ending in .png, got {path}")
    return check_output_file(path, "--plot", inputs=inputs)


def model_centreline(rod, force, moment, gravity, position, direction) -> np.ndarray | None:
    """The Kirchhoff rod's centreline under the estimated tip wrench, 101 points [m].

    None if it cannot be integrated: the clamp pose unknown, or the shooting does not
    converge.
    """
    import rodload

    position = (0.0, 0.0, 0.0) if position is None else position  # docs/conventions.md
    if direction is None:
        direction = (1.0, 0.0, 0.0)
    if isinstance(position, str) or isinstance(direction, str):
        return None
    try:
        shape = rodload.kirchhoff_shape_from_tip_wrench(
            rod, force, moment, gravity, clamp_position=position, clamp_direction=direction)
    except (ValueError, rodload.DidNotConverge):
        return None
    return shape.positions(np.linspace(0.0, rod.length, 101))


def estimate_png(pic: EstimatePicture) -> bytes:
    """The PNG bytes of the estimate's picture (1200 x 800 px at most)."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    views = pic.views
    fig = plt.figure(figsize=(12, 8 if views else 5), dpi=DPI)
    rows = 2 if views else 1
    grid = fig.add_gridspec(rows, max(len(views), 1) * 2, height_ratios=[1.0] * rows)
    for k, view in enumerate(views):
        _view_panel(fig.add_subplot(grid[0, 2 * k:2 * k + 2]), view)
    bottom = rows - 1
    half = max(len(views), 1)
    ax3 = fig.add_subplot(grid[bottom, :half], projection="3d")
    _shape_panel(ax3, pic)
    right = grid[bottom, half:].subgridspec(1, 2, wspace=0.45)
    _wrench_panel(fig.add_subplot(right[0, 0]), pic.force, pic.force_std, ("fx", "fy", "fz"),
                  "force [N]", 1.0)
    _wrench_panel(fig.add_subplot(right[0, 1]), pic.moment, pic.moment_std,
                  ("mx", "my", "mz"), "moment [mN m]", 1e3)
    fig.suptitle(pic.title or f"rodload estimate, method {pic.method}", fontsize=11)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()


def _view_panel(ax, view: View) -> None:
    ax.imshow(view.image, cmap="gray", vmin=0, vmax=255)
    if len(view.samples):
        ax.plot(view.samples[:, 0], view.samples[:, 1], ".", ms=1.5, color="tab:orange",
                label=f"centreline samples ({len(view.samples)})")
    if view.curve is not None and len(view.curve):
        ax.plot(view.curve[:, 0], view.curve[:, 1], "--", lw=1.0, color="tab:cyan",
                label="fitted curve, projected")
    pts = [p for p in (view.samples, view.curve) if p is not None and len(p)]
    if pts:  # zoom on the rod, with a margin of a tenth of its extent
        allp = np.concatenate(pts)
        lo, hi = allp.min(0), allp.max(0)
        pad = 0.1 * (hi - lo).max() + 20
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(hi[1] + pad, lo[1] - pad)  # image rows grow downwards
    ax.set_title(f"view {view.name} [px]", fontsize=10)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, -0.06), ncol=2,
              frameon=False)
    ax.tick_params(labelsize=7)


def _shape_panel(ax, pic: EstimatePicture) -> None:
    spans = []
    if pic.points is not None:
        p = 1e3 * np.asarray(pic.points)
        ax.plot(p[:, 0], p[:, 1], p[:, 2], ".", ms=3, color="black",
                label=f"points ({len(p)})")
        spans.append(p)
    if pic.fitted is not None:
        f = 1e3 * np.asarray(pic.fitted)
        ax.plot(f[:, 0], f[:, 1], f[:, 2], "-", lw=1.6, color="tab:red", label=pic.fitted_label)
        spans.append(f)
    if spans:  # equal scales on the three axes
        allp = np.concatenate(spans)
        centre, half = (allp.max(0) + allp.min(0)) / 2, (allp.max(0) - allp.min(0)).max() / 2
        for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, strict=True):
            setter(c - half, c + half)
    ax.set_xlabel("x [mm]", fontsize=8)
    ax.set_ylabel("y [mm]", fontsize=8)
    ax.set_zlabel("z [mm]", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.set_title("shape (world frame)", fontsize=10)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, 1.0), frameon=False)


def _wrench_panel(ax, value, std, names, label: str, scale: float) -> None:
    v = scale * np.asarray(value, float)
    half = 1.96 * scale * np.asarray(std, float)
    x = np.arange(3)
    ax.errorbar(x, v, yerr=half, fmt="o", ms=6, capsize=5, color="tab:blue", lw=1.4)
    ax.axhline(0.0, color="0.7", lw=0.8, zorder=0)
    ax.set_xticks(x, names)
    ax.set_xlim(-0.6, 2.6)
    ax.set_ylabel(label)
    ax.set_title(f"{label.split()[0]}: estimate\nand 95 % interval", fontsize=10)
    ax.grid(axis="y", color="0.92", lw=0.6)
    for xi, vi, hi in zip(x, v, half, strict=True):
        ax.annotate(f"{vi:.3g}\n±{hi:.2g}", (xi, vi + hi), xytext=(0, 3),
                    textcoords="offset points", ha="center", va="bottom", fontsize=7)
    lo, top = (v - half).min(), (v + half).max()
    pad = 0.25 * (top - lo or 1.0)
    ax.set_ylim(lo - 0.1 * pad, top + pad)
