"""Errors of rodload that are not plain bad input, and the exit statuses they map to.

Every command of the command line exits with one status per outcome (docs/conventions.md,
"Exit statuses"); the library raises these so that the command line and a caller's own code
tell the outcomes apart without parsing messages.
"""

from __future__ import annotations

from enum import IntEnum


class ExitStatus(IntEnum):
    """Exit statuses, the same for every command (docs/conventions.md)."""

    DONE = 0
    UNCAUGHT = 1  # Python's own status for an uncaught exception: a bug, never by design
    BAD_INPUT = 2
    SINGULAR = 3
    PARTIAL = 4
    NOT_CONVERGED = 5
    UNRELIABLE = 6


class PartialShapeError(ValueError):
    """A shape (points, a reconstruction) that does not cover what was asked for.

    Raised where a partial shape would give a wrong result if taken as whole: the tip is
    missing, the points stop short of the rod's length, a view lost the rod. The message says
    what is missing and where. Exit status 4.
    """

    status = ExitStatus.PARTIAL


class DidNotConverge(RuntimeError):
    """An iteration (a solver, a fit) stopped at its bound without meeting its tolerance.

    Exit status 5.
    """

    status = ExitStatus.NOT_CONVERGED
