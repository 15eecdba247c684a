import numpy as np
import pytest

pytest.importorskip("mujoco")
torch = pytest.importorskip("torch")


def test_detection_data_loader_and_one_training_step(tmp_path):
    from palop.errors import ConfigError
    from palop.perception.learned import LearnedDetector
    from palop.learn.detection import CocoDataset, collect_detection_data, evaluate_detector, train_detector

    r = collect_detection_data("train", tmp_path / "d", frames_per_scene=3, scenes=["kitchen_00"], size=96)
    assert r["images"] == 3 and r["annotations"] > 3
    ds = CocoDataset(tmp_path / "d")
    x, t = ds[0]
    assert x.shape == (3, 96, 96) and t["boxes"].shape[1] == 4 and len(t["boxes"]) == len(t["labels"])
    b = t["boxes"].numpy()
    assert (b[:, 2] > b[:, 0]).all() and (b[:, 3] > b[:, 1]).all() and (b <= 96).all()
    assert set(ds.categories.values()) >= {"cup", "fridge"}
    with pytest.raises(ConfigError):
        collect_detection_data("train", tmp_path / "d", frames_per_scene=1, scenes=["kitchen_00"])
    meta = train_detector(tmp_path / "d", tmp_path / "det.pt", epochs=1, batch_size=2, max_images=2, size=96)
    assert meta["epochs_run"] == 1 and np.isfinite(meta["history"][0]["loss"])
    ev = evaluate_detector(tmp_path / "det.pt", tmp_path / "d", max_images=2)
    assert 0.0 <= ev["map50"] <= 1.0 and ev["fps"] > 0 and "at" not in ev
    import json

    from typer.testing import CliRunner

    from palop.cli import app

    args = ["detector", "eval", "--weights", str(tmp_path / "det.pt"), "--data", str(tmp_path / "d")]
    r = CliRunner().invoke(app, [*args, "--threads", "1", "--at", "0.3", "--at", "0.05", "--out", str(tmp_path / "e.json")])
    assert r.exit_code == 0, r.output
    assert "at score 0.30: precision" in r.output and "at score 0.05:" in r.output
    assert "the agent uses" in r.output  # --out: the weights' own record is the agent's threshold
    before = (tmp_path / "det.json").read_text() if (tmp_path / "det.json").exists() else None
    r = CliRunner().invoke(app, [*args, "--threads", "1", "--size", "128"])
    assert r.exit_code == 0 and "not kept: at --size 128 (the model's is 96) only with --out" in r.output, r.output
    after = (tmp_path / "det.json").read_text() if (tmp_path / "det.json").exists() else None
    assert before == after  # the agent's threshold comes from an evaluation at the model's own size
    kept = json.loads((tmp_path / "e.json").read_text())
    assert [a["score"] for a in kept["at"]] == [0.3, 0.05] and set(kept["at"][0]["recall_by_size"]) == {"<16", "16-32", "32-64", ">=64"}
    from palop.envs import make

    env = make("household", scene="kitchen_00", width=96, height=96)
    dets = LearnedDetector(tmp_path / "det.pt", score=0.0).detect(env.reset(seed=0))
    env.close()
    assert all(d.mask.shape == (96, 96) for d in dets)
    with pytest.raises(ConfigError, match="no detector weights"):
        LearnedDetector(tmp_path / "nope.pt")


def test_average_precision_known_values():
    from palop.learn.detection import average_precision

    gts = {0: np.array([[0, 0, 10, 10], [20, 20, 30, 30]], float)}
    perfect = [(0, 0.9, np.array([0, 0, 10, 10.0])), (0, 0.8, np.array([20, 20, 30, 30.0]))]
    assert average_precision(perfect, gts) == (1.0, 1.0)
    half = [(0, 0.9, np.array([50, 50, 60, 60.0])), (0, 0.8, np.array([0, 0, 10, 10.0]))]
    ap, rec = average_precision(half, gts)
    assert rec == 0.5 and ap == pytest.approx(0.25)


def test_architectures_round_trip_and_two_folders(tmp_path):
    from palop.errors import ConfigError
    from palop.perception.learned import ARCHS, build_detector, load_detector
    from palop.learn.detection import _lr_at, collect_detection_data, train_detector

    for k, split in (("a", "train"), ("b", "val")):
        collect_detection_data(split, tmp_path / k, frames_per_scene=1, scenes=["bathroom_00"], size=96, seed=len(k))
    meta = train_detector([tmp_path / "a", tmp_path / "b"], tmp_path / "p2.pt", epochs=1, batch_size=2, arch="p2", size=96)
    assert meta["images"] == 2 and meta["arch"]["taps"] == ARCHS["p2"]["taps"]
    model, _, size = load_detector(tmp_path / "p2.pt")
    assert size == 96 and model.arch["taps"] == [2, 4, 10, 15] and model.arch["head_convs"] == 2
    # a checkpoint from before the architecture was saved loads as p3
    data = torch.load(tmp_path / "p2.pt", weights_only=True)
    old = build_detector(size=96, pretrained=False, arch="p3")
    torch.save({"state_dict": old.state_dict(), "categories": data["categories"], "size": 96}, tmp_path / "old.pt")
    assert load_detector(tmp_path / "old.pt")[0].arch["taps"] == [4, 10, 15]
    with pytest.raises(ConfigError, match="--arch"):
        build_detector(arch="p9", pretrained=False)
    # the learning rate warms up, peaks, and anneals to zero
    assert _lr_at(0.0, 1.0) == pytest.approx(0.1) and _lr_at(0.05, 1.0) == pytest.approx(1.0)
    assert _lr_at(1.0, 1.0) == pytest.approx(0.0, abs=1e-12) and _lr_at(0.5, 1.0) < _lr_at(0.2, 1.0)


def test_saved_weights_hold_only_the_trained_part_and_load_the_same_model(tmp_path):
    from palop.perception.learned import build_detector, load_detector, save_detector

    torch.manual_seed(0)
    model = build_detector(arch="p2", size=96)
    with torch.no_grad():
        for p in model.head.parameters():
            p.add_(torch.randn_like(p) * 0.01)
    save_detector(model, tmp_path / "w.pt")
    assert (tmp_path / "w.pt").stat().st_size < 3_000_000  # a full checkpoint is ~16 MB
    back, _, _ = load_detector(tmp_path / "w.pt", fuse=False)
    model.eval()
    x = torch.rand(3, 96, 96)
    with torch.no_grad():
        a, b = model.backbone(model.transform([x])[0].tensors), back.backbone(back.transform([x])[0].tensors)
    for k in a:
        assert torch.allclose(a[k], b[k], atol=1e-5)
    with torch.no_grad():
        ha = model.head(list(a.values()))
        hb = back.head(list(b.values()))
    assert all(torch.allclose(ha[k], hb[k], atol=1e-5) for k in ha)


def test_best_threshold_known_values():
    from palop.learn.detection import best_threshold

    r = best_threshold(np.array([0.9, 0.3, 0.8, 0.2]), np.array([1, 0, 1, 1.0]), 4)
    # by falling score: 0.9 tp, 0.8 tp, 0.3 fp, 0.2 tp -> F1 at 0.8: P 1, R 0.5 (0.667); at 0.2: P 0.75, R 0.75
    assert r["score"] == 0.2 and r["precision"] == r["recall"] == pytest.approx(0.75)
    r = best_threshold(np.array([0.9, 0.8, 0.3]), np.array([1, 1, 0.0]), 2)
    assert r["score"] == 0.8 and r["f1"] == pytest.approx(1.0)


def test_folding_the_backbone_batch_norms_keeps_the_outputs(tmp_path):
    from palop.perception.learned import build_detector, load_detector, save_detector

    save_detector(build_detector(arch="p2", size=96), tmp_path / "w.pt")
    plain, _, _ = load_detector(tmp_path / "w.pt", fuse=False)
    fused, _, _ = load_detector(tmp_path / "w.pt")
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in fused.backbone.modules())
    x = torch.rand(1, 3, 96, 96)
    with torch.no_grad():
        a, b = plain.backbone(x), fused.backbone(x)
    # to float rounding: the FPN's Winograd convolutions (winograd_convs) round differently
    assert all(torch.allclose(a[k], b[k], atol=2e-5 * float(a[k].abs().max())) for k in a)


def test_winograd_convolutions_give_the_detectors_outputs_to_float_rounding():
    """The fused detector's FPN and heads run their 3x3 convolutions through NNPACK (where this torch
    has it): the same boxes, labels and scores as the plain model's, to float rounding."""
    from palop.envs import make
    from palop.perception.learned import PACKAGED_WEIGHTS, load_detector, winograd_convs

    plain, _, _ = load_detector(PACKAGED_WEIGHTS, fuse=False)
    fused, _, _ = load_detector(PACKAGED_WEIGHTS)
    swapped = [type(m).__name__ for m in [*fused.backbone.fpn.modules(), *fused.head.modules()]].count("Winograd")
    assert swapped == (11 if torch._nnpack_available() else 0)  # 4 FPN outputs, 4 tower convs, 3 predictors
    assert winograd_convs(torch.nn.Sequential(torch.nn.Conv2d(3, 4, 3, stride=2, padding=1))) == 0  # stride 2 stays
    env = make("household", scene="bedroom_20")
    obs = env.reset(seed=0)
    for _ in range(3):
        x = torch.from_numpy(obs.rgb).permute(2, 0, 1).float() / 255.0
        with torch.inference_mode():
            a, b = plain([x])[0], fused([x])[0]
        assert len(a["boxes"]) > 0 and torch.equal(a["labels"], b["labels"])
        assert torch.allclose(a["boxes"], b["boxes"], atol=1e-2) and torch.allclose(a["scores"], b["scores"], atol=1e-4)
        obs = env.step("RotateLeft")
    env.close()


def test_the_shipped_weights_find_objects_in_a_validation_scene():
    from palop.envs import make
    from palop.perception.detector import GroundTruthDetector
    from palop.perception.learned import PACKAGED_WEIGHTS, LearnedDetector
    from palop.learn.detection import _iou

    det = LearnedDetector(PACKAGED_WEIGHTS)
    assert 0.05 < det.score < 0.95  # the F1-best threshold kept with the weights
    env = make("household", scene="bathroom_20")
    found = total = 0
    obs = env.reset(seed=0)
    for _ in range(12):  # a turn on the spot: 12 frames of a scene never trained on
        gt = [d for d in GroundTruthDetector(min_pixels=400).detect(obs)]
        ld = det.detect(obs)
        for g in gt:
            total += 1
            same = [d for d in ld if d.type == g.type]
            found += bool(same) and _iou(np.array([g.box], float), np.array([d.box for d in same], float)).max() >= 0.5
        obs = env.step("RotateLeft")
    env.close()
    assert total >= 5 and found / total >= 0.5, (found, total)


def test_a_repeated_frame_is_detected_once_and_gives_the_same_detections():
    from types import SimpleNamespace

    from palop.perception.learned import PACKAGED_WEIGHTS, LearnedDetector

    det = LearnedDetector(PACKAGED_WEIGHTS, score=0.05)
    calls = []
    model = det.model
    det.model = lambda xs: calls.append(1) or model(xs)  # type: ignore[assignment]
    rng = np.random.default_rng(0)
    a = SimpleNamespace(rgb=rng.integers(0, 255, (96, 128, 3), dtype=np.uint8))
    b = SimpleNamespace(rgb=a.rgb.copy())
    b.rgb[0, 0, 0] ^= 1  # one value apart: another frame
    first, again = det.detect(a), det.detect(a)
    det.detect(b)
    assert len(calls) == 2 and det.memo_hits == 1
    assert [(d.type, d.box, d.score) for d in first] == [(d.type, d.box, d.score) for d in again]
    assert all(np.array_equal(d.mask, e.mask) for d, e in zip(first, again))
    det.memo_size = 0
    det.detect(b)
    assert len(calls) == 3


def test_recall_by_size_counts_each_box_by_its_side_at_the_threshold():
    from palop.learn.detection import recall_by_size

    gts = {1: {0: [[0, 0, 10, 10], [50, 50, 150, 150]]}, 2: {0: [[20, 20, 60, 60]]}}
    dets = {1: [(0, 0.9, np.array([0, 0, 10, 10])), (0, 0.2, np.array([50, 50, 150, 150]))],
            2: [(0, 0.8, np.array([100, 100, 120, 120]))]}  # a miss: no overlap
    r = recall_by_size(dets, gts, score=0.5)
    assert r["<16"] == {"instances": 1, "recall": 1.0}
    assert r[">=64"] == {"instances": 1, "recall": 0.0}  # found only below the threshold
    assert r["32-64"] == {"instances": 1, "recall": 0.0} and r["16-32"] == {"instances": 0, "recall": None}
    assert recall_by_size(dets, gts, score=0.1)[">=64"]["recall"] == 1.0


def test_precision_and_recall_at_a_threshold_count_every_type_together():
    """`palop detector eval --at SCORE`: the detections kept at a score, matched as for AP: at 0.5 one
    of two kept boxes is right (precision 0.5) and one of three true boxes found (recall 1/3); at 0.1
    the box found below the threshold joins (2 of 3 kept right, 2 of 3 found); each type's recall."""
    from palop.learn.detection import at_threshold

    gts = {1: {0: [[0, 0, 10, 10], [50, 50, 150, 150]]}, 2: {0: [[20, 20, 60, 60]]}}
    dets = {1: [(0, 0.9, np.array([0, 0, 10, 10])), (0, 0.2, np.array([50, 50, 150, 150]))],
            2: [(0, 0.8, np.array([100, 100, 120, 120]))]}
    names = {1: "cup", 2: "mug"}
    a = at_threshold(dets, gts, 0.5, names)
    assert (a["precision"], a["recall"], a["detections"]) == (0.5, 1 / 3, 2)
    assert a["f1"] == pytest.approx(0.4) and a["recall_by_type"] == {"cup": 0.5, "mug": 0.0}
    assert a["recall_by_size"][">=64"]["recall"] == 0.0
    b = at_threshold(dets, gts, 0.1, names)
    assert (b["precision"], b["recall"]) == (2 / 3, 2 / 3) and b["recall_by_type"]["cup"] == 1.0
    assert at_threshold({}, gts, 0.5, names)["precision"] == 0.0


def test_detectors_from_one_weights_file_share_the_optimised_blocks():
    """A process's cells each make a detector: the blocks are traced and optimised once a weights file."""
    from palop.learn.classifiers import FeatureCache
    from palop.perception.learned import PACKAGED_WEIGHTS, LearnedDetector

    frame = np.random.default_rng(0).integers(0, 256, (224, 224, 3), dtype=np.uint8)
    a, b = LearnedDetector(PACKAGED_WEIGHTS), LearnedDetector(PACKAGED_WEIGHTS)
    first = a._raw(frame)
    second = b._raw(frame)
    assert b.model.backbone.frozen is a.model.backbone.frozen is not None
    assert all(np.array_equal(x, y) for x, y in zip(first, second))
    assert FeatureCache().net() is FeatureCache(input_size=64).net()  # the classifiers' features: one network too
