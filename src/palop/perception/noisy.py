"""A noisy detector: ground truth with set rates of misses, false positives, type confusion and box jitter.

``NoisyDetector(miss=0.2, fp=0.1, confuse=0.1, jitter=0.1)``: each true detection is dropped with
probability ``miss``; a kept one takes another type with probability ``confuse`` and has its box
(and mask) shifted by up to ``jitter`` of its size; each frame adds a Poisson(``fp``) number of
false detections (a random box of a random type). Seeded, so a run repeats. As a detector spec:
``noisy:0.2`` (every rate 0.2, jitter half of it) or ``noisy:miss=0.2,fp=0.1,confuse=0.05,jitter=0.1``.
"""

from __future__ import annotations

import numpy as np

from ..config.tree import parse_noise
from ..errors import ConfigError
from .detector import Detection, Detector, GroundTruthDetector

__all__ = ["NoisyDetector", "parse_noise"]


class NoisyDetector(Detector):
    """Ground truth with misses, false positives, type confusions and box jitter at given rates."""

    name = "noisy"

    def __init__(
        self,
        miss: float = 0.0,
        fp: float = 0.0,
        confuse: float = 0.0,
        jitter: float = 0.0,
        types: list[str] | None = None,
        seed: int = 0,
        min_pixels: int = 20,
    ) -> None:
        for k, v in (("miss", miss), ("confuse", confuse)):
            if not 0 <= v <= 1:
                raise ConfigError(f"noisy detector: {k} must be in [0, 1], got {v}")
        if fp < 0 or jitter < 0:
            raise ConfigError("noisy detector: fp and jitter must not be negative")
        from ..sim.catalog import TYPES

        self.rates = {"miss": miss, "fp": fp, "confuse": confuse, "jitter": jitter}
        self.types = list(types or TYPES)
        self.gt = GroundTruthDetector(min_pixels=min_pixels)
        self.rng = np.random.default_rng(seed)
        self.name = "noisy:" + ",".join(f"{k}={v:g}" for k, v in self.rates.items())

    def detect(self, obs) -> list[Detection]:
        r, rng = self.rates, self.rng
        out = []
        h, w = obs.rgb.shape[:2]
        for d in self.gt.detect(obs):
            if rng.random() < r["miss"]:
                continue
            t = d.type
            if rng.random() < r["confuse"]:
                t = self.types[int(rng.integers(len(self.types)))]
                if t == d.type:
                    t = self.types[(self.types.index(t) + 1) % len(self.types)]
            box, mask = d.box, d.mask
            if r["jitter"] > 0:
                x0, y0, x1, y1 = box
                dx = int(round(rng.uniform(-1, 1) * r["jitter"] * (x1 - x0)))
                dy = int(round(rng.uniform(-1, 1) * r["jitter"] * (y1 - y0)))
                mask = np.roll(mask, (dy, dx), axis=(0, 1))
                box = (
                    min(max(x0 + dx, 0), w - 1),
                    min(max(y0 + dy, 0), h - 1),
                    min(max(x1 + dx, 1), w),
                    min(max(y1 + dy, 1), h),
                )
                if not mask.any():
                    continue
            out.append(Detection(t, box, mask, float(rng.uniform(0.5, 1.0)), d.truth if t == d.type else None))
        for _ in range(int(rng.poisson(r["fp"]))):
            bw, bh = int(rng.integers(8, max(9, w // 3))), int(rng.integers(8, max(9, h // 3)))
            x0, y0 = int(rng.integers(0, w - bw)), int(rng.integers(0, h - bh))
            m = np.zeros((h, w), bool)
            m[y0 : y0 + bh, x0 : x0 + bw] = True
            out.append(
                Detection(
                    self.types[int(rng.integers(len(self.types)))],
                    (x0, y0, x0 + bw, y0 + bh),
                    m,
                    float(rng.uniform(0.3, 0.8)),
                    None,
                )
            )
        return out
