"""The learned detector: mAP@0.5 on the validation scenes and frames a second on the CPU.

Quality: VOC-style all-point AP@0.5 per type over the validation split's COCO folder (the 20
validation scenes, never trained on), and its mean over the types present (mAP@0.5), with recall.
Speed: the median time of one 224 px frame through the whole model (resize, backbone, FPN, heads,
box decoding and NMS, at the agent's score threshold), on 1 and on 2 threads, as palop runs it
(``fused``: the frozen backbone's batch norms folded into its convolutions, channels-last tensors)
and not (``plain``), all measured in alternation so a busy machine slows each alike. Weights: ``models/detector/detector.pt`` (``palop detector train``, see the README),
else the packaged ones.

    python benchmarks/detector.py [--quick] [--weights W] [--data D]
    python benchmarks/detector.py --compare-archs     # the architectures' speed, untrained, side by side
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, result_line, write_json  # noqa: E402


def speed(weights: Path, data: Path, frames: int) -> dict:
    """Median milliseconds a frame, 1 and 2 threads, batch norms folded or not, measured in alternation.

    The score threshold is the agent's (the F1-best on the validation scenes when the weights were
    evaluated): box decoding and NMS cost more the more candidates pass it.
    """
    import torch

    from palop.perception.learned import LearnedDetector, load_detector
    from palop.learn.detection import CocoDataset

    score = LearnedDetector(weights).score
    models = {"fused": load_detector(weights)[0], "plain": load_detector(weights, fuse=False)[0]}
    for m in models.values():
        m.score_thresh = score
    ds = CocoDataset(data)
    xs = [ds[i % len(ds)][0] for i in range(frames)]
    runs = [(k, th) for k in models for th in (1, 2)]
    ms: dict[tuple[str, int], list[float]] = {r: [] for r in runs}
    with torch.inference_mode():
        for m in models.values():
            m([xs[0]])
        for x in xs:
            for k, th in runs:
                torch.set_num_threads(th)
                t0 = time.perf_counter()
                models[k]([x])
                ms[(k, th)].append((time.perf_counter() - t0) * 1000)
    out = {f"{k}_threads_{th}": {"median_ms": statistics.median(v), "fps": 1000 / statistics.median(v), "frames": len(v)}
           for (k, th), v in ms.items()}
    out["score_threshold"] = score
    return out


VARIANTS = {  # for --compare-archs: the two named architectures and the other sizes that were weighed
    "p3 (strides 8-32, 96 ch, 4 convs, 224 px)": "p3",
    "320 px, strides 8-32, 96 ch, 4 convs": {"size": 320, "anchor_sizes": [8, 16, 32]},
    "320 px, strides 8-32, 64 ch, 2 convs": {"size": 320, "anchor_sizes": [8, 16, 32], "fpn_channels": 64, "head_convs": 2},
    "320 px, strides 8-32, 96 ch, 2 convs": {"size": 320, "anchor_sizes": [8, 16, 32], "head_convs": 2},
    "288 px, strides 8-32, 64 ch, 3 convs": {"size": 288, "anchor_sizes": [8, 16, 32], "fpn_channels": 64, "head_convs": 3},
    "p2 (strides 4-32, 64 ch, 2 convs, 224 px)": "p2",
}


def compare_archs(data: Path, frames: int = 16, steps: int = 3) -> list[dict]:
    """Untrained variants: frames a second (2 threads) and training images a second (batch 8, 2 threads)."""
    import torch

    from palop.perception.learned import build_detector
    from palop.learn.detection import CocoDataset

    torch.set_num_threads(2)
    ds = CocoDataset(data)
    batch = [ds[i % len(ds)] for i in range(8)]
    xs = [b[0] for b in batch]
    tg = [{"boxes": b[1]["boxes"], "labels": b[1]["labels"]} for b in batch]
    rows = []
    for name, arch in VARIANTS.items():
        m = build_detector(arch=arch)
        m.eval()
        with torch.no_grad():
            m([xs[0]])
            ms = []
            for i in range(frames):
                t0 = time.perf_counter()
                m([xs[i % len(xs)]])
                ms.append((time.perf_counter() - t0) * 1000)
        m.train()
        params = [q for q in m.parameters() if q.requires_grad]
        opt = torch.optim.AdamW(params, 1e-3)
        t0 = time.perf_counter()
        for _ in range(steps):
            loss = sum(m(xs, tg).values())
            opt.zero_grad()
            loss.backward()
            opt.step()
        rows.append({"variant": name, "fps_2_threads": 1000 / statistics.median(ms),
                     "train_images_per_s": steps * len(xs) / (time.perf_counter() - t0)})
        print(f"{name:44s} {rows[-1]['fps_2_threads']:6.1f} frames/s  {rows[-1]['train_images_per_s']:5.1f} training images/s",
              flush=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="100 validation images, 40 timed frames (about a minute)")
    ap.add_argument("--weights", type=Path, default=None, help="weights file (default: the ones palop ships)")
    ap.add_argument("--data", type=Path, default=Path("data/detection/val"),
                    help="COCO folder of the validation scenes (collected first when the default is missing)")
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "detector.json")
    ap.add_argument("--compare-archs", action="store_true",
                    help="time the architectures (untrained) side by side instead, on the training data")
    a = ap.parse_args()
    if a.compare_archs:
        rows = compare_archs(Path("data/detection/train") if a.data == Path("data/detection/val") else a.data)
        write_json(a.out.with_name("detector-archs.json"), {"machine": machine(), "rows": rows})
        p2 = next(r for r in rows if r["variant"].startswith("p2"))
        p3 = next(r for r in rows if r["variant"].startswith("p3"))
        print(result_line(p2_fps=f"{p2['fps_2_threads']:.1f}", p3_fps=f"{p3['fps_2_threads']:.1f}",
                          p2_train_ips=f"{p2['train_images_per_s']:.1f}", p3_train_ips=f"{p3['train_images_per_s']:.1f}"))
        return
    from palop.errors import PalopError
    from palop.perception.learned import default_weights
    from palop.learn.detection import ensure_val_data, evaluate_detector

    a.weights = a.weights or default_weights()
    print(f"weights: {a.weights}", flush=True)
    try:
        ensure_val_data(a.data, say=print)
        r = evaluate_detector(a.weights, a.data, 100 if a.quick else None, threads=2)
        sp = speed(a.weights, a.data, 40 if a.quick else 200)
    except PalopError as e:
        sys.exit(f"error: {e}\n(--data must be a COCO folder: `palop detector collect --split val --frames 10 "
                 "--out DIR` makes one)")
    print(f"{'type':14s} {'AP50':>6s} {'recall':>7s} {'boxes':>6s}")
    for t, v in sorted(r["per_type"].items(), key=lambda kv: -kv[1]["ap50"]):
        print(f"{t:14s} {v['ap50']:6.3f} {v['recall']:7.3f} {v['instances']:6d}")
    print(f"mAP@0.5 {r['map50']:.3f} over {len(r['per_type'])} types, {r['images']} images")
    for k, v in sp.items():
        if isinstance(v, dict):
            print(f"{k}: {v['median_ms']:.1f} ms a frame (median of {v['frames']}), {v['fps']:.1f} frames/s")
    meta = {}
    js = a.weights.with_suffix(".json")
    if js.exists():
        import json

        meta = {k: v for k, v in json.loads(js.read_text()).items() if k != "history"}
    write_json(a.out.with_name("detector-quick.json") if a.quick else a.out,
               {"machine": machine(), "quick": a.quick, "weights": str(a.weights), "training": meta,
                "map50": r["map50"], "images": r["images"], "per_type": r["per_type"], "speed": sp})
    print(result_line(map50=f"{r['map50']:.3f}", detector_fps=f"{sp['fused_threads_2']['fps']:.1f}",
                      detector_fps_1thread=f"{sp['fused_threads_1']['fps']:.1f}",
                      fused_vs_plain=f"{sp['fused_threads_2']['fps'] / sp['plain_threads_2']['fps']:.2f}"))


if __name__ == "__main__":
    main()
