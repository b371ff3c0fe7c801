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
    return PointsFile(
        points=np.array(points, dtype=float).reshape(-1, 3),
        std=np.array(std) if "std" in cols else None, **known)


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
