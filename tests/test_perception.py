import numpy as np
import pytest

from palop.perception import Anchorer, GroundTruthDetector, backproject
from palop.sim.gl import choose_backend

choose_backend()
pytest.importorskip("mujoco")


def test_backproject_plane():
    K = np.array([[50.0, 0, 32], [0, 50.0, 32], [0, 0, 1]])
    T = np.eye(4)
    T[:3, 3] = (1.0, 2.0, 3.0)
    depth = np.full((64, 64), 2.0, np.float32)
    pts = backproject(depth, K, T)
    assert pts.shape == (64 * 64, 3)
    assert np.allclose(pts[:, 2], 5.0)  # z forward, 2 m in front of a camera at z=3
    assert abs(pts[:, 0].mean() - 1.0) < 0.05 and abs(pts[:, 1].mean() - 2.0) < 0.05


def _env(scene="kitchen_25"):
    from palop.envs import make

    env = make("household", scene=scene, width=160, height=160)
    return env


def test_gt_detector_and_backprojection_match_the_simulator():
    from palop.sim.house import view_pose

    env = _env()
    obs = env.reset(seed=0)
    sim = env.sim
    i = next(k for k, o in enumerate(sim.objects) if o.type == "fridge")
    p = view_pose(sim, i)
    obs = env.step({"action": "Teleport", "position": {"x": p[0], "y": p[1]}, "rotation": p[2], "horizon": p[3]})
    dets = GroundTruthDetector().detect(obs)
    d = next(d for d in dets if d.truth == i)
    assert d.type == "fridge" and d.mask.sum() > 100
    x0, y0, x1, y1 = d.box
    assert d.mask[y0:y1, x0:x1].sum() == d.mask.sum()
    pts = backproject(obs.depth, obs.K, obs.cam_to_world, d.mask)
    o = sim.objects[i]
    # every back-projected point lies in (or on) the fridge's box, give or take a few centimetres
    lo, hi = o.center - o.half - 0.45, o.center + o.half + 0.45  # the open door swings out
    assert ((pts >= lo) & (pts <= hi)).all(axis=1).mean() > 0.97
    env.close()


def test_anchoring_one_object_from_many_views_and_two_of_a_type():
    from palop.sim.house import view_pose

    env = _env()
    env.reset(seed=0)
    sim = env.sim
    det = GroundTruthDetector()
    an = Anchorer(min_sightings=3)
    mugs = [k for k, o in enumerate(sim.objects) if o.type == "mug"]
    assert len(mugs) >= 2
    step = 0
    for i in mugs:
        for dists in ((0.45,), (0.6,), (0.8,), (1.0,)):
            p = view_pose(sim, i, distances=dists)
            if p is None:
                continue
            obs = env.step({"action": "Teleport", "position": {"x": p[0], "y": p[1]}, "rotation": p[2], "horizon": p[3]})
            step += 1
            an.update([d for d in det.detect(obs) if d.type == "mug"], obs, step)
    mug_anchors = [a for a in an.anchors if a.type == "mug"]
    # each anchor is one mug: the instances behind its sightings are a single one
    for a in mug_anchors:
        assert len(a.truths) == 1, a.truths
    assert len({next(iter(a.truths)) for a in mug_anchors}) == len(mug_anchors)
    assert len(an.confirmed()) >= 1 and all(a.sightings >= 3 for a in an.confirmed())
    for a in an.confirmed():
        o = sim.objects[next(iter(a.truths))]
        assert np.linalg.norm(a.position[:2] - o.center[:2]) < 0.1
    env.close()
