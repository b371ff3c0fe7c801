"""The points file: a rod's centreline as CSV, with what is known about it in a header block.

Version 1 (docs/conventions.md, "Points file")::

    # rodload points 1
    # frame: world
    # complete: true
    # clamp_position: 0 0 0
    # clamp_direction: 1 0 0
    # length: 0.26
    # missing: the tip: view 2 loses the rod 40 mm before its end
    # source: rodload reconstruct --method curve
    s,x,y,z,std
    0,0,0,0,1.2e-06
    ...

Header lines are ``# key: value``; ``frame`` and ``complete`` are required, the others
optional; ``reliable`` (true or false) with ``flags`` (why not, in words) marks a shape
that is whole but doubtful (exit status 6). Columns: x, y, z [m] required; s [m] (arc length
from the first point) and std [m] (the point's standard deviation per coordinate) optional;
other columns are ignored. Rows run from the clamp to the tip.

An optional block after the rows carries the points' full covariance (their errors
correlated along the rod, as a reconstruction's are) as a factor F, covariance = F F^T::

    # covariance_factor: 150 12
    # 1.3e-07,-2.2e-08,...
    ...

The first line gives F's shape (3 n_points rows: x, y, z of point 0, then of point 1, ...;
its rank columns), then one commented line a row of F [m]. Readers that do not know the block
skip it (its lines are comments).

A plain CSV (no ``# rodload points`` line) is read as x, y, z with or without a header row, in
the world frame, with nothing else known: `PointsFile.complete` is None (not stated).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from rodload._inputs import read_text

FORMAT_LINE = "# rodload points"
COVARIANCE_KEY = "# covariance_factor:"
VERSION = 1
_HEADER_KEYS = ("frame", "complete", "clamp_position", "clamp_direction", "length", "missing",
                "reliable", "flags", "source")


@dataclass(frozen=True)
class PointsFile:
    """A centreline with what is known about it.

    Attributes
    ----------
    points : ndarray, shape (n_points, 3)
        Centreline from the clamp end to the tip end, in `frame` [m].
    std : ndarray, shape (n_points,) or None
        Standard deviation of each point per coordinate [m]; None if unknown.
    frame : str
        Name of the points' frame ("world": docs/conventions.md).
    complete : bool or None
        True: the points cover the rod from clamp to tip; False: they do not (`missing` says
        what is missing); None: not stated (a plain CSV).
    clamp_position : ndarray, shape (3,) or None
        Position of the clamp in `frame` [m], if known.
    clamp_direction : ndarray, shape (3,) or None
        Unit tangent of the rod at the clamp in `frame`, if known.
    length : float or None
        Arc length the points span [m], if stated.
    missing : str or None
        What is missing from an incomplete shape, in words.
    source : str or None
        What produced the file.
    reliable : bool or None
        False: whole but doubtful (`flags` says why); None: not stated.
    flags : str or None
        Why the shape is not reliable, in words.
    covariance : ndarray, shape (n_points, 3, n_points, 3) or None
        Covariance of point i's coordinate a with point j's coordinate b [m^2], in `frame`;
        None if unknown (the points' errors then count as independent, of `std`).
    """

    points: np.ndarray
    std: np.ndarray | None = None
    frame: str = "world"
    complete: bool | None = None
    clamp_position: np.ndarray | None = None
    clamp_direction: np.ndarray | None = None
    length: float | None = None
    missing: str | None = None
    source: str | None = None
    reliable: bool | None = None
    flags: str | None = None
    covariance: np.ndarray | None = None

    def __post_init__(self) -> None:
        p = np.asarray(self.points, dtype=float)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"points: expected shape (n_points, 3), got shape {p.shape}")
        object.__setattr__(self, "points", p)
        if self.std is not None:
            std = np.asarray(self.std, dtype=float)
            if std.shape != (len(p),):
                raise ValueError(f"std: expected shape ({len(p)},), got shape {std.shape}")
            object.__setattr__(self, "std", std)
        for name in ("clamp_position", "clamp_direction"):
            value = getattr(self, name)
            if value is not None:
                v = np.asarray(value, dtype=float)
                if v.shape != (3,) or not np.isfinite(v).all():
                    raise ValueError(f"{name}: expected 3 finite numbers, got {value!r}")
                if name == "clamp_direction":
                    norm = float(np.linalg.norm(v))
                    if norm == 0:
                        raise ValueError("clamp_direction: expected a non-zero vector, got 0 0 0")
                    v = v / norm
                object.__setattr__(self, name, v)
        if self.covariance is not None:
            object.__setattr__(self, "covariance",
                               checked_point_covariance(self.covariance, len(p)))


def points_to_csv(pf: PointsFile) -> str:
    """The text of a version-1 points file; the inverse of `points_from_csv`."""
    head = [f"{FORMAT_LINE} {VERSION}", f"# frame: {pf.frame}",
            f"# complete: {'unknown' if pf.complete is None else str(pf.complete).lower()}"]
    for name in ("clamp_position", "clamp_direction"):
        value = getattr(pf, name)
        if value is not None:
            head.append(f"# {name}: " + " ".join(repr(float(v)) for v in value))
    if pf.length is not None:
        head.append(f"# length: {float(pf.length)!r}")
    if pf.reliable is not None:
        head.append(f"# reliable: {str(pf.reliable).lower()}")
    for name in ("missing", "flags", "source"):
        value = getattr(pf, name)
        if value:
            head.append(f"# {name}: " + " ".join(str(value).split()))
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pf.points, axis=0), axis=1))])
    columns = ["s", "x", "y", "z"] + (["std"] if pf.std is not None else [])
    out = io.StringIO()
    out.write("\n".join(head) + "\n")
    w = csv.writer(out, lineterminator="\n")
    w.writerow(columns)
    for i, (si, p) in enumerate(zip(s, pf.points, strict=True)):
        row = [si, *p] + ([pf.std[i]] if pf.std is not None else [])
        w.writerow([repr(float(v)) for v in row])
    if pf.covariance is not None:
        f = covariance_factor(pf.covariance)
        out.write(f"{COVARIANCE_KEY} {f.shape[0]} {f.shape[1]}\n")
        for row in f:
            out.write("# " + ",".join(f"{v:.9g}" for v in row) + "\n")
    return out.getvalue()


def write_points_file(path: str | Path, pf: PointsFile) -> None:
    """Write `pf` as a version-1 points file (see the module docstring)."""
    Path(path).write_text(points_to_csv(pf))


def read_points_file(path: str | Path) -> PointsFile:
    """Read a points file (version 1, or a plain x, y, z CSV).

    Raises
    ------
    ValueError
        Unreadable, not text, or not of the format; the message names the file, the line and
        what was expected.
    """
    text = read_text(path, "a points file", "a CSV text file of points", "points")
    try:
        return points_from_csv(text)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def points_from_csv(text: str) -> PointsFile:
    """Parse the text of a points file (see `read_points_file`)."""
    lines = text.lstrip("\ufeff").splitlines()
    header: dict[str, str] = {}
    versioned = bool(lines) and lines[0].strip().lower().startswith(FORMAT_LINE)
    body_start = 0
    if versioned:
        version = lines[0].strip()[len(FORMAT_LINE):].strip()
        if version != str(VERSION):
            raise ValueError(f"line 1: expected points format version {VERSION}, got "
                             f"{version or 'none'!r}")
        for body_start, line in enumerate(lines[1:], start=1):  # noqa: B007
            if not line.startswith("#"):
                break
            key, sep, value = line[1:].partition(":")
            key = key.strip().lower()
            if not sep or key not in _HEADER_KEYS:
                raise ValueError(f"line {body_start + 1}: expected '# key: value' with a key of "
                                 f"{list(_HEADER_KEYS)}, got {line!r}")
            header[key] = value.strip()
        else:
            body_start = len(lines)
        for key in ("frame", "complete"):
            if key not in header:
                raise ValueError(f"expected a '# {key}: ...' line in the header, got none")
    known = {"frame": header.get("frame", "world"),
             "complete": _boolean(header["complete"]) if "complete" in header else None,
             "clamp_position": _vector(header, "clamp_position"),
             "clamp_direction": _vector(header, "clamp_direction"),
             "length": _number(header, "length"),
             "missing": header.get("missing") or None, "source": header.get("source") or None,
             "reliable": (_boolean(header["reliable"], "reliable") if "reliable" in header
                          else None),
             "flags": header.get("flags") or None}
    lines, factor = _split_covariance_block(lines, body_start)
    rows = [(i + 1, row) for i, row in enumerate(csv.reader(lines[body_start:]), start=body_start)
            if row and any(cell.strip() for cell in row) and not row[0].lstrip().startswith("#")]
    if not rows:
        raise ValueError("expected rows of points x, y, z [m], got none")
    first = [c.strip().lower() for c in rows[0][1]]
    if all(_is_number(c) for c in first):
        cols = {"x": 0, "y": 1, "z": 2} if len(first) >= 3 else None
        if cols is None:
            raise ValueError(f"line {rows[0][0]}: expected at least 3 columns x, y, z, got "
                             f"{len(first)}")
        data_rows = rows
    else:
        missing = [c for c in ("x", "y", "z") if c not in first]
        if missing:
            raise ValueError(f"line {rows[0][0]}: expected columns x, y, z in the header row, "
                             f"missing {missing} (header: {rows[0][1]})")
        cols = {c: first.index(c) for c in ("x", "y", "z", "std") if c in first}
        data_rows = rows[1:]
    if not data_rows:
        raise ValueError("expected rows of points x, y, z [m] below the header row, got none")
    points, std = [], []
    for line, row in data_rows:
        try:
            points.append([float(row[cols[c]]) for c in ("x", "y", "z")])
            if "std" in cols:
                std.append(float(row[cols["std"]]))
        except (ValueError, IndexError):
            raise ValueError(f"line {line}: expected numbers in columns "
                             f"{', '.join(cols)}, got {row}") from None
    points = np.array(points, dtype=float).reshape(-1, 3)
    covariance = None
    if factor is not None:
        line, f = factor
        if f.shape[0] != 3 * len(points):
            raise ValueError(f"line {line}: expected a covariance factor of 3 x {len(points)} "
                             f"= {3 * len(points)} rows (one a coordinate of a point), got "
                             f"{f.shape[0]}")
        covariance = (f @ f.T).reshape(len(points), 3, len(points), 3)
    return PointsFile(points=points, std=np.array(std) if "std" in cols else None,
                      covariance=covariance, **known)


def _split_covariance_block(lines: list[str], body_start: int):
    """The lines without the covariance block, and the block's (line number, factor) or None.

    The block (the module docstring) is a ``# covariance_factor: ROWS COLUMNS`` line and
    ROWS commented lines of COLUMNS numbers each, after the rows of points.
    """
    heads = [i for i in range(body_start, len(lines))
             if lines[i].strip().lower().startswith(COVARIANCE_KEY)]
    if not heads:
        return lines, None
    i = heads[0]
    if len(heads) > 1:
        raise ValueError(f"line {heads[1] + 1}: expected one covariance block, got a second")
    parts = lines[i].strip()[len(COVARIANCE_KEY):].split()
    if len(parts) != 2 or not all(p.isdigit() and int(p) > 0 for p in parts):
        raise ValueError(f"line {i + 1}: expected '{COVARIANCE_KEY} ROWS COLUMNS' (two whole "
                         f"numbers > 0), got {lines[i]!r}")
    n_rows, n_cols = int(parts[0]), int(parts[1])
    block = lines[i + 1:i + 1 + n_rows]
    f = np.empty((n_rows, n_cols))
    for j in range(n_rows):
        text = block[j].strip() if j < len(block) else ""
        try:
            if not text.startswith("#"):
                raise ValueError
            values = [float(v) for v in text[1:].split(",")]
            if len(values) != n_cols or not all(math.isfinite(v) for v in values):
                raise ValueError
        except ValueError:
            raise ValueError(f"line {i + 2 + j}: expected row {j + 1} of {n_rows} of the "
                             f"covariance factor, '# ' and {n_cols} finite numbers separated "
                             f"by commas, got {text[:60]!r}") from None
        f[j] = values
    return lines[:i] + lines[i + 1 + n_rows:], (i + 1, f)


def covariance_factor(covariance: npt.ArrayLike) -> np.ndarray:
    """A factor F of a points' covariance, covariance = F F^T, of the covariance's rank.

    Parameters
    ----------
    covariance : array_like, shape (n_points, 3, n_points, 3) or (3 n_points, 3 n_points)
        [m^2].

    Returns
    -------
    ndarray, shape (3 n_points, rank)
        [m]: the eigenvectors scaled by the square roots of their eigenvalues, those above
        1e-12 of the largest (the rest are round-off of a singular covariance).
    """
    c = np.asarray(covariance, dtype=float)
    c = c.reshape(int(np.prod(c.shape[:c.ndim // 2])), -1)
    lam, vec = np.linalg.eigh(0.5 * (c + c.T))
    keep = lam > 1e-12 * max(float(lam[-1]), 0.0)
    return (vec[:, keep] * np.sqrt(lam[keep]))[:, ::-1]


def checked_point_covariance(covariance: npt.ArrayLike, n_points: int) -> np.ndarray:
    """A points' covariance as shape (n_points, 3, n_points, 3), checked.

    Parameters
    ----------
    covariance : array_like, shape (n_points, 3, n_points, 3) or (3 n_points, 3 n_points)
        Covariance of the points' coordinates [m^2], rows x, y, z of point 0, then point 1...
    n_points : int

    Raises
    ------
    ValueError
        Not of either shape, not finite, not symmetric or not positive semi-definite (an
        eigenvalue below -1e-9 of the largest).
    """
    c = np.asarray(covariance, dtype=float)
    m = 3 * n_points
    if c.shape not in ((n_points, 3, n_points, 3), (m, m)):
        raise ValueError(f"covariance: expected shape ({n_points}, 3, {n_points}, 3) or "
                         f"({m}, {m}) for {n_points} points, got shape {c.shape}")
    c = c.reshape(m, m)
    if not np.isfinite(c).all():
        raise ValueError("covariance: expected finite values [m^2], got non-finite values")
    scale = float(np.abs(c).max()) if m else 0.0
    if not np.allclose(c, c.T, rtol=0, atol=1e-9 * scale):
        raise ValueError("covariance: expected a symmetric matrix, got one that is not "
                         f"(largest asymmetry {float(np.abs(c - c.T).max()):.3g} m^2)")
    lam = np.linalg.eigvalsh(0.5 * (c + c.T)) if m else np.zeros(1)
    if lam[0] < -1e-9 * max(float(lam[-1]), 0.0):
        raise ValueError(f"covariance: expected a positive semi-definite matrix, got an "
                         f"eigenvalue {float(lam[0]):.3g} m^2")
    return (0.5 * (c + c.T)).reshape(n_points, 3, n_points, 3)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _boolean(text: str, key: str = "complete") -> bool | None:
    value = text.strip().lower()
    if value in ("true", "false"):
        return value == "true"
    if value == "unknown":
        return None
    raise ValueError(f"{key}: expected true, false or unknown, got {text!r}")


def _vector(header: dict, key: str) -> npt.NDArray | None:
    if key not in header:
        return None
    parts = header[key].replace(",", " ").split()
    try:
        values = [float(v) for v in parts]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{key}: expected 3 numbers, got {header[key]!r}")
    return np.array(values)


def _number(header: dict, key: str) -> float | None:
    if key not in header:
        return None
    try:
        value = float(header[key])
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{key}: expected a positive number [m], got {header[key]!r}")
    return value
