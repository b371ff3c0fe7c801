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

The columns are separated by commas, semicolons, tabs or spaces (the first row's decides). A
header name may carry its unit, ``x [mm]`` or ``x (mm)``: m, cm, mm and um (or µm) are
converted to metres, and `PointsFile.notes` says so. A row with a missing, non-numeric or
non-finite x, y, z (or std) is an error naming its line in the file, or, with
``drop_invalid_rows``, left out and counted in `notes`.
"""

from __future__ import annotations

import csv
import io
import math
import re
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
    notes : tuple of str
        What reading the file changed or left out (units converted to metres, invalid rows
        dropped), one sentence each; empty when the file was read as written.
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
    notes: tuple[str, ...] = ()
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


def read_points_file(path: str | Path, *, drop_invalid_rows: bool = False) -> PointsFile:
    """Read a points file (version 1, or a plain x, y, z CSV).

    Parameters
    ----------
    path : str or Path
        The file.
    drop_invalid_rows : bool
        Leave out rows whose x, y, z (or std) are missing, not numbers or not finite, and say
        how many in `PointsFile.notes`, instead of refusing the file.

    Raises
    ------
    ValueError
        Unreadable, not text, or not of the format; the message names the file, the line and
        what was expected.
    """
    text = read_text(path, "a points file", "a CSV text file of points", "points")
    try:
        return points_from_csv(text, drop_invalid_rows=drop_invalid_rows)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def points_from_csv(text: str, *, drop_invalid_rows: bool = False) -> PointsFile:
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
    points, std, notes = _table(lines, body_start, drop_invalid_rows)
    covariance = None
    if factor is not None:
        line, f = factor
        if f.shape[0] != 3 * len(points):
            raise ValueError(f"line {line}: expected a covariance factor of 3 x {len(points)} "
                             f"= {3 * len(points)} rows (one a coordinate of a point), got "
                             f"{f.shape[0]}")
        covariance = (f @ f.T).reshape(len(points), 3, len(points), 3)
    return PointsFile(points=points, std=std, notes=notes, covariance=covariance, **known)


# Column separators, in the order the first row is searched for them (a semicolon first: with
# it, a comma is likely a decimal comma); None: runs of whitespace.
_DELIMITERS = {";": "semicolon", "\t": "tab", ",": "comma", None: "whitespace"}
# Lengths a header may state: "x [mm]" or "x (mm)".
UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6, "\u00b5m": 1e-6, "\u03bcm": 1e-6}
_NAME_UNIT = re.compile(r"^(?P<name>[^\[\(]*?)\s*(?:\[(?P<b>[^\]]*)\]|\((?P<p>[^\)]*)\))\s*$")
_READ = ("x", "y", "z", "std")  # the columns read; s is written, never read
_LISTED = 10  # invalid rows' lines listed in a note


def _table(lines: list[str], body_start: int, drop_invalid_rows: bool):
    """(points, std or None, notes) from the lines below the header block."""
    rows = [(i + 1, line) for i, line in enumerate(lines[body_start:], start=body_start)
            if line.strip() and not line.lstrip().startswith("#")]
    if not rows:
        raise ValueError("expected rows of points x, y, z [m], got none")
    delimiter = next((d for d in (";", "\t", ",") if d in rows[0][1]), None)
    read_as = f"read as {_DELIMITERS[delimiter]}-separated"

    def cells(line: str) -> list[str]:
        if delimiter is None:
            return line.split()
        return [c.strip() for c in next(csv.reader([line], delimiter=delimiter))]

    first = cells(rows[0][1])
    notes = []
    if all(_is_number(c) or not c for c in first):  # no header row
        if len(first) < 3:
            raise ValueError(f"line {rows[0][0]}: expected at least 3 columns x, y, z "
                             f"(separated by commas, semicolons, tabs or spaces), got "
                             f"{len(first)} ({read_as}: {first})")
        cols, scale = {"x": 0, "y": 1, "z": 2}, {}
        data_rows = rows
    else:
        cols, scale, units = _columns(first, rows[0][0], read_as)
        data_rows = rows[1:]
        converted: dict[str, list[str]] = {}
        for c in _READ:
            if c in cols and scale[c] != 1.0:
                converted.setdefault(units[c], []).append(c)
        if converted:
            notes.append("; ".join(f"{', '.join(names)} in {unit}" for unit, names
                                   in converted.items()) + " (the header row's units): "
                         "converted to metres")
    if not data_rows:
        raise ValueError("expected rows of points x, y, z [m] below the header row, got none")
    wanted = [c for c in _READ if c in cols]
    points, std, invalid = [], [], []
    for line, text in data_rows:
        row = cells(text)
        problem = _row_problem(row, cols, wanted, read_as)
        if problem:
            if not drop_invalid_rows:
                raise ValueError(f"line {line}: {problem} (drop_invalid_rows=True leaves "
                                 f"such rows out)")
            invalid.append((line, problem))
            continue
        points.append([float(row[cols[c]]) * scale.get(c, 1.0) for c in ("x", "y", "z")])
        if "std" in cols:
            std.append(float(row[cols["std"]]) * scale.get("std", 1.0))
    if invalid:
        listed = ", ".join(str(line) for line, _ in invalid[:_LISTED])
        more = ", ..." if len(invalid) > _LISTED else ""
        if not points:
            raise ValueError(f"expected rows of points x, y, z [m], got none valid: all "
                             f"{len(invalid)} rows are invalid (line {invalid[0][0]}: "
                             f"{invalid[0][1]})")
        first = f"line {invalid[0][0]}: {invalid[0][1]}"
        where = first if len(invalid) == 1 else f"lines {listed}{more}; the first, {first}"
        notes.append(f"dropped {len(invalid)} invalid row{'s' if len(invalid) > 1 else ''} of "
                     f"{len(data_rows)} ({where})")
    return (np.array(points, dtype=float).reshape(-1, 3),
            np.array(std) if "std" in cols else None, tuple(notes))


def _columns(header: list[str], line: int, read_as: str):
    """The header row's column of each of x, y, z (std), its factor to metres and its unit."""
    names, scale, units = [], {}, {}
    for cell in header:
        match = _NAME_UNIT.match(cell)
        name = (match["name"] if match else cell).strip().lower()
        names.append(name)
        if name in _READ and name not in scale:
            unit = "m" if not match else (match["b"] if match["b"] is not None
                                          else match["p"]).strip()
            if unit.lower() not in UNITS:
                raise ValueError(f"line {line}: column {cell!r}: expected a length unit of "
                                 f"m, cm, mm or um (e.g. 'x', 'x [m]', 'x [mm]' or 'x (mm)'), "
                                 f"got {unit!r}")
            scale[name], units[name] = UNITS[unit.lower()], unit
    missing = [c for c in ("x", "y", "z") if c not in names]
    if missing:
        raise ValueError(f"line {line}: expected columns x, y, z in the header row (a unit may "
                         f"follow a name: 'x [mm]'), missing {missing} (header {read_as}: "
                         f"{header}; columns are separated by commas, semicolons, tabs or "
                         f"spaces)")
    return {c: names.index(c) for c in _READ if c in names}, scale, units


def _row_problem(row: list[str], cols: dict, wanted: list[str], read_as: str) -> str | None:
    """Why a data row cannot be read (None: it can)."""
    if len(row) <= max(cols[c] for c in wanted):
        return (f"expected at least {max(cols.values()) + 1} columns, got {len(row)} "
                f"({read_as}: {row})")
    values = [row[cols[c]] for c in wanted]
    if not all(_is_number(v) for v in values):
        hint = ("; a decimal comma? expected a decimal point" if any(
            "," in v and _is_number(v.replace(",", ".")) for v in values) else "")
        return f"expected numbers in columns {', '.join(wanted)}, got {values}{hint}"
    if not all(math.isfinite(float(v)) for v in values):
        return f"expected finite numbers in columns {', '.join(wanted)}, got {values}"
    return None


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
