"""What both rod solvers share: the failure they raise and the size of a load."""

from __future__ import annotations

import numpy as np

from rodload import DidNotConverge, Rod


class SolverDidNotConverge(DidNotConverge):
    """A static solve failed; `load_fraction` is the fraction of the loads it reached."""

    def __init__(self, message: str, load_fraction: float) -> None:
        super().__init__(message)
        self.load_fraction = float(load_fraction)


def load_size(rod: Rod, force: np.ndarray, moment: np.ndarray, gravity: np.ndarray) -> float:
    """The dimensionless load ``(|f| L^2 + |m| L + rho A |g| L^3) / EI``.

    About the tip rotation [rad] a small-deflection solve would give; rho A L is the rod's
    mass and EI its `Rod.mean_bending_stiffness` on a rod of sections.
    """
    return float((np.linalg.norm(force) * rod.length**2 + np.linalg.norm(moment) * rod.length
                  + rod.mass * np.linalg.norm(gravity) * rod.length**2)
                 / rod.mean_bending_stiffness)
