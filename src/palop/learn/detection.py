"""The learned detector's data, training and evaluation (inference lives in ``palop.perception.learned``).

* :func:`collect_detection_data`: frames of a simulator's scenes with boxes from its instance masks,
  written as COCO JSON (``out/images/*.png``, ``out/annotations.json``);
* :func:`train_detector`: FCOS on frozen EfficientNet-Lite0 features, a time-boxed annealed schedule;
* :func:`evaluate_detector`: VOC-style AP@0.5 per type, mAP, the F1-best score threshold, frames a second.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..perception.learned import (
    build_detector,
    categories,
    load_detector,
    read_meta,
    save_detector,
)

__all__ = [
    "collect_detection_data",
    "CocoDataset",
    "train_detector",
    "evaluate_detector",
    "average_precision",
    "record_eval",
    "ensure_val_data",
    "best_threshold",
]


def collect_detection_data(
    split: str,
    out: Path,
    frames_per_scene: int = 50,
    size: int = 224,
    seed: int = 0,
    min_pixels: int = 30,
    scenes: list[str] | None = None,
    progress: Callable[[int, int], None] | None = None,
    env_name: str = "household",
) -> dict:
    """Images and COCO annotations of a split's scenes: ``out/images/*.png`` and ``out/annotations.json``.

    The environment (``env_name``) must be a :class:`~palop.envs.base.SimulatorEnv`.
    """
    from PIL import Image

    from ..envs import make
    from ..envs.base import SimulatorEnv
    from ..perception.detector import GroundTruthDetector
    from ..sim import scene_names, scene_split

    if split not in ("train", "val", "test"):
        raise ConfigError(f"--split must be train, val or test, not {split!r}")
    out = Path(out)
    if (out / "annotations.json").exists():
        raise ConfigError(f"{out} already holds a detection dataset; choose another --out")
    (out / "images").mkdir(parents=True, exist_ok=True)
    cats = categories()
    cat_id = {t: i + 1 for i, t in enumerate(cats)}
    coco: dict = {
        "images": [],
        "annotations": [],
        "categories": [{"id": cat_id[t], "name": t} for t in cats],
        "info": {"split": split, "frames_per_scene": frames_per_scene, "size": size, "seed": seed},
    }
    names = scenes or [n for n in scene_names() if scene_split(n) == split]
    rng = np.random.default_rng(seed)
    det = GroundTruthDetector(min_pixels=min_pixels)
    total = len(names) * frames_per_scene
    k = 0
    for name in names:
        env = make(env_name, scene=name, width=size, height=size)
        try:
            if not isinstance(env, SimulatorEnv):
                raise ConfigError(f"environment {env_name!r} is not a simulator: detection data needs one")
            env.reset(seed=int(rng.integers(1 << 30)))
            objs = env.ground_truth()
            x0, y0, x1, y1 = env.bounds()
            for _ in range(frames_per_scene):
                tgt = objs[int(rng.integers(len(objs)))]["position"]
                for _ in range(100):
                    if rng.random() < 0.7:
                        r, a = rng.uniform(0.6, 2.5), rng.uniform(0, 2 * math.pi)
                        x, y = tgt[0] + r * math.cos(a), tgt[1] + r * math.sin(a)
                    else:
                        x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
                    if env.is_free(x, y):
                        break
                yaw = math.degrees(math.atan2(tgt[1] - y, tgt[0] - x)) + rng.uniform(-40, 40)
                obs = env.step(
                    {
                        "action": "Teleport",
                        "position": {"x": float(x), "y": float(y)},
                        "rotation": float(yaw) % 360,
                        "horizon": float(rng.choice([0.0, 30.0, 30.0, 60.0])),
                    }
                )
                img_id = len(coco["images"]) + 1
                fname = f"{name}-{img_id:06d}.png"
                Image.fromarray(obs.rgb).save(out / "images" / fname)
                coco["images"].append({"id": img_id, "file_name": fname, "width": size, "height": size, "scene": name})
                for dt in det.detect(obs):
                    x0, y0, x1, y1 = dt.box
                    coco["annotations"].append(
                        {
                            "id": len(coco["annotations"]) + 1,
                            "image_id": img_id,
                            "category_id": cat_id[dt.type],
                            "bbox": [x0, y0, x1 - x0, y1 - y0],
                            "area": int(dt.mask.sum()),
                            "iscrowd": 0,
                        }
                    )
                k += 1
                if progress:
                    progress(k, total)
        finally:
            env.close()
    (out / "annotations.json").write_text(json.dumps(coco))
    return {"images": len(coco["images"]), "annotations": len(coco["annotations"]), "scenes": len(names)}


class CocoDataset:
    """A COCO detection folder as (image tensor, target dict) pairs for torchvision's detectors."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        p = self.root / "annotations.json"
        if not p.exists():
            raise ConfigError(f"no annotations.json in {self.root} (palop detector collect makes one)")
        try:
            self.coco = json.loads(p.read_text())
        except json.JSONDecodeError as e:
            raise ConfigError(f"{p}:{e.lineno}:{e.colno}: {e.msg}") from e
        self.images = self.coco["images"]
        self.by_image: dict[int, list[dict]] = {}
        for a in self.coco["annotations"]:
            self.by_image.setdefault(a["image_id"], []).append(a)
        self.categories = {c["id"]: c["name"] for c in self.coco["categories"]}

    def __len__(self) -> int:
        return len(self.images)

    def __getitem__(self, i: int):
        import torch
        from PIL import Image

        im = self.images[i]
        rgb = np.asarray(Image.open(self.root / "images" / im["file_name"]).convert("RGB"))
        anns = self.by_image.get(im["id"], [])
        boxes = torch.tensor(
            [[a["bbox"][0], a["bbox"][1], a["bbox"][0] + a["bbox"][2], a["bbox"][1] + a["bbox"][3]] for a in anns],
            dtype=torch.float32,
        ).reshape(-1, 4)
        labels = torch.tensor([a["category_id"] for a in anns], dtype=torch.int64)
        x = torch.from_numpy(rgb.copy()).permute(2, 0, 1).float() / 255.0
        return x, {"boxes": boxes, "labels": labels, "image_id": im["id"]}


class _Concat:
    """Several COCO folders as one dataset (their categories must agree)."""

    def __init__(self, roots: list[Path]) -> None:
        self.parts = [CocoDataset(r) for r in roots]
        self.index = [(k, i) for k, d in enumerate(self.parts) for i in range(len(d))]
        cats = {tuple(sorted(d.categories.items())) for d in self.parts}
        if len(cats) > 1:
            raise ConfigError(f"the detection folders {[str(r) for r in roots]} have different categories")

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, j: int):
        k, i = self.index[j]
        return self.parts[k][i]


def _lr_at(frac: float, lr: float, warmup: float = 0.05) -> float:
    """Linear warm-up, then cosine to zero, over the fraction of the budget spent."""
    if frac < warmup:
        return lr * (0.1 + 0.9 * frac / warmup)
    return lr * 0.5 * (1 + math.cos(math.pi * min(1.0, (frac - warmup) / (1 - warmup))))


def train_detector(
    data: Path | list[Path],
    out: Path,
    epochs: int = 10,
    batch_size: int = 8,
    lr: float = 1e-3,
    threads: int = 2,
    max_images: int | None = None,
    max_seconds: float | None = None,
    progress: Callable[[dict], None] | None = None,
    size: int | None = None,
    arch: dict | str | None = "p2",
) -> dict:
    """Train on COCO folders; saves ``out`` (weights only) and ``out.json`` (config, history).

    The learning rate warms up, then falls on a cosine to zero over ``epochs`` or, with ``max_seconds``,
    over that much time (``epochs`` is then an upper bound), so a time-boxed run ends annealed.
    """
    from ..perception.backbone import torch_module as _torch

    torch = _torch()
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    roots = [Path(d) for d in data] if isinstance(data, (list, tuple)) else [Path(data)]
    ds = _Concat(roots)
    n = len(ds) if max_images is None else min(len(ds), max_images)
    if n == 0:
        raise ConfigError(", ".join(map(str, roots)) + ": no images")
    model = build_detector(size=size, arch=arch)
    spec: dict = model.arch  # the resolved architecture
    model.train()
    for m in [*model.backbone.stem.modules(), *model.backbone.blocks.modules()]:  # frozen: batch norm stays too
        if isinstance(m, torch.nn.BatchNorm2d):
            m.eval()
    params = [p for p in model.parameters() if p.requires_grad]
    opt = torch.optim.AdamW(params, lr=lr, weight_decay=1e-4)
    steps_per_epoch = math.ceil(n / batch_size)
    history = []
    t_start = time.perf_counter()
    g = torch.Generator().manual_seed(0)
    stop = False
    for ep in range(epochs):
        perm = torch.randperm(n, generator=g).tolist()
        tot, t0, seen = 0.0, time.perf_counter(), 0
        for s in range(steps_per_epoch):
            idx = perm[s * batch_size : (s + 1) * batch_size]
            batch = [ds[i] for i in idx]
            images = [b[0] for b in batch]
            targets = [{"boxes": b[1]["boxes"], "labels": b[1]["labels"]} for b in batch]
            flip = torch.rand(1, generator=g).item() < 0.5
            if flip:
                w = images[0].shape[2]
                images = [im.flip(2) for im in images]
                for t in targets:
                    bx = t["boxes"].clone()
                    bx[:, [0, 2]] = w - t["boxes"][:, [2, 0]]
                    t["boxes"] = bx
            frac = (
                (time.perf_counter() - t_start) / max_seconds
                if max_seconds
                else (ep * steps_per_epoch + s) / (epochs * steps_per_epoch)
            )
            for grp in opt.param_groups:
                grp["lr"] = _lr_at(frac, lr)
            losses = model(images, targets)
            loss = torch.stack(list(losses.values())).sum()
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(params, 10.0)
            opt.step()
            tot += loss.item() * len(idx)
            seen += len(idx)
            if max_seconds and time.perf_counter() - t_start > max_seconds:
                stop = True
                break
        rec = {
            "epoch": ep + 1,
            "loss": tot / max(seen, 1),
            "images": seen,
            "seconds": time.perf_counter() - t0,
            "images_per_s": seen / (time.perf_counter() - t0),
        }
        history.append(rec)
        if progress:
            progress(rec)
        if stop:
            break
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    save_detector(model, out)
    meta = {
        "data": [str(r) for r in roots],
        "images": n,
        "epochs_run": len(history),
        "batch_size": batch_size,
        "lr": lr,
        "threads": threads,
        "size": spec["size"],
        "arch": spec,
        "history": history,
        "seconds": time.perf_counter() - t_start,
        "model": f"FCOS + EfficientNet-Lite0 (ImageNet, PyPI) + FPN(blocks {spec['taps']} -> {spec['fpn_channels']})",
    }
    out.with_suffix(".json").write_text(json.dumps(meta, indent=1))
    return meta


DEFAULT_VAL = Path("data/detection/val")


def ensure_val_data(data: Path, frames: int = 10, say: Callable[[str], None] | None = None) -> bool:
    """Collect the validation scenes' frames into ``data`` when it is the default folder and holds none
    (what the shipped weights were evaluated on: 10 frames in each of the 20 validation scenes).
    True when it collected."""
    data = Path(data)
    if (data / "annotations.json").exists() or data != DEFAULT_VAL:
        return False
    if say:
        say(f"no {data}: collecting it first ({frames} frames in each of the 20 validation scenes, about a minute)")
    collect_detection_data("val", data, frames)
    return True


def record_eval(weights: Path, result: dict, data: Path, out: Path | None = None) -> Path | None:
    """Keep an evaluation: in ``out`` when given, else beside the weights (``WEIGHTS.json``, key ``eval``).

    The packaged weights are never written to: without ``out`` their evaluation goes to
    ``detector-eval.json`` in the current folder. None when the file cannot be written."""
    from ..perception.learned import is_packaged

    meta = read_meta(weights)
    meta["eval"] = {"data": str(data), "weights": str(weights), **{k: v for k, v in result.items()}}
    if out is None:
        out = Path("detector-eval.json") if is_packaged(weights) else Path(weights).with_suffix(".json")
    try:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        Path(out).write_text(json.dumps(meta if out == Path(weights).with_suffix(".json") else meta["eval"], indent=1))
    except OSError:
        return None
    return Path(out)


def _iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    x0 = np.maximum(a[:, None, 0], b[None, :, 0])
    y0 = np.maximum(a[:, None, 1], b[None, :, 1])
    x1 = np.minimum(a[:, None, 2], b[None, :, 2])
    y1 = np.minimum(a[:, None, 3], b[None, :, 3])
    inter = np.clip(x1 - x0, 0, None) * np.clip(y1 - y0, 0, None)
    area = lambda z: (z[:, 2] - z[:, 0]) * (z[:, 3] - z[:, 1])  # noqa: E731
    return inter / (area(a)[:, None] + area(b)[None, :] - inter + 1e-9)


def _match(dets: list[tuple[int, float, np.ndarray]], gts: dict[int, np.ndarray], iou: float = 0.5):
    """Greedy matching by falling score: (scores, true-positive flags, number of ground-truth boxes)."""
    npos = sum(len(v) for v in gts.values())
    dets = sorted(dets, key=lambda d: -d[1])
    used = {k: np.zeros(len(v), bool) for k, v in gts.items()}
    tp = np.zeros(len(dets))
    for k, (img, _, box) in enumerate(dets):
        g = gts.get(img)
        if g is None or not len(g):
            continue
        o = _iou(box[None], g)[0]
        j = int(o.argmax())
        if o[j] >= iou and not used[img][j]:
            used[img][j] = True
            tp[k] = 1
    return np.array([d[1] for d in dets]), tp, npos


#: box sides (the square root of its area, pixels) that bound the size classes of recall_by_size
SIZE_EDGES = (16, 32, 64)


def recall_by_size(
    dets: dict[int, list[tuple[int, float, np.ndarray]]],
    gts: dict[int, dict[int, list]],
    score: float,
    iou: float = 0.5,
    edges: tuple[int, ...] = SIZE_EDGES,
) -> dict[str, dict]:
    """Recall at one score threshold (the agent's) by the ground-truth box's size, the square root of
    its area: ``<16``, ``16-32``, ``32-64``, ``>=64`` pixels (``edges``). ``dets``: class -> (image,
    score, box); ``gts``: class -> image -> boxes. A box is found by a detection of its class with
    IoU >= ``iou`` (greedy by falling score, as for AP)."""
    names = [f"<{edges[0]}"] + [f"{a}-{b}" for a, b in zip(edges, edges[1:])] + [f">={edges[-1]}"]
    found = dict.fromkeys(names, 0)
    total = dict.fromkeys(names, 0)
    for c, per_image in gts.items():
        g = {k: np.array(v, float).reshape(-1, 4) for k, v in per_image.items()}
        kept = sorted((d for d in dets.get(c, []) if d[1] >= score), key=lambda d: -d[1])
        used = {k: np.zeros(len(v), bool) for k, v in g.items()}
        for img, _, box in kept:
            if img not in g or not len(g[img]):
                continue
            o = _iou(np.asarray(box, float)[None], g[img])[0]
            j = int(o.argmax())
            if o[j] >= iou and not used[img][j]:  # as _match: the best overlap, if not taken yet
                used[img][j] = True
        for img, boxes in g.items():
            side = np.sqrt(np.clip(boxes[:, 2] - boxes[:, 0], 0, None) * np.clip(boxes[:, 3] - boxes[:, 1], 0, None))
            for s_, hit in zip(side, used[img]):
                name = names[int(np.searchsorted(edges, s_, side="right"))]
                total[name] += 1
                found[name] += int(hit)
    return {n: {"instances": total[n], "recall": found[n] / total[n] if total[n] else None} for n in names}


def average_precision(
    dets: list[tuple[int, float, np.ndarray]], gts: dict[int, np.ndarray], iou: float = 0.5
) -> tuple[float, float]:
    """(AP, recall) of one class: ``dets`` (image, score, box), ``gts`` image -> boxes. All-point interpolation."""
    _, tp, npos = _match(dets, gts, iou)
    if npos == 0:
        return float("nan"), float("nan")
    ctp = np.cumsum(tp)
    rec = ctp / npos
    prec = ctp / np.arange(1, len(tp) + 1)
    mrec = np.concatenate([[0], rec, [1]])
    mpre = np.concatenate([[0], prec, [0]])
    for i in range(len(mpre) - 2, -1, -1):
        mpre[i] = max(mpre[i], mpre[i + 1])
    idx = np.nonzero(mrec[1:] != mrec[:-1])[0]
    return float(np.sum((mrec[idx + 1] - mrec[idx]) * mpre[idx + 1])), float(rec[-1] if len(rec) else 0.0)


def best_threshold(scores: np.ndarray, tp: np.ndarray, npos: int) -> dict:
    """The score threshold with the best F1 over all types together, and its precision and recall."""
    if npos == 0 or not len(scores):
        return {"score": 0.5, "precision": float("nan"), "recall": float("nan"), "f1": float("nan")}
    o = np.argsort(-scores, kind="stable")
    s, ctp = scores[o], np.cumsum(tp[o])
    prec, rec = ctp / np.arange(1, len(s) + 1), ctp / npos
    f1 = 2 * prec * rec / np.maximum(prec + rec, 1e-12)
    k = int(np.argmax(f1))
    return {"score": float(s[k]), "precision": float(prec[k]), "recall": float(rec[k]), "f1": float(f1[k])}


def at_threshold(dets: dict[int, list], gts: dict[int, dict[int, list]], score: float, names: dict[int, str]) -> dict:
    """Precision, recall and F1 of every type's detections at one score threshold (greedy matching at
    IoU 0.5, as for AP), the recall by box size, and each type's recall (``names``: class -> type)."""
    tp = n_det = npos = 0
    for c in set(gts) | set(dets):
        g = {k: np.array(v) for k, v in gts.get(c, {}).items()}
        _, t, n = _match([d for d in dets.get(c, []) if d[1] >= score], g, 0.5)
        tp, n_det, npos = tp + int(t.sum()), n_det + len(t), npos + n
    prec = tp / n_det if n_det else 0.0
    rec = tp / npos if npos else 0.0
    per_type = {}
    for c in gts:
        r = recall_by_size({c: dets.get(c, [])}, {c: gts[c]}, score)
        n_c = sum(v["instances"] for v in r.values())
        per_type[names[c]] = sum((v["recall"] or 0.0) * v["instances"] for v in r.values()) / n_c if n_c else None
    return {
        "score": score,
        "precision": prec,
        "recall": rec,
        "f1": 2 * prec * rec / (prec + rec) if prec + rec else 0.0,
        "detections": n_det,
        "recall_by_size": recall_by_size(dets, gts, score),
        "recall_by_type": per_type,
    }


def evaluate_detector(
    weights: Path,
    data: Path,
    max_images: int | None = None,
    threads: int = 2,
    progress: Callable[[int, int], None] | None = None,
    at: Sequence[float] = (),
    size: int | None = None,
) -> dict:
    """mAP@0.5 over the types present, per-type AP and recall, and inference speed (frames a second);
    with ``at``, precision, recall and recall by size at each of those score thresholds too
    (:func:`at_threshold`; e.g. a lower threshold than the F1-best one the agent uses). ``size``
    resizes the frames inside the model to that side instead of the one it was trained at."""
    from ..perception.backbone import torch_module as _torch

    torch = _torch()
    torch.set_num_threads(threads)
    model, cats, trained = load_detector(weights)
    if size is not None and size != trained:
        model.transform.min_size, model.transform.max_size = (int(size),), int(size)
    ds = CocoDataset(data)
    n = len(ds) if max_images is None else min(len(ds), max_images)
    model.score_thresh = 0.05
    dets: dict[int, list] = {}
    gts: dict[int, dict[int, list]] = {}
    t_inf = 0.0
    for i in range(n):
        x, tgt = ds[i]
        for b, lab in zip(tgt["boxes"].numpy(), tgt["labels"].numpy()):
            gts.setdefault(int(lab), {}).setdefault(i, [])
            gts[int(lab)][i].append(b)
        t0 = time.perf_counter()
        with torch.inference_mode():
            out = model([x])[0]
        t_inf += time.perf_counter() - t0
        for b, s, lab in zip(out["boxes"].numpy(), out["scores"].numpy(), out["labels"].numpy()):
            dets.setdefault(int(lab), []).append((i, float(s), b))
        if progress:
            progress(i + 1, n)
    per_type = {}
    all_s, all_tp, all_pos = [], [], 0
    for c in set(gts) | set(dets):
        g = {k: np.array(v) for k, v in gts.get(c, {}).items()}
        sc, tp, npos = _match(dets.get(c, []), g, 0.5)
        all_s.append(sc)
        all_tp.append(tp)
        all_pos += npos
        if c in gts:
            ap, rec = average_precision(dets.get(c, []), g, 0.5)
            per_type[ds.categories[c]] = {"ap50": ap, "recall": rec, "instances": npos}
    aps = [v["ap50"] for v in per_type.values() if not math.isnan(v["ap50"])]
    thr = best_threshold(
        np.concatenate(all_s) if all_s else np.zeros(0), np.concatenate(all_tp) if all_tp else np.zeros(0), all_pos
    )
    by_size = recall_by_size(dets, gts, float(thr.get("score", 0.0)))  # at the threshold the agent uses
    for c in gts:  # each type's recall at that threshold too, beside its recall at any score
        r = recall_by_size({c: dets.get(c, [])}, {c: gts[c]}, float(thr.get("score", 0.0)))
        n_c = sum(v["instances"] for v in r.values())
        found = sum((v["recall"] or 0.0) * v["instances"] for v in r.values())
        per_type[ds.categories[c]]["recall_at_threshold"] = found / n_c if n_c else None
    return {
        "map50": float(np.mean(aps)) if aps else 0.0,
        "images": n,
        "fps": n / max(t_inf, 1e-9),
        "threads": threads,
        "size": int(size or trained),
        "size_trained": int(trained),
        "per_type": per_type,
        "best_f1_threshold": thr,
        "recall_by_size": by_size,
        **({"at": [at_threshold(dets, gts, float(x), ds.categories) for x in at]} if at else {}),
    }
