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


def test_order_stats_are_numpys_median_and_percentiles_bit_for_bit():
    from palop.perception.geometry import order_stats

    rng = np.random.default_rng(3)
    for n in [1, 2, 3, 4, 5, 7, 20, 21, 399, 400, 801]:
        for x in (rng.normal(size=(n, 3)) * 3, np.round(rng.normal(size=(n, 3)), 1)):
            med, (lo, hi) = order_stats(x, (5, 95))
            assert np.array_equal(med, np.median(x, axis=0))
            q = np.percentile(x, (5, 95), axis=0)
            assert np.array_equal(lo, q[0]) and np.array_equal(hi, q[1])
            y = np.linalg.norm(x[:, :2] - med[:2], axis=1)
            _, (p90,) = order_stats(y, (90,))
            assert float(p90) == float(np.percentile(y, 90))
    with pytest.raises(ValueError):
        order_stats(np.zeros((0, 3)), (5,))


def test_box_of_mask_and_backprojection_inside_a_box_are_the_whole_masks():
    from palop.perception import box_of_mask

    rng = np.random.default_rng(4)
    K = np.array([[50.0, 0, 32], [0, 50.0, 32], [0, 0, 1]])
    depth = rng.uniform(0.5, 5.0, (64, 64)).astype(np.float32)
    for _ in range(50):
        m = np.zeros((64, 64), bool)
        y0, x0 = rng.integers(0, 50, 2)
        m[y0 : y0 + rng.integers(1, 14), x0 : x0 + rng.integers(1, 14)] = True
        m &= rng.random(m.shape) > 0.3
        if not m.any():
            continue
        ys, xs = np.nonzero(m)
        box = box_of_mask(m)
        assert box == (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1)
        for stride in (1, 3):
            assert np.array_equal(
                backproject(depth, K, np.eye(4), m, stride=stride),
                backproject(depth, K, np.eye(4), m, stride=stride, box=box),
            )
    with pytest.raises(ValueError, match="empty"):
        box_of_mask(np.zeros((8, 8), bool))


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
            obs = env.step(
                {"action": "Teleport", "position": {"x": p[0], "y": p[1]}, "rotation": p[2], "horizon": p[3]}
            )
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
