"""The Detector interface and the ground-truth detector (the paper's GTD variant)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ..registry import DETECTORS
from .geometry import box_of_mask

__all__ = [
    "Detection",
    "Detector",
    "GroundTruthDetector",
    "make_detector",
    "detector_names",
    "DETECTORS",
    "DetectorLike",
    "register_detector",
]


@dataclass
class Detection:
    """One detected object: type, box (x0, y0, x1, y1; pixels, end exclusive), mask, score.

    ``truth`` is the environment's instance index when the detector knows it (ground truth); the
    agent never reads it, the label audit does.
    """

    type: str
    box: tuple[int, int, int, int]
    mask: np.ndarray
    score: float = 1.0
    truth: int | None = None


@runtime_checkable
class DetectorLike(Protocol):
    """What the agent needs of a detector: a ``name`` (recorded with each sample) and ``detect``.

    Any object with both works (no subclassing needed); :class:`Detector` is the base class palop's
    own detectors share.
    """

    name: str

    def detect(self, obs) -> list[Detection]:
        """Detections in an observation."""
        ...


class Detector(ABC):
    """Frame -> detections. Register your own with :func:`register_detector` to use it by name."""

    name = "detector"

    @abstractmethod
    def detect(self, obs) -> list[Detection]:
        """Detections in an observation (its RGB and, for ground truth, its segmentation)."""


class GroundTruthDetector(Detector):
    """Boxes, masks and types from the environment's instance segmentation."""

    name = "gt"

    def __init__(self, types: set[str] | None = None, min_pixels: int = 20) -> None:
        self.types = types
        self.min_pixels = min_pixels

    def detect(self, obs) -> list[Detection]:
        inst = obs.instance
        if inst is None:
            raise ValueError("the ground-truth detector needs instance segmentation (renderInstanceSegmentation)")
        ids, counts = np.unique(inst[inst >= 0], return_counts=True)
        out = []
        for i, n in zip(ids.tolist(), counts.tolist()):
            t = obs.instance_types[i]
            if n < self.min_pixels or (self.types is not None and t not in self.types):
                continue
            m = inst == i
            out.append(Detection(t, box_of_mask(m), m, 1.0, i))
        return out


def register_detector(name: str, factory, doc: str = "", replace: bool = False) -> None:
    """Register a Detector class or factory (``"module:Class"`` or the object); ``--detector NAME[:ARG]``
    then makes it, passing ARG as ``arg=`` when given."""
    DETECTORS.register(name, factory, doc, replace=replace)


def detector_names() -> list[str]:
    """The registered detector names."""
    return DETECTORS.names()


def make_detector(spec, **kw) -> Detector:
    """A detector from its config (:class:`palop.config.DetectorConfig`) or its spec: ``gt``,
    ``noisy:0.2`` / ``noisy:miss=0.2,fp=0.1``, ``learned[:WEIGHTS]``, or a registered ``NAME[:ARG]``."""
    from ..config.tree import DetectorConfig

    cfg = spec if isinstance(spec, DetectorConfig) else DetectorConfig.from_spec(str(spec))
    return DETECTORS.entry(cfg.kind).load()(**{**cfg.options, **kw})
