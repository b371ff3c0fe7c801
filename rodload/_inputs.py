"""Checks of rodload's inputs shared by its modules: 3-vectors and the text of its files.

Each raises `ValueError` naming the argument (or file), what was expected and what came.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt


def vector3(value: npt.ArrayLike, name: str, unit: str = "") -> np.ndarray:
    """`value` as a finite 3-vector, shape (3,); `unit` (e.g. " [m]") goes in the message."""
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        v = np.full(1, np.nan)
    if v.shape != (3,) or not np.isfinite(v).all():
        raise ValueError(f"{name}: expected 3 finite numbers{unit}, got {value!r}")
    return v


def unit_vector3(value: npt.ArrayLike, name: str) -> np.ndarray:
    """`value` normalised to a unit 3-vector; it must be finite and not zero."""
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        v = np.full(1, np.nan)
    if v.shape != (3,) or not np.isfinite(v).all() or not np.linalg.norm(v) > 0:
        raise ValueError(f"{name}: expected 3 finite numbers, not all zero, got {value!r}")
    return v / np.linalg.norm(v)


def read_text(path: str | Path, what: str, text_what: str, reading: str) -> str:
    """The UTF-8 text of a file (a byte-order mark dropped).

    The messages name the file as `what` against a directory ("a points file"), as
    `text_what` against binary data ("a CSV text file of points"), and `reading` as what
    could not be read ("points").
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{path}: expected {what}, got a directory")
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ValueError(f"{path}: cannot read {reading} ({exc.strerror})") from None
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise ValueError(f"{path}: expected {text_what}, got binary data") from None
