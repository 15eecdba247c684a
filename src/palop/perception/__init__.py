"""Perception: detectors (ground truth, noisy, learned), depth to 3D, anchoring of detections."""

from .anchoring import Anchor, Anchorer
from .detector import Detection, Detector, GroundTruthDetector, detector_names, make_detector
from .geometry import backproject, box_of_mask

__all__ = [
    "Anchor",
    "Anchorer",
    "Detection",
    "Detector",
    "GroundTruthDetector",
    "detector_names",
    "make_detector",
    "backproject",
    "box_of_mask",
]
