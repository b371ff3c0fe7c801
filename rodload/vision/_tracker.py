"""The tip wrench frame after frame: the image fit warm-started from the last good frame.

`Tracker.update` runs `estimate_from_images` on one frame (one image per camera) with the
previous frame's fit as the start (`initial=`); a frame that fails (the rod lost, not seen
whole, the fit not converged, an image that is missing or of the wrong size) comes back as a
falsy `FailedFrame` with its exit status and reason, is recorded, and the next frame starts
cold (the curve grown from the clamp), so one bad frame does not stop the sequence.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from rodload._errors import DidNotConverge, ExitStatus, PartialShapeError
from rodload._estimate import TipWrench
from rodload._rod import Rod
from rodload.vision._cameras import CameraSet
from rodload.vision._estimate_images import estimate_from_images


@dataclass(frozen=True)
class FailedFrame:
    """A frame without an estimate (falsy), with the reason.

    Attributes
    ----------
    index : int
        The frame's number in the tracker's sequence (from 0).
    status : ExitStatus
        PARTIAL (4): the rod lost or not seen whole; NOT_CONVERGED (5): the fit did not
        converge; BAD_INPUT (2): a missing or unreadable image, or one of the wrong size.
    reason : str
        Why, in words (the error's message).
    """

    index: int
    status: ExitStatus
    reason: str

    def __bool__(self) -> bool:
        return False

    @property
    def reliable(self) -> bool:
        """False: a failed frame is never reliable."""
        return False


@dataclass(frozen=True)
class TrackedFrame:
    """One frame of the sequence as the tracker recorded it.

    Attributes
    ----------
    index : int
        The frame's number (from 0).
    result : TipWrench or FailedFrame
        The estimate, or the failure.
    warm : bool
        Whether the fit started from the previous frame's fit (False: cold, the curve grown
        from the clamp; the image fit falls back to that itself where the warm start fails).
    seconds : float
        CPU time of this process for the frame [s] (`time.process_time`).
    """

    index: int
    result: TipWrench | FailedFrame
    warm: bool
    seconds: float

    @property
    def status(self) -> ExitStatus:
        """DONE (0) reliable, UNRELIABLE (6) flagged, else the failure's status."""
        if not self.result:
            return self.result.status
        return ExitStatus.DONE if self.result.reliable else ExitStatus.UNRELIABLE

    @property
    def reason(self) -> str:
        """The failure's reason, the estimate's flags joined by "; ", or ""."""
        return self.result.reason if not self.result else "; ".join(self.result.flags)


@dataclass
class Tracker:
    """The image fit over a sequence of frames, warm-started frame to frame.

    Parameters
    ----------
    cameras : CameraSet
        The calibrated cameras; every frame has one image per camera, in their order.
    rod : Rod
    gravity : array_like, shape (3,)
        [m/s^2] in the calibration's world frame.
    clamp_position : array_like, shape (3,)
        The clamp p(0) in the world frame [m].
    clamp_direction : array_like, shape (3,)
        The rod's tangent at the clamp.
    options : dict
        Further keyword arguments of `estimate_from_images` (`fix_clamp`,
        `clamp_position_std`, `clamp_angle_std`, `extensible`, `n_points`, `masks`).

    Attributes
    ----------
    frames : list of TrackedFrame
        Every frame so far, in order.

    Examples
    --------
    >>> tracker = Tracker(cameras, rod)                          # doctest: +SKIP
    >>> for images in sequence:                                  # doctest: +SKIP
    ...     est = tracker.update(images)
    ...     print(est.force if est else f"failed ({est.status}): {est.reason}")
    """

    cameras: CameraSet
    rod: Rod
    gravity: npt.ArrayLike = (0.0, 0.0, -9.81)
    clamp_position: npt.ArrayLike = (0.0, 0.0, 0.0)
    clamp_direction: npt.ArrayLike = (1.0, 0.0, 0.0)
    options: dict = field(default_factory=dict)
    frames: list[TrackedFrame] = field(default_factory=list, init=False)
    _last: object = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.cameras, CameraSet):
            raise ValueError(f"cameras: expected a CameraSet, got "
                             f"{type(self.cameras).__name__}")
        if not isinstance(self.rod, Rod):
            raise ValueError(f"rod: expected a rodload.Rod, got {type(self.rod).__name__}")
        reserved = {"initial", "clamp_position", "clamp_direction", "gravity"} & set(
            self.options)
        if reserved:
            raise ValueError(f"options: expected estimate_from_images' other keywords, got "
                             f"{', '.join(sorted(reserved))} (the tracker's own)")

    def update(self, images) -> TipWrench | FailedFrame:
        """The next frame's tip wrench, or a `FailedFrame` (falsy) saying why there is none.

        Parameters
        ----------
        images : sequence of array_like, shape (height, width), or None
            One 8-bit grey image per camera, in the cameras' order; None (or an image that is
            None or empty) for a frame that could not be read.

        Returns
        -------
        TipWrench or FailedFrame
            The estimate (method "image", flagged or not) or the failure; either is also
            appended to `frames`. After a failure the next frame starts cold.
        """
        index = len(self.frames)
        warm = self._last is not None
        t0 = time.process_time()
        result: TipWrench | FailedFrame
        images = None if images is None else list(images)
        reason = _unreadable(images, len(self.cameras))
        if reason:
            result = FailedFrame(index, ExitStatus.BAD_INPUT, reason)
        else:
            try:
                result = estimate_from_images(
                    images, self.cameras, self.rod, self.gravity,
                    clamp_position=self.clamp_position, clamp_direction=self.clamp_direction,
                    initial=self._last, **self.options)
            except PartialShapeError as exc:  # before ValueError, of which it is a kind
                result = FailedFrame(index, ExitStatus.PARTIAL, str(exc))
            except DidNotConverge as exc:
                result = FailedFrame(index, ExitStatus.NOT_CONVERGED, str(exc))
            except ValueError as exc:
                result = FailedFrame(index, ExitStatus.BAD_INPUT, str(exc))
        self._last = result.fit if result else None
        self.frames.append(TrackedFrame(index, result, warm, time.process_time() - t0))
        return result

    def fail(self, reason: str, status: ExitStatus = ExitStatus.BAD_INPUT) -> FailedFrame:
        """Record a frame that was not there to fit (a file that did not decode); returns it.

        The next frame starts cold, as after any failure.
        """
        result = FailedFrame(len(self.frames), ExitStatus(status), str(reason))
        self._last = None
        self.frames.append(TrackedFrame(result.index, result, False, 0.0))
        return result

    @property
    def counts(self) -> dict[str, int]:
        """How many frames were done reliable, flagged and failed."""
        statuses = [f.status for f in self.frames]
        return {"reliable": statuses.count(ExitStatus.DONE),
                "flagged": statuses.count(ExitStatus.UNRELIABLE),
                "failed": sum(s not in (ExitStatus.DONE, ExitStatus.UNRELIABLE)
                              for s in statuses)}


def _unreadable(images: list | None, n_cameras: int) -> str:
    """Why a frame's images cannot be fitted at all ("" if they can be tried)."""
    if images is None:
        return "no images (the frame could not be read)"
    if len(images) != n_cameras:
        return f"expected one image per camera ({n_cameras}), got {len(images)}"
    for k, image in enumerate(images):
        if image is None or np.size(image) == 0:
            return f"view {k}: no image (empty or unreadable)"
    return ""
