"""Shared pieces of the command line: errors with exit statuses, vector options."""

from __future__ import annotations

import argparse
import math


class CliError(Exception):
    """An error the command line reports in one line and exits with `status`."""

    def __init__(self, message: str, status: int = 2) -> None:
        super().__init__(message)
        self.status = status


def vector3(text: str) -> float:
    """Argparse type for one component of a 3-vector given as three numbers."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """Argparse type for a whole number >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {value}")
    return value


def add_vector(parser: argparse.ArgumentParser, flag: str, default, help: str) -> None:
    """Add an option taking three numbers, e.g. ``--force FX FY FZ``."""
    parser.add_argument(flag, nargs=3, type=vector3, default=default, metavar=("X", "Y", "Z"),
                        help=help)
