"""The Detector interface and the ground-truth detector (the paper's GTD variant)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from ..errors import UnknownNameError
from .geometry import box_of_mask

__all__ = ["Detection", "Detector", "GroundTruthDetector", "make_detector", "detector_names"]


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


class Detector(ABC):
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


_DETECTORS = {"gt": "palop.perception.detector:GroundTruthDetector",
              "noisy": "palop.perception.noisy:NoisyDetector",
              "learned": "palop.perception.learned:LearnedDetector"}


def detector_names() -> list[str]:
    return sorted(_DETECTORS)


def make_detector(spec: str, **kw) -> Detector:
    """A detector from its spec: ``gt``, ``noisy:0.2`` / ``noisy:miss=0.2,fp=0.1``, ``learned[:WEIGHTS]``."""
    import importlib

    name, _, arg = spec.partition(":")
    if name not in _DETECTORS:
        raise UnknownNameError("detector (--detector)", name, list(_DETECTORS))
    mod, cls = _DETECTORS[name].split(":")
    if name == "noisy" and arg:
        from .noisy import parse_noise

        kw = {**parse_noise(arg), **kw}
    elif name == "learned" and arg:
        kw = {"weights": arg, **kw}
    return getattr(importlib.import_module(mod), cls)(**kw)
