import numpy as np
import pytest

from palop.errors import ConfigError
from palop.perception import GroundTruthDetector, make_detector
from palop.perception.noisy import parse_noise

pytest.importorskip("mujoco")


def test_noise_spec():
    assert parse_noise("0.2") == {"miss": 0.2, "fp": 0.2, "confuse": 0.2, "jitter": 0.1}
    assert parse_noise("miss=0.3,fp=1")["fp"] == 1.0
    with pytest.raises(ConfigError, match="flip"):
        parse_noise("flip=0.1")
    with pytest.raises(ConfigError):
        make_detector("noisy:miss=2")


def _iou(a, b):
    inter = (a & b).sum()
    return inter / max((a | b).sum(), 1)


def test_noisy_detector_rates_are_what_was_asked():
    """Measured against ground truth over many frames, not from the detector's own bookkeeping."""
    from palop.envs import make

    env = make("household", scene="kitchen_25", width=96, height=96)
    obs = env.reset(seed=0)
    det = make_detector("noisy:miss=0.3,fp=0.5,confuse=0.2,jitter=0.1", seed=3)
    gt = GroundTruthDetector()
    n_true = found = confused = unmatched = frames = 0
    rng = np.random.default_rng(0)
    for _ in range(40):
        obs = env.step({"action": "RotateLeft", "degrees": float(rng.integers(20, 90))})
        truth = gt.detect(obs)
        for _ in range(20):  # the noise is drawn anew at each call
            frames += 1
            out = det.detect(obs)
            used = set()
            for t in truth:
                n_true += 1
                best = max(((_iou(t.mask, d.mask), k) for k, d in enumerate(out) if k not in used), default=(0, None))
                if best[0] > 0.3:
                    found += 1
                    used.add(best[1])
                    confused += out[best[1]].type != t.type
            unmatched += sum(1 for k, d in enumerate(out) if k not in used and all(_iou(t.mask, d.mask) < 0.3 for t in truth))
    env.close()
    assert n_true > 1000
    assert abs((1 - found / n_true) - 0.3) < 0.05, 1 - found / n_true
    assert abs(confused / found - 0.2) < 0.05, confused / found
    assert abs(unmatched / frames - 0.5) < 0.12, unmatched / frames
